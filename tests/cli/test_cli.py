"""The `bivar` command line, end to end on the bundled samples."""
import json

import numpy as np
import pytest

from bivar.cli import main
from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")
BLUNTFIN = ["--xyz", str(SAMPLES / "bluntfin" / "bluntfinxyz.bin"), "--q", str(SAMPLES / "bluntfin" / "bluntfinq.bin")]


def small_camera(tmp_path, size=24):
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=size, height=size)
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera))
    return str(path)


def test_info_on_plot3d_prints_the_papers_numbers(capsys):
    assert main(["info", *BLUNTFIN]) == 0
    out = capsys.readouterr().out
    assert "224,874" in out and "213" in out and "Density" in out
    assert "max band frequency" in out


def test_info_json(capsys):
    assert main(["info", LOX, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["summary"]["tets"] == 8750 and report["summary"]["degenerate"] == 0
    assert report["bands"]["max_frequency"] > 0


def test_render_npy_and_png(tmp_path, capsys):
    camera = small_camera(tmp_path)
    out = tmp_path / "lox.npy"
    assert main(["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", camera, "--out", str(out),
                 "--backend", "cpu"]) == 0
    image = np.load(out)
    assert image.shape == (24, 24, 4) and image.dtype == np.float32 and image[..., 3].max() > 0.1
    png = tmp_path / "lox.png"
    assert main(["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", camera, "--out", str(png),
                 "--backend", "cpu", "--mode", "approx", "--segments", "4", "--reference", str(out)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "culled" in printed and "RMSE" in printed


def test_histogram(tmp_path):
    out = tmp_path / "hist.png"
    assert main(["histogram", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


@pytest.mark.parametrize("args, message", [
    (["info", "missing.vtu"], "missing.vtu"),
    (["info", "--xyz", "a.bin"], "needs both --xyz and --q"),
    (["info"], "no mesh given"),
    (["info", LOX, "--scalar", "Nope"], "Nope"),
    (["render", LOX, "--tf", "missing.json", "--camera", "c.json", "--out", "x.npy"], "missing.json"),
    (["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", str(SAMPLES / "lox_camera.json"),
      "--out", "x.tiff"], "use a .npy"),
])
def test_bad_input_is_one_line_and_status_2(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("bivar: error:") and message in err and "Traceback" not in err
