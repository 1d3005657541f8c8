"""Session 1: install the zip, import every sample, check the objects, render, save a .blend.

Also: the reader's notes as the import operator's reports (printed to stdout
in background mode, where the test reads them); one engine render of the LOX
object at 64 x 48 for the test's CPU reference; the spec's camera of Blender
cameras at non-square resolutions. argv: zip, samples folder (a copy the test
deletes afterwards), out folder.
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, render_exr, report, sub  # noqa: E402

from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
import mathutils  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
result = {"install_s": install(zip_path)}
native = sub("io.native")
storage = sub("blender.storage")
volumes = sub("blender.volumes")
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


def panel_keys(data):
    """The keys the Custom Properties panel lists, filtered as rna_prop_ui does without Developer
    Extras: registered properties are not listed (4.x keeps them among the ID properties, 5.x apart)."""
    registered = {prop.identifier for prop in data.bl_rna.properties if prop.is_runtime}
    return [key for key in data.keys() if key not in registered]


objects = {}
for key, (rel, options) in files.items():
    path = os.path.join(samples, rel)
    start = time.perf_counter()
    assert bpy.ops.import_mesh.bivar_tets(filepath=path, **options) == {"FINISHED"}
    seconds = time.perf_counter() - start
    obj = bpy.context.active_object
    # The import prepared the cells and the ray geometry, offered to the object's passes.
    offered = volumes._OFFERED.get(obj.name_full)
    prepared = (offered is not None and offered[0] is storage.load_object(obj)
                and offered[1].ray_geometry is not None and offered[1].n_cells == offered[0].n_tets)
    # No GPU context yet (background mode, nothing rendered): no pass, nothing uploaded, no error.
    passes_at_import = [key for key in volumes._PASSES if key[0] == obj.name_full]
    obj.name = key
    mesh = native.read_native(path, **options)
    stored = storage.load_object(obj)
    same = {k: bool(np.array_equal(getattr(mesh, k), getattr(stored, k)))
            for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")}
    faces = storage.boundary_triangles(mesh.tets)
    objects[key] = {"seconds": seconds, "same": same, "prepared": prepared, "passes_at_import": passes_at_import, "n_tets": stored.n_tets,
                    "n_points": stored.n_points, "n_degenerate": stored.n_degenerate,
                    "proxy_faces": len(obj.data.polygons), "boundary_faces": len(faces),
                    "proxy_vertices": len(obj.data.vertices), "tree": obj.bivar.tree.name,
                    "histogram": obj.bivar.histogram.name if obj.bivar.histogram else None,
                    "scalar_name": obj.data.bivar_tets.scalar_name,
                    "gmag_name": obj.data.bivar_tets.gmag_name,
                    "custom_props_panel_keys": panel_keys(obj.data)}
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

# The reader's notes as reports: two hexahedra (split into tets) with a cell array (averaged).
hexes = os.path.join(out, "two_hexes.vtk")
with open(hexes, "w") as handle:
    handle.write("# vtk DataFile Version 3.0\ntwo hexahedra, cell data\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                 "POINTS 12 float\n" + "".join(f"{x} {y} {z}\n" for z in (0, 1) for y in (0, 1) for x in (0, 1, 2))
                 + "CELLS 2 18\n8 0 1 4 3 6 7 10 9\n8 1 2 5 4 7 8 11 10\nCELL_TYPES 2\n12\n12\n"
                 "CELL_DATA 2\nSCALARS temperature float 1\nLOOKUP_TABLE default\n1.0\n3.0\n")
assert bpy.ops.import_mesh.bivar_tets(filepath=hexes) == {"FINISHED"}
result["hex_notes"] = list(storage.load_object(bpy.context.active_object).notes)

# One engine render (F12's path) of the LOX object alone, 64 x 48, for the CPU reference.
engine = sub("blender.engine")
convert = sub("blender.nodes.convert")
scene = bpy.context.scene
lox = bpy.data.objects["lox_vtk"]
for obj in bpy.data.objects:
    obj.hide_render = obj is not lox
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
scene.camera = cam
eye, target = mathutils.Vector((5.5, -6.5, 5.0)), mathutils.Vector((0.0, 0.0, 0.5))
cam.location = eye
cam.rotation_euler = (target - eye).to_track_quat("-Z", "Y").to_euler()
cam.data.lens = 40.0
scene.render.engine = engine.ENGINE_ID
scene.render.film_transparent = True
dg = bpy.context.evaluated_depsgraph_get()


def spec_camera(width, height):
    scene.render.resolution_x, scene.render.resolution_y = width, height
    bpy.context.view_layer.update()
    return engine.camera_view(cam.evaluated_get(dg), dg, width, height).to_camera().to_dict()


# The spec's camera at non-square sizes (pixel aspect 1), perspective and orthographic, with
# Blender's own projection of the LOX box corners (normalized frame x, y; depth) to compare.
corners = [lox.matrix_world @ mathutils.Vector(c) for c in lox.bound_box]
cameras = []
for cam_type in ("PERSP", "ORTHO"):
    cam.data.type = cam_type
    cam.data.ortho_scale = 9.0
    for width, height in ((64, 48), (960, 540), (1920, 1080), (1080, 1920)):
        case = {"type": cam_type, "size": [width, height], "points": [list(c) for c in corners]}
        try:
            case["camera"] = spec_camera(width, height)
        except Exception as exc:
            case["error"] = str(exc)
        case["blender"] = [list(world_to_camera_view(scene, cam, c)) for c in corners]
        cameras.append(case)
cam.data.type = "PERSP"
scene.render.pixel_aspect_x = 2.0
try:
    spec_camera(64, 48)
    result["pixel_aspect_2"] = None
except Exception as exc:
    result["pixel_aspect_2"] = str(exc)
scene.render.pixel_aspect_x = 1.0
result["spec_cameras"] = cameras

scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
bpy.context.view_layer.update()
start = time.perf_counter()
image = render_exr(scene, os.path.join(out, "render.exr"))
result["render"] = {"seconds": time.perf_counter() - start, "camera": spec_camera(64, 48),
                    "tf": convert.tree_to_dict(lox.bivar.tree), "mode": lox.bivar.mode,
                    "segments": lox.bivar.segments}
np.save(os.path.join(out, "render.npy"), image)

blend = os.path.join(out, "scene.blend")
start = time.perf_counter()
bpy.ops.wm.save_as_mainfile(filepath=blend)
result["save_s"] = time.perf_counter() - start
result["blend_bytes"] = os.path.getsize(blend)
report(result, os.path.join(out, "session_import.json"))
