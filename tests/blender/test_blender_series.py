"""Time series in Blender (issue 17) on every Blender of the matrix: a .pvd imported as one object whose step
follows the frame (offset, speed, held at the ends), each frame rendering as its step's own file, the scalar
changed after import, a bad collection creating nothing, the saved .blend moved with its series and reopened
('//' paths) rendering the same animation, and steps loaded on a worker thread while the frame changes
(renders waiting for theirs)."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import series_samples as ss
from harness import run_session


@pytest.fixture(scope="module")
def series_sessions(built, blender, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"series{blender}")
    folder, out, user = base / "data", base / "out", base / "user"
    for path in (folder, out, user):
        path.mkdir()
    ss.write_pvd(folder)
    run_session("session_series.py", built, folder, out, user=user, blender=blender)
    background = base / "background"
    shutil.copytree(folder, background)
    run_session("session_series_background.py", background, out, user=user, blender=blender)
    moved = base / "moved"
    shutil.move(str(folder), str(moved))
    run_session("session_series_reload.py", moved, out, user=user, blender=blender)
    return (json.loads((out / "session_series.json").read_text()),
            json.loads((out / "session_series_reload.json").read_text()), out,
            json.loads((out / "session_series_background.json").read_text()))


def test_one_object_whose_step_follows_the_frame(series_sessions):
    first, *_ = series_sessions
    obj = first["object"]
    assert obj["objects"] == 1 and obj["n_steps"] == 3 and obj["times"] == list(ss.TIMES)
    assert obj["source"] == "//series.pvd"
    np.testing.assert_allclose(obj["histogram_s_range"], (ss.s_range(0)[0], ss.s_range(1.25)[1]), rtol=1e-6)
    # The starter transfer function is made over the ranges of all steps (s, and g up to the largest of
    # any step), not the first step's own: the same widgets mean the same at every step.
    from bivar.core.starter import starter_transfer_function
    from bivar.io.grid import grid_to_mesh
    s_lo, s_hi = ss.s_range(0)[0], ss.s_range(1.25)[1]
    expected = starter_transfer_function(grid_to_mesh(ss.tet_grid(0.0)), s_range=(s_lo, s_hi),
                                         g_max=ss.g_value(1.25))["widgets"]
    assert [w["type"] for w in first["starter_widgets"]] == [w["type"] for w in expected]
    for got, want in zip(first["starter_widgets"], expected):   # stored as float32 in the tree
        np.testing.assert_allclose(got["center"], want["center"], rtol=1e-6, atol=1e-6 * s_hi)
    expected = {"1": 0, "2": 1, "3": 2, "7": 2, "0": 0, "-5": 0}    # frame 1 shows step 0, the ends held
    for frame, step in expected.items():
        shown, matching, error = first["frames"][frame]
        assert shown == step and matching == step and error < 1e-12, (frame, first["frames"][frame])
    assert first["half_speed"] == {"1": [0, 0], "2": [0, 0], "3": [1, 1], "4": [1, 1], "5": [2, 2], "6": [2, 2]}


def test_each_frame_renders_as_its_step_file(series_sessions):
    _, _, out, _ = series_sessions
    for frame in (1, 2, 3):
        series, single = np.load(out / f"series_{frame}.npy"), np.load(out / f"single_{frame - 1}.npy")
        assert series[..., 3].max() > 0.05
        np.testing.assert_array_equal(series, single)
    assert np.abs(np.load(out / "series_1.npy") - np.load(out / "series_3.npy")).max() > 1e-3


def test_scalar_changed_after_import(series_sessions):
    first, *_ = series_sessions
    for frame, t in zip(("1", "2", "3"), ss.TIMES):
        name, lo, hi = first["after_change"][frame]
        assert name == "t" and lo == pytest.approx(t, abs=1e-12) and hi == pytest.approx(t, abs=1e-12)
    assert first["after_change_ranges_s"] == pytest.approx([0.0, 1.25], abs=1e-6)
    assert "no array named 'no_such_array'" in first["bad_change"] and first["scalar_after_bad_change"] == "t"


def test_bad_collection_creates_nothing(series_sessions):
    first, *_ = series_sessions
    assert "dataset 1 of 1 ('../escape.vtu') goes up with '..'" in first["bad_import"]
    assert first["bad_created"] == 0


def test_moved_blend_reopens_and_renders_the_same_animation(series_sessions):
    first, second, out, _ = series_sessions
    assert second["source"] == "//series.pvd" and second["engine"] == "BIVAR"
    for frame, step in (("3", 2), ("1", 0), ("2", 1)):
        assert second["steps"][frame] == [step, pytest.approx(ss.s_range(ss.TIMES[step])[1], abs=1e-12)]
    for frame in (1, 2, 3):
        np.testing.assert_array_equal(np.load(out / f"anim_{frame}.npy"), np.load(out / f"series_{frame}.npy"))


def test_packed_series_needs_no_source_files(series_sessions):
    first, second, *_ = series_sessions
    n_points = int(np.prod(ss.DIMS))
    n_tets = 6 * int(np.prod([d - 1 for d in ss.DIMS]))
    # Per step: points, scalar, gmag, gradient as float64 and the tets as int32.
    assert first["packed_bytes"] == 3 * (8 * (3 + 1 + 1 + 3) * n_points + 4 * 4 * n_tets)
    assert second["packed_bytes"] == first["packed_bytes"]
    assert "the series is packed: unpack it" in first["change_while_packed"]
    for frame, step in (("3", 2), ("1", 0), ("2", 1)):
        assert second["packed_steps"][frame] == [step, pytest.approx(ss.s_range(ss.TIMES[step])[1], abs=1e-12)]


def test_steps_load_in_the_background_and_renders_wait_for_theirs(series_sessions):
    _, _, out, bg = series_sessions
    slow = 0.5   # session_series_background.SLOW: each step's read takes this long there
    assert bg["start"] == [0, 0]
    # The frame change that needs an unread step returns before the read could have ended; the mesh
    # keeps the last step and the viewport's line says which step is loading.
    assert bg["change_s"] < slow
    step, stored, loading = bg["while_loading"]
    assert step == 0 and stored == 0 and len(loading) == 1 and "loading step 1 of 3 (showing step 0)" in loading[0]
    assert bg["waited"] and bg["polled"] == 1
    assert bg["after_poll"] == [1, 1, []]
    assert bg["pass_took_the_cells"]          # the worker's cell table, not a second preparation
    assert bg["ahead_prepared"] and bg["ahead_shown"] == [2, 2]
    # The viewport draws the new step anew (not its last image), as a fresh view draws it.
    viewport = bg["viewport"]
    assert bg["step_1_state"] == "complete"
    assert viewport["state"] == "complete" and viewport["differs_from_step_1"] > 1e-3
    # On the ray path one redraw uploads the new step's fields first: the pass, its programs and its
    # geometry's textures stay (the same points and cells).
    assert viewport["preparing"] == (1 if viewport["method"] == "rays" else 0), viewport
    assert viewport["off_a_fresh_view"] == 0.0
    assert bg["moved_on"] == [2, 2]           # a load that ended after the frame moved on shows nothing stale
    step, loading = bg["before_render"]
    assert step == 2 and "loading step 0" in loading[0]
    assert bg["after_render"] == [0, 0]       # F12 waited for frame 1's step
    np.testing.assert_array_equal(np.load(out / "background_1.npy"), np.load(out / "series_1.npy"))
    for frame in (1, 2, 3):                   # and an animation render for every frame's
        np.testing.assert_array_equal(np.load(out / f"background_anim_{frame}.npy"),
                                      np.load(out / f"series_{frame}.npy"))
    step, stored, error = bg["failed"]
    assert step == 2 and stored == 2 and "step 1" in error and "disk gone" in error
