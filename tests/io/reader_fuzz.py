"""Fixed-seed fuzzing of every mesh reader: structure-aware and byte-level mutations of small seed files.

By hand, from the repository root::

    .venv/bin/python -m tests.io.reader_fuzz --minutes 3      # as many inputs as fit, counts per reader
    .venv/bin/python -m tests.io.reader_fuzz --count 20000    # a fixed number of inputs
    .venv/bin/python -m tests.io.reader_fuzz --make-seeds     # rewrite tests/io/seeds/ (needs pyvista)

Input ``k`` of seed ``s`` is always the same bytes (its generator is seeded
with ``(s, k)``), so a failure is reproduced by its index. ``--save`` copies
every input that ended in anything but a `TetMesh` or a `BivarError` into
``tests/io/corpus/``, which ``test_reader_fuzz.py`` reads on every run.

The numpy reader (`bivar.io.native`: .vtu, .vts, .vtr, .vti, legacy .vtk,
PLOT3D) runs in this process and must only ever return a mesh or raise a
`BivarError`. Exodus seeds go through `bivar.io.readers.read_mesh`, which
reads them with VTK in a child process per input, where a crash is possible:
this process must still only see a mesh or a `BivarError`.
"""
from __future__ import annotations

import argparse
import base64
import collections
import random
import re
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
SEEDS = HERE / "seeds"
CORPUS = HERE / "corpus"
OUTCOMES = ("inputs", "accepted", "project errors", "anything else")
VTK_TIMEOUT_S = 10.0  # the child's timeout during the campaign (120 s for users)

# Values that break parsers: zero, signs, the edges of int32/uint32/int64, huge and odd spellings.
INTERESTING = [b"0", b"-1", b"1", b"2", b"3", b"7", b"255", b"65536", b"2147483647", b"2147483648",
               b"-2147483648", b"4294967295", b"4294967296", b"9223372036854775807",
               b"9223372036854775808", b"18446744073709551616", b"1000000000000", b"1e12", b"1e308",
               b"5e-324", b"-0", b"nan", b"inf", b"1.5", b"0x10", b"", b"x", b"9" * 400, b"-9" * 30]
INT_WORDS = [0, 1, 2, 3, 0xFF, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF, 2 ** 32, 2 ** 62, 2 ** 63, 2 ** 64 - 1]
XML_VALUES = {
    "type": [b"Int8", b"UInt8", b"Int32", b"UInt64", b"Float32", b"Float64", b"String", b"Bit",
             b"Float16", b"PolyData", b"StructuredGrid", b"ImageData", b"RectilinearGrid",
             b"UnstructuredGrid", b"vtkMultiBlockDataSet"],
    "format": [b"ascii", b"binary", b"appended", b"raw", b"base64"],
    "header_type": [b"UInt32", b"UInt64", b"Int8", b"UInt16"],
    "compressor": [b"vtkZLibDataCompressor", b"vtkLZMADataCompressor", b"vtkLZ4DataCompressor", b"zip"],
    "byte_order": [b"LittleEndian", b"BigEndian", b"Middle"],
    "encoding": [b"raw", b"base64", b"utf-8"],
}
LEGACY_WORDS = [b"float", b"double", b"int", b"char", b"unsigned_char", b"bit", b"vtkIdType", b"long",
                b"POINTS", b"CELLS", b"CELL_TYPES", b"POINT_DATA", b"CELL_DATA", b"SCALARS", b"VECTORS",
                b"FIELD", b"LOOKUP_TABLE", b"DIMENSIONS", b"OFFSETS", b"CONNECTIVITY", b"METADATA",
                b"UNSTRUCTURED_GRID", b"STRUCTURED_GRID", b"RECTILINEAR_GRID", b"STRUCTURED_POINTS",
                b"POLYDATA", b"BINARY", b"ASCII", b"X_COORDINATES", b"SPACING", b"ORIGIN", b"default"]


# ==========================================================================
# Seeds
# ==========================================================================

