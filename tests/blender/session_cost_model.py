"""Cost model session: Method Auto's predictions in Blender (`bivar.blender.calibration`, `GPUPass.choose`).

argv: zip, cases.json (from test_blender_cost_model.py), samples folder (the LOX sample), out folder,
part. BIVAR_CACHE_DIR is the session's own (harness.py): no model is kept when it starts.

part "choice": auto with no kept model (the rule, and how to fit one); with kept models that put
either path far ahead (hand-made coefficients: no timing); with one that predicts 1000 s a frame
(the reason says so); an F12 render of the LOX sample with method auto (its record holds the
bands' predictions).

part "timing" (alone on the machine): `bpy.ops.bivar.calibrate()` first, before anything made the
GPU context; then the cases' scenes, each mode on both paths: two frames at the scene's camera (the
programs, then a frame to learn from), the prediction of a frame at a turned camera with a 1.4x
larger image, and that frame's time (the faster of two); and the Blunt Fin sample's first frames,
predicted from the calibration alone.
"""
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from common import bpy, install, report, sub  # noqa: E402

zip_path, cases_path, samples, out, part = sys.argv[-5:]
result = {"install_s": install(zip_path)}
spec = json.loads(open(cases_path).read())
gpu_pass, calibration = sub("blender.gpu_pass"), sub("blender.calibration")
calibrate, plan, cost = sub("plan.calibrate"), sub("plan"), sub("plan.cost")
parse_tf = sub("core.transfer").parse_transfer_function
orbit_camera = sub("core.camera").orbit_camera


def frame(drawer, tf, camera, **options):
    stats = plan.FrameStats()
    drawer.render(tf, plan.View.from_camera(camera), stats=stats, **options)
    return stats


def measured_ms(drawer, tf, camera, **options):
    return min(1e3 * frame(drawer, tf, camera, **options).frame for _ in range(2))


if part == "choice":
    scene = bpy.context.scene
    scene.render.engine = "BIVAR"
    scene.render.resolution_x = scene.render.resolution_y = 4
    bpy.ops.render.render()   # the GPU context (4.2-5.0)
    tf = parse_tf(spec["tf"])
    camera = calibrate.scene_camera("outside", 64)
    mesh = calibrate.grid(8)

    def auto_frame():
        gpu_pass._COST_MODELS.clear()   # the kept file is read again
        stats = frame(gpu_pass.GPUPass(mesh), tf, camera, method="auto", mode="analytic")
        return {"method": stats.method, "reason": stats.method_reason, "predicted": stats.predicted,
                "predicted_ms": stats.predicted_ms, "frame_ms": 1e3 * stats.frame}

    result["kept_path"] = str(calibration.kept_path())
    result["unfitted"] = auto_frame()
    for name, (pt_ms, rays_ms) in {"pt ahead": (5.0, 5000.0), "rays ahead": (5000.0, 5.0),
                                   "stale": (1e6, 1e6)}.items():
        coefficients = {f"{m}/{mode}": [ms, 0.0, 0.0, 0.0] for m, ms in (("pt", pt_ms), ("rays", rays_ms))
                        for mode in ("analytic", "approx", "1d")}
        calibrate.keep_model(gpu_pass.fitted_on(), cost.CostModel(coefficients))
        result[name] = auto_frame()
    # F12 with method auto and the model that puts rays ahead: the record holds its predictions.
    calibrate.keep_model(gpu_pass.fitted_on(), cost.CostModel(
        {f"{m}/{mode}": [ms, 0.0, 0.0, 0.0] for m, ms in (("pt", 5000.0), ("rays", 5.0))
         for mode in ("analytic", "approx", "1d")}))
    gpu_pass._COST_MODELS.clear()
    from lox_scene import lox_scene  # noqa: E402
    volumes = sub("blender.volumes")
    scene, obj, cam = lox_scene(samples, 48, 40)
    assert obj.bivar.method == "auto"
    assert bpy.ops.render.render() == {"FINISHED"}
    result["render_record"] = {k: v for k, v in volumes.STATS.get(obj.name_full, {}).items()
                               if k in ("method", "method_reason", "predicted_ms", "frame_ms", "where")}
    # The viewport's refinement: its tiles are drawn on the path auto took for the preview (a spy on
    # GPUPass.render records what each pass asked for).
    import gpu  # noqa: E402
    viewport = sub("blender.viewport")
    asked, render = [], gpu_pass.GPUPass.render

    def spy(self, tf, view, **options):
        stats = options.setdefault("stats", plan.FrameStats())
        out = render(self, tf, view, **options)
        asked.append((options.get("preview", False), options["method"], stats.method))
        return out

    gpu_pass.GPUPass.render = spy
    W, H = 192, 144
    offscreen = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
    progressive = viewport.ProgressiveView(budget=0.0)   # one tile a redraw
    with offscreen.bind():
        dg = bpy.context.evaluated_depsgraph_get()
        P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=W, y=H)
        states = []
        while not states or states[-1] not in ("complete", "cached") and len(states) < 400:
            states.append(progressive.redraw(dg, cam.matrix_world.normalized().inverted(), P, W, H)["state"])
    offscreen.free()
    gpu_pass.GPUPass.render = render
    result["viewport"] = {"states": states, "asked": asked,
                          "reason": volumes.STATS.get(obj.name_full, {}).get("method_reason")}
