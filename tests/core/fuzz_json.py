"""A fixed-seed mutation fuzzer for the `bivar-tf/1` and `bivar-camera/1` parsers.

Each input starts from a valid document (the samples and the spec's example),
gets one to three *structure-aware* mutations (a value replaced by a number
that is huge, tiny, non-finite, a string, a bool, null, a container; a key
removed, added or renamed; nesting made deep; a list made long) and then, for
half of the inputs, *byte-level* mutations of its JSON text (bits flipped,
bytes inserted, deleted, duplicated or cut, odd tokens and non-UTF-8 bytes
spliced in). Every input goes through the same path as a file
(`bivar.core.documents.parse_json_bytes`, then the parser), and what the
parser accepts goes on through the pipeline's checks and a few segments /
rays, which must come out finite.

The ``api`` kind feeds the same mutated widgets to the widget classes directly
(`exercise_api`): the Python API must refuse what the parser refuses, with
the project's own errors.

Outcomes: ``accepted``, ``project_error`` (a `BivarError`: fine), ``other``
(any other exception, or a non-finite result: a bug; the input is kept).

By hand (the README's robustness section gives the counts of a long run)::

    .venv/bin/python tests/core/fuzz_json.py --count 100000 --seed 1
"""
from __future__ import annotations

import copy
import json
import random
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SAMPLES = ROOT / "samples"
CORPUS = HERE / "corpus"

INTERESTING_NUMBERS = [0, -0.0, 1, -1, 2, 0.5, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324, 1e-320,
                       1e-300, 1e300, 3.4e38, 1e39, 1e-45, 1e154, 1e200, 2 ** 31, 2 ** 63, 2 ** 64 + 1,
                       10 ** 30, 10 ** 308, -10 ** 308, float("nan"), float("inf"), float("-inf"), 1e-7, 1e7]
INTERESTING_VALUES = INTERESTING_NUMBERS + ["2", "", "nan", "1e400", "box", True, False, None, [], {}, [1],
                                            [1, 2], [1, 2, 3], [1, 2, 3, 4], [[1, 2, 3]], {"a": 1},
                                            ["box"], "\u0000", "\udcff"[:0] + "\u202e"]
ODD_TOKENS = [b"1e999", b"-1e999", b"NaN", b"Infinity", b"-", b"\"", b"[", b"{", b"]", b"}", b",", b":",
              b"\\u0000", b"\\ud800", b"\xff", b"\xc3", b"\xef\xbb\xbf", b"0" * 400, b"9" * 5000, b" " * 64,
              b"true", b"null", b"[" * 3000, b"{\"a\":" * 200]


