"""VTK XML files read with numpy and the standard library: .vtu, .vts, .vtr, .vti.

Data arrays may be ascii, inline base64 binary or appended (raw or base64),
uncompressed or zlib / lzma compressed, with UInt32 or UInt64 headers, in
either byte order, over any number of pieces. LZ4 compression and the other
XML dataset types (PolyData, multi-block and parallel files) are
`NotNative`: the command line reads them through VTK in a child process.

The file is untrusted input. Every count the XML declares (points, cells,
components, extents, block sizes, offsets) is checked against the data
actually present before anything is allocated from it: an array is only
decoded from bytes the file holds, compressed blocks are inflated no
further than their header says (and the header must agree with the number
of values the array needs), and the points of a rectilinear or image grid,
which the file does not store, are made only after an array of that many
values has been read. Every failure is a `MeshError` naming the file and
the element at fault.
"""
from __future__ import annotations

import base64
import binascii
import lzma
import re
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from .grid import NotNative, RawGrid, check_dims, image_points, lattice_points, progress_stub

XML_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4",
             "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8"}
#: The XML dataset types read here, by root ``type`` attribute.
GRID_KINDS = ("UnstructuredGrid", "StructuredGrid", "RectilinearGrid", "ImageData")
# zlib cannot inflate more than ~1032 bytes per byte; a header claiming more is lying.
_ZLIB_RATIO = 1100
# No real count comes near this; larger ones overflow int64 arithmetic downstream.
_COUNT_LIMIT = 2 ** 48


# ==========================================================================
# Attributes
# ==========================================================================

def _int_attr(node, name: str, where: str, default: int | None = None, low: int = 0) -> int:
    text = node.get(name)
    if text is None:
        if default is None:
            raise MeshError(f"{where}<{node.tag}> has no {name} attribute")
        return default
    try:
        value = int(text.strip())
    except ValueError:
        raise MeshError(f"{where}<{node.tag}> {name}={text[:40]!r} is not an integer") from None
    if not low <= value <= _COUNT_LIMIT:
        raise MeshError(f"{where}<{node.tag}> {name}={value} is out of range ({low}..{_COUNT_LIMIT})")
    return value


def _numbers_attr(node, name: str, count: int, where: str, kind=float, default=None) -> list:
    text = node.get(name)
    if text is None:
        if default is None:
            raise MeshError(f"{where}<{node.tag}> has no {name} attribute")
        return list(default)
    words = text.split()
    try:
        values = [kind(w) for w in words]
    except ValueError:
        raise MeshError(f"{where}<{node.tag}> {name}={text[:60]!r} is not {count} numbers") from None
    if len(values) != count:
        raise MeshError(f"{where}<{node.tag}> {name}={text[:60]!r} is not {count} numbers")
    if kind is float and not all(np.isfinite(values)):
        raise MeshError(f"{where}<{node.tag}> {name}={text[:60]!r} holds a NaN or infinite number")
    if kind is int and not all(abs(v) <= _COUNT_LIMIT for v in values):
        raise MeshError(f"{where}<{node.tag}> {name}={text[:60]!r} is out of range")
    return values


def extent_attribute(node, name: str, where: str) -> tuple:
    e = _numbers_attr(node, name, 6, where, kind=int)
    if any(e[2 * a + 1] < e[2 * a] for a in range(3)):
        raise MeshError(f"{where}<{node.tag}> {name}={node.get(name)!r}: an upper bound is below its "
                        "lower bound")
    return tuple(e)


def extent_dims(e) -> tuple:
    return tuple(e[2 * a + 1] - e[2 * a] + 1 for a in range(3))


# ==========================================================================
# Data arrays
# ==========================================================================

