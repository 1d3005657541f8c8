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


# The user's own files as the hostile part (issue 19): each run gives one role of `render` (the mesh, --tf,
# --camera, --out, --stats-json) a hostile file: a FIFO, a device, a socket, a loop of links, a dangling
# link, a folder, a missing or (mocked by a file-size limit) full one, or a name of another input. Whatever
# it is, the run ends in 0 or 2 within the timeout, with one error line, and no input file changes.
FILE_ROLES = ["mesh", "--tf", "--camera", "--out", "--stats-json"]
FILE_KINDS = ["fifo", "/dev/zero", "socket", "link loop", "dangling link", "folder", "missing folder",
              "alias: symlink to the mesh", "alias: hard link to the tf", "alias: the camera", "full disk"]
FILE_RUNS = 22   # every kind twice, each in a role drawn at random (a full disk: an output's role)
LIMITED = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
           "resource.setrlimit(resource.RLIMIT_FSIZE, (512, 512)); "
           "from bivar.cli import main; sys.exit(main(sys.argv[1:]))")


def hostile_file_runs(seed: int, count: int) -> list:
    rng = random.Random(seed)
    runs = []
    for k in range(count):
        kind = FILE_KINDS[k % len(FILE_KINDS)]
        runs.append((rng.choice(FILE_ROLES[3:] if kind == "full disk" else FILE_ROLES), kind))
    return runs


def _hostile(kind: str, work, sockets) -> str:
    import os
    import socket
    name = work / "hostile.npy"
    if kind == "fifo":
        os.mkfifo(name)
    elif kind == "socket":
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(name))
        sockets.append(server)
    elif kind == "link loop":
        name.symlink_to(name)
    elif kind == "dangling link":
        name.symlink_to(work / "gone.npy")
    elif kind == "folder":
        name.mkdir()
    elif kind == "missing folder":
        name = work / "no" / "such.npy"
    elif kind == "alias: symlink to the mesh":
        name.symlink_to(work / "mesh.vtu")
    elif kind == "alias: hard link to the tf":
        os.link(work / "tf.json", name)
    elif kind == "alias: the camera":
        name = work / "camera.json"
    elif kind == "/dev/zero":
        name = "/dev/zero"
    return str(name)


@pytest.mark.parametrize("k", range(FILE_RUNS))
def test_hostile_files_end_cleanly_and_leave_the_inputs_whole(tmp_path, k):
    import hashlib
    import shutil
    role, kind = hostile_file_runs(19, FILE_RUNS)[k]
    shutil.copy(LOX, tmp_path / "mesh.vtu")
    shutil.copy(SAMPLES / "lox_tf.json", tmp_path / "tf.json")
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=16, height=16)
    (tmp_path / "camera.json").write_text(json.dumps(camera))
    inputs = {n: hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in ("mesh.vtu", "tf.json",
                                                                                  "camera.json")}
    sockets = []
    files = {"mesh": str(tmp_path / "mesh.vtu"), "--tf": str(tmp_path / "tf.json"),
             "--camera": str(tmp_path / "camera.json"), "--out": str(tmp_path / "out.npy"), "--stats-json": None}
    if kind != "full disk":
        files[role] = _hostile(kind, tmp_path, sockets)
    elif role == "--stats-json":
        files[role] = str(tmp_path / "stats.json")
    args = ["render", files["mesh"], "--backend", "cpu"]
    for option in ("--tf", "--camera", "--out", "--stats-json"):
        if files[option] is not None:
            args += [option, files[option]]
    command = [sys.executable, "-c", LIMITED] if kind == "full disk" else [sys.executable, "-m", "bivar.cli"]
    try:
        done = subprocess.run([*command, *args], capture_output=True, text=True, timeout=120,
                              env={"BIVAR_MAX_SECONDS": "60", "PATH": "/usr/bin:/bin"})
    finally:
        for server in sockets:
            server.close()
    assert done.returncode in (0, 2), (role, kind, done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr and "Warning" not in done.stderr, (role, kind, done.stderr[-2000:])
    if done.returncode == 2:
        lines = done.stderr.strip().splitlines()
        assert lines[-1].startswith("bivar: error:") and sum(l.startswith("bivar: error:") for l in lines) == 1
    elif role in ("mesh", "--tf", "--camera") and not kind.startswith(("alias", "full disk")):
        raise AssertionError(f"a hostile {kind} as {role} was taken: {done.stdout}")
    assert {n: hashlib.sha256((tmp_path / n).read_bytes()).hexdigest() for n in inputs} == inputs, (role, kind)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_hostile_file_runs_cover_every_role_and_kind():
    runs = hostile_file_runs(19, FILE_RUNS)
    assert {role for role, _ in runs} == set(FILE_ROLES)
    assert {kind for _, kind in runs} == set(FILE_KINDS)
