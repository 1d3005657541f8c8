"""Piecewise-linear widgets (bivar's extension of bivar-tf/1): trapezoid, tent and ramp."""
import bpy
from bpy.props import EnumProperty, FloatProperty, FloatVectorProperty

from .base import WidgetNode, changed, color_property, range_property
from .convert import f32, f32s


class LinearWidgetNode(WidgetNode):
    """What the three share: an (s, g) support box, a colour and a peak opacity."""

    s_range: range_property("s", (0.0, 1.0), "Scalar range (the opacity is 0 at both ends)")
    g_range: range_property("g", (0.0, 1.0), "Gradient-magnitude range")
    color: color_property((0.3, 1.0, 0.4))
    opacity: FloatProperty(name="Opacity", default=1.0, min=0.0, update=changed,
                           description="Peak extinction per unit distance")

    def draw_buttons(self, context, layout):
        col = layout.column(align=True)
        col.prop(self, "s_range")
        self.draw_shape(col)
        col.prop(self, "g_range")
        self.draw_color(layout)

    def draw_shape(self, layout):
        """The type's own properties, under the s range."""

    def common_dict(self) -> dict:
        return {"type": self.kind, "s": f32s(self.s_range), "g": f32s(self.g_range),
                "color": f32s(self.color), "opacity": f32(self.opacity)}

    def set_common(self, data) -> None:
        self.s_range, self.g_range = data["s"], data["g"]
        self.color, self.opacity = data["color"], data["opacity"]


class BivarTrapezoidNode(LinearWidgetNode, bpy.types.Node):
    """Trapezoid in s: rising from 0 to the top, flat, falling back to 0"""

    bl_idname = "BivarTrapezoidNode"
    bl_label = "Trapezoid Widget"
    kind = "trapezoid"

    top: FloatVectorProperty(name="Top", size=2, default=(0.25, 0.75), update=changed,
                             description="s range of full opacity (within the s range)")

    def draw_shape(self, layout):
        layout.prop(self, "top")

    def widget_dict(self):
        return {**self.common_dict(), "top": f32s(self.top)}

    def set_from(self, data):
        self.set_common(data)
        self.top = data["top"]


class BivarTentNode(LinearWidgetNode, bpy.types.Node):
    """Tent in s: rising from 0 to full opacity at the peak, falling back to 0"""

    bl_idname = "BivarTentNode"
    bl_label = "Tent Widget"
    kind = "tent"

    peak: FloatProperty(name="Peak", default=0.5, update=changed, description="s of full opacity")

    def draw_shape(self, layout):
        layout.prop(self, "peak")

    def widget_dict(self):
        return {**self.common_dict(), "peak": f32(self.peak)}

    def set_from(self, data):
        self.set_common(data)
        self.peak = data["peak"]


AXES = (("s", "s", "The opacity changes linearly with the scalar"),
        ("g", "g", "The opacity changes linearly with the gradient magnitude"))


class BivarRampNode(LinearWidgetNode, bpy.types.Node):
    """Linear ramp of opacity along s or g over an (s, g) box"""

    bl_idname = "BivarRampNode"
    bl_label = "Ramp Widget"
    kind = "ramp"

    axis: EnumProperty(name="Axis", items=AXES, default="s", update=changed)
    ends: FloatVectorProperty(name="Ends", size=2, default=(0.0, 1.0), min=0.0, max=1.0, update=changed,
                              description="Opacity at the low and high end of the axis's range, "
                                          "as fractions of the peak opacity")

    def draw_shape(self, layout):
        layout.row().prop(self, "axis", expand=True)
        layout.prop(self, "ends")

    def widget_dict(self):
        return {**self.common_dict(), "axis": self.axis, "ends": f32s(self.ends)}

    def set_from(self, data):
        self.set_common(data)
        self.axis, self.ends = data["axis"], data["ends"]


classes = (BivarTrapezoidNode, BivarTentNode, BivarRampNode)
