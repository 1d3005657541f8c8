"""Time mesh import and gradient computation.

Usage::

    python benchmarks/bench_import.py [--cells N] [--repeat R]

Rows:

- synthetic: a Freudenthal-split structured grid of ``N**3`` cells (default
  N = 56, 1,053,696 tets) with a smooth analytic field; "import" is building
  the tets and validating arrays, "gradients" the per-tet gradients and their
  volume-weighted per-vertex average.
- Blunt Fin from the PLOT3D pair and from the .vtu in samples/: "import" is
  the whole reader call (including gradients, as users see it), "gradients"
  the gradient part alone, recomputed on the imported arrays.

The best of R runs is shown (the machine is shared; the minimum is the least
disturbed measurement).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bivar.core.mesh import (build_mesh, cell_gradients, degenerate_mask, orient_positive,
                             vertex_gradients)
from bivar.core.tetrahedralize import freudenthal_structured
from bivar.io.readers import read_mesh, read_plot3d

SAMPLES = Path(__file__).resolve().parent.parent / "samples"


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def gradients_only(mesh):
    """The gradient stage of build_mesh on already-validated arrays."""
    tets, vol, _ = orient_positive(mesh.points, mesh.tets)
    deg = degenerate_mask(mesh.points, tets, vol)
    gt = cell_gradients(mesh.points, tets, mesh.scalar, degenerate=deg)
    gv = vertex_gradients(mesh.n_points, tets, gt, vol, degenerate=deg)
    return np.linalg.norm(gv, axis=1)


def synthetic(n_cells: int):
    n = n_cells + 1
    x = np.linspace(0.0, 1.0, n)
    # Points i fastest, matching freudenthal_structured's numbering; a mild
    # shear keeps the grid from being axis-aligned.
    zz, yy, xx = np.meshgrid(x, x, x, indexing="ij")
    pts = np.stack([xx.ravel() + 0.1 * yy.ravel(), yy.ravel(), zz.ravel()], axis=1)
    s = np.sin(3 * pts[:, 0]) * np.cos(2 * pts[:, 1]) + pts[:, 2] ** 2
    return (n, n, n), pts, s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=56, help="cells per axis of the synthetic grid")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    rows = []
    dims, pts, s = synthetic(args.cells)
    t_tets, tets = best(lambda: freudenthal_structured(dims), args.repeat)
    t_build, mesh = best(lambda: build_mesh(pts, tets, s, scalar_name="synthetic"), args.repeat)
    t_grad, _ = best(lambda: gradients_only(mesh), args.repeat)
    rows.append((f"synthetic {args.cells}^3 cells", mesh.n_points, mesh.n_tets,
                 t_tets + t_build, t_grad))

    xyz, q = SAMPLES / "bluntfin" / "bluntfinxyz.bin", SAMPLES / "bluntfin" / "bluntfinq.bin"
    t_imp, bf = best(lambda: read_plot3d(xyz, q), args.repeat)
    t_grad, _ = best(lambda: gradients_only(bf), args.repeat)
    rows.append(("Blunt Fin (PLOT3D)", bf.n_points, bf.n_tets, t_imp, t_grad))

    vtu = SAMPLES / "bluntfin" / "bluntfin_tets.vtu"
    read_mesh(vtu)  # first call pays for importing pyvista/VTK; not what we time
    t_imp, bv = best(lambda: read_mesh(vtu), args.repeat)
    t_grad, _ = best(lambda: gradients_only(bv), args.repeat)
    rows.append(("Blunt Fin (.vtu)", bv.n_points, bv.n_tets, t_imp, t_grad))

    print(f"{'mesh':<26} {'points':>9} {'tets':>10} {'import s':>9} {'gradients s':>12}")
    for name, n_p, n_t, t_i, t_g in rows:
        print(f"{name:<26} {n_p:>9,} {n_t:>10,} {t_i:>9.3f} {t_g:>12.3f}")
    print("import includes gradients; 'gradients' is that stage alone")


if __name__ == "__main__":
    main()
