"""Mesh files read with numpy and the standard library alone (the reader inside Blender).

Blender bundles numpy but not pyvista or VTK, so the add-on reads the three
formats an artist is most likely to hold with this module:

- XML ``.vtu`` (``UnstructuredGrid``): ascii, inline base64 binary and
  appended data (raw or base64), uncompressed or zlib / lzma compressed,
  UInt32 or UInt64 headers, either byte order, any number of pieces;
- legacy ``.vtk`` ``UNSTRUCTURED_GRID``, ASCII or BINARY, versions 2.0 to 5.1
  (the 5.1 ``OFFSETS`` / ``CONNECTIVITY`` cell layout included);
- PLOT3D grid + solution pairs, through `bivar.io.readers.read_plot3d`
  (numpy only as well).

After parsing, the cells go the same way as in the pyvista reader
(`bivar.io.readers.read_mesh`): 3D linear cells split into conforming
tetrahedra by `bivar.core.tetrahedralize`, quadratic 3D cells reduced to
their corners, other cells dropped with a note, cell data averaged to
points, unused points dropped, then `bivar.core.mesh.build_mesh`. On the
sample files both readers give identical points, tets and scalars
(``tests/io/test_native_readers.py``).

Anything the module cannot read (a LZ4-compressed file, polyhedron cells,
another dataset type) is a `MeshError` that says what and where.
"""
from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from ..core.mesh import TetMesh, build_mesh, compact_points
# numpy-only helpers of the pyvista reader (it imports pyvista inside its functions only).
from .readers import (_INTERNAL_ARRAYS, _describe, _select, gather_cell_blocks, read_plot3d,
                      split_cell_blocks)

__all__ = ["read_native", "read_vtu", "read_legacy_vtk", "read_plot3d", "scan_arrays",
           "RawGrid", "grid_to_mesh", "PLOT3D_SUFFIXES", "guess_plot3d_solution"]

#: File name endings taken as a PLOT3D grid by `read_native`.
PLOT3D_SUFFIXES = (".bin", ".xyz", ".x", ".g", ".grd", ".p3d")

# Names of the cell types a note or an error may mention (vtkCellType.h).
_CELL_NAMES = {1: "VERTEX", 2: "POLY_VERTEX", 3: "LINE", 4: "POLY_LINE", 5: "TRIANGLE",
               6: "TRIANGLE_STRIP", 7: "POLYGON", 8: "PIXEL", 9: "QUAD", 10: "TETRA", 11: "VOXEL",
               12: "HEXAHEDRON", 13: "WEDGE", 14: "PYRAMID", 15: "PENTAGONAL_PRISM",
               16: "HEXAGONAL_PRISM", 21: "QUADRATIC_EDGE", 22: "QUADRATIC_TRIANGLE",
               23: "QUADRATIC_QUAD", 24: "QUADRATIC_TETRA", 25: "QUADRATIC_HEXAHEDRON",
               26: "QUADRATIC_WEDGE", 27: "QUADRATIC_PYRAMID", 28: "BIQUADRATIC_QUAD",
               29: "TRIQUADRATIC_HEXAHEDRON", 42: "POLYHEDRON"}
# 3D cell types that bivar cannot use (so the error says "no supported 3D cells", not "2D-only").
_OTHER_3D = {15, 16, 42, 32, 33, 34, 48, 49, 50, 51, 67, 68, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80}


def _progress_stub(_fraction: float) -> None:
    return None


@dataclass
class RawGrid:
    """An unstructured grid as a file holds it, before any conversion.

    Attributes
    ----------
    points : (n, 3) float array
    types : (c,) int64 VTK cell type ids
    offsets : (c + 1,) int64, cell k uses ``conn[offsets[k]:offsets[k + 1]]``
    conn : int64 point indices
    point_arrays, cell_arrays : dict name -> (n,) or (n, k) array
    active : name of the active point (or cell) scalars, or None
    notes : list of str
    """

    points: np.ndarray
    types: np.ndarray
    offsets: np.ndarray
    conn: np.ndarray
    point_arrays: dict = field(default_factory=dict)
    cell_arrays: dict = field(default_factory=dict)
    active: str | None = None
    notes: list = field(default_factory=list)


# ==========================================================================
# XML .vtu
# ==========================================================================

_XML_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4",
              "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8"}


