"""One image with Cycles, Eevee or Workbench: the bivar volumes composited over the scene's own render.

*Render properties > bivar Volumes > Composite Volumes* (``bivar.composite_setup``)
sets it up for the active scene, once; F12 and ``blender -b file.blend -f 1``
then give the finished picture:

- a companion scene ``"<scene> (bivar volumes)"`` holds the same collections
  and objects (linked, not copied) and the same camera, rendered by the bivar
  engine with Film > Transparent. Its scene objects are not drawn but end the
  volume's rays (`bivar.blender.surfaces`): its image is the volume in front
  of the opaque surfaces only, premultiplied;
- the scene's compositor lays it over the scene's render with an Alpha Over
  node (premultiplied), inserted before the compositor's output, so an
  existing compositor set-up is kept. Later edits of the scene (another
  camera, objects added to its top collection, the render size or region)
  reach the companion after each depsgraph update (`sync`). Blender renders the companion scene
  itself for the compositor's Render Layers node, at the main render's
  resolution, frame and render region;
- the volume proxies render as nothing in every engine
  (`bivar.blender.volumes.keep_out_of_renders`).

Opaque surfaces are exact: every pixel is the volume in front of the first
surface, over the surface's shaded colour. What cannot be exact this way:
transparent or refractive surfaces (they end the rays as if opaque, and the
volume behind them is not seen through them), reflections of the volume, the
volume's shadows and light on the scene, and the scene's light on the
volume (bivar's shading has its own head light), and motion blur or depth of
field of the volume (the compositor's Alpha Over takes the sharp image).

The compositor's API differs: Blender 4.x has ``scene.node_tree`` with a
Composite node, 5.x a ``CompositorNodeTree`` data-block in
``scene.compositing_node_group`` with a Group Output; both are handled.
"""
from __future__ import annotations

import bpy

from ..core.errors import BivarError
from . import volumes

COMPANION_SUFFIX = " (bivar volumes)"
NODE_VOLUMES = "bivar volumes"   # the companion scene's Render Layers node
NODE_OVER = "bivar over"         # the Alpha Over node
NODE_SCENE = "bivar scene"       # the scene's own Render Layers node, when one is made


def companion_name(scene) -> str:
    return scene.name + COMPANION_SUFFIX


def companion_scene(scene):
    """The scene that renders `scene`'s volumes with the bivar engine (made or brought up to date)."""
    from .engine import ENGINE_ID
    companion = bpy.data.scenes.get(companion_name(scene))
    if companion is None:
        companion = bpy.data.scenes.new(companion_name(scene))
    companion.render.engine = ENGINE_ID
    companion.render.film_transparent = True
    companion.world = scene.world
    companion.frame_start, companion.frame_end = scene.frame_start, scene.frame_end
    _link_content(scene, companion)
    return companion


#: Render settings the companion copies: the compositor renders it at the main render's size
#: and region, but the bivar engine reads the region's offset and the pixel aspect from its own scene.
SHARED_RENDER_SETTINGS = ("resolution_x", "resolution_y", "resolution_percentage", "pixel_aspect_x",
                          "pixel_aspect_y", "use_border", "use_crop_to_border", "border_min_x", "border_max_x",
                          "border_min_y", "border_max_y")


def _link_content(scene, companion) -> bool:
    """Give `companion` the camera, render size and region, top-level collections and objects of
    `scene` (linked); True if anything changed."""
    changed = False
    if companion.camera != scene.camera:
        companion.camera = scene.camera
        changed = True
    for name in SHARED_RENDER_SETTINGS:
        value = getattr(scene.render, name)
        if getattr(companion.render, name) != value:
            setattr(companion.render, name, value)
            changed = True
    for child in scene.collection.children:
        if companion.collection.children.get(child.name) is None:
            companion.collection.children.link(child)
            changed = True
    for obj in scene.collection.objects:
        if companion.collection.objects.get(obj.name) is None:
            companion.collection.objects.link(obj)
            changed = True
    return changed


def sync(scene) -> bool:
    """Keep the companion of `scene`, if it has one, on its camera and content (after every scene edit)."""
    if scene is None or scene.name.endswith(COMPANION_SUFFIX):
        return False
    companion = bpy.data.scenes.get(companion_name(scene))
    return companion is not None and _link_content(scene, companion)


