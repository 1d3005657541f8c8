"""Render-farm readiness, one session per farm step: a .blend made here renders the same frames
anywhere, whole (``blender -b farm.blend -a``) or split into frame ranges over processes
(``blender -b farm.blend -s K -e K -a``, what Flamenco and Deadline run per task).

argv: ``make ZIP SAMPLES FOLDER``  - install the extension, build the LOX scene (the volume turns
                                     over frames 1-3), output '//frames/f_####' (32-bit EXR), save
                                     FOLDER/farm.blend with every path relative;
      ``render BLEND FIRST LAST``   - open BLEND and render frames FIRST..LAST as -s/-e/-a do.
The test runs the render steps from other working folders and on a copy in another folder; each
render step also saves its frames' pixels as .npy beside the EXRs (whose headers hold dates and paths).
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, install, read_exr, report  # noqa: E402

mode = sys.argv[-4]   # make | render
if mode == "make":
    zip_path, samples, folder = sys.argv[-3:]
    from lox_scene import lox_scene
    result = {"enable_s": install(zip_path)}
    scene, obj, _ = lox_scene(samples, 40, 30)
    for frame, angle in ((1, 0.0), (3, 50.0)):      # the volume turns: every frame differs
        obj.rotation_euler[2] = math.radians(angle)
        obj.keyframe_insert("rotation_euler", index=2, frame=frame)
    scene.frame_start, scene.frame_end = 1, 3
    scene.view_settings.view_transform = "Standard"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
    scene.render.filepath = "//frames/f_####"
    # Uncompressed, so the test can look for absolute paths in the file's bytes.
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(folder, "farm.blend"), compress=False, relative_remap=True)
    result["source"] = obj.data.bivar_tets.source
    report(result, os.path.join(folder, "session_farm_make.json"))
else:
    blend, first, last = sys.argv[-3:]
    enable()
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = int(first), int(last)
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    import numpy as np
    frames = os.path.join(os.path.dirname(blend), "frames")
    for frame in range(int(first), int(last) + 1):   # the pixels (the EXR header holds dates and the file name)
        np.save(os.path.join(frames, f"f_{frame:04d}.npy"), read_exr(os.path.join(frames, f"f_{frame:04d}.exr")))
    report({"cwd": os.getcwd(), "engine": scene.render.engine, "filepath": scene.render.filepath},
           os.path.join(os.path.dirname(blend), f"session_farm_render_{first}_{last}.json"))
