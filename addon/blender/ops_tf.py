"""Operators on transfer-function trees: JSON import / export, knots, histogram refresh and zoom, presets."""
import json

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .props import TREE_IDNAME


def context_tree(context):
    """The bivar tree being edited in a node editor, else the active object's tree."""
    space = context.space_data
    tree = getattr(space, "edit_tree", None)
    if tree is not None and tree.bl_idname == TREE_IDNAME:
        return tree
    obj = context.active_object
    if obj is not None and obj.bivar.tree is not None:
        return obj.bivar.tree
    return None


def read_tf_document(path: str) -> dict:
    """A `bivar-tf/1` file as a dict, validated by the core (errors name the file and field)."""
    from ..io.documents import load_transfer_function, read_json_document
    from ..core.errors import TransferFunctionError
    load_transfer_function(path)  # raises TransferFunctionError with the file name
    return read_json_document(path, TransferFunctionError, "transfer function")


class BIVAR_OT_tf_import(bpy.types.Operator, ImportHelper):
    """Load a bivar-tf/1 JSON transfer function into a node tree"""

    bl_idname = "bivar.tf_import"
    bl_label = "Import Transfer Function (JSON)"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    new_tree: BoolProperty(name="New Tree", default=False,
                           description="Make a new tree (and give it to the active volume object) "
                                       "instead of replacing the current tree's nodes")

    def execute(self, context):
        from ..core.errors import BivarError
        from .nodes.convert import dict_to_tree
        try:
            doc = read_tf_document(self.filepath)
        except (BivarError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        tree = None if self.new_tree else context_tree(context)
        made = tree is None
        if made:
            name = bpy.path.display_name_from_filepath(self.filepath) or "bivar TF"
            tree = bpy.data.node_groups.new(name, TREE_IDNAME)
            tree.use_fake_user = True
        try:
            dict_to_tree(doc, tree)
        except BivarError as exc:
            if made:
                bpy.data.node_groups.remove(tree)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        obj = context.active_object
        if made and obj is not None and obj.bivar.is_volume:
            obj.bivar.tree = tree
        space = context.space_data
        if made and getattr(space, "type", "") == "NODE_EDITOR" and space.tree_type == TREE_IDNAME:
            space.node_tree = tree
        from . import handlers, viewport, volumes
        handlers.tree_changed(tree)
        viewport.prepare_first_draw([o for o in context.view_layer.objects
                                     if volumes.is_volume(o) and o.bivar.tree == tree])
        self.report({"INFO"}, f"{tree.name}: {len(doc.get('widgets', []))} widgets from {self.filepath}")
        return {"FINISHED"}


class BIVAR_OT_tf_export(bpy.types.Operator, ExportHelper):
    """Save the transfer function as bivar-tf/1 JSON (for the bivar command line)"""

    bl_idname = "bivar.tf_export"
    bl_label = "Export Transfer Function (JSON)"

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    tree_name: StringProperty(name="Tree", default="", description="Tree to export (empty: the current one)")

    def execute(self, context):
        from ..core.errors import BivarError
        from .nodes.convert import tree_to_dict
        tree = bpy.data.node_groups.get(self.tree_name) if self.tree_name else context_tree(context)
        if tree is None or tree.bl_idname != TREE_IDNAME:
            self.report({"ERROR"}, "no bivar transfer-function tree to export")
            return {"CANCELLED"}
        try:
            doc = tree_to_dict(tree)
        except BivarError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        from ..io.output import check_output, write_output
        try:   # whole or not at all, never over a file that is not a regular one (bivar.io.output)
            write_output(check_output(self.filepath, suffixes=(".json",)), json.dumps(doc, indent=2) + "\n")
        except BivarError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {self.filepath}")
        return {"FINISHED"}


class BIVAR_OT_tree_new(bpy.types.Operator):
    """Give the active volume object a new transfer function tree"""

    bl_idname = "bivar.tree_new"
    bl_label = "New Transfer Function"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import storage
        from .volumes import default_tree
        obj = context.active_object
        mesh = storage.load_object(obj)
        if mesh is None:
            self.report({"ERROR"}, "the active object is not a bivar volume")
            return {"CANCELLED"}
        obj.bivar.tree = default_tree(f"{obj.name} TF", mesh)
        return {"FINISHED"}


def _knot_node(context, name):
    tree = context_tree(context)
    node = tree.nodes.get(name) if tree is not None else None
    return node if node is not None and node.bl_idname == "BivarTransfer1DNode" else None


class BIVAR_OT_knot_add(bpy.types.Operator):
    """Add a knot after the last one"""

    bl_idname = "bivar.knot_add"
    bl_label = "Add Knot"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}
    node_name: StringProperty()

    def execute(self, context):
        node = _knot_node(context, self.node_name)
        if node is None:
            return {"CANCELLED"}
        last = node.knots[-1] if len(node.knots) else None
        knot = node.knots.add()
        if last is not None:
            knot.s, knot.color, knot.alpha = last.s + 1.0, last.color, last.alpha
        from . import handlers
        handlers.tree_changed(node.id_data)
        return {"FINISHED"}


