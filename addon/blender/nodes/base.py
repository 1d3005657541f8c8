"""The node tree type, its two socket types and what every bivar node shares."""
import bpy
from bpy.props import FloatVectorProperty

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


class WidgetNode(BivarNode):
    """Mixin of the four widget nodes: one Widget output, colour and opacity properties."""

    kind = ""

    def init(self, context):
        self.outputs.new("BivarWidgetSocket", "Widget")

    def draw_color(self, layout):
        row = layout.row(align=True)
        row.prop(self, "color", text="")
        row.prop(self, "opacity")

    def widget_dict(self) -> dict:
        """This node's widget as a `bivar-tf/1` dict (values are float32, see `convert`)."""
        raise NotImplementedError

    def set_from(self, data: dict) -> None:
        """Set the properties from a validated widget dict."""
        raise NotImplementedError


classes = (BivarTransferTree, BivarWidgetSocket, BivarTransfer1DSocket)
