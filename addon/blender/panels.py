"""Panels: the volume's render settings and statistics (Object properties), the histogram (node editor)."""
import bpy

from .props import TREE_IDNAME


def histogram_object(context, tree):
    """The object whose histogram the node editor shows: the active one, else a user of the tree."""
    obj = context.active_object
    if obj is not None and obj.bivar.is_volume and obj.bivar.tree == tree:
        return obj
    from .handlers import users_of
    users = users_of(tree)
    return users[0] if users else None


def draw_tf_settings(layout, tree):
    from .nodes.convert import output_node
    out = output_node(tree) if tree is not None else None
    if out is None:
        layout.label(text="The tree has no Transfer Function Output node", icon="ERROR")
        return
    out.draw_settings(layout)


class OBJECT_PT_bivar_volume(bpy.types.Panel):
    bl_label = "bivar Volume"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "MESH" and obj.bivar.is_volume

    def draw(self, context):
        layout = self.layout
        settings = context.object.bivar
        layout.template_ID(settings, "tree", new="bivar.tree_new")
        row = layout.row(align=True)
        row.operator("bivar.tree_starter", icon="SHADERFX")
        row.operator("bivar.frame_camera", icon="VIEW_CAMERA")
        col = layout.column()
        col.prop(settings, "mode")
        sub = col.row()
        sub.active = settings.mode == "approx"
        sub.prop(settings, "segments")
        col.prop(settings, "method")
        if settings.method == "auto":
            from .calibration import kept_path
            path = kept_path()
            row = col.row()
            row.label(text="Auto: timed on this GPU" if path is not None and path.is_file()
                      else "Auto: not timed on this GPU (cells-per-pixel rule)")
            row.operator("bivar.calibrate", icon="TIME")
        if settings.tree is not None:
            box = layout.box()
            box.label(text="Transfer function settings")
            draw_tf_settings(box, settings.tree)


class OBJECT_PT_bivar_stats(bpy.types.Panel):
    bl_label = "Statistics"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"
    bl_parent_id = "OBJECT_PT_bivar_volume"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        obj = context.object
        data = obj.data.bivar_tets
        col = self.layout.column(align=True)
        col.label(text=f"{data.n_points:,} points, {data.n_tets:,} tetrahedra")
        col.label(text=f"{data.n_degenerate:,} degenerate (not drawn)")
        col.label(text=f"s: {data.scalar_name}")
        col.label(text=f"g: {data.gmag_name or '|gradient s|'}")
        from .volumes import STATS
        live = STATS.get(obj.name_full)
        col.separator()
        if live:
            col.label(text=f"cells drawn {live.get('cells_drawn', 0):,}, "
                           f"culled {live.get('cells_culled', 0):,}")
            predicted = f" (predicted {live['predicted_ms']:.0f} ms)" if live.get("predicted_ms") else ""
            col.label(text=f"last frame {live.get('frame_ms', 0.0):.1f} ms{predicted}")
            if live.get("method"):
                col.label(text=f"drawn by {live['method']}: {live.get('method_reason', '')}")
            if live.get("refining"):
                col.label(text=f"refining: {live['refining']} tiles to go", icon="SORTTIME")
        else:
            col.label(text="not drawn yet")


class NODE_PT_bivar_histogram(bpy.types.Panel):
    bl_label = "Histogram"
    bl_space_type = "NODE_EDITOR"
    bl_region_type = "UI"
    bl_category = "bivar"

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return space.tree_type == TREE_IDNAME and space.edit_tree is not None

    def draw(self, context):
        from . import histogram
        layout = self.layout
        tree = context.space_data.edit_tree
        obj = histogram_object(context, tree)
        if obj is None:
            layout.label(text="No volume object uses this tree")
        else:
            layout.label(text=f"{obj.name}: s across, g up")
            icon = histogram.preview(obj)
            if icon is not None:
                layout.template_icon(icon_value=icon.icon_id, scale=12.0)
            col = layout.column(align=True)
            col.prop(obj.bivar, "histogram_s_range", text="s")
            row = col.row(align=True)
            row.prop(obj.bivar, "histogram_g_min", text="g min")
            row.prop(obj.bivar, "histogram_g_max", text="g max")
            row = layout.row(align=True)
            row.prop(obj.bivar, "histogram_log")
            row.operator("bivar.histogram_zoom", text="Fit Widgets", icon="ZOOM_SELECTED").object_name = obj.name
            row.operator("bivar.histogram_zoom", text="", icon="ZOOM_PREVIOUS").reset = True
            row = layout.row(align=True)
            row.operator("bivar.histogram_refresh", icon="FILE_REFRESH").object_name = obj.name
        layout.operator("bivar.tree_starter", icon="SHADERFX")
        row = layout.row(align=True)
        row.operator("bivar.tf_import", text="Import JSON", icon="IMPORT")
        row.operator("bivar.tf_export", text="Export JSON", icon="EXPORT")
        layout.menu("NODE_MT_bivar_presets", icon="PRESET")


class NODE_PT_bivar_settings(bpy.types.Panel):
    bl_label = "Transfer Function"
    bl_space_type = "NODE_EDITOR"
    bl_region_type = "UI"
    bl_category = "bivar"

    @classmethod
    def poll(cls, context):
        return NODE_PT_bivar_histogram.poll(context)

    def draw(self, context):
        draw_tf_settings(self.layout, context.space_data.edit_tree)


classes = (OBJECT_PT_bivar_volume, OBJECT_PT_bivar_stats, NODE_PT_bivar_histogram,
           NODE_PT_bivar_settings)
