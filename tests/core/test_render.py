"""The CPU reference renderer on hard cases with known answers, and on real samples."""

import dataclasses

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.integrate import integrate_segments
from bivar.core.mesh import build_mesh
from bivar.core.render import RenderStats, image_error, render_cpu, shade_segments
from bivar.core.transfer import parse_transfer_function
from bivar.io.documents import load_camera, load_transfer_function
from bivar.io.readers import read_mesh
from support import SAMPLES, grid_mesh as shared_grid_mesh, make_tf as tf



def grid_mesh(n=4, field=lambda p: p[:, 0], **kwargs):
    """The shared grid with a linear field: these tests reason about x alone."""
    return shared_grid_mesh(n, field, **kwargs)


UNIFORM = {"type": "box", "s": [-10, 10], "g": [-10, 10], "color": [1.0, 0.5, 0.25], "opacity": 0.7}


def cube_chords(origins, directions):
    """Length of each ray's path through the unit cube (slab method), from l >= 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (0.0 - origins) / directions
        t1 = (1.0 - origins) / directions
    lo = np.where(directions == 0, np.where((origins >= 0) & (origins <= 1), -np.inf, np.inf),
                  np.minimum(t0, t1)).max(axis=1)
    hi = np.where(directions == 0, np.where((origins >= 0) & (origins <= 1), np.inf, -np.inf),
                  np.maximum(t0, t1)).min(axis=1)
    return np.maximum(0.0, hi - np.maximum(lo, 0.0))


def expected_uniform(camera, widget=UNIFORM):
    origins, directions = camera.rays()
    alpha = 1 - np.exp(-widget["opacity"] * cube_chords(origins, directions))
    rgb = np.asarray(widget["color"]) * alpha[:, None]
    return np.concatenate([rgb, alpha[:, None]], axis=1).reshape(camera.height, camera.width, 4)


@pytest.mark.parametrize("camera", [
    Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=40, height=30),
    # Orthographic along an axis: rays lie in the grid's internal face planes,
    # run along its edges and through its vertices.
    Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=1.0, width=8, height=8),
    Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=1.25, width=10, height=10),
    # Diagonal orthographic view along the cells' shared diagonal c000-c111.
    Camera([3.0, 3.0, 3.0], [0.0, 0.0, 0.0], [0, 0, 1], ortho_height=1.0, width=16, height=16),
], ids=["perspective", "ortho-face-planes", "ortho-edges", "ortho-diagonal"])
def test_uniform_medium_has_no_cracks_and_no_doubling(camera):
    image = render_cpu(grid_mesh(4), tf([UNIFORM]), camera)
    np.testing.assert_allclose(image, expected_uniform(camera), atol=2e-7)


def test_slivers_seen_edge_on():
    """A layer of cells 1e-6 thick at z = 0, with rays grazing along it."""
    mesh = grid_mesh(3, z_axis=[0.0, 1e-6, 0.5, 1.0])
    assert not mesh.degenerate.any()
    camera = Camera([-1.5, 0.5, 2e-7], [1.0, 0.5, 0.0], [0, 0, 1], fov_y=20.0, width=16, height=32)
    image = render_cpu(mesh, tf([UNIFORM]), camera)
    np.testing.assert_allclose(image, expected_uniform(camera), atol=2e-7)


def test_camera_inside_the_mesh_sees_what_is_in_front():
    camera = Camera([0.3, 0.4, 0.45], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=100.0, width=24, height=24)
    image = render_cpu(grid_mesh(3), tf([UNIFORM]), camera)
    np.testing.assert_allclose(image, expected_uniform(camera), atol=2e-7)
    assert image[..., 3].min() > 0  # every ray starts inside


def test_opaque_cells():
    opaque = dict(UNIFORM, opacity=1e4)
    camera = Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=0.9, width=6, height=6)
    image = render_cpu(grid_mesh(2), tf([opaque]), camera)
    np.testing.assert_allclose(image, np.broadcast_to([1.0, 0.5, 0.25, 1.0], image.shape), atol=1e-7)


def test_many_cells_composite_to_one_exact_segment():
    """s = x is linear over the whole cube, so a ray's whole chord is one segment."""
    widgets = [{"type": "gaussian", "center": [0.5, 1.0], "sigma": [0.1, 0.5], "color": [0.2, 0.6, 1],
                "opacity": 6.0},
               {"type": "sine_bands", "s": [0, 1], "g": [0, 2], "period": 0.13, "half_width": 0.03,
                "color": [1, 0.3, 0.1], "opacity": 9.0}]
    for emission in ("weighted", "paper"):
        transfer = tf(widgets, emission=emission)
        camera = Camera([2.2, 1.3, 1.7], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=35.0, width=12, height=10)
        mesh = grid_mesh(3)
        np.testing.assert_allclose(mesh.gmag, 1.0, atol=1e-12)
        image = render_cpu(mesh, transfer, camera)
        origins, directions = camera.rays()
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = -origins / directions, (1 - origins) / directions
        l_in = np.maximum(np.minimum(t0, t1).max(axis=1), 0)
        l_out = np.maximum(t0, t1).min(axis=1)
        hit = l_out > l_in
        x_in = origins[hit, 0] + l_in[hit] * directions[hit, 0]
        x_out = origins[hit, 0] + l_out[hit] * directions[hit, 0]
        ones = np.ones(hit.sum())
        tau, rgb = integrate_segments(transfer, l_out[hit] - l_in[hit], x_in, ones, x_out, ones)
        expected = np.zeros((camera.n_rays, 4))
        expected[hit] = np.concatenate([rgb, -np.expm1(-tau)[:, None]], axis=1)
        np.testing.assert_allclose(image.reshape(-1, 4), expected, atol=5e-7)