else:
    clock = time.perf_counter()
    result["calibrate"] = list(bpy.ops.bivar.calibrate())
    result["calibrate_s"] = time.perf_counter() - clock
    result["kept"] = calibration.kept_path().is_file()
    scenes = []
    for name, (n, size, widgets, where) in spec["scenes"].items():
        drawer = gpu_pass.GPUPass(calibrate.grid(n))
        drawer.cost_model = gpu_pass.kept_cost_model()   # every frame predicted and learnt from, not only auto's
        tf = parse_tf({"format": "bivar-tf/1", "widgets": widgets, "transfer1d": spec["t1d"]})
        camera = calibrate.scene_camera(where, size)
        turned = dataclasses.replace(orbit_camera(camera, 6.0), width=int(1.4 * size), height=int(1.4 * size))
        for mode in ("analytic", "approx", "1d"):
            for method in ("pt", "rays"):
                for _ in range(2):   # compilation, then a frame to learn from
                    frame(drawer, tf, camera, method=method, mode=mode)
                predicted = drawer.predict(tf, plan.View.from_camera(turned), method=method, mode=mode)
                scenes.append({"scene": name, "mode": mode, "method": method, "predicted": predicted,
                               "measured": measured_ms(drawer, tf, turned, method=method, mode=mode)})
    result["scenes"] = scenes
    read_mesh = sub("io.readers").read_mesh
    documents = sub("io.documents")
    bluntfin = gpu_pass.GPUPass(read_mesh(os.path.join(samples, "bluntfin", "bluntfin_tets.vtu")))
    bluntfin.cost_model, bluntfin.learn_from_frames = gpu_pass.kept_cost_model(), False
    tf = documents.load_transfer_function(os.path.join(samples, "bluntfin_tf.json"))
    camera = dataclasses.replace(documents.load_camera(os.path.join(samples, "bluntfin_camera.json")),
                                 width=256, height=256)
    first = []
    for mode in ("analytic", "approx", "1d"):
        for method in ("pt", "rays"):
            frame(bluntfin, tf, camera, method=method, mode=mode)   # compilation
            predicted = bluntfin.predict(tf, plan.View.from_camera(camera), method=method, mode=mode)
            first.append({"mode": mode, "method": method, "predicted": predicted,
                          "measured": measured_ms(bluntfin, tf, camera, method=method, mode=mode)})
    result["bluntfin"] = first

report(result, os.path.join(out, f"session_cost_model_{part}.json"))
print("session_cost_model: ok", np.__version__)
