"""Legacy ``.vtk`` files read with numpy alone, ASCII or BINARY, versions 2.0 to 5.1.

Datasets: UNSTRUCTURED_GRID (the 5.1 ``OFFSETS`` / ``CONNECTIVITY`` cell
layout included), STRUCTURED_GRID, RECTILINEAR_GRID and STRUCTURED_POINTS.
POLYDATA and the other dataset types are `NotNative` (the command line
reads them through VTK in a child process).

The file is untrusted input: every count a keyword line declares is parsed
with a message naming the line, and binary blocks are only read from bytes
the file holds; ASCII blocks from the numbers it holds. The points of a
rectilinear grid or of structured points, which the file does not store,
are made only after an array of that many values has been read.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from .grid import NotNative, RawGrid, check_dims, image_points, lattice_points, progress_stub

_LEGACY_TYPES = {"bit": None, "unsigned_char": "u1", "char": "i1", "unsigned_short": "u2",
                 "short": "i2", "unsigned_int": "u4", "int": "i4", "unsigned_long": "u8",
                 "long": "i8", "float": "f4", "double": "f8", "vtktypeint64": "i8",
                 "vtktypeuint64": "u8", "vtkidtype": "i8", "vtktypeint32": "i4",
                 "vtktypeuint32": "u4", "vtktypeint8": "i1", "vtktypeuint8": "u1",
                 "vtktypeint16": "i2", "vtktypeuint16": "u2", "vtktypefloat32": "f4",
                 "vtktypefloat64": "f8"}
DATASETS = ("UNSTRUCTURED_GRID", "STRUCTURED_GRID", "RECTILINEAR_GRID", "STRUCTURED_POINTS")
_COUNT_LIMIT = 2 ** 48
_ATTRIBUTES = ("SCALARS", "VECTORS", "NORMALS", "TENSORS", "TEXTURE_COORDINATES",
               "COLOR_SCALARS", "GLOBAL_IDS", "PEDIGREE_IDS")


def _decode_name(name: str) -> str:
    """Legacy files write special characters of names as %XX."""
    return re.sub(r"%([0-9A-Fa-f]{2})", lambda m: chr(int(m.group(1), 16)), name)


class _LegacyStream:
    """Keyword lines and data blocks of a legacy VTK file (ASCII or BINARY)."""

    def __init__(self, buf: bytes, binary: bool, pos: int, where: str):
        self.buf, self.binary, self.pos, self.where = buf, binary, pos, where

    def raw_line(self) -> bytes:
        """The next line's bytes, stripped (b"" for an empty line or the end of the file)."""
        end = self.buf.find(b"\n", self.pos)
        end = len(self.buf) if end < 0 else end
        text = self.buf[self.pos:end].strip()
        self.pos = end + 1
        return text

    def line(self) -> str | None:
        """The next non-empty line, stripped; None at the end of the file."""
        while self.pos < len(self.buf):
            text = self.raw_line()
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
            raise MeshError(f"{self.where}{what}: unknown data type {type_name[:40]!r}")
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
        except (ValueError, OverflowError) as exc:
            raise MeshError(f"{self.where}{what}: not a number ({str(exc)[:80]})") from None


def _skip_metadata(stream: _LegacyStream, seen: bool = False) -> None:
    """Skip an optional METADATA block (5.x files), which ends at an empty line."""
    if not seen:
        if stream.peek() != "METADATA":
            return
        stream.line()
    while stream.pos < len(stream.buf):
        if not stream.raw_line():
            return


def _word(words: list, i: int, what: str, where: str) -> str:
    if len(words) <= i:
        raise MeshError(f"{where}malformed {what} line {' '.join(words)[:80]!r}")
    return words[i]


def _count(words: list, i: int, what: str, where: str, low: int = 0) -> int:
    """Word `i` of a keyword line as a count."""
    word = _word(words, i, what, where)
    try:
        value = int(word)
    except ValueError:
        raise MeshError(f"{where}{what}: {word[:40]!r} is not an integer") from None
    if not low <= value <= _COUNT_LIMIT:
        raise MeshError(f"{where}{what}: {value} is out of range ({low}..{_COUNT_LIMIT})")
    return value


