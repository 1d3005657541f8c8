"""The first depth where the composited opacity passes a threshold (`render.threshold_depth`), the
CPU reference of Blender's Volume Depth pass."""

import json

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.render import render_cpu, threshold_depth
from bivar.io.readers import read_mesh
from bivar.core.transfer import parse_transfer_function
from support import SAMPLES, grid_mesh, make_tf

UNIFORM = {"type": "box", "s": [-10, 10], "g": [-10, 10], "color": [1.0, 0.5, 0.25], "opacity": 3.0}


def cube_entry(origins, directions):
    """Distance along each ray to where it enters the unit cube (slab method), inf if it misses."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (0.0 - origins) / directions, (1.0 - origins) / directions
    lo, hi = np.minimum(t0, t1).max(axis=1), np.maximum(t0, t1).min(axis=1)
    return np.where(hi > np.maximum(lo, 0.0), np.maximum(lo, 0.0), np.inf), hi


@pytest.mark.parametrize("threshold", [0.1, 0.5, 0.95])
def test_uniform_medium_crosses_where_the_exponential_says(threshold):
    """Extinction 3 per unit length: the opacity reaches the threshold -ln(1 - threshold) / 3 past
    the entry, where that is still inside the cube (inf where the chord is too short)."""
    camera = Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=20, height=16)
    origins, directions = camera.rays()
    entry, exit_ = cube_entry(origins, directions)
    at = entry - np.log1p(-threshold) / 3.0
    forward = camera.basis()[0]
    expected = np.where(at <= exit_, at * (directions @ forward), np.inf).reshape(16, 20)
    depth = threshold_depth(grid_mesh(3), make_tf([UNIFORM]), camera, threshold)
    assert np.isfinite(expected).sum() >= 16 and np.isinf(expected).any()
    assert np.array_equal(np.isinf(depth), np.isinf(expected))
    finite = np.isfinite(expected)
    np.testing.assert_allclose(depth[finite], expected[finite], rtol=1e-12)


def test_lox_sample_opacity_at_the_depth_is_the_threshold():
    """On the LOx sample (many cells per ray, shading, the silhouette term): the image's alpha with the
    rays ended at the returned depth is the threshold; a little before it, less."""
    mesh = read_mesh(SAMPLES / "lox_post" / "post_tets.vtu")
    tf = parse_transfer_function(json.loads((SAMPLES / "lox_tf.json").read_text()))
    camera = Camera([5.5, -6.5, 5.0], [0.0, 0.0, 0.5], [0, 0, 1], fov_y=40.0, width=24, height=24)
    full = render_cpu(mesh, tf, camera)[..., 3].ravel()
    threshold = 0.3
    depth = threshold_depth(mesh, tf, camera, threshold).ravel()
    assert np.array_equal(np.isfinite(depth), full >= threshold)
    assert np.isfinite(depth).mean() > 0.1
    _, directions = camera.rays()
    along = directions @ camera.basis()[0]
    from bivar.core.integrate import composite_front_to_back, integrate_segments
    from bivar.core.raycast import TetInterpolator, trace_camera
    from bivar.core.render import shade_segments
    # The composite cut at a distance per ray, written out from the spec's steps.
    segments = trace_camera(mesh, camera)
    origins, dirs = camera.rays()
    fields = TetInterpolator(mesh)

    def alpha_until(end):
        ray, tet = segments.ray, segments.tet
        l_in, l_out = segments.l_in, np.minimum(segments.l_out, end[ray])
        cut_mid = 0.5 * (segments.l_in + segments.l_out)     # shading at the whole segment's middle
        live = l_out > l_in
        ray, tet, l_in, l_out, cut_mid = ray[live], tet[live], l_in[live], l_out[live], cut_mid[live]
        o, d = origins[ray], dirs[ray]
        sf, gf, _ = fields(tet, o + l_in[:, None] * d)
        sb, gb, _ = fields(tet, o + l_out[:, None] * d)
        _, _, grad = fields(tet, o + cut_mid[:, None] * d)
        tau, rgb = integrate_segments(tf, l_out - l_in, sf, gf, sb, gb)
        _, alpha = shade_segments(tf, rgb, tau, grad, d)
        return 1.0 - composite_front_to_back(ray, camera.n_rays, rgb, 1.0 - alpha)[1]

    hit = np.isfinite(depth)
    end = np.where(hit, depth / along, np.inf)
    np.testing.assert_allclose(alpha_until(end)[hit], threshold, atol=1e-9)
    assert np.all(alpha_until(end * (1 - 1e-3))[hit] < threshold)


def test_threshold_outside_zero_one_is_refused():
    camera = Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=4, height=4)
    with pytest.raises(ValueError, match="between 0 and 1"):
        threshold_depth(grid_mesh(2), make_tf([UNIFORM]), camera, 1.0)
