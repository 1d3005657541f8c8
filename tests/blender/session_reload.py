"""Session 2 (a fresh process, the source files gone): reopen the .blend, check the tet data, render.

The extension is enabled before the file is opened (module mode reads no
saved preferences), so the scene keeps the bivar engine. argv: out folder of session 1.
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, render_exr, report, sub  # noqa: E402

out = sys.argv[-1]
result = {"enable_s": enable()}
start = time.perf_counter()
bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "scene.blend"))
result["open_s"] = time.perf_counter() - start
storage = sub("blender.storage")
histogram = sub("blender.histogram")
convert = sub("blender.nodes.convert")
checks = {}
for name in ("lox_vtk", "lox_vtu", "notch", "bluntfin_vtu", "bluntfin"):
    obj = bpy.data.objects[name]
    start = time.perf_counter()
    mesh = storage.load_object(obj)
    seconds = time.perf_counter() - start
    ref = np.load(os.path.join(out, f"{name}.npz"))
    checks[name] = {"identical": {k: bool(np.array_equal(ref[k], getattr(mesh, k))) for k in ref.files},
                    "dtypes": {k: str(getattr(mesh, k).dtype) for k in ref.files},
                    "load_s": seconds, "source_exists": os.path.exists(obj.data.bivar_tets.source),
                    "tree": obj.bivar.tree.name if obj.bivar.tree else None,
                    "histogram_error": histogram.update(obj),
                    "tf": convert.tree_to_dict(obj.bivar.tree)}
result["objects"] = checks
result["trees"] = sorted(t.name for t in bpy.data.node_groups)
result["shared_tree"] = bpy.data.objects["lox_vtu"].bivar.tree == bpy.data.objects["lox_vtk"].bivar.tree
scene = bpy.context.scene
result["engine"] = scene.render.engine
np.save(os.path.join(out, "render_reloaded.npy"), render_exr(scene, os.path.join(out, "render_reloaded.exr")))
report(result, os.path.join(out, "session_reload.json"))