def _floats(words: list, what: str, where: str) -> list:
    if len(words) != 4:
        raise MeshError(f"{where}malformed {what} line {' '.join(words)[:80]!r}")
    try:
        values = [float(w) for w in words[1:]]
    except ValueError:
        raise MeshError(f"{where}{what}: {' '.join(words[1:])[:60]!r} are not 3 numbers") from None
    if not all(np.isfinite(values)):
        raise MeshError(f"{where}{what}: {' '.join(words[1:])[:60]!r} holds a NaN or infinite number")
    return values


def _read_field(stream, words, count, where, store):
    """A FIELD block: ``FIELD name n`` then ``name ncomp ntuples type`` + data for each array."""
    n_arrays = _count(words, 2, "FIELD", where)
    for _ in range(n_arrays):
        head = (stream.line() or "").split()
        if len(head) >= 1 and head[0] == "NULL_ARRAY":
            continue
        if len(head) != 4:
            raise MeshError(f"{where}malformed FIELD array line {' '.join(head)[:80]!r}")
        name, kind = _decode_name(head[0]), head[3]
        ncomp, ntup = _count(head, 1, "FIELD array", where, 1), _count(head, 2, "FIELD array", where)
        if kind.lower() == "string":
            raise MeshError(f"{where}FIELD array {name[:80]!r} holds strings, which are not supported")
        vals = stream.values(ncomp * ntup, kind, f"FIELD array {name[:80]!r}")
        _skip_metadata(stream)
        if store is not None and (count is None or ntup == count):
            store[name] = vals.reshape(ntup, ncomp) if ncomp > 1 else vals


def _unpack_cells(flat: np.ndarray, n_cells: int, where: str):
    """Legacy ``n id0 id1 ...`` cell records into offsets (n_cells + 1) and connectivity."""
    if n_cells == 0:
        return np.zeros(1, np.int64), np.zeros(0, np.int64)
    if n_cells > len(flat):  # every record holds at least its size
        raise MeshError(f"{where}CELLS declares {n_cells} cells in {len(flat)} numbers")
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
        if values[pos] < 0:
            raise MeshError(f"{where}CELLS record {c} has a negative size {values[pos]}")
        starts[c] = pos
        pos += values[pos] + 1
    if pos != total:
        raise MeshError(f"{where}CELLS size {total} does not match its {n_cells} cell records")
    sizes = flat[starts]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    keep = np.ones(total, bool)
    keep[starts] = False
    return offsets, flat[keep]


def _header(buf: bytes, where: str):
    """(version, binary, position after the format word) of a legacy file."""
    first = buf.split(b"\n", 1)[0]
    match = re.match(rb"#\s*vtk DataFile Version\s+(\d+)\.(\d+)", first)
    if not match:
        raise MeshError(f"{where}not a legacy VTK file (the first line is not '# vtk DataFile Version x.y')")
    version = (int(match.group(1)[:6]), int(match.group(2)[:6]))
    title_end = buf.find(b"\n", len(first) + 1)
    if title_end < 0:
        raise MeshError(f"{where}legacy VTK header is incomplete (no line after the title)")
    # As VTK does, the format is the next word after the title, blank lines allowed.
    match = re.compile(rb"\s*(\S+)").match(buf, title_end + 1)
    fmt = match.group(1).upper() if match else b""
    if fmt not in (b"ASCII", b"BINARY"):
        raise MeshError(f"{where}the line after the title must say ASCII or BINARY, got "
                        f"{fmt[:40].decode('ascii', 'replace')!r}"
                        + (" (the file ends there)" if not match else ""))
    return version, fmt == b"BINARY", match.end()


