"""A time series of a ~616k-tet mesh: reading a step against preparing it, and switching to a cached step.

Usage::

    python benchmarks/bench_series.py [--steps N] [--rounds R] [--gl]

Writes N steps of a 47 x 47 x 46 hexahedral box split into 609,684 tets
(the size of the 616k-tet mesh of issue 17) as .vtu files and a .pvd into a
temporary folder, then times, best of R (``time.perf_counter``):

- reading a step's file (`bivar.io.readers.read_grid`: the bytes, the
  decoding, the arrays);
- loading a step as a `bivar.core.series.TimeSeries` does it, uncached: the
  read, then the tetrahedra, orientation, degeneracy and gradients
  (`grid_to_mesh`); and apart, the frame planner's per-mesh tables that
  every renderer of a new mesh builds (`bivar.plan.FramePlanner`);
- switching to a step the cache holds;
- with ``--gl``, one 512 x 512 frame of that mesh, the yardstick of "a switch
  costs no more than a frame".
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
DIMS = (48, 48, 47)   # points: 47 x 47 x 46 cells, 6 tets each


def best(function, rounds: int) -> tuple:
    times, value = [], None
    for _ in range(rounds):
        clock = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - clock)
    return min(times), value


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--gl", action="store_true", help="also one 512x512 GL frame, the yardstick of a switch")
    args = ap.parse_args(argv)

    import series_samples as ss
    from bivar.io.readers import read_grid, read_series
    from bivar.io.write_vtu import write_vtu

    times = [0.25 * k for k in range(args.steps)]
    with tempfile.TemporaryDirectory(prefix="bivar-series-") as folder:
        folder = Path(folder)
        files = []
        for k, t in enumerate(times):
            files.append(folder / f"flow_{k:04d}.vtu")
            write_vtu(ss.tet_grid(t, dims=DIMS), files[-1])
        (folder / "series.pvd").write_text(ss.pvd_text([(t, f.name) for t, f in zip(times, files)]))
        size = files[0].stat().st_size
        read_s, _ = best(lambda: read_grid(files[1]), args.rounds)

        def uncached():   # what a TimeSeries does for a step it does not hold: read, then grid_to_mesh
            return read_series(folder / "series.pvd", cache_size=1).mesh(1)

        load_s, mesh = best(uncached, args.rounds)
        from bivar.plan import FramePlanner
        planner_s, _ = best(lambda: FramePlanner(mesh), args.rounds)
        series = read_series(folder / "series.pvd", cache_size=args.steps)
        for k in range(args.steps):
            series.mesh(k)
        switch_s, _ = best(lambda: [series.mesh(k) for k in range(args.steps)], args.rounds)
        switch_s /= args.steps
        print(f"{mesh.n_tets:,} tets, {mesh.n_points:,} points, {size / 2 ** 20:.1f} MiB a step file")
        print(f"read a step's file                 {read_s:8.3f} s")
        print(f"load a step (read + grid_to_mesh)  {load_s:8.3f} s  ({load_s / read_s:.2f}x the read)")
        print(f"  + the planner's per-mesh tables  {planner_s:8.3f} s  ({(load_s + planner_s) / read_s:.2f}x "
              "the read in all)")
        print(f"switch to a cached step            {1e3 * switch_s:8.3f} ms")
        if args.gl:
            from bivar.core.camera import Camera
            from bivar.core.transfer import parse_transfer_function
            from bivar.gl import GLRenderer
            tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
                {"type": "gaussian", "center": [1.5, 2.0], "sigma": [0.8, 2.0], "color": [1.0, 0.6, 0.2],
                 "opacity": 1.5}]})
            camera = Camera([5.0, -4.0, 3.5], [1.0, 0.75, 0.5], [0, 0, 1], fov_y=40.0, width=512, height=512)
            renderer = GLRenderer(series.mesh(1))
            try:
                renderer.render(tf, camera)   # the first frame compiles and uploads
                frame_s, _ = best(lambda: renderer.render(tf, camera), args.rounds)
            finally:
                renderer.release()
            print(f"one 512x512 frame (GL, PT)         {frame_s:8.3f} s  (a cached switch is "
                  f"{switch_s / frame_s:.1e} of it)")


if __name__ == "__main__":
    main()
