"""Render-settings session (issue 16): lens shift, Unit Distance under object scale, view layers,
stereo, and Esc at every stage of a render.

The LOX sample at 48x40 (lox_scene). Saves .npy images (row 0 at the top), the cameras the engine
drew each image with (`View.to_camera`, lens shift included) and the world meshes, for exact CPU
references in test_blender_settings.py. argv: zip, samples folder, out folder.
"""
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, read_exr, render_exr, report, sub  # noqa: E402
from lox_scene import lox_scene  # noqa: E402

import mathutils  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
W, H = 48, 40
result = {"install_s": install(zip_path)}
engine = sub("blender.engine")
volumes = sub("blender.volumes")
storage = sub("blender.storage")
convert = sub("blender.nodes.convert")

scene, obj, cam = lox_scene(samples, W, H)
tree = obj.bivar.tree
output_node = next(n for n in tree.nodes if n.bl_idname == "BivarOutputNode")
result["tf"] = convert.tree_to_dict(tree)

# Every camera the engine draws with, as the spec's camera (+ shift), per view name.
drawn = []
_camera_view = engine.camera_view


def logging_camera_view(*args, **kwargs):
    view = _camera_view(*args, **kwargs)
    drawn.append({"view": kwargs.get("view_name", ""), "camera": view.to_camera().to_dict()})
    return view


engine.camera_view = logging_camera_view


def render(name):
    drawn.clear()
    image = render_exr(scene, os.path.join(out, name + ".exr"))
    np.save(os.path.join(out, name + ".npy"), image)
    if drawn:
        result.setdefault("cameras", {})[name] = drawn[-1]["camera"]
    return image


