"""`bivar render --frames N --orbit DEGREES`: a turntable, and the camera orbit under it."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bivar.cli import frame_path, main
from bivar.core.camera import orbit_camera
from bivar.io.documents import load_camera, save_camera
from bivar.core.errors import CameraError
from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")
TF = str(SAMPLES / "lox_tf.json")
CAMERA = str(SAMPLES / "lox_camera.json")
SIZE = ["--width", "32", "--height", "24"]
SPLIT_KEYS = ("total_ms", "cull_ms", "sort_ms", "upload_ms", "draw_ms", "readback_ms")


def render(*args, camera=CAMERA):
    return main(["render", LOX, "--tf", TF, "--camera", str(camera), *SIZE, *args])


# ----------------------------------------------------------------- orbit_camera
def turned(camera, steps, degrees):
    for _ in range(steps):
        camera = orbit_camera(camera, degrees)
    return camera


@pytest.mark.parametrize("degrees", [0.0, 1e-9, 30.0, 90.0, 120.0, -45.0, 359.0, 1234.5])
def test_orbit_keeps_target_up_distance_and_elevation(degrees):
    cam = load_camera(CAMERA)
    out = orbit_camera(cam, degrees)
    assert np.array_equal(out.target, cam.target) and np.array_equal(out.up, cam.up)
    assert (out.fov_y, out.ortho_height, out.width, out.height) == (cam.fov_y, cam.ortho_height, cam.width, cam.height)
    r0, r1 = cam.position - cam.target, out.position - out.target
    assert abs(np.linalg.norm(r1) - np.linalg.norm(r0)) <= 1e-12 * np.linalg.norm(r0)
    up = cam.up / np.linalg.norm(cam.up)
    assert abs(np.dot(r1, up) - np.dot(r0, up)) <= 1e-12 * np.linalg.norm(r0)  # height along up kept
    # The turn is by `degrees` around up: the angle between the projections on the plane normal to up.
    p0, p1 = r0 - np.dot(r0, up) * up, r1 - np.dot(r1, up) * up
    signed = math.degrees(math.atan2(np.dot(up, np.cross(p0, p1)), np.dot(p0, p1)))
    assert abs((signed - degrees + 180.0) % 360.0 - 180.0) < 1e-9
    assert cam.position.tolist() == load_camera(CAMERA).position.tolist()  # input untouched


def test_orbit_by_a_quarter_turn_by_hand():
    cam = load_camera({"format": "bivar-camera/1", "position": [2, 0, 1], "target": [0, 0, 0], "up": [0, 0, 3],
                       "fov_y": 35.0, "width": 4, "height": 3})
    np.testing.assert_allclose(orbit_camera(cam, 90.0).position, [0.0, 2.0, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(orbit_camera(cam, -90.0).position, [0.0, -2.0, 1.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("steps, degrees", [(1, 360.0), (1, -360.0), (1, 720.0), (4, 90.0), (36, 10.0), (3, 120.0)])
def test_orbit_full_turn_returns_to_the_start(steps, degrees):
    for data in (CAMERA, {"format": "bivar-camera/1", "position": [16.0, -13.0, 11.0], "target": [2.5, 4.0, 1.5],
                          "up": [0.1, 0.2, 1.0], "ortho_height": 5.0, "width": 8, "height": 6}):
        cam = load_camera(data)
        back = turned(cam, steps, degrees)
        np.testing.assert_allclose(back.position, cam.position, rtol=0, atol=1e-12)
        assert np.array_equal(back.target, cam.target) and np.array_equal(back.up, cam.up)
    assert orbit_camera(cam, 0.0) == cam and orbit_camera(cam, 360.0) == cam  # exactly


@pytest.mark.parametrize("degrees", [math.nan, math.inf, -math.inf, "90", None])
def test_orbit_rejects_a_non_finite_angle(degrees):
    with pytest.raises(CameraError, match="finite"):
        orbit_camera(load_camera(CAMERA), degrees)


# ----------------------------------------------------------------- frame names
@pytest.mark.parametrize("pattern, frame, name", [
    ("frame_####.png", 7, "frame_0007.png"),
    ("frame_#.npy", 12, "frame_12.npy"),        # wider than the run: written in full
    ("a##_b###.png", 3, "a##_b003.png"),         # the last run counts
    ("run_##/f_###.png", 1, "run_##/f_001.png"),  # only the file name
    ("plain.png", 5, "plain.png"),
])
def test_frame_path(pattern, frame, name):
    assert frame_path(Path(pattern), frame) == Path(name)


# ----------------------------------------------------------------- the turntable
@pytest.mark.parametrize("backend", ["gl", "cpu"])
def test_turntable_frames_match_single_renders_of_orbited_cameras(backend, tmp_path, capsys):
    n = 3
    stats_path = tmp_path / "stats.json"
    assert render("--backend", backend, "--frames", str(n), "--orbit", "360",
                  "--out", str(tmp_path / "frame_####.npy"), "--stats-json", str(stats_path)) == 0
    printed = capsys.readouterr().out.splitlines()
    assert sorted(p.name for p in tmp_path.glob("frame_*")) == [f"frame_{k:04d}.npy" for k in range(1, n + 1)]
    assert [line.split()[:2] for line in printed[:n]] == [["frame", f"{k}/{n}"] for k in range(1, n + 1)]
    frames = [np.load(tmp_path / f"frame_{k:04d}.npy") for k in range(1, n + 1)]
    assert all(f.shape == (24, 32, 4) and f[..., 3].max() > 0.05 for f in frames)

    # Frame 1 is a plain single render of the camera as given.
    assert render("--backend", backend, "--out", str(tmp_path / "single.npy")) == 0
    assert np.array_equal(frames[0], np.load(tmp_path / "single.npy"))
    # Frame k + 1 is the single render from orbit_camera(cam, k * 360 / n): no repeat of frame 1.
    for k in range(1, n):
        assert not np.array_equal(frames[k], frames[k - 1])
        camera = tmp_path / f"cam{k}.json"
        save_camera(orbit_camera(load_camera(CAMERA), k * 360 / n), camera)
        assert render("--backend", backend, "--out", str(tmp_path / f"single{k}.npy"), camera=camera) == 0
        assert np.array_equal(frames[k], np.load(tmp_path / f"single{k}.npy"))

    report = json.loads(stats_path.read_text())
    assert [f["frame"] for f in report["frames"]] == list(range(1, n + 1))
    for entry in report["frames"]:
        values = [entry[key] for key in SPLIT_KEYS]
        assert all(isinstance(v, float) and math.isfinite(v) and v >= 0 for v in values)
        assert entry["total_ms"] >= entry["draw_ms"] > 0
        if backend == "cpu":
            assert entry["sort_ms"] == entry["upload_ms"] == entry["readback_ms"] == 0
            assert entry["draw_ms"] == pytest.approx(entry["trace_ms"] + entry["integrate_ms"]
                                                     + entry["composite_ms"])


@pytest.mark.parametrize("backend", ["gl", "cpu"])
def test_stats_json_for_a_single_frame(backend, tmp_path):
    stats_path = tmp_path / "stats.json"
    assert render("--backend", backend, "--out", str(tmp_path / "one.png"), "--stats-json", str(stats_path)) == 0
    entries = json.loads(stats_path.read_text())["frames"]
    assert len(entries) == 1 and entries[0]["frame"] == 1 and set(SPLIT_KEYS) <= set(entries[0])
    assert (tmp_path / "one.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_single_frame_fills_a_run_of_hashes(tmp_path):
    assert render("--backend", "cpu", "--orbit", "90", "--out", str(tmp_path / "f_###.npy")) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["f_001.npy"]


@pytest.mark.parametrize("args, message", [
    (["--frames", "0", "--out", "f_#.npy"], "--frames 0"),
    (["--frames", "-3", "--out", "f_#.npy"], "--frames -3"),
    (["--frames", "2.5", "--out", "f_#.npy"], "--frames '2.5'"),
    (["--frames", "many", "--out", "f_#.npy"], "--frames 'many'"),
    (["--frames", "3", "--out", "f.npy"], "run of #"),
    (["--frames", "3", "--orbit", "nan", "--out", "f_#.npy"], "--orbit 'nan'"),
    (["--frames", "3", "--orbit=-inf", "--out", "f_#.npy"], "--orbit '-inf'"),
    (["--orbit", "1e999", "--out", "f.npy"], "--orbit '1e999'"),
    (["--orbit", "ninety", "--out", "f.npy"], "--orbit 'ninety'"),
    (["--frames", "2", "--out", "f_#.npy", "--reference", "ref.npy"], "--reference"),
    (["--out", "f.npy", "--stats-json", "no/such/folder/s.json"], "does not exist"),
    (["--frames", "2", "--out", "f_#.tiff"], "unsupported image format '.tiff'"),
])
def test_bad_turntable_input_is_one_line_and_status_2(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert render("--backend", "cpu", *args) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("bivar: error:") and message in captured.err
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert list(tmp_path.iterdir()) == []  # refused before anything was rendered
