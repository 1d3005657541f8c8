"""Write a `RawGrid` as a VTK XML .vtu file (numpy only): what ``bivar convert`` produces.

A file only VTK reads (Exodus, Gmsh, multi-block, ...) becomes a .vtu that
bivar's own reader, and so the Blender add-on, takes: every cell and every
numeric point and cell array as the file had them (base64 binary data,
UInt64 headers, little-endian, as VTK writes it). Structured grids are
written as hexahedra.
"""
from __future__ import annotations

import base64
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .grid import VTK_HEXAHEDRON, RawGrid, structured_hexahedra
from .output import open_output

_XML_NAMES = {"i1": "Int8", "u1": "UInt8", "i2": "Int16", "u2": "UInt16", "i4": "Int32", "u4": "UInt32",
              "i8": "Int64", "u8": "UInt64", "f4": "Float32", "f8": "Float64"}


def _data_array(parent, name: str | None, values: np.ndarray) -> None:
    values = np.asarray(values)
    if values.dtype.kind == "b":
        values = values.astype(np.uint8)
    values = values.astype(values.dtype.newbyteorder("<"))
    key = values.dtype.str[1:]
    if key not in _XML_NAMES:
        values, key = values.astype("<f8"), "f8"
    node = ET.SubElement(parent, "DataArray", type=_XML_NAMES[key], format="binary")
    if name is not None:
        node.set("Name", name)
    if values.ndim == 2:
        node.set("NumberOfComponents", str(values.shape[1]))
    data = np.ascontiguousarray(values).tobytes()
    # Header and data as two base64 streams, as VTK writes them.
    node.text = (base64.b64encode(np.array([len(data)], "<u8").tobytes())
                 + base64.b64encode(data)).decode("ascii")


def write_vtu(grid: RawGrid, path) -> None:
    """Write `grid` (points, cells, point and cell arrays, active scalars) to `path`, whole or not at all
    (`bivar.io.output`)."""
    path = Path(path)
    points = np.asarray(grid.coordinates(), dtype=np.float64)
    if grid.dims is not None:
        cells = structured_hexahedra(grid.dims)
        conn, offsets = cells.ravel(), 8 * np.arange(1, len(cells) + 1)
        types = np.full(len(cells), VTK_HEXAHEDRON)
    else:
        start = np.asarray(grid.offsets, dtype=np.int64)
        # .vtu offsets are the cells' ends, counted from the first cell's start.
        conn, offsets, types = np.asarray(grid.conn)[start[0]:], start[1:] - start[0], grid.types
    root = ET.Element("VTKFile", type="UnstructuredGrid", version="1.0", byte_order="LittleEndian",
                      header_type="UInt64")
    piece = ET.SubElement(ET.SubElement(root, "UnstructuredGrid"), "Piece",
                          NumberOfPoints=str(len(points)), NumberOfCells=str(len(types)))
    point_data = ET.SubElement(piece, "PointData")
    if grid.active in grid.point_arrays:
        point_data.set("Scalars", grid.active)
    for name, values in grid.point_arrays.items():
        _data_array(point_data, name, values)
    cell_data = ET.SubElement(piece, "CellData")
    for name, values in grid.cell_arrays.items():
        _data_array(cell_data, name, values)
    _data_array(ET.SubElement(piece, "Points"), "Points", points)
    cells_node = ET.SubElement(piece, "Cells")
    _data_array(cells_node, "connectivity", np.asarray(conn, dtype=np.int64))
    _data_array(cells_node, "offsets", np.asarray(offsets, dtype=np.int64))
    _data_array(cells_node, "types", np.asarray(types, dtype=np.uint8))
    with open_output(path) as handle:
        ET.ElementTree(root).write(handle, encoding="utf-8", xml_declaration=True)
