"""Session 1: install the zip, import every sample, check the objects, save a .blend.

argv: zip, samples folder (a copy the test deletes afterwards), out folder.
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, report, sub  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
result = {"install_s": install(zip_path)}
native = sub("io.native")
storage = sub("blender.storage")
resources = sub("resources")
shaderlib = sub("shaderlib")
result["lut_dir"] = str(resources.resource_dir("lut"))
result["shader_dir"] = str(shaderlib.shader_dir()) if hasattr(shaderlib, "shader_dir") else ""
result["pyvista_loaded"] = any(m.split(".")[0] in ("pyvista", "vtk", "vtkmodules", "matplotlib")
                               for m in sys.modules)

# Clean scene: no default cube in the way.
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)

files = {"lox_vtk": ("lox_post/post.vtk", {}), "lox_vtu": ("lox_post/post_tets.vtu", {}),
         "notch": ("notch_stress/notch_stress_fixed.vtk", {}),
         "bluntfin_vtu": ("bluntfin/bluntfin_tets.vtu", {"gmag": "VelocityMagnitude"}),
         "bluntfin": ("bluntfin/bluntfinxyz.bin", {"scalar": "Density"})}
objects = {}
for key, (rel, options) in files.items():
    path = os.path.join(samples, rel)
    start = time.perf_counter()
    assert bpy.ops.import_mesh.bivar_tets(filepath=path, **options) == {"FINISHED"}
    seconds = time.perf_counter() - start
    obj = bpy.context.active_object
    obj.name = key
    mesh = native.read_native(path, **options)
    stored = storage.load_object(obj)
    same = {k: bool(np.array_equal(getattr(mesh, k), getattr(stored, k)))
            for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")}
    faces = storage.boundary_triangles(mesh.tets)
    objects[key] = {"seconds": seconds, "same": same, "n_tets": stored.n_tets,
                    "n_points": stored.n_points, "n_degenerate": stored.n_degenerate,
                    "proxy_faces": len(obj.data.polygons), "boundary_faces": len(faces),
                    "proxy_vertices": len(obj.data.vertices), "tree": obj.bivar.tree.name,
                    "histogram": obj.bivar.histogram.name if obj.bivar.histogram else None,
                    "scalar_name": obj.data.bivar_tets.scalar_name,
                    "gmag_name": obj.data.bivar_tets.gmag_name,
                    "custom_props_panel_keys": list(obj.data.keys())}
    np.savez(os.path.join(out, f"{key}.npz"), points=stored.points, tets=stored.tets,
             scalar=stored.scalar, gmag=stored.gmag, gradient=stored.gradient)
result["objects"] = objects

# Two objects sharing one tree.
bpy.data.objects["lox_vtu"].bivar.tree = bpy.data.objects["lox_vtk"].bivar.tree

# A bad file: an error report, and nothing new in the file.
counts = lambda: (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.node_groups),  # noqa: E731
                  len(bpy.data.images))
before = counts()
bad = os.path.join(out, "bad.vtu")
with open(bad, "wb") as handle:
    handle.write(open(os.path.join(samples, "lox_post/post_tets.vtu"), "rb").read()[:20000])
try:
    bpy.ops.import_mesh.bivar_tets(filepath=bad)
    result["bad_error"] = None
except RuntimeError as exc:
    result["bad_error"] = str(exc)
result["bad_unchanged"] = counts() == before

blend = os.path.join(out, "scene.blend")
start = time.perf_counter()
bpy.ops.wm.save_as_mainfile(filepath=blend)
result["save_s"] = time.perf_counter() - start
result["blend_bytes"] = os.path.getsize(blend)
report(result, os.path.join(out, "session_import.json"))
