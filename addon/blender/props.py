"""Properties the add-on adds to Blender's data: per object, per mesh.

- ``Object.bivar`` (`BivarObjectSettings`): the transfer-function tree the
  object uses (several objects may share one), the render mode and the
  drawing method (projected tetrahedra, ray casting, or auto).
- ``Mesh.bivar_tets`` (`BivarTetData`): the tetrahedral data saved in the
  .blend (see `storage`). The arrays are ID properties inside this group,
  so they are saved and reloaded with the file, and, being under a
  registered property, stay out of the Custom Properties panel.
"""
import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty, StringProperty)

# Property callbacks are defined in the package's top-level module for Blender 4.2 (see bivar/__init__.py).
from .. import TREE_IDNAME, is_bivar_tree, object_settings_changed  # noqa: F401  (TREE_IDNAME: used from here)

MODES = (("analytic", "Analytic", "Exact pre-integration of every widget (post-classification)"),
         ("approx", "Approximate", "N linear parts per segment (pre-classification, the paper's approximation)"),
         ("1d", "1D", "The 1D transfer function node, standard pre-integration"))
#: The drawing path (`bivar.plan.rays.METHODS`): both exact; auto picks per frame by the planner's cost model.
METHODS = (("auto", "Auto", "Per frame, the faster path by the planner's cost model (rays where visible cells "
                            "outnumber covered pixels)"),
           ("pt", "Projected Tetrahedra", "Every visible cell sorted and rasterized (the paper's pass)"),
           ("rays", "Ray Casting", "Each pixel's ray walked through the cells (compute shaders)"))


class BivarObjectSettings(bpy.types.PropertyGroup):
    """How one volume object is drawn."""

    is_volume: BoolProperty(name="Is bivar volume", default=False,
                            description="The object's mesh carries tetrahedral data imported by bivar")
    tree: PointerProperty(name="Transfer Function", type=bpy.types.NodeTree, poll=is_bivar_tree,
                          update=object_settings_changed,
                          description="bivar Transfer Function node tree (objects may share one)")
    mode: EnumProperty(name="Mode", items=MODES, default="analytic", update=object_settings_changed)
    method: EnumProperty(name="Method", items=METHODS, default="auto", update=object_settings_changed,
                         description="How the volume is drawn (renders and viewport); the Statistics panel says "
                                     "which path drew the last frame and why")
    segments: IntProperty(name="Segments", default=10, min=1, soft_max=64, max=1024,
                          update=object_settings_changed,
                          description="Linear parts per ray segment in Approximate mode")
    histogram_g_max: FloatProperty(name="Histogram g max", default=0.0, min=0.0,
                                   update=object_settings_changed,
                                   description="Upper end of the histogram's g axis (at or below g min: "
                                               "the data's maximum)")
    histogram_g_min: FloatProperty(name="Histogram g min", default=0.0, min=0.0,
                                   update=object_settings_changed,
                                   description="Lower end of the histogram's g axis (zoom)")
    histogram_s_range: FloatVectorProperty(name="Histogram s range", size=2, default=(0.0, 0.0),
                                           update=object_settings_changed,
                                           description="The s range the histogram shows (zoom; equal "
                                                       "ends: the data's whole range)")
    histogram_log: BoolProperty(name="Log Scale", default=True, update=object_settings_changed,
                                description="Grey level log(1 + count) (off: the count itself, which "
                                            "shows only the most crowded bins)")
    histogram: PointerProperty(type=bpy.types.Image, name="Histogram",
                               description="The (s, g) histogram image with the widget footprints")


class BivarTetData(bpy.types.PropertyGroup):
    """Bookkeeping of the stored tetrahedral data (the arrays are ID properties of this group)."""

    version: IntProperty(name="Layout version", default=0, description="Stored layout (1 so far)")
    revision: IntProperty(name="Revision", default=0, description="Incremented at every store")
    n_points: IntProperty(name="Points")
    n_tets: IntProperty(name="Tetrahedra")
    n_degenerate: IntProperty(name="Degenerate")
    scalar_name: StringProperty(name="Scalar")
    gmag_name: StringProperty(name="Gradient magnitude")
    source: StringProperty(name="Source file", subtype="FILE_PATH")
    notes: StringProperty(name="Import notes")


classes = (BivarObjectSettings, BivarTetData)


def register():
    bpy.types.Object.bivar = PointerProperty(type=BivarObjectSettings)
    bpy.types.Mesh.bivar_tets = PointerProperty(type=BivarTetData)


def unregister():
    del bpy.types.Mesh.bivar_tets
    del bpy.types.Object.bivar
