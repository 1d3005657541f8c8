"""Sort-last bricks (bivar.core.bricks, render_cpu(brick=...)): the bricks' images composited in
the k-d order from the camera equal the one-process image within BRICK_TOLERANCE, for perspective
and orthographic cameras, a camera inside a brick, shading and silhouettes, and every mode."""
from dataclasses import replace

import numpy as np
import pytest

from bivar.core.bricks import BRICK_TOLERANCE, brick_mesh, composite_bricks, kd_partition
from bivar.core.camera import camera_from_dict
from bivar.core.raycast import trace_camera
from bivar.core.render import RenderStats, render_cpu
from support import grid_mesh, make_tf

# Shaded, with a silhouette term: both use each segment's midpoint gradient, which a brick
# boundary must not change (a segment is never cut, only owned by one brick).
TF = make_tf([{"type": "gaussian", "center": [0.8, 1.0], "sigma": [0.35, 2.0], "color": [0.9, 0.4, 0.2],
               "opacity": 4.0},
              {"type": "box", "s": [0.2, 0.5], "g": [0.0, 5.0], "color": [0.2, 0.5, 1.0], "opacity": 2.0}],
             shading={"ambient": 0.5, "diffuse": 0.4, "specular": 0.3, "shininess": 8.0},
             silhouette={"power": 1.5},
             transfer1d={"s": [0.0, 0.6, 1.4], "rgba": [[0, 0, 0, 0], [0.3, 0.6, 1.0, 2.0], [1, 0.7, 0.2, 3.0]]})

CAMERAS = {
    "perspective": {"position": [2.6, -1.9, 1.7], "target": [0.5, 0.5, 0.5], "up": [0, 0, 1], "fov_y": 40.0},
    "orthographic": {"position": [-1.5, 2.2, -0.8], "target": [0.5, 0.5, 0.5], "up": [0, 0, 1],
                     "ortho_height": 1.9},
    "inside": {"position": [0.31, 0.62, 0.45], "target": [0.9, 0.1, 0.7], "up": [0, 0, 1], "fov_y": 80.0},
    # Rays along the axes: eye and rays in brick planes (a split at 0.5 of the 4^3 grid).
    "on_axis": {"position": [0.5, 0.5, 3.0], "target": [0.5, 0.5, 0.0], "up": [0, 1, 0], "ortho_height": 1.2},
}


def camera(name, width=40, height=30):
    return camera_from_dict({"format": "bivar-camera/1", **CAMERAS[name], "width": width, "height": height})


@pytest.fixture(scope="module")
def mesh():
    return grid_mesh(4)


def brick_images(mesh, view, k, mode="analytic"):
    partition = kd_partition(mesh, k)
    images, segments = {}, 0
    for brick in partition.bricks:
        stats = RenderStats()
        images[brick.index] = render_cpu(brick_mesh(mesh, brick.cells), TF, view, mode=mode, brick=brick,
                                         stats=stats)
        segments += stats.segments
    return partition, images, segments


@pytest.mark.parametrize("name", list(CAMERAS))
@pytest.mark.parametrize("k", [1, 2, 3, 4, 8])
def test_bricks_composite_to_the_one_process_image(mesh, name, k):
    view = camera(name)
    stats = RenderStats()
    whole = render_cpu(mesh, TF, view, stats=stats)
    assert whole[..., 3].max() > 0.3          # the view sees the volume
    partition, images, segments = brick_images(mesh, view, k)
    assert segments == stats.segments       # every segment counted by exactly one brick, whole
    composite = composite_bricks([images[i] for i in partition.order(view)])
    assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    if k == 1:
        assert composite.tobytes() == whole.tobytes()


@pytest.mark.parametrize("mode", ["approx", "1d"])
def test_bricks_in_the_other_modes(mesh, mode):
    view = camera("perspective")
    whole = render_cpu(mesh, TF, view, mode=mode)
    partition, images, _ = brick_images(mesh, view, 4, mode)
    composite = composite_bricks([images[i] for i in partition.order(view)])
    assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE


def test_the_order_from_the_camera_matters(mesh):
    """Composited back to front the same bricks miss the image by far more than the tolerance."""
    view = camera("perspective")
    whole = render_cpu(mesh, TF, view)
    partition, images, _ = brick_images(mesh, view, 4)
    backwards = composite_bricks([images[i] for i in reversed(partition.order(view))])
    assert np.abs(backwards.astype(np.float64) - whole).max() > 100 * BRICK_TOLERANCE


def test_every_point_is_in_exactly_one_brick(mesh):
    partition = kd_partition(mesh, 5)
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.5, 1.5, (5000, 3))
    # Points on every split plane too (half-open boxes: they go to the upper side).
    for axis, split, _, _ in partition.nodes:
        on = rng.uniform(-0.5, 1.5, (50, 3))
        on[:, axis] = split
        points = np.concatenate([points, on])
    counts = sum(brick.contains(points).astype(int) for brick in partition.bricks)
    assert np.all(counts == 1)


def test_bricks_hold_about_one_kth_of_the_cells_and_the_crossing_ones_twice():
    """8^3 grid, 4 bricks of 4 x 4 x 8 columns: each its own cells and the layer touching its two
    inner faces (cells on a face plane are in both bricks, for rays in that plane), 25/64 in all."""
    mesh = grid_mesh(8)
    partition = kd_partition(mesh, 4)
    sizes = [len(b.cells) for b in partition.bricks]
    assert max(sizes) <= 25 / 64 * mesh.n_tets
    held = np.zeros(mesh.n_tets, int)
    for brick in partition.bricks:
        held[brick.cells] += 1
    assert held.min() >= 1 and held.max() >= 2       # crossing cells are in both bricks


def test_a_brick_mesh_traces_its_cells_bit_for_bit(mesh):
    """Points renumbered in their global order keep every canonical face plane: the brick's
    segments are the whole mesh's segments of the same cells, to the bit."""
    view = camera("perspective")
    cells = kd_partition(mesh, 3).bricks[1].cells
    part = trace_camera(brick_mesh(mesh, cells), view)
    whole = trace_camera(mesh, view)
    mine = np.isin(whole.tet, cells)
    assert np.array_equal(part.ray, whole.ray[mine]) and np.array_equal(cells[part.tet], whole.tet[mine])
    assert part.l_in.tobytes() == whole.l_in[mine].tobytes() and part.l_out.tobytes() == whole.l_out[mine].tobytes()


def test_partition_refuses_a_bad_brick_count(mesh):
    with pytest.raises(ValueError, match="bricks 0"):
        kd_partition(mesh, 0)


def test_bricks_of_a_translated_mesh(mesh):
    """Far from the origin the midpoints round coarser: still one brick per segment."""
    far = replace(mesh, points=mesh.points + np.array([1e4, -2e4, 3e4]))
    view = camera_from_dict({"format": "bivar-camera/1", "position": [1e4 + 2.6, -2e4 - 1.9, 3e4 + 1.7],
                             "target": [1e4 + 0.5, -2e4 + 0.5, 3e4 + 0.5], "up": [0, 0, 1], "fov_y": 40.0,
                             "width": 32, "height": 24})
    stats = RenderStats()
    whole = render_cpu(far, TF, view, stats=stats)
    partition, images, segments = brick_images(far, view, 4)
    assert segments == stats.segments
    composite = composite_bricks([images[i] for i in partition.order(view)])
    assert np.abs(composite.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