class BIVAR_OT_knot_remove(bpy.types.Operator):
    """Remove this knot"""

    bl_idname = "bivar.knot_remove"
    bl_label = "Remove Knot"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}
    node_name: StringProperty()
    index: IntProperty()

    def execute(self, context):
        return _remove_knot(_knot_node(context, self.node_name), "knots", self.index)


def _remove_knot(node, attribute: str, index: int) -> set:
    """Remove knot ``index`` of ``node.<attribute>`` (a 1D node's knots, a widget's colour knots)."""
    knots = getattr(node, attribute, None)
    if knots is None or not 0 <= index < len(knots):
        return {"CANCELLED"}
    knots.remove(index)
    from . import handlers
    handlers.tree_changed(node.id_data)
    return {"FINISHED"}


def _widget_node(context, name):
    tree = context_tree(context)
    node = tree.nodes.get(name) if tree is not None else None
    return node if node is not None and hasattr(node, "ramp_knots") else None


class BIVAR_OT_ramp_knot_add(bpy.types.Operator):
    """Add a colour knot after the last one (the first two span the widget's s range)"""

    bl_idname = "bivar.ramp_knot_add"
    bl_label = "Add Colour Knot"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}
    node_name: StringProperty()

    def execute(self, context):
        node = _widget_node(context, self.node_name)
        if node is None:
            return {"CANCELLED"}
        from ..core.transfer import parse_transfer_function
        from . import handlers
        try:
            lo, hi = parse_transfer_function({"format": "bivar-tf/1", "widgets": [node.widget_dict()]}) \
                .widgets[0].region()[:2]
        except Exception:  # an invalid widget: knots from 0 by 1
            lo, hi = 0.0, 1.0
        knots = sorted((k.s, tuple(k.color)) for k in node.ramp_knots)
        knot = node.ramp_knots.add()
        if not knots:                      # the first two knots: the widget's s range
            knot.s, knot.color = lo, node.color
        elif len(knots) == 1:
            knot.s, knot.color = (hi if hi > knots[0][0] else knots[0][0] + 1.0), knots[0][1]
        else:                              # then one more step of the last spacing
            knot.s, knot.color = 2.0 * knots[-1][0] - knots[-2][0], knots[-1][1]
        node.use_color_ramp = True
        handlers.tree_changed(node.id_data)
        return {"FINISHED"}


class BIVAR_OT_ramp_knot_remove(bpy.types.Operator):
    """Remove this colour knot"""

    bl_idname = "bivar.ramp_knot_remove"
    bl_label = "Remove Colour Knot"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}
    node_name: StringProperty()
    index: IntProperty()

    def execute(self, context):
        return _remove_knot(_widget_node(context, self.node_name), "ramp_knots", self.index)


class BIVAR_OT_histogram_refresh(bpy.types.Operator):
    """Redraw the (s, g) histogram of the volume object"""

    bl_idname = "bivar.histogram_refresh"
    bl_label = "Refresh Histogram"
    object_name: StringProperty(default="")

    def execute(self, context):
        from . import histogram
        obj = bpy.data.objects.get(self.object_name) if self.object_name else context.active_object
        error = histogram.update(obj)
        if error:
            self.report({"WARNING"}, error)
        return {"FINISHED"}


class BIVAR_OT_histogram_zoom(bpy.types.Operator):
    """Zoom the histogram onto the widgets' support boxes (or back to the whole data)"""

    bl_idname = "bivar.histogram_zoom"
    bl_label = "Zoom Histogram"
    bl_options = {"REGISTER", "UNDO"}
    object_name: StringProperty(default="")
    reset: BoolProperty(name="Whole Data", default=False, description="Show the data's whole range again")

    def execute(self, context):
        from . import handlers, storage
        from .histogram import axis_ranges
        obj = bpy.data.objects.get(self.object_name) if self.object_name else context.active_object
        if obj is None or not obj.bivar.is_volume:
            self.report({"ERROR"}, "no bivar volume object to zoom the histogram of")
            return {"CANCELLED"}
        settings = obj.bivar
        if self.reset or settings.tree is None:
            settings.histogram_s_range, settings.histogram_g_min, settings.histogram_g_max = (0.0, 0.0), 0.0, 0.0
            return {"FINISHED"}
        try:
            boxes = [w.region() for w in handlers.transfer_function(settings.tree).widgets if w.opacity > 0]
            (s_lo, s_hi), (_, g_hi) = axis_ranges(storage.load_object(obj))
        except Exception as exc:  # an invalid widget or unreadable data: say which
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if not boxes:
            self.report({"WARNING"}, "no widget with an opacity above 0 to zoom onto")
            return {"CANCELLED"}
        box = np.array(boxes)
        # The widgets' union, 5% wider, within the data (a widget reaching far past it would zoom out).
        lo_s, hi_s = max(box[:, 0].min(), s_lo), min(box[:, 1].max(), s_hi)
        lo_g, hi_g = max(box[:, 2].min(), 0.0), min(box[:, 3].max(), g_hi)
        if not (hi_s > lo_s and hi_g > lo_g):
            self.report({"WARNING"}, "the widgets lie outside the data's (s, g) range")
            return {"CANCELLED"}
        margin_s, margin_g = 0.05 * (hi_s - lo_s), 0.05 * (hi_g - lo_g)
        settings.histogram_s_range = (lo_s - margin_s, hi_s + margin_s)
        settings.histogram_g_min, settings.histogram_g_max = max(lo_g - margin_g, 0.0), hi_g + margin_g
        return {"FINISHED"}


