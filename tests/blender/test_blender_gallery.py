"""The gallery's scenes in headless Blender against the CLI's pictures.

``session_gallery.py`` builds every gallery entry with ``scripts/gallery_scene.py`` from the
installed extension and renders it through the *bivar* engine (F12) at 64x48; each is compared
with ``bivar render`` of the same entry at that size (the gallery's own command line, GL
backend), and the camera Blender's engine derived with the entry's camera file. One entry is
also saved as a ready .blend, opened again and rendered as ``blender -b file.blend -f 1`` does,
on every Blender of the test matrix; its PNG must be the CLI's PNG to 8-bit rounding.

Blender keeps object matrices in float32, so the camera its engine derives from the placed camera
object differs from the file's in the 7th digit (4e-7 in position on the LOx post), and pixels on
sharp edges (narrow bands) change by up to 1.5e-4. So each Blender picture is compared twice:
with the CLI's picture for the file's camera (what a user sees; measured RMSE <= 1.9e-6, max abs
<= 1.5e-4) and with the CLI's picture for the engine's own camera, written as a camera file
(the two GPU passes alone; measured RMSE <= 1.7e-7, max abs <= 8.8e-6). The tolerances leave
about 10x.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from bivar import cli, gallery
from bivar.core.camera import camera_from_dict
from bivar.io.documents import load_camera
from bivar.core.render import image_error

from harness import run_session
from support import ROOT, SAMPLES

W, H = 64, 48
FILE_CAMERA = (2e-5, 1e-3)                      # RMSE, max abs against the file's camera
SAME_CAMERA = (2e-6, 1e-4)                      # against the engine's own camera


@pytest.fixture(scope="module")
def scenes(built, tmp_path_factory):
    base = tmp_path_factory.mktemp("gallery")
    samples, out, user = base / "samples", base / "out", base / "user"
    for folder in {f.split("/")[0] for source in gallery.MESHES.values() for f in source.files} | {"gallery"}:
        shutil.copytree(SAMPLES / folder, samples / folder)
    out.mkdir()
    user.mkdir()
    run_session("session_gallery.py", built, samples, ROOT / "scripts", out, W, H, "all", user=user)
    return out, json.loads((out / "session_gallery.json").read_text())


@pytest.fixture(scope="module")
def ready(built, blender, tmp_path_factory):
    """The ready-scene part alone (one entry) on each Blender of the matrix."""
    base = tmp_path_factory.mktemp(f"gallery_ready_{blender}")
    samples, out, user = base / "samples", base / "out", base / "user"
    for folder in ("notch_stress", "gallery"):
        shutil.copytree(SAMPLES / folder, samples / folder)
    out.mkdir()
    user.mkdir()
    run_session("session_gallery.py", built, samples, ROOT / "scripts", out, W, H, "notch_sine", user=user,
                blender=blender)
    return out, json.loads((out / "session_gallery.json").read_text())


def cli_render(item, path, camera_path=None):
    assert cli.main(gallery.render_arguments(item, SAMPLES, path, width=W, height=H, camera_path=camera_path)) == 0
    return np.load(path) if path.suffix == ".npy" else np.asarray(Image.open(path).convert("RGB")).astype(int)


@pytest.mark.parametrize("name", [e.name for e in gallery.GALLERY])
def test_scene_renders_the_cli_picture(scenes, name, tmp_path):
    out, session = scenes
    item, case = gallery.entry(name), session["cases"][name]
    assert case["engine"] == "BIVAR" and (case["mode"], case["segments"]) == (item.mode, item.segments)
    # The Blender camera placed from the camera file maps back to that camera.
    expected = load_camera(item.camera_path(SAMPLES))
    derived = camera_from_dict(case["camera"])
    assert np.allclose(derived.position, expected.position, atol=1e-4 * np.linalg.norm(expected.position))
    for got, want in zip(derived.basis(), expected.basis()):
        assert np.allclose(got, want, atol=1e-5)
    assert derived.fov_y == pytest.approx(expected.fov_y, abs=1e-4)
    image = np.load(out / f"{name}.npy")
    reference = cli_render(item, tmp_path / "cli.npy")
    assert image.shape == reference.shape == (H, W, 4)
    assert reference[..., 3].max() > 0.2   # the entry shows something at this size
    error = image_error(image, reference)
    (tmp_path / "engine_camera.json").write_text(json.dumps(case["camera"]))
    same = image_error(image, cli_render(item, tmp_path / "same.npy", tmp_path / "engine_camera.json"))
    print(f"\n{name}: file camera rmse {error['rmse']:.1e}, max {error['max_abs']:.1e}; engine's camera "
          f"rmse {same['rmse']:.1e}, max {same['max_abs']:.1e} ({case['seconds']:.1f} s in Blender)")
    assert error["rmse"] < FILE_CAMERA[0] and error["max_abs"] < FILE_CAMERA[1], error
    assert same["rmse"] < SAME_CAMERA[0] and same["max_abs"] < SAME_CAMERA[1], same


def test_ready_blend_renders_like_blender_b_f_1(ready, tmp_path):
    out, session = ready
    assert set(session["cases"]) == {"notch_sine"}
    image = np.load(out / "notch_sine.npy")
    error = image_error(image, cli_render(gallery.entry("notch_sine"), tmp_path / "cli.npy"))
    assert error["rmse"] < FILE_CAMERA[0] and error["max_abs"] < FILE_CAMERA[1], error
    ready = session["ready"]
    assert ready["engine"] == "BIVAR" and not ready["transparent"]
    assert ready["world"] == pytest.approx(list(gallery.BACKGROUND))
    assert ready["written"] == ["notch_sine_0001.png"]
    picture = np.asarray(Image.open(out / "notch_sine_0001.png").convert("RGB")).astype(int)
    expected = cli_render(gallery.entry("notch_sine"), tmp_path / "cli.png")
    assert picture.shape == expected.shape == (H, W, 3)
    assert np.abs(picture - expected).max() <= 1


def test_scene_script_from_the_command_line(tmp_path):
    """`scripts/gallery_scene.py ENTRY --blend --render` with bpy as a module (the checkout's add-on)."""
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    env.pop("PYTHONPATH", None)
    blend, picture = tmp_path / "lox_layers.blend", tmp_path / "lox_layers.png"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts/gallery_scene.py"), "lox_layers", "--blend", str(blend),
                           "--render", str(picture), "--width", str(W), "--height", str(H)],
                          capture_output=True, text=True, env=env, timeout=240)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    assert blend.stat().st_size > 10_000
    expected = cli_render(gallery.entry("lox_layers"), tmp_path / "cli.png")
    rendered = np.asarray(Image.open(picture).convert("RGB")).astype(int)
    assert rendered.shape == expected.shape == (H, W, 3)
    # 8-bit rounding, and the float32 camera placement on the bands' sharp edges (see above).
    assert np.abs(rendered - expected).max() <= 2
