"""Render session 1: install the zip, import the LOX sample, render through the engine, save.

Every engine image is compared (by the test) with `render_cpu` for the same
camera (`View.to_camera`) and the object's world mesh. argv: zip,
samples folder (a copy the test deletes afterwards), out folder.
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, read_exr, render_exr, report, sub  # noqa: E402
from lox_scene import lox_scene  # noqa: E402

import gpu  # noqa: E402
import mathutils  # noqa: E402

zip_path, samples, out = sys.argv[-3:]
W, H = 48, 40
result = {"install_s": install(zip_path)}
engine = sub("blender.engine")
volumes = sub("blender.volumes")
storage = sub("blender.storage")
render_mod = sub("core.render")
convert = sub("blender.nodes.convert")
viewport = sub("blender.viewport")
gpu_pass = sub("blender.gpu_pass")

scene, obj, cam = lox_scene(samples, W, H, scale=(1.3, 0.9, 1.1), target_local=(0.0, 0.0, 0.5))


def render(name):
    clock = time.perf_counter()
    image = render_exr(scene, os.path.join(out, name + ".exr"))
    seconds = time.perf_counter() - clock
    np.save(os.path.join(out, name + ".npy"), image)
    return seconds


def save_reference(name, frame=None):
    """World mesh, transfer function (as evaluated now) and camera for the test's CPU reference."""
    dg = bpy.context.evaluated_depsgraph_get()
    view = engine.camera_view(cam.evaluated_get(dg), dg, W, H)
    camera = view.to_camera()
    tf = convert.tree_to_dict(obj.bivar.tree)
    return {"camera": camera.to_dict(), "tf": tf, "mode": obj.bivar.mode, "segments": obj.bivar.segments}


np.savez(os.path.join(out, "world_mesh.npz"), **{k: getattr(volumes.world_mesh(storage.load_object(obj),
                                                                             obj.matrix_world), k)
                                                 for k in ("points", "tets", "scalar", "gmag", "gradient",
                                                           "degenerate")})
cases = {}
tree = obj.bivar.tree
out_node = convert.output_node(tree)
for name, mode, silhouette in (("analytic", "analytic", 0.0), ("approx", "approx", 0.0), ("1d", "1d", 0.0),
                               ("silhouette", "analytic", 2.0)):
    obj.bivar.mode = mode
    obj.bivar.segments = 6
    out_node.silhouette_power = silhouette
    seconds = render(name)
    cases[name] = dict(save_reference(name), seconds=seconds)
out_node.silhouette_power = 0.0
obj.bivar.mode = "analytic"

# Tiles: the same image from 6 bands; progress after each; Esc between tiles stops the render.
# (Timed bands are checked in test_blender_scene: their sizes depend on the machine.)
engine.TILE_SECONDS, engine.TILE_PIXELS = None, W * 7   # fixed bands of 7 rows
render("tiled")


class FakeEngine:
    """What render_depsgraph asks of a RenderEngine; Esc pressed after the second tile."""

    def __init__(self):
        self.progress, self.breaks = [], 0

    def test_break(self):
        self.breaks += 1
        return self.breaks > 2

    def update_stats(self, *_):
        pass

    def update_progress(self, value):
        self.progress.append(value)


fake = FakeEngine()
try:
    engine.render_depsgraph(bpy.context.evaluated_depsgraph_get(), W, H, engine=fake)
    result["cancel"] = "not cancelled"
except engine.RenderCancelled:
    result["cancel"] = "cancelled"
result["cancel_progress"] = fake.progress
fake = FakeEngine()
fake.test_break = lambda: False
engine.render_depsgraph(bpy.context.evaluated_depsgraph_get(), W, H, engine=fake)
result["tile_progress"] = fake.progress
engine.TILE_SECONDS, engine.TILE_PIXELS = 1.0, 512 * 512

