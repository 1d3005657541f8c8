"""Time series in Blender, session 2: the saved .blend, moved with its series to another folder, reopened;
then the packed .blend with the step files deleted.

The series' '//' path finds the step files in the new folder; an animation render (what ``blender -b
file.blend -a`` runs) writes each frame with its step. argv: the moved folder, out.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, read_exr, report, sub  # noqa: E402

folder, out = sys.argv[-2:]
result = {"enable_s": enable()}
bpy.ops.wm.open_mainfile(filepath=os.path.join(folder, "series.blend"))
storage = sub("blender.storage")
obj = next(o for o in bpy.data.objects if o.type == "MESH" and o.data.bivar_series.is_series)
scene = bpy.context.scene
result["source"] = obj.data.bivar_series.source
result["engine"] = scene.render.engine
steps = {}
for frame in (3, 1, 2):
    scene.frame_set(frame)
    mesh = storage.load_object(obj)
    steps[str(frame)] = [obj.data.bivar_series.step, float(mesh.scalar.max())]
result["steps"] = steps
settings = scene.render.image_settings
settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
scene.view_settings.view_transform = "Standard"
scene.render.filepath = os.path.join(out, "anim_#")
assert bpy.ops.render.render(animation=True) == {"FINISHED"}
for frame in (1, 2, 3):
    np.save(os.path.join(out, f"anim_{frame}.npy"), read_exr(os.path.join(out, f"anim_{frame}.exr")))
# The packed file, with every step file gone: each frame still shows its step.
for name in os.listdir(folder):
    if name.endswith((".vtu", ".pvd")):
        os.remove(os.path.join(folder, name))
bpy.ops.wm.open_mainfile(filepath=os.path.join(folder, "series_packed.blend"))
obj = next(o for o in bpy.data.objects if o.type == "MESH" and o.data.bivar_series.is_series)
packed = {}
for frame in (3, 1, 2):
    scene = bpy.context.scene
    scene.frame_set(frame)
    mesh = storage.load_object(obj)
    packed[str(frame)] = [obj.data.bivar_series.step, float(mesh.scalar.max())]
result["packed_steps"] = packed
result["packed_bytes"] = obj.data.bivar_series.packed_bytes
report(result, os.path.join(out, "session_series_reload.json"))