def reader_of(name: str, data: bytes = b"") -> str:
    """The reader a seed (or its mutants) exercises, for the counts table."""
    suffix = Path(name).suffix.lower()
    if suffix in (".xyz", ".q"):
        return "PLOT3D"
    if suffix == ".e":
        return "Exodus (VTK child)"
    if suffix == ".vtk":
        match = re.search(rb"DATASET\s+(\w+)", data[:400])
        return "legacy .vtk " + (match.group(1).decode().lower() if match else "?")
    return suffix


def seed_files() -> list:
    """(name, bytes) of every seed, sorted by name."""
    return [(p.name, p.read_bytes()) for p in sorted(SEEDS.iterdir()) if p.is_file()]


def make_seeds() -> None:
    """Write the small seed files with VTK's own writers (run by hand; the seeds are committed)."""
    import numpy as np
    import pyvista as pv
    from vtkmodules.vtkIOExodus import vtkExodusIIWriter
    from vtkmodules.vtkIOLegacy import vtkDataSetWriter
    from vtkmodules import vtkIOXML as xml

    SEEDS.mkdir(exist_ok=True)
    for old in SEEDS.iterdir():
        old.unlink()
    image = pv.ImageData(dimensions=(3, 2, 3), spacing=(0.5, 1.0, 2.0), origin=(1.0, 0.0, -1.0))
    rect = pv.RectilinearGrid(np.array([0.0, 1.0, 3.0]), np.array([0.0, 0.5]), np.array([0.0, 1.0, 2.5]))
    x, y, z = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0], [0.0, 1.0, 2.0], indexing="ij")
    curvi = pv.StructuredGrid(x + 0.2 * y, y, z)
    # Unstructured: a hexahedron, a wedge on it, a tetrahedron and a quad (dropped), one unused point.
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
                    [0.5, 0, 2], [0.5, 1, 2], [2, 0, 0], [9, 9, 9]], float)
    cells = np.concatenate([[8, 0, 1, 2, 3, 4, 5, 6, 7], [6, 4, 5, 8, 7, 6, 9], [4, 1, 10, 2, 5],
                            [4, 0, 1, 5, 4]])
    unstructured = pv.UnstructuredGrid(cells, np.array([12, 13, 10, 9], np.uint8), pts)
    for g in (image, rect, curvi, unstructured):
        p = np.asarray(g.points)
        g.point_data["s"] = (p[:, 0] + 2 * p[:, 1] - p[:, 2]).astype(np.float32)
        g.point_data["v"] = p.copy()
        g.cell_data["c"] = np.arange(g.n_cells, dtype=np.int32)
    writers = {".vtu": (unstructured, xml.vtkXMLUnstructuredGridWriter),
               ".vts": (curvi, xml.vtkXMLStructuredGridWriter),
               ".vtr": (rect, xml.vtkXMLRectilinearGridWriter),
               ".vti": (image, xml.vtkXMLImageDataWriter)}
    for suffix, (grid, kind) in writers.items():
        for mode in ("ascii", "binary", "binary64", "appended", "appended64", "zlib", "lzma", "pieces"):
            if suffix == ".vtu" and mode == "pieces":
                continue
            w = kind()
            w.SetFileName(str(SEEDS / f"{suffix[1:]}_{mode}{suffix}"))
            w.SetInputData(grid)
            w.SetCompressorTypeToNone()
            if mode == "ascii":
                w.SetDataModeToAscii()
            elif mode in ("binary", "binary64"):
                w.SetDataModeToBinary()
            else:
                w.SetDataModeToAppended()
                w.SetEncodeAppendedData(mode == "appended64")
            if mode.endswith("64"):
                w.SetHeaderTypeToUInt64()
            if mode == "zlib":
                w.SetCompressorTypeToZLib()
            if mode == "lzma":
                w.SetCompressorTypeToLZMA()
            if mode == "pieces":
                w.SetNumberOfPieces(2)
                w.SetDataModeToAscii()
            w.Write()
    for name, grid in (("unstructured", unstructured), ("curvilinear", curvi), ("rectilinear", rect),
                       ("image", image)):
        for version in (42, 51):
            for binary in (False, True):
                if version == 42 and name != "unstructured" and not binary:
                    continue
                w = vtkDataSetWriter()
                w.SetFileName(str(SEEDS / f"{name}_{version}_{'bin' if binary else 'asc'}.vtk"))
                w.SetInputData(grid)
                w.SetFileVersion(version)
                w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
                w.Write()
    # PLOT3D: 3 x 2 x 3 points, big-endian float32 without markers, little-endian float64 with markers.
    dims = np.array([3, 2, 3])
    xyz = np.asarray(curvi.points).reshape(3, 2, 3, 3, order="F")  # i fastest
    grid_xyz = np.stack([xyz[..., a].ravel(order="F") for a in range(3)])
    q = np.stack([1 + grid_xyz[0], grid_xyz[1], grid_xyz[2], 0.5 * grid_xyz[0], 3 + grid_xyz[2]])
    head = np.array([0.5, 0.0, 1e6, 0.0])
    (SEEDS / "plain.xyz").write_bytes(dims.astype(">i4").tobytes() + grid_xyz.astype(">f4").tobytes())
    (SEEDS / "plain.q").write_bytes(dims.astype(">i4").tobytes() + head.astype(">f4").tobytes()
                                    + q.astype(">f4").tobytes())

    def record(payload):
        n = np.array([len(payload)], "<i4").tobytes()
        return n + payload + n

    (SEEDS / "fortran.xyz").write_bytes(record(dims.astype("<i4").tobytes())
                                        + record(grid_xyz.astype("<f8").tobytes()))
    (SEEDS / "fortran.q").write_bytes(record(dims.astype("<i4").tobytes()) + record(head.astype("<f8").tobytes())
                                      + record(q.astype("<f8").tobytes()))
    exo = unstructured.extract_cells([0]).cast_to_unstructured_grid()
    exo.cell_data["ObjectId"] = np.ones(exo.n_cells, np.int32)
    w = vtkExodusIIWriter()
    w.SetFileName(str(SEEDS / "hexahedron.e"))
    w.SetInputData(exo)
    w.Write()


