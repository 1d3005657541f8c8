"""The GL backend's cost model (`bivar.plan.cost`, fitted by `bivar.gl.calibrate` to frames timed
on this machine) against the frames' measured times, over scenes unlike the calibration's: many
widgets, dense bands, a bigger image, a camera inside, every mode, both paths.

A frame is predicted from its features (drawn cells, Cauchy's estimate of their fragments, the
walk's visits, covered pixels, boundary faces, the work per segment) with coefficients fitted on
small grids, scaled by what the variant's (mesh, transfer function, mode, path) earlier frames
taught it: here two frames at the scene's camera, then the checked frame at another camera and
a 1.4x larger image, predicted before it is drawn. The measured time is the faster of two
renders (a shared machine's load spikes only ever slow a frame). Frames faster than FLOOR_MS
compare against it (timer and driver noise at that size).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bivar.core.camera import orbit_camera
from bivar.plan import FrameStats
from support import COST_FLOOR_MS as FLOOR_MS, COST_SCENES as SCENES, SAMPLES, T1D, WIDGETS, grid_mesh, make_tf

pytestmark = pytest.mark.timing   # alone, never beside other tests (pyproject.toml markers)



@pytest.fixture(scope="module")
def model(gl):
    from bivar.gl import GLRenderer
    from bivar.gl.calibrate import shared_model

    return shared_model(GLRenderer)


def measured_ms(renderer, tf, camera, **options) -> float:
    best = np.inf
    for _ in range(2):
        stats = FrameStats()
        renderer.render(tf, camera, stats=stats, **options)
        best = min(best, 1e3 * stats.frame)
    return best


@pytest.mark.parametrize("scene", list(SCENES))
def test_predictions_are_within_3x(gl, model, scene):
    from bivar.plan.calibrate import scene_camera

    n, size, widgets, where = SCENES[scene]
    renderer = gl.GLRenderer(grid_mesh(n))
    renderer.cost_model = model
    tf = make_tf(widgets, transfer1d=T1D)
    camera = scene_camera(where, size)
    view = dataclasses.replace(orbit_camera(camera, 6.0), width=int(1.4 * size), height=int(1.4 * size))
    misses = []
    for mode, options in (("analytic", {}), ("approx", {"approx_error": 0.05}), ("1d", {})):
        for method in ("pt", "rays"):
            for _ in range(2):   # compilation, then a frame to learn from
                renderer.render(tf, camera, method=method, mode=mode, **options)
            predicted = renderer.predict(tf, view, method=method, mode=mode, **options)
            measured = measured_ms(renderer, tf, view, method=method, mode=mode, **options)
            if max(measured, predicted) > FLOOR_MS:
                misses.append((mode, options, method, round(predicted), round(measured)))
                assert 1 / 3 <= predicted / max(measured, FLOOR_MS) <= 3, misses[-1]
    assert misses   # something was measured above the floor
    renderer.release()


def test_auto_takes_the_faster_prediction_and_records_both(gl, model):
    renderer = gl.GLRenderer(grid_mesh(12))
    renderer.cost_model = model
    renderer.learn_from_frames = False   # each frame a cold prediction (test_plan.py: what later frames learn)
    tf = make_tf([WIDGETS["gaussian"], WIDGETS["sine_bands"]])
    from bivar.plan.calibrate import scene_camera

    for size in (24, 160):
        stats = FrameStats()
        renderer.render(tf, scene_camera("outside", size), method="auto", stats=stats)
        assert set(stats.predicted) == {"pt", "rays"}
        faster = min(stats.predicted, key=stats.predicted.get)
        assert stats.method == faster and "predicted" in stats.method_reason
        assert stats.predicted_ms == stats.predicted[faster] and stats.as_ms()["predicted_ms"] == stats.predicted_ms
    renderer.release()


def test_a_frame_far_from_its_prediction_says_so(gl, model):
    """A kept model fitted under other conditions (here: every coefficient a thousandth) predicts far too
    little; the frame's reason says by how much and how to refit, and says nothing within 3x."""
    from bivar.plan.calibrate import scene_camera
    from bivar.plan.cost import CostModel

    renderer = gl.GLRenderer(grid_mesh(12))
    renderer.learn_from_frames = False
    tf = make_tf([WIDGETS["gaussian"], WIDGETS["sine_bands"]])
    for coefficients, stale in (({k: c / 1000.0 for k, c in model.coefficients.items()}, True),
                                (model.coefficients, None)):
        renderer.cost_model = CostModel(coefficients)
        stats = FrameStats()
        renderer.render(tf, scene_camera("outside", 160), method="auto", stats=stats)
        ratio = 1e3 * stats.frame / stats.predicted_ms
        noted = "x the cost model's" in stats.method_reason and "bivar doctor --calibrate" in stats.method_reason
        assert noted == (not 1 / 3 <= ratio <= 3), (ratio, stats.method_reason)
        if stale:
            assert noted, (ratio, stats.method_reason)
    renderer.release()


def test_a_first_frame_of_a_real_mesh_is_predicted_within_3x(gl, model):
    """Nothing to learn from: the first frame of the Blunt Fin sample (224,874 cells, anisotropic,
    non-convex; the calibration's grids have at most 162k cells) at 256x256 with its own transfer
    function, every mode on both paths, as auto's first choice sees it. Measured here: 0.79-1.42
    (predicted / measured); the model fitted to Cauchy's visit estimates, before, 0.28 on rays 1d."""
    from bivar.io.documents import load_camera, load_transfer_function
    from bivar.io.readers import read_mesh

    mesh = read_mesh(SAMPLES / "bluntfin" / "bluntfin_tets.vtu")
    tf = load_transfer_function(SAMPLES / "bluntfin_tf.json")
    camera = dataclasses.replace(load_camera(SAMPLES / "bluntfin_camera.json"), width=256, height=256)
    renderer = gl.GLRenderer(mesh)
    renderer.cost_model = model
    renderer.learn_from_frames = False
    for mode, options in (("analytic", {}), ("approx", {"approx_error": 0.05}), ("1d", {})):
        for method in ("pt", "rays"):
            renderer.render(tf, camera, method=method, mode=mode, **options)   # compilation
            predicted = renderer.predict(tf, camera, method=method, mode=mode, **options)
            measured = measured_ms(renderer, tf, camera, method=method, mode=mode, **options)
            assert 1 / 3 <= predicted / max(measured, FLOOR_MS) <= 3, (mode, method, round(predicted), round(measured))
    renderer.release()
