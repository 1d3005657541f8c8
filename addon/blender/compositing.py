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
  node (premultiplied) after each Render Layers node of the scene, one per
  view layer, so an existing compositor set-up is kept and every layer has
  its own volumes (its exclusion, holdout and indirect-only flags); what
  used a layer's Depth uses the companion's, surfaces and volume together. Later edits of the scene (another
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
NODE_VOLUMES = "bivar volumes"   # the companion's Render Layers node of each layer (a name prefix)
NODE_OVER = "bivar over"         # the Alpha Over node of each layer (a name prefix)
NODE_CUT = "bivar holdout"       # the Set Alpha node cutting each layer's render behind held-out volumes
NODE_SCENE = "bivar scene"       # the scene's own Render Layers node, when one is made
#: The pass switches a companion layer copies from its scene's layer of the same name (the passes
#: its render writes for the compositor; its volume flags are read from that layer at render time).
PASS_FLAGS = ("use_pass_z", "use_pass_emit", "use_pass_object_index")


def companion_name(scene) -> str:
    return scene.name + COMPANION_SUFFIX


def companion_scene(scene):
    """The scene that renders `scene`'s volumes with the bivar engine (made or brought up to date).

    It holds nothing itself: `scene` is its background set, so its depsgraph
    has every object of `scene` as it is at render time (objects added later
    included), and the bivar engine takes the camera, the pixel aspect and
    the Render Region's offset from `scene` (`source_scene`). It has one view
    layer per layer of `scene`, of the same name, use and passes
    (`sync_layers`); rendering one, the engine follows the exclusion, holdout
    and indirect-only flags of `scene`'s layer of that name
    (`bivar.blender.engine.flags_layer`).
    """
    companion = bpy.data.scenes.get(companion_name(scene))
    if companion is None:
        companion = bpy.data.scenes.new(companion_name(scene))
    companion.background_set = scene
    companion.camera = scene.camera
    companion.render.engine = ENGINE_ID
    companion.render.film_transparent = True
    companion.frame_start, companion.frame_end = scene.frame_start, scene.frame_end
    sync_layers(scene, companion)
    return companion


def sync_layers(scene, companion) -> None:
    """Give `companion` one view layer per layer of `scene`: the same names, use and pass switches."""
    names = [layer.name for layer in scene.view_layers]
    spare = [layer for layer in companion.view_layers if layer.name not in names]
    for name in names:
        mine = companion.view_layers.get(name)
        if mine is None and spare:   # a scene always has a layer: rename one rather than add and remove
            mine = spare.pop()
            mine.name = name
        elif mine is None:
            mine = companion.view_layers.new(name)
        source = scene.view_layers[name]
        mine.use = source.use
        for flag in PASS_FLAGS:
            setattr(mine, flag, getattr(source, flag))
        mine.bivar.volume_depth = source.bivar.volume_depth
        mine.update_render_passes()   # the companion's HoldoutMask and VolumeDepth sockets
    for layer in spare:
        companion.view_layers.remove(layer)


def layers_in_sync(scene) -> bool:
    """Whether the companion's view layers match `scene`'s (else the refresh button is needed)."""
    companion = bpy.data.scenes.get(companion_name(scene))
    if companion is None:
        return True
    mine = {layer.name: layer for layer in companion.view_layers}
    return (set(mine) == {layer.name for layer in scene.view_layers}
            and all(mine[layer.name].use == layer.use and mine[layer.name].bivar.volume_depth == layer.bivar.volume_depth
                    and all(getattr(mine[layer.name], f) == getattr(layer, f) for f in PASS_FLAGS)
                    for layer in scene.view_layers))


def source_scene(scene):
    """The scene `scene` is the composite companion of, or None."""
    source = scene.background_set
    return source if source is not None and scene.name == companion_name(source) else None


def _compositor(scene):
    """The scene's compositor node tree, or None (4.x ``node_tree``, 5.x ``compositing_node_group``)."""
    return scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree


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


def _ours(node, prefix) -> bool:
    return node.name == prefix or node.name.startswith(prefix + " (")


def remove(scene) -> bool:
    """Undo `set_up`: each Alpha Over and companion Render Layers node goes, what fed an Alpha Over's
    background feeds its targets again (and the scene's Depth what the companion's Depth fed), and
    the companion scene is deleted. False if there was nothing to remove."""
    companion = bpy.data.scenes.get(companion_name(scene))
    tree = _compositor(scene)
    found = companion is not None
    if tree is not None:
        nodes, links = tree.nodes, tree.links
        for over in [n for n in nodes if _ours(n, NODE_OVER)]:
            found = True
            background, foreground = _over_inputs(over)
            source = background.links[0].from_socket if background.is_linked else None
            if source is not None and _ours(source.node, NODE_CUT):   # through the holdout's Set Alpha
                image = source.node.inputs["Image"]
                source = image.links[0].from_socket if image.is_linked else None
            for link in list(over.outputs[0].links):
                if source is not None:
                    links.new(source, link.to_socket)
            volumes_node = foreground.links[0].from_node if foreground.is_linked else None
            depth = volumes_node.outputs.get("Depth") if volumes_node is not None else None
            scene_depth = source.node.outputs.get("Depth") if source is not None else None
            if depth is not None and scene_depth is not None:
                for link in list(depth.links):
                    links.new(scene_depth, link.to_socket)
            nodes.remove(over)
        for node in [n for n in nodes if _ours(n, NODE_VOLUMES) or _ours(n, NODE_CUT)]:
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


def _over_for(tree, scene_layer, companion, layer_name: str, suffix: str):
    """The Alpha Over laying `companion`'s layer `layer_name` over what `scene_layer` (a socket) gives,
    made if missing; the companion's Render Layers node beside it."""
    nodes, links = tree.nodes, tree.links
    over = nodes.get(NODE_OVER + suffix)
    if over is None:
        over = nodes.new("CompositorNodeAlphaOver")
        over.name = over.label = NODE_OVER + suffix
    volumes_node = nodes.get(NODE_VOLUMES + suffix)
    if volumes_node is None:
        volumes_node = nodes.new("CompositorNodeRLayers")
        volumes_node.name = volumes_node.label = NODE_VOLUMES + suffix
    volumes_node.scene = companion
    volumes_node.layer = layer_name
    # Held-out volumes cut the scene's render behind them: Set Alpha (Apply Mask, the default in
    # every version) multiplies it, alpha included, by the companion's HoldoutMask.
    cut = nodes.get(NODE_CUT + suffix)
    if cut is None:
        cut = nodes.new("CompositorNodeSetAlpha")
        cut.name = cut.label = NODE_CUT + suffix
    links.new(scene_layer, cut.inputs["Image"])
    links.new(volumes_node.outputs["HoldoutMask"], cut.inputs["Alpha"])
    background, foreground = _over_inputs(over)
    links.new(cut.outputs["Image"], background)
    links.new(volumes_node.outputs["Image"], foreground)   # premultiplied: the bivar engine's Combined
    return over, volumes_node, cut


def set_up(scene):
    """Composite the bivar volumes of `scene` over its own render; return the companion scene.

    Every Render Layers node of `scene` in its compositor gets an Alpha Over
    right after it, laying the companion's layer of the same name over that
    layer's image: what used that layer's image uses the composite, so an
    existing set-up (several layers mixed, effects after them) is kept, and
    each layer has its own volumes (exclusion, holdout, indirect only). What
    used the layer's Depth uses the companion's, which is the surfaces and
    the volume together (`bivar.blender.engine.combined_depth`). With no
    Render Layers node of the scene, one is made for its first layer.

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
    scene_layers = [n for n in nodes if n.bl_idname == "CompositorNodeRLayers" and n.scene == scene]
    if not output.is_linked or not scene_layers:
        made = nodes.get(NODE_SCENE) or nodes.new("CompositorNodeRLayers")
        made.name = made.label = NODE_SCENE
        made.scene = scene
        if not output.is_linked:
            links.new(made.outputs["Image"], output)
        scene_layers = [made] if made not in scene_layers else scene_layers
    for node in scene_layers:
        if node.layer not in companion.view_layers:
            continue
        suffix = f" ({node.name})"
        image = node.outputs["Image"]
        targets = [link.to_socket for link in image.links
                   if not (_ours(link.to_node, NODE_OVER) or _ours(link.to_node, NODE_CUT))]
        over, volumes_node, cut = _over_for(tree, image, companion, node.layer, suffix)
        if not targets and not over.outputs[0].is_linked and node.name == NODE_SCENE:
            targets = [output]
        for target in targets:
            links.new(over.outputs[0], target)
        # The layer's Depth users take the companion's: surfaces and volume together.
        depth, combined = node.outputs.get("Depth"), volumes_node.outputs.get("Depth")
        if depth is not None and combined is not None and companion.view_layers[node.layer].use_pass_z:
            for link in list(depth.links):
                links.new(combined, link.to_socket)
        cut.location = (node.location.x + 250, node.location.y)
        over.location = (node.location.x + 450, node.location.y)
        volumes_node.location = (node.location.x, node.location.y - 450)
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
            if not layers_in_sync(scene):
                col.label(text="View layers or passes changed: refresh the composite", icon="ERROR")
        col.label(text="Opaque surfaces are exact; docs/blender.md says what is not", icon="INFO")


classes = (BIVAR_OT_composite_setup, BIVAR_OT_composite_remove, RENDER_PT_bivar_composite)
