"""The "bivar Transfer Function" node tree: one node per widget type, a 1D node, an output node."""
import bpy

from . import bands, base, box, gaussian, linear, output, transfer1d

NODE_CLASSES = (box.BivarBoxNode, gaussian.BivarGaussianNode, bands.BivarTriangleBandsNode,
                bands.BivarSineBandsNode, *linear.classes, transfer1d.BivarTransfer1DNode, output.BivarOutputNode)

classes = (*base.classes, transfer1d.BivarKnot, *NODE_CLASSES)


def draw_add_menu(self, context):
    """Entries of Shift+A in a bivar tree."""
    space = context.space_data
    if getattr(space, "tree_type", None) != base.BivarTransferTree.bl_idname:
        return
    layout = self.layout
    for cls in NODE_CLASSES:
        op = layout.operator("node.add_node", text=cls.bl_label)
        op.type = cls.bl_idname
        op.use_transform = True


def register():
    bpy.types.NODE_MT_add.append(draw_add_menu)


def unregister():
    bpy.types.NODE_MT_add.remove(draw_add_menu)
