"""Gallery session: every gallery entry's scene built by scripts/gallery_scene.py, rendered with F12.

The scene builder runs on the installed extension's own gallery definition
(``bl_ext.user_default.bivar.gallery``). Each render's Combined pass is
saved as float EXR, read back and stored as .npy for the test, with the
camera the engine derived from the Blender camera. Then one entry is built
as a ready scene (opaque over the World colour, PNG), saved as a .blend,
opened again and rendered as ``blender -b file.blend -f 1`` does (frame 1
of an animation render to the scene's own output path).
argv: zip, samples folder, scripts folder, out folder, width, height, entries ("all" or names
separated by commas).
"""
import importlib
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import MODULE, bpy, install, render_exr, report, sub  # noqa: E402

zip_path, samples, scripts, out, width, height, entries = sys.argv[-7:]
W, H = int(width), int(height)
sys.path.insert(0, scripts)
import gallery_scene  # noqa: E402

result = {"install_s": install(zip_path)}
package = importlib.import_module(MODULE)
gallery = sub("gallery")
engine = sub("blender.engine")


cases = {}
for item in [e for e in gallery.GALLERY if entries == "all" or e.name in entries.split(",")]:
    clock = time.perf_counter()
    obj, cam = gallery_scene.build_scene(package, item.name, samples, width=W, height=H, transparent=True)
    scene = bpy.context.scene
    np.save(os.path.join(out, item.name + ".npy"), render_exr(scene, os.path.join(out, item.name + ".exr")))
    dg = bpy.context.evaluated_depsgraph_get()
    view = engine.camera_view(cam.evaluated_get(dg), dg, W, H)
    cases[item.name] = {"camera": view.to_camera().to_dict(), "mode": obj.bivar.mode,
                        "segments": obj.bivar.segments, "engine": scene.render.engine,
                        "seconds": time.perf_counter() - clock}

# A ready scene: saved, opened again, rendered like `blender -b notch_sine.blend -f 1`.
gallery_scene.build_scene(package, "notch_sine", samples, width=W, height=H)
blend = os.path.join(out, "notch_sine.blend")
bpy.ops.wm.save_as_mainfile(filepath=blend)
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
assert bpy.ops.render.render(animation=True) == {"FINISHED"}   # frame_start = frame_end = 1
result["ready"] = {"engine": scene.render.engine, "filepath": scene.render.filepath,
                   "written": sorted(f for f in os.listdir(out) if f.startswith("notch_sine_")),
                   "transparent": scene.render.film_transparent, "world": list(scene.world.color)}
result["cases"] = cases
report(result, os.path.join(out, "session_gallery.json"))
