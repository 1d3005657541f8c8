"""The Blender extension's test harness: one bpy process per session script.

Each session runs in its own bpy process (the `session_*.py` scripts beside this file) with
``BLENDER_USER_RESOURCES`` in a temporary folder and the repository's ``bivar`` package blocked,
so only the built zip is tested.
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path


SCRIPTS = Path(__file__).resolve().parent
assert importlib.util.find_spec("bpy") is not None, \
    "these tests need bpy 5.0.1 (pip install -e '.[test]' installs it)"


def run_session(script, *args, user):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, str(SCRIPTS / script), *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=240)
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-4000:]
    return proc
