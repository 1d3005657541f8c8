"""How often a bivar render reports progress and how fast Esc stops it (Blunt Fin, 1920x1080 by default).

    .venv/bin/python benchmarks/bench_render_progress.py [--sample bluntfin] [--size 1920x1080] [--esc 1.0 2.5]

bpy in module mode with the repository's add-on (`blender_scene.sample_scene`).
First the whole frame through ``bpy.ops.render.render`` (the engine as F12
runs it, result writing included; once to warm up, then timed). Then the
engine's frame function with a recording engine in place of Blender's: the
time of every ``update_progress``, and for each ``--esc`` time an Esc
"pressed" that many seconds into the frame (``test_break`` answers True from
then on): how long until the render has stopped. Prints a table.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

from blender_scene import SAMPLES, sample_scene


class RecordingEngine:
    """What `render_depsgraph` asks of a RenderEngine, with the times it was asked."""

    def __init__(self, esc_at=None):
        self.start = time.perf_counter()
        self.esc_at = esc_at
        self.progress = []

    def test_break(self):
        return self.esc_at is not None and time.perf_counter() - self.start >= self.esc_at

    def update_stats(self, *_):
        pass

    def update_progress(self, value):
        self.progress.append((time.perf_counter() - self.start, value))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", choices=sorted(SAMPLES), default="bluntfin")
    parser.add_argument("--size", default="1920x1080")
    parser.add_argument("--esc", type=float, nargs="*", default=[1.0, 2.5])
    args = parser.parse_args(argv)
    width, height = map(int, args.size.lower().split("x"))
    obj, cam, target = sample_scene(args.sample)
    import bpy

    from bivar.blender import engine

    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    bpy.ops.render.render()   # warm up: the cell data, the shader variant
    clock = time.perf_counter()
    bpy.ops.render.render()
    frame = time.perf_counter() - clock

    dg = bpy.context.evaluated_depsgraph_get()
    recorder = RecordingEngine()
    engine.render_depsgraph(dg, width, height, engine=recorder)
    times = [0.0] + [t for t, _ in recorder.progress]
    gaps = [b - a for a, b in zip(times, times[1:])]
    print(f"{args.sample} {width}x{height}: bands of about {engine.TILE_SECONDS} s "
          f"(first {engine.FIRST_TILE_PIXELS:,} pixels, at most {engine.TILE_PIXELS:,})")
    print(f"{'what':44s} {'seconds':>8s}")
    print(f"{'frame (bpy.ops.render.render)':44s} {frame:8.2f}")
    print(f"{'frame (render_depsgraph, recorded)':44s} {times[-1]:8.2f}")
    print(f"{'progress reports':44s} {len(gaps):8d}")
    print(f"{'between reports: median':44s} {statistics.median(gaps):8.2f}")
    print(f"{'between reports: longest (incl. the first)':44s} {max(gaps):8.2f}")
    for esc in args.esc:
        recorder = RecordingEngine(esc_at=esc)
        try:
            engine.render_depsgraph(dg, width, height, engine=recorder)
            stopped = None
        except engine.RenderCancelled:
            stopped = time.perf_counter() - recorder.start
        label = f"Esc at {esc:.1f} s: stopped after"
        print(f"{label:44s} {'never' if stopped is None else f'{stopped - esc:8.2f}':>8s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
