"""Shared set-up of the bpy session scripts: a clean bpy with the built extension enabled.

The repository's own ``bivar`` package is blocked, so everything runs from
the installed extension (``bl_ext.user_default.bivar``).
"""
import importlib
import json
import os
import sys
import time

import numpy as np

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


def render_exr(scene, path):
    """Render `scene` (F12's path) into a float EXR at `path`; its pixels, (h, w, 4), row 0 at the top.

    A 32-bit EXR of the Combined pass with the Standard view transform holds
    the engine's premultiplied linear RGBA bit for bit.
    """
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
    scene.render.filepath = path
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    return read_exr(path)


def read_exr(path):
    """A float EXR written by Blender as premultiplied RGBA, row 0 at the top."""
    img = bpy.data.images.load(path, check_existing=False)
    img.alpha_mode = "PREMUL"
    pixels = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(pixels)
    width, height = img.size
    bpy.data.images.remove(img)
    return pixels.reshape(height, width, 4)[::-1].copy()  # Blender's rows run bottom-up


def report(data, path):
    """Write the session's results, with the Blender it ran on, as JSON."""
    data = dict(data, blender_version=bpy.app.version_string, numpy_version=np.__version__)
    with open(path, "w") as handle:
        json.dump(data, handle, indent=1)
