"""Approx mode's error bound against its fixed part counts and the exact mode: ms/frame and error.

    .venv/bin/python benchmarks/bench_approx.py [--samples bluntfin lox] [--size 256x256] [--frames 3]
                                                [--errors 0.1 0.03 0.01] [--parts 4 10] [--out out/bench_gl]

Per sample, method (projected tetrahedra, rays) and mode (`analytic`,
`approx` with N equal parts, `approx` with an error bound E): one untimed
frame at the sample's camera, then `--frames` cameras turning 1 degree
apart; the error is the first image's max abs against the exact CPU
reference (`analytic`, cached in --out by bench_gl.reference). Prints a
markdown table and, per error budget, the fastest mode within it; the load
average before and after (a shared machine's timings move with it).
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
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox"])
    parser.add_argument("--size", default="256x256")
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--errors", nargs="+", type=float, default=[0.1, 0.03, 0.01])
    parser.add_argument("--parts", nargs="+", type=int, default=[4, 10])
    parser.add_argument("--out", default=str(HERE.parent / "out" / "bench_gl"))
    args = parser.parse_args(argv)

    import numpy as np
    from bench_gl import load_sample, parse_size, reference, turning
    from bivar.core.errors import BivarError
    from bivar.gl import GLRenderer, GLStats

    size = parse_size(args.size)
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} ({os.cpu_count()} CPUs)", flush=True)
    cache = Path(args.out)
    cache.mkdir(parents=True, exist_ok=True)
    modes = ([("analytic", {"mode": "analytic"})] + [(f"approx {n} parts", {"mode": "approx", "n_parts": n})
                                                      for n in args.parts]
             + [(f"approx E={e:g}", {"mode": "approx", "approx_error": e}) for e in args.errors])
    rows = []
    for name in args.samples:
        mesh, tf, camera = load_sample(name)
        renderer = GLRenderer(mesh)
        cameras = turning(camera, size, args.frames)
        exact = reference(cache, f"{name}_{size[0]}x{size[1]}", mesh, tf, cameras[0], "analytic")
        for method in ("pt", "rays"):
            for label, options in modes:
                stats = GLStats()
                try:
                    image = renderer.render(tf, cameras[0], method=method, stats=stats, **options)
                    times = []
                    for cam in cameras[1:]:
                        clock = time.perf_counter()
                        renderer.render(tf, cam, method=method, **options)
                        times.append(1e3 * (time.perf_counter() - clock))
                except BivarError as refusal:   # a path that refuses a view: said in the table, not timed
                    print(f"  {name} {method:4s} {label:18s} refused: {refusal}", flush=True)
                    continue
                error = float(np.abs(image - exact).max())
                rows.append((name, method, label, statistics.median(times), error, options.get("approx_error"),
                             stats.approx_capped_cells))
                print(f"  {name} {method:4s} {label:18s} {rows[-1][3]:8.0f} ms  max abs {error:.1e}", flush=True)
        renderer.release()
    print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print()
    print("| scene | method | mode | ms/frame (median) | / analytic | max abs vs exact | within E | cells that may cap |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    base = {(r[0], r[1]): r[3] for r in rows if r[2] == "analytic"}
    for name, method, label, ms, error, bound, capped in rows:
        within = "-" if bound is None else ("yes" if error <= bound else "no")
        ratio = f"{ms / base[name, method]:.2f}" if (name, method) in base else "-"
        print(f"| {name} {size[0]}x{size[1]} | {method} | {label} | {ms:.0f} | {ratio} | "
              f"{error:.1e} | {within} | {capped:,} |")
    print()
    budgets = sorted({*args.errors, 1e-4}, reverse=True)
    print("| scene | method | " + " | ".join(f"max abs <= {b:g}" for b in budgets) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in budgets) + " |")
    for name in args.samples:
        for method in ("pt", "rays"):
            mine = [r for r in rows if r[0] == name and r[1] == method]
            cells = []
            for b in budgets:
                fits = [r for r in mine if r[4] <= b]
                best = min(fits, key=lambda r: r[3]) if fits else None
                cells.append(f"{best[2]} ({best[3]:.0f} ms)" if best else "-")
            print(f"| {name} | {method} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