def seeds(kind: str) -> list:
    """The valid documents mutation starts from."""
    if kind == "tf":
        files = sorted(SAMPLES.glob("*_tf.json")) + sorted((SAMPLES / "gallery").glob("*_tf.json"))
    else:
        files = sorted(SAMPLES.glob("*_camera.json")) + sorted((SAMPLES / "gallery").glob("*_camera.json"))
    docs = [json.loads(p.read_text()) for p in files]
    if kind == "tf":
        docs.append({"format": "bivar-tf/1", "unit_distance": 0.5, "emission": "paper", "widgets": [
            {"type": "gaussian", "center": [0.6, 1.0], "sigma": [0.05, 0.3], "support": 3.0,
             "color": [0.2, 0.6, 1], "opacity": 8.0},
            {"type": "triangle_bands", "s": [0.0, 1.0], "g": [0.5, 9.0], "period": 0.1, "phase": 0.05,
             "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0}],
            "transfer1d": {"s": [0.0, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]},
            "shading": {"ambient": 0.5, "diffuse": 0.5, "specular": 0.2, "shininess": 16.0},
            "silhouette": {"power": 1.0}})
    return docs


def _paths(node, prefix=()):
    """Every (path, value) in a JSON tree, the root included."""
    yield prefix, node
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for k, value in enumerate(node):
            yield from _paths(value, prefix + (k,))


def _set(doc, path, value):
    if not path:
        return value
    parent = doc
    for step in path[:-1]:
        parent = parent[step]
    parent[path[-1]] = value
    return doc


_DEEP = "__deep_nesting_{}__"


def _deep(rng):
    """A placeholder that `generate` replaces by a value nested this deep in the JSON text
    (a Python tree that deep could not be copied or written without recursing)."""
    return _DEEP.format(rng.choice([17, 40, 1000, 5000]))


def _expand_deep(raw: bytes) -> bytes:
    for depth in (17, 40, 1000, 5000):
        marker = json.dumps(_DEEP.format(depth)).encode()
        raw = raw.replace(marker, b"[" * depth + b"1" + b"]" * depth)
    return raw


def mutate_structure(rng: random.Random, doc):
    """One structure-aware mutation of a parsed document (a copy)."""
    doc = copy.deepcopy(doc)
    path, node = rng.choice(list(_paths(doc)))
    action = rng.randrange(9)
    if action <= 2:                                        # replace with an interesting value
        return _set(doc, path, copy.deepcopy(rng.choice(INTERESTING_VALUES)))
    if action == 3 and isinstance(node, (int, float)) and not isinstance(node, bool):
        return _set(doc, path, node * rng.choice([1e300, 1e-300, -1, 1e30, 1e-30, 10 ** 20]))
    if action == 4 and isinstance(node, dict) and node:    # remove a key
        del node[rng.choice(list(node))]
        return doc
    if action == 5 and isinstance(node, dict):             # add an unknown or a known key
        node[rng.choice(["extra", "type", "sigma", "period", "half_width", "s", "g", "width", "fov_y",
                         "ortho_height", "transfer1d", "rgba"])] = copy.deepcopy(rng.choice(INTERESTING_VALUES))
        return doc
    if action == 6:                                        # deep nesting
        return _set(doc, path, _deep(rng))
    if action == 7 and isinstance(node, list):             # lengthen or shorten a list
        if node and rng.random() < 0.5:
            node.extend(copy.deepcopy(node[-1]) for _ in range(rng.choice([1, 10, 200, 20000])))
        else:
            del node[rng.randrange(len(node) + 1):]
        return doc
    if action == 8 and path and isinstance(path[-1], str) and len(path) >= 1:   # rename a key
        parent = doc
        for step in path[:-1]:
            parent = parent[step]
        parent[path[-1] + rng.choice(["_", "x", "", " "])] = parent.pop(path[-1])
        return doc
    return _set(doc, path, copy.deepcopy(rng.choice(INTERESTING_VALUES)))


def mutate_bytes(rng: random.Random, raw: bytes) -> bytes:
    """One to four byte-level mutations of a document's text."""
    data = bytearray(raw)
    for _ in range(rng.randint(1, 4)):
        action = rng.randrange(6)
        at = rng.randrange(len(data) + 1)
        if action == 0 and data:
            at = min(at, len(data) - 1)
            data[at] ^= 1 << rng.randrange(8)
        elif action == 1:
            data[at:at] = bytes([rng.randrange(256)])
        elif action == 2:
            del data[at:at + rng.randint(1, 16)]
        elif action == 3:
            data[at:at] = data[at:at + rng.randint(1, 64)] * rng.choice([1, 2, 50])
        elif action == 4:
            data[at:at] = rng.choice(ODD_TOKENS)
        else:
            del data[at:]
    return bytes(data)


def generate(kind: str, count: int, seed: int):
    """``count`` mutated inputs (bytes) for ``kind`` ("tf", "camera", or "api": transfer functions whose
    widgets are made in Python), the same for the same seed."""
    rng = random.Random(f"{kind}-{seed}")
    docs = seeds("tf" if kind == "api" else kind)   # the API is fed the transfer functions' widgets
    for _ in range(count):
        doc = rng.choice(docs)
        for _ in range(rng.choice([1, 1, 1, 2, 3])):
            doc = mutate_structure(rng, doc)
        try:
            raw = json.dumps(doc).encode("utf-8", "surrogatepass")
        except (RecursionError, ValueError):
            raw = b"[" * 5000 + b"]" * 5000
        raw = _expand_deep(raw)
        if rng.random() < 0.3:
            raw = mutate_bytes(rng, raw)
        yield raw


_MESH = None


def _mesh():
    global _MESH
    if _MESH is None:
        sys.path.insert(0, str(ROOT / "tests"))
        from support import grid_mesh
        _MESH = grid_mesh(3)
    return _MESH


def exercise_tf(raw: bytes) -> str:
    """Parse a transfer function and, when accepted, integrate a few segments in every mode it has."""
    from bivar.core.documents import parse_json_bytes
    from bivar.core.errors import BivarError, TransferFunctionError
    from bivar.core.integrate import integrate_segments
    from bivar.core.limits import check_ranges
    from bivar.core.transfer import parse_transfer_function

    try:
        tf = parse_transfer_function(parse_json_bytes(raw, TransferFunctionError, "fuzz"))
    except BivarError:
        return "project_error"
    rng = np.random.default_rng(len(raw))
    D, sf, gf, sb, gb = rng.uniform(0, 1.5, 6), *(rng.uniform(-0.2, 2.0, (4, 6)))
    for mode in ("analytic", "approx", "1d") if tf.transfer1d is not None else ("analytic", "approx"):
        try:
            check_ranges(_mesh(), tf, mode, "cpu")
            tau, rgb = integrate_segments(tf, D, sf, gf, sb, gb, mode=mode, n_parts=3)
        except BivarError:
            continue
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(rgb)) and np.all(tau >= 0)):
            raise AssertionError(f"non-finite or negative result in mode {mode}")
    return "accepted"


