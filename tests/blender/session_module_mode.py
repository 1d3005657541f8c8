"""A new bpy process that opens a .blend BEFORE enabling bivar (the mistake README's example avoids).

Module mode reads no saved preferences, so the extension is not enabled yet:
while it is not, the scene's engine reads as EEVEE (and F12 would use it).
The file keeps the engine's name: enabling afterwards brings it back, and a
copy saved before enabling keeps it too. argv: .blend (saved with the bivar engine), out folder.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, render_exr, report  # noqa: E402

import numpy as np  # noqa: E402

blend, out = sys.argv[-2:]
bpy.ops.wm.open_mainfile(filepath=blend)
result = {"engine_opened_first": bpy.context.scene.render.engine}
copy = os.path.join(out, "saved_before_enabling.blend")
bpy.ops.wm.save_as_mainfile(filepath=copy, copy=True)
enable()
result["engine_enabled_after"] = bpy.context.scene.render.engine
np.save(os.path.join(out, "render_enabled_after.npy"),
        render_exr(bpy.context.scene, os.path.join(out, "render_enabled_after.exr")))
bpy.ops.wm.open_mainfile(filepath=copy)
result["engine_of_the_copy"] = bpy.context.scene.render.engine
report(result, os.path.join(out, "session_module_mode.json"))
