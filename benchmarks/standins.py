"""Size-matched stand-ins for the paper's large meshes (Table 1), which are not public.

Each stand-in is a structured grid of ``nx x ny x nz`` hexahedra over the unit
cube, gently sheared and bent so that its cells are not axis-aligned boxes,
split 6 ways (Freudenthal) into tetrahedra, with a smooth analytic field: a
curved, shock-like front ``tanh(d / w)`` (d the distance past a bent surface)
over a slow ramp, so that the gradient magnitude is high on one thin sheet and
low elsewhere, as around the shocks of the paper's CFD data sets. They match
the paper's meshes in tetrahedron count only (within 0.012%); they are not the
paper's data, and their shape and field are ours.

    .venv/bin/python benchmarks/standins.py cylinder_size    # prints its size and ranges
"""
from __future__ import annotations

import sys

import numpy as np

# name: (paper data set it is sized after, its tet count, grid of hexahedra giving 6 nx ny nz tets)
STANDINS = {   # in the order of the paper's Table 1
    "heatsink_size": ("Heatsink", 121_668, (26, 39, 20)),        # 121,680 tets
    "cylinder_size": ("Cylinder", 762_048, (63, 63, 32)),       # 762,048 tets: exact
    "m6_size": ("M6 Wing", 287_962, (36, 43, 31)),               # 287,928 tets
    "x38_size": ("X38", 1_943_483, (59, 61, 90)),                # 1,943,460 tets
    "deltawing_size": ("Delta Wing", 3_853_502, (73, 83, 106)),  # 3,853,524 tets
}
FRONT_WIDTH = 0.06   # w in tanh(d / w): 3 to 6 cells across at these sizes


def standin_points(shape):
    """The grid's points, i fastest (VTK order), for ``shape`` = hexahedra per axis."""
    nx, ny, nz = shape
    z, y, x = np.meshgrid(np.linspace(0, 1, nz + 1), np.linspace(0, 1, ny + 1), np.linspace(0, 1, nx + 1),
                          indexing="ij")
    x, y, z = x.ravel(), y.ravel(), z.ravel()
    return np.stack([x + 0.12 * y, y + 0.05 * np.sin(np.pi * x), z + 0.08 * x * y], axis=1)


def standin_field(points):
    """The analytic scalar: a bent tanh front (values -1 to 1) over a slow ramp."""
    x, y, z = points.T
    front = 0.45 + 0.2 * np.sin(2.5 * y) * np.cos(2.0 * z) + 0.15 * (y - 0.5) ** 2
    return np.tanh((x - front) / FRONT_WIDTH) + 0.3 * z


def standin_mesh(name: str):
    """Build the stand-in ``name`` (a key of STANDINS) as a TetMesh with per-vertex gradients."""
    from bivar.core.mesh import build_mesh
    from bivar.core.tetrahedralize import freudenthal_structured

    shape = STANDINS[name][2]
    points = standin_points(shape)
    tets = freudenthal_structured(tuple(n + 1 for n in shape), points)
    return build_mesh(points, tets, standin_field(points), scalar_name=f"{name} (analytic)",
                      source=f"stand-in {name}")


def standin_tf():
    """A 2D Gaussian on the front (mid value, high gradient) with its 1D counterpart, as in Table 1."""
    from bivar.core.transfer import parse_transfer_function

    g_front = 1.0 / FRONT_WIDTH    # |grad tanh(d/w)| at d = 0
    return parse_transfer_function({
        "format": "bivar-tf/1", "unit_distance": 0.05,
        "widgets": [{"type": "gaussian", "center": [0.15, 0.8 * g_front], "sigma": [0.22, 0.2 * g_front],
                     "support": 3.0, "color": [0.35, 0.75, 1.0], "opacity": 2.0}],
        "transfer1d": {"s": [-0.5, 0.15, 0.8], "rgba": [[0.35, 0.75, 1.0, 0.0], [0.35, 0.75, 1.0, 2.0],
                                                       [0.35, 0.75, 1.0, 0.0]]},
        "shading": {"ambient": 0.5, "diffuse": 0.5}})


def standin_camera(width: int = 512, height: int = 512):
    from bivar.core.camera import Camera

    return Camera([2.4, -1.5, 1.6], [0.55, 0.52, 0.55], [0, 0, 1], fov_y=38.0, width=width, height=height)


if __name__ == "__main__":
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    mesh = standin_mesh(sys.argv[1])
    print(f"{mesh.n_tets:,} tets, s [{mesh.scalar.min():.3g}, {mesh.scalar.max():.3g}], "
          f"g [{mesh.gmag.min():.3g}, {mesh.gmag.max():.3g}], g p99 {np.percentile(mesh.gmag, 99):.3g}")