# Animated widget opacity, rendered as an animation (frames 1-2): each frame its own value.
gauss = next(n for n in tree.nodes if n.bl_idname == "BivarGaussianNode")
gauss.opacity = 0.5
gauss.keyframe_insert("opacity", frame=1)
gauss.opacity = 4.0
gauss.keyframe_insert("opacity", frame=2)
scene.frame_start, scene.frame_end = 1, 2
scene.render.filepath = os.path.join(out, "anim_####")
assert bpy.ops.render.render(animation=True) == {"FINISHED"}
for frame in (1, 2):
    scene.frame_set(frame)
    image = read_exr(os.path.join(out, f"anim_{frame:04d}.exr"))
    np.save(os.path.join(out, f"anim{frame}.npy"), image)
    cases[f"anim{frame}"] = dict(save_reference(f"anim{frame}"), seconds=0.0)
tree.animation_data_clear()
gauss.opacity = 1.5
scene.frame_set(1)

# Film not transparent: over the World colour, alpha 1.
world = scene.world or bpy.data.worlds.new("World")
scene.world = world
world.color = (0.25, 0.5, 0.75)
scene.render.film_transparent = False
render("opaque")
scene.render.film_transparent = True
result["world_color"] = [float(c) for c in engine.world_background(world)]   # its shader's colour

# The viewport's drawing function on an offscreen with the camera's matrices.
dg = bpy.context.evaluated_depsgraph_get()
V = cam.matrix_world.normalized().inverted()
P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=W, y=H)
vp = {}
offscreen = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
for name, depth, clear_depth in (("no_depth", False, 1.0), ("depth_far", True, 1.0), ("depth_near", True, 0.0)):
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=clear_depth)
        gpu.state.depth_test_set("NONE")
        stats = viewport.draw_view(dg, V, P, W, H, depth=depth)
        np.save(os.path.join(out, f"viewport_{name}.npy"), gpu_pass.read_pixels(fb, W, H))
    vp[name] = stats[obj.name_full]

# A surface across the volume: the depth buffer cleared to the window depth of
# the view-space plane at the mesh's centre. Rays must end on it exactly.
forward = -np.array(cam.matrix_world.normalized().to_3x3().col[2])
centre = np.array(obj.matrix_world @ mathutils.Vector(storage.load_object(obj).points.mean(axis=0)))
plane = float((centre - np.array(cam.matrix_world.translation)) @ forward)
Pn = np.array(P)
window_depth = 0.5 * ((-Pn[2, 2] * plane + Pn[2, 3]) / plane + 1.0)
with offscreen.bind():
    fb = gpu.state.active_framebuffer_get()
    fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=window_depth)
    viewport.draw_view(dg, V, P, W, H, depth=True)
    np.save(os.path.join(out, "viewport_depth_plane.npy"), gpu_pass.read_pixels(fb, W, H))
result["depth_plane"] = {"view_depth": plane, "forward": forward.tolist()}


def draw_again():
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        return viewport.draw_view(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=False)[obj.name_full]


# What an edit re-sorts and re-uploads is the PT pass's policy (the ray path neither sorts nor packs
# cells): checked with Method Projected Tetrahedra, after one PT draw of this view.
obj.bivar.method = "pt"
draw_again()
vp["same_view"] = draw_again()
gauss.color = (0.9, 0.1, 0.1)
vp["colour_edit"] = draw_again()
gauss.sigma = (gauss.sigma[0] * 0.5, gauss.sigma[1])
vp["range_edit"] = draw_again()
V = mathutils.Matrix.Rotation(0.1, 4, "Y") @ V
vp["view_change"] = draw_again()
obj.bivar.method = "auto"

# The handler's drawing (ProgressiveView): a preview, tiles until complete, then the cached image.
progressive = viewport.ProgressiveView(budget=0.0)   # one tile per redraw
progressive.PREVIEW_PIXELS, progressive.TILE_PIXELS = 12 * 10, W * 8
progressive.PREVIEW_MS = progressive.TILE_SHARE = None   # those sizes, not the ones the rays' rate gives
states = []


def redraw_progressive():
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        states.append(progressive.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True))
        return gpu_pass.read_pixels(fb, W, H)


preview = redraw_progressive()
preparing = 0   # the tables are up (drawn above): on the ray path, one redraw compiles the frame's programs
while states[-1]["state"] == "preparing" and preparing < 5:
    states.pop()
    preparing += 1
    preview = redraw_progressive()
