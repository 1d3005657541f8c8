"""Per-mesh preparation of the 616k-tet LOx mesh: the cell table and the ray tables, first call and later calls.

Usage::

    python benchmarks/bench_prepare.py [--rounds R] [--mesh FILE]

Reads out/lox_full/lox616_tets.vtu (616,050 tets; `bench_oneshot.py`
fetches it where it is missing), then times `bivar.plan.prepare_cells` and
`bivar.plan.rays.build_ray_tables` R times in this process: the first call
pays for touching its fresh memory (the outputs alone are ~280 MiB), later
ones find it mapped. Prints seconds and seconds per million cells, and the
load average before and after (a shared 2-core machine: compare within one
run).
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def load_average() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--mesh", type=Path, default=ROOT / "out" / "lox_full" / "lox616_tets.vtu")
    args = ap.parse_args(argv)
    if not args.mesh.exists():
        raise SystemExit(f"{args.mesh}: not found (benchmarks/bench_oneshot.py fetches the 616k mesh)")

    from bivar.io.readers import read_mesh
    from bivar.plan.cells import prepare_cells
    from bivar.plan.rays import build_ray_tables

    print(load_average(), "(before)")
    mesh = read_mesh(args.mesh)
    per_million = 1e6 / mesh.n_tets
    print(f"{args.mesh.name}: {mesh.n_tets:,} tets, {mesh.n_points:,} points")
    print("call   prepare_cells   build_ray_tables   together   s per million cells")
    for k in range(args.rounds):
        clock = time.perf_counter()
        cells = prepare_cells(mesh)
        prepared = time.perf_counter() - clock
        clock = time.perf_counter()
        build_ray_tables(cells)
        rays = time.perf_counter() - clock
        print(f"{'first' if k == 0 else k + 1:>5} {prepared:12.3f} s {rays:14.3f} s {prepared + rays:10.3f} s "
              f"{(prepared + rays) * per_million:12.2f}")
        del cells
    print(load_average(), "(after)")


if __name__ == "__main__":
    main()
