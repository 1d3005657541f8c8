"""Render session 2 (fresh process, source files gone): the GPU error before any render, then reload and render.

argv: out folder of session 1.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, report, sub  # noqa: E402

out = sys.argv[-1]
result = {"enable_s": enable()}
gpu_pass = sub("blender.gpu_pass")
try:  # background mode before any GPU render: Blender's gpu module cannot draw yet
    gpu_pass.make_offscreen(4, 4)
    result["no_gpu_error"] = None
except gpu_pass.GPUUnavailableError as error:
    result["no_gpu_error"] = str(error)
bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "render.blend"))
scene = bpy.context.scene
result["source_exists"] = os.path.exists(bpy.data.objects["post_tets"].data.bivar_tets.source)
scene.render.filepath = os.path.join(out, "after_reload.exr")
assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
img = bpy.data.images.load(scene.render.filepath)
px = np.empty(len(img.pixels), np.float32)
img.pixels.foreach_get(px)
np.save(os.path.join(out, "after_reload.npy"), px.reshape(img.size[1], img.size[0], 4)[::-1])
report(result, os.path.join(out, "session_render_reload.json"))
