"""Operators on transfer-function trees: JSON import / export, knots, histogram refresh."""
import json

import bpy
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
        from . import handlers
        handlers.tree_changed(tree)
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
        from .ops_import import default_tree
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
        node = _knot_node(context, self.node_name)
        if node is None or not 0 <= self.index < len(node.knots):
            return {"CANCELLED"}
        node.knots.remove(self.index)
        from . import handlers
        handlers.tree_changed(node.id_data)
        return {"FINISHED"}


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


classes = (BIVAR_OT_tf_import, BIVAR_OT_tf_export, BIVAR_OT_tree_new, BIVAR_OT_knot_add,
           BIVAR_OT_knot_remove, BIVAR_OT_histogram_refresh)
