"""Render settings an artist expects to work (issue 16), on every Blender of the matrix:
Esc at every stage of a render, lens shift, Unit Distance under object scale, view layers, stereo.

`session_settings.py` renders the LOX sample at 48x40 through the installed extension's engine and
logs the camera the engine drew each image with (`View.to_camera`, lens shift included). Images are
compared with the exact CPU reference `render_cpu` for those cameras; the tolerances are
test_blender_render's for the analytic mode (measured 3.7e-7 RMSE / 8.5e-6 max, about 10x headroom).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from bivar.core.camera import camera_from_dict
from bivar.core.render import image_error, render_cpu
from bivar.core.transfer import parse_transfer_function

from cpu_reference import load_world_mesh, lox_folders
from harness import run_session

RMSE, MAX_ABS = 5e-6, 1e-4


@pytest.fixture(scope="module")
def settings(built, blender, tmp_path_factory):
    samples, out, user = lox_folders(tmp_path_factory, f"settings{blender}")
    proc = run_session("session_settings.py", built, samples, out, user=user, blender=blender)
    (out / "stdout.txt").write_text(proc.stdout)
    return out, json.loads((out / "session_settings.json").read_text())


def reference(out, info, camera, mesh="world_mesh", tf=None):
    return render_cpu(load_world_mesh(out / f"{mesh}.npz"), parse_transfer_function(tf or info["tf"]),
                      camera_from_dict(camera))


def check(image, expected, what):
    assert expected[..., 3].max() > 0.5, what   # something substantial is on screen
    error = image_error(image, expected)
    print(f"\n{what}: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e}")
    assert error["rmse"] < RMSE and error["max_abs"] < MAX_ABS, (what, error)


# Fixed bands of 10 rows at 48x40: 4 checks while a view is drawn, one before the Depth pass is
# written, one before Combined (6 per view); the last case stops in the second layer's right eye.
CANCEL_CALLS = {"before": 1, "during_volume": 3, "before_depth_write": 5, "between_pass_writes": 6,
                "interrupt": 3, "second_layer_right_eye": 20}


@pytest.mark.parametrize("stage", sorted(CANCEL_CALLS))
def test_cancel_at_any_stage_saves_nothing_and_exits_cleanly(settings, stage):
    """The session exits 0 (the harness checks it); each cancel is an error report naming it, and
    Blender saves no file (stereo would save name_L and name_R)."""
    out, info = settings
    case = info["cancel"][stage]
    how = "interrupted" if stage == "interrupt" else "Esc"
    assert f"render cancelled ({how})" in case["outcome"]
    assert case["calls"] == CANCEL_CALLS[stage]   # it stopped at the first check that said so
    assert case["files"] == []


def test_renders_after_cancels_are_whole(settings):
    out, _ = settings
    assert np.array_equal(np.load(out / "after_cancels.npy"), np.load(out / "base.npy"))


@pytest.mark.parametrize("name", ["shift", "shift_ortho"])
def test_lens_shift_matches_cpu_reference(settings, name):
    out, info = settings
    camera = info["cameras"][name]
    # Blender's shift is in units of the larger side (48 px wide): shift_x 0.13 is 0.13 widths,
    # shift_y -0.07 is -0.07 * 48 / 40 heights.
    assert camera["shift"] == pytest.approx([0.13, -0.07 * 48 / 40], rel=1e-6)
    image = np.load(out / f"{name}.npy")
    check(image, reference(out, info, camera), name)
    if name == "shift":
        assert image_error(image, np.load(out / "base.npy"))["max_abs"] > 0.1   # the shift moved the image


def test_unit_distance_is_in_world_units(settings):
    """Scaling the object (and the camera's distance) by 2 keeps the picture only with twice the
    Unit Distance: it counts world length, as Cycles' volume density does."""
    out, info = settings
    base, scaled, scaled_unit = (np.load(out / f"{k}.npy") for k in ("base", "scaled", "scaled_unit"))
    assert image_error(scaled_unit, base)["max_abs"] < MAX_ABS
    assert scaled[..., 3].mean() > base[..., 3].mean() + 0.02      # the same Unit Distance: denser
    check(scaled, reference(out, info, info["cameras"]["scaled"], mesh="world_mesh_scaled"), "scaled object")


def test_every_view_layer_renders_and_exclusion_is_honoured(settings):
    out, _ = settings
    base = np.load(out / "base.npy")
    assert np.array_equal(np.load(out / "layer_ViewLayer.npy"), base)
    assert np.array_equal(np.load(out / "layer_Second.npy"), base)       # not an empty second layer
    assert not np.load(out / "layer_Excluded.npy").any()                # its collection excluded


def test_stereo_renders_each_eye_with_its_camera(settings):
    out, info = settings
    assert info["stereo_files"] == ["stereo_L.exr", "stereo_R.exr"]
    cams = info["stereo_cameras"]
    assert sorted(cams) == ["left", "right"]
    left, right = (np.asarray(cams[k]["position"]) for k in ("left", "right"))
    assert np.linalg.norm(left - right) == pytest.approx(0.4, rel=1e-5)    # the interocular distance
    # Off-axis: the eyes' frames are shifted apart (with the default pivot, the left eye is the camera).
    shifts = [cams[k].get("shift", [0.0, 0.0])[0] for k in ("left", "right")]
    assert abs(shifts[0] - shifts[1]) > 0.01
    images = {}
    for eye, suffix in (("left", "L"), ("right", "R")):
        images[eye] = np.load(out / f"stereo_{suffix}.npy")
        check(images[eye], reference(out, info, cams[eye]), f"{eye} eye")
    assert image_error(images["left"], images["right"])["max_abs"] > 0.05


def test_viewport_draws_a_shifted_camera(settings):
    """The viewport's drawing function with the camera's off-centre window matrix: the engine's image."""
    out, _ = settings
    assert image_error(np.load(out / "viewport_shift.npy"), np.load(out / "shift.npy"))["max_abs"] < 1e-6


def test_composite_toggle_never_draws_a_volume_twice(settings):
    """Switching engines with the composite on and off: each render draws the volume once (none in
    Workbench without the composite), and the picture is the volume over the surfaces once."""
    out, info = settings
    steps = {s["name"]: s for s in info["switch"]}
    expected = {"switch_bivar": 1, "switch_workbench": 0, "switch_composite": 1, "switch_bivar_composited": 1,
                "switch_back": 1, "switch_removed": 0, "switch_bivar_removed": 1}
    assert {k: steps[k]["volumes"] for k in expected} == expected
    assert [steps[k]["composite_on"] for k in expected] == [False, False, True, True, True, False, False]
    assert steps["switch_composite"]["action"] == ["FINISHED"] and steps["switch_removed"]["action"] == ["FINISHED"]
    assert steps["switch_removed"]["scenes"] == steps["switch_bivar"]["scenes"]   # the companion is gone
    image = {k: np.load(out / f"{k}.npy") for k in expected}
    volume, surfaces = image["switch_bivar"], image["switch_workbench"]
    assert image_error(volume, np.load(out / "shift.npy"))["max_abs"] < 1e-6      # the shifted camera
    over = volume + (1.0 - volume[..., 3:]) * surfaces
    assert image_error(image["switch_composite"], over)["max_abs"] < 1e-5          # exact with a lens shift
    assert image_error(image["switch_back"], over)["max_abs"] < 1e-5
    assert image_error(image["switch_bivar_composited"], volume)["max_abs"] < 1e-6  # not twice
    assert image_error(image["switch_removed"], surfaces)["max_abs"] < 1e-6         # undone
    assert image_error(image["switch_bivar_removed"], volume)["max_abs"] < 1e-6


def test_world_colour_from_its_nodes_or_a_warning_with_the_fallback(settings):
    out, info = settings
    base = np.load(out / "after_cancels.npy")
    for name, rgb in (("world_texture", (0.1, 0.2, 0.3)), ("world_rgb", (1.0, 0.5, 0.25))):
        expected = base.copy()
        expected[..., :3] += (1.0 - base[..., 3:]) * np.array(rgb, np.float32)
        expected[..., 3] = 1.0
        assert image_error(np.load(out / f"{name}.npy"), expected)["max_abs"] < 1e-6, name
    [warning] = info["warnings_texture"]
    assert "'Sky world'" in warning and "viewport colour (0.1, 0.2, 0.3)" in warning
    assert info["warnings_rgb"] == []


def test_motion_blur_and_depth_of_field_are_never_silent(settings):
    out, info = settings
    blur, dof = info["warnings_blur_dof"]
    assert "motion blur is not drawn" in blur and "depth of field of camera 'cam' is not drawn" in dof
    rendered = (out / "stdout.txt").read_text().split("render with blur and DOF:")[1]
    assert blur in rendered and dof in rendered    # the render reported them
    assert np.array_equal(np.load(out / "blur_dof.npy"), np.load(out / "after_cancels.npy"))


@pytest.mark.parametrize("label, why", [("glass", "transmission"), ("alpha", "Eevee blended render method")])
def test_see_through_surfaces_keep_the_volume_and_are_named(settings, label, why):
    out, info = settings
    [warning] = info["panes"][label]
    assert f"'Pane' (material '{label} material': {why}) does not hide the volume" in warning
    rendered = (out / "stdout.txt").read_text().split(f"render with the {label} pane:")[1]
    assert warning in rendered.split("render with the")[0]    # the render reported it
    assert np.array_equal(np.load(out / f"pane_{label}.npy"), np.load(out / "after_cancels.npy"))


def test_an_opaque_pane_hides_the_volume(settings):
    out, info = settings
    assert info["panes"]["opaque"] == []
    assert np.load(out / "after_cancels.npy")[..., 3].max() > 0.5 and not np.load(out / "pane_opaque.npy").any()


def test_volume_emission_and_object_index_passes(settings):
    """Over an opaque World: the Volume pass is the volume alone (the transparent-film image), Emit
    its colour, IndexOB the Pass Index (7) where the volume is seen (alpha >= 1/255), 0 elsewhere."""
    out, info = settings
    base = np.load(out / "base.npy")
    assert image_error(np.load(out / "pass_Volume.npy"), base)["max_abs"] < 1e-6
    assert image_error(np.load(out / "pass_Emit.npy")[..., :3], base[..., :3])["max_abs"] < 1e-6
    index = np.load(out / "pass_IndexOB.npy")[..., 0]
    seen = base[..., 3] >= 1.0 / 255.0
    assert seen.mean() > 0.2 and (~seen).any()
    assert np.array_equal(index, np.where(seen, 7.0, 0.0).astype(np.float32))


def test_holdout_and_indirect_only_collections(settings):
    out, info = settings
    base = np.load(out / "base.npy")
    world = np.array(info["world_background"], np.float32)
    held = np.load(out / "holdout.npy")
    expected = np.concatenate([(1.0 - base[..., 3:]) * world, 1.0 - base[..., 3:]], axis=-1)
    assert base[..., 3].max() > 0.5 and image_error(held, expected)["max_abs"] < 1e-6
    background = np.broadcast_to(np.append(world, 1.0).astype(np.float32), base.shape)
    assert image_error(np.load(out / "indirect_only.npy"), background)["max_abs"] < 1e-6
