"""Approx mode with an error bound (`bivar.core.integrate.approx_parts`): each segment picks its
parts from an a-priori bound, and the measured error against the exact (analytic) image stays
within it, on segments and on images; smooth fields take fewer parts."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.integrate import (APPROX_MAX_PARTS, approx_budget, approx_cells_capped, approx_parts,
                                  integrate_segments)
from bivar.core.render import RenderStats, render_cpu
from bivar.core.transfer import TransferFunctionError, widget_hits
from support import COLOR_RAMPS, WIDGETS, grid_mesh, make_tf

SEGMENT_CASES = {
    **{name: ([widget], {}) for name, widget in WIDGETS.items()},
    "every widget": (list(WIDGETS.values()), {}),
    "colour ramps": ([dict(WIDGETS["gaussian"], color_ramp=COLOR_RAMPS["warm"]),
                      dict(WIDGETS["trapezoid"], color_ramp=COLOR_RAMPS["cool"])], {}),
    "paper emission": (list(WIDGETS.values()), {"emission": "paper"}),
    "shaded": ([WIDGETS["gaussian"], WIDGETS["sine_bands"]],
               {"shading": {"ambient": 0.3, "diffuse": 0.6, "specular": 0.4, "shininess": 16}}),
}


def random_segments(n=4000, seed=3):
    rng = np.random.default_rng(seed)
    s = rng.uniform(-0.1, 1.6, (2, n))
    g = rng.uniform(0.0, 6.0, (2, n))
    return rng.uniform(1e-3, 0.3, n), s[0], g[0], s[1], g[1]


@pytest.mark.parametrize("error", [0.1, 0.01])
@pytest.mark.parametrize("case", list(SEGMENT_CASES))
def test_each_segment_stays_within_its_share(case, error):
    # Per segment the rule promises S |dC| + B |dtau| <= rho * eps (approx_budget's terms, with the
    # weights >= 1 folded in): checked here with unit weights, which the promise implies.
    widgets, extra = SEGMENT_CASES[case]
    tf = make_tf(widgets, **extra)
    D, sf, gf, sb, gb = random_segments()
    parts, bound, capped = approx_parts(tf, sf, gf, sb, gb, error, ray_length=1.0)
    eps = approx_budget(tf, error, 1.0)[0]
    tau, rgb = integrate_segments(tf, D, sf, gf, sb, gb)
    tau_a, rgb_a = integrate_segments(tf, D, sf, gf, sb, gb, mode="approx", n_parts=parts)
    rho = D / tf.unit_distance
    measured = np.abs(rgb_a - rgb).max(axis=1) + np.abs(tau_a - tau)
    assert (~capped).sum() > 100
    assert np.all(measured[~capped] <= rho[~capped] * eps)
    assert np.all(bound[~capped] <= eps * (1 + 1e-12))
    assert np.all(parts[capped] == APPROX_MAX_PARTS) and np.all((parts >= 1) & (parts <= APPROX_MAX_PARTS))


MESH = grid_mesh(6)
CAMERAS = {"perspective": Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=40, height=32),
           "inside": Camera([0.3, 0.4, 0.45], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=100.0, width=32, height=32),
           "orthographic": Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=1.0, width=24,
                                  height=24)}
#: The hard cases: a narrow Gaussian, dense bands, opaque segments, colour ramps.
IMAGE_CASES = {
    "narrow gaussian": [dict(WIDGETS["gaussian"], sigma=[0.03, 0.3], opacity=30.0)],
    "dense bands": [WIDGETS["triangle_bands"], WIDGETS["sine_bands"]],
    "opaque": [dict(WIDGETS["box"], opacity=50.0), dict(WIDGETS["tent"], opacity=60.0)],
    "colour ramps": [dict(WIDGETS["gaussian"], color_ramp=COLOR_RAMPS["warm"]), WIDGETS["ramp"]],
}


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("case", list(IMAGE_CASES))
def test_images_stay_within_the_bound(case, camera):
    tf = make_tf(IMAGE_CASES[case])
    cam = CAMERAS[camera]
    exact = render_cpu(MESH, tf, cam)
    for error in (0.1, 0.01):
        stats = RenderStats()
        image = render_cpu(MESH, tf, cam, mode="approx", approx_error=error, stats=stats)
        measured = float(np.abs(image - exact).max())
        # The bound reached holds with the parts used, capped or not; uncapped it is the asked-for one.
        assert measured <= stats.approx_bound
        if stats.approx_capped == 0:
            assert stats.approx_bound <= error
        assert 1.0 <= stats.approx_parts <= APPROX_MAX_PARTS


def test_smooth_fields_take_fewer_parts():
    cam = CAMERAS["perspective"]
    parts = {}
    for name, sigma in (("smooth", [0.5, 2.0]), ("narrow", [0.03, 0.3])):
        for error in (0.1, 0.01):
            stats = RenderStats()
            render_cpu(MESH, make_tf([dict(WIDGETS["gaussian"], sigma=sigma, opacity=3.0)]), cam, mode="approx",
                       approx_error=error, stats=stats)
            parts[name, error] = stats.approx_parts
    assert parts["smooth", 0.1] < 1.5 and parts["smooth", 0.01] < 2.0
    assert parts["narrow", 0.1] > 3 * parts["smooth", 0.1]
    assert parts["narrow", 0.01] > parts["narrow", 0.1]


@pytest.mark.parametrize("case", ["every widget", "paper emission", "colour ramps"])
def test_cells_flagged_cover_every_capped_segment(case):
    # The GL pass's check: a segment inside a cell's (s, g) box needs at most what the cell's worst
    # case needs, so every capped segment lies in a flagged cell.
    widgets, extra = SEGMENT_CASES[case]
    tf = make_tf(widgets, **extra)
    rng = np.random.default_rng(5)
    n = 3000
    lo_s, lo_g = rng.uniform(-0.1, 1.5, n), rng.uniform(0.0, 6.0, n)
    width_s, width_g = rng.uniform(0.0, 0.3, n), rng.uniform(0.0, 1.0, n)
    boxes = (lo_s, lo_s + width_s, lo_g, lo_g + width_g)
    flagged = approx_cells_capped(tf, boxes, widget_hits(boxes, tf), 1e-3, 1.0)
    seen = 0
    for _ in range(4):
        u = rng.uniform(0.0, 1.0, (4, n))
        _, _, capped = approx_parts(tf, lo_s + u[0] * width_s, lo_g + u[1] * width_g, lo_s + u[2] * width_s,
                                    lo_g + u[3] * width_g, 1e-3, 1.0)
        assert not (capped & ~flagged).any()
        seen += int(capped.sum())
    assert seen > 0 and not flagged.all()


def test_the_bound_is_checked():
    tf = make_tf([WIDGETS["box"]])
    with pytest.raises(TransferFunctionError, match=r"error bound must be in \(0, 1\]"):
        approx_parts(tf, [0.1], [0.1], [0.5], [0.5], 0.0, 1.0)
    with pytest.raises(ValueError, match="needs ray_length"):
        integrate_segments(tf, [1.0], [0.1], [0.1], [0.5], [0.5], mode="approx", approx_error=0.01)
    with pytest.raises(TransferFunctionError, match="whole number of parts"):
        integrate_segments(tf, [1.0], [0.1], [0.1], [0.5], [0.5], mode="approx", n_parts=np.array([2.5]))
