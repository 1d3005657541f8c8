"""A time series of a ~616k-tet mesh: reading a step, preparing it for rendering, and switching between steps.

Usage::

    python benchmarks/bench_series.py [--steps N] [--rounds R] [--gl]

Writes N steps of a 47 x 47 x 46 hexahedral box split into 609,684 tets
(the size of the 616k-tet mesh of issue 17; every step the same points and
cells, another field) as .vtu files and a .pvd into a temporary folder,
then times, best of R (``time.perf_counter``):

- reading a step's file (`bivar.io.readers.read_grid`: the bytes, the
  decoding, the arrays);
- loading a step (the read, then the tetrahedra, orientation, degeneracy and
  gradients: `grid_to_mesh`), the first one and a later one (whose points
  and cells are the last step's: only its gradients are computed);
- preparing a step for rendering (the frame planner's cell table,
  `bivar.io.series.prepare_for_rendering`): the first step's from scratch,
  a later step's with the geometry of the step before reused;
- a later step loaded and prepared as the Blender add-on does it on its
  worker thread (`TimeSeries.prepared`, in steady state: three steps
  prepared before it, the first of them let go by the cache): the issue's
  "at most twice the read";
- switching to a step held in memory (read and prepared already);
- with ``--gl``, 512 x 512 frames (GL, projected tetrahedra): a frame of one
  renderer, and the first frame after a switch (a new renderer on the held
  step's cells: the upload and the visibility sort included), for "a switch
  costs no more than one frame"; and the first frame of a step not yet read.

The load average (``os.getloadavg``) is printed before and after: this is a
shared 2-core machine, so only ratios within one run mean much.
"""
from __future__ import annotations

import argparse
import os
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


def load_average() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--gl", action="store_true", help="also 512x512 GL frames, the yardstick of a switch")
    args = ap.parse_args(argv)
    if args.steps < 4:
        ap.error("--steps: at least 4 (three steps prepared before the one timed in steady state)")

    import series_samples as ss
    from bivar.io.readers import read_grid, read_series
    from bivar.io.series import prepare_for_rendering
    from bivar.io.write_vtu import write_vtu
    from bivar.plan.cells import prepare_cells

    print(load_average(), "(before)")
    times = [0.25 * k for k in range(args.steps)]
    with tempfile.TemporaryDirectory(prefix="bivar-series-") as folder:
        folder = Path(folder)
        files = []
        for k, t in enumerate(times):
            files.append(folder / f"flow_{k:04d}.vtu")
            write_vtu(ss.tet_grid(t, dims=DIMS), files[-1])
        pvd = folder / "series.pvd"
        pvd.write_text(ss.pvd_text([(t, f.name) for t, f in zip(times, files)]))
        size = files[0].stat().st_size

        def opened(cache_size=2):
            return read_series(pvd, cache_size=cache_size, prepare=prepare_for_rendering)

        read_s, _ = best(lambda: read_grid(files[1]), args.rounds)
        load_s, mesh1 = best(lambda: opened().mesh(1), args.rounds)

        def later_load():   # step 0 read, then step 1, whose points and cells are step 0's
            series = opened()
            series.mesh(0)
            clock = time.perf_counter()
            series.mesh(1)
            return time.perf_counter() - clock

        later_load_s = min(later_load() for _ in range(args.rounds))
        mesh0 = opened().mesh(0)
        fresh_s, _ = best(lambda: prepare_cells(mesh1), args.rounds)
        table0 = prepare_cells(mesh0)
        reuse_s, _ = best(lambda: prepare_for_rendering(mesh1, (mesh0, table0)), args.rounds)

        def later_step():   # steps 0 to 2 read and prepared untimed (the second keeps the geometry's gradient
            series = opened()   # bases, the third lets go of the first, whose buffers the next step takes),
            for k in range(3):  # then step 3 read and prepared, as every later step of a playback
                series.prepared(k)
            clock = time.perf_counter()
            series.prepared(3)
            return time.perf_counter() - clock

        step_s = min(later_step() for _ in range(args.rounds))
        held = opened(cache_size=args.steps)
        for k in range(args.steps):
            held.prepared(k)
        switch_s, _ = best(lambda: [held.prepared(k) for k in range(args.steps)], args.rounds)
        switch_s /= args.steps

        print(f"{mesh1.n_tets:,} tets, {mesh1.n_points:,} points, {size / 2 ** 20:.1f} MiB a step file")
        print(f"read a step's file                        {read_s:8.3f} s")
        print(f"load a step (read + grid_to_mesh)         {load_s:8.3f} s  ({load_s / read_s:.2f}x the read)")
        print(f"load a later step, geometry reused        {later_load_s:8.3f} s  ({later_load_s / read_s:.2f}x the "
              "read)")
        print(f"prepare a step, from scratch              {fresh_s:8.3f} s")
        print(f"prepare a later step, geometry reused     {reuse_s:8.3f} s")
        print(f"load + prepare a later step (worker)      {step_s:8.3f} s  ({step_s / read_s:.2f}x the read; "
              f"from scratch it would be {(load_s + fresh_s) / read_s:.2f}x)")
        print(f"switch to a held step                     {1e3 * switch_s:8.3f} ms")
        if args.gl:
            from bivar.core.camera import Camera
            from bivar.core.transfer import parse_transfer_function
            from bivar.gl import GLRenderer
            tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
                {"type": "gaussian", "center": [1.5, 2.0], "sigma": [0.8, 2.0], "color": [1.0, 0.6, 0.2],
                 "opacity": 1.5}]})
            camera = Camera([5.0, -4.0, 3.5], [1.0, 0.75, 0.5], [0, 0, 1], fov_y=40.0, width=512, height=512)

            def first_frame(mesh, cells):
                renderer = GLRenderer(mesh, cells=cells)
                try:
                    renderer.render(tf, camera)
                finally:
                    renderer.release()

            mesh, cells = held.prepared(1)
            renderer = GLRenderer(mesh, cells=cells)
            try:
                renderer.render(tf, camera)   # the first frame compiles and uploads
                frame_s, _ = best(lambda: renderer.render(tf, camera), args.rounds)
            finally:
                renderer.release()
            switched_s, _ = best(lambda: first_frame(*held.prepared(2)), args.rounds)

            def unread():
                series = opened()
                series.prepared(0)
                clock = time.perf_counter()
                first_frame(*series.prepared(1))
                return time.perf_counter() - clock

            unread_s = min(unread() for _ in range(args.rounds))
            print(f"a 512x512 frame (GL, PT)                  {frame_s:8.3f} s")
            print(f"switch to a held step + its first frame   {switched_s:8.3f} s  ({switched_s / frame_s:.2f} "
                  "frames)")
            print(f"an unread step's first frame              {unread_s:8.3f} s  ({unread_s / frame_s:.2f} frames)")
    print(load_average(), "(after)")


if __name__ == "__main__":
    main()