def exercise_camera(raw: bytes) -> str:
    """Parse a camera and, when accepted, make its rays (for small images) and check them finite."""
    from bivar.core.camera import camera_from_dict
    from bivar.core.documents import parse_json_bytes
    from bivar.core.errors import BivarError, CameraError

    try:
        camera = camera_from_dict(parse_json_bytes(raw, CameraError, "fuzz"))
    except BivarError:
        return "project_error"
    if camera.n_rays <= 1 << 14:
        origins, directions = camera.rays()
        if not (np.all(np.isfinite(origins)) and np.all(np.isfinite(directions))):
            raise AssertionError("non-finite rays")
    return "accepted"


def exercise_api(raw: bytes) -> str:
    """The Python API's way in: a mutated document's widgets made with the widget classes themselves (no
    parser, no range check of a render) and integrated; only the project's errors may come out."""
    import dataclasses

    from bivar.core.documents import parse_json_bytes
    from bivar.core.errors import BivarError, TransferFunctionError
    from bivar.core.integrate import integrate_segments
    from bivar.core.transfer import WIDGET_TYPES, TransferFunction

    try:
        doc = parse_json_bytes(raw, TransferFunctionError, "fuzz")
    except BivarError:
        return "project_error"
    specs = doc.get("widgets") if isinstance(doc, dict) else None
    if not isinstance(specs, list):
        return "project_error"
    widgets = []
    try:
        for spec in specs:
            kind = spec.get("type") if isinstance(spec, dict) else None
            cls = WIDGET_TYPES.get(kind) if isinstance(kind, str) else None
            if cls is None or not {"color", "opacity"} <= set(spec):
                return "project_error"
            names = {f.name for f in dataclasses.fields(cls)}
            widgets.append(cls(**{k: v for k, v in spec.items() if k in names}))
        tf = TransferFunction(widgets=tuple(widgets))
        rng = np.random.default_rng(len(raw))
        D, sf, gf, sb, gb = rng.uniform(0, 1.5, 6), *(rng.uniform(-0.2, 2.0, (4, 6)))
        for mode in ("analytic", "approx"):
            with np.errstate(all="ignore"):   # without a render's range checks, huge values may overflow
                integrate_segments(tf, D, sf, gf, sb, gb, mode=mode, n_parts=3)
    except BivarError:
        return "project_error"
    return "accepted"


EXERCISE = {"tf": exercise_tf, "camera": exercise_camera, "api": exercise_api}


def campaign(kind: str, count: int, seed: int, keep=None) -> dict:
    """Run ``count`` inputs; returns the counts, and the inputs that failed under ``failures``."""
    counts = {"inputs": 0, "accepted": 0, "project_error": 0, "other": 0, "failures": []}
    for raw in generate(kind, count, seed):
        counts["inputs"] += 1
        try:
            counts[EXERCISE[kind](raw)] += 1
        except Exception as error:   # noqa: BLE001 - anything but the project's errors is what we look for
            counts["other"] += 1
            counts["failures"].append((raw, f"{type(error).__name__}: {error}"[:200]))
            if keep is not None:
                keep(kind, raw)
    return counts


def corpus_files(kind: str) -> list:
    return sorted((CORPUS / kind).glob("*.json"))


def main(argv=None) -> int:
    import argparse
    import hashlib

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=20000, help="inputs per parser")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--save", action="store_true", help="add failing inputs to the regression corpus")
    args = parser.parse_args(argv)

    def keep(kind, raw):
        if args.save:
            (CORPUS / kind).mkdir(parents=True, exist_ok=True)
            (CORPUS / kind / f"fuzz-{hashlib.sha1(raw).hexdigest()[:12]}.json").write_bytes(raw)

    print("| parser | inputs | accepted | project errors | anything else | seconds |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for kind in ("tf", "camera", "api"):
        clock = time.perf_counter()
        counts = campaign(kind, args.count, args.seed, keep)
        print(f"| {kind} | {counts['inputs']:,} | {counts['accepted']:,} | {counts['project_error']:,} | "
              f"{counts['other']:,} | {time.perf_counter() - clock:.0f} |")
        for raw, message in counts["failures"][:10]:
            print(f"    {message}  <- {raw[:100]!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