result["progressive_preparing"] = preparing
np.save(os.path.join(out, "progressive_preview.npy"), preview)
# The preview stays small on the GPU, the composite shader draws each of its pixels factor x factor; then
# each tile is a texture of its own over the preview's rows. `image` assembles the same on the CPU.
result["progressive_preview_factor"] = progressive.pieces[0][1]
np.save(os.path.join(out, "progressive_preview_upsampled.npy"), progressive.image)
halfway = []   # (shown pixels, the image as assembled) while the tiles replace the preview
while states[-1]["state"] != "complete" and len(states) < 50:
    final = redraw_progressive()
    if states[-1]["state"] == "refining":
        halfway.append(float(np.abs(final - progressive.image).max()))
result["progressive_halfway_off"] = halfway
np.save(os.path.join(out, "progressive_final.npy"), final)
np.save(os.path.join(out, "progressive_image.npy"), progressive.image)
np.save(os.path.join(out, "progressive_cached.npy"), redraw_progressive())
# With the handler's scene key an unchanged view skips even the depth read; a moved object does not.
handlers = sub("blender.handlers")


def redraw_keyed():
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        return progressive.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True,
                                  scene_key=handlers.scene_generation), gpu_pass.read_pixels(fb, W, H)


keyed = [redraw_keyed(), redraw_keyed()]
np.save(os.path.join(out, "progressive_keyed.npy"), keyed[1][1])
generation = handlers.scene_generation
obj.location.x += 0.01
bpy.context.view_layer.update()
keyed.append(redraw_keyed())
obj.location.x -= 0.01
bpy.context.view_layer.update()
result["progressive_keyed"] = [k[0] for k in keyed] + [{"generation_bumped": handlers.scene_generation > generation}]
# Refining with the scene key and nothing changed: the tiles come without reading the depth again.
refining = viewport.ProgressiveView(budget=0.0)
refining.PREVIEW_PIXELS, refining.TILE_PIXELS = 12 * 10, W * 8
refining.PREVIEW_MS = refining.TILE_SHARE = None
refined = []
while not refined or refined[-1][0]["state"] != "complete" and len(refined) < 50:
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        state = refining.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True,
                                scene_key=handlers.scene_generation)
        shown = gpu_pass.read_pixels(fb, W, H)
    refined.append((state, float(np.abs(shown - refining.image).max())))
result["progressive_keyed_refining"] = [(s["state"], s["split_ms"]["depth"], off) for s, off in refined]
np.save(os.path.join(out, "progressive_keyed_final.npy"), shown)
# A second image refined by the same view: its tiles go into the texture the first one's filled, cleared first.
kept_color = tuple(gauss.color)
gauss.color = (0.2, 0.9, 0.1)
second = []
while not second or second[-1][0] != "complete" and len(second) < 50:
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        state = refining.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True)["state"]
        second.append((state, float(np.abs(gpu_pass.read_pixels(fb, W, H) - refining.image).max())))
result["progressive_second_image"] = second
gauss.color = kept_color
gauss.color = (0.2, 0.9, 0.1)
redraw_progressive()
with offscreen.bind():
    fb = gpu.state.active_framebuffer_get()
    fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
    gauss.color = (0.9, 0.1, 0.1)
    viewport.draw_view(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True)
    np.save(os.path.join(out, "progressive_exact.npy"), gpu_pass.read_pixels(fb, W, H))
result["progressive"] = states

# Sizes from the ray path's times (the defaults): a preview, then tiles of the rows the preview's cost map and
# the measured rate give, top first, each row drawn once; the image the fixed tiles gave.
obj.bivar.method = "rays"
adaptive = viewport.ProgressiveView(budget=0.0)
adaptive.PREVIEW_PIXELS, adaptive.TILE_PIXELS = 12 * 10, W * 8
adaptive_states, tile_rows = [], []
while not adaptive_states or adaptive_states[-1]["state"] != "complete" and len(adaptive_states) < 60:
    left = adaptive.rows_left
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        adaptive_states.append(adaptive.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=True))
        adaptive_final = gpu_pass.read_pixels(fb, W, H)
    if adaptive_states[-1]["state"] not in ("preparing", "preview"):
        tile_rows.append(left - adaptive.rows_left)
