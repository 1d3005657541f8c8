"""Brick-parallel rendering on Dask (bivar.parallel.bricks): k-d bricks rendered on a LocalCluster
of worker processes and composited by direct send equal the one-process image within
BRICK_TOLERANCE, each brick's working memory is a fraction of the whole render's."""
import numpy as np
import pytest

from bivar.core.bricks import BRICK_TOLERANCE
from bivar.core.camera import camera_from_dict
from bivar.core.render import render_cpu
from bivar.parallel.bricks import render_brick_task, render_bricks
from support import grid_mesh, make_tf

TF = make_tf([{"type": "gaussian", "center": [0.8, 1.0], "sigma": [0.35, 2.0], "color": [0.9, 0.4, 0.2],
               "opacity": 4.0}], shading={"ambient": 0.6, "diffuse": 0.4}, silhouette={"power": 1.0})
RUN_TIMEOUT = 120


def camera(**view):
    return camera_from_dict({"format": "bivar-camera/1", "target": [0.5, 0.5, 0.5], "up": [0, 0, 1],
                             "width": 48, "height": 36, **view})


@pytest.mark.parametrize("view", [{"position": [2.6, -1.9, 1.7], "fov_y": 40.0},
                                  {"position": [-1.5, 2.2, -0.8], "ortho_height": 1.9},
                                  {"position": [0.31, 0.62, 0.45], "target": [0.9, 0.1, 0.7], "fov_y": 80.0}],
                         ids=["perspective", "orthographic", "inside"])
def test_four_bricks_on_two_workers_equal_the_one_process_image(client, view):
    mesh = grid_mesh(6)
    cam = camera(**view)
    whole = render_cpu(mesh, TF, cam)
    image, report = render_bricks(client, mesh, TF, cam, bricks=4, timeout=RUN_TIMEOUT)
    assert image.shape == whole.shape and image.dtype == np.float32
    assert np.abs(image.astype(np.float64) - whole).max() <= BRICK_TOLERANCE
    assert whole[..., 3].max() > 0.3
    assert sorted(r["brick"] for r in report.bricks) == [0, 1, 2, 3]
    assert report.bytes_moved == 48 * 36 * 16 * 3


def test_a_brick_needs_a_fraction_of_the_whole_render_memory():
    """The memory a render allocates (tracemalloc) for one of 4 bricks against the whole mesh,
    rendered as one brick: the cells and segments are each about a quarter."""
    mesh = grid_mesh(12)
    cam = camera(position=[2.6, -1.9, 1.7], fov_y=40.0)
    from bivar.core.bricks import brick_mesh, kd_partition
    whole = kd_partition(mesh, 1).bricks[0]
    _, one = render_brick_task(mesh, whole, TF, cam, "analytic", 10)
    quarter = max(render_brick_task(brick_mesh(mesh, b.cells), b, TF, cam, "analytic", 10)[1]["peak_bytes"]
                  for b in kd_partition(mesh, 4).bricks)
    assert quarter <= 0.45 * one["peak_bytes"]
