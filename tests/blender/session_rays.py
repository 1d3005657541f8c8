"""Ray path session: the installed extension's `GPUPass` draws the test's cases with method rays/auto.

argv: zip, cases folder (cases.json, meshes.npz from test_blender_rays.py), samples folder (the LOX
sample), out folder. Each case is rendered through `GPUPass.render` (and one through `GPUPass.draw`
onto an offscreen); the images go to out/images.npz, what each frame recorded (method, why,
layers, errors) to out/session_rays.json. Then the volume's Method setting: the LOX sample
imported, rendered (F12) with Method "Ray Casting", saved and reopened.
"""
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, report, sub  # noqa: E402

import gpu  # noqa: E402
import mathutils  # noqa: E402

zip_path, cases_dir, samples, out = sys.argv[-4:]
result = {"install_s": install(zip_path)}
scene = bpy.context.scene
scene.render.engine = "BIVAR"   # the extension's engine (bl_use_gpu_context)
scene.render.resolution_x = scene.render.resolution_y = 4
bpy.ops.render.render()   # makes the GPU context (4.2-5.0: nothing in gpu works before a render)

gpu_pass = sub("blender.gpu_pass")
gpu_rays = sub("blender.gpu_rays")
build_mesh = sub("core.mesh").build_mesh
read_mesh = sub("io.readers").read_mesh
parse_tf = sub("core.transfer").parse_transfer_function
camera_from_dict = sub("core.camera").camera_from_dict
plan = sub("plan")

with open(os.path.join(cases_dir, "cases.json")) as handle:
    spec = json.load(handle)
arrays = np.load(os.path.join(cases_dir, "meshes.npz"))
passes = {}


def drawer(key):
    if key not in passes:
        source = spec["meshes"][key]
        if source is not None:   # a file the extension reads itself
            mesh = read_mesh(source)
        else:
            mesh = build_mesh(arrays[f"{key}_points"], arrays[f"{key}_tets"], arrays[f"{key}_scalar"],
                              scalar_name="f", gmag=arrays[f"{key}_gmag"])
        passes[key] = gpu_pass.GPUPass(mesh)
    return passes[key]


images, cases = {}, {}
result["compute"] = gpu_rays.compute_available()
result["first_layers"] = gpu_rays.FIRST_LAYERS
for case in spec["cases"]:
    name = case["name"]
    view = plan.View.from_camera(camera_from_dict(case["camera"]))
    stats = plan.FrameStats()
    entry = {}
    clock = time.perf_counter()
    try:
        images[name] = drawer(case["mesh"]).render(parse_tf(case["tf"]), view, mode=case["mode"],
                                                   n_parts=case["n_parts"], method=case["method"], stats=stats)
    except Exception as error:   # recorded: the test checks which cases refuse and with what message
        entry["error"], entry["error_type"] = str(error), type(error).__name__
    entry.update(seconds=time.perf_counter() - clock, method=stats.method, reason=stats.method_reason,
                 layers=stats.ray_layers, visited=stats.cells_visited)
    cases[name] = entry

# Cases drawn again in tiles, each with the boundary faces that reach it (RayPlan.faces): the same frame.
result["tiles"] = {}
for name, regions in spec["tiles"].items():
    case = next(c for c in spec["cases"] if c["name"] == name)
    view, tf, d = plan.View.from_camera(camera_from_dict(case["camera"])), parse_tf(case["tf"]), drawer(case["mesh"])
    frame = dict(mode=case["mode"], n_parts=case["n_parts"])
    assembled, fewest = np.zeros_like(images[name]), d.planner.rays.n_faces
    for x0, y0, w, h in regions:
        stats = plan.FrameStats()
        rows = slice(view.height - y0 - h, view.height - y0)
        assembled[rows, x0:x0 + w] = d.render(tf, view.tile(x0, y0, w, h), method="rays", stats=stats, **frame)
        fewest = min(fewest, stats.entry_faces)
    result["tiles"][name] = {"same": bool(np.array_equal(assembled, images[name])), "fewest": int(fewest),
                             "faces": int(d.planner.rays.n_faces)}

