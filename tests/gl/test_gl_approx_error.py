"""Approx mode with an error bound on the GL pass: the shader picks each segment's parts by the rule
of the CPU reference (`bivar.core.integrate.approx_parts`, addon/shaders/integrate.glsl), on both
paths, so its images match the reference's approx images and stay within the bound of the exact one."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.render import RenderStats, render_cpu
from bivar.plan import FrameStats
from support import COLOR_RAMPS, WIDGETS, grid_mesh, make_tf

CASES = {
    "narrow gaussian": ([dict(WIDGETS["gaussian"], sigma=[0.03, 0.3], opacity=30.0)], {}),
    "dense bands": ([WIDGETS["triangle_bands"], WIDGETS["sine_bands"]], {}),
    "opaque": ([dict(WIDGETS["box"], opacity=50.0), dict(WIDGETS["tent"], opacity=60.0)], {}),
    "trapezoid and ramp": ([WIDGETS["trapezoid"], WIDGETS["ramp"]], {}),
    "colour ramps": ([dict(WIDGETS["gaussian"], color_ramp=COLOR_RAMPS["warm"]),
                      dict(WIDGETS["tent"], color_ramp=COLOR_RAMPS["cool"])], {}),
    "paper emission": ([WIDGETS["gaussian"], WIDGETS["sine_bands"]], {"emission": "paper"}),
}
CAMERAS = {"perspective": Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=40, height=32),
           "inside": Camera([0.3, 0.4, 0.45], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=100.0, width=32, height=32)}
# The GL pass's own error in approx mode (float32, the F/B table): measured up to 6e-6 where both
# take the same parts; a segment whose part count's ceil lands the other side of an integer in float32
# takes one part more or fewer, within the bound either way (measured up to 1.9e-4 on one pixel).
SAME_PARTS_RMSE = 2e-5


@pytest.fixture(scope="module")
def grid(gl):
    mesh = grid_mesh(6)
    return mesh, gl.GLRenderer(mesh)


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("case", list(CASES))
def test_gl_follows_the_reference_rule(grid, case, camera):
    mesh, renderer = grid
    widgets, extra = CASES[case]
    tf, cam = make_tf(widgets, **extra), CAMERAS[camera]
    exact = render_cpu(mesh, tf, cam)
    for error in (0.1, 0.01):
        stats = RenderStats()
        reference = render_cpu(mesh, tf, cam, mode="approx", approx_error=error, stats=stats)
        for method in ("pt", "rays"):
            gl_stats = FrameStats()
            image = renderer.render(tf, cam, mode="approx", approx_error=error, method=method, stats=gl_stats)
            assert np.sqrt(np.mean((image - reference) ** 2)) < SAME_PARTS_RMSE, method
            # within the reference's bound reached, plus the pass's float32 error
            assert np.abs(image - exact).max() <= stats.approx_bound + 1e-5, method
            # the cells flagged cover the reference's capped segments
            assert gl_stats.approx_capped_cells > 0 or stats.approx_capped == 0


def test_gl_bound_is_checked(grid):
    from bivar.core.transfer import TransferFunctionError

    mesh, renderer = grid
    with pytest.raises(TransferFunctionError, match=r"error bound must be in \(0, 1\]"):
        renderer.render(make_tf([WIDGETS["box"]]), CAMERAS["perspective"], mode="approx", approx_error=-1.0)
