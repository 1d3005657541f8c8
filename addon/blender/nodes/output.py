"""Output node: collects the widgets (in link order) and holds the tree-wide settings."""
import bpy
from bpy.props import EnumProperty, FloatProperty

from .base import BivarNode, changed
from .convert import f32

EMISSION = (("weighted", "Weighted", "Emission = colour x opacity (standard pre-integration)"),
            ("paper", "Paper", "Constant colour wherever a widget has opacity (the paper's model)"))


class BivarOutputNode(BivarNode, bpy.types.Node):
    """The transfer function the volume renders with"""

    bl_idname = "BivarOutputNode"
    bl_label = "Transfer Function Output"

    unit_distance: FloatProperty(name="Unit Distance", default=1.0, min=1e-30, update=changed,
                                 description="World distance over which an opacity of 1 gives an optical "
                                             "depth of 1 (as Cycles' volume density: scaling the object up "
                                             "makes it denser; scale this with it to keep its look)")
    emission: EnumProperty(name="Emission", items=EMISSION, default="weighted", update=changed)
    ambient: FloatProperty(name="Ambient", default=1.0, min=0.0, update=changed)
    diffuse: FloatProperty(name="Diffuse", default=0.0, min=0.0, update=changed)
    specular: FloatProperty(name="Specular", default=0.0, min=0.0, update=changed)
    shininess: FloatProperty(name="Shininess", default=32.0, min=0.0, update=changed)
    silhouette_power: FloatProperty(name="Silhouette Power", default=0.0, min=0.0, update=changed,
                                    description="Silhouette term (1 - |n.v|)^p; 0 turns it off")

    def init(self, context):
        self.inputs.new("BivarWidgetSocket", "Widgets", use_multi_input=True)
        self.inputs.new("BivarTransfer1DSocket", "1D")

    def draw_settings(self, layout):
        col = layout.column()
        col.prop(self, "emission")
        col.prop(self, "unit_distance")
        sub = col.column(align=True)
        sub.prop(self, "ambient")
        sub.prop(self, "diffuse")
        sub.prop(self, "specular")
        sub.prop(self, "shininess")
        col.prop(self, "silhouette_power")

    def draw_buttons(self, context, layout):
        self.draw_settings(layout)

    def settings_dict(self) -> dict:
        return {"unit_distance": f32(self.unit_distance), "emission": self.emission,
                "shading": {"ambient": f32(self.ambient), "diffuse": f32(self.diffuse),
                            "specular": f32(self.specular), "shininess": f32(self.shininess)},
                "silhouette": {"power": f32(self.silhouette_power)}}

    def set_from(self, data: dict) -> None:
        shading = data.get("shading", {})
        self.unit_distance = data.get("unit_distance", 1.0)
        self.emission = data.get("emission", "weighted")
        self.ambient = shading.get("ambient", 1.0)
        self.diffuse = shading.get("diffuse", 0.0)
        self.specular = shading.get("specular", 0.0)
        self.shininess = shading.get("shininess", 32.0)
        self.silhouette_power = data.get("silhouette", {}).get("power", 0.0)
