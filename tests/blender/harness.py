"""The Blender extension's test harness: one bpy process per session, on every configured Blender.

Each session (a `session_*.py` script beside this file) runs in its own bpy
process with ``BLENDER_USER_RESOURCES`` in a temporary folder and the
repository's ``bivar`` package blocked, so only the built zip is tested.

The Blenders are those of pyproject.toml's ``[tool.bivar.blenders]``: one
bpy module per venv (``scripts/setup.sh`` makes them). ``BIVAR_BLENDERS``
(e.g. ``5.0`` or ``4.2,5.2``) selects some of them; unset, every one is
tested, and a configured Blender whose venv is missing fails its tests.
"""
from __future__ import annotations

import os
import signal
import subprocess
import tomllib
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parent
ROOT = SCRIPTS.parent.parent
#: The Blender of the project's own .venv: sessions run there unless told otherwise.
DEFAULT_BLENDER = "5.0"


def configured_blenders() -> dict:
    """``{label: {"python", "venv", "requires"}}`` from pyproject.toml, in its order."""
    with open(ROOT / "pyproject.toml", "rb") as handle:
        return tomllib.load(handle)["tool"]["bivar"]["blenders"]


def selected_blenders() -> list:
    """The labels to test: ``BIVAR_BLENDERS`` (comma or space separated), or all configured."""
    configured = configured_blenders()
    wanted = os.environ.get("BIVAR_BLENDERS", "").replace(",", " ").split()
    unknown = [label for label in wanted if label not in configured]
    if unknown:
        raise ValueError(f"BIVAR_BLENDERS names {', '.join(unknown)}; configured in pyproject.toml: "
                         f"{', '.join(configured)}")
    return wanted or list(configured)


def blender_python(label: str) -> Path:
    """The Python of Blender `label`'s venv; fails (no skip) when setup.sh has not made it."""
    entry = configured_blenders()[label]
    python = ROOT / entry["venv"] / "bin" / "python"
    assert python.exists(), (
        f"Blender {label} is configured (pyproject.toml [tool.bivar.blenders]) but {python} is missing: "
        f"run `bash scripts/setup.sh`, or set BIVAR_BLENDERS to the Blenders you have (tests/blender/README.md)")
    return python


def run_session(script, *args, user, blender: str | None = None, cwd=None, timeout: float = 240):
    """Run ``script`` (beside this file, or a path) with `args` in a fresh bpy process of Blender
    `blender` (default `DEFAULT_BLENDER`), in the folder `cwd` (default: the current one).

    The process must exit with status 0 (a crash at exit fails the test, as it
    fails a batch job) and print no traceback. Returns the CompletedProcess.
    """
    label = blender or DEFAULT_BLENDER
    # The session's own folder for bivar's kept cost models: none kept by another run steers Method Auto
    # (not XDG_CACHE_HOME: Mesa keeps its compiled shaders there, and every session compiled them anew).
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user), BIVAR_CACHE_DIR=str(Path(user) / "bivar-cache"))
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([str(blender_python(label)), str(SCRIPTS / script), *map(str, args)],
                          capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout)
    status = proc.returncode
    if status < 0:  # killed by a signal
        status = f"{status} ({signal.Signals(-status).name})"
    assert proc.returncode == 0, (f"{script} on Blender {label} exited with status {status}:\n"
                                  f"{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    assert "Traceback" not in proc.stderr, proc.stderr[-4000:]
    return proc