def user_preset_dir(create: bool = False) -> str:
    """The folder of the user's own presets (in Blender's user scripts folder)."""
    return bpy.utils.user_resource("SCRIPTS", path="presets/bivar", create=create)


def all_presets() -> dict:
    """``{name: path}``: the shipped presets, then the user's (a user preset of a shipped name wins)."""
    from ..io.presets import list_presets, shipped_presets
    return {**shipped_presets(), **list_presets(user_preset_dir())}


def _volume_for(context, tree):
    """The volume object whose data ranges a preset is mapped onto: the active one, else a user of the tree."""
    from .panels import histogram_object
    obj = histogram_object(context, tree) if tree is not None else None
    if obj is None:
        obj = context.active_object
    return obj if obj is not None and obj.bivar.is_volume else None


class BIVAR_OT_preset_load(bpy.types.Operator):
    """Replace the tree's nodes by a preset, fitted to the volume's s and g ranges and size"""

    bl_idname = "bivar.preset_load"
    bl_label = "Load Transfer-Function Preset"
    bl_options = {"REGISTER", "UNDO"}
    preset: StringProperty(name="Preset", default="", description="Name of a shipped or saved preset")
    filepath: StringProperty(name="File", default="", subtype="FILE_PATH",
                             description="A preset file (instead of a name)")

    def execute(self, context):
        from ..core.errors import BivarError
        from ..io.presets import DataRanges, apply_preset, read_preset
        from . import handlers, storage
        from .nodes.convert import dict_to_tree
        tree = context_tree(context)
        obj = _volume_for(context, tree)
        if obj is None:
            self.report({"ERROR"}, "a preset is fitted to a volume's data: select a bivar volume object")
            return {"CANCELLED"}
        path = self.filepath or all_presets().get(self.preset)
        if not path:
            self.report({"ERROR"}, f"no preset named {self.preset!r}; known: {', '.join(all_presets())}")
            return {"CANCELLED"}
        try:
            tf = apply_preset(read_preset(path), DataRanges.of(storage.load_object(obj)))
        except (BivarError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if tree is None:
            tree = bpy.data.node_groups.new(f"{obj.name} TF", TREE_IDNAME)
            tree.use_fake_user = True
            obj.bivar.tree = tree
        dict_to_tree(tf.to_dict(), tree)
        handlers.tree_changed(tree)
        self.report({"INFO"}, f"{tree.name}: preset {self.preset or path} on {obj.name}'s ranges")
        return {"FINISHED"}


class BIVAR_OT_preset_save(bpy.types.Operator):
    """Save the tree as a preset (relative to the volume's s and g ranges and size) in your preset folder"""

    bl_idname = "bivar.preset_save"
    bl_label = "Save Transfer-Function Preset"
    name: StringProperty(name="Name", default="My preset")
    description: StringProperty(name="Description", default="")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        import os
        import re
        from ..core.errors import BivarError
        from ..io.presets import DataRanges, make_preset, save_preset
        from . import storage
        from .nodes.convert import tree_to_tf
        tree = context_tree(context)
        obj = _volume_for(context, tree)
        if tree is None or obj is None:
            self.report({"ERROR"}, "saving a preset needs a transfer-function tree and the volume it is tuned on")
            return {"CANCELLED"}
        if not self.name.strip():
            self.report({"ERROR"}, "a preset needs a name")
            return {"CANCELLED"}
        stem = re.sub(r"[^A-Za-z0-9_-]+", "_", self.name.strip()).strip("_").lower() or "preset"
        try:
            preset = make_preset(tree_to_tf(tree), DataRanges.of(storage.load_object(obj)), self.name.strip(),
                                 self.description)
            path = save_preset(preset, os.path.join(user_preset_dir(create=True), stem + ".json"))
        except (BivarError, OSError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"saved preset {self.name.strip()!r} to {path}")
        return {"FINISHED"}


class NODE_MT_bivar_presets(bpy.types.Menu):
    """The shipped and saved presets"""

    bl_idname = "NODE_MT_bivar_presets"
    bl_label = "Presets"

    def draw(self, context):
        layout = self.layout
        for name in all_presets():
            layout.operator("bivar.preset_load", text=name).preset = name
        layout.separator()
        layout.operator("bivar.preset_save", text="Save Preset...", icon="ADD")


classes = (BIVAR_OT_tf_import, BIVAR_OT_tf_export, BIVAR_OT_tree_new, BIVAR_OT_knot_add,
           BIVAR_OT_knot_remove, BIVAR_OT_ramp_knot_add, BIVAR_OT_ramp_knot_remove, BIVAR_OT_histogram_refresh,
           BIVAR_OT_histogram_zoom, BIVAR_OT_preset_load,
           BIVAR_OT_preset_save, NODE_MT_bivar_presets)
