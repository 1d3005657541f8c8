"""Bricks on the GL ray path (GLRenderer.render(method="rays", brick=...), BRICK_BOX in the walk):
the brick images composited front to back in the k-d order equal the one-process ray-path image
within BRICK_TOLERANCE for perspective and orthographic cameras, a camera inside a brick and rays in
the brick planes, in every mode; on Dask worker processes too. Projected tetrahedra refuse a brick."""
import dataclasses

import numpy as np
import pytest

from bivar.core.bricks import BRICK_TOLERANCE, brick_mesh, composite_bricks, kd_partition
from bivar.core.camera import Camera
from bivar.parallel.bricks import render_bricks
from bivar.plan import PlanError
from support import T1D, WIDGETS, grid_mesh, make_tf

# Shaded, with a silhouette, bands finer than a cell and a 1D table: each segment is shaded at its
# midpoint and integrated piece by piece, which a brick face must not change.
TF = make_tf([WIDGETS["gaussian"], WIDGETS["triangle_bands"]], transfer1d=T1D, silhouette={"power": 1.5},
             shading={"ambient": 0.5, "diffuse": 0.4, "specular": 0.3, "shininess": 8.0})
CAMERAS = {
    "perspective": Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=40, height=30),
    "orthographic": Camera([-1.5, 2.2, -0.8], [0.5, 0.5, 0.5], [0, 0, 1], ortho_height=1.9, width=40, height=30),
    "inside": Camera([0.31, 0.62, 0.45], [0.9, 0.1, 0.7], [0, 0, 1], fov_y=80.0, width=40, height=30),
    # Rays along the z axis, some in the brick planes (the 4^3 grid splits at 0.5).
    "on_axis": Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=1.2, width=40, height=30),
}


def rays(gl, mesh, view, mode="analytic", brick=None):
    renderer = gl.GLRenderer(mesh)
    try:
        return renderer.render(TF, view, mode=mode, method="rays", brick=brick)
    finally:
        renderer.release()


@pytest.fixture(scope="module")
def mesh():
    return grid_mesh(4)


@pytest.mark.parametrize("name", list(CAMERAS))
@pytest.mark.parametrize("k", [1, 2, 4, 8])
def test_gl_bricks_composite_to_the_one_process_image(gl, mesh, name, k):
    view = CAMERAS[name]
    whole = rays(gl, mesh, view)
    assert whole[..., 3].max() > 0.3
    partition = kd_partition(mesh, k)
    images = {b.index: rays(gl, brick_mesh(mesh, b.cells), view, brick=b) for b in partition.bricks}
    composite = composite_bricks([images[i] for i in partition.order(view)])
    assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    if k == 1:
        assert composite.tobytes() == whole.tobytes()


@pytest.mark.parametrize("mode", ["approx", "1d"])
def test_gl_bricks_in_the_other_modes(gl, mesh, mode):
    view = CAMERAS["perspective"]
    whole = rays(gl, mesh, view, mode)
    partition = kd_partition(mesh, 4)
    images = {b.index: rays(gl, brick_mesh(mesh, b.cells), view, mode, brick=b) for b in partition.bricks}
    composite = composite_bricks([images[i] for i in partition.order(view)])
    assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE


def test_gl_bricks_in_the_wrong_order_miss_the_image(gl, mesh):
    view = CAMERAS["perspective"]
    whole = rays(gl, mesh, view)
    partition = kd_partition(mesh, 4)
    images = {b.index: rays(gl, brick_mesh(mesh, b.cells), view, brick=b) for b in partition.bricks}
    backwards = composite_bricks([images[i] for i in reversed(partition.order(view))])
    assert np.abs(backwards.astype(np.float64) - whole).max() > 100 * BRICK_TOLERANCE


def test_projected_tetrahedra_refuse_a_brick(gl, mesh):
    brick = kd_partition(mesh, 2).bricks[0]
    renderer = gl.GLRenderer(brick_mesh(mesh, brick.cells))
    try:
        with pytest.raises(PlanError, match="ray path only"):
            renderer.render(TF, CAMERAS["perspective"], method="pt", brick=brick)
    finally:
        renderer.release()


def test_gl_bricks_on_worker_processes(gl, client):
    mesh = grid_mesh(6)
    view = dataclasses.replace(CAMERAS["inside"], width=48, height=36)
    whole = rays(gl, mesh, view)
    image, report = render_bricks(client, mesh, TF, view, bricks=4, backend="gl", timeout=120)
    assert np.abs(image.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    assert max(r["cells"] for r in report.bricks) < 0.5 * mesh.n_tets
    assert all(r["segments"] > 0 for r in report.bricks)      # every brick's rays walked its cells
