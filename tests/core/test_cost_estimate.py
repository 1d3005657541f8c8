"""The CPU reference's time estimate (bivar.core.limits.check_sampled_time) against the time the render
takes, over scenes whose cost per segment differs by 100x: many widgets, dense bands, overlapping
Gaussians with paper emission, a camera inside the mesh, a bigger image, each mode.

The issue's held-out case (30 mixed widgets, 31k segments) took 10 s and was refused as 697 s: the old
estimate charged every (piece, widget) unit the quadrature's cost whenever a Gaussian could overlap
another widget (43x to 89x over here), and the unit counts alone cannot tell how many pieces need
quadrature (7e-8 .. 8e-7 s per unit measured). The estimate now times random samples of the
segments on this machine, so machine load moves the estimate and the render alike; what is left is
the samples' spread and load changing between the two: measured 0.5x .. 1.7x on a 2-core machine
at a load average of 10. Renders faster than FLOOR seconds compare
against FLOOR (their fixed costs, tracing and numpy's per-call overhead, are noise at that size and
far from any limit), so the 3x of the issue is asserted where a time can be measured.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from bivar.core import limits
from bivar.core.camera import Camera
from bivar.core.render import RenderStats, render_cpu
from support import T1D, WIDGETS, grid_mesh, make_tf

pytestmark = pytest.mark.timing   # alone, never beside other tests (pyproject.toml markers)

FLOOR = 0.5
OUTSIDE = Camera([2.4, -1.6, 1.8], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=48, height=36)
INSIDE = Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=70.0, width=40, height=30)


def mixed_widgets(n: int) -> list:
    """n widgets, the four types in turn, placed at random over the grid field's (s, g) range."""
    rng = np.random.default_rng(0)
    kinds = ["box", "gaussian", "triangle_bands", "sine_bands"]
    widgets = []
    for k in range(n):
        w = dict(WIDGETS[kinds[k % 4]])
        if w["type"] == "box":
            w["s"] = sorted(rng.uniform(-0.2, 1.6, 2).tolist())
        elif w["type"] == "gaussian":
            w["center"] = [float(rng.uniform(0, 1.5)), float(rng.uniform(0, 3))]
        else:
            w["phase"] = float(rng.uniform(0, 0.1))
        widgets.append(w)
    return widgets


CASES = {
    "30 mixed widgets": (make_tf(mixed_widgets(30)), dataclasses.replace(OUTSIDE, width=24, height=18), "analytic"),
    "30 mixed widgets, paper, inside": (make_tf(mixed_widgets(30), emission="paper"),
                                        dataclasses.replace(INSIDE, width=16, height=12), "analytic"),
    "dense bands, inside": (make_tf([dict(WIDGETS["sine_bands"], period=0.005),
                                     dict(WIDGETS["triangle_bands"], period=0.004)]), INSIDE, "analytic"),
    "8 overlapping Gaussians, paper": (make_tf([dict(WIDGETS["gaussian"], center=[0.4 + 0.1 * k, 1.0 + 0.2 * k])
                                                for k in range(8)], emission="paper"), OUTSIDE, "analytic"),
    "one box, 256x192": (make_tf([WIDGETS["box"]]), dataclasses.replace(OUTSIDE, width=256, height=192), "analytic"),
    "approx, 100 parts, 4 widgets": (make_tf(list(WIDGETS.values())), OUTSIDE, "approx"),
    "1d, 256x192": (make_tf([WIDGETS["box"]], transfer1d=T1D), dataclasses.replace(OUTSIDE, width=256, height=192),
                    "1d"),
}


@pytest.fixture(scope="module")
def mesh():
    return grid_mesh(12)


@pytest.mark.parametrize("name", list(CASES))
def test_estimate_is_within_3x_of_the_render_time(mesh, name):
    tf, camera, mode = CASES[name]
    stats = RenderStats()
    clock = time.perf_counter()
    render_cpu(mesh, tf, camera, mode=mode, n_parts=100, stats=stats)
    measured = time.perf_counter() - clock
    assert stats.segments > 2 * limits.SAMPLE_FROM          # an estimate from samples
    assert stats.estimated_seconds <= 3 * max(measured, FLOOR), (stats.estimated_seconds, measured)
    assert stats.estimated_seconds >= max(measured, FLOOR) / 3 or measured < FLOOR, (stats.estimated_seconds, measured)
