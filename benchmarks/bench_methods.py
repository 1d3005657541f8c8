"""The two GPU paths side by side: scene x method x mode, ms/frame and max error against the CPU reference.

    .venv/bin/python benchmarks/bench_methods.py [--samples bluntfin lox synthetic1m] [--modes analytic approx 1d]
                                                 [--size 256x256] [--frames 3] [--out out/bench_gl]

Each (scene, mode): one untimed frame per method at the sample's camera
(compilation, tables), then `--frames` cameras turning 1 degree apart, the
methods interleaved per camera; the error is the first camera's image
against the exact CPU reference (cached in --out, an ignored folder, by
bench_gl.reference: the first run computes them, about 5 minutes of the
default run's 8 on a 2-core machine, later runs about 3). Prints a markdown
table, the ray path's one-off table preparation and the machine's load
average before and after (timings on a shared machine move with it).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox", "synthetic1m"])
    parser.add_argument("--modes", nargs="+", default=["analytic", "approx", "1d"])
    parser.add_argument("--size", default="256x256")
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--out", default=str(HERE.parent / "out" / "bench_gl"))
    args = parser.parse_args(argv)

    from bench_gl import load_sample, parse_size, reference, turning
    from bivar.core.render import image_error
    from bivar.gl import GLRenderer, GLStats

    size = parse_size(args.size)
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} ({os.cpu_count()} CPUs)", flush=True)
    cache = Path(args.out)
    cache.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.samples:
        mesh, tf, camera = load_sample(name)
        renderer = GLRenderer(mesh)
        clock = time.perf_counter()
        tables = renderer.planner.rays
        print(f"{name}: {mesh.n_tets:,} tets; cell records {renderer.setup_seconds:.2f} s, ray tables "
              f"{tables.seconds:.2f} s ({time.perf_counter() - clock:.2f} s), {tables.n_faces:,} boundary faces",
              flush=True)
        cameras = turning(camera, size, args.frames)
        for mode in args.modes:
            ref = reference(cache, f"{name}_{size[0]}x{size[1]}", mesh, tf, cameras[0], mode)
            first = {}
            for method in ("pt", "rays"):
                stats = GLStats()
                first[method] = (renderer.render(tf, cameras[0], mode=mode, method=method, stats=stats), stats)
            times = {"pt": [], "rays": []}
            for cam in cameras[1:]:
                for method in times:
                    clock = time.perf_counter()
                    renderer.render(tf, cam, mode=mode, method=method)
                    times[method].append(1e3 * (time.perf_counter() - clock))
            auto = GLStats()
            renderer.render(tf, cameras[0], mode=mode, method="auto", stats=auto)
            for method in times:
                image, stats = first[method]
                err = image_error(image, ref)
                rows.append((name, method, mode, statistics.median(times[method]), err["max_abs"], err["rmse"],
                             stats.ray_layers, auto.method))
                print(f"  {mode:8s} {method:4s} {rows[-1][3]:8.0f} ms  max abs {err['max_abs']:.1e}", flush=True)
        renderer.release()
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print()
    print("| scene | method | mode | ms/frame (median) | max abs vs CPU | RMSE vs CPU | entry layers | auto picks |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, method, mode, ms, max_abs, rmse, layers, auto in rows:
        print(f"| {name} | {method} | {mode} | {ms:.0f} | {max_abs:.1e} | {rmse:.1e} | "
              f"{layers if method == 'rays' else '-'} | {auto} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
