"""Timing this GPU for Method Auto: the Blender backend's cost model.

`bivar.plan.calibrate` times its scenes with `GPUPass` (the frames the
viewport and the engine draw), fits the model and keeps it under this
Blender and GPU (`gpu_pass.fitted_on`), so that every later Blender process on
this machine predicts its frames and auto takes the faster path from the
start. It takes 9 s on llvmpipe, 18 s with Mesa's shader cache cold (most
of it compiling each mode's programs), so it runs only when asked: the Volume panel's Time This GPU, or
``bpy.ops.bivar.calibrate()`` in a script (in background mode too: it makes
the GPU context there first, with a 4x4 render).
"""
from __future__ import annotations

import time

import bpy

from ..core.errors import BivarError
from ..plan import calibrate
from . import gpu_pass
from .gpu_rays import compute_available


def fit_and_keep(progress=None):
    """Time the calibration's scenes now, keep the model for later processes and use it in this one;
    (model, seconds). ``progress(done, total)`` after each timed frame."""
    if not gpu_pass.can_draw():
        _make_gpu_context()
    if not gpu_pass.can_draw():
        raise BivarError("bivar cannot time this GPU: Blender's gpu module has no GPU context here")
    clock = time.perf_counter()
    model = calibrate.calibrate(gpu_pass.GPUPass, rays_available=compute_available(), progress=progress)
    calibrate.keep_model(gpu_pass.fitted_on(), model)
    gpu_pass.use_cost_model(model)
    return model, time.perf_counter() - clock


def _make_gpu_context():
    """Background mode has no GPU context before a render through an engine with bl_use_gpu_context
    (../shared/blender-notes.md): render an empty 4x4 scene with bivar's engine once."""
    scene = bpy.data.scenes.new("bivar GPU context")
    camera = bpy.data.objects.new("bivar GPU context", bpy.data.cameras.new("bivar GPU context"))
    try:
        scene.collection.objects.link(camera)
        scene.camera = camera
        scene.render.engine = "BIVAR"
        scene.render.resolution_x = scene.render.resolution_y = 4
        bpy.ops.render.render(scene=scene.name)
    except RuntimeError as error:
        raise BivarError(f"bivar cannot time this GPU: the render that makes Blender's GPU context failed "
                         f"({error})") from None
    finally:
        data = camera.data
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(data)
        bpy.data.scenes.remove(scene)


def kept_path():
    """Where the model for this Blender and GPU is (or would be) kept; None before a GPU context exists."""
    try:
        return calibrate.model_path(gpu_pass.fitted_on())
    except Exception:   # gpu.platform before the GPU context (background mode)
        return None


class BIVAR_OT_calibrate(bpy.types.Operator):
    """Time this GPU on a few small scenes, both paths, every mode (9-18 s on a software rasterizer), so
    that Method Auto predicts each frame and takes the faster path; kept for later Blender sessions"""

    bl_idname = "bivar.calibrate"
    bl_label = "Time This GPU"

    def execute(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            _, seconds = fit_and_keep(progress=lambda done, total: wm.progress_update(done / total))
        except BivarError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, f"bivar: timed this GPU in {seconds:.1f} s; Method Auto predicts frames "
                              f"with this model from now on (kept in {kept_path()})")
        return {"FINISHED"}


classes = (BIVAR_OT_calibrate,)
