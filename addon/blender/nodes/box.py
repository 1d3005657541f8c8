"""Box widget: uniform opacity over an (s, g) rectangle."""
import bpy
from bpy.props import FloatProperty

from .base import WidgetNode, changed, color_property, range_property
from .convert import f32, f32s


class BivarBoxNode(WidgetNode, bpy.types.Node):
    """Uniform opacity over an (s, g) box"""

    bl_idname = "BivarBoxNode"
    bl_label = "Box Widget"
    kind = "box"

    s_range: range_property("s", (0.0, 1.0), "Scalar range")
    g_range: range_property("g", (0.0, 1.0), "Gradient-magnitude range")
    color: color_property((1.0, 0.55, 0.15))
    opacity: FloatProperty(name="Opacity", default=1.0, min=0.0, update=changed,
                           description="Extinction per unit distance inside the box")

    def draw_buttons(self, context, layout):
        col = layout.column(align=True)
        col.prop(self, "s_range")
        col.prop(self, "g_range")
        self.draw_color(layout)

    def widget_dict(self):
        return {"type": "box", "s": f32s(self.s_range), "g": f32s(self.g_range),
                "color": f32s(self.color), "opacity": f32(self.opacity)}

    def set_from(self, data):
        self.s_range, self.g_range = data["s"], data["g"]
        self.color, self.opacity = data["color"], data["opacity"]
