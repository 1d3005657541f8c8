"""The one-click start: a starter transfer function for a volume, and the camera framing the volumes.

Both are what ``bivar render MESH --out X`` does without ``--tf`` and
``--camera``: the transfer function from `bivar.core.starter` (widgets on the
boundaries the (s, g) histogram shows), the camera from
`bivar.core.camera.fit_camera` (every vertex in view, the frame filled).
"""
import bpy

from ..core.errors import BivarError


def _volume(context):
    """The volume the operator works on: the active object, or in the node editor a user of the edited tree."""
    obj = context.active_object
    if obj is not None and obj.bivar.is_volume:
        return obj
    space = getattr(context, "space_data", None)
    tree = getattr(space, "edit_tree", None)
    if tree is not None:
        from .panels import histogram_object
        return histogram_object(context, tree)
    return None


class BIVAR_OT_tree_starter(bpy.types.Operator):
    """Replace the volume's transfer function by a starter one read off its (s, g) histogram"""

    bl_idname = "bivar.tree_starter"
    bl_label = "Starter Transfer Function"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        from . import series, storage
        from .nodes.convert import dict_to_tree
        from ..core.starter import starter_transfer_function
        from .volumes import default_tree
        obj = _volume(context)
        mesh = storage.load_object(obj) if obj is not None else None
        if mesh is None:
            self.report({"ERROR"}, "select a bivar volume first")
            return {"CANCELLED"}
        try:
            s_range = g_max = None
            if series.is_series(obj):   # the ranges over all steps: the same widgets at every step
                ranges = series.series_of(obj.data).ranges
                s_range, g_max = ranges.s, ranges.g[1]
            if obj.bivar.tree is None:
                obj.bivar.tree = default_tree(f"{obj.name} TF", mesh, s_range=s_range, g_max=g_max)
            else:
                dict_to_tree(starter_transfer_function(mesh, s_range=s_range, g_max=g_max), obj.bivar.tree)
        except BivarError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        from . import handlers
        handlers.tree_changed(obj.bivar.tree)
        self.report({"INFO"}, f"{obj.name}: starter transfer function")
        return {"FINISHED"}


class BIVAR_OT_frame_camera(bpy.types.Operator):
    """Move the scene camera (made if there is none) so that the selected volumes, or all, fill its view"""

    bl_idname = "bivar.frame_camera"
    bl_label = "Frame Camera on Volumes"
    bl_options = {"REGISTER", "UNDO"}

    fill: bpy.props.FloatProperty(name="Fill", description="Share of the frame the volumes may fill",
                                  default=0.9, min=0.1, max=1.0)

    def execute(self, context):
        from .volumes import fit_scene_camera
        volumes = [o for o in context.selected_objects if o.bivar.is_volume] or \
            [o for o in context.scene.objects if o.bivar.is_volume]
        try:
            cam = fit_scene_camera(context, volumes, fill=self.fill)
        except BivarError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{cam.name} frames {len(volumes)} volume(s)")
        return {"FINISHED"}


classes = (BIVAR_OT_tree_starter, BIVAR_OT_frame_camera)
