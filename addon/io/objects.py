"""Meshes already in memory: a pyvista dataset or a meshio mesh as a `RawGrid`.

`bivar.read` takes these as well as files. Neither package is imported here:
the objects are recognised by their type's module and read through their
public attributes, and the result goes through `bivar.io.grid.grid_to_mesh`
with the same checks as a file.
"""
from __future__ import annotations

import numpy as np

from ..core.errors import MeshError
from .grid import RawGrid

#: meshio's cell type names and the VTK type ids bivar's cell tables use
#: (3D cells are kept; the others are listed so that the notes can name them).
MESHIO_VTK_TYPES = {
    "vertex": 1, "line": 3, "triangle": 5, "polygon": 7, "quad": 9,
    "tetra": 10, "hexahedron": 12, "wedge": 13, "pyramid": 14,
    "line3": 21, "triangle6": 22, "quad8": 23, "tetra10": 24, "hexahedron20": 25, "wedge15": 26,
    "pyramid13": 27,
}


def _numeric(arrays) -> dict:
    out = {}
    for name in arrays.keys():
        values = np.asarray(arrays[name])
        if values.dtype.kind in "fiub" and values.ndim in (1, 2):
            out[str(name)] = values
    return out


def is_pyvista(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "pyvista" and hasattr(obj, "cast_to_unstructured_grid")


def is_meshio(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "meshio" and hasattr(obj, "cells") and hasattr(obj, "points")


def pyvista_grid(dataset, active: str | None = None, notes=None) -> RawGrid:
    """A pyvista dataset (any kind VTK can cast to an unstructured grid) as a `RawGrid`."""
    grid = dataset if hasattr(dataset, "celltypes") else dataset.cast_to_unstructured_grid()
    if active is None:
        active = dataset.point_data.active_scalars_name or dataset.cell_data.active_scalars_name
    offsets = grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset
    return RawGrid(np.asarray(grid.points, dtype=np.float64), np.asarray(grid.celltypes).astype(np.int64),
                   np.asarray(offsets, dtype=np.int64), np.asarray(grid.cell_connectivity, dtype=np.int64),
                   _numeric(grid.point_data), _numeric(grid.cell_data), active, list(notes or []))


def meshio_grid(mesh) -> RawGrid:
    """A meshio mesh as a `RawGrid`: its cell blocks one after another, cell data concatenated likewise."""
    types, sizes, conn, notes = [], [], [], []
    for block in mesh.cells:
        data = np.asarray(block.data)
        vtk_type = MESHIO_VTK_TYPES.get(block.type)
        if vtk_type is None:
            notes.append(f"{len(data)} meshio {block.type!r} cells dropped (not a cell type bivar reads)")
            vtk_type = -1
        types.append(np.full(len(data), vtk_type, np.int64))
        sizes.append(np.full(len(data), data.shape[1] if data.ndim == 2 else 0, np.int64))
        conn.append(data.reshape(-1).astype(np.int64))
    if not types:
        raise MeshError("meshio mesh: no cells")
    types, sizes = np.concatenate(types), np.concatenate(sizes)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    cell_arrays = {}
    for name, per_block in mesh.cell_data.items():
        if len(per_block) == len(mesh.cells):
            values = np.concatenate([np.asarray(v) for v in per_block])
            cell_arrays.update(_numeric({name: values}))
    return RawGrid(np.asarray(mesh.points, dtype=np.float64), types, offsets, np.concatenate(conn),
                   _numeric(mesh.point_data), cell_arrays, None, notes)
