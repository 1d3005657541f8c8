"""Time series on the command line (issue 17): info lists the steps and the ranges over all of them, render picks a
step (--step, --time) or spreads --frames over the steps, convert writes one step or all and reads back the same;
a .pvtu of several pieces renders as the single file."""
from __future__ import annotations

import json

import numpy as np
import pytest

import series_samples as ss
from bivar.cli import main
from bivar.io.readers import read_series
from bivar.io.write_vtu import write_vtu

SIZE = ["--width", "32", "--height", "24"]
TF = {"format": "bivar-tf/1", "widgets": [
    {"type": "gaussian", "center": [1.5, 2.0], "sigma": [0.8, 2.0], "color": [1.0, 0.6, 0.2], "opacity": 1.5}]}
CAMERA = {"format": "bivar-camera/1", "position": [5.0, -4.0, 3.5], "target": [1.0, 0.75, 0.5], "up": [0, 0, 1],
          "fov_y": 40.0, "width": 32, "height": 24}


@pytest.fixture()
def series(tmp_path):
    (tmp_path / "tf.json").write_text(json.dumps(TF))
    (tmp_path / "camera.json").write_text(json.dumps(CAMERA))
    return ss.write_pvd(tmp_path)


def render(folder, source, out, *extra, backend="cpu"):
    return main(["render", str(source), "--tf", str(folder / "tf.json"), "--camera", str(folder / "camera.json"),
                 "--backend", backend, "--out", str(folder / out), *extra])


