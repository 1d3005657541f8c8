"""Time :func:`bivar.core.raycast.trace_camera` on the Blunt Fin mesh.

Run from the repository root::

    .venv/bin/python benchmarks/bench_trace.py [--sizes 128 512] [--views overview inside] [--repeat 1]

"peak RSS" is the process's high-water mark so far (it never goes down), so
run one view and size alone to read the memory of that case. The camera looks at
the centre of the bounding box from a distance at which the bounding sphere
fits the vertical field of view, so the whole mesh is in the picture.
"""
from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

from bivar.core.camera import Camera
from bivar.core.mesh import TetMesh
from bivar.core.raycast import trace_camera
from bivar.io.readers import read_mesh

DATA = Path(__file__).resolve().parents[1] / "samples" / "bluntfin" / "bluntfin_tets.vtu"


def overview_camera(mesh: TetMesh, size: int, fov_y: float = 30.0) -> Camera:
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo)) / 2.0
    view = np.array([0.6, -1.0, 0.7])
    view /= np.linalg.norm(view)
    distance = 1.05 * radius / np.sin(np.radians(fov_y) / 2.0)
    return Camera(position=centre + distance * view, target=centre, up=[0.0, 0.0, 1.0],
                  fov_y=fov_y, width=size, height=size)


def inside_camera(mesh: TetMesh, size: int, fov_y: float = 70.0) -> Camera:
    """A camera at the centroid of a cell in the middle of the mesh, looking along +x."""
    centre = mesh.points[mesh.tets[mesh.n_tets // 2]].mean(axis=0)
    return Camera(position=centre, target=centre + [1.0, 0.2, 0.1], up=[0.0, 0.0, 1.0],
                  fov_y=fov_y, width=size, height=size)


VIEWS = {"overview": overview_camera, "inside": inside_camera}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", type=Path, default=DATA)
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 512])
    parser.add_argument("--views", nargs="+", default=["overview"], choices=sorted(VIEWS))
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()

    mesh = read_mesh(args.mesh)
    print(f"mesh: {args.mesh.name}, {mesh.n_tets} tets, {int(mesh.degenerate.sum())} degenerate; "
          f"peak RSS after loading {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    print(f"{'view':>9} {'image':>9} {'wall s':>8} {'cpu s':>8} {'segments':>11} {'rays hit':>9} {'seg/hit ray':>11} {'peak RSS MB':>11}")
    for view, size in [(v, n) for v in args.views for n in args.sizes]:
        camera = VIEWS[view](mesh, size)
        best = best_cpu = np.inf
        segs = None
        for _ in range(args.repeat):
            del segs                      # so two results never coexist in the peak
            t0, c0 = time.perf_counter(), time.process_time()
            segs = trace_camera(mesh, camera)
            best = min(best, time.perf_counter() - t0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        hit = int(np.count_nonzero(np.diff(segs.offsets())))
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print(f"{view:>9} {size:>4}x{size:<4} {best:>8.2f} {best_cpu:>8.2f} {len(segs):>11,} {hit:>9,} {len(segs) / max(hit, 1):>11.1f} {peak:>11.0f}")
        del segs


if __name__ == "__main__":
    main()
