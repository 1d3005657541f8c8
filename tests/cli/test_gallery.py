"""The gallery's definition (bivar.gallery) and the `bivar gallery` command.

The whole gallery takes minutes here; these tests render an entry or two
small with both backends and one parameter strip, and check that every
entry's files exist and load. tests/cli/test_gallery_docs.py checks the
committed gallery against its record.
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
        assert camera.width >= 1024 and camera.height >= 576, item.name   # the gallery's pictures are 1024 wide
        assert item.figure.startswith("Figure ") and item.caption, item.name
        assert item.mode != "1d" or tf.transfer1d is not None, item.name
        assert all((SAMPLES / f).is_file() for f in gallery.MESHES[item.mesh].files), item.name
        used |= {item.tf_path(SAMPLES).name, item.camera_path(SAMPLES).name}
    used |= {f"{gallery.SERIES['tf']}.json", f"{gallery.SERIES['camera']}.json"}   # the time series' animation
    assert used == {p.name for p in (SAMPLES / gallery.GALLERY_DIR).glob("*.json")}
    assert len({e.name for e in gallery.GALLERY}) == len(gallery.GALLERY)
    figures = {e.figure.split(" (")[0].split(",")[0] for e in gallery.GALLERY}
    assert {"Figure 2", "Figure 5", "Figure 6", "Figure 7", "Figure 8", "Figure 9"} <= figures
    assert {e.mesh for e in gallery.GALLERY} == set(gallery.MESHES)   # all three samples are used


def test_gallery_command_renders_with_both_backends(tmp_path, capsys):
    gl_dir, cpu_dir = tmp_path / "gl", tmp_path / "cpu"
    for out, backend in ((gl_dir, "gl"), (cpu_dir, "cpu")):
        assert cli.main(["gallery", str(out), "--only", "notch_sine", "--width", "160", "--height", "120",
                         "--backend", backend]) == 0
    printed = capsys.readouterr().out
    assert "$ bivar render" in printed and "--backend cpu" in printed
    dark, light = png(gl_dir / "gallery/notch_sine.png"), png(gl_dir / "gallery/notch_sine_light.png")
    assert dark.shape == light.shape == (120 + 32, 160, 3)   # the picture, and the label's band under it
    assert dark.mean() < 60 < 180 < light.mean()          # the dark and the light variant
    background = np.round(255 * linear_to_srgb(np.array(gallery.BACKGROUND))).astype(int)
    middle = dark[30:90, 20:140]                          # inside the picture
    assert (np.abs(middle - background).max(axis=2) > 10).sum() > 100   # the plate is on screen
    # The labelled pictures are palette PNGs: the two backends agree to the palette's steps there.
    assert np.abs(middle - png(cpu_dir / "gallery/notch_sine.png")[30:90, 20:140]).mean() < 2.0
    timings = json.loads((gl_dir / "gallery/timings.json").read_text())
    assert set(timings["entries"]) == {"notch_sine"} and timings["total_seconds"] > 0


def test_entry_renders_the_same_with_both_backends():
    item = gallery.entry("lox_box")
    picture = gallery.render_entry(item, SAMPLES, width=64, height=48)[0]
    exact = gallery.render_entry(item, SAMPLES, backend="cpu", width=64, height=48)[0]
    assert picture.shape == (48, 64, 4) and picture[..., 3].max() > 0.5
    assert np.abs(picture - exact).max() <= 1e-4      # GL against the exact reference (float32 rounding)


def test_index_names_figure_caption_picture_and_command(tmp_path):
    names = ["bluntfin_gaussian_analytic", "bluntfin_gaussian_approx"]
    record = gallery.render_gallery(tmp_path, names=names, strips=False, extras=False, width=96, height=72)
    assert record["strips"] == [] and record["turntable"] is None
    gallery.write_index(record, tmp_path / "gallery.md")
    text = (tmp_path / "gallery.md").read_text()
    item = gallery.entry("bluntfin_gaussian_approx")
    assert item.figure in text and "gallery/bluntfin_gaussian_approx.png" in text
    assert "bivar render" in text and "samples/gallery/bluntfin_gaussian_tf.json" in text
    measured = record["entries"][1]["measurement"]
    assert measured["against"] == "bluntfin_gaussian_analytic" and 0 < measured["max_abs"] < 0.05
    assert f"{measured['max_abs']:.1e}" in text                          # the caption quotes it
    assert (tmp_path / "gallery/bluntfin_gaussian_approx_difference.png").is_file()
    assert png(tmp_path / "gallery/bluntfin_gaussian_approx.png").shape == (72 + 19, 96, 3)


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


def test_time_series_animation_is_what_its_commands_make(tmp_path, monkeypatch):
    """The time series' frames (`series_frames`, the GIF's) against its recorded commands run here: the
    sample series written, then ``bivar render`` of it a frame a step, at a small size."""
    from bivar.series_cli import write_sample_series

    monkeypatch.chdir(tmp_path)
    lines, argv = gallery.series_commands(SAMPLES, "wave", tmp_path / "f_##.npy", width=48, height=36)
    assert lines == [f"python -c \"from bivar.series_cli import write_sample_series; "
                     f"write_sample_series('wave', steps={gallery.SERIES['steps']})\""]
    pattern = write_sample_series(tmp_path / "wave", steps=4, dims=(9, 9, 5))   # the command's, small
    assert cli.main(argv) == 0
    frames = gallery.series_frames(pattern, SAMPLES, width=48, height=36)
    assert len(frames) == 4 and all(f.shape == (36, 48, 4) for f in frames)
    for k, frame in enumerate(frames):
        np.testing.assert_allclose(np.load(tmp_path / f"f_{k + 1:02d}.npy"), frame, rtol=0, atol=1e-6)
    assert frames[0][..., 3].max() > 0.2                         # the rings are on screen
    assert np.abs(frames[1] - frames[0]).max() > 0.05           # and they move from step to step
    # One period over the steps: the step after the last would be the first again.
    s = [gallery_series_scalar(pattern, k) for k in (0, 2)]
    assert np.abs(s[0] + s[1]).max() < 1e-12                    # half a period apart: the field negated


def gallery_series_scalar(pattern, k):
    from bivar.io.readers import read_series
    return read_series(pattern).mesh(k).scalar


def test_time_series_gif_is_small_and_loops(tmp_path):
    from bivar.series_cli import write_sample_series

    pattern = write_sample_series(tmp_path / "wave", steps=3, dims=(9, 9, 5))
    stripes = np.repeat(np.array([[200, 40, 10], [10, 90, 220], [240, 240, 240], [0, 0, 0]], np.uint8), 8, axis=0)
    images = [Image.fromarray(np.ascontiguousarray(np.broadcast_to(np.roll(stripes, 8 * k, axis=0)[None],
                                                                   (24, 32, 3)))) for k in range(3)]
    data = gallery._gif_bytes(images, gallery.SERIES["milliseconds"])
    (tmp_path / "a.gif").write_bytes(data)
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 3 and gif.info["loop"] == 0
        assert gif.info["duration"] == gallery.SERIES["milliseconds"]
    assert pattern.name == "wave_%04d.vtu" and len(list((tmp_path / "wave").glob("wave_*.vtu"))) == 3