# ==========================================================================
# Mutations
# ==========================================================================

def _numbers(data: bytes):
    return [m.span() for m in re.finditer(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", data[:20000])]


def _replace(data: bytes, span, new: bytes) -> bytes:
    return data[:span[0]] + new + data[span[1]:]


def m_number(data, rng):
    spans = _numbers(data)
    if not spans:
        return m_flip(data, rng)
    span, new = rng.choice(spans), rng.choice(INTERESTING)
    return _replace(data, span, new), f"number at {span[0]} -> {new[:20]!r}"


def m_attribute(data, rng):
    attrs = list(re.finditer(rb'(\w+)="([^"]*)"', data[:20000]))
    if not attrs:
        return m_keyword(data, rng)
    m = rng.choice(attrs)
    name = m.group(1).decode()
    if rng.random() < 0.15:
        return _replace(data, m.span(), b""), f"attribute {name} removed"
    choices = XML_VALUES.get(name)
    if choices and rng.random() < 0.7:
        new = rng.choice(choices)
    else:
        words = m.group(2).split()
        if words and rng.random() < 0.6:
            k = rng.randrange(len(words))
            words[k] = rng.choice(INTERESTING)
            new = b" ".join(words)
        else:
            new = rng.choice(INTERESTING)
    return _replace(data, m.span(2), new), f"attribute {name}={new[:20]!r}"


def m_element(data, rng):
    tags = list(re.finditer(rb"<(\w+)[^>]*>.*?</\1>", data[:20000], re.S))
    if not tags:
        return m_cut(data, rng)
    m = rng.choice(tags)
    if rng.random() < 0.5:
        return _replace(data, m.span(), b""), f"element {m.group(1).decode()} removed"
    return data[:m.end()] + m.group(0) + data[m.end():], f"element {m.group(1).decode()} duplicated"


def m_keyword(data, rng):
    lines = data.split(b"\n")
    text = [k for k, line in enumerate(lines[:400]) if re.match(rb"[A-Z_]{3,}", line)]
    if not text:
        return m_number(data, rng)
    k = rng.choice(text)
    words = lines[k].split(b" ")
    action = rng.random()
    if action < 0.4 and len(words) > 1:
        i = rng.randrange(1, len(words))
        words[i] = rng.choice(LEGACY_WORDS + INTERESTING)
        what = f"line {k} word {i} -> {words[i][:20]!r}"
    elif action < 0.6:
        words[0] = rng.choice(LEGACY_WORDS)
        what = f"line {k} keyword -> {words[0]!r}"
    elif action < 0.8:
        del lines[k]
        return b"\n".join(lines), f"line {k} removed"
    else:
        words = words[:rng.randrange(len(words))] if len(words) > 1 else []
        what = f"line {k} shortened"
    lines[k] = b" ".join(words)
    return b"\n".join(lines), what


def _int_bytes(rng) -> bytes:
    value = rng.choice(INT_WORDS) if rng.random() < 0.8 else rng.randrange(2 ** 64)
    size = rng.choice((4, 8))
    value %= 2 ** (8 * size)
    return value.to_bytes(size, rng.choice(("little", "big")))


def m_binary_header(data, rng):
    """An inline base64 array's header, or a raw appended array's, replaced by an odd integer."""
    inline = list(re.finditer(rb'format="binary"[^>]*>\s*([A-Za-z0-9+/=]{8,})', data))
    if inline and rng.random() < 0.5:
        m = rng.choice(inline)
        text = m.group(1)
        try:
            head = base64.b64decode(text[:32] + b"=" * (-len(text[:32]) % 4), validate=False)
        except ValueError:  # an earlier mutation left no base64 here (binascii.Error is a ValueError)
            return m_overwrite(data, rng)
        at = rng.randrange(0, max(1, len(head) - 3))
        word = _int_bytes(rng)
        head = head[:at] + word + head[at + len(word):]
        new = base64.b64encode(head[:24])[:32]
        return _replace(data, (m.start(1), m.start(1) + len(new)), new), f"inline header at {m.start(1)}"
    start = data.find(b"<AppendedData")
    underscore = data.find(b"_", start) if start >= 0 else -1
    offsets = [int(x) for x in re.findall(rb'offset="(\d+)"', data)]
    if underscore < 0 or not offsets:
        return m_overwrite(data, rng)
    at = underscore + 1 + rng.choice(offsets)
    word = _int_bytes(rng)
    return data[:at] + word + data[at + len(word):], f"appended header at {at}"


def m_plot3d_dims(data, rng):
    at = rng.choice((0, 4, 8, 12, 16, 20, 24, 28))
    value = rng.choice(INT_WORDS + [5, 4, 12, 24, 2 ** 31 - 1, 2 ** 31 + 1])
    endian = rng.choice(("little", "big"))
    word = (value % 2 ** 32).to_bytes(4, endian)
    return data[:at] + word + data[at + 4:], f"PLOT3D word at {at} -> {value}"


def m_flip(data, rng):
    out = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        if out:
            out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
    return bytes(out), "bit flips"


def m_cut(data, rng):
    at = rng.choice((rng.randrange(len(data) + 1), rng.randrange(min(len(data), 200) + 1),
                     max(0, len(data) - rng.randint(1, 16))))
    return data[:at], f"cut at {at}"


def m_insert(data, rng):
    at = rng.randrange(len(data) + 1)
    junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64))) if rng.random() < 0.5 \
        else rng.choice(INTERESTING) + b" "
    return data[:at] + junk + data[at:], f"insert {len(junk)} at {at}"