class _VtuData:
    """Decodes the DataArrays of one .vtu file (header, byte order, compressor, appended block)."""

    def __init__(self, root, appended: bytes | None, appended_encoding: str, where: str):
        self.where = where
        order = root.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            raise MeshError(f"{where}unknown byte_order {order!r}")
        self.endian = "<" if order == "LittleEndian" else ">"
        header = root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise MeshError(f"{where}unknown header_type {header!r} (UInt32 or UInt64 expected)")
        self.header = np.dtype(self.endian + _XML_TYPES[header])
        compressor = root.get("compressor", "")
        if compressor in ("", None):
            self.decompress = None
        elif compressor == "vtkZLibDataCompressor":
            self.decompress = zlib.decompress
        elif compressor == "vtkLZMADataCompressor":
            import lzma
            self.decompress = lzma.decompress
        elif compressor == "vtkLZ4DataCompressor":
            raise MeshError(f"{where}LZ4-compressed .vtu files need the 'lz4' package, which Blender "
                            "does not bundle; re-save the file with zlib compression or none "
                            "(or read it with the bivar command line, which uses VTK)")
        else:
            raise MeshError(f"{where}unknown compressor {compressor!r}")
        self.appended = appended
        self.appended_encoding = appended_encoding

    # -- binary blocks ---------------------------------------------------------
    def _blocks(self, read, dtype, label):
        """Data of one array from `read(offset, nbytes) -> bytes` (header first)."""
        hb = self.header.itemsize
        if self.decompress is None:
            nbytes = int(np.frombuffer(read(0, hb), self.header)[0])
            return read(hb, nbytes)
        head = np.frombuffer(read(0, 3 * hb), self.header)
        nblocks, block, last = (int(x) for x in head)
        sizes = np.frombuffer(read(3 * hb, nblocks * hb), self.header).astype(np.int64)
        start = (3 + nblocks) * hb
        parts = []
        pos = start
        for k, size in enumerate(sizes.tolist()):
            chunk = read(pos, size)
            pos += size
            try:
                parts.append(self.decompress(chunk))
            except Exception as exc:
                raise MeshError(f"{self.where}DataArray {label!r}: compressed block {k} is corrupt "
                                f"({exc})") from None
        data = b"".join(parts)
        expect = block * (nblocks - 1) + (last if last else block) if nblocks else 0
        if len(data) != expect:
            raise MeshError(f"{self.where}DataArray {label!r}: decompressed {len(data)} bytes, the "
                            f"header says {expect}")
        return data

    def _inline_reader(self, text: str, label: str):
        """A `read(offset, nbytes)` over the base64 text of one array.

        VTK encodes the header and the data as two base64 streams; some writers
        encode both as one. With two streams the header's last quad is padded
        with '=' (unless its length is a multiple of 3, where both read alike).
        Only as many characters as the header announces are decoded, so an
        appended base64 block can be read from an offset to its end.
        """
        text = "".join(text.split())
        hb = self.header.itemsize

        def decode(s):
            try:
                return base64.b64decode(s, validate=True)
            except Exception:
                raise MeshError(f"{self.where}DataArray {label!r}: invalid base64 data") from None

        def quads(nbytes):
            return 4 * -(-nbytes // 3)

        if self.decompress is None:
            head_bytes = hb
        else:
            first = decode(text[:quads(3 * hb)])[:3 * hb]
            if len(first) < 3 * hb:
                raise MeshError(f"{self.where}DataArray {label!r}: truncated header")
            head_bytes = (3 + int(np.frombuffer(first, self.header)[0])) * hb
        head_chars = quads(head_bytes)
        head = decode(text[:head_chars])[:head_bytes]
        if len(head) < head_bytes:
            raise MeshError(f"{self.where}DataArray {label!r}: truncated header")
        words = np.frombuffer(head, self.header).astype(np.int64)
        data_bytes = int(words[0]) if self.decompress is None else int(words[3:].sum())
        if "=" in text[:head_chars]:
            blob = head + decode(text[head_chars:head_chars + quads(data_bytes)])
        else:
            blob = decode(text[:quads(head_bytes + data_bytes)])
        return self._bounded(blob, label)

    def _bounded(self, blob, label, base: int = 0):
        def read(offset, nbytes):
            a = base + offset
            if nbytes < 0 or a + nbytes > len(blob):
                raise MeshError(f"{self.where}DataArray {label!r}: data ends early "
                                f"(needs {nbytes} bytes at {a}, has {len(blob)})")
            return blob[a:a + nbytes]
        return read

    def array(self, node, expect_tuples: int | None = None) -> np.ndarray:
        label = node.get("Name", "?")
        kind = node.get("type")
        if kind not in _XML_TYPES:
            raise MeshError(f"{self.where}DataArray {label!r} has type {kind!r}, which bivar cannot "
                            f"read (numeric types: {', '.join(_XML_TYPES)})")
        dtype = np.dtype(self.endian + _XML_TYPES[kind])
        ncomp = int(node.get("NumberOfComponents", "1"))
        fmt = node.get("format", "ascii")
        if fmt == "ascii":
            text = node.text or ""
            values = np.array(text.split(), dtype=dtype.newbyteorder("=")) if kind.startswith(("Int", "UInt")) \
                else np.array(text.split(), dtype=np.float64).astype(dtype.newbyteorder("="))
        elif fmt == "binary":
            data = self._blocks(self._inline_reader(node.text or "", label), dtype, label)
            values = self._from_bytes(data, dtype, label)
        elif fmt == "appended":
            if self.appended is None:
                raise MeshError(f"{self.where}DataArray {label!r} is appended but the file has no "
                                "AppendedData section")
            offset = int(node.get("offset", "0"))
            if self.appended_encoding == "raw":
                read = self._bounded(self.appended, label, base=offset)
            else:
                read = self._appended_base64(offset, label)
            values = self._from_bytes(self._blocks(read, dtype, label), dtype, label)
        else:
            raise MeshError(f"{self.where}DataArray {label!r}: unknown format {fmt!r}")
        if ncomp > 1:
            if values.size % ncomp:
                raise MeshError(f"{self.where}DataArray {label!r}: {values.size} values are not a "
                                f"multiple of NumberOfComponents={ncomp}")
            values = values.reshape(-1, ncomp)
        if expect_tuples is not None and len(values) != expect_tuples:
            raise MeshError(f"{self.where}DataArray {label!r} has {len(values)} tuples, expected "
                            f"{expect_tuples}")
        return values

    def _appended_base64(self, offset, label):
        # Each appended array is its own base64 stream (header and data may again be separate).
        return self._inline_reader(self.appended[offset:].decode("ascii", "replace"), label)

    def _from_bytes(self, data, dtype, label):
        if len(data) % dtype.itemsize:
            raise MeshError(f"{self.where}DataArray {label!r}: {len(data)} bytes are not a whole "
                            f"number of {dtype.name} values")
        return np.frombuffer(data, dtype).astype(dtype.newbyteorder("="))


def _split_appended(raw: bytes, where: str):
    """Cut the (non-XML) AppendedData payload out of the file so ElementTree can parse the rest."""
    start = raw.find(b"<AppendedData")
    if start < 0:
        return raw, None, "raw"
    tag_end = raw.find(b">", start)
    underscore = raw.find(b"_", tag_end)
    stop = raw.rfind(b"</AppendedData>")
    if tag_end < 0 or underscore < 0 or stop < underscore:
        raise MeshError(f"{where}malformed AppendedData section")
    match = re.search(rb'encoding\s*=\s*"([^"]*)"', raw[start:tag_end])
    encoding = match.group(1).decode() if match else "raw"
    if encoding not in ("raw", "base64"):
        raise MeshError(f"{where}unknown AppendedData encoding {encoding!r}")
    payload = raw[underscore + 1:stop]
    if encoding == "raw":
        # The payload may end with whitespace before the closing tag; the headers know the sizes.
        pass
    else:
        payload = b"".join(payload.split())
    xml = raw[:tag_end + 1] + b"</AppendedData>" + raw[stop + len(b"</AppendedData>"):]
    return xml, payload, encoding


def _parse_vtu(path: Path, progress=_progress_stub) -> RawGrid:
    where = f"{path}: "
    raw = path.read_bytes()
    xml, appended, encoding = _split_appended(raw, where)
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise MeshError(f"{where}not a valid XML VTK file ({exc})") from None
    if root.tag != "VTKFile":
        raise MeshError(f"{where}not a VTK XML file (root element {root.tag!r})")
    kind = root.get("type")
    if kind != "UnstructuredGrid":
        raise MeshError(f"{where}VTK XML type {kind!r} is not read inside Blender; bivar's native "
                        "reader takes UnstructuredGrid (.vtu) files")
    data = _VtuData(root, appended, encoding, where)
    grid = root.find("UnstructuredGrid")
    pieces = grid.findall("Piece") if grid is not None else []
    if not pieces:
        raise MeshError(f"{where}the UnstructuredGrid has no Piece")
    pts_all, types_all, off_all, conn_all = [], [], [], []
    parrays: dict = {}
    carrays: dict = {}
    active = None
    n_base = 0
    c_base = 0
    for index, piece in enumerate(pieces):
        n = int(piece.get("NumberOfPoints", "0"))
        c = int(piece.get("NumberOfCells", "0"))
        pnode = piece.find("Points/DataArray")
        if n and pnode is None:
            raise MeshError(f"{where}piece {index} has no Points")
        points = data.array(pnode, n).reshape(n, -1) if n else np.zeros((0, 3))
        if points.shape[1] != 3:
            raise MeshError(f"{where}Points must have 3 components, got {points.shape[1]}")
        cells = {a.get("Name"): a for a in piece.findall("Cells/DataArray")}
        if c:
            for name in ("connectivity", "offsets", "types"):
                if name not in cells:
                    raise MeshError(f"{where}piece {index}: Cells has no {name!r} array")
            if "faces" in cells:
                raise MeshError(f"{where}polyhedron cells (a 'faces' array) are not supported")
            conn = data.array(cells["connectivity"]).astype(np.int64).ravel()
            ends = data.array(cells["offsets"], c).astype(np.int64).ravel()
            types = data.array(cells["types"], c).astype(np.int64).ravel()
        else:
            conn, ends, types = (np.zeros(0, np.int64),) * 3
        offsets = np.concatenate([[0], ends])
        if np.any(np.diff(offsets) < 0) or (len(offsets) > 1 and offsets[-1] > len(conn)):
            raise MeshError(f"{where}piece {index}: cell offsets are not increasing or run past "
                            f"the {len(conn)} connectivity entries")
        pts_all.append(points)
        types_all.append(types)
        off_all.append(offsets[:-1] + c_base)
        conn_all.append(conn + n_base)
        c_base += len(conn)
        for section, store, count in (("PointData", parrays, n), ("CellData", carrays, c)):
            sec = piece.find(section)
            if sec is None:
                continue
            if section == "PointData" and active is None:
                active = sec.get("Scalars")
            for arr in sec.findall("DataArray"):
                name = arr.get("Name")
                if arr.get("type") == "String" or name is None:
                    continue
                store.setdefault(name, []).append(data.array(arr, count))
        n_base += n
        progress(0.8 * (index + 1) / len(pieces))
    nparts = len(pieces)

    def merge(store):
        return {k: (np.concatenate(v) if len(v) > 1 else v[0]) for k, v in store.items() if len(v) == nparts}

    offsets = np.concatenate(off_all + [[c_base]]).astype(np.int64)
    notes = [f"read {path.name}"] + ([f"{nparts} pieces appended into one grid"] if nparts > 1 else [])
    return RawGrid(np.concatenate(pts_all), np.concatenate(types_all), offsets,
                   np.concatenate(conn_all), merge(parrays), merge(carrays), active, notes)


# ==========================================================================
# Legacy .vtk
# ==========================================================================

_LEGACY_TYPES = {"bit": None, "unsigned_char": "u1", "char": "i1", "unsigned_short": "u2",
                 "short": "i2", "unsigned_int": "u4", "int": "i4", "unsigned_long": "u8",
                 "long": "i8", "float": "f4", "double": "f8", "vtktypeint64": "i8",
                 "vtktypeuint64": "u8", "vtkidtype": "i8", "vtktypeint32": "i4",
                 "vtktypeuint32": "u4", "vtktypeint8": "i1", "vtktypeuint8": "u1",
                 "vtktypeint16": "i2", "vtktypeuint16": "u2", "vtktypefloat32": "f4",
                 "vtktypefloat64": "f8"}


def _decode_name(name: str) -> str:
    """Legacy files write special characters of names as %XX."""
    return re.sub(r"%([0-9A-Fa-f]{2})", lambda m: chr(int(m.group(1), 16)), name)


class _LegacyStream:
    """Keyword lines and data blocks of a legacy VTK file (ASCII or BINARY)."""

    def __init__(self, buf: bytes, binary: bool, pos: int, where: str):
        self.buf, self.binary, self.pos, self.where = buf, binary, pos, where

    def line(self) -> str | None:
        """The next non-empty line, stripped; None at the end of the file."""
        buf = self.buf
        while self.pos < len(buf):
            end = buf.find(b"\n", self.pos)
            end = len(buf) if end < 0 else end
            text = buf[self.pos:end].strip()
            self.pos = end + 1
            if text:
                try:
                    return text.decode("ascii")
                except UnicodeDecodeError:
                    raise MeshError(f"{self.where}expected a keyword line at byte {self.pos}, "
                                    "found binary data (is the file truncated or the header wrong?)") from None
        return None

    def peek(self) -> str | None:
        """The next line without moving on (None at the end or where binary data follows)."""
        saved = self.pos
        try:
            return self.line()
        except MeshError:
            return None
        finally:
            self.pos = saved

    def values(self, count: int, type_name: str, what: str) -> np.ndarray:
        type_name = type_name.lower()
        if type_name not in _LEGACY_TYPES:
            raise MeshError(f"{self.where}{what}: unknown data type {type_name!r}")
        code = _LEGACY_TYPES[type_name]
        if code is None:
            raise MeshError(f"{self.where}{what}: 'bit' arrays are not supported")
        if self.binary:
            dtype = np.dtype(">" + code)  # legacy binary is always big-endian
            nbytes = count * dtype.itemsize
            if self.pos + nbytes > len(self.buf):
                raise MeshError(f"{self.where}{what}: file ends early (needs {nbytes} bytes at "
                                f"{self.pos}, the file has {len(self.buf)})")
            out = np.frombuffer(self.buf, dtype, count=count, offset=self.pos).astype(dtype.newbyteorder("="))
            self.pos += nbytes
            # Writers end a binary block with a newline; skip it (not the next line's text).
            if self.buf[self.pos:self.pos + 1] == b"\n":
                self.pos += 1
            return out
        return self._ascii(count, np.dtype(code), what)

    def _ascii(self, count, dtype, what):
        """`count` numbers from the text at the cursor, read in growing slabs of whole lines."""
        buf = self.buf
        tokens = []
        have, pos, slab = 0, self.pos, 1 << 16
        while have < count:
            if pos >= len(buf):
                raise MeshError(f"{self.where}{what}: file ends after {have} of {count} values")
            end = buf.find(b"\n", pos + slab) if slab else buf.find(b"\n", pos)
            end = len(buf) if end < 0 else end
            part = buf[pos:end].split()
            if have + len(part) <= count:
                tokens.extend(part)
                have += len(part)
                pos = end + 1
                slab = slab * 2 if slab else 0
            elif slab:
                slab //= 8  # overshot into the next keyword: close in line by line
            else:
                raise MeshError(f"{self.where}{what}: expected {count} values, but a line holds "
                                f"more than the {count - have} still missing")
        self.pos = pos
        try:
            if dtype.kind == "f":
                return np.array(tokens, dtype=np.float64).astype(dtype)
            return np.array(tokens, dtype=np.int64).astype(dtype)
        except ValueError as exc:
            raise MeshError(f"{self.where}{what}: not a number ({exc})") from None


def _skip_metadata(stream: _LegacyStream, seen: bool = False) -> None:
    """Skip an optional METADATA block (5.x files), which ends at an empty line."""
    if not seen:
        if stream.peek() != "METADATA":
            return
        stream.line()
    buf = stream.buf
    while stream.pos < len(buf):
        end = buf.find(b"\n", stream.pos)
        end = len(buf) if end < 0 else end
        text = buf[stream.pos:end].strip()
        stream.pos = end + 1
        if not text:
            return


def _read_field(stream, words, count, where, store):
    """A FIELD block: ``FIELD name n`` then ``name ncomp ntuples type`` + data for each array."""
    try:
        n_arrays = int(words[2])
    except (IndexError, ValueError):
        raise MeshError(f"{where}malformed FIELD line {' '.join(words)!r}") from None
    for _ in range(n_arrays):
        head = (stream.line() or "").split()
        if len(head) >= 1 and head[0] == "NULL_ARRAY":
            continue
        if len(head) != 4:
            raise MeshError(f"{where}malformed FIELD array line {' '.join(head)!r}")
        name, ncomp, ntup, kind = _decode_name(head[0]), int(head[1]), int(head[2]), head[3]
        if kind.lower() == "string":
            raise MeshError(f"{where}FIELD array {name!r} holds strings, which are not supported")
        vals = stream.values(ncomp * ntup, kind, f"FIELD array {name!r}")
        _skip_metadata(stream)
        if store is not None and (count is None or ntup == count):
            store[name] = vals.reshape(ntup, ncomp) if ncomp > 1 else vals


def _parse_legacy(path: Path, progress=_progress_stub) -> RawGrid:
    where = f"{path}: "
    buf = path.read_bytes()
    first = buf.split(b"\n", 1)[0]
    match = re.match(rb"#\s*vtk DataFile Version\s+(\d+)\.(\d+)", first)
    if not match:
        raise MeshError(f"{where}not a legacy VTK file (the first line is not '# vtk DataFile Version x.y')")
    version = (int(match.group(1)), int(match.group(2)))
    lines = buf.split(b"\n", 3)
    if len(lines) < 4:
        raise MeshError(f"{where}legacy VTK header is incomplete")
    fmt = lines[2].strip().upper()
    if fmt not in (b"ASCII", b"BINARY"):
        raise MeshError(f"{where}third line must be ASCII or BINARY, got {lines[2].strip()[:40]!r}")
    pos = len(lines[0]) + len(lines[1]) + len(lines[2]) + 3
    stream = _LegacyStream(buf, fmt == b"BINARY", pos, where)
    head = (stream.line() or "").split()
    if len(head) != 2 or head[0].upper() != "DATASET":
        raise MeshError(f"{where}expected a DATASET line, got {' '.join(head)!r}")
    if head[1].upper() != "UNSTRUCTURED_GRID":
        raise MeshError(f"{where}dataset {head[1]!r} is not read inside Blender; bivar's native "
                        "reader takes UNSTRUCTURED_GRID legacy files")
    points = conn = offsets = types = None
    parrays: dict = {}
    carrays: dict = {}
    active = None
    section = None  # "point" or "cell"
    n_points = n_cells = None
    while True:
        text = stream.line()
        if text is None:
            break
        words = text.split()
        key = words[0].upper()
        if key == "FIELD":
            store = {"point": parrays, "cell": carrays}.get(section)
            _read_field(stream, words, {"point": n_points, "cell": n_cells}.get(section), where, store)
        elif key == "POINTS":
            n_points = int(words[1])
            points = stream.values(3 * n_points, words[2], "POINTS").reshape(n_points, 3)
            _skip_metadata(stream)
            progress(0.3)
        elif key == "CELLS":
            a, b = int(words[1]), int(words[2])
            if version >= (5, 0):
                off_head = (stream.line() or "").split()
                if not off_head or off_head[0].upper() != "OFFSETS":
                    raise MeshError(f"{where}version {version[0]}.{version[1]} CELLS must be followed "
                                    "by OFFSETS")
                offsets = stream.values(a, off_head[1], "OFFSETS").astype(np.int64)
                _skip_metadata(stream)
                conn_head = (stream.line() or "").split()
                if not conn_head or conn_head[0].upper() != "CONNECTIVITY":
                    raise MeshError(f"{where}OFFSETS must be followed by CONNECTIVITY")
                conn = stream.values(b, conn_head[1], "CONNECTIVITY").astype(np.int64)
                _skip_metadata(stream)
                n_cells = a - 1
            else:
                flat = stream.values(b, "int", "CELLS").astype(np.int64)
                offsets, conn = _unpack_cells(flat, a, where)
                n_cells = a
            progress(0.6)
        elif key == "CELL_TYPES":
            count = int(words[1])
            types = stream.values(count, "int", "CELL_TYPES").astype(np.int64)
            _skip_metadata(stream)
        elif key == "POINT_DATA":
            section, n_points_data = "point", int(words[1])
            if n_points is not None and n_points_data != n_points:
                raise MeshError(f"{where}POINT_DATA {n_points_data} does not match POINTS {n_points}")
        elif key == "CELL_DATA":
            section = "cell"
            if n_cells is not None and int(words[1]) != n_cells:
                raise MeshError(f"{where}CELL_DATA {words[1]} does not match the {n_cells} cells")
        elif key in ("SCALARS", "VECTORS", "NORMALS", "TENSORS", "TEXTURE_COORDINATES",
                     "COLOR_SCALARS", "GLOBAL_IDS", "PEDIGREE_IDS"):
            if section is None:
                raise MeshError(f"{where}{key} before POINT_DATA or CELL_DATA")
            count = n_points if section == "point" else n_cells
            name = _decode_name(words[1])
            if key == "SCALARS":
                ncomp = int(words[3]) if len(words) > 3 else 1
                kind = words[2]
                nxt = stream.peek() or ""
                if nxt.upper().startswith("LOOKUP_TABLE"):
                    stream.line()
            elif key == "COLOR_SCALARS":
                ncomp, kind = int(words[2]), ("unsigned_char" if stream.binary else "float")
            elif key == "TEXTURE_COORDINATES":
                ncomp, kind = int(words[2]), words[3]
            elif key == "TENSORS":
                ncomp, kind = 9, words[2]
            elif key in ("GLOBAL_IDS", "PEDIGREE_IDS"):
                ncomp, kind = 1, words[2]
            else:
                ncomp, kind = 3, words[2]
            vals = stream.values(count * ncomp, kind, f"{key} {name!r}")
            _skip_metadata(stream)
            if key == "COLOR_SCALARS" and stream.binary:
                vals = vals / 255.0
            store = parrays if section == "point" else carrays
            store[name] = vals.reshape(count, ncomp) if ncomp > 1 else vals
            if key == "SCALARS" and section == "point" and active is None:
                active = name
        elif key == "LOOKUP_TABLE":
            size = int(words[2])
            stream.values(4 * size, "unsigned_char" if stream.binary else "float", "LOOKUP_TABLE")
        elif key == "METADATA":
            _skip_metadata(stream, seen=True)
        else:
            raise MeshError(f"{where}unexpected keyword {words[0]!r} (at byte {stream.pos})")
    if points is None:
        raise MeshError(f"{where}no POINTS section")
    if conn is None or types is None:
        raise MeshError(f"{where}no CELLS / CELL_TYPES section")
    if len(types) != len(offsets) - 1:
        raise MeshError(f"{where}CELL_TYPES has {len(types)} entries for {len(offsets) - 1} cells")
    progress(0.8)
    return RawGrid(points, types, offsets, conn, parrays, carrays, active,
                   [f"read {path.name} (legacy VTK {version[0]}.{version[1]}, "
                    f"{'binary' if stream.binary else 'ASCII'})"])


def _unpack_cells(flat: np.ndarray, n_cells: int, where: str):
    """Legacy ``n id0 id1 ...`` cell records into offsets (n_cells + 1) and connectivity."""
    if n_cells == 0:
        return np.zeros(1, np.int64), np.zeros(0, np.int64)
    k = int(flat[0])
    if k > 0 and len(flat) == n_cells * (k + 1) and np.all(flat[::k + 1] == k):
        conn = flat.reshape(n_cells, k + 1)[:, 1:].ravel()
        return np.arange(n_cells + 1, dtype=np.int64) * k, conn
    starts = np.empty(n_cells, np.int64)
    pos = 0
    values = flat.tolist()
    total = len(values)
    for c in range(n_cells):  # mixed cell sizes: one record after another
        if pos >= total:
            raise MeshError(f"{where}CELLS ends after {c} of {n_cells} cells")
        starts[c] = pos
        pos += values[pos] + 1
    if pos != total:
        raise MeshError(f"{where}CELLS size {total} does not match its {n_cells} cell records")
    sizes = flat[starts]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    keep = np.ones(total, bool)
    keep[starts] = False
    return offsets, flat[keep]


# ==========================================================================
# Grid -> TetMesh (the steps of readers.read_mesh, without VTK)
# ==========================================================================

def _type_list(d: dict) -> str:
    return ", ".join(f"{c} {_CELL_NAMES.get(t, t)}" for t, c in d.items())


def grid_to_mesh(grid: RawGrid, *, scalar: str | None = None, gmag: str | None = None,
                 drop_nonfinite: bool = False, hex_tets: int = 6, source: str = "",
                 progress=_progress_stub) -> TetMesh:
    """Tetrahedralize a `RawGrid` and build the `TetMesh` (see `read_native`)."""
    where = f"{source}: " if source else ""
    points = np.asarray(grid.points, dtype=np.float64)
    n = len(points)
    types, offsets, conn = grid.types, grid.offsets, grid.conn
    notes = list(grid.notes)
    if n == 0 or len(types) == 0:
        raise MeshError(f"{where}empty mesh: {n} points and {len(types)} cells")
    blocks, dropped = gather_cell_blocks(types, offsets, conn, where, notes)
    if not blocks:
        if not any(t in _OTHER_3D for t in dropped):
            raise MeshError(f"{where}2D-only mesh: no 3D cells to render (found {_type_list(dropped)})")
        raise MeshError(f"{where}no supported 3D cells (found {_type_list(dropped)}); bivar reads "
                        "tetrahedra, hexahedra, voxels, wedges, pyramids and quadratic versions of them")
    if dropped:
        notes.append(f"dropped {sum(dropped.values())} cells that are not linear 3D cells "
                     f"({_type_list(dropped)})")
    tets = split_cell_blocks(blocks, points, hex_tets, notes, where)
    progress(0.85)

    point_arrays, cell_arrays = grid.point_arrays, grid.cell_arrays
    listing = f"point arrays {_describe(point_arrays)}; cell arrays {_describe(cell_arrays)}"

    def cell_to_point(values):
        num, den = np.zeros(n), np.zeros(n)
        for cells, ids, _ in blocks:
            idx = cells.ravel()
            num += np.bincount(idx, weights=np.repeat(values[ids], cells.shape[1]), minlength=n)
            den += np.bincount(idx, minlength=n)
        return np.divide(num, den, out=np.full(n, np.nan), where=den > 0)

    def pick(request, role):
        base = request if request in point_arrays or request in cell_arrays else request.rsplit(":", 1)[0]
        if base in point_arrays:
            return _select(point_arrays, request, role, where, listing)
        if base in cell_arrays:
            vals, label = _select(cell_arrays, request, role, where, listing)
            notes.append(f"cell array {label!r} averaged to points (mean of incident cells)")
            return cell_to_point(vals), label
        return _select({}, request, role, where, listing)

    active = grid.active
    if scalar is None:
        def scalar_like(name):
            v = np.asarray(point_arrays.get(name, cell_arrays.get(name)))
            return v.dtype.kind in "fiub" and (v.ndim == 1 or (v.ndim == 2 and v.shape[1] == 1))

        names = [a for a in (active,) if a and (a in point_arrays or a in cell_arrays)] + \
            [k for k in point_arrays if k not in _INTERNAL_ARRAYS] + \
            [k for k in cell_arrays if k not in _INTERNAL_ARRAYS]
        if not names:
            raise MeshError(f"{where}the file has no point or cell array to use as the scalar")
        candidates = [k for k in names if scalar_like(k)]
        scalar = candidates[0] if candidates else names[0]
        notes.append(f"scalar {scalar!r} chosen by default "
                     f"({'the active scalars' if scalar == active else 'the first array'})")
    s, s_name = pick(scalar, "scalar")
    g, g_name = (None, None) if gmag is None else pick(gmag, "gradient magnitude")
    keep, tets = compact_points(n, tets)
    if len(keep) < n:
        notes.append(f"dropped {n - len(keep)} points used by no 3D cell")
    mesh = build_mesh(points[keep], tets, s[keep], scalar_name=s_name,
                      gmag=None if g is None else g[keep], gmag_name=g_name, notes=notes,
                      drop_nonfinite=drop_nonfinite, source=source or None)
    progress(1.0)
    return mesh


# ==========================================================================
# Entry points
# ==========================================================================

def _check_file(path: Path) -> None:
    if not path.exists():
        raise MeshError(f"{path}: file not found")
    if path.is_dir():
        raise MeshError(f"{path}: is a directory, not a mesh file")


def _parse(path: Path, progress=_progress_stub) -> RawGrid:
    _check_file(path)
    suffix = path.suffix.lower()
    with open(path, "rb") as handle:
        start = handle.read(256)
    if start.lstrip().startswith(b"<"):
        return _parse_vtu(path, progress)
    if start.startswith(b"# vtk DataFile") or start.startswith(b"# vtk"):
        return _parse_legacy(path, progress)
    if suffix in (".vtu", ".vtk"):
        raise MeshError(f"{path}: neither an XML VTK file nor a legacy VTK file "
                        f"(starts with {start[:24]!r})")
    raise MeshError(f"{path}: unknown mesh format {suffix!r}; inside Blender bivar reads .vtu, "
                    "legacy .vtk and PLOT3D grid + solution pairs (other formats such as Exodus or "
                    "Gmsh .msh need VTK / meshio: convert them with the bivar command line)")


def read_vtu(path, **kwargs) -> TetMesh:
    """Read an XML ``.vtu`` file (see `read_native` for the keyword arguments)."""
    return read_native(path, **kwargs)


def read_legacy_vtk(path, **kwargs) -> TetMesh:
    """Read a legacy ``.vtk`` UNSTRUCTURED_GRID file (see `read_native`)."""
    return read_native(path, **kwargs)


def guess_plot3d_solution(xyz) -> Path | None:
    """The solution file that usually goes with a PLOT3D grid file, if it exists.

    ``bluntfinxyz.bin`` -> ``bluntfinq.bin``, ``case.xyz`` / ``case.x`` / ``case.g`` -> ``case.q``.
    """
    xyz = Path(xyz)
    candidates = []
    stem, suffix = xyz.stem, xyz.suffix
    if "xyz" in stem:
        candidates.append(xyz.with_name(stem.replace("xyz", "q") + suffix))
    if suffix.lower() in (".xyz", ".x", ".g", ".grd"):
        candidates.append(xyz.with_suffix(".q"))
    for c in candidates:
        if c.exists() and c != xyz:
            return c
    return None


def read_native(path, *, scalar: str | None = None, gmag: str | None = None, q=None,
                drop_nonfinite: bool = False, hex_tets: int = 6, progress=None) -> TetMesh:
    """Read a mesh file into a `TetMesh` with numpy only.

    Parameters
    ----------
    path : str or path-like
        ``.vtu`` (XML UnstructuredGrid), legacy ``.vtk`` UNSTRUCTURED_GRID, or a
        PLOT3D grid file (then `q` names the solution file).
    scalar, gmag : str, optional
        As in `bivar.io.readers.read_mesh` (``"Name"``, ``"Name:k"``,
        ``"Name:magnitude"``). For PLOT3D the default scalar is Density.
    q : str or path-like, optional
        PLOT3D solution file. Default: `guess_plot3d_solution`.
    drop_nonfinite : bool
    hex_tets : {6, 5}
    progress : callable(float), optional
        Called with fractions 0..1 as the work goes on.

    Returns
    -------
    TetMesh

    Raises
    ------
    MeshError
        Unreadable, truncated or unsupported files, with the file name and the reason.

    Examples
    --------
    >>> mesh = read_native("samples/lox_post/post.vtk")
    >>> mesh.n_tets
    8750
    """
    path = Path(path)
    progress = progress or _progress_stub
    if q is not None or (path.suffix.lower() in PLOT3D_SUFFIXES and not _looks_like_vtk(path)):
        _check_file(path)
        q_path = Path(q) if q is not None else guess_plot3d_solution(path)
        if q_path is None:
            raise MeshError(f"{path}: looks like a PLOT3D grid, but no solution (q) file was given "
                            "and none was found beside it")
        mesh = read_plot3d(path, q_path, scalar=scalar or "Density", gmag=gmag,
                           drop_nonfinite=drop_nonfinite)
        progress(1.0)
        return mesh
    grid = _parse(path, lambda f: progress(0.7 * f))
    return grid_to_mesh(grid, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                        hex_tets=hex_tets, source=str(path),
                        progress=lambda f: progress(0.7 + 0.3 * f))


def _looks_like_vtk(path: Path) -> bool:
    try:
        with open(path, "rb") as handle:
            start = handle.read(64)
    except OSError:
        return False
    return start.lstrip().startswith(b"<") or start.startswith(b"# vtk")


def scan_arrays(path, q=None) -> list:
    """Names of the arrays a file offers as scalar / gradient magnitude, for a file dialog.

    Multi-component arrays are listed as ``Name:0`` .. ``Name:k`` and
    ``Name:magnitude``. The active scalars come first.

    Returns
    -------
    list of (name, description) tuples
    """
    from .readers import PLOT3D_SCALARS
    path = Path(path)
    if path.suffix.lower() in PLOT3D_SUFFIXES and not _looks_like_vtk(path):
        out = []
        for name in PLOT3D_SCALARS:
            if name == "Momentum":
                out += [(f"Momentum:{k}", "PLOT3D momentum component") for k in range(3)]
            else:
                out.append((name, "PLOT3D"))
        return out
    grid = _parse(path)
    out = []
    for where, arrays in (("point", grid.point_arrays), ("cell", grid.cell_arrays)):
        for name, values in arrays.items():
            if name in _INTERNAL_ARRAYS:
                continue
            values = np.asarray(values)
            if values.ndim == 2 and values.shape[1] > 1:
                out += [(f"{name}:{k}", f"{where} array, component {k}") for k in range(values.shape[1])]
                out.append((f"{name}:magnitude", f"{where} array, vector length"))
            else:
                out.append((name, f"{where} array" + (" (active)" if name == grid.active else "")))
    out.sort(key=lambda item: item[0] != grid.active)
    return out
