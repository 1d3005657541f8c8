"""Time series in Blender, session 3: steps loaded on a worker thread while the scene goes on, renders waiting.

argv: a copy of session 1's folder (series.blend with its camera, engine and transfer function, and the
step files), out. Background loading is switched on as in Blender's interface (background mode has it off).
Each step's read is slowed to `SLOW` seconds, so that a frame change that waited for it would show.
"""
import gc
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, enable, read_exr, render_exr, report, sub  # noqa: E402

import gpu  # noqa: E402

SLOW = 0.5
folder, out = sys.argv[-2:]
result = {"enable_s": enable()}
bpy.ops.wm.open_mainfile(filepath=os.path.join(folder, "series.blend"))
storage, series_module, volumes = sub("blender.storage"), sub("blender.series"), sub("blender.volumes")
viewport, gpu_pass = sub("blender.viewport"), sub("blender.gpu_pass")
obj = next(o for o in bpy.data.objects if o.type == "MESH" and o.data.bivar_series.is_series)
settings = obj.data.bivar_series
scene = bpy.context.scene
series_module.background_loading = True
series = series_module.series_of(obj.data)
read_step = series._load
series._load = lambda k: (time.sleep(SLOW), read_step(k))[1]


def field(points, t):
    return (1.0 + t) * points[:, 0] + points[:, 1] - 0.5 * points[:, 2]


def stored_step():
    """The step whose field the stored scalar is (by least error)."""
    mesh = storage.load_object(obj)
    return int(np.argmin([np.abs(mesh.scalar - field(mesh.points, t)).max() for t in (0.0, 0.5, 1.25)]))


def frame_set(frame):
    clock = time.perf_counter()
    scene.frame_set(frame)
    return time.perf_counter() - clock


scene.frame_set(1)
series_module.wait_loads()
series_module.poll_loads(scene)
result["start"] = [settings.step, stored_step()]
render_exr(scene, os.path.join(out, "background_start.exr"))   # the GPU context, for the pass below
# Frame 2 wants step 1, not in memory: the frame change returns at once, the mesh keeps step 0 meanwhile.
result["change_s"] = frame_set(2)
result["while_loading"] = [settings.step, stored_step(), series_module.loading_text()]
result["waited"] = series_module.wait_loads()
result["polled"] = series_module.poll_loads(scene)
result["after_poll"] = [settings.step, stored_step(), series_module.loading_text()]
mesh = storage.load_object(obj)
result["pass_took_the_cells"] = volumes.get_pass(obj, mesh).planner.cells is series.prepared(1)[1]
# The viewport's drawing (the draw handler's ProgressiveView, on an offscreen): a new step is drawn anew.
W, H = 32, 24
dg = bpy.context.evaluated_depsgraph_get()
V = scene.camera.matrix_world.normalized().inverted()
P = scene.camera.evaluated_get(dg).calc_matrix_camera(dg, x=W, y=H)
offscreen = gpu.types.GPUOffScreen(W, H, format="RGBA32F")


def viewport_image(view):
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        state = view.redraw(bpy.context.evaluated_depsgraph_get(), V, P, W, H, depth=False)["state"]
        return state, gpu_pass.read_pixels(fb, W, H)


shown_view = viewport.ProgressiveView(budget=10.0)
shown_view.PREVIEW_PIXELS, shown_view.PREVIEW_MS = W * H, None   # no preview: the full image at once
state, step1 = viewport_image(shown_view)
for _ in range(5):   # the first step's uploads and programs, a redraw each on the ray path
    if state != "preparing":
        break
    state, step1 = viewport_image(shown_view)
result["step_1_state"] = state
# Step 2 was loaded ahead after step 1 was shown: frame 3 shows it at once.
series.wait()
result["ahead_prepared"] = series.is_prepared(2)
result["ahead_change_s"] = frame_set(3)
result["ahead_shown"] = [settings.step, stored_step()]
preparing = 0   # redraws that upload the new step's ray tables before it shows
state, step2 = viewport_image(shown_view)
while state == "preparing" and preparing < 5:
    preparing += 1
    state, step2 = viewport_image(shown_view)
fresh = viewport.ProgressiveView(budget=10.0)
fresh.PREVIEW_PIXELS, fresh.PREVIEW_MS = W * H, None
result["viewport"] = {"state": state, "preparing": preparing, "method": volumes.STATS.get(obj.name_full, {}).get("method"), "differs_from_step_1": float(np.abs(step2 - step1).max()),
                      "off_a_fresh_view": float(np.abs(step2 - viewport_image(fresh)[1]).max())}
# Their GPU objects freed here, with the context current: Blender 4.5 aborts when the garbage collector frees
# them during the animation render below ("Couldn't find current GLX or EGL context").
shown_view.free_textures()
fresh.free_textures()
offscreen.free()
del shown_view, fresh   # the offscreen is freed: its object may outlive the context
gc.collect()
# A load that ends after the frame has moved on shows nothing stale: step 0 starts loading for frame 1,
# the frame goes back to 3 (step 2, shown) before the load ends.
frame_set(1)
frame_set(3)
series_module.wait_loads()
series_module.poll_loads(scene)
result["moved_on"] = [settings.step, stored_step()]
# F12 while the frame's step is loading: the render waits for it (render_pre) and draws step 0.
series._prepared.clear()
series._cache.clear()
frame_set(1)
result["before_render"] = [settings.step, series_module.loading_text()]
np.save(os.path.join(out, "background_1.npy"), render_exr(scene, os.path.join(out, "background_1.exr")))
result["after_render"] = [settings.step, stored_step()]
# An animation render (F12 with Animation, blender -b -a) waits on every frame.
series._prepared.clear()
series._cache.clear()
scene.frame_set(3)
series_module.wait_loads()
series_module.poll_loads(scene)
scene.render.filepath = os.path.join(out, "background_anim_#")
assert bpy.ops.render.render(animation=True) == {"FINISHED"}
for frame in (1, 2, 3):
    np.save(os.path.join(out, f"background_anim_{frame}.npy"),
            read_exr(os.path.join(out, f"background_anim_{frame}.exr")))
# A step that fails in the background is said once, and the last step stays.
series_module.wait_loads()
series_module.poll_loads(scene)
scene.frame_set(3)
series._prepared.clear()
series._cache.clear()
series._load = lambda k: (_ for _ in ()).throw(OSError(f"step {k}: disk gone"))
frame_set(2)
series_module.wait_loads()
series_module.poll_loads(scene)
result["failed"] = [settings.step, stored_step(), volumes.STATS.get(obj.name_full, {}).get("error", "")]
report(result, os.path.join(out, "session_series_background.json"))
