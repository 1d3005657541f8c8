"""Bricks on the GL ray path (GLRenderer.render(method="rays", brick=...), BRICK_BOX in the walk):
the brick images composited front to back in the k-d order equal the one-process ray-path image
within BRICK_TOLERANCE for perspective and orthographic cameras, a camera inside a brick and rays in
the brick planes, in every mode, and for a mesh that rays enter a dozen times (the entry buffers grow
past their first layers); on Dask worker processes too. Projected tetrahedra refuse a brick."""
import dataclasses

import numpy as np
import pytest

from bivar.core.bricks import BRICK_TOLERANCE, brick_mesh, composite_bricks, kd_partition
from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.render import render_cpu
from bivar.parallel.bricks import render_bricks
from bivar.plan import PlanError
from support import T1D, WIDGETS, curved_field, grid_mesh, make_tf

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


def layered_mesh(layers: int = 12):
    """``layers`` separate slabs of cells along z, one cell layer each, with a gap of one between them:
    a ray along z enters the mesh ``layers`` times."""
    full = grid_mesh(3, z_axis=np.linspace(0.0, 1.0, 2 * layers))
    layer = np.floor(full.points[full.tets][:, :, 2].mean(axis=1) * (2 * layers - 1)).astype(int)
    return build_mesh(full.points, full.tets[layer % 2 == 0], curved_field(full.points), scalar_name="f")


def entry_layers_held(renderer) -> int:
    """How many entry layers the ray path's buffers hold now (4 B of z a pixel and layer)."""
    width, height = renderer.rays._size
    return renderer.rays._layer["entry_z"].size // (4 * width * height)


def test_gl_bricks_of_a_mesh_entered_many_times(gl, mesh):
    """The entry buffers start at FIRST_LAYERS and double, keeping the layers peeled before: twelve
    entries need 16 (4 -> 8 -> 16), and the image is still the CPU reference's, whole or in bricks. A
    view of a convex grid keeps the first 4 (64 KiB a layer here, not the cap's 64 layers)."""
    from bivar.gl.raycast import FIRST_LAYERS, MAX_LAYERS
    from bivar.plan import FrameStats

    slabs = layered_mesh(12)
    view = Camera([0.5, 0.4, 2.5], [0.5, 0.5, 0.5], [0, 1, 0], fov_y=30.0, width=32, height=28)
    renderer = gl.GLRenderer(slabs)
    try:
        stats = FrameStats()
        whole = renderer.render(TF, view, method="rays", stats=stats)
        assert stats.ray_layers == 12 and entry_layers_held(renderer) == 16 > 12 > FIRST_LAYERS
        # Another size makes new targets, at the first layers again, and grows them again.
        small = dataclasses.replace(view, width=20, height=16)
        again = renderer.render(TF, small, method="rays")
        assert entry_layers_held(renderer) == 16
    finally:
        renderer.release()
    assert again.tobytes() == rays(gl, slabs, small).tobytes()
    assert np.abs(whole.astype(np.float64) - render_cpu(slabs, TF, view)).max() <= 1e-4   # the ray path's bound
    for k in (2, 4):
        partition = kd_partition(slabs, k)
        images = {b.index: rays(gl, brick_mesh(slabs, b.cells), view, brick=b) for b in partition.bricks}
        composite = composite_bricks([images[i] for i in partition.order(view)])
        assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    convex = gl.GLRenderer(mesh)
    try:
        convex.render(TF, view, method="rays")
        assert entry_layers_held(convex) == FIRST_LAYERS < MAX_LAYERS
    finally:
        convex.release()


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
