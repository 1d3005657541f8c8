"""Time the exact CPU reference renderer per mode, and each mode's error against analytic.

Run from the repository root::

    .venv/bin/python benchmarks/bench_cpu_render.py [--size 128] [--emission weighted paper]

Renders the Blunt Fin (PLOT3D sample) with samples/bluntfin_tf.json from
samples/bluntfin_camera.json at SIZE x SIZE, every mode in one run, and prints
a table: seconds per step, segments, and RMSE / max abs error against the
analytic image (the 1d row is against nothing: its transfer function differs).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from bivar.io.documents import load_camera
from bivar.core.render import RenderStats, image_error, render_cpu
from bivar.core.transfer import parse_transfer_function
from bivar.io.readers import read_plot3d

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--emission", nargs="+", default=["weighted", "paper"])
    parser.add_argument("--parts", type=int, nargs="+", default=[1, 4, 10])
    args = parser.parse_args()

    clock = time.perf_counter()
    mesh = read_plot3d(SAMPLES / "bluntfin" / "bluntfinxyz.bin", SAMPLES / "bluntfin" / "bluntfinq.bin")
    print(f"Blunt Fin: {mesh.n_tets:,} tets, import + gradients {time.perf_counter() - clock:.2f} s")
    camera = dataclasses.replace(load_camera(SAMPLES / "bluntfin_camera.json"), width=args.size, height=args.size)
    data = json.loads((SAMPLES / "bluntfin_tf.json").read_text())

    header = f"{'emission':<9} {'mode':<10} {'total s':>8} {'trace s':>8} {'integr. s':>9} {'segments':>10} " \
             f"{'RMSE':>10} {'max abs':>10}"
    print(header)
    print("-" * len(header))
    for emission in args.emission:
        tf = parse_transfer_function(dict(data, emission=emission))
        runs = [("analytic", 0)] + [("approx", n) for n in args.parts] + [("1d", 0)]
        reference = None
        for mode, parts in runs:
            stats = RenderStats()
            clock = time.perf_counter()
            image = render_cpu(mesh, tf, camera, mode=mode, n_parts=parts or 10, stats=stats)
            total = time.perf_counter() - clock
            reference = image if mode == "analytic" else reference
            error = image_error(image, reference) if mode != "1d" else {"rmse": float("nan"), "max_abs": float("nan")}
            label = f"{mode}{parts if parts else ''}"
            print(f"{emission:<9} {label:<10} {total:8.2f} {stats.seconds['trace']:8.2f} "
                  f"{stats.seconds['integrate']:9.2f} {stats.segments:10,} {error['rmse']:10.3e} {error['max_abs']:10.3e}")


if __name__ == "__main__":
    main()
