"""Two versions of the shader files against each other, frame by frame in one process: the ray path's walk time.

    .venv/bin/python benchmarks/bench_shader_ab.py A_DIR B_DIR [--sample bluntfin] [--mode analytic|approx|1d|floor]
                                                   [--size 512x512] [--pairs 8] [--stage walk|entry]

A_DIR and B_DIR each hold shader files that replace addon/shaders' files of
the same name (a file missing there is the checkout's); an empty folder is
the checkout itself. Two renderers of the sample, one per folder, draw the
same turning views (1 degree per frame, as bench_gl.py) on the ray path,
alternating frame by frame after one untimed frame each (compilation). On a
shared machine whose speed drifts by 25-40% within minutes, a pair of frames
drawn back to back sees the same speed: the median of the pairs' B / A walk
times resolves a few percent where separate runs do not. ``floor`` is
bench_walk_floor.py's cheapest exact integration (1d, one faint interval, no
shading). Prints each side's fastest and median walk (``--stage entry``: entry
layers) and the pairs' median ratio with its range.
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", type=Path, help="folder of shader files for side A")
    parser.add_argument("b", type=Path, help="folder of shader files for side B")
    parser.add_argument("--sample", default="bluntfin")
    parser.add_argument("--mode", default="analytic", choices=("analytic", "approx", "1d", "floor"))
    parser.add_argument("--size", default="512x512")
    parser.add_argument("--pairs", type=int, default=8)
    parser.add_argument("--stage", default="walk", choices=("walk", "entry"),
                        help="the part of the frame timed: the walk, or the entry layers (rays_entry_*)")
    args = parser.parse_args(argv)

    import bivar.shaderlib as shaderlib
    from bench_gl import load_sample, parse_size, turning
    from bench_walk_floor import floor_tf
    from bivar.gl import GLRenderer
    from bivar.plan import FrameStats

    read_shader = shaderlib.read_shader
    side = {"folder": None}

    def read_side(name, folder=None):   # the file of the side being compiled, else the checkout's
        path = side["folder"] / name
        return path.read_text(encoding="utf-8") if path.exists() else read_shader(name, folder)

    shaderlib.read_shader = read_side
    mesh, tf, camera = load_sample(args.sample)
    mode = args.mode
    if mode == "floor":
        tf, mode = floor_tf(mesh, tf), "1d"
    views = turning(camera, parse_size(args.size), args.pairs + 1)
    renderers = []
    for folder in (args.a, args.b):
        side["folder"] = folder
        renderer = GLRenderer(mesh)
        renderer.render(tf, views[0], method="rays", mode=mode)   # compiles this side's programs
        renderers.append(renderer)
    walks = ([], [])
    for view in views[1:]:
        for renderer, times in zip(renderers, walks):
            stats = FrameStats()
            renderer.render(tf, view, method="rays", mode=mode, stats=stats)
            times.append(1e3 * stats.seconds[args.stage])
    ratios = [b / a for a, b in zip(*walks)]
    print(f"| sample | mode | A {args.stage} fastest / median ms | B fastest / median ms | "
          f"B / A (median of {args.pairs} pairs) |")
    print("| --- | --- | --- | --- | --- |")
    print(f"| {args.sample} {args.size} | {args.mode} | {min(walks[0]):.0f} / {statistics.median(walks[0]):.0f} | "
          f"{min(walks[1]):.0f} / {statistics.median(walks[1]):.0f} | {statistics.median(ratios):.3f} "
          f"({min(ratios):.2f}-{max(ratios):.2f}) |")
    for renderer in renderers:
        renderer.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
