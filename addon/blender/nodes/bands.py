"""Band widgets: periodic bands in s (triangle or raised-cosine profile) over an (s, g) box."""
import bpy
from bpy.props import BoolProperty, FloatProperty

from .base import WidgetNode, changed, color_property, range_property
from .convert import f32, f32s


class BandNode(WidgetNode):
    """Properties shared by the two band widgets (peaks at ``phase + k period``)."""

    s_range: range_property("s", (0.0, 1.0), "Scalar range")
    g_range: range_property("g", (0.0, 1.0), "Gradient-magnitude range")
    period: FloatProperty(name="Period", default=0.1, min=1e-30, update=changed,
                          description="Distance in s between band peaks")
    phase: FloatProperty(name="Phase", default=0.0, update=changed, description="s of one peak")
    use_half_width: BoolProperty(name="Half Width", default=False, update=changed,
                                 description="Set the half width (off: half the period)")
    half_width: FloatProperty(name="Half Width", default=0.05, min=1e-30, update=changed,
                              description="Half width of each band in s")
    color: color_property((1.0, 1.0, 1.0))
    opacity: FloatProperty(name="Opacity", default=1.0, min=0.0, update=changed,
                           description="Peak extinction per unit distance")

    def draw_buttons(self, context, layout):
        col = layout.column(align=True)
        col.prop(self, "s_range")
        col.prop(self, "g_range")
        col = layout.column(align=True)
        col.prop(self, "period")
        col.prop(self, "phase")
        row = col.row(align=True)
        row.prop(self, "use_half_width", text="")
        sub = row.row(align=True)
        sub.active = self.use_half_width
        sub.prop(self, "half_width")
        self.draw_color(layout)

    def widget_dict(self):
        out = {"type": self.kind, "s": f32s(self.s_range), "g": f32s(self.g_range),
               "period": f32(self.period), "phase": f32(self.phase),
               "color": f32s(self.color), "opacity": f32(self.opacity)}
        if self.use_half_width:
            out["half_width"] = f32(self.half_width)
        return out

    def set_from(self, data):
        self.s_range, self.g_range = data["s"], data["g"]
        self.period, self.phase = data["period"], data.get("phase", 0.0)
        self.use_half_width = data.get("half_width") is not None
        if self.use_half_width:
            self.half_width = data["half_width"]
        self.color, self.opacity = data["color"], data["opacity"]


class BivarTriangleBandsNode(BandNode, bpy.types.Node):
    """Triangle-wave bands: opacity * max(0, 1 - d(s)/h)"""

    bl_idname = "BivarTriangleBandsNode"
    bl_label = "Triangle Bands Widget"
    kind = "triangle_bands"


class BivarSineBandsNode(BandNode, bpy.types.Node):
    """Raised-cosine bands: opacity * cos^2(pi d(s) / 2h)"""

    bl_idname = "BivarSineBandsNode"
    bl_label = "Sine Bands Widget"
    kind = "sine_bands"