def test_info_lists_steps_and_global_ranges(series, capsys):
    assert main(["info", str(series), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["series"]
    assert [row["time"] for row in report["steps"]] == list(ss.TIMES)
    assert report["steps"][1]["file"].endswith("flow_0001.vtu")
    np.testing.assert_allclose(report["s_range"], (ss.s_range(0)[0], ss.s_range(1.25)[1]), rtol=1e-12)
    np.testing.assert_allclose(report["g_range"], (ss.g_value(0), ss.g_value(1.25)), rtol=1e-12)
    np.testing.assert_allclose(report["steps"][2]["s_range"], ss.s_range(1.25), rtol=1e-12)
    assert main(["info", str(series)]) == 0
    text = capsys.readouterr()
    assert "steps" in text.out and "t = 0 .. 1.25" in text.out and "s range, all steps" in text.out
    assert "step 0 of 3 (t = 0); --step K or --time T picks another" in text.err


def test_step_and_time_pick_the_step_a_single_file_gives(series, tmp_path):
    folder = series.parent
    assert render(folder, folder / "flow_0001.vtu", "single.npy") == 0
    for extra in (["--step", "1"], ["--time", "0.6"], ["--time", "0.875"]):
        assert render(folder, series, "picked.npy", *extra) == 0
        np.testing.assert_array_equal(np.load(folder / "picked.npy"), np.load(folder / "single.npy"))


@pytest.mark.parametrize("frames, steps", [("steps", [0, 1, 2]), ("5", [0, 1, 1, 2, 2])])
def test_frames_over_the_steps(series, frames, steps):
    folder = series.parent
    assert render(folder, series, "f_##.npy", "--frames", frames, "--stats-json", str(folder / "s.json")) == 0
    records = json.loads((folder / "s.json").read_text())["frames"]
    assert [r["step"] for r in records] == steps
    assert [r["time"] for r in records] == [ss.TIMES[k] for k in steps]
    for k in sorted(set(steps)):
        assert render(folder, series, "one.npy", "--step", str(k)) == 0
        frame = steps.index(k) + 1
        np.testing.assert_array_equal(np.load(folder / f"f_{frame:02d}.npy"), np.load(folder / "one.npy"))


def test_gl_frames_over_the_steps_prepare_the_cells_once(series, gl, monkeypatch):
    """Later steps (the same points and cells) take the step before's geometry: one preparation from scratch,
    and each frame is the one its step gives alone."""
    from bivar.plan import cells as cells_module
    calls = {"prepare_cells": 0, "with_fields": 0}

    def counted(name, original):
        def call(*a, **k):
            calls[name] += 1
            return original(*a, **k)
        return call
    for name, owner in (("prepare_cells", cells_module), ("with_fields", cells_module.CellTable)):
        monkeypatch.setattr(owner, name, counted(name, getattr(owner, name)))
    folder = series.parent
    assert render(folder, series, "g_##.npy", "--frames", "steps", backend="gl") == 0
    assert calls == {"prepare_cells": 1, "with_fields": 2}
    for k in range(3):
        assert render(folder, series, "one.npy", "--step", str(k), backend="gl") == 0
        np.testing.assert_array_equal(np.load(folder / f"g_{k + 1:02d}.npy"), np.load(folder / "one.npy"))
    assert calls == {"prepare_cells": 4, "with_fields": 2}


def test_frames_with_an_orbit_turn_the_camera_too(series):
    folder = series.parent
    assert render(folder, series, "o_#.npy", "--frames", "steps", "--orbit", "90",
                  "--stats-json", str(folder / "s.json")) == 0
    records = json.loads((folder / "s.json").read_text())["frames"]
    assert [r["degrees"] for r in records] == [0.0, 30.0, 60.0] and [r["step"] for r in records] == [0, 1, 2]


def test_per_step_ranges_change_what_a_step_shows(series):
    folder = series.parent
    assert render(folder, series, "g.npy", "--step", "0") == 0
    assert render(folder, series, "p.npy", "--step", "0", "--ranges", "per-step") == 0
    assert np.abs(np.load(folder / "g.npy") - np.load(folder / "p.npy")).max() > 1e-3


@pytest.mark.parametrize("backend", ["cpu", "gl"])
def test_pvtu_pieces_render_as_the_single_file(tmp_path, backend, request):
    if backend == "gl":
        request.getfixturevalue("gl")
    (tmp_path / "tf.json").write_text(json.dumps(TF))
    (tmp_path / "camera.json").write_text(json.dumps(CAMERA))
    write_vtu(ss.tet_grid(0.5), tmp_path / "one.vtu")
    parts = ss.write_pvtu(tmp_path, 0.5, n_pieces=4, ghost=True)
    assert render(tmp_path, tmp_path / "one.vtu", "one.npy", backend=backend) == 0
    assert render(tmp_path, parts, "parts.npy", backend=backend) == 0
    one, pieces = np.load(tmp_path / "one.npy"), np.load(tmp_path / "parts.npy")
    assert one[..., 3].max() > 0.05
    # The same cells in another order: the CPU reference sums each ray's segments alike to rounding; the GL
    # pass draws them in its own sorted order either way.
    assert np.abs(one - pieces).max() <= 1e-6


def test_convert_round_trip_all_steps_and_one(series, capsys):
    folder = series.parent
    assert main(["convert", str(series), str(folder / "out" / "copy_####.vtu")]) == 2   # no such folder
    (folder / "out").mkdir()
    assert main(["convert", str(series), str(folder / "out" / "copy_####.vtu")]) == 0
    assert "wrote" in capsys.readouterr().out
    original, copy = read_series(series), read_series(folder / "out" / "copy.pvd")
    assert copy.times == original.times
    for k in range(original.n_steps):
        for name in ("points", "tets", "scalar", "gmag"):
            np.testing.assert_array_equal(getattr(copy.mesh(k), name), getattr(original.mesh(k), name))
    assert main(["convert", str(series), str(folder / "one.vtu"), "--time", "1.2"]) == 0
    np.testing.assert_array_equal(read_series(folder / "one.vtu").mesh(0).scalar, original.mesh(2).scalar)
    assert main(["convert", str(series), str(folder / "many.vtu")]) == 2
    assert "put a run of # in the name" in capsys.readouterr().err


def test_bad_series_options_are_one_line(series, capsys):
    folder = series.parent
    cases = [(["info", str(series), "--step", "3"], "--step '3': give a step from 0 to 2"),
             (["info", str(series), "--step", "1", "--time", "0"], "--step and --time both pick the step"),
             (["info", str(series), "--time", "nan"], "--time 'nan': give a finite number"),
             (["info", str(folder / "flow_0000.vtu"), "--time", "1"], "one mesh, not a time series"),
             (["info", str(folder / "wave_*.vtu")], "no file matches the pattern"),
             (["render", str(folder / "flow_0000.vtu"), "--frames", "steps", "--out", str(folder / "x_#.npy")],
              "--frames steps: one frame per step of a time series")]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)
