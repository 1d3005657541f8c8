"""Render session: the volume inside a scene (surfaces, clip range, render region, World, composite).

The LOX sample (object moved and rotated) with two opaque cubes: one between
the camera and the volume, one inside the volume. Saves, as .npy (row 0 at
the top), the engine's images and everything the test needs for exact CPU
references: the world mesh, the camera, the cubes' triangles, the clip range.
argv: zip, samples folder, out folder.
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
engine = sub("blender.engine")
storage = sub("blender.storage")
volumes = sub("blender.volumes")
convert = sub("blender.nodes.convert")

scene, obj, cam = lox_scene(samples, W, H)
result["proxy_modifiers"] = [m.name for m in obj.modifiers]
M = obj.matrix_world.copy()
centre = M @ mathutils.Vector(storage.load_object(obj).points.mean(axis=0))
eye = cam.location.copy()

# Two opaque cubes: one between the camera and the volume, one inside it (both rotated).
to_eye = (eye - centre).normalized()
side = to_eye.cross(mathutils.Vector((0.0, 0.0, 1.0))).normalized()
bpy.ops.mesh.primitive_cube_add(size=1.0, location=centre + 3.0 * to_eye + 1.0 * side, rotation=(0.4, 0.2, 0.1))
front = bpy.context.active_object
bpy.ops.mesh.primitive_cube_add(size=1.8, location=centre - 1.0 * side, rotation=(0.1, 0.5, 0.3))
inside = bpy.context.active_object
bpy.context.view_layer.objects.active = obj
bpy.context.view_layer.update()


def render(name):
    image = render_exr(scene, os.path.join(out, name + ".exr"))
    np.save(os.path.join(out, name + ".npy"), image)
    return image


def triangles(cube):
    mesh = cube.data
    mesh.calc_loop_triangles()
    tris = np.array([list(t.vertices) for t in mesh.loop_triangles])
    points = np.array([list(cube.matrix_world @ v.co) for v in mesh.vertices])
    return points[tris].tolist()


dg = bpy.context.evaluated_depsgraph_get()
view = engine.camera_view(cam.evaluated_get(dg), dg, W, H)
result["camera"] = view.to_camera().to_dict()
result["forward"] = list(view.forward)
result["tf"] = convert.tree_to_dict(obj.bivar.tree)
np.savez(os.path.join(out, "world_mesh.npz"),
         **{k: getattr(volumes.world_mesh(storage.load_object(obj), obj.matrix_world), k)
            for k in ("points", "tets", "scalar", "gmag", "gradient", "degenerate")})
result["cubes"] = {"front": triangles(front), "inside": triangles(inside)}

render("surfaces")
# Timed bands (the default tiling): a first band of 5 rows, then bands that would take
# TILE_SECONDS = 1 us: one row each. The same pixels; progress after every band. Then
# the next render's first band comes from the last band's rate.
class Recorder:
    progress = []

    def test_break(self):
        return False

    def update_stats(self, *_):
        pass

    def update_progress(self, value):
        self.progress.append(value)


saved = engine.TILE_SECONDS, engine.FIRST_TILE_PIXELS
engine.TILE_SECONDS, engine.FIRST_TILE_PIXELS = 1e-6, 5 * W
engine._RATES.clear()   # no earlier band timed: the first band is FIRST_TILE_PIXELS
recorder = Recorder()
np.save(os.path.join(out, "banded.npy"), engine.render_depsgraph(bpy.context.evaluated_depsgraph_get(), W, H,
                                                                 engine=recorder))
result["banded_progress"] = recorder.progress
engine.TILE_SECONDS = 1.0
engine._RATES[obj.name_full] = 30 * W   # px/s: 30 rows a band; the 10 left (< half a band) join it
recorder = Recorder()
recorder.progress = []
engine.render_depsgraph(bpy.context.evaluated_depsgraph_get(), W, H, engine=recorder)
result["rate_progress"] = recorder.progress
engine.TILE_SECONDS, engine.FIRST_TILE_PIXELS = saved

# The same through an orthographic camera (parallel rays from the camera's plane).
cam.data.type, cam.data.ortho_scale = "ORTHO", 7.0
dg = bpy.context.evaluated_depsgraph_get()
result["camera_ortho"] = engine.camera_view(cam.evaluated_get(dg), dg, W, H).to_camera().to_dict()
render("surfaces_ortho")
cam.data.type = "PERSP"
for cube in (front, inside):
    cube.hide_render = True
render("free")                      # no surfaces: the volume alone

# The camera's clip range cuts a slab out of the volume.
depth = float((centre - eye) @ mathutils.Vector(view.forward))
cam.data.clip_start, cam.data.clip_end = depth - 0.4, depth + 0.5
result["clip"] = [cam.data.clip_start, cam.data.clip_end]
render("clipped")
cam.data.clip_start, cam.data.clip_end = 0.1, 100.0
for cube in (front, inside):
    cube.hide_render = False

# Render Region, without and with Crop; the resolution percentage.
render_settings = scene.render
render_settings.border_min_x, render_settings.border_max_x = 0.2, 0.7
render_settings.border_min_y, render_settings.border_max_y = 0.3, 0.95
render_settings.use_border, render_settings.use_crop_to_border = True, False
render("border")
render_settings.use_crop_to_border = True
render("crop")
result["region"] = list(engine.region_rect(render_settings, W, H))
render_settings.use_border = render_settings.use_crop_to_border = False
render_settings.resolution_x, render_settings.resolution_y, render_settings.resolution_percentage = 2 * W, 2 * H, 50
render("percent")
render_settings.resolution_x, render_settings.resolution_y, render_settings.resolution_percentage = W, H, 100

# The Depth pass (View Layer > Passes > Z), read through the compositor (Depth into the output).
compositing = sub("blender.compositing")
scene.view_layers[0].use_pass_z = True
tree, output = compositing._tree(scene)
layer = tree.nodes.new("CompositorNodeRLayers")
layer.scene = scene
tree.links.new(layer.outputs["Depth"], output)
scene.render.use_compositing = True
np.save(os.path.join(out, "depth_pass.npy"), render("depth_pass")[..., 0])
tree.nodes.remove(layer)
scene.render.use_compositing = False
scene.view_layers[0].use_pass_z = False

# Film not transparent: over the World's Background shader colour x strength.
world = scene.world or bpy.data.worlds.new("World")
scene.world = world
if hasattr(world, "use_nodes"):
    world.use_nodes = True
background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
background.inputs["Color"].default_value = (0.25, 0.5, 0.75, 1.0)
background.inputs["Strength"].default_value = 0.8
world.color = (1.0, 0.0, 0.0)        # the viewport colour, not what renders
scene.render.film_transparent = False
render("world")
result["world_background"] = [0.25 * 0.8, 0.5 * 0.8, 0.75 * 0.8]

# Workbench: the proxy renders as nothing (the same pixels as with the volume hidden).
scene.render.engine = "BLENDER_WORKBENCH"
surface_only = render("workbench")
obj.hide_render = True
render("workbench_no_volume")
obj.hide_render = False

# The composite: the operator, then one F12 gives the volume over the Workbench surfaces.
result["composite_op"] = list(bpy.ops.bivar.composite_setup())
render("composite")
# With a cropped Render Region the compositor renders the companion for the region too.
render_settings.use_border = render_settings.use_crop_to_border = True
bpy.context.view_layer.update()
render("composite_crop")
render_settings.use_border = render_settings.use_crop_to_border = False
bpy.context.view_layer.update()
# The companion follows the scene without a new set-up: another camera, an object added.
cam2 = bpy.data.objects.new("cam2", cam.data)
scene.collection.objects.link(cam2)
cam2.matrix_world = cam.matrix_world
scene.camera = cam2
extra = bpy.data.objects.new("extra", bpy.data.meshes.new("extra"))
scene.collection.objects.link(extra)
bpy.context.view_layer.update()
companion = bpy.data.scenes[scene.name + " (bivar volumes)"]
result["companion_follows"] = [engine.settings_scene(companion).camera.name, companion.background_set.name]
scene.camera = cam
bpy.context.view_layer.update()
result["scenes"] = [s.name for s in bpy.data.scenes]
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "composite.blend"))
report(result, os.path.join(out, "session_render_scene.json"))
