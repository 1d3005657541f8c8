"""What a command line is expected to have: defaults and examples in --help, EXR and 16-bit PNG,
progress on a terminal only, and a note naming a default it chose."""
import os
import pty
import subprocess
import sys

import numpy as np
import pytest

from bivar.cli import EXAMPLES, build_parser, main
from support import LOX, ROOT

COMMANDS = ("info", "histogram", "render", "doctor", "convert", "gallery")


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_examples_and_defaults(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and f"bivar {command} " in text.split("examples:")[1]
    assert "(default: None)" not in text and "(default: False)" not in text


def test_render_help_gives_each_default():
    text = build_parser()._subparsers._group_actions[0].choices["render"].format_help()
    for shown in ("(default: gl)", "(default: analytic)", "(default: auto)", "(default: 10)", "(default: 8)"):
        assert shown in text
    assert set(EXAMPLES) == set(COMMANDS)


def test_exr_and_16_bit_png_from_the_command_line(tmp_path):
    base = ["render", str(LOX), "--backend", "cpu", "--width", "24", "--height", "18"]
    assert main([*base, "--out", str(tmp_path / "x.npy")]) == 0
    assert main([*base, "--camera", str(tmp_path / "x_camera.json"), "--tf", str(tmp_path / "x_tf.json"),
                 "--out", str(tmp_path / "x.exr")]) == 0
    assert main([*base, "--camera", str(tmp_path / "x_camera.json"), "--tf", str(tmp_path / "x_tf.json"),
                 "--out", str(tmp_path / "x.png"), "--bit-depth", "16"]) == 0
    data = (tmp_path / "x.exr").read_bytes()
    assert data[:4] == b"\x76\x2f\x31\x01" and b"chlist" in data
    # The EXR's pixel data is the .npy's floats: the last bytes are the last line's R channel.
    exact = np.load(tmp_path / "x.npy")
    assert data.endswith(exact[-1, :, 0].astype("<f4").tobytes())
    png = (tmp_path / "x.png").read_bytes()
    assert png[24] == 16   # IHDR bit depth


def test_bit_depth_16_is_for_png(tmp_path, capsys):
    assert main(["render", str(LOX), "--backend", "cpu", "--out", str(tmp_path / "x.npy"), "--bit-depth", "16"]) == 2
    assert "a bit depth of 16 is for .png" in capsys.readouterr().err


def test_the_default_scalar_is_named(capsys):
    assert main(["info", str(LOX)]) == 0
    assert "note: scalar 'Pressure' chosen by default" in capsys.readouterr().err


def _run_cpu_render(tmp_path, terminal: bool) -> bytes:
    argv = [sys.executable, "-m", "bivar.cli", "render", str(LOX), "--backend", "cpu", "--width", "40",
            "--height", "30", "--out", str(tmp_path / f"x{int(terminal)}.png")]
    if not terminal:
        return subprocess.run(argv, capture_output=True, timeout=300, cwd=ROOT, check=True).stderr
    leader, follower = pty.openpty()
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=follower, cwd=ROOT)
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:   # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    assert child.wait(timeout=300) == 0
    os.close(leader)
    return b"".join(chunks)


def test_progress_on_a_terminal_only(tmp_path):
    on_terminal = _run_cpu_render(tmp_path, terminal=True)
    # The stage and its share, rewritten in place (a carriage return before each update).
    assert b"integrate" in on_terminal and b"%" in on_terminal and b"\r" in on_terminal
    into_pipe = _run_cpu_render(tmp_path, terminal=False)
    assert b"%" not in into_pipe and b"integrate" not in into_pipe
