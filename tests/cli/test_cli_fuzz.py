"""A few fixed-seed mutated command lines run as real processes: whatever the option values, the
command ends with status 0 or 2, never a traceback or a signal, and a failure is one error line."""
from __future__ import annotations

import json
import random
import subprocess
import sys

import pytest

from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")
VALUES = ["0", "-1", "1", "3", "1e9", "1000000000", "nan", "inf", "-inf", "2.5", "", " ", "abc", "1,1", "1,1,1",
          "1,nan,1", "9" * 400, "0x10", "-0", "4096", "1e-320", "\u00e9", "--", "=", "1,1,1,1"]
OPTIONS = ["--width", "--height", "--segments", "--background", "--frames", "--orbit", "--mode", "--backend"]
CHOICES = {"--mode": ["analytic", "approx", "1d"], "--backend": ["cpu", "gl"]}
RUNS = 12


def mutated_command_lines(seed: int, count: int, tmp_path) -> list:
    rng = random.Random(seed)
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=6, height=5)
    cam = tmp_path / "camera.json"
    cam.write_text(json.dumps(camera))
    runs = []
    for k in range(count):
        args = ["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", str(cam),
                "--out", str(tmp_path / f"out{k}_#.npy"), "--backend", "cpu"]
        for _ in range(rng.randint(1, 3)):
            option, value = rng.choice(OPTIONS), rng.choice(VALUES)
            if option in CHOICES and rng.random() < 0.8:   # mostly valid choices, so the run goes on
                value = rng.choice(CHOICES[option])
            args += [f"{option}={value}"] if rng.random() < 0.5 else [option, value]
        runs.append(args)
    return runs


@pytest.mark.parametrize("k", range(RUNS))
def test_mutated_command_line_ends_cleanly(tmp_path, k):
    args = mutated_command_lines(11, RUNS, tmp_path)[k]
    done = subprocess.run([sys.executable, "-m", "bivar.cli", *args], capture_output=True, text=True, timeout=300,
                          env={"BIVAR_MAX_SECONDS": "60", "PATH": "/usr/bin:/bin"})
    assert done.returncode in (0, 2), (args, done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr, (args, done.stderr[-2000:])
    if done.returncode == 2:
        lines = done.stderr.strip().splitlines()
        assert lines[-1].startswith("bivar: error:") and sum(l.startswith("bivar: error:") for l in lines) == 1
