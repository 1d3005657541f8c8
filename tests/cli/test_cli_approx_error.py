"""`bivar render --approx-error E`: approx mode's error bound on the command line."""
import json

import numpy as np
import pytest

from bivar.cli import main
from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")


def _args(tmp_path, *extra, size=20):
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=size, height=size)
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera))
    return ["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", str(path), *extra]


BAD = [
    (["--approx-error", "0.01"], "--approx-error 0.01: the error bound is approx mode's; add --mode approx"),
    (["--mode", "approx", "--approx-error", "0"], "--approx-error 0: give the bound on a pixel's error"),
    (["--mode", "approx", "--approx-error", "1.5"], "--approx-error 1.5: give the bound"),
    (["--mode", "approx", "--approx-error", "nan"], "--approx-error 'nan': give a finite number"),
    (["--mode", "approx", "--approx-error", "small"], "--approx-error 'small': give a finite number"),
]


@pytest.mark.parametrize("extra, message", BAD, ids=[" ".join(e) for e, _ in BAD])
def test_bad_bound_is_one_line(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as stop:
        raise SystemExit(main(_args(tmp_path, "--out", str(tmp_path / "x.npy"), *extra)))
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("bivar: error:") and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.npy").exists()


@pytest.mark.parametrize("backend", ["cpu", "gl"])
def test_the_image_is_within_the_bound_reached(tmp_path, capsys, backend):
    exact = tmp_path / "exact.npy"
    assert main(_args(tmp_path, "--out", str(exact), "--backend", "cpu")) == 0
    out, stats = tmp_path / "approx.npy", tmp_path / "stats.json"
    assert main(_args(tmp_path, "--out", str(out), "--backend", backend, "--mode", "approx", "--approx-error", "0.05",
                      "--stats-json", str(stats))) == 0
    record = json.loads(stats.read_text())["frames"][0]
    assert record["approx_error"] == 0.05
    measured = float(np.abs(np.load(out) - np.load(exact)).max())
    err = capsys.readouterr().err
    if backend == "cpu":
        # The bound reached holds whatever was capped; a warning says so when it is above the one asked for.
        assert measured <= record["approx_bound"] and record["approx_parts"] >= 1
        assert ("parts for --approx-error" in err) == (record["approx_bound"] > 0.05)
    else:
        assert measured <= 0.05 or record["approx_capped_cells"] > 0
        assert ("may exceed it" in err) == (record["approx_capped_cells"] > 0)
