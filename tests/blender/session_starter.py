"""Starter session: import a sample (its tree is the starter transfer function), the Starter Transfer
Function operator on an edited tree, and Frame Camera on Volumes for a perspective and an orthographic
camera at a non-square size with a non-square pixel aspect; then an F12 render.

Writes, per camera, every vertex of the volume in the render camera's NDC (Blender's own projection) for
the test to check. argv: zip, samples folder, out folder.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, render_exr, report, sub  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
install(zip_path)
engine, storage, volumes = sub("blender.engine"), sub("blender.storage"), sub("blender.volumes")
convert = sub("blender.nodes.convert")
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
scene = bpy.context.scene
assert bpy.ops.import_mesh.bivar_tets(filepath=os.path.join(samples, "lox_post/post_tets.vtu")) == {"FINISHED"}
obj = bpy.context.active_object
obj.location, obj.rotation_euler, obj.scale = (3.0, -2.0, 1.0), (0.4, 0.1, -0.8), (1.5, 1.5, 0.7)
result = {"imported_widgets": [w["type"] for w in convert.tree_to_dict(obj.bivar.tree)["widgets"]]}

# An edited tree back to the starter: one box replaces the widgets, the operator puts the starter back.
assert bpy.ops.bivar.tf_import(filepath=os.path.join(samples, "lox_tf.json")) == {"FINISHED"}
result["edited_widgets"] = [w["type"] for w in convert.tree_to_dict(obj.bivar.tree)["widgets"]]
assert bpy.ops.bivar.tree_starter() == {"FINISHED"}
result["starter_widgets"] = [w["type"] for w in convert.tree_to_dict(obj.bivar.tree)["widgets"]]

scene.render.engine = engine.ENGINE_ID
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 80, 50, 100
scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 1.25, 1.0
scene.render.film_transparent = True
points = volumes.world_mesh(storage.load_object(obj), obj.matrix_world).points
cases = {}
for kind in ("PERSP", "ORTHO"):
    if scene.camera is not None:
        bpy.data.objects.remove(scene.camera)
    assert bpy.ops.bivar.frame_camera(fill=0.9) == {"FINISHED"}   # no camera: one is made
    cam = scene.camera
    if kind == "ORTHO":   # turn it and make it orthographic, then frame again
        cam.data.type = "ORTHO"
        cam.rotation_euler = (0.9, 0.2, 2.0)
        bpy.context.view_layer.update()
        assert bpy.ops.bivar.frame_camera(fill=0.9) == {"FINISHED"}
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    V, P = engine.camera_matrices(cam.evaluated_get(dg), dg, 80, 50)
    clip = (P @ V @ np.c_[points, np.ones(len(points))].T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    image = render_exr(scene, os.path.join(out, f"{kind}.exr"))
    cases[kind] = {"ndc_max": np.abs(ndc).max(axis=0).tolist(), "w_min": float(clip[:, 3].min()),
                   "alpha_max": float(image[..., 3].max()), "alpha_edges": float(max(
                       image[0, :, 3].max(), image[-1, :, 3].max(), image[:, 0, 3].max(), image[:, -1, 3].max()))}
result["cases"] = cases
report(result, os.path.join(out, "session_starter.json"))
