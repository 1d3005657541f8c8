"""The GL pass's ``1d`` mode against the exact CPU reference where the 1D
transfer function has steps.

A step is written as two knots closer than float32 resolves: equal once
uploaded (0.5 and 0.5 + 1e-9), or distinct but crossed at parameters that
round to the same float32 ``t`` (0 and 1e-8 on a segment whose ``s`` runs
over tens of units). The shader used to take the first knot of such a tie as
the end of one piece and skip the rest, so the next piece started from the
value *before* the step: a whole step of opacity lost or gained per segment
(measured max abs 0.20-0.37 below). Ties now end the piece at the first knot
crossed and start the next at the last one, and the segment's ends take the
transfer function's limit from inside the segment (addon/shaders/integrate.glsl,
MODE_1D).

The LOx views lie in the plane y = 0 of the post's non-conforming seam (the
two halves split the seam's quads along different diagonals, so no face is
shared there and MPVO has no arc across it): rays from there never cross the
seam, so these checks measure the integration, not the visibility order.
From the sample camera the order across the seam costs up to 1.2e-4 in 1d
mode at 512^2 whatever the shader does.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.render import image_error, render_cpu
from bivar.core.tetrahedralize import freudenthal_structured
from bivar.core.transfer import parse_transfer_function
from support import SAMPLES



def noisy_mesh(n=8, amplitude=1.0, seed=0):
    """Unit cube, n^3 Freudenthal grid, random vertex values around 0.5: segments
    cross knots in both directions and at every angle."""
    axis = np.linspace(0.0, 1.0, n + 1)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    p = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    s = 0.5 + amplitude * (np.random.default_rng(seed).random(len(p)) - 0.5)
    return build_mesh(p, freudenthal_structured((n + 1,) * 3, p), s, scalar_name="f")


def tf1d(s, rgba):
    return parse_transfer_function({"format": "bivar-tf/1", "widgets": [],
                                    "transfer1d": {"s": list(s), "rgba": rgba}})


CAMERA = Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=64, height=64)
RED0, RED, BLUE = [1, 0, 0, 0], [1, 0, 0, 0.1], [0, 0, 1, 4]

# name: (field amplitude, knots, rgba); measured max abs before / after the fix
CASES = {
    # 0.5 + 1e-9 is 0.5 in float32: 0.37 / 1.0e-5
    "knots-equal-in-float32": (1.0, [0, 0.5, 0.5 + 1e-9, 1], [RED0, RED0, BLUE, BLUE]),
    # distinct in float32, but (k - sf) / ds rounds to the same t: 0.30 / 9e-6
    "crossings-tie": (20.0, [-20, 0, 1e-8, 20], [RED0, RED0, BLUE, BLUE]),
    # three knots at one float32 value (a spike inside a step) and a second step: 0.24 / 1.0e-5
    "three-tied-knots": (1.0, [0, 0.4, 0.4 + 1e-9, 0.4 + 2e-9, 0.7, 0.7 + 1e-9, 1],
                         [RED, RED, [0, 1, 0, 6], [0, 0, 1, 0.5], [0, 0, 1, 0.5], [1, 1, 1, 3], [1, 1, 1, 3]]),
    # control, no step: 3.3e-6 before and after
    "smooth": (1.0, [0.0, 0.5, 1.0], [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_1d_steps_synthetic(gl, case):
    amplitude, knots, rgba = CASES[case]
    mesh = noisy_mesh(amplitude=amplitude)
    t = tf1d(knots, rgba)
    ref = render_cpu(mesh, t, CAMERA, mode="1d")
    assert ref[..., 3].max() > 0.5  # the case shows something
    img = gl.GLRenderer(mesh).render(t, CAMERA, mode="1d")
    err = image_error(img, ref)
    assert err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, err


@pytest.fixture(scope="module")
def lox(gl):
    from bivar.io.readers import read_mesh

    return read_mesh(SAMPLES / "lox_post" / "post_tets.vtu")


def lox_tf(step: bool):
    d = json.loads((SAMPLES / "lox_tf.json").read_text())
    if step:
        d["transfer1d"] = {"s": [0.35, 0.7, 0.7 + 1e-9, 1.2, 1.65],
                           "rgba": [[0, 0, 0, 0], [0.2, 0.55, 1.0, 0.3], [1.0, 0.8, 0.3, 2.5],
                                    [1.0, 0.5, 0.2, 2.0], [1, 1, 1, 0]]}
    return parse_transfer_function(d)


# Cameras in the seam plane y = 0 (an even width keeps every pixel ray off it).
LOX_VIEWS = {
    "top": Camera([0.3, 0.0, 7.0], [0.0, 0.0, 0.5], [1, 0, 0], fov_y=45.0, width=64, height=64),
    "side": Camera([-8.0, 0.0, 4.0], [0.0, 0.0, 0.5], [0, 0, 1], fov_y=40.0, width=64, height=64),
}


@pytest.mark.parametrize("step", [False, True], ids=["sample-tf", "with-step"])
@pytest.mark.parametrize("view", list(LOX_VIEWS))
def test_1d_lox(gl, lox, view, step):
    camera, t = LOX_VIEWS[view], lox_tf(step)
    ref = render_cpu(lox, t, camera, mode="1d")
    img = gl.render_gl(lox, t, camera, mode="1d")
    err = image_error(img, ref)
    # measured at 64^2 (top / side): sample TF 1.9e-6 / 8.5e-6 before and after;
    # with the step 2.9e-6 / 1.1e-5 (before the fix 0.20 / 0.26); RMSE <= 3e-7
    assert err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, err



def test_seam_arcs_order_the_lox_post_exactly(gl, lox):
    """The post's seam (y = 0: duplicated points, quads split along other diagonals) gets adjacency arcs.

    Without them MPVO has no arc across the seam and the sample view is off
    by 1.24e-4 max abs in 1d mode at 512^2 (3.8e-5 with them; 128^2 here).
    """
    import dataclasses

    from bivar.io.documents import load_camera
    from bivar.core.visibility import cell_adjacency
    from bivar.plan import prepare_cells

    table = prepare_cells(lox)
    shared = cell_adjacency(lox)
    assert len(table.adjacency.a) - len(shared.a) == 280           # arcs across the seam
    seam = table.adjacency.anchor[len(shared.a):]
    assert np.abs(seam[:, 1]).max() < 1e-9                          # all in the plane y = 0
    camera = dataclasses.replace(load_camera(SAMPLES / "lox_camera.json"), width=128, height=128)
    t = lox_tf(False)
    err = image_error(gl.render_gl(lox, t, camera, mode="1d"), render_cpu(lox, t, camera, mode="1d"))
    assert err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, err
