"""The readers of this checkout against those of an earlier revision, on the samples, in one process.

Usage::

    python benchmarks/bench_readers.py [--before REV] [--rounds N]

The package of REV (default ``bbcb874``, before issue 10's reader rewrite)
is extracted with ``git archive`` into a temporary folder and imported as
``bivar_before`` beside this checkout's ``bivar``; each reader call is then
run N times for both, the order alternating, and the table gives the
minimum CPU time (``time.process_time``: on a shared machine the least
disturbed run) and the ratio after / before.
"""
from __future__ import annotations

import argparse
import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"


def import_before(rev: str, folder: Path):
    """The package `bivar` as it was at `rev`, imported as ``bivar_before``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "addon"], check=True,
                             capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder)
    (folder / "addon").rename(folder / "bivar_before")
    sys.path.insert(0, str(folder))
    return (importlib.import_module("bivar_before.io.readers"),
            importlib.import_module("bivar_before.io.native"))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="bbcb874")
    ap.add_argument("--rounds", type=int, default=40)
    args = ap.parse_args(argv)
    from bivar.io import native, readers
    xyz, q = SAMPLES / "bluntfin" / "bluntfinxyz.bin", SAMPLES / "bluntfin" / "bluntfinq.bin"
    lox_vtu, lox_vtk = SAMPLES / "lox_post" / "post_tets.vtu", SAMPLES / "lox_post" / "post.vtk"
    with tempfile.TemporaryDirectory() as tmp:
        old_readers, old_native = import_before(args.before, Path(tmp))
        cases = [
            ("Blunt Fin PLOT3D (`read_plot3d`)", 1,
             lambda: old_readers.read_plot3d(xyz, q), lambda: readers.read_plot3d(xyz, q)),
            ("LOx `.vtu`, `read_mesh` (CLI; before: through VTK)", 5,
             lambda: old_readers.read_mesh(lox_vtu), lambda: readers.read_mesh(lox_vtu)),
            ("LOx `.vtu`, `read_native` (Blender)", 5,
             lambda: old_native.read_native(lox_vtu), lambda: native.read_native(lox_vtu)),
            ("LOx legacy `.vtk`, `read_mesh` (CLI; before: through VTK)", 5,
             lambda: old_readers.read_mesh(lox_vtk), lambda: readers.read_mesh(lox_vtk)),
        ]
        old_readers.read_mesh(lox_vtu)  # the first call imports VTK: not what is timed
        print(f"before: {args.before}; min CPU time of {args.rounds} (Blunt Fin) or {5 * args.rounds} "
              "alternating runs")
        print("| reader call | before (ms) | after (ms) | after / before |\n| --- | ---: | ---: | ---: |")
        for name, more, before, after in cases:
            times = {before: [], after: []}
            for k in range(args.rounds * more):
                for call in (before, after) if k % 2 else (after, before):
                    start = time.process_time()
                    call()
                    times[call].append(time.process_time() - start)
            a, b = min(times[before]), min(times[after])
            print(f"| {name} | {1e3 * a:.1f} | {1e3 * b:.1f} | {b / a:.2f} |")


if __name__ == "__main__":
    main()
