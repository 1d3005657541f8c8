"""The GL cost model's predictions against the frames they predict: cold, and after one frame of the variant.

    .venv/bin/python benchmarks/bench_cost_model.py [--samples bluntfin] [--modes analytic approx 1d]

Per scene, mode and path: the prediction of a variant's first frame from the
calibration alone (what auto's first choice and a one-shot render go by),
then, after that frame was drawn and learnt from, the prediction of a frame at
a camera turned 6 degrees with a 1.4x larger image (what the next frames go
by), each beside the frame it predicts (the faster of two renders: a shared
machine's load only ever slows a frame). Scenes: grids with transfer
functions unlike the calibration's (12 overlapping Gaussians, dense bands
with the eye inside, every widget type at a bigger image), and the samples
(``bluntfin`` at 512x512; ``lox616`` at 1024x768, the one-shot view, where
out/lox_full holds it: benchmarks/bench_oneshot.py). Approx mode asks for an
error bound of 0.05. Prints a markdown table (ratio = predicted / measured,
frames under FLOOR_MS compared with it), how many ratios are within 3x, and
the load average before and after. The model is the one kept for this
machine (`bivar doctor --calibrate` refits it).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

FLOOR_MS = 30.0
GAUSSIAN = {"type": "gaussian", "center": [0.6, 1.3], "sigma": [0.1, 0.3], "color": [0.2, 0.6, 1], "opacity": 8.0}
TRIANGLES = {"type": "triangle_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.1, "phase": 0.05,
             "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0}
SINES = {"type": "sine_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.1, "phase": 0.0, "half_width": 0.05,
         "color": [0.9, 0.2, 0.2], "opacity": 5.0}
EVERY_TYPE = [{"type": "box", "s": [0.2, 0.9], "g": [0.0, 5.0], "color": [1, 0.5, 0.1], "opacity": 2.0},
              GAUSSIAN, TRIANGLES, SINES,
              {"type": "trapezoid", "s": [0.1, 1.2], "top": [0.45, 0.6], "g": [0.0, 9.0], "color": [0.3, 1, 0.4],
               "opacity": 4.0},
              {"type": "tent", "s": [0.3, 0.9], "peak": 0.5, "g": [0.5, 9.0], "color": [1, 0.8, 0.1], "opacity": 6.0},
              {"type": "ramp", "s": [0.0, 1.5], "g": [0.2, 2.5], "axis": "g", "ends": [1.0, 0.1],
               "color": [0.6, 0.1, 1], "opacity": 3.0}]
T1D = {"s": [0.0, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]}
#: name: (grid cells per side, image side, widgets, camera)
GRID_SCENES = {
    "12 overlapping Gaussians": (12, 96, [dict(GAUSSIAN, center=[0.1 * k, 0.3 * k]) for k in range(12)], "outside"),
    "dense bands, eye inside": (8, 112, [TRIANGLES, SINES], "inside"),
    "every widget type, 144 px": (8, 144, EVERY_TYPE, "outside"),
}


def scenes(samples):
    from bench_gl import load_sample
    from bivar.core.transfer import parse_transfer_function
    from bivar.plan.calibrate import grid, scene_camera

    for name, (n, size, widgets, where) in GRID_SCENES.items():
        tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": widgets, "transfer1d": T1D})
        yield name, grid(n), tf, scene_camera(where, size)
    for name in samples:
        if name == "lox616" and not (HERE.parent / "out" / "lox_full").exists():
            print(f"({name}: out/lox_full is missing, benchmarks/bench_oneshot.py fetches it; left out)")
            continue
        mesh, tf, camera = load_sample(name)
        size = (1024, 768) if name == "lox616" else (512, 512)
        yield name, mesh, tf, dataclasses.replace(camera, width=size[0], height=size[1])


def measured_ms(renderer, tf, camera, **options) -> float:
    from bivar.plan import FrameStats

    best = float("inf")
    for _ in range(2):
        stats = FrameStats()
        renderer.render(tf, camera, stats=stats, **options)
        best = min(best, 1e3 * stats.frame)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox616"], choices=["bluntfin", "lox616"])
    parser.add_argument("--modes", nargs="+", default=["analytic", "approx", "1d"])
    args = parser.parse_args(argv)

    from bivar.core.camera import orbit_camera
    from bivar.gl import GLRenderer
    from bivar.gl.calibrate import shared_model
    from bivar.plan.cost import CostModel

    load_before = os.getloadavg()
    model = shared_model(GLRenderer)
    print("| scene | mode | path | first frame: predicted / measured ms | ratio | next frame: predicted / measured ms "
          "| ratio |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    ratios = {"first": [], "next": []}
    for name, mesh, tf, camera in scenes(args.samples):
        renderer = GLRenderer(mesh)
        renderer.cost_model = CostModel(model.coefficients)   # nothing learnt from another scene
        turned = orbit_camera(camera, 6.0)
        bigger = dataclasses.replace(turned, width=int(1.4 * camera.width), height=int(1.4 * camera.height))
        for mode in args.modes:
            options = {"approx_error": 0.05} if mode == "approx" else {}
            rows = {}
            renderer.learn_from_frames = False
            for method in ("pt", "rays"):   # both cold before either is learnt from
                renderer.render(tf, orbit_camera(camera, -6.0), method=method, mode=mode, **options)   # compiles
                rows[method] = [(renderer.predict(tf, camera, method=method, mode=mode, **options),
                                 measured_ms(renderer, tf, camera, method=method, mode=mode, **options))]
            for method in ("pt", "rays"):
                renderer.learn_from_frames = True
                renderer.render(tf, camera, method=method, mode=mode, **options)   # learnt from
                renderer.learn_from_frames = False
                rows[method].append((renderer.predict(tf, bigger, method=method, mode=mode, **options),
                                     measured_ms(renderer, tf, bigger, method=method, mode=mode, **options)))
            for method, pairs in rows.items():
                cells = []
                for key, (p, m) in zip(("first", "next"), pairs):
                    ratio = p / max(m, FLOOR_MS) if max(p, m) > FLOOR_MS else 1.0
                    ratios[key].append(ratio)
                    cells += [f"{p:.0f} / {m:.0f}", f"{ratio:.2f}"]
                print(f"| {name} | {mode} | {method} | " + " | ".join(cells) + " |", flush=True)
        renderer.release()
    for key, label in (("first", "first frames"), ("next", "next frames")):
        within = sum(1 / 3 <= r <= 3 for r in ratios[key])
        print(f"{label}: {within} of {len(ratios[key])} within 3x (ratios {min(ratios[key]):.2f}-"
              f"{max(ratios[key]):.2f})")
    print("load average before / after: " + " / ".join(", ".join(f"{v:.2f}" for v in load)
                                                      for load in (load_before, os.getloadavg())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
