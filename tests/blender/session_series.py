"""Time series in Blender, session 1: import a .pvd as one object, step by frame, render, change the scalar, save.

argv: zip, the folder holding the series (series.pvd, flow_0000.vtu ... written by the test) and out.
The step shown on each frame is checked from the stored scalar (the field is known: s = (1 + t) x + y - z/2);
renders of frames 1-3 are compared by the test with renders of the single step files and with session 2's.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, render_exr, report, sub  # noqa: E402

import mathutils  # noqa: E402

zip_path, folder, out = sys.argv[-3:]
result = {"enable_s": install(zip_path)}
storage = sub("blender.storage")
engine = sub("blender.engine")
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 1, 3
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "series.blend"))   # saved first: '//' paths


def field(points, t):
    return (1.0 + t) * points[:, 0] + points[:, 1] - 0.5 * points[:, 2]


def shown(obj):
    """(step, the step whose field the stored scalar is, by least error)."""
    mesh = storage.load_object(obj)
    errors = [float(np.abs(mesh.scalar - field(mesh.points, t)).max()) for t in TIMES]
    return obj.data.bivar_series.step, int(np.argmin(errors)), min(errors)


TIMES = (0.0, 0.5, 1.25)
bad = os.path.join(folder, "bad.pvd")
with open(bad, "w") as handle:
    handle.write('<VTKFile type="Collection"><Collection><DataSet timestep="0" file="../escape.vtu"/>'
                 "</Collection></VTKFile>")
objects_before = len(bpy.data.objects)
try:   # an operator's ERROR report is a RuntimeError in background mode
    result["bad_import"] = sorted(bpy.ops.import_mesh.bivar_tets(filepath=bad))
except RuntimeError as exc:
    result["bad_import"] = str(exc)
result["bad_created"] = len(bpy.data.objects) - objects_before

assert bpy.ops.import_mesh.bivar_tets(filepath=os.path.join(folder, "series.pvd")) == {"FINISHED"}
obj = bpy.context.active_object
settings = obj.data.bivar_series
result["object"] = {"name": obj.name, "n_steps": settings.n_steps, "source": settings.source,
                    "times": list(settings["times"]), "objects": len(bpy.data.objects) - objects_before,
                    "histogram_s_range": list(obj.bivar.histogram_s_range)}
result["starter_widgets"] = sub("blender.nodes.convert").tree_to_dict(obj.bivar.tree)["widgets"]
frames = {}
for frame in (1, 2, 3, 7, 0, -5, 2):
    scene.frame_set(frame)
    frames[str(frame)] = shown(obj)
result["frames"] = frames
settings.speed = 0.5
settings.frame_offset = 1
half = {}
for frame in (1, 2, 3, 4, 5, 6):
    scene.frame_set(frame)
    half[str(frame)] = shown(obj)[:2]
result["half_speed"] = half
settings.speed, settings.frame_offset = 1.0, 1

# A camera, the bivar engine, frames 1-3 rendered (F12's path each frame).
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
scene.camera = cam
eye, target = mathutils.Vector((5.0, -4.0, 3.5)), mathutils.Vector((1.0, 0.75, 0.5))
cam.location = eye
cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
scene.render.engine = engine.ENGINE_ID
scene.render.film_transparent = True
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 24, 100
# A transfer function that sees every step (the starter one is made from step 0's values alone).
sub("blender.nodes.convert").dict_to_tree({"format": "bivar-tf/1", "widgets": [
    {"type": "gaussian", "center": [2.5, 2.0], "sigma": [1.5, 2.0], "color": [1.0, 0.6, 0.2], "opacity": 1.5}]},
    obj.bivar.tree)
for other in bpy.data.objects:   # the start-up scene's cube would hide part of the volume
    other.hide_render = other not in (obj, cam)
for frame in (1, 2, 3):
    scene.frame_set(frame)
    np.save(os.path.join(out, f"series_{frame}.npy"), render_exr(scene, os.path.join(out, f"series_{frame}.exr")))

# The single step files, each imported on its own with the series' tree, rendered alone at frame 1.
scene.frame_set(1)
for k in range(3):
    assert bpy.ops.import_mesh.bivar_tets(filepath=os.path.join(folder, f"flow_{k:04d}.vtu"),
                                          new_tree=False) == {"FINISHED"}
    single = bpy.context.active_object
    single.bivar.tree = obj.bivar.tree
    for other in bpy.data.objects:
        other.hide_render = other not in (single, cam)
    np.save(os.path.join(out, f"single_{k}.npy"), render_exr(scene, os.path.join(out, f"single_{k}.exr")))
    bpy.data.objects.remove(single)
obj.hide_render = False

bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "series.blend"))
result["saved_source"] = obj.data.bivar_series.source

# Packed: every step in the .blend (session 2 opens it with the step files gone); the scalar cannot change then.
series_module = sub("blender.series")
result["packed_bytes"] = series_module.pack_series(obj.data)
try:
    series_module.change_scalar(obj, "t", None)
    result["change_while_packed"] = "accepted"
except ValueError as exc:
    result["change_while_packed"] = str(exc)
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "series_packed.blend"))
series_module.unpack_series(obj.data)

# The scalar changed after import: 't' (the step's time at every point), at every step; a wrong name changes nothing.
change = series_module.change_scalar
result["change_message"] = change(obj, "t", None)
after = {}
for frame in (1, 2, 3):
    scene.frame_set(frame)
    mesh = storage.load_object(obj)
    after[str(frame)] = [mesh.scalar_name, float(mesh.scalar.min()), float(mesh.scalar.max())]
result["after_change"] = after
result["after_change_ranges_s"] = list(obj.bivar.histogram_s_range)
try:
    change(obj, "no_such_array", None)
    result["bad_change"] = "accepted"
except Exception as exc:
    result["bad_change"] = str(exc)
result["scalar_after_bad_change"] = storage.load_object(obj).scalar_name
report(result, os.path.join(out, "session_series.json"))