class _XmlData:
    """Decodes the DataArrays of one file (header type, byte order, compressor, appended block)."""

    def __init__(self, root, appended: bytes | None, appended_encoding: str, path: Path, where: str):
        self.where = where
        order = root.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            raise MeshError(f"{where}unknown byte_order {order[:40]!r}")
        self.endian = "<" if order == "LittleEndian" else ">"
        header = root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise MeshError(f"{where}unknown header_type {header[:40]!r} (UInt32 or UInt64 expected)")
        self.header = np.dtype(self.endian + XML_TYPES[header])
        compressor = root.get("compressor", "")
        if compressor == "":
            self.inflate = None
        elif compressor == "vtkZLibDataCompressor":
            self.inflate = "zlib"
        elif compressor == "vtkLZMADataCompressor":
            self.inflate = "lzma"
        elif compressor == "vtkLZ4DataCompressor":
            raise NotNative(path, "an LZ4-compressed VTK XML file")
        else:
            raise MeshError(f"{where}unknown compressor {compressor[:40]!r}")
        self.appended = appended
        self.appended_encoding = appended_encoding

    # -- binary blocks ---------------------------------------------------------
    def _words(self, read, offset: int, count: int) -> list:
        return [int(x) for x in np.frombuffer(read(offset, count * self.header.itemsize), self.header)]

    def _inflate(self, chunk: bytes, size: int, label: str, k: int) -> bytes:
        try:
            if self.inflate == "zlib":
                unit = zlib.decompressobj()
                out = unit.decompress(chunk, size)
            else:
                unit = lzma.LZMADecompressor()
                out = unit.decompress(chunk, size)
        except (zlib.error, lzma.LZMAError, ValueError, OverflowError) as exc:
            raise MeshError(f"{self.where}DataArray {label!r}: compressed block {k} is corrupt "
                            f"({exc})") from None
        if len(out) != size:
            raise MeshError(f"{self.where}DataArray {label!r}: compressed block {k} inflates to "
                            f"{len(out)} bytes, its header says {size}")
        return out

    def _blocks(self, read, label: str, need: int | None, declared: str = "") -> bytes:
        """The data of one array from `read(offset, nbytes) -> bytes` (header first).

        `need`, when known, is the number of bytes the array must hold
        (`declared` says why); a header that says otherwise is an error
        before anything is read or inflated.
        """
        hb = self.header.itemsize
        if self.inflate is None:
            (nbytes,) = self._words(read, 0, 1)
            if need is not None and nbytes != need:
                raise MeshError(f"{self.where}DataArray {label!r} holds {nbytes} bytes, but {declared} "
                                f"need {need}")
            return read(hb, nbytes)
        nblocks, block, last = self._words(read, 0, 3)
        sizes = self._words(read, 3 * hb, nblocks)
        if nblocks and (block == 0 or last > block):
            raise MeshError(f"{self.where}DataArray {label!r}: compression header has block size "
                            f"{block} and last block {last}")
        expect = block * (nblocks - 1) + (last if last else block) if nblocks else 0
        if need is not None and expect != need:
            raise MeshError(f"{self.where}DataArray {label!r} inflates to {expect} bytes, but {declared} "
                            f"need {need}")
        packed = sum(sizes)
        if self.inflate == "zlib" and expect > _ZLIB_RATIO * packed + 1024:
            raise MeshError(f"{self.where}DataArray {label!r}: {packed} compressed bytes cannot hold "
                            f"the {expect} bytes the header claims")
        parts, pos = [], (3 + nblocks) * hb
        for k, size in enumerate(sizes):
            parts.append(self._inflate(read(pos, size), block if k < nblocks - 1 or not last else last,
                                       label, k))
            pos += size
        return b"".join(parts)

    def _decode64(self, text, label: str) -> bytes:
        try:
            return base64.b64decode(text, validate=True)
        except (binascii.Error, ValueError):
            raise MeshError(f"{self.where}DataArray {label!r}: invalid base64 data") from None

    def _inline_reader(self, text, label: str):
        """A `read(offset, nbytes)` over the base64 text of one array.

        VTK encodes the header and the data as two base64 streams; some writers
        encode both as one. With two streams the header's last quad is padded
        with '=' (unless its length is a multiple of 3, where both read alike).
        Only as many characters as the header announces are decoded, so an
        appended base64 block can be read from an offset to its end.
        """
        text = "".join(text.split()) if isinstance(text, str) else b"".join(text.split())
        hb = self.header.itemsize

        def quads(nbytes):
            return 4 * -(-nbytes // 3)

        def head_of(nbytes):
            head = self._decode64(text[:quads(nbytes)], label)[:nbytes]
            if len(head) < nbytes:
                raise MeshError(f"{self.where}DataArray {label!r}: truncated header")
            return head

        if self.inflate is None:
            head_bytes = hb
        else:
            head_bytes = (3 + int(np.frombuffer(head_of(hb), self.header)[0])) * hb
        if quads(head_bytes) > len(text):
            raise MeshError(f"{self.where}DataArray {label!r}: truncated header")
        head = head_of(head_bytes)
        words = [int(w) for w in np.frombuffer(head, self.header)]
        data_bytes = words[0] if self.inflate is None else sum(words[3:])
        head_chars = quads(head_bytes)
        pad = "=" if isinstance(text, str) else b"="
        if pad in text[:head_chars]:
            blob = head + self._decode64(text[head_chars:head_chars + quads(data_bytes)], label)
        else:
            blob = self._decode64(text[:quads(head_bytes + data_bytes)], label)
        return self._bounded(blob, label)

    def _bounded(self, blob: bytes, label: str, base: int = 0):
        def read(offset, nbytes):
            a = base + offset
            if a + nbytes > len(blob):
                raise MeshError(f"{self.where}DataArray {label!r}: data ends early "
                                f"(needs {nbytes} bytes at {a}, has {len(blob)})")
            return blob[a:a + nbytes]
        return read

    def array(self, node, tuples: int | None = None, components: int | None = None) -> np.ndarray:
        """The values of one DataArray: (tuples,) or (tuples, components).

        `tuples` and `components`, where the caller knows them, are checked
        before any data is decoded.
        """
        where = self.where
        label = (node.get("Name") or "?")[:80]
        kind = node.get("type")
        if kind not in XML_TYPES:
            raise MeshError(f"{where}DataArray {label!r} has type {str(kind)[:40]!r}, which bivar "
                            f"cannot read (numeric types: {', '.join(XML_TYPES)})")
        dtype = np.dtype(self.endian + XML_TYPES[kind])
        ncomp = _int_attr(node, "NumberOfComponents", where, default=1, low=1)
        if components is not None and ncomp != components:
            raise MeshError(f"{where}DataArray {label!r} has {ncomp} components, expected {components}")
        count = None if tuples is None else tuples * ncomp
        need = None if count is None else count * dtype.itemsize
        declared = f"{tuples} tuples of {ncomp} {kind} values"
        fmt = node.get("format", "ascii")
        if fmt == "ascii":
            values = self._ascii(node.text or "", dtype, label, count)
        elif fmt == "binary":
            data = self._blocks(self._inline_reader(node.text or "", label), label, need, declared)
            values = self._from_bytes(data, dtype, label)
        elif fmt == "appended":
            if self.appended is None:
                raise MeshError(f"{where}DataArray {label!r} is appended but the file has no "
                                "AppendedData section")
            offset = _int_attr(node, "offset", where, default=0)
            if offset >= len(self.appended):
                raise MeshError(f"{where}DataArray {label!r}: offset {offset} is past the end of the "
                                f"{len(self.appended)} appended bytes")
            if self.appended_encoding == "raw":
                read = self._bounded(self.appended, label, base=offset)
            else:
                read = self._inline_reader(self.appended[offset:], label)
            values = self._from_bytes(self._blocks(read, label, need, declared), dtype, label)
        else:
            raise MeshError(f"{where}DataArray {label!r}: unknown format {fmt[:40]!r}")
        if values.size % ncomp:
            raise MeshError(f"{where}DataArray {label!r}: {values.size} values are not a "
                            f"multiple of NumberOfComponents={ncomp}")
        if count is not None and values.size != count:
            raise MeshError(f"{where}DataArray {label!r} has {values.size // ncomp} tuples, expected "
                            f"{tuples}")
        return values.reshape(-1, ncomp) if ncomp > 1 else values

    def _ascii(self, text: str, dtype, label: str, count: int | None) -> np.ndarray:
        words = text.split()
        if count is not None and len(words) != count:
            raise MeshError(f"{self.where}DataArray {label!r} holds {len(words)} values, expected {count}")
        try:
            if dtype.kind in "iu":
                values = np.array(words, dtype=np.int64)
            else:
                values = np.array(words, dtype=np.float64)
        except (ValueError, OverflowError) as exc:
            raise MeshError(f"{self.where}DataArray {label!r}: not a number ({str(exc)[:80]})") from None
        with np.errstate(over="ignore"):  # 1e300 as Float32 is inf, which the mesh checks name
            return values.astype(dtype.newbyteorder("="))

    def _from_bytes(self, data: bytes, dtype, label: str) -> np.ndarray:
        if len(data) % dtype.itemsize:
            raise MeshError(f"{self.where}DataArray {label!r}: {len(data)} bytes are not a whole "
                            f"number of {dtype.name} values")
        return np.frombuffer(data, dtype).astype(dtype.newbyteorder("="))


# ==========================================================================
# File
# ==========================================================================

def _split_appended(raw: bytes, where: str):
    """Cut the (non-XML) AppendedData payload out of the file so ElementTree can parse the rest."""
    start = raw.find(b"<AppendedData")
    if start < 0:
        return raw, None, "raw"
    tag_end = raw.find(b">", start)
    underscore = raw.find(b"_", tag_end) if tag_end >= 0 else -1
    stop = raw.rfind(b"</AppendedData>")
    if tag_end < 0 or underscore < 0 or stop < underscore:
        raise MeshError(f"{where}malformed AppendedData section")
    match = re.search(rb'encoding\s*=\s*"([^"]*)"', raw[start:tag_end])
    encoding = match.group(1).decode("ascii", "replace") if match else "raw"
    if encoding not in ("raw", "base64"):
        raise MeshError(f"{where}unknown AppendedData encoding {encoding[:40]!r}")
    payload = raw[underscore + 1:stop]
    if encoding == "base64":
        payload = b"".join(payload.split())
    # A raw payload may end with whitespace before the closing tag; the headers know the sizes.
    xml = raw[:tag_end + 1] + b"</AppendedData>" + raw[stop + len(b"</AppendedData>"):]
    return xml, payload, encoding


def vtk_xml_root(xml: bytes, where: str):
    """The ``<VTKFile>`` element of an XML VTK file (data set or collection), or a `MeshError` after `where`."""
    if b"<!DOCTYPE" in xml or b"<!ENTITY" in xml:
        # VTK never writes them; refusing them rules out entity expansion.
        raise MeshError(f"{where}XML with a DOCTYPE or ENTITY declaration is not a VTK file")
    try:
        root = ET.fromstring(xml)
    except (ET.ParseError, ValueError, LookupError) as exc:
        raise MeshError(f"{where}not a valid XML VTK file ({str(exc)[:100]})") from None
    if root.tag != "VTKFile":
        raise MeshError(f"{where}not a VTK XML file (root element {root.tag[:40]!r})")
    return root


def _root(raw: bytes, path: Path, where: str):
    xml, appended, encoding = _split_appended(raw, where)
    root = vtk_xml_root(xml, where)
    kind = root.get("type")
    if kind not in GRID_KINDS:
        raise NotNative(path, f"a VTK XML {str(kind)[:40]} file")
    data = _XmlData(root, appended, encoding, path, where)
    grid = root.find(kind)
    pieces = grid.findall("Piece") if grid is not None else []
    if not pieces:
        raise MeshError(f"{where}the {kind} has no Piece")
    return kind, data, grid, pieces


def _arrays(data: _XmlData, piece, section: str, count: int, store: dict) -> str | None:
    """Read the numeric DataArrays of a piece's PointData / CellData into `store` (name -> list)."""
    sec = piece.find(section)
    if sec is None:
        return None
    for arr in sec.findall("DataArray"):
        name = arr.get("Name")
        if name is None or arr.get("type") not in XML_TYPES:
            continue  # strings, bits: nothing to render
        store.setdefault(name, []).append(data.array(arr, count))
    return sec.get("Scalars")


def _merge(store: dict, nparts: int) -> dict:
    """Arrays present in every piece with the same number of components, pieces concatenated."""
    return {k: (np.concatenate(v) if len(v) > 1 else v[0]) for k, v in store.items()
            if len(v) == nparts and len({part.shape[1:] for part in v}) == 1}


def parse_xml(path: Path, raw: bytes, progress=progress_stub) -> RawGrid:
    """The `RawGrid` of a VTK XML file (.vtu, .vts, .vtr, .vti)."""
    where = f"{path}: "
    kind, data, grid, pieces = _root(raw, path, where)
    if kind == "UnstructuredGrid":
        out = _unstructured(data, pieces, where, progress)
    else:
        out = _structured(kind, data, grid, pieces, where, progress)
    out.notes.insert(0, f"read {path.name}" + (f" ({len(pieces)} pieces)" if len(pieces) > 1 else ""))
    return out


def _unstructured(data: _XmlData, pieces, where: str, progress) -> RawGrid:
    pts_all, types_all, off_all, conn_all = [], [], [], []
    parrays, carrays = {}, {}
    active = None
    n_base = c_base = 0
    for index, piece in enumerate(pieces):
        n = _int_attr(piece, "NumberOfPoints", where, default=0)
        c = _int_attr(piece, "NumberOfCells", where, default=0)
        pnode = piece.find("Points/DataArray")
        if n and pnode is None:
            raise MeshError(f"{where}piece {index} has no Points")
        points = data.array(pnode, n, 3) if n else np.zeros((0, 3))
        cells = {a.get("Name"): a for a in piece.findall("Cells/DataArray")}
        if c:
            for name in ("connectivity", "offsets", "types"):
                if name not in cells:
                    raise MeshError(f"{where}piece {index}: Cells has no {name!r} array")
            if "faces" in cells:
                raise MeshError(f"{where}polyhedron cells (a 'faces' array) are not supported")
            ends = data.array(cells["offsets"], c, 1).astype(np.int64)
            if ends[0] < 0 or np.any(np.diff(ends) < 0):
                raise MeshError(f"{where}piece {index}: cell offsets are negative or not increasing")
            conn = data.array(cells["connectivity"], int(ends[-1]), 1).astype(np.int64)
            types = data.array(cells["types"], c, 1).astype(np.int64)
        else:
            conn, ends, types = (np.zeros(0, np.int64),) * 3
        pts_all.append(points)
        types_all.append(types)
        off_all.append(np.concatenate([[0], ends[:-1]]) + c_base if c else ends)
        conn_all.append(conn + n_base)
        c_base += len(conn)
        point_active = _arrays(data, piece, "PointData", n, parrays)
        cell_active = _arrays(data, piece, "CellData", c, carrays)
        active = active or point_active or cell_active
        n_base += n
        progress(0.8 * (index + 1) / len(pieces))
    offsets = np.concatenate(off_all + [[c_base]]).astype(np.int64)
    notes = [f"{len(pieces)} pieces appended into one grid"] if len(pieces) > 1 else []
    return RawGrid(np.concatenate(pts_all).astype(np.float64), np.concatenate(types_all), offsets,
                   np.concatenate(conn_all), _merge(parrays, len(pieces)), _merge(carrays, len(pieces)),
                   active, notes)


def _structured(kind: str, data: _XmlData, grid, pieces, where: str, progress) -> RawGrid:
    whole = extent_attribute(grid, "WholeExtent", where)
    nx, ny, nz = check_dims(extent_dims(whole), where)
    parrays, carrays, coords = {}, {}, {"points": [], "x": [], "y": [], "z": []}
    extents, active = [], None
    for index, piece in enumerate(pieces):
        e = extent_attribute(piece, "Extent", where) if len(pieces) > 1 or piece.get("Extent") else whole
        if any(e[2 * a] < whole[2 * a] or e[2 * a + 1] > whole[2 * a + 1] for a in range(3)):
            raise MeshError(f"{where}piece {index}: Extent {e} is outside the WholeExtent {whole}")
        pd = extent_dims(e)
        n = pd[0] * pd[1] * pd[2]
        c = max(pd[0] - 1, 0) * max(pd[1] - 1, 0) * max(pd[2] - 1, 0)
        if kind == "StructuredGrid":
            pnode = piece.find("Points/DataArray")
            if pnode is None:
                raise MeshError(f"{where}piece {index} has no Points")
            coords["points"].append(data.array(pnode, n, 3))
        elif kind == "RectilinearGrid":
            nodes = piece.findall("Coordinates/DataArray")
            if len(nodes) != 3:
                raise MeshError(f"{where}piece {index}: Coordinates must hold 3 DataArrays, has {len(nodes)}")
            for axis, node, size in zip("xyz", nodes, pd):
                coords[axis].append(data.array(node, size, 1).astype(np.float64))
        point_active = _arrays(data, piece, "PointData", n, parrays)
        cell_active = _arrays(data, piece, "CellData", c, carrays)
        active = active or point_active or cell_active
        extents.append(e)
        progress(0.8 * (index + 1) / len(pieces))
    parrays, carrays = scatter_pieces(parrays, whole, extents, False, where), \
        scatter_pieces(carrays, whole, extents, True, where)
    notes = []
    if kind == "StructuredGrid":
        points = scatter_pieces({"points": coords["points"]}, whole, extents, False, where)["points"]
        make = None
    else:
        points = None
        if kind == "RectilinearGrid":
            axes = [_merge_axis(coords["xyz"[a]], whole, extents, a, where) for a in range(3)]
        else:
            origin = _numbers_attr(grid, "Origin", 3, where, default=(0.0, 0.0, 0.0))
            spacing = _numbers_attr(grid, "Spacing", 3, where, default=(1.0, 1.0, 1.0))
            direction = _numbers_attr(grid, "Direction", 9, where,
                                      default=(1, 0, 0, 0, 1, 0, 0, 0, 1))
            axes = [spacing[a] * np.arange(whole[2 * a], whole[2 * a + 1] + 1, dtype=np.float64)
                    for a in range(3)]
        make = (lambda: lattice_points(axes)) if kind == "RectilinearGrid" else \
            (lambda: image_points(axes, origin, direction))
    return RawGrid(points, point_arrays=parrays, cell_arrays=carrays, active=active, notes=notes,
                   dims=(nx, ny, nz), make_points=make)


def _flat_index(e, whole, cells: bool) -> np.ndarray:
    """Indices in the whole grid's numbering (i fastest) of a piece's points (or cells)."""
    shrink = 1 if cells else 0
    size = [max(whole[2 * a + 1] - whole[2 * a] + 1 - shrink, 0) for a in range(3)]
    ranges = [np.arange(e[2 * a] - whole[2 * a], e[2 * a + 1] - whole[2 * a] + 1 - shrink) for a in range(3)]
    i, j, k = ranges
    return (i[None, None, :] + size[0] * (j[None, :, None] + size[1] * k[:, None, None])).ravel()


def scatter_pieces(store: dict, whole, extents, cells: bool, where: str) -> dict:
    """Arrays present in every piece, scattered into the whole extent (which they must cover)."""
    out = {}
    if len(extents) == 1 and tuple(extents[0]) == tuple(whole):
        return {k: v[0] for k, v in store.items() if len(v) == 1}
    dims = extent_dims(whole)
    total = int(np.prod([max(d - 1, 0) if cells else d for d in dims]))
    for name, parts in store.items():
        if len(parts) != len(extents):
            continue
        if sum(len(p) for p in parts) < total:  # the pieces' data is real; the extent is not
            raise MeshError(f"{where}the pieces do not cover the WholeExtent {tuple(whole)}")
        first = parts[0]
        merged = np.zeros((total,) + first.shape[1:], dtype=first.dtype)
        covered = np.zeros(total, dtype=bool)
        for values, e in zip(parts, extents):
            index = _flat_index(e, whole, cells)
            if values.shape[1:] != first.shape[1:] or len(values) != len(index):
                raise MeshError(f"{where}array {name[:80]!r} differs in shape between pieces")
            merged[index] = values
            covered[index] = True
        if not covered.all():
            raise MeshError(f"{where}the pieces do not cover the WholeExtent {tuple(whole)}")
        out[name] = merged
    return out


def _merge_axis(parts, whole, extents, axis: int, where: str) -> np.ndarray:
    lo = whole[2 * axis]
    if sum(len(p) for p in parts) < whole[2 * axis + 1] - lo + 1:
        raise MeshError(f"{where}the pieces' {'xyz'[axis]} coordinates do not cover the WholeExtent")
    out = np.zeros(whole[2 * axis + 1] - lo + 1)
    covered = np.zeros(len(out), dtype=bool)
    for values, e in zip(parts, extents):
        out[e[2 * axis] - lo:e[2 * axis + 1] - lo + 1] = values
        covered[e[2 * axis] - lo:e[2 * axis + 1] - lo + 1] = True
    if not covered.all():
        raise MeshError(f"{where}the pieces' {'xyz'[axis]} coordinates do not cover the WholeExtent")
    return out