def m_duplicate(data, rng):
    a = rng.randrange(len(data) + 1)
    b = min(len(data), a + rng.randint(1, 256))
    return data[:b] + data[a:b] + data[b:], f"duplicate {a}:{b}"


def m_delete(data, rng):
    a = rng.randrange(len(data) + 1)
    b = min(len(data), a + rng.randint(1, 64))
    return data[:a] + data[b:], f"delete {a}:{b}"


def m_overwrite(data, rng):
    at = rng.randrange(len(data) + 1)
    word = _int_bytes(rng)
    return data[:at] + word + data[at + len(word):], f"int bytes at {at}"


BYTE_LEVEL = (m_flip, m_cut, m_insert, m_duplicate, m_delete, m_overwrite)


def structure_aware(name: str):
    if name.endswith((".xyz", ".q")):
        return (m_plot3d_dims,)
    if name.endswith(".vtk"):
        return (m_keyword, m_number)
    if name.endswith(".e"):
        return (m_overwrite, m_plot3d_dims)
    return (m_attribute, m_number, m_element, m_binary_header)


def mutate(name: str, data: bytes, rng: random.Random):
    """One to three stacked mutations of `data`; returns the new bytes and what was done."""
    done = []
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        pool = structure_aware(name) if rng.random() < 0.6 else BYTE_LEVEL
        data, what = rng.choice(pool)(data, rng)
        done.append(f"{what} ({pool is BYTE_LEVEL and 'byte' or 'structure'})")
    return data, "; ".join(done)


