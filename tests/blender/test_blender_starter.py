"""The one-click start in Blender (`bivar.blender.ops_starter`): starter transfer function and camera framing,
on every Blender of the matrix."""
import json
import shutil

import pytest

from harness import run_session
from support import ROOT


@pytest.fixture(scope="module")
def starter(built, blender, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"starter-{blender}")
    samples = base / "samples"
    shutil.copytree(ROOT / "samples" / "lox_post", samples / "lox_post")
    shutil.copy(ROOT / "samples" / "lox_tf.json", samples / "lox_tf.json")
    run_session("session_starter.py", built, samples, base, user=base / "user", blender=blender)
    return json.loads((base / "session_starter.json").read_text())


def test_import_and_operator_give_the_starter_transfer_function(starter):
    assert starter["imported_widgets"] and set(starter["imported_widgets"]) == {"gaussian"}
    shipped = [w["type"] for w in json.loads((ROOT / "samples" / "lox_tf.json").read_text())["widgets"]]
    assert starter["edited_widgets"] == shipped != starter["imported_widgets"]   # an edit to undo
    assert starter["starter_widgets"] == starter["imported_widgets"]  # the operator puts the starter back


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_frame_camera_shows_the_whole_volume_and_fills_the_frame(starter, kind):
    case = starter["cases"][kind]
    # Blender's float32 matrices: the NDC of a vertex is good to ~1e-6; the fit puts the extreme at 0.9.
    assert max(case["ndc_max"]) == pytest.approx(0.9, abs=1e-4)
    assert all(v <= 0.9 + 1e-4 for v in case["ndc_max"])
    assert case["w_min"] > 0                    # every vertex in front of the camera
    assert case["alpha_max"] > 0.05             # the volume is in the picture ...
    assert case["alpha_edges"] < 1e-3           # ... and not cut off at the frame