def save_world_mesh(name):
    np.savez(os.path.join(out, name + ".npz"),
             **{k: getattr(volumes.world_mesh(storage.load_object(obj), obj.matrix_world), k)
                for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")})


save_world_mesh("world_mesh")
render("base")

# Lens shift, perspective and orthographic.
cam.data.shift_x, cam.data.shift_y = 0.13, -0.07
render("shift")
# The viewport's drawing function with the shifted camera's matrices (an off-centre window matrix).
import gpu  # noqa: E402
gpu_pass, viewport = sub("blender.gpu_pass"), sub("blender.viewport")
dg = bpy.context.evaluated_depsgraph_get()
V = cam.matrix_world.normalized().inverted()
P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=W, y=H)
offscreen = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
with offscreen.bind():
    fb = gpu.state.active_framebuffer_get()
    fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
    gpu.state.depth_test_set("NONE")
    viewport.draw_view(dg, V, P, W, H, depth=False)
    np.save(os.path.join(out, "viewport_shift.npy"), gpu_pass.read_pixels(fb, W, H))
offscreen.free()   # a GPU offscreen left for interpreter exit crashes Blender there
cam.data.type, cam.data.ortho_scale = "ORTHO", 7.0
render("shift_ortho")
cam.data.type = "PERSP"
cam.data.shift_x = cam.data.shift_y = 0.0

# Unit Distance is in world units: the object scaled by 2 (camera moved out with it, the same
# view) is as dense as before only when the Unit Distance doubles too.
unit = output_node.unit_distance
location, eye = obj.location.copy(), cam.location.copy()
obj.scale = (2.0, 2.0, 2.0)
cam.location = location + 2.0 * (eye - location)
cam.data.clip_start *= 2.0
bpy.context.view_layer.update()
save_world_mesh("world_mesh_scaled")
render("scaled")
output_node.unit_distance = 2.0 * unit
render("scaled_unit")
output_node.unit_distance = unit
obj.scale = (1.0, 1.0, 1.0)
cam.location = eye
cam.data.clip_start /= 2.0
bpy.context.view_layer.update()

# View layers: the volume in its own collection; a second layer renders it too, a third one
# excludes that collection. Each layer is read through the compositor (Render Layers -> output).
collection = bpy.data.collections.new("Volumes")
scene.collection.children.link(collection)
for users in list(obj.users_collection):
    users.objects.unlink(obj)
collection.objects.link(obj)
first = scene.view_layers[0]
second = scene.view_layers.new("Second")
excluded = scene.view_layers.new("Excluded")
excluded.layer_collection.children["Volumes"].exclude = True
compositing = sub("blender.compositing")
comp_tree, comp_output = compositing._tree(scene)
layer_node = comp_tree.nodes.new("CompositorNodeRLayers")
layer_node.scene = scene
comp_tree.links.new(layer_node.outputs["Image"], comp_output)
scene.render.use_compositing = True
for layer in (first, second, excluded):
    layer_node.layer = layer.name
    render("layer_" + layer.name)
# The other passes (View Layer > Passes: Emission, Object Index) over an opaque World: Volume is
# the volume alone, Emit its colour, IndexOB the object's Pass Index where it is seen.
first.use_pass_emit = first.use_pass_object_index = True
obj.pass_index = 7
scene.render.film_transparent = False
result["world_background"] = [float(c) for c in engine.world_background(scene.world)]
layer_node.layer = first.name
for pass_name in ("Volume", "Emit", "IndexOB"):
    comp_tree.links.new(layer_node.outputs[pass_name], comp_output)
    render("pass_" + pass_name)
first.use_pass_emit = first.use_pass_object_index = False
comp_tree.nodes.remove(layer_node)
scene.render.use_compositing = False
for layer in (second, excluded):
    layer.use = False
# Holdout: the volume adds no colour and cuts its coverage out of the World; indirect only: not
# seen by the camera.
volume_layer = first.layer_collection.children["Volumes"]
volume_layer.holdout = True
render("holdout")
volume_layer.holdout = False
volume_layer.indirect_only = True
render("indirect_only")
volume_layer.indirect_only = False
scene.render.film_transparent = True

# Stereo (off-axis): each eye its own camera; written as two files.
scene.render.use_multiview = True
scene.render.views_format = "STEREO_3D"
cam.data.stereo.convergence_mode = "OFFAXIS"
cam.data.stereo.interocular_distance = 0.4
cam.data.stereo.convergence_distance = 8.0
settings = scene.render.image_settings
settings.views_format = "INDIVIDUAL"
drawn.clear()
scene.view_settings.view_transform = "Standard"
settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
scene.render.filepath = os.path.join(out, "stereo.exr")
assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
result["stereo_files"] = sorted(os.path.basename(p) for p in glob.glob(os.path.join(out, "stereo*")))
result["stereo_cameras"] = {d["view"]: d["camera"] for d in drawn}
scene.render.use_multiview = False
for suffix in ("L", "R"):
    path = os.path.join(out, f"stereo_{suffix}.exr")
    if os.path.exists(path):
        # Blender 4.x writes each eye's file with a multiView header attribute naming its one view,
        # and then loads it as an image of no pixels: read a copy with the attribute renamed.
        copy = os.path.join(out, f"eye{suffix}.exr")
        with open(path, "rb") as source, open(copy, "wb") as target:
            target.write(source.read().replace(b"multiView\0stringvector", b"bivarView\0stringvector"))
        np.save(os.path.join(out, f"stereo_{suffix}.npy"), read_exr(copy))
settings.views_format = "INDIVIDUAL"

# Esc at every stage. Fixed bands of 10 rows: 4 band checks per view, then one before the Depth
# pass is written and one before Combined. Each cancelled render reports an error and saves no file.
engine.TILE_SECONDS, engine.TILE_PIXELS = None, W * 10
first.use_pass_z = True


# RenderEngine.test_break is an RNA function, which a Python attribute cannot override: the
# engine's two kinds of checks are wrapped instead (the bands' in render_depsgraph, through the
# engine it is given; the writes' in _check_break), both asking one counter.
class EscAfter:
    """An engine stand-in for render_depsgraph whose test_break is true from the `call`-th check."""

    def __init__(self, call, interrupt=False):
        self.call, self.interrupt, self.n = call, interrupt, 0

    def pressed(self):
        self.n += 1
        if self.n >= self.call and self.interrupt:
            raise KeyboardInterrupt
        return self.n >= self.call


_render_depsgraph, _check_break = engine.render_depsgraph, engine.BivarRenderEngine._check_break


class Proxy:
    def __init__(self, real, esc):
        self.real, self.esc = real, esc

    def test_break(self):
        return self.esc.pressed()

    def __getattr__(self, name):
        return getattr(self.real, name)


def mock_esc(esc):
    def render_depsgraph(*args, engine=None, **kwargs):
        return _render_depsgraph(*args, engine=Proxy(engine, esc), **kwargs)

    def check_break(self):
        if esc.pressed():
            raise sub("blender.engine").RenderCancelled()
    engine.render_depsgraph = render_depsgraph
    engine.BivarRenderEngine._check_break = check_break


cases = {"before": (1, {}), "during_volume": (3, {}), "before_depth_write": (5, {}),
         "between_pass_writes": (6, {}), "interrupt": (3, {"interrupt": True}),
         "second_layer_right_eye": (6 * 3 + 2, {"layers": True, "stereo": True})}
result["cancel"] = {}
for name, (call, options) in cases.items():
    second.use = bool(options.get("layers"))
    scene.render.use_multiview = bool(options.get("stereo"))
    esc = EscAfter(call, interrupt=options.get("interrupt", False))
    mock_esc(esc)
    path = os.path.join(out, f"cancel_{name}.exr")
    scene.render.filepath = path
    try:
        outcome = repr(bpy.ops.render.render(write_still=True))
    except RuntimeError as error:
        outcome = str(error)
    engine.render_depsgraph, engine.BivarRenderEngine._check_break = _render_depsgraph, _check_break
    result["cancel"][name] = {"outcome": outcome, "calls": esc.n,
                              "files": sorted(os.path.basename(p) for p in glob.glob(path[:-4] + "*"))}
second.use = False
scene.render.use_multiview = False
first.use_pass_z = False
engine.TILE_SECONDS, engine.TILE_PIXELS = 1.0, 512 * 512
render("after_cancels")   # the engine renders as before after every kind of cancel

# World: a texture is not a colour (the viewport colour is used, with a warning); an RGB node is.
world = bpy.data.worlds.new("Sky world")
if hasattr(world, "use_nodes"):
    world.use_nodes = True
world_nodes, world_links = world.node_tree.nodes, world.node_tree.links
background = next(n for n in world_nodes if n.bl_idname == "ShaderNodeBackground")
noise = world_nodes.new("ShaderNodeTexNoise")
world_links.new(noise.outputs["Color"], background.inputs["Color"])
world.color = (0.1, 0.2, 0.3)
scene.world, scene.render.film_transparent = world, False
render("world_texture")
result["warnings_texture"] = engine.render_warnings(scene, cam)
rgb = world_nodes.new("ShaderNodeRGB")
rgb.outputs[0].default_value = (0.5, 0.25, 0.125, 1.0)
world_links.new(rgb.outputs[0], background.inputs["Color"])
background.inputs["Strength"].default_value = 2.0
render("world_rgb")
result["warnings_rgb"] = engine.render_warnings(scene, cam)
scene.render.film_transparent = True
# Motion blur and depth of field: not drawn, and every render says so.
scene.render.use_motion_blur, cam.data.dof.use_dof = True, True
result["warnings_blur_dof"] = engine.render_warnings(scene, cam)
print("render with blur and DOF:")
render("blur_dof")
scene.render.use_motion_blur, cam.data.dof.use_dof = False, False

# See-through surfaces: a pane between the camera and the whole volume. With a glass material
# (Principled transmission), or alpha 0.5 and Eevee's Blended method, it does not delete the
# volume (and the render names it); with an opaque material it hides it all.
forward = (cam.matrix_world.to_3x3() @ mathutils.Vector((0.0, 0.0, -1.0))).normalized()
bpy.ops.mesh.primitive_plane_add(size=50.0, location=cam.location + 2.0 * forward, rotation=cam.rotation_euler)
pane = bpy.context.active_object
pane.name = "Pane"
bpy.context.view_layer.objects.active = obj
panes = {}
for label in ("glass", "alpha", "opaque"):
    material = bpy.data.materials.new(f"{label} material")
    if hasattr(material, "use_nodes") and bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    principled = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    if label == "glass":
        principled.inputs["Transmission Weight"].default_value = 1.0
    elif label == "alpha":
        principled.inputs["Alpha"].default_value = 0.5
        material.surface_render_method = "BLENDED"
    pane.data.materials.clear()
    pane.data.materials.append(material)
    bpy.context.view_layer.update()
    panes[label] = engine.see_through_warnings(bpy.context.evaluated_depsgraph_get())
    print(f"render with the {label} pane:")
    render(f"pane_{label}")
result["panes"] = panes
bpy.data.objects.remove(pane)
bpy.context.view_layer.update()

# The composite as one toggle, with a lens shift, switching engines back and forth: each render
# counts the volumes the bivar engine draws (for the scene itself or for the composite's companion).
drawn_volumes = []
_record = volumes.record


def counting_record(obj, **entry):
    if entry.get("where") == "render":
        drawn_volumes.append(obj.name)
    return _record(obj, **entry)


volumes.record = counting_record
compositing = sub("blender.compositing")
cam.data.shift_x, cam.data.shift_y = 0.13, -0.07
steps = []


def step(name, engine_id, action=None):
    scene.render.engine = engine_id
    if action is not None:
        steps_result = list(action())
    else:
        steps_result = None
    bpy.context.view_layer.update()
    drawn_volumes.clear()
    render(name)
    steps.append({"name": name, "engine": engine_id, "action": steps_result, "volumes": len(drawn_volumes),
                  "composite_on": compositing.is_set_up(scene),
                  "scenes": sorted(s.name for s in bpy.data.scenes)})


step("switch_bivar", engine.ENGINE_ID)
step("switch_workbench", "BLENDER_WORKBENCH")
step("switch_composite", "BLENDER_WORKBENCH", bpy.ops.bivar.composite_setup)
step("switch_bivar_composited", engine.ENGINE_ID)
step("switch_back", "BLENDER_WORKBENCH")
step("switch_removed", "BLENDER_WORKBENCH", bpy.ops.bivar.composite_remove)
step("switch_bivar_removed", engine.ENGINE_ID)
result["switch"] = steps
volumes.record = _record
report(result, os.path.join(out, "session_settings.json"))
