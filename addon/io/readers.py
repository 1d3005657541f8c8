"""Mesh files in, `TetMesh` out: the reader of the command line and the Python API.

`read_mesh` reads every format bivar parses itself (VTK XML .vtu/.vts/.vtr/
.vti, legacy .vtk, see `bivar.io.native`) with the same hardened numpy
reader Blender uses; anything else (Exodus, Gmsh .msh through meshio,
multi-block and PolyData files, LZ4-compressed .vtu, ...) is read by VTK in
a child process (`bivar.io.foreign`), so that a crash or a hang of VTK on a
malformed file ends in a `MeshError` instead of taking the process down.
A file in a native format that is malformed is refused by the numpy
reader and never handed to VTK.

`read_plot3d` (PLOT3D grid + solution, numpy only) lives in
`bivar.io.plot3d` and is re-exported here.
"""
from __future__ import annotations

from pathlib import Path

from ..core.errors import MeshError
from ..core.mesh import TetMesh
from .grid import NotNative, grid_to_mesh
from .native import parse_grid
from .plot3d import PLOT3D_SCALARS, read_plot3d

__all__ = ["read_mesh", "read_grid", "read_plot3d", "PLOT3D_SCALARS"]


def read_grid(path):
    """The `RawGrid` of any mesh file: bivar's own reader, else VTK in a child process."""
    try:
        return parse_grid(path)
    except NotNative:
        from .foreign import read_foreign
        return read_foreign(path)


def read_mesh(path, *, scalar: str | None = None, gmag: str | None = None,
              drop_nonfinite: bool = False, hex_tets: int = 6) -> TetMesh:
    """Read a mesh file into a `TetMesh`: `read_grid`, then `bivar.io.grid.grid_to_mesh`.

    `path` is a .vtu, .vts, .vtr, .vti or legacy .vtk file (bivar's numpy
    reader), or anything else VTK / meshio read (.exo/.e, .msh, .vtm, .vtp,
    ..., read in a child process; a multi-block file is merged, coincident
    points joined). `scalar`, `gmag`, `drop_nonfinite` and `hex_tets` are
    those of `grid_to_mesh`.

    Raises
    ------
    MeshError
        Missing, unreadable or malformed file, no 3D cells, unknown or
        multi-component array name, non-finite values, point indices out of
        range, VTK crashing or hanging on the file, ...
    """
    path = Path(path)
    try:
        grid = read_grid(path)
        return grid_to_mesh(grid, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                            hex_tets=hex_tets, source=str(path))
    except MemoryError:
        raise MeshError(f"{path}: not enough memory to read this mesh") from None