def parse_legacy(path: Path, buf: bytes, progress=progress_stub) -> RawGrid:
    """The `RawGrid` of a legacy VTK file."""
    where = f"{path}: "
    version, binary, pos = _header(buf, where)
    stream = _LegacyStream(buf, binary, pos, where)
    head = (stream.line() or "").split()
    if len(head) != 2 or head[0].upper() != "DATASET":
        raise MeshError(f"{where}expected a DATASET line, got {' '.join(head)[:80]!r}")
    dataset = head[1].upper()
    if dataset not in DATASETS:
        raise NotNative(path, f"a legacy VTK {head[1][:40]} dataset")
    points = conn = offsets = types = dims = None
    origin, spacing, axes = [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], {}
    parrays: dict = {}
    carrays: dict = {}
    active = {"point": None, "cell": None}  # the first SCALARS of each section, as VTK makes them
    section = None  # "point" or "cell"
    declared = {"point": None, "cell": None}  # counts of the POINT_DATA / CELL_DATA lines
    n_points = n_cells = None
    while True:
        text = stream.line()
        if text is None:
            break
        words = text.split()
        key = words[0].upper()
        if key == "FIELD":
            store = {"point": parrays, "cell": carrays}.get(section)
            _read_field(stream, words, declared.get(section), where, store)
        elif key == "DIMENSIONS" and dataset != "UNSTRUCTURED_GRID":
            if len(words) != 4:
                raise MeshError(f"{where}malformed DIMENSIONS line {text[:80]!r}")
            dims = check_dims([_count(words, a, "DIMENSIONS", where, 1) for a in (1, 2, 3)], where)
            n_points = dims[0] * dims[1] * dims[2]
            n_cells = max(dims[0] - 1, 0) * max(dims[1] - 1, 0) * max(dims[2] - 1, 0)
        elif key == "ORIGIN" and dataset == "STRUCTURED_POINTS":
            origin = _floats(words, key, where)
        elif key in ("SPACING", "ASPECT_RATIO") and dataset == "STRUCTURED_POINTS":
            spacing = _floats(words, key, where)
        elif key in ("X_COORDINATES", "Y_COORDINATES", "Z_COORDINATES") and dataset == "RECTILINEAR_GRID":
            count = _count(words, 1, key, where)
            axes[key[0]] = stream.values(count, _word(words, 2, key, where), key).astype(np.float64)
            _skip_metadata(stream)
        elif key == "POINTS" and dataset in ("UNSTRUCTURED_GRID", "STRUCTURED_GRID"):
            count = _count(words, 1, "POINTS", where)
            if n_points is not None and count != n_points:
                raise MeshError(f"{where}POINTS {count} does not match DIMENSIONS {dims}")
            n_points = count
            points = stream.values(3 * count, _word(words, 2, "POINTS", where),
                                   "POINTS").reshape(count, 3).astype(np.float64)
            _skip_metadata(stream)
            progress(0.3)
        elif key == "CELLS" and dataset == "UNSTRUCTURED_GRID":
            a, b = _count(words, 1, "CELLS", where), _count(words, 2, "CELLS", where)
            if version >= (5, 0):
                off_head = (stream.line() or "").split()
                if not off_head or off_head[0].upper() != "OFFSETS":
                    raise MeshError(f"{where}version {version[0]}.{version[1]} CELLS must be followed "
                                    "by OFFSETS")
                offsets = stream.values(a, _word(off_head, 1, "OFFSETS", where), "OFFSETS").astype(np.int64)
                _skip_metadata(stream)
                conn_head = (stream.line() or "").split()
                if not conn_head or conn_head[0].upper() != "CONNECTIVITY":
                    raise MeshError(f"{where}OFFSETS must be followed by CONNECTIVITY")
                conn = stream.values(b, _word(conn_head, 1, "CONNECTIVITY", where),
                                     "CONNECTIVITY").astype(np.int64)
                _skip_metadata(stream)
                n_cells = max(a - 1, 0)
                if a == 0:
                    offsets = np.zeros(1, np.int64)
            else:
                flat = stream.values(b, "int", "CELLS").astype(np.int64)
                offsets, conn = _unpack_cells(flat, a, where)
                n_cells = a
            progress(0.6)
        elif key == "CELL_TYPES" and dataset == "UNSTRUCTURED_GRID":
            count = _count(words, 1, "CELL_TYPES", where)
            types = stream.values(count, "int", "CELL_TYPES").astype(np.int64)
            _skip_metadata(stream)
        elif key in ("POINT_DATA", "CELL_DATA"):
            section = "point" if key == "POINT_DATA" else "cell"
            count = _count(words, 1, key, where)
            known = n_points if section == "point" else n_cells
            if known is not None and count != known:
                raise MeshError(f"{where}{key} {count} does not match the {known} "
                                f"{'points' if section == 'point' else 'cells'}")
            declared[section] = count
        elif key in _ATTRIBUTES:
            if section is None:
                raise MeshError(f"{where}{key} before POINT_DATA or CELL_DATA")
            count = declared[section]
            name = _decode_name(_word(words, 1, key, where))
            if key == "SCALARS":
                ncomp = _count(words, 3, key, where, 1) if len(words) > 3 else 1
                kind = _word(words, 2, key, where)
                nxt = stream.peek() or ""
                if nxt.upper().startswith("LOOKUP_TABLE"):
                    stream.line()
            elif key == "COLOR_SCALARS":
                ncomp, kind = _count(words, 2, key, where, 1), ("unsigned_char" if stream.binary else "float")
            elif key == "TEXTURE_COORDINATES":
                ncomp, kind = _count(words, 2, key, where, 1), _word(words, 3, key, where)
            elif key == "TENSORS":
                ncomp, kind = 9, _word(words, 2, key, where)
            elif key in ("GLOBAL_IDS", "PEDIGREE_IDS"):
                ncomp, kind = 1, _word(words, 2, key, where)
            else:
                ncomp, kind = 3, _word(words, 2, key, where)
            vals = stream.values(count * ncomp, kind, f"{key} {name[:80]!r}")
            _skip_metadata(stream)
            if key == "COLOR_SCALARS" and stream.binary:
                vals = vals / 255.0
            store = parrays if section == "point" else carrays
            store[name] = vals.reshape(count, ncomp) if ncomp > 1 else vals
            if key == "SCALARS" and active[section] is None:
                active[section] = name
        elif key == "LOOKUP_TABLE":
            size = _count(words, 2, key, where)
            stream.values(4 * size, "unsigned_char" if stream.binary else "float", "LOOKUP_TABLE")
        elif key == "METADATA":
            _skip_metadata(stream, seen=True)
        else:
            raise MeshError(f"{where}unexpected keyword {words[0][:40]!r} in a {dataset} file "
                            f"(at byte {stream.pos})")
    active = active["point"] or active["cell"]  # VTK's active point scalars, else its active cell scalars
    note = (f"read {path.name} (legacy VTK {version[0]}.{version[1]} {dataset}, "
            f"{'binary' if stream.binary else 'ASCII'})")
    progress(0.8)
    if dataset == "UNSTRUCTURED_GRID":
        if points is None:
            raise MeshError(f"{where}no POINTS section")
        if conn is None or types is None:
            raise MeshError(f"{where}no CELLS / CELL_TYPES section")
        if len(types) != len(offsets) - 1:
            raise MeshError(f"{where}CELL_TYPES has {len(types)} entries for {len(offsets) - 1} cells")
        return RawGrid(points, types, offsets, conn, parrays, carrays, active, [note])
    if dims is None:
        raise MeshError(f"{where}no DIMENSIONS line")
    grid = RawGrid(points, point_arrays=parrays, cell_arrays=carrays, active=active, notes=[note],
                   dims=dims)
    if dataset == "STRUCTURED_GRID":
        if points is None:
            raise MeshError(f"{where}no POINTS section")
    elif dataset == "RECTILINEAR_GRID":
        for a, axis in enumerate("XYZ"):
            if axis not in axes:
                raise MeshError(f"{where}no {axis}_COORDINATES section")
            if len(axes[axis]) != dims[a]:
                raise MeshError(f"{where}{axis}_COORDINATES has {len(axes[axis])} values for "
                                f"dimension {dims[a]}")
        grid.make_points = lambda: lattice_points([axes["X"], axes["Y"], axes["Z"]])
    else:
        grid.make_points = lambda: image_points(
            [spacing[a] * np.arange(dims[a], dtype=np.float64) for a in range(3)], origin, np.eye(3))
    return grid
