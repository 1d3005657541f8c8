"""Method Auto's cost model in Blender (`bivar.blender.calibration`, `GPUPass.choose`): the same features and
fit as the moderngl backend's (`bivar.plan.calibrate`), timed with Blender's gpu module and kept per
Blender and GPU.

On every Blender (session_cost_model.py "choice", no timing): auto without a kept model draws by the
cells-per-pixel rule and says how to fit one; with a kept model it takes the path the model predicts
faster and records both predictions; a frame far from its prediction says so; an F12 render records
its bands' predicted time beside the measured one; the viewport's tiles keep the preview's path.

On the default Blender, alone on the machine (mark timing, as tests/gl/test_gl_cost_model.py):
`bpy.ops.bivar.calibrate()` in background mode, before anything made the GPU context, keeps a model
that predicts frames unlike its scenes within 3x (12 widgets, dense bands with the camera inside,
every widget type at a bigger image; every mode on both paths, after two frames at another camera),
and the Blunt Fin sample's first frames from the calibration alone. Frames faster than FLOOR_MS
compare against it (timer and driver noise at that size).
"""
from __future__ import annotations

import json
import shutil

import pytest

from harness import run_session
from support import COST_FLOOR_MS as FLOOR_MS, COST_SCENES as SCENES, ROOT, SAMPLES, T1D, WIDGETS



def _session(built, tmp_path_factory, part, blender=None):
    base = tmp_path_factory.mktemp(f"cost_{part}")
    samples, out, user = base / "samples", base / "out", base / "user"
    shutil.copytree(ROOT / "samples" / "lox_post", samples / "lox_post")
    for name in ("lox_tf.json", "bluntfin_tf.json", "bluntfin_camera.json"):
        shutil.copy(SAMPLES / name, samples / name)
    if part == "timing":
        shutil.copytree(SAMPLES / "bluntfin", samples / "bluntfin")
    out.mkdir()
    user.mkdir()
    cases = base / "cases.json"
    cases.write_text(json.dumps({"tf": {"format": "bivar-tf/1", "widgets": [WIDGETS["gaussian"], WIDGETS["box"]]},
                                 "scenes": SCENES, "t1d": T1D}))
    run_session("session_cost_model.py", built, cases, samples, out, part, user=user, blender=blender,
                timeout=900)
    info = json.loads((out / f"session_cost_model_{part}.json").read_text())
    return info, user / "bivar-cache"


@pytest.fixture(scope="module")
def choice(built, blender, tmp_path_factory):
    return _session(built, tmp_path_factory, "choice", blender)


def test_auto_without_a_kept_model_says_how_to_fit_one(choice):
    info, _ = choice
    entry = info["unfitted"]
    assert entry["reason"].startswith("auto: ") and "per pixel" in entry["reason"]
    assert "no cost model is kept for this GPU yet" in entry["reason"] and "bpy.ops.bivar.calibrate()" in entry["reason"]
    assert entry["predicted"] == {} and entry["predicted_ms"] == 0.0
    assert info["kept_path"].startswith(str(choice[1]))   # under the session's own BIVAR_CACHE_DIR


@pytest.mark.parametrize("case, faster", [("pt ahead", "pt"), ("rays ahead", "rays")])
def test_auto_takes_the_faster_prediction_of_the_kept_model(choice, case, faster):
    entry = choice[0][case]
    assert set(entry["predicted"]) == {"pt", "rays"}
    assert entry["method"] == faster and "cost model fitted on this machine" in entry["reason"]
    assert entry["predicted_ms"] == entry["predicted"][faster] == pytest.approx(5.0, rel=0.01)


def test_a_frame_far_from_its_prediction_says_so(choice):
    entry = choice[0]["stale"]   # a model that predicts 1000 s for every frame
    assert entry["frame_ms"] / entry["predicted_ms"] < 1 / 3
    assert "x the cost model's" in entry["reason"] and "bpy.ops.bivar.calibrate()" in entry["reason"]


def test_a_render_records_its_predicted_time(choice):
    record = choice[0]["render_record"]
    assert record["where"] == "render" and record["method"] == "rays" and "predicted" in record["method_reason"]
    assert record["predicted_ms"] >= 5.0   # 5 ms a band, at least one band


def test_viewport_tiles_take_the_path_auto_took_for_the_preview(choice):
    """One choice a view: the refinement's tiles are drawn on the preview's path, not chosen again per tile
    (with a cost model, a choice costs the features: 5-10 ms of every tile on the Blunt Fin)."""
    viewport = choice[0]["viewport"]
    assert viewport["states"][-1] == "complete" and len(viewport["states"]) > 2, viewport["states"]
    (preview, asked, drawn), *tiles = viewport["asked"]
    assert preview and asked == "auto" and drawn in ("pt", "rays")
    assert len(tiles) >= 2 and all(not p and a == drawn == d for p, a, d in tiles), viewport["asked"]
    assert viewport["reason"].startswith("auto: ")   # the preview's, not a tile's "asked for"


@pytest.mark.timing
def test_calibration_predicts_frames_within_3x(built, tmp_path_factory):
    info, cache = _session(built, tmp_path_factory, "timing")
    assert info["calibrate"] == ["FINISHED"] and info["kept"]
    assert len(list(cache.rglob("gl_cost_*.json"))) == 1
    checked = 0
    for entry in info["scenes"] + info["bluntfin"]:
        if max(entry["measured"], entry["predicted"]) > FLOOR_MS:
            checked += 1
            assert 1 / 3 <= entry["predicted"] / max(entry["measured"], FLOOR_MS) <= 3, entry
    assert checked >= 12, info["scenes"] + info["bluntfin"]   # most frames were measured above the floor
