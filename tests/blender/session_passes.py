"""Passes and view layers session (issue 16): the Volume Depth pass against the CPU reference, and
Composite Volumes over Workbench per view layer (exclusion, holdout, indirect only) with Depth
combining the surfaces and the volume.

The LOX sample at 48x40 (lox_scene) in a collection "Volumes", a cube in a collection "Props" half in
front of the volume. Saves .npy images (row 0 at the top), the camera, the world mesh and the cube's
triangles for the CPU references of test_blender_passes.py. argv: zip, samples folder, out folder.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, render_exr, report, sub  # noqa: E402
from lox_scene import lox_scene  # noqa: E402

import mathutils  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
W, H = 48, 40
result = {"install_s": install(zip_path)}
engine, volumes, storage = sub("blender.engine"), sub("blender.volumes"), sub("blender.storage")
convert, compositing = sub("blender.nodes.convert"), sub("blender.compositing")

scene, obj, cam = lox_scene(samples, W, H)
result["tf"] = convert.tree_to_dict(obj.bivar.tree)
dg = bpy.context.evaluated_depsgraph_get()
view = engine.camera_view(cam.evaluated_get(dg), dg, W, H)
result["camera"] = view.to_camera().to_dict()
result["forward"] = list(view.forward)
np.savez(os.path.join(out, "world_mesh.npz"),
         **{k: getattr(volumes.world_mesh(storage.load_object(obj), obj.matrix_world), k)
            for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")})

# The cube: half in front of the volume, on the camera's side.
centre = obj.matrix_world @ mathutils.Vector(storage.load_object(obj).points.mean(axis=0))
to_eye = (cam.location - centre).normalized()
side = to_eye.cross(mathutils.Vector((0.0, 0.0, 1.0))).normalized()
bpy.ops.mesh.primitive_cube_add(size=1.2, location=centre + 1.5 * to_eye + 0.9 * side, rotation=(0.4, 0.2, 0.1))
cube = bpy.context.active_object
cube.name = "Cube"
cube.data.calc_loop_triangles()
tris = np.array([list(t.vertices) for t in cube.data.loop_triangles])
points = np.array([list(cube.matrix_world @ v.co) for v in cube.data.vertices])
result["cube"] = points[tris].tolist()

for name, member in (("Volumes", obj), ("Props", cube)):
    collection = bpy.data.collections.new(name)
    scene.collection.children.link(collection)
    for users in list(member.users_collection):
        users.objects.unlink(member)
    collection.objects.link(member)
first = scene.view_layers[0]
layers = {"ViewLayer": first}
for name in ("Excluded", "Held", "Indirect", "NoProps"):
    layers[name] = scene.view_layers.new(name)
layers["Excluded"].layer_collection.children["Volumes"].exclude = True
layers["Held"].layer_collection.children["Volumes"].holdout = True
layers["Indirect"].layer_collection.children["Volumes"].indirect_only = True
layers["NoProps"].layer_collection.children["Props"].exclude = True
bpy.context.view_layer.objects.active = obj

tree, output = compositing._tree(scene)
node = tree.nodes.new("CompositorNodeRLayers")
node.name = "layers"
node.scene = scene
tree.links.new(node.outputs["Image"], output)
scene.render.use_compositing = True


def render(name):
    image = render_exr(scene, os.path.join(out, name + ".exr"))
    np.save(os.path.join(out, name + ".npy"), image)
    return image


def only(name):
    """Render only layer `name` (the others switched off) and read it through the compositor."""
    for layer_name, layer in layers.items():
        layer.use = layer_name == name
    node.layer = name


# Each layer in the bivar engine and in Workbench (the surfaces alone: the proxy renders as nothing).
for engine_id, label in ((engine.ENGINE_ID, "bivar"), ("BLENDER_WORKBENCH", "surfaces")):
    scene.render.engine = engine_id
    for name in layers:
        only(name)
        render(f"{label}_{name}")

# Composite Volumes over Workbench, each layer (the refresh follows the node's layer).
scene.render.engine = "BLENDER_WORKBENCH"
for name in layers:
    only(name)
    result.setdefault("composite_ops", []).append(list(bpy.ops.bivar.composite_setup()))
    render(f"composite_{name}")
companion = bpy.data.scenes[compositing.companion_name(scene)]
result["companion_layers"] = sorted(layer.name for layer in companion.view_layers)
result["in_sync"] = compositing.layers_in_sync(scene)
layers["NoProps"].use_pass_z = True
result["in_sync_after_pass_change"] = compositing.layers_in_sync(scene)
layers["NoProps"].use_pass_z = False
result["remove_op"] = list(bpy.ops.bivar.composite_remove())

# Depth: Workbench's own, the bivar engine's (surfaces and volume), and the composite's (the layer's
# Depth users get the companion's).
only("ViewLayer")
first.use_pass_z = True
tree.links.new(node.outputs["Depth"], output)
np.save(os.path.join(out, "depth_surfaces.npy"), render("depth_surfaces_exr")[..., 0])
scene.render.engine = engine.ENGINE_ID
np.save(os.path.join(out, "depth_bivar.npy"), render("depth_bivar_exr")[..., 0])
scene.render.engine = "BLENDER_WORKBENCH"
result["depth_composite_op"] = list(bpy.ops.bivar.composite_setup())
result["depth_linked_from"] = [link.from_node.name for link in output.links]
np.save(os.path.join(out, "depth_composite.npy"), render("depth_composite_exr")[..., 0])
bpy.ops.bivar.composite_remove()
tree.links.new(node.outputs["Image"], output)
first.use_pass_z = False

# The Volume Depth pass (bivar engine): the first depth where the opacity reaches the threshold.
scene.render.engine = engine.ENGINE_ID
result["volume_depth_op"] = list(bpy.ops.bivar.volume_depth(enable=True))
result["passes"] = sorted(p.name for p in node.outputs if p.enabled)
for label, hide_cube in (("", True), ("_cube", False)):
    cube.hide_render = hide_cube
    for threshold in (0.3, 0.6):
        first.bivar.depth_threshold = threshold
        tree.links.new(node.outputs["VolumeDepth"], output)
        np.save(os.path.join(out, f"volume_depth_{threshold}{label}.npy"),
                render(f"volume_depth_exr_{threshold}{label}")[..., 0])
cube.hide_render = False
tree.links.new(node.outputs["Image"], output)
render("with_volume_depth")   # the image itself does not change
bpy.ops.bivar.volume_depth(enable=False)
result["passes_off"] = sorted(p.name for p in node.outputs if p.enabled)
render("without_volume_depth")
report(result, os.path.join(out, "session_passes.json"))
