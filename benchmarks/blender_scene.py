"""The scene both Blender benchmarks start from: bpy in module mode, the repository's add-on, a sample.

``sample_scene(name)`` registers the add-on (``BLENDER_USER_RESOURCES`` in a
temporary folder, removed at exit), imports the sample through the importer with its transfer
function, and points a new scene camera like the sample's ``bivar-camera/1``
with the bivar render engine selected. Returns ``(obj, cam, target)``. With
``gpu_first`` it makes Blender's GPU context before the import, as the
interface has it (the import then uploads the ray path's tables).
"""
from __future__ import annotations

import atexit
import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = {"bluntfin": ("samples/bluntfin/bluntfin_tets.vtu", "samples/bluntfin_tf.json", "samples/bluntfin_camera.json"),
           "lox": ("samples/lox_post/post_tets.vtu", "samples/lox_tf.json", "samples/lox_camera.json"),
           # the whole LOx Post grid, 616,050 tets: written into out/lox_full by bench_oneshot.prepare
           "lox616": ("out/lox_full/lox616_tets.vtu", "out/lox_full/lox616_tf.json", "out/lox_full/lox616_camera.json")}


def sample_scene(name: str, gpu_first: bool = False):
    if "BLENDER_USER_RESOURCES" not in os.environ:   # a folder of this run's, removed when it ends
        folder = tempfile.mkdtemp(prefix="bivar_bench_")
        atexit.register(shutil.rmtree, folder, True)
        os.environ["BLENDER_USER_RESOURCES"] = folder
    sys.path.insert(0, str(ROOT))
    import bpy
    import mathutils

    import bivar
    from bivar.blender import engine

    bivar.register()
    if name == "lox616":
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import bench_oneshot

        bench_oneshot.prepare((1024, 768))
    mesh_path, tf_path, cam_path = (ROOT / p for p in SAMPLES[name])
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scene = bpy.context.scene
    spec = json.loads(cam_path.read_text())
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    eye, target = mathutils.Vector(spec["position"]), mathutils.Vector(spec["target"])
    cam.location = eye
    cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
    cam.data.sensor_fit = "VERTICAL"
    cam.data.angle_y = math.radians(spec["fov_y"])
    scene.render.engine = engine.ENGINE_ID
    if gpu_first:   # a 4x4 render of the empty scene makes the GPU context, which the interface has at an import
        scene.render.resolution_x = scene.render.resolution_y = 4
        bpy.ops.render.render()
    assert bpy.ops.import_mesh.bivar_tets(filepath=str(mesh_path)) == {"FINISHED"}
    obj = bpy.context.active_object
    assert bpy.ops.bivar.tf_import(filepath=str(tf_path), new_tree=True) == {"FINISHED"}
    return obj, cam, target
