"""Transfer-function editing in Blender, on every configured Blender: the trapezoid, tent and ramp
nodes and colour ramps (JSON round trip, knots through the operators, the engine's image against
the exact CPU reference), presets (shipped, fitted to the volume, saved and loaded back), the
histogram's zoom and log scale."""
from __future__ import annotations

import json

import numpy as np
import pytest

from bivar.core.camera import camera_from_dict
from bivar.core.render import image_error, render_cpu
from bivar.core.transfer import parse_transfer_function
from bivar.io.presets import shipped_presets

from cpu_reference import load_world_mesh, lox_folders
from harness import run_session


@pytest.fixture(scope="module")
def editing(built, blender, tmp_path_factory):
    samples, out, user = lox_folders(tmp_path_factory, f"tf_editing{blender}")
    run_session("session_tf_editing.py", built, samples, out, user=user, blender=blender)
    return json.loads((out / "session_tf_editing.json").read_text()), out


def test_extension_widget_nodes_round_trip(editing):
    result, out = editing
    assert {"BivarTrapezoidNode", "BivarTentNode", "BivarRampNode"} <= set(result["nodes"])
    # JSON -> tree -> JSON is the core's canonical document; tree -> JSON -> tree every property.
    source = json.loads((out / "extension_tf.json").read_text())
    assert result["exported"] == parse_transfer_function(source).to_dict()
    assert [w["type"] for w in result["exported"]["widgets"]] == ["trapezoid", "tent", "ramp", "box"]
    assert result["tree_round_trip"]
    assert result["ramp_axis_after_edit"] == "s"
    assert result["exported"]["widgets"][0]["color_ramp"] == source["widgets"][0]["color_ramp"]
    # Knots added to the box (s range [0.6, 0.8] of the data): its ends, then one more spacing.
    box = source["widgets"][3]
    lo, hi = box["s"]
    assert result["box_ramp"]["s"] == pytest.approx([lo, hi, 2 * hi - lo], rel=1e-6)
    assert result["box_ramp"]["rgb"] == [box["color"]] * 3
    assert result["box_ramp_off"] is False


def test_engine_draws_the_extension_widgets_as_the_cpu_reference(editing):
    result, out = editing
    image = np.load(out / "extension.npy")
    reference = render_cpu(load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(result["tf"]),
                           camera_from_dict(result["camera"]))
    assert reference[..., 3].max() > 0.5   # the widgets show
    error = image_error(image, reference)
    print(f"\nextension widgets: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e}")
    assert error["rmse"] < 5e-6 and error["max_abs"] < 1e-4, error   # the GL tolerance of the other widgets


def test_histogram_log_scale_and_zoom(editing):
    result, _ = editing
    assert result["histogram_error"] is None
    hist = result["histogram"]
    assert hist["log_differs"] and hist["lit_log"] > 2 * hist["lit_linear"] > 0
    zoom, (s_lo, s_hi) = result["zoom"], result["data"]["s"]
    span = s_hi - s_lo
    # Fit Widgets: the union of the widgets' boxes (s from 0.1 to 0.95 of the range), 5% wider.
    assert zoom["s"] == pytest.approx([s_lo + span * (0.1 - 0.0425), s_lo + span * (0.95 + 0.0425)], rel=1e-5)
    assert zoom["window"][0] == pytest.approx(zoom["s"]) and zoom["picture_changed"]
    assert zoom["bad_window_error"].startswith("histogram s range: lo ")
    assert zoom["reset"] == [[0.0, 0.0], 0.0, 0.0] and zoom["reset_picture_equal"]


def test_presets_fit_the_volume_and_save_and_load(editing):
    result, _ = editing
    assert result["shipped"] == sorted(shipped_presets())
    assert all(v is True for v in result["preset_loaded"].values()), result["preset_loaded"]
    assert result["preset_tree_is_the_object_tree"]
    assert result["user_presets"] == ["My Extension TF"]
    # Saved relative to the volume and loaded back onto it: the same transfer function (float32 nodes).
    back, source = result["user_preset_back"], result["tf"]
    assert [w["type"] for w in back["widgets"]] == [w["type"] for w in source["widgets"]]
    for got, want in zip(back["widgets"], source["widgets"]):
        flat = {**want, **{f"color_ramp.{k}": v for k, v in want.get("color_ramp", {}).items()}}
        got = {**got, **{f"color_ramp.{k}": v for k, v in got.get("color_ramp", {}).items()}}
        for key, value in flat.items():
            if key not in ("type", "color_ramp") and not isinstance(value, str):
                assert np.allclose(got[key], value, rtol=1e-6, atol=1e-6 * abs(result["data"]["s"][1])), key
    assert "no preset named 'no such preset'" in result["unknown_preset_error"]