# Cases drawn again with every entry layer drawing the first layer's faces (RayPlan.next_layer_corners off).
result["layers"] = {}
planner_module = sub("plan.planner")
for name in spec["layers"]:
    case = next(c for c in spec["cases"] if c["name"] == name)
    view, tf, d = plan.View.from_camera(camera_from_dict(case["camera"])), parse_tf(case["tf"]), drawer(case["mesh"])
    frame = dict(mode=case["mode"], n_parts=case["n_parts"], method="rays")
    stats, every_stats = plan.FrameStats(), plan.FrameStats()
    image = d.render(tf, view, stats=stats, **frame)
    kept, planner_module.LAYER_FACES_KEPT = planner_module.LAYER_FACES_KEPT, 0.0
    try:
        every = d.render(tf, view, stats=every_stats, **frame)
    finally:
        planner_module.LAYER_FACES_KEPT = kept
    result["layers"][name] = {"same": bool(np.array_equal(image, every) and np.array_equal(image, images[name])),
                              "layer_faces": list(map(int, stats.layer_faces)),
                              "every_layer_faces": list(map(int, every_stats.layer_faces))}

# Previews (View.scaled) with a scene depth: each keeps its own pixels' depths; drawn beside the whole depth
# image sampled at depth_scale texels per pixel (what a preview uploaded before).
previewed = next(c for c in spec["cases"] if c["name"] == spec["previews"]["case"])
view = dataclasses.replace(plan.View.from_camera(camera_from_dict(previewed["camera"])),
                           clip_rows=arrays["preview_clip_rows"], scene_depth=arrays["preview_depth"])
result["previews_depth_shapes"] = []
for factor in spec["previews"]["factors"]:
    preview = view.scaled(factor)
    result["previews_depth_shapes"].append(list(preview.scene_depth.shape))
    whole = dataclasses.replace(view, width=preview.width, height=preview.height,
                                depth_scale=view.width / preview.width)
    for method in ("rays", "pt"):
        for label, v in (("new", preview), ("old", whole)):
            images[f"preview-{method}-{factor}-{label}"] = drawer(previewed["mesh"]).render(
                parse_tf(previewed["tf"]), v, mode=previewed["mode"], n_parts=previewed["n_parts"], method=method)

# GPUPass.draw composites the ray image over the bound framebuffer (premultiplied).
first = spec["cases"][0]
view = plan.View.from_camera(camera_from_dict(first["camera"]))
width, height = view.rect[2:]
offscreen = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
with offscreen.bind():
    fb = gpu.state.active_framebuffer_get()
    fb.clear(color=(0.0, 0.0, 0.0, 0.0))
    stats = plan.FrameStats()
    drawer(first["mesh"]).draw(parse_tf(first["tf"]), view, mode=first["mode"], n_parts=first["n_parts"],
                               method="rays", stats=stats)
    images["draw"] = gpu_pass.read_pixels(fb, width, height)
offscreen.free()
result["draw_method"] = stats.method

# Tables over many texture layers (past 2 rows here, layers of 2 rows, 2,048 cells: the Blunt Fin spans 110):
# the same image.
interface = sub("plan.interface")
blunt = next(c for c in spec["cases"] if c["name"].startswith("bluntfin"))
kept = interface.RAY_ROWS_ONE_LAYER, interface.RAY_ROWS_PER_LAYER, interface.RAY_CELLS_PER_LAYER
blunt_frame = dict(tf=parse_tf(blunt["tf"]), view=plan.View.from_camera(camera_from_dict(blunt["camera"])),
                   mode=blunt["mode"], n_parts=blunt["n_parts"], method="rays")
