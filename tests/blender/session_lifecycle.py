"""Session 3: enable / disable twice (nothing left registered), JSON round trip, undo, keyframes.

argv: zip, samples folder, out folder.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from common import MODULE, bpy, disable, enable, install, report, sub  # noqa: E402


CLASS_NAMES = ("BivarTransferTree", "BivarWidgetSocket", "BivarTransfer1DSocket", "BivarBoxNode",
               "BivarGaussianNode", "BivarTriangleBandsNode", "BivarSineBandsNode",
               "BivarTransfer1DNode", "BivarOutputNode", "BivarKnot", "BivarObjectSettings",
               "BivarTetData")


def registered():
    """Everything of bivar that Blender knows about, by kind."""
    types = sorted(name for name in dir(bpy.types) if "bivar" in name.lower())
    # Node, socket, tree and property-group classes are not all listed by dir(): ask by name.
    bases = (bpy.types.NodeTree, bpy.types.Node, bpy.types.NodeSocket, bpy.types.PropertyGroup)
    types += sorted(name for name in CLASS_NAMES
                    if any(base.bl_rna_get_subclass_py(name) is not None for base in bases))
    menus = {}
    for menu in ("TOPBAR_MT_file_import", "NODE_MT_add"):
        funcs = getattr(bpy.types, menu)._dyn_ui_initialize()
        menus[menu] = sorted(f.__module__ for f in funcs if "bivar" in (f.__module__ or ""))
    handlers = {}
    for name in ("frame_change_post", "load_post", "undo_post", "redo_post", "depsgraph_update_post",
                 "save_pre", "save_post", "render_pre", "render_post"):
        handlers[name] = sorted(f.__module__ for f in getattr(bpy.app.handlers, name)
                                if "bivar" in (getattr(f, "__module__", "") or ""))
    props = sorted(f"{t}.{p}" for t in ("Object", "Mesh", "Scene", "NodeTree")
                   for p in ("bivar", "bivar_tets") if hasattr(getattr(bpy.types, t), p))
    ops = sorted(n for n in dir(bpy.ops.bivar)) + \
        sorted(n for n in dir(bpy.ops.import_mesh) if "bivar" in n)
    # The render engine, the viewport's draw handler and the drawing code's change listener.
    engines = sorted(n for n in ("BIVAR",) if bpy.types.RenderEngine.bl_rna_get_subclass_py(n) is not None)
    viewport = sys.modules.get(MODULE + ".blender.viewport")
    draw = bool(viewport is not None and viewport.is_registered())
    hmod = sys.modules.get(MODULE + ".blender.handlers")
    listeners = len(hmod.listeners) if hmod is not None else 0
    return {"types": types, "menus": menus, "handlers": handlers, "props": props, "ops": ops,
            "engines": engines, "draw_handler": draw, "listeners": listeners}


zip_path, samples, out = sys.argv[-3:]
result = {"before": registered()}
result["install_s"] = install(zip_path)
result["enabled_1"] = registered()
disable()
result["disabled_1"] = registered()
result["enable_s"] = enable()
result["enabled_2"] = registered()
disable()
result["disabled_2"] = registered()
enable()

# JSON -> tree -> JSON through the operators, against the core's canonical form.
transfer = sub("io.documents")
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
assert bpy.ops.import_mesh.bivar_tets(filepath=os.path.join(samples, "lox_post/post.vtk"),
                                      new_tree=False) == {"FINISHED"}
obj = bpy.context.active_object
obj_name = obj.name
roundtrip = {}
for name in ("bluntfin_tf.json", "lox_tf.json"):
    src = os.path.join(samples, name)
    assert bpy.ops.bivar.tf_import(filepath=src, new_tree=True) == {"FINISHED"}
    tree = obj.bivar.tree
    dst = os.path.join(out, "exported_" + name)
    assert bpy.ops.bivar.tf_export(filepath=dst, tree_name=tree.name) == {"FINISHED"}
    exported = json.load(open(dst))
    core = transfer.load_transfer_function(src).to_dict()
    # tree -> JSON -> tree: every node property comes back bit for bit.
    tree2 = bpy.data.node_groups.new("again", "BivarTransferTree")
    sub("blender.nodes.convert").dict_to_tree(exported, tree2)
    def props_of(t):
        return sorted((n.bl_idname, n.location[1], p.identifier, repr(getattr(n, p.identifier)[:]
                       if hasattr(getattr(n, p.identifier), "__len__") and not isinstance(
                           getattr(n, p.identifier), str) else getattr(n, p.identifier)))
                      for n in t.nodes for p in n.bl_rna.properties
                      if p.is_runtime and p.type in ("FLOAT", "BOOLEAN", "ENUM", "INT")
                      and p.identifier != "active_knot")
    knots = lambda t: [(k.s, tuple(k.color), k.alpha) for n in t.nodes  # noqa: E731
                       if n.bl_idname == "BivarTransfer1DNode" for k in n.knots]
    roundtrip[name] = {"json_equal": exported == core, "tree_equal": props_of(tree) == props_of(tree2),
                       "knots_equal": knots(tree) == knots(tree2), "n_widgets": len(exported["widgets"])}
result["roundtrip"] = roundtrip
bad_json = os.path.join(out, "bad_tf.json")
json.dump({"format": "bivar-tf/1", "widgets": [{"type": "box", "s": [1, 0], "g": [0, 1],
                                                "color": [1, 1, 1], "opacity": 1}]}, open(bad_json, "w"))
n_trees = len(bpy.data.node_groups)
try:
    bpy.ops.bivar.tf_import(filepath=bad_json, new_tree=True)
    result["bad_json_error"] = None
except RuntimeError as exc:
    result["bad_json_error"] = str(exc)
result["bad_json_unchanged"] = len(bpy.data.node_groups) == n_trees

# Undo of a widget edit.
handlers = sub("blender.handlers")
tree = bpy.data.objects[obj_name].bivar.tree
tree_name = tree.name
gauss = next(n for n in tree.nodes if n.bl_idname == "BivarGaussianNode")
box_name, before = gauss.name, gauss.opacity
bpy.ops.ed.undo_push(message="before edit")
gauss.opacity = before + 3.0
bpy.ops.ed.undo_push(message="edit opacity")
after_edit = handlers.transfer_function(bpy.data.node_groups[tree_name]).widgets[0].opacity
undo = bpy.ops.ed.undo()
undone = bpy.data.node_groups[tree_name].nodes[box_name].opacity
tf_after_undo = handlers.transfer_function(bpy.data.node_groups[tree_name]).widgets[0].opacity
redo = bpy.ops.ed.redo()
redone = bpy.data.node_groups[tree_name].nodes[box_name].opacity
result["undo"] = {"before": before, "after_edit_tf": after_edit, "undo": list(undo), "undone": undone,
                  "redo": list(redo), "redone": redone,
                  "tf_after_undo": tf_after_undo}

# Keyframes on a widget property, seen through frame_change_post.
tree = bpy.data.node_groups[tree_name]
node = tree.nodes[box_name]
scene = bpy.context.scene
node.opacity = 1.0
node.keyframe_insert("opacity", frame=1)
node.opacity = 9.0
node.keyframe_insert("opacity", frame=11)
scene.frame_set(1)
at1 = handlers.transfer_function(tree).widgets[0].opacity
scene.frame_set(11)
at11 = handlers.transfer_function(tree).widgets[0].opacity
result["keyframes"] = {"frame1": at1, "frame11": at11}

# Histogram image follows a widget edit.
histogram = sub("blender.histogram")
obj = bpy.data.objects[obj_name]
img = obj.bivar.histogram
import numpy as np  # noqa: E402
px0 = np.empty(len(img.pixels), np.float32)
img.pixels.foreach_get(px0)
node = tree.nodes[box_name]
node.center = (node.center[0] + 0.3, node.center[1])
px1 = np.empty(len(img.pixels), np.float32)
img.pixels.foreach_get(px1)
result["histogram"] = {"size": list(img.size), "changed": bool(np.any(px0 != px1)),
                       "preview": histogram.preview(obj) is not None}

# Every property callback (update=, poll=) of the add-on's classes is a function of the
# package's top-level module: in a sub-package module Blender 4.2 crashes at exit (bivar/__init__.py).
callbacks = set()
for cls in sub("blender").classes:
    for prop in getattr(cls, "__annotations__", {}).values():
        for key, value in getattr(prop, "keywords", {}).items():
            if callable(value) and not isinstance(value, type):
                callbacks.add((key, value.__module__))
result["property_callbacks"] = sorted(callbacks)

disable()
result["disabled_3"] = registered()
# The object keeps its tree over a disable / enable (4.2 detaches the trees while disabling).
enable()
result["tree_after_reenable"] = getattr(bpy.data.objects[obj_name].bivar.tree, "name", None)
result["tree_name"] = tree_name
disable()
report(result, os.path.join(out, "session_lifecycle.json"))