np.save(os.path.join(out, "progressive_adaptive.npy"), adaptive_final)
preview_rows = adaptive._rows.copy()   # the preview's (visits + the rays' weight, segments) per full-size row
# A pass's row counts beside its total (the same walk's report).
with offscreen.bind():
    row_view = viewport._scene_view(V, P, W, H, False)
    row_volume = viewport._volumes(bpy.context.evaluated_depsgraph_get(), row_view)[0]
    row_stats = sub("plan").FrameStats()
    row_volume.drawer().render(handlers.transfer_function(obj.bivar.tree), row_view, method="rays",
                               stats=row_stats, row_report=True)
row_report = {"rows": row_stats.row_steps.tolist(), "visited": row_stats.cells_visited,
              "non_power_of_two": [sub("blender.gpu_rays").non_power_of_two(n) for n in (1, 2, 3, 4, 8, 1280, 1024)]}
# The sizing on a known cost map: the top half's rows cost their rays only, the bottom half's 10 segments a
# ray more; one ms per visit, 2 per segment, nothing fixed (the fit's rates are checked apart below).
Costs = viewport._TileCosts
adaptive._rows = np.where(np.arange(H)[:, None] < H // 2, [[Costs.RAY_WEIGHT * W, 0.0]],
                          [[Costs.RAY_WEIGHT * W, 10.0 * W]])
adaptive._costs = Costs()
adaptive._costs._rates = (0.0, 1.0, 2.0)
adaptive._costs.samples = [((1.0, 1.0), 1.0)] * 2            # a second pass seen: no first-tile bound
dense_row_ms = 1.0 * Costs.RAY_WEIGHT * W + 2.0 * 10.0 * W
adaptive.budget = 1e-3 * 6.5 * dense_row_ms / adaptive.TILE_SHARE   # six and a half dense rows' time
adaptive.rows_left = H
over_empty = adaptive._next_tile_rows(W, H)
adaptive.rows_left = H // 2
over_dense = adaptive._next_tile_rows(W, H)
adaptive._tile_rows = 6
dense_seconds = adaptive._next_tile_seconds(H, 99.0)   # what the continuation test expects of those six rows
adaptive._costs.samples = adaptive._costs.samples[:1]   # the preview alone: the first tile
adaptive.rows_left = H
first_tile = adaptive._next_tile_rows(W, H)
# The fit: passes of known rates (0.5 ms a visit, 3 a segment, 4 ms fixed) give them back.
fit = Costs()
for visits, segments in ((1000.0, 10.0), (200.0, 300.0), (800.0, 600.0)):
    fit.add((visits, segments), 4.0 + 0.5 * visits + 3.0 * segments)
alone = Costs()
alone.add((100.0, 50.0), 30.0)                           # one pass: a segment costs SEGMENT_WEIGHT visits
result["progressive_adaptive"] = {"states": [s["state"] for s in adaptive_states], "tile_rows": tile_rows,
                                  "rays": adaptive._rays, "over_empty": over_empty, "over_dense": over_dense,
                                  "dense_seconds": dense_seconds, "dense_row_ms": dense_row_ms,
                                  "first_tile": first_tile, "fit_rates": list(fit.rates()),
                                  "alone_rates": list(alone.rates()), "segment_weight": Costs.SEGMENT_WEIGHT,
                                  "preview_rows": preview_rows.tolist(), "row_report": row_report, "width": W}
obj.bivar.method = "auto"
offscreen.free()
result["viewport"] = vp
result["viewport_registered"] = viewport.is_registered()
gauss.color, gauss.sigma = (0.2, 0.55, 1.0), (0.12, 4.0)

# Final state, saved: the reload session renders it again without the source file.
render("before_save")
result["cases"] = cases
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "render.blend"))
result["stats_panel"] = volumes.STATS.get(obj.name_full)
report(result, os.path.join(out, "session_render.json"))
