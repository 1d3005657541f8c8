"""How long the viewport blocks Blender: the draw handler's code (ProgressiveView) headless.

    .venv/bin/python benchmarks/bench_viewport.py [--sample bluntfin] [--size 1280x720] [--budget 0.1]
        [--method auto|pt|rays] [--reopened]

Runs bpy in module mode with the repository's add-on, makes Blender's GPU
context (as the interface has it: the import uploads the ray path's tables;
``--reopened`` makes it after the import, as a reopened .blend's first draw
finds nothing uploaded), imports the sample and its transfer function, and
drives `bivar.blender.viewport.ProgressiveView` on
an offscreen of the region's size exactly as the POST_VIEW handler does on
each redraw (scene depth read, preview or tiles, blit):

- 30 orbit steps (2 degrees each, one redraw per step, as while dragging the view);
- a 20-step widget drag (the Gaussian's centre moves 1/16 of its sigma in s each redraw);
- then redraws until the image is complete (the timer-driven refinement), and
  one more with nothing changed (the cached image).

Prints, per phase, the longest and median redraw (the time Blender is
blocked), the first preview's time (the redraws that upload the ray tables
and compile the frame's programs, and the one that draws it) and the
longest block of all phases, the path that drew the last frame, the load
average before and after, and the time from the last change to the
complete exact image.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

from blender_scene import SAMPLES, sample_scene


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", choices=sorted(SAMPLES), default="bluntfin")
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--budget", type=float, default=0.1, help="refinement seconds per redraw")
    parser.add_argument("--tile-pixels", type=int, help="pixels per refinement tile (default: the add-on's)")
    parser.add_argument("--method", choices=("auto", "pt", "rays"), default="auto",
                        help="the volume's drawing method (its Method setting)")
    parser.add_argument("--reopened", action="store_true",
                        help="the first draw as in a reopened .blend or a background import: the GPU context made "
                             "after the import, so that the first redraws upload the ray tables")
    args = parser.parse_args(argv)
    width, height = map(int, args.size.lower().split("x"))
    load_before = os.getloadavg()
    obj, cam, target = sample_scene(args.sample, gpu_first=not args.reopened)
    obj.bivar.method = args.method
    import bpy
    import gpu
    import mathutils

    from bivar.blender import handlers, viewport

    scene = bpy.context.scene
    if args.reopened:   # a 4x4 render makes the GPU context; without the volume, which uploads nothing
        scene.render.resolution_x = scene.render.resolution_y = 4
        obj.hide_render = True
        bpy.ops.render.render()
        obj.hide_render = False
    gauss = next(n for n in obj.bivar.tree.nodes if n.bl_idname == "BivarGaussianNode")

    dg = bpy.context.evaluated_depsgraph_get()
    P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=width, y=height)
    V0 = cam.matrix_world.normalized().inverted()
    pivot = mathutils.Matrix.Translation(target)
    offscreen = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
    drawer = viewport.ProgressiveView(budget=args.budget)
    if args.tile_pixels:
        drawer.TILE_PIXELS = args.tile_pixels

    def redraw(V):
        with offscreen.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0, 0, 0, 0), depth=1.0)
            clock = time.perf_counter()
            result = drawer.redraw(bpy.context.evaluated_depsgraph_get(), V, P, width, height, depth=True,
                                   scene_key=handlers.scene_generation)
            fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")   # wait for the GPU
            result["ms"] = 1e3 * (time.perf_counter() - clock)
        return result

    phases = {}
    V = V0
    first = [redraw(V)]
    while first[-1]["state"] == "preparing":   # the ray tables' uploads and the programs, a redraw each
        first.append(redraw(V))
    phases["first draw"] = first
    orbit = []
    for k in range(30):
        turn = pivot @ mathutils.Matrix.Rotation(math.radians(2.0 * (k + 1)), 4, "Z") @ pivot.inverted()
        V = V0 @ turn
        orbit.append(redraw(V))
    phases["orbit (30 steps)"] = orbit
    drag = []
    centre, step = tuple(gauss.center), gauss.sigma[0] / 16   # (0.022 on the Blunt Fin)
    for k in range(20):
        gauss.center = (centre[0] + step * (k + 1), centre[1])
        drag.append(redraw(V))
    phases["widget drag (20 steps)"] = drag
    clock = time.perf_counter()
    refine = []
    while not refine or refine[-1]["state"] != "complete":
        refine.append(redraw(V))
    to_full = time.perf_counter() - clock + drag[-1]["ms"] / 1e3
    phases["refinement to the exact image"] = refine
    phases["nothing changed"] = [redraw(V) for _ in range(5)]
    offscreen.free()

    print(f"{args.sample}, {width}x{height} region, {gpu.platform.renderer_get()}, budget {args.budget * 1e3:.0f} ms")
    print("| phase | redraws | longest redraw ms | median ms | median depth / scene / passes / blit ms | states |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, results in phases.items():
        ms = [r["ms"] for r in results]
        states = sorted({r["state"] for r in results})
        split = " / ".join(f"{statistics.median(r['split_ms'][k] for r in results):.0f}"
                           for k in ("depth", "scene", "passes", "show"))
        print(f"| {name} | {len(ms)} | {max(ms):.0f} | {statistics.median(ms):.0f} | {split} | {', '.join(states)} |")
    print(f"time from the last change to the complete exact image: {to_full:.2f} s "
          f"({len(refine)} refinement redraws)")
    longest = max((r["ms"], name) for name, results in phases.items() for r in results)
    first_ms = [r["ms"] for r in phases["first draw"]]
    print(f"first preview: {sum(first_ms):.0f} ms in {len(first_ms)} redraws "
          f"({' + '.join(f'{ms:.0f}' for ms in first_ms)}); longest block: {longest[0]:.0f} ms ({longest[1]})")
    from bivar.blender import volumes
    record = volumes.STATS.get(obj.name_full, {})
    print(f"method {args.method}: drawn by {record.get('method', '?')} ({record.get('method_reason', '')})")
    print("load average before / after: " + " / ".join(", ".join(f"{v:.2f}" for v in load)
                                                      for load in (load_before, os.getloadavg())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
