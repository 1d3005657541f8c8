"""The gallery's definition (bivar.gallery) and the `bivar gallery` command.

The whole gallery takes about a minute here; these tests render one entry
at 64x48 with both backends and one parameter strip, and check that every
entry's files exist and load.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from bivar import cli, gallery
from bivar.core.image import linear_to_srgb
from bivar.io.documents import load_camera, load_transfer_function

from support import SAMPLES


def png(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def test_every_entry_loads_and_every_gallery_file_is_used():
    used = set()
    for item in gallery.GALLERY:
        tf = load_transfer_function(item.tf_path(SAMPLES))
        camera = load_camera(item.camera_path(SAMPLES))
        assert min(camera.width, camera.height) >= 384 and camera.width >= 512, item.name
        assert item.figure.startswith("Figure ") and item.caption, item.name
        assert item.mode != "1d" or tf.transfer1d is not None, item.name
        assert all((SAMPLES / f).is_file() for f in gallery.MESHES[item.mesh].files), item.name
        used |= {item.tf_path(SAMPLES).name, item.camera_path(SAMPLES).name}
    assert used == {p.name for p in (SAMPLES / gallery.GALLERY_DIR).glob("*.json")}
    assert len({e.name for e in gallery.GALLERY}) == len(gallery.GALLERY)
    figures = {e.figure.split(" (")[0].split(",")[0] for e in gallery.GALLERY}
    assert {"Figure 2", "Figure 5", "Figure 6", "Figure 7", "Figure 9"} <= figures
    assert {e.mesh for e in gallery.GALLERY} == set(gallery.MESHES)   # all three samples are used


def test_gallery_command_renders_with_both_backends(tmp_path, capsys):
    gl_dir, cpu_dir = tmp_path / "gl", tmp_path / "cpu"
    for out, backend in ((gl_dir, "gl"), (cpu_dir, "cpu")):
        assert cli.main(["gallery", str(out), "--only", "lox_box", "--width", "64", "--height", "48",
                         "--backend", backend]) == 0
    printed = capsys.readouterr().out
    assert "$ bivar render" in printed and "--backend cpu" in printed
    picture, exact = png(gl_dir / "gallery/lox_box.png"), png(cpu_dir / "gallery/lox_box.png")
    assert picture.shape == (48, 64, 3)
    background = np.round(255 * linear_to_srgb(np.array(gallery.BACKGROUND))).astype(int)
    assert (np.abs(picture - background).max(axis=2) > 10).sum() > 100   # the post is on screen
    assert np.abs(picture - exact).max() <= 1                           # GL = exact, to 8-bit rounding
    assert png(gl_dir / "gallery/lox_box_histogram.png").shape[0] > 100
    timings = json.loads((gl_dir / "gallery/timings.json").read_text())
    assert set(timings["entries"]) == {"lox_box"} and timings["total_seconds"] > 0


def test_index_names_figure_caption_picture_and_command(tmp_path):
    records, strips = gallery.render_gallery(tmp_path, names=["notch_triangle"], strips=False, width=64,
                                             height=48, histograms=False)
    assert strips == []
    gallery.write_index(records, strips, tmp_path / "gallery.md")
    text = (tmp_path / "gallery.md").read_text()
    item = gallery.entry("notch_triangle")
    assert item.figure in text and "gallery/notch_triangle.png" in text
    assert "bivar render" in text and "samples/gallery/notch_triangle_tf.json" in text
    assert (tmp_path / "gallery/notch_triangle.png").is_file()


def test_set_field_reaches_every_widget():
    tf = {"widgets": [{"g": [0.0, 5.0], "half_width": 0.1}, {"g": [1.0, 9.0], "half_width": 0.2}]}
    gallery._set_field(tf, "widgets.*.g.0", 3.0)
    gallery._set_field(tf, "widgets.*.half_width", 0.05)
    gallery._set_field(tf, "silhouette.power", 2.0)
    assert tf == {"widgets": [{"g": [3.0, 5.0], "half_width": 0.05}, {"g": [3.0, 9.0], "half_width": 0.05}],
                  "silhouette": {"power": 2.0}}


def test_strip_varies_one_field(tmp_path):
    strip = gallery.Strip("strip_test", "lox_box", "widgets.*.opacity", (0.5, 3.0), "opacity", compare=True)
    result = gallery.render_strip(strip, SAMPLES, tmp_path / "strip.png", tmp_path)
    width, height = gallery.STRIP_SIZE
    assert png(tmp_path / "strip.png").shape[:2] == (height, 2 * width + 4)
    assert result["max_abs"][0] == 0.0 and result["max_abs"][1] > 0.05   # more opacity, a brighter post
    assert json.loads((tmp_path / "strip_test_1_tf.json").read_text())["widgets"][0]["opacity"] == 3.0


def test_bad_output_folder_and_missing_inputs(tmp_path, capsys):
    assert cli.main(["gallery", str(tmp_path / "no" / "such" / "docs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]
    assert cli.main(["gallery", str(tmp_path / "docs"), "--samples", str(tmp_path), "--only", "lox_box"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lox_box" in err[0] and "not found" in err[0]
    with pytest.raises(SystemExit):   # argparse: an unknown entry is refused with the list of names
        cli.main(["gallery", str(tmp_path), "--only", "no_such_entry"])