# ==========================================================================
# Running
# ==========================================================================

def inputs(seed: int, start: int = 0, seeds=None, names=None):
    """(index, seed name, mutated bytes, description) for index = start, start + 1, ..."""
    seeds = seeds or seed_files()
    if names is not None:
        seeds = [s for s in seeds if s[0] in names]
    index = start
    while True:
        name, data = seeds[index % len(seeds)]
        rng = random.Random(f"{seed}:{index}")
        mutated, what = mutate(name, data, rng)
        yield index, name, mutated, what
        index += 1


def read_input(name: str, data: bytes, work: Path, trace: bool = False):
    """Read one mutated input as the package would; 'accepted', 'project' or 'other' and a detail."""
    from bivar.core.errors import BivarError
    from bivar.io import foreign
    from bivar.io.native import read_native, scan_arrays
    from bivar.io.readers import read_mesh

    path = work / name
    path.write_bytes(data)
    user_timeout, foreign.TIMEOUT_S = foreign.TIMEOUT_S, VTK_TIMEOUT_S  # a hang is caught sooner
    try:
        if name.endswith((".xyz", ".q")):
            other = SEEDS / Path(name).with_suffix(".q" if name.endswith(".xyz") else ".xyz").name
            companion = work / ("companion" + other.suffix)
            companion.write_bytes(other.read_bytes())
            xyz, q = (path, companion) if name.endswith(".xyz") else (companion, path)
            read_native(xyz, q=q)
        elif name.endswith(".e"):
            read_mesh(path)
        else:
            scan_arrays(path)
            read_native(path)
        return "accepted", ""
    except BivarError as exc:
        return "project", str(exc)
    except Exception as exc:  # noqa: BLE001 - what the campaign looks for
        if trace:
            traceback.print_exc()
        return "other", "".join(traceback.format_exception_only(type(exc), exc)).strip()
    finally:
        foreign.TIMEOUT_S = user_timeout


