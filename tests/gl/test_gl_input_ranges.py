"""The GL pass and input at the edges of float32: refused by name before drawing (the pass used to
report such input as "non-finite pixels (a driver or shader fault)"), and 1d mode exact at small
optical depth (1 - (F + B) cancelled in float32 below tau ~ 1e-7)."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.errors import CostError, NumericRangeError
from bivar.core.render import render_cpu
from support import grid_mesh, make_tf

CAMERA = Camera([2.4, -1.6, 1.8], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=24, height=20)
GAUSS = {"type": "gaussian", "center": [0.8, 1.0], "sigma": [0.2, 0.5], "color": [0.2, 0.6, 1], "opacity": 3.0}


@pytest.fixture(scope="module")
def mesh():
    return grid_mesh(4)


@pytest.mark.parametrize("tf, message", [
    (make_tf([dict(GAUSS, sigma=[1e-17, 0.5])]), r"widgets\[0\]\.sigma\[0\] = 1e-17 .* the gl backend's floats"),
    (make_tf([dict(GAUSS, color=[1e35, 1, 1])]), r"colours up to 1e\+35 .* beyond float32 images"),
    (make_tf([GAUSS], unit_distance=1e-32), r"optical depths of .* beyond the gl backend's 1e\+30"),
    (make_tf([{"type": "sine_bands", "s": [0, 2], "g": [0, 9], "period": 0.2, "phase": 1e7, "color": [1, 1, 1],
               "opacity": 1}]), r"widgets\[0\]\.phase = 1e\+07 is 5e\+07 periods from 0: .* on the gl backend"),
])
def test_input_beyond_float32_is_named_before_drawing(gl, mesh, tf, message):
    with pytest.raises(NumericRangeError, match=message):
        gl.render_gl(mesh, tf, CAMERA)


def test_image_beyond_memory_is_refused_before_the_framebuffer(gl, mesh):
    huge = Camera(CAMERA.position, CAMERA.target, CAMERA.up, fov_y=40.0, width=1 << 20, height=1 << 20)
    with pytest.raises(CostError, match=r"image on the gl backend would need about .* of memory"):
        gl.render_gl(mesh, make_tf([GAUSS]), huge)


@pytest.mark.parametrize("unit_distance", [1e6, 1e12])
def test_1d_colour_exact_at_small_optical_depth(gl, mesh, unit_distance):
    """Colour relative to the tiny image itself: by parts, C was all rounding (relative error ~1)
    at tau ~ 1e-12, and ~1e-2 at 1e-6. (Alpha is the pass's 1 - exp(-tau), 1e-4 relative at 1e-12.)"""
    tf = make_tf([], unit_distance=unit_distance,
                 transfer1d={"s": [0, 1, 2], "rgba": [[0.2, 0, 0, 0.5], [1, 0.5, 0.2, 3], [0.2, 0.5, 1, 1]]})
    reference = render_cpu(mesh, tf, CAMERA, mode="1d").astype(np.float64)[..., :3]
    image = gl.render_gl(mesh, tf, CAMERA, mode="1d").astype(np.float64)[..., :3]
    scale = reference.max()
    assert 0 < scale < 1e-4
    assert np.abs(image - reference).max() < 2e-5 * scale
