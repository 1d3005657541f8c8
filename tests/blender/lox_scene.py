"""The scene the render sessions start from: the LOX sample imported, moved and turned, a camera on it.

`lox_scene` empties the scene, imports ``lox_post/post_tets.vtu`` and
``lox_tf.json`` from `samples` through the operators, places the object
(location, rotation, `scale`), points a 40 mm camera from the object's
(5.5, -6.5, 5.0) at `target_local` (object frame; default the mesh centre),
and selects the bivar engine at `width` x `height`, Film > Transparent.
"""
import os

from common import bpy, sub

import mathutils


def lox_scene(samples, width, height, *, scale=(1.0, 1.0, 1.0), target_local=None):
    """(scene, volume object, camera object)."""
    engine, storage = sub("blender.engine"), sub("blender.storage")
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    assert bpy.ops.import_mesh.bivar_tets(filepath=os.path.join(samples, "lox_post/post_tets.vtu")) == {"FINISHED"}
    obj = bpy.context.active_object
    assert bpy.ops.bivar.tf_import(filepath=os.path.join(samples, "lox_tf.json"), new_tree=True) == {"FINISHED"}
    obj.location = (0.5, -0.3, 0.2)
    obj.rotation_euler = (0.3, -0.2, 0.7)
    obj.scale = scale
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.context.view_layer.update()
    M = obj.matrix_world.copy()
    if target_local is None:
        target_local = storage.load_object(obj).points.mean(axis=0)
    eye, target = M @ mathutils.Vector((5.5, -6.5, 5.0)), M @ mathutils.Vector(tuple(target_local))
    cam.location = eye
    cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 40.0
    cam.data.sensor_fit = "AUTO"
    scene.render.engine = engine.ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    scene.render.film_transparent = True
    bpy.context.view_layer.update()
    return scene, obj, cam