def test_degenerate_cells_change_nothing():
    mesh = grid_mesh(2)
    flat = np.array([[0, 1, 2, 2], [3, 4, 5, 6]])  # a repeated vertex; a cell that is real but marked below
    points = np.vstack([mesh.points, [[0.2, 0.2, 0.2], [0.21, 0.2, 0.2], [0.22, 0.2, 0.2], [0.23, 0.2, 0.2]]])
    n = len(mesh.points)
    collinear = np.array([[n, n + 1, n + 2, n + 3]])
    padded = build_mesh(points, np.vstack([mesh.tets, flat[:1], collinear]),
                        np.concatenate([mesh.scalar, [0.2] * 4]), scalar_name="f")
    assert padded.degenerate.sum() == 2
    camera = Camera([2.0, -1.5, 1.5], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=16, height=16)
    np.testing.assert_array_equal(render_cpu(padded, tf([UNIFORM]), camera), render_cpu(mesh, tf([UNIFORM]), camera))


def test_shading_and_silhouette_follow_the_spec():
    transfer = tf([UNIFORM], shading={"ambient": 0.2, "diffuse": 0.5, "specular": 0.3, "shininess": 4.0},
                  silhouette={"power": 2.0})
    rgb = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    tau = np.array([1.0, 1.0])
    gradient = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 0.0]])
    direction = np.array([[0.0, 0.6, -0.8], [0.0, 0.6, -0.8]])
    shaded, alpha = shade_segments(transfer, rgb, tau, gradient, direction)
    ndv = 0.8
    factor = (1 - ndv) ** 2
    np.testing.assert_allclose(shaded[0], (0.2 + 0.5 * ndv + 0.3 * ndv ** 4) * factor)
    assert alpha[0] == pytest.approx((1 - np.exp(-1)) * factor)
    np.testing.assert_allclose(shaded[1], 0.2)  # zero gradient: n = 0, no silhouette loss
    assert alpha[1] == pytest.approx(1 - np.exp(-1))


def test_modes_on_the_lox_post_sample():
    mesh = read_mesh(SAMPLES / "lox_post" / "post_tets.vtu")
    transfer = parse_transfer_function(__import__("json").loads((SAMPLES / "lox_tf.json").read_text()))
    camera = Camera([5.5, -6.5, 5.0], [0.0, 0.0, 0.5], [0, 0, 1], fov_y=40.0, width=32, height=32)
    stats = RenderStats()
    analytic = render_cpu(mesh, transfer, camera, stats=stats)
    assert stats.cells_culled > 0 and stats.segments > 0
    assert 0.05 < analytic[..., 3].mean() < 0.95  # a picture, not empty or saturated
    errors = [image_error(render_cpu(mesh, transfer, camera, mode="approx", n_parts=n), analytic)["max_abs"]
              for n in (1, 4, 16)]
    assert errors[0] > errors[1] > errors[2]
    one_d = render_cpu(mesh, transfer, camera, mode="1d")
    assert one_d[..., 3].max() > 0.05 and image_error(one_d, analytic)["rmse"] > 1e-3


def test_ray_batches_hold_whole_rays():
    from bivar.core.render import ray_batches

    ray = np.array([0, 0, 0, 1, 2, 2, 5, 5, 5, 5, 5, 7])
    batches = ray_batches(ray, 4)
    assert [(b.start, b.stop) for b in batches] == [(0, 4), (4, 6), (6, 11), (11, 12)]  # ray 5 alone is 5 long
    assert ray_batches(np.array([], int), 4) == []
    for b in batches[:-1]:
        assert ray[b.stop - 1] != ray[b.stop]


def test_shading_in_batches_gives_the_same_image(monkeypatch):
    """The reference shades a batch of whole rays at a time (bounded memory): the image is the same, bit for bit."""
    import bivar.core.render as render

    mesh = read_mesh(SAMPLES / "lox_post" / "post_tets.vtu")
    lox_tf = load_transfer_function(SAMPLES / "lox_tf.json")
    camera = dataclasses.replace(load_camera(SAMPLES / "lox_camera.json"), width=40, height=30)
    for mode in ("analytic", "1d"):
        whole = render_cpu(mesh, lox_tf, camera, mode=mode)
        monkeypatch.setattr(render, "SEGMENTS_PER_BATCH", 97)
        stats = RenderStats()
        batched = render_cpu(mesh, lox_tf, camera, mode=mode, stats=stats)
        monkeypatch.undo()
        assert stats.segments > 20 * 97
        assert whole[..., 3].max() > 0.05
        np.testing.assert_array_equal(batched, whole)