def campaign(seed: int = 0, count: int | None = None, seconds: float | None = None, names=None,
             save: Path | None = None, log=None):
    """Run `count` inputs (or as many as fit in `seconds`); counts per reader and the failures."""
    seeds = seed_files()
    counts = collections.defaultdict(collections.Counter)
    failures, slowest = [], collections.defaultdict(float)
    end = None if seconds is None else time.monotonic() + seconds
    with tempfile.TemporaryDirectory(prefix="bivar-fuzz-") as tmp:
        work = Path(tmp)
        for index, name, data, what in inputs(seed, seeds=seeds, names=names):
            if (count is not None and index >= count) or (end is not None and time.monotonic() > end):
                break
            reader = reader_of(name, dict(seeds)[name])
            clock = time.perf_counter()
            outcome, detail = read_input(name, data, work)
            slowest[reader] = max(slowest[reader], time.perf_counter() - clock)
            counts[reader]["inputs"] += 1
            counts[reader][{"accepted": "accepted", "project": "project errors",
                            "other": "anything else"}[outcome]] += 1
            if outcome == "project" and ("VTK crashed" in detail or "did not finish" in detail
                                         or "memory limit" in detail):
                counts[reader]["VTK crash/hang/oom caught"] += 1
            if outcome == "other":
                failures.append((index, name, what, detail))
                if save is not None:
                    save.mkdir(exist_ok=True)
                    stem = f"fuzz-{seed}-{index}-{Path(name).stem}"
                    (save / (stem + Path(name).suffix)).write_bytes(data)
                if log:
                    log(f"input {index} ({name}: {what}): {detail}")
    return counts, failures, slowest


def table(counts, slowest=None) -> str:
    """The counts as a Markdown table, one row per reader and a total."""
    cols = list(OUTCOMES) + (["VTK crash/hang/oom caught"] if any(
        c["VTK crash/hang/oom caught"] for c in counts.values()) else [])
    head = "| reader | " + " | ".join(cols) + (" | slowest input |" if slowest else " |")
    rows = [head, "|" + " --- |" * (len(cols) + 1 + bool(slowest))]
    total = collections.Counter()
    for reader in sorted(counts):
        total.update(counts[reader])
        extra = f" {slowest[reader]:.2f} s |" if slowest else ""
        rows.append(f"| {reader} | " + " | ".join(f"{counts[reader][c]:,}" for c in cols) + " |" + extra)
    rows.append("| all | " + " | ".join(f"{total[c]:,}" for c in cols) + " |" + (" |" if slowest else ""))
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, help="number of inputs to the numpy reader (default: --minutes decides)")
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--vtk-count", type=int, default=150,
                    help="inputs for the Exodus seeds, read by VTK in a child process each (~0.6 s apiece)")
    ap.add_argument("--save", action="store_true", help="copy failing inputs into tests/io/corpus/")
    ap.add_argument("--show", type=int, metavar="INDEX",
                    help="write input INDEX (of --seed) to the current folder (with --save: to the corpus) "
                         "and read it with a traceback")
    ap.add_argument("--make-seeds", action="store_true", help="rewrite tests/io/seeds/ with VTK's writers")
    args = ap.parse_args(argv)
    if args.make_seeds:
        make_seeds()
        print(f"wrote {len(list(SEEDS.iterdir()))} seeds to {SEEDS}")
        return 0
    names = [n for n, _ in seed_files() if not n.endswith(".e")]
    if args.show is not None:
        _, name, data, what = next(inputs(args.seed, args.show, names=names))
        target = (CORPUS / f"fuzz-{args.seed}-{args.show}-{Path(name).stem}{Path(name).suffix}"
                  if args.save else Path(name))
        target.write_bytes(data)
        print(f"input {args.show}: {name}: {what}; written to {target}")
        with tempfile.TemporaryDirectory() as work:
            outcome, detail = read_input(name, data, Path(work), trace=True)
        print(outcome, detail)
        return 0
    clock = time.monotonic()
    save = CORPUS if args.save else None
    counts, failures, slowest = campaign(args.seed, args.count, None if args.count else 60 * args.minutes,
                                         names, save, log=print)
    if args.vtk_count:
        vtk_names = [n for n, _ in seed_files() if n.endswith(".e")]
        more, more_failures, more_slowest = campaign(args.seed, args.vtk_count, None, vtk_names, save,
                                                     log=print)
        counts.update(more)
        slowest.update(more_slowest)
        failures += more_failures
    print(f"seed {args.seed}, {sum(c['inputs'] for c in counts.values()):,} inputs in "
          f"{time.monotonic() - clock:.0f} s")
    print(table(counts, slowest))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
