"""Gaussian widget: an axis-aligned 2D Gaussian cut off at `support` standard deviations."""
import bpy
from bpy.props import FloatProperty, FloatVectorProperty

from .base import WidgetNode, changed, color_property
from .convert import f32, f32s


class BivarGaussianNode(WidgetNode, bpy.types.Node):
    """Axis-aligned 2D Gaussian over (s, g)"""

    bl_idname = "BivarGaussianNode"
    bl_label = "Gaussian Widget"
    kind = "gaussian"

    center: FloatVectorProperty(name="Center", size=2, default=(0.5, 0.5), update=changed,
                                description="Center (s0, g0)")
    sigma: FloatVectorProperty(name="Sigma", size=2, default=(0.1, 0.1), min=1e-30, update=changed,
                               description="Standard deviations along s and g")
    support: FloatProperty(name="Support", default=3.0, min=1e-6, update=changed,
                           description="Cut-off, in standard deviations")
    color: color_property((0.2, 0.6, 1.0))
    opacity: FloatProperty(name="Opacity", default=1.0, min=0.0, update=changed,
                           description="Peak extinction per unit distance")

    def draw_buttons(self, context, layout):
        col = layout.column(align=True)
        col.prop(self, "center")
        col.prop(self, "sigma")
        col.prop(self, "support")
        self.draw_color(layout)

    def widget_dict(self):
        return {"type": "gaussian", "center": f32s(self.center), "sigma": f32s(self.sigma),
                "support": f32(self.support), "color": f32s(self.color), "opacity": f32(self.opacity)}

    def set_from(self, data):
        self.center, self.sigma = data["center"], data["sigma"]
        self.support = data.get("support", 3.0)
        self.color, self.opacity = data["color"], data["opacity"]
