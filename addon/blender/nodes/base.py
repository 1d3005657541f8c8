"""The node tree type, its two socket types and what every bivar node shares."""
import bpy
from bpy.props import BoolProperty, CollectionProperty, FloatProperty, FloatVectorProperty

from ... import tree_property_changed as changed  # the top-level package: Blender 4.2 (bivar/__init__.py)
from ..props import TREE_IDNAME


class BivarTransferTree(bpy.types.NodeTree):
    """Bivariate transfer function over (scalar s, gradient magnitude g)"""

    bl_idname = TREE_IDNAME
    bl_label = "bivar Transfer Function"
    bl_icon = "NODE_TEXTURE"

    def update(self):  # links or nodes added / removed
        from .. import handlers
        handlers.tree_changed(self)


class BivarWidgetSocket(bpy.types.NodeSocket):
    """A widget of the bivariate transfer function"""

    bl_idname = "BivarWidgetSocket"
    bl_label = "Widget"

    def draw(self, context, layout, node, text):
        layout.label(text=text)

    @classmethod
    def draw_color_simple(cls):
        return (0.95, 0.6, 0.15, 1.0)


class BivarTransfer1DSocket(bpy.types.NodeSocket):
    """The 1D transfer function of the 1D mode"""

    bl_idname = "BivarTransfer1DSocket"
    bl_label = "1D Transfer Function"

    def draw(self, context, layout, node, text):
        layout.label(text=text)

    @classmethod
    def draw_color_simple(cls):
        return (0.4, 0.7, 0.95, 1.0)


class BivarNode:
    """Mixin: bivar nodes live only in bivar trees."""

    @classmethod
    def poll(cls, ntree):
        return ntree.bl_idname == TREE_IDNAME


def color_property(default=(1.0, 1.0, 1.0)):
    return FloatVectorProperty(name="Color", subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                               default=default, update=changed,
                               description="Linear RGB emission colour")


def range_property(name, default, description):
    return FloatVectorProperty(name=name, size=2, default=default, update=changed,
                               description=description + " (lo, hi; ends inclusive)")


class BivarColorKnot(bpy.types.PropertyGroup):
    """One knot of a widget's colour ramp: s and a linear RGB colour."""

    s: FloatProperty(name="s", default=0.0, update=changed)
    color: FloatVectorProperty(name="Color", subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                               default=(1.0, 1.0, 1.0), update=changed)


class WidgetNode(BivarNode):
    """Mixin of the widget nodes: one Widget output, colour (or colour ramp) and opacity properties."""

    kind = ""
    use_color_ramp: BoolProperty(name="Colour Ramp", default=False, update=changed,
                                 description="Colour linear in s between knots (bivar's extension), "
                                             "instead of one colour")
    ramp_knots: CollectionProperty(type=BivarColorKnot)

    def init(self, context):
        self.outputs.new("BivarWidgetSocket", "Widget")

    def draw_color(self, layout):
        row = layout.row(align=True)
        row.prop(self, "color", text="")
        row.prop(self, "opacity")
        layout.prop(self, "use_color_ramp")
        if self.use_color_ramp:
            col = layout.column(align=True)
            for index, knot in enumerate(self.ramp_knots):
                row = col.row(align=True)
                row.prop(knot, "s", text="")
                row.prop(knot, "color", text="")
                op = row.operator("bivar.ramp_knot_remove", text="", icon="X")
                op.node_name, op.index = self.name, index
            layout.operator("bivar.ramp_knot_add", text="Add Colour Knot", icon="ADD").node_name = self.name

    def color_ramp_dict(self):
        """The ``color_ramp`` of this node's widget (knots in s order), or None."""
        if not self.use_color_ramp or not len(self.ramp_knots):
            return None
        from .convert import f32, f32s
        knots = sorted(self.ramp_knots, key=lambda k: k.s)
        return {"s": [f32(k.s) for k in knots], "rgb": [f32s(k.color) for k in knots]}

    def set_color_ramp(self, ramp) -> None:
        self.ramp_knots.clear()
        self.use_color_ramp = ramp is not None
        for s, rgb in zip(*(() if ramp is None else (ramp["s"], ramp["rgb"]))):
            knot = self.ramp_knots.add()
            knot.s, knot.color = s, rgb

    def widget_dict(self) -> dict:
        """This node's widget as a `bivar-tf/1` dict (values are float32, see `convert`)."""
        raise NotImplementedError

    def set_from(self, data: dict) -> None:
        """Set the properties from a validated widget dict."""
        raise NotImplementedError


classes = (BivarTransferTree, BivarWidgetSocket, BivarTransfer1DSocket, BivarColorKnot)
