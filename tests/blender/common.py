"""Shared set-up of the bpy session scripts: a clean bpy with the built extension enabled.

The repository's own ``bivar`` package is blocked, so everything runs from
the installed extension (``bl_ext.user_default.bivar``).
"""
import importlib
import json
import os
import sys
import time

assert os.environ.get("BLENDER_USER_RESOURCES"), "tests must set BLENDER_USER_RESOURCES"
sys.modules["bivar"] = None  # type: ignore[assignment]  # only the installed copy may be used

import bpy  # noqa: E402
import addon_utils  # noqa: E402

MODULE = "bl_ext.user_default.bivar"


def install(zip_path):
    """Install the zip into the user_default repository and enable it; return the enable time."""
    start = time.perf_counter()
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}, result
    return time.perf_counter() - start


def enable():
    start = time.perf_counter()
    mod = addon_utils.enable(MODULE, default_set=True, handle_error=_raise)
    assert mod is not None, f"could not enable {MODULE}"
    return time.perf_counter() - start


def disable():
    addon_utils.disable(MODULE, default_set=True, handle_error=_raise)


def _raise(exc):
    raise exc


def sub(name):
    """A submodule of the installed add-on, e.g. sub("blender.storage")."""
    return importlib.import_module(f"{MODULE}.{name}")


def report(data, path):
    with open(path, "w") as handle:
        json.dump(data, handle, indent=1)
