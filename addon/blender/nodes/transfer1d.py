"""1D transfer function: piecewise-linear RGBA over s, for the 1D mode."""
import bpy
from bpy.props import CollectionProperty, FloatProperty, FloatVectorProperty, IntProperty

from .base import BivarNode, changed
from .convert import f32, f32s


class BivarKnot(bpy.types.PropertyGroup):
    """One knot: s, linear RGB, and alpha (extinction per unit distance)."""

    s: FloatProperty(name="s", default=0.0, update=changed)
    color: FloatVectorProperty(name="Color", subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                               default=(1.0, 1.0, 1.0), update=changed)
    alpha: FloatProperty(name="Alpha", default=1.0, min=0.0, update=changed,
                         description="Extinction per unit distance at this knot")


class BivarTransfer1DNode(BivarNode, bpy.types.Node):
    """Piecewise-linear RGBA over s (knots strictly increasing in s)"""

    bl_idname = "BivarTransfer1DNode"
    bl_label = "1D Transfer Function"

    knots: CollectionProperty(type=BivarKnot)
    active_knot: IntProperty(default=0)

    def init(self, context):
        self.outputs.new("BivarTransfer1DSocket", "1D")
        for s, alpha in ((0.0, 0.0), (1.0, 1.0)):
            knot = self.knots.add()
            knot.s, knot.alpha = s, alpha

    def draw_buttons(self, context, layout):
        col = layout.column(align=True)
        for index, knot in enumerate(self.knots):
            row = col.row(align=True)
            row.prop(knot, "s", text="")
            row.prop(knot, "color", text="")
            row.prop(knot, "alpha", text="")
            op = row.operator("bivar.knot_remove", text="", icon="X")
            op.node_name, op.index = self.name, index
        op = layout.operator("bivar.knot_add", text="Add Knot", icon="ADD")
        op.node_name = self.name

    def transfer1d_dict(self) -> dict:
        return {"s": [f32(k.s) for k in self.knots],
                "rgba": [f32s(k.color) + [f32(k.alpha)] for k in self.knots]}

    def set_from(self, data: dict) -> None:
        self.knots.clear()
        for s, rgba in zip(data["s"], data["rgba"]):
            knot = self.knots.add()
            knot.s, knot.color, knot.alpha = s, rgba[:3], rgba[3]