def _tree(scene):
    """The scene's compositor node tree and its output socket (made if missing)."""
    if hasattr(scene, "compositing_node_group"):   # Blender 5.x
        tree = scene.compositing_node_group
        if tree is None:
            tree = bpy.data.node_groups.new(f"{scene.name} compositing", "CompositorNodeTree")
            scene.compositing_node_group = tree
        if not any(item.item_type == "SOCKET" and item.in_out == "OUTPUT" for item in tree.interface.items_tree):
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        output = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        if output is None:
            output = tree.nodes.new("NodeGroupOutput")
        return tree, output.inputs[0]
    scene.use_nodes = True   # Blender 4.x
    tree = scene.node_tree
    output = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if output is None:
        output = tree.nodes.new("CompositorNodeComposite")
    return tree, output.inputs["Image"]


def _over_inputs(node):
    """(background, foreground) inputs of an Alpha Over node (4.x: Fac, Image, Image; 5.x named)."""
    if "Foreground" in node.inputs:
        return node.inputs["Background"], node.inputs["Foreground"]
    images = [s for s in node.inputs if s.name == "Image"]
    return images[0], images[1]


def set_up(scene):
    """Composite the bivar volumes of `scene` over its own render; return the companion scene.

    Raises
    ------
    BivarError
        The scene renders with the bivar engine itself, or has no camera.
    """
    from .engine import ENGINE_ID
    if scene.render.engine == ENGINE_ID:
        raise BivarError("the scene renders with bivar itself: choose Cycles, Eevee or Workbench for the "
                         "scene's surfaces, then composite the volumes over them")
    if scene.camera is None:
        raise BivarError("the scene has no camera")
    companion = companion_scene(scene)
    tree, output = _tree(scene)
    nodes, links = tree.nodes, tree.links
    over = nodes.get(NODE_OVER)
    if over is None:
        over = nodes.new("CompositorNodeAlphaOver")
        over.name = over.label = NODE_OVER
    layer = nodes.get(NODE_VOLUMES)
    if layer is None:
        layer = nodes.new("CompositorNodeRLayers")
        layer.name = layer.label = NODE_VOLUMES
    layer.scene = companion
    background, foreground = _over_inputs(over)
    if not background.is_linked:
        source = output.links[0].from_socket if output.is_linked else None
        if source is None or source.node == over:
            scene_layer = next((n for n in nodes if n.bl_idname == "CompositorNodeRLayers" and n != layer
                                and n.scene == scene), None)
            if scene_layer is None:
                scene_layer = nodes.new("CompositorNodeRLayers")
                scene_layer.name = scene_layer.label = NODE_SCENE
                scene_layer.scene = scene
            source = scene_layer.outputs["Image"]
        links.new(source, background)
    links.new(layer.outputs["Image"], foreground)   # premultiplied: the bivar engine's Combined
    links.new(over.outputs[0], output)
    over.location = (output.node.location.x - 200, output.node.location.y)
    layer.location = (over.location.x - 300, over.location.y - 300)
    scene.render.use_compositing = True
    volumes.keep_all_out_of_renders()
    return companion


class BIVAR_OT_composite_setup(bpy.types.Operator):
    """Composite the bivar volumes over this scene's render (Cycles, Eevee, Workbench), depth-correct for \
opaque surfaces: a companion scene renders them with the bivar engine"""

    bl_idname = "bivar.composite_setup"
    bl_label = "Composite Volumes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            companion = set_up(context.scene)
        except BivarError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"bivar volumes composited from scene {companion.name!r}")
        return {"FINISHED"}


class RENDER_PT_bivar_composite(bpy.types.Panel):
    bl_label = "bivar Volumes"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        from .engine import ENGINE_ID
        return context.scene is not None and context.scene.render.engine != ENGINE_ID

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        companion = bpy.data.scenes.get(companion_name(scene))
        col = layout.column()
        if companion is not None:
            col.label(text=f"Volumes from {companion.name!r}", icon="CHECKMARK")
        col.operator(BIVAR_OT_composite_setup.bl_idname,
                     text="Update Composite" if companion is not None else "Composite Volumes", icon="NODE_COMPOSITING")
        col.label(text="Opaque surfaces are exact; see the README for what is not", icon="INFO")


classes = (BIVAR_OT_composite_setup, RENDER_PT_bivar_composite)
