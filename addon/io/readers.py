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
`bivar.io.plot3d` and is re-exported here; `read_series` opens a time series
(`bivar.io.series`).
"""
from __future__ import annotations

from pathlib import Path

from ..core.errors import MeshError
from ..core.mesh import TetMesh
from .collection import NATIVE_COLLECTIONS, read_collection
from .grid import NotNative, grid_to_mesh
from .native import parse_grid
from .plot3d import PLOT3D_SCALARS, read_plot3d

__all__ = ["read_mesh", "read_grid", "read_series", "read_plot3d", "PLOT3D_SCALARS"]


def read_grid(path, *, blocks=None):
    """The `RawGrid` of any mesh file: bivar's own reader, else VTK in a child process.

    A collection (.pvtu, .pvts, .vtm, single-step .pvd) is merged by
    `bivar.io.collection`, each entry read this way (an entry only VTK reads
    goes to the child alone); `blocks` picks a multi-block's blocks by name.
    """
    path = Path(path)
    if path.suffix.lower() in NATIVE_COLLECTIONS:
        return read_collection(path, read_grid, blocks=blocks)
    try:
        return parse_grid(path, blocks=blocks)
    except NotNative:
        from .foreign import read_foreign
        return read_foreign(path)


def read_series(source, **options):
    """The `bivar.core.series.TimeSeries` of a .pvd, a numbered sequence (``flow_*.vtu``, ``flow_%04d.vtu``),
    an Exodus file's time steps, or one mesh file (one step): `bivar.io.series.open_series`.

    `options` are `read_mesh`'s (``scalar``, ``gmag``, ``drop_nonfinite``, ``hex_tets``, ``blocks``), applied
    to every step, and ``cache_size`` (steps kept in memory).
    """
    from .series import open_series
    return open_series(source, read_grid=read_grid, **options)


def read_mesh(path, *, scalar: str | None = None, gmag: str | None = None,
              drop_nonfinite: bool = False, hex_tets: int = 6, blocks=None) -> TetMesh:
    """Read a mesh file into a `TetMesh`: `read_grid`, then `bivar.io.grid.grid_to_mesh`.

    `path` is a .vtu, .vts, .vtr, .vti or legacy .vtk file (bivar's numpy
    reader), or anything else VTK / meshio read (.exo/.e, .msh, .vtm, .vtp,
    ..., read in a child process), or a collection of them: .pvtu / .pvts
    pieces, a .vtm multi-block (`blocks`: the names of the blocks to read,
    default all with 3D cells) or a .pvd of one time step, merged exactly
    (`bivar.io.collection`). A series of several steps is `read_series`'s.
    `scalar`, `gmag`, `drop_nonfinite` and `hex_tets` are those of `grid_to_mesh`.

    Raises
    ------
    MeshError
        Missing, unreadable or malformed file, no 3D cells, unknown or
        multi-component array name, non-finite values, point indices out of
        range, VTK crashing or hanging on the file, ...
    """
    path = Path(path)
    try:
        grid = read_grid(path, blocks=blocks)
        return grid_to_mesh(grid, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                            hex_tets=hex_tets, source=str(path))
    except MemoryError:
        raise MeshError(f"{path}: not enough memory to read this mesh") from None