single = drawer(blunt["mesh"]).render(**blunt_frame)
interface.RAY_ROWS_ONE_LAYER, interface.RAY_ROWS_PER_LAYER, interface.RAY_CELLS_PER_LAYER = 2, 2, 2048
try:
    layered = gpu_pass.GPUPass(drawer(blunt["mesh"]).mesh).render(**blunt_frame)
finally:
    interface.RAY_ROWS_ONE_LAYER, interface.RAY_ROWS_PER_LAYER, interface.RAY_CELLS_PER_LAYER = kept
result["layered_same"] = bool(np.array_equal(layered, single))
result["layered_alpha"] = float(layered[..., 3].max())

# The volume's Method setting: default auto; Ray Casting used by F12; saved in the .blend.
from common import render_exr  # noqa: E402
from lox_scene import lox_scene  # noqa: E402

engine, volumes, storage = sub("blender.engine"), sub("blender.volumes"), sub("blender.storage")
convert = sub("blender.nodes.convert")
W, H = 48, 40
scene, obj, cam = lox_scene(samples, W, H)
# With a GPU context (the interface has one) the import uploaded the ray path's tables; F12 below draws with them.
result["uploaded_at_import"] = volumes.get_pass(obj, storage.load_object(obj)).rays.uploaded()
# The imports compiled (and ran once) the programs of the viewport's first draw: that draw compiles none.
viewport = sub("blender.viewport")
programs = volumes.get_pass(obj, storage.load_object(obj)).rays._programs
result["programs_at_import"] = len(programs)
offscreen = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
with offscreen.bind():
    dg = bpy.context.evaluated_depsgraph_get()
    P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=W, y=H)
    first = viewport.ProgressiveView().redraw(dg, cam.matrix_world.normalized().inverted(), P, W, H, depth=True)
offscreen.free()
result["first_viewport_draw"] = {"state": first["state"], "programs": len(programs),
                                 "method": volumes.STATS.get(obj.name_full, {}).get("method")}
# A refinement whose last tiles lie beside the volume (the image moved up 40%: the lower rows are empty). The
# Statistics record keeps the reason of a pass that met the volume, not that of an empty tile.
RW, RH = 96, 72
offscreen = gpu.types.GPUOffScreen(RW, RH, format="RGBA32F")
progressive = viewport.ProgressiveView(budget=0.0)   # one tile a redraw, the last one the bottom rows
with offscreen.bind():
    dg = bpy.context.evaluated_depsgraph_get()
    P = mathutils.Matrix.Translation((0.0, 0.8, 0.0)) @ cam.evaluated_get(dg).calc_matrix_camera(dg, x=RW, y=RH)
    states = []
    while not states or states[-1] not in ("complete", "cached") and len(states) < 200:
        states.append(progressive.redraw(dg, cam.matrix_world.normalized().inverted(), P, RW, RH, depth=True)["state"])
offscreen.free()
result["refined_record"] = {"states": states, **{k: v for k, v in volumes.STATS.get(obj.name_full, {}).items()
                                                 if k in ("method", "method_reason")}}
result["method_default"] = obj.bivar.method
obj.bivar.method = "rays"
images["lox_rays"] = render_exr(scene, os.path.join(out, "lox_rays.exr"))
result["lox_record"] = {k: v for k, v in volumes.STATS.get(obj.name_full, {}).items()
                        if k in ("method", "method_reason", "where")}
dg = bpy.context.evaluated_depsgraph_get()
result["lox_camera"] = engine.camera_view(cam.evaluated_get(dg), dg, W, H).to_camera().to_dict()
result["lox_tf"] = convert.tree_to_dict(obj.bivar.tree)
world = volumes.world_mesh(storage.load_object(obj), obj.matrix_world)
np.savez(os.path.join(out, "lox_world_mesh.npz"),
         **{k: getattr(world, k) for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")})
name = obj.name
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "rays.blend"))
bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "rays.blend"))
result["method_reloaded"] = bpy.data.objects[name].bivar.method

np.savez(os.path.join(out, "images.npz"), **images)
result["cases"] = cases
report(result, os.path.join(out, "session_rays.json"))
