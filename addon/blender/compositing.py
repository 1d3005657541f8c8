"""One image with Cycles, Eevee or Workbench: the bivar volumes composited over the scene's own render.

*Render properties > bivar Volumes > Composite Volumes* (``bivar.composite_setup``)
sets it up for the active scene, once; F12 and ``blender -b file.blend -f 1``
then give the finished picture:

- a companion scene ``"<scene> (bivar volumes)"`` has the scene as its
  background set (so the same objects, nothing copied or linked) and is
  rendered by the bivar engine with Film > Transparent, with the scene's
  camera. Its scene objects are not drawn but end the
  volume's rays (`bivar.blender.surfaces`): its image is the volume in front
  of the opaque surfaces only, premultiplied;
- the scene's compositor lays it over the scene's render with an Alpha Over
  node (premultiplied), inserted before the compositor's output, so an
  existing compositor set-up is kept. Later edits of the scene (another
  camera, new objects, the render size or region) need no new set-up. Blender renders the companion scene
  itself for the compositor's Render Layers node, at the main render's
  resolution, frame and render region;
- the volume proxies render as nothing in every engine
  (`bivar.blender.volumes.keep_out_of_renders`).

It is one toggle (*Composite Volumes* on, *Remove Composite* off: `is_set_up`
says which; the panel shows it whatever the engine): `remove` takes the
nodes and the companion scene out again and relinks what fed the output.
The volume is never drawn twice: when the scene itself renders with the
bivar engine while the composite is set up, the companion draws nothing
(`companion_draws`), so every engine combination shows each volume once.

Opaque surfaces are exact: every pixel is the volume in front of the first
surface, over the surface's shaded colour. What cannot be exact this way:
transparent or refractive surfaces (they do not end the rays, so the volume
behind them is laid over them, neither refracted nor tinted, and the render
names them: `bivar.blender.surfaces.see_through`), reflections of the volume, the
volume's shadows and light on the scene, and the scene's light on the
volume (bivar's shading has its own head light), and motion blur or depth of
field of the volume (the compositor's Alpha Over takes the sharp image).

The compositor's API differs: Blender 4.x has ``scene.node_tree`` with a
Composite node, 5.x a ``CompositorNodeTree`` data-block in
``scene.compositing_node_group`` with a Group Output; both are handled.
"""
from __future__ import annotations

import bpy

from .. import ENGINE_ID
from ..core.errors import BivarError
from . import volumes

COMPANION_SUFFIX = " (bivar volumes)"
NODE_VOLUMES = "bivar volumes"   # the companion scene's Render Layers node
NODE_OVER = "bivar over"         # the Alpha Over node
NODE_SCENE = "bivar scene"       # the scene's own Render Layers node, when one is made


def companion_name(scene) -> str:
    return scene.name + COMPANION_SUFFIX


def companion_scene(scene):
    """The scene that renders `scene`'s volumes with the bivar engine (made or brought up to date).

    It holds nothing itself: `scene` is its background set, so its depsgraph
    has every object of `scene` as it is at render time (objects added later
    included), and the bivar engine takes the camera, the pixel aspect and
    the Render Region's offset from `scene` (`source_scene`).
    """
    companion = bpy.data.scenes.get(companion_name(scene))
    if companion is None:
        companion = bpy.data.scenes.new(companion_name(scene))
    companion.background_set = scene
    companion.camera = scene.camera
    companion.render.engine = ENGINE_ID
    companion.render.film_transparent = True
    companion.frame_start, companion.frame_end = scene.frame_start, scene.frame_end
    return companion


def source_scene(scene):
    """The scene `scene` is the composite companion of, or None."""
    source = scene.background_set
    return source if source is not None and scene.name == companion_name(source) else None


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


def is_set_up(scene) -> bool:
    """Whether `scene`'s compositor lays the bivar volumes over its render (its companion exists)."""
    return bpy.data.scenes.get(companion_name(scene)) is not None


def companion_draws(companion) -> bool:
    """Whether a composite companion scene draws its volumes: not when its scene renders with bivar
    itself (that render has them already; the composite would add them a second time)."""
    source = source_scene(companion)
    return source is None or source.render.engine != ENGINE_ID


def remove(scene) -> bool:
    """Undo `set_up`: the Alpha Over and the companion's Render Layers node go, what fed the Alpha
    Over's background feeds the output again, and the companion scene is deleted. False if there
    was nothing to remove."""
    companion = bpy.data.scenes.get(companion_name(scene))
    tree = scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree
    found = companion is not None
    if tree is not None:
        nodes, links = tree.nodes, tree.links
        over = nodes.get(NODE_OVER)
        if over is not None:
            found = True
            background, _ = _over_inputs(over)
            source = background.links[0].from_socket if background.is_linked else None
            targets = [link.to_socket for link in over.outputs[0].links]
            nodes.remove(over)
            for target in targets:
                if source is not None:
                    links.new(source, target)
        for name in (NODE_VOLUMES,):
            node = nodes.get(name)
            if node is not None:
                nodes.remove(node)
        made = nodes.get(NODE_SCENE)
        if made is not None and not any(link.is_valid for out in made.outputs for link in out.links):
            nodes.remove(made)
    if companion is not None:
        bpy.data.scenes.remove(companion)
    return found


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


class BIVAR_OT_composite_remove(bpy.types.Operator):
    """Stop compositing the bivar volumes over this scene's render: remove the nodes and the \
companion scene that Composite Volumes made"""

    bl_idname = "bivar.composite_remove"
    bl_label = "Remove Composite"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        if not remove(context.scene):
            self.report({"WARNING"}, "this scene has no bivar composite to remove")
            return {"CANCELLED"}
        self.report({"INFO"}, "bivar composite removed")
        return {"FINISHED"}


class RENDER_PT_bivar_composite(bpy.types.Panel):
    bl_label = "bivar Volumes"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    @classmethod
    def poll(cls, context):
        # Always shown (whatever the engine), so a composite can be seen and undone from anywhere.
        return context.scene is not None and source_scene(context.scene) is None

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        on = is_set_up(scene)
        col = layout.column()
        row = col.row(align=True)
        if on:
            row.operator(BIVAR_OT_composite_remove.bl_idname, text="Composite Volumes: On", icon="CHECKBOX_HLT",
                         depress=True)
            row.operator(BIVAR_OT_composite_setup.bl_idname, text="", icon="FILE_REFRESH")
        else:
            row.operator(BIVAR_OT_composite_setup.bl_idname, text="Composite Volumes: Off", icon="CHECKBOX_DEHLT")
        if on and scene.render.engine == ENGINE_ID:
            col.label(text="bivar renders the volumes itself; the composite adds none", icon="INFO")
        elif on:
            col.label(text=f"Volumes from {companion_name(scene)!r}", icon="NODE_COMPOSITING")
        col.label(text="Opaque surfaces are exact; docs/blender.md says what is not", icon="INFO")


classes = (BIVAR_OT_composite_setup, BIVAR_OT_composite_remove, RENDER_PT_bivar_composite)
