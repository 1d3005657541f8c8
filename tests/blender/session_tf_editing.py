"""Transfer-function editing session: the extension widgets' nodes, presets, histogram zoom and log scale.

argv: zip, samples folder (with lox_post/ and lox_tf.json), out folder. Writes the engine's image of
the extension widgets with what the test's CPU reference needs, and what each editing step did.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, render_exr, report, sub  # noqa: E402
from lox_scene import lox_scene  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
W, H = 48, 40
result = {"install_s": install(zip_path)}
convert, engine, storage, volumes = (sub(f"blender.{name}") for name in ("nodes.convert", "engine", "storage",
                                                                          "volumes"))
histogram, ops_tf, presets = sub("blender.histogram"), sub("blender.ops_tf"), sub("io.presets")
transfer = sub("core.transfer")
scene, obj, cam = lox_scene(samples, W, H)
mesh = storage.load_object(obj)
(s_lo, s_hi), span = (float(mesh.scalar.min()), float(mesh.scalar.max())), float(np.ptp(mesh.scalar))
g_top = convert.f32(np.percentile(mesh.gmag, 99.5))


def at(x):
    """s at the fraction x of the range, as a float32 decimal (so that JSON -> tree -> JSON is exact)."""
    return convert.f32(s_lo + x * span)


# The three extension widgets (and a box) through a JSON file, the import and export operators.
doc = {"format": "bivar-tf/1", "unit_distance": 0.3, "widgets": [
    {"type": "trapezoid", "s": [at(0.3), at(0.7)], "top": [at(0.4), at(0.5)], "g": [0.0, g_top],
     "color": [0.3, 1.0, 0.4], "opacity": 3.0,
     "color_ramp": {"s": [at(0.35), at(0.45), at(0.6)], "rgb": [[1.0, 0.2, 0.1], [1.0, 0.9, 0.3], [0.2, 0.5, 1.0]]}},
    {"type": "tent", "s": [at(0.55), at(0.9)], "peak": at(0.7), "g": [convert.f32(0.1 * g_top), g_top],
     "color": [1.0, 0.6, 0.1], "opacity": 6.0},
    {"type": "ramp", "s": [at(0.1), at(0.95)], "g": [convert.f32(0.05 * g_top), g_top], "axis": "g", "ends": [0.0, 1.0],
     "color": [0.5, 0.3, 1.0], "opacity": 4.0},
    {"type": "box", "s": [at(0.6), at(0.8)], "g": [0.0, convert.f32(0.5 * g_top)], "color": [1, 1, 1], "opacity": 0.5}]}
src = os.path.join(out, "extension_tf.json")
json.dump(doc, open(src, "w"))
assert bpy.ops.bivar.tf_import(filepath=src, new_tree=True) == {"FINISHED"}
tree = obj.bivar.tree
dst = os.path.join(out, "exported.json")
assert bpy.ops.bivar.tf_export(filepath=dst, tree_name=tree.name) == {"FINISHED"}
exported = json.load(open(dst))
again = bpy.data.node_groups.new("again", "BivarTransferTree")
convert.dict_to_tree(exported, again)


def props_of(t):
    return sorted((n.bl_idname, n.location[1], p.identifier, repr(tuple(getattr(n, p.identifier))
                   if p.type == "FLOAT" and p.array_length else getattr(n, p.identifier)))
                  for n in t.nodes for p in n.bl_rna.properties
                  if p.is_runtime and p.type in ("FLOAT", "BOOLEAN", "ENUM", "INT"))


result["nodes"] = sorted(n.bl_idname for n in tree.nodes)
result["exported"] = exported
result["tree_round_trip"] = props_of(tree) == props_of(again)
bpy.data.node_groups.remove(again)
# A node's edit reaches the transfer function: the ramp along s instead of g.
ramp = next(n for n in tree.nodes if n.bl_idname == "BivarRampNode")
ramp.axis = "s"
result["ramp_axis_after_edit"] = convert.tree_to_dict(tree)["widgets"][2]["axis"]
ramp.axis = "g"
# Colour knots through the operators: the first two span the widget's s range, a removal takes one out.
box = next(n for n in tree.nodes if n.bl_idname == "BivarBoxNode")
for _ in range(3):
    assert bpy.ops.bivar.ramp_knot_add(node_name=box.name) == {"FINISHED"}
result["box_ramp"] = convert.tree_to_dict(tree)["widgets"][3].get("color_ramp")
assert bpy.ops.bivar.ramp_knot_remove(node_name=box.name, index=2) == {"FINISHED"}
box.use_color_ramp = False
result["box_ramp_off"] = "color_ramp" in convert.tree_to_dict(tree)["widgets"][3]

# The engine's image of them, and what the CPU reference needs.
image = render_exr(scene, os.path.join(out, "extension.exr"))
np.save(os.path.join(out, "extension.npy"), image)
dg = bpy.context.evaluated_depsgraph_get()
result["camera"] = engine.camera_view(cam.evaluated_get(dg), dg, W, H).to_camera().to_dict()
result["tf"] = convert.tree_to_dict(tree)
world = volumes.world_mesh(mesh, obj.matrix_world)
np.savez(os.path.join(out, "world_mesh.npz"), **{k: getattr(world, k) for k in (
    "points", "tets", "scalar", "gmag", "gradient", "degenerate")})

# Histogram: log and linear scale, a zoomed window, Fit Widgets and back.
result["histogram_error"] = histogram.update(obj)
pixels = np.empty(histogram.WIDTH * histogram.HEIGHT * 4, np.float32)


def picture():
    histogram.update(obj)
    obj.bivar.histogram.pixels.foreach_get(pixels)
    return pixels.reshape(histogram.HEIGHT, histogram.WIDTH, 4).copy()


log_picture = picture()
obj.bivar.histogram_log = False
linear_picture = picture()
obj.bivar.histogram_log = True
whole = histogram.base_picture(mesh)[0]
result["histogram"] = {
    # The bare histogram (no footprints) has more lit bins on a log scale than on a linear one.
    "lit_log": int((histogram.base_picture(mesh, log=True)[0][..., 0] > 0.1).sum()),
    "lit_linear": int((histogram.base_picture(mesh, log=False)[0][..., 0] > 0.1).sum()),
    "log_differs": bool(np.any(log_picture != linear_picture))}
assert bpy.ops.bivar.histogram_zoom(object_name=obj.name) == {"FINISHED"}
result["zoom"] = {"s": list(obj.bivar.histogram_s_range), "g": [obj.bivar.histogram_g_min, obj.bivar.histogram_g_max],
                  "picture_changed": bool(np.any(picture() != log_picture)),
                  "window": [list(r) for r in histogram.axis_ranges(mesh, *histogram.view_of(obj)[:3])]}
obj.bivar.histogram_s_range = (at(0.5), at(0.25))
result["zoom"]["bad_window_error"] = histogram.update(obj)
assert bpy.ops.bivar.histogram_zoom(object_name=obj.name, reset=True) == {"FINISHED"}
result["zoom"]["reset"] = [list(obj.bivar.histogram_s_range), obj.bivar.histogram_g_min, obj.bivar.histogram_g_max]
result["zoom"]["reset_picture_equal"] = bool(np.array_equal(picture(), log_picture))
result["data"] = {"s": [s_lo, s_hi], "g_max": float(mesh.gmag.max())}

def as_float32(value):
    if isinstance(value, dict):
        return {k: as_float32(v) for k, v in value.items()}
    if isinstance(value, list):
        return [as_float32(v) for v in value]
    return convert.f32(value) if isinstance(value, float) else value


# Presets: the shipped ones, each loaded onto this volume; save ours and load it back.
result["shipped"] = sorted(ops_tf.all_presets())
loaded = {}
for name in result["shipped"]:
    assert bpy.ops.bivar.preset_load(preset=name) == {"FINISHED"}
    expected = presets.apply_preset(presets.read_preset(ops_tf.all_presets()[name]), presets.DataRanges.of(mesh))
    # The tree holds float32: the preset's values, each rounded so.
    want = transfer.parse_transfer_function(as_float32(expected.to_dict())).to_dict()
    loaded[name] = convert.tree_to_dict(obj.bivar.tree) == want or [convert.tree_to_dict(obj.bivar.tree), want]
result["preset_loaded"] = loaded
result["preset_tree_is_the_object_tree"] = obj.bivar.tree == tree
bpy.ops.bivar.tf_import(filepath=src)
assert bpy.ops.bivar.preset_save(name="My Extension TF", description="saved by the test") == {"FINISHED"}
result["user_presets"] = sorted(presets.list_presets(ops_tf.user_preset_dir()))
assert bpy.ops.bivar.preset_load(preset="Soft shells") == {"FINISHED"}
assert bpy.ops.bivar.preset_load(preset="My Extension TF") == {"FINISHED"}
result["user_preset_back"] = convert.tree_to_dict(obj.bivar.tree)
try:
    bpy.ops.bivar.preset_load(preset="no such preset")
    result["unknown_preset_error"] = None
except RuntimeError as exc:
    result["unknown_preset_error"] = str(exc)
report(result, os.path.join(out, "session_tf_editing.json"))
