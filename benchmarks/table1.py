"""The paper's Table 1, our way: frame times of 1d, 2D analytic and 2D approx (N = 10) at 512x512.

    .venv/bin/python benchmarks/table1.py [--sizes bluntfin cylinder_size x38_size deltawing_size]
                                          [--frames 2] [--method pt|rays|auto] [--no-vtk]
                                          [--out out/table1] [--md docs/table1.md]

Rows: every row of the paper's table, in its order. The Blunt Fin (224,874
tets) is the paper's own data set, with the gallery's Gaussian transfer
function and camera; the others (Heatsink, Cylinder, M6 Wing, X38, Delta
Wing) are not public and are replaced by the stand-ins of
``benchmarks/standins.py``, sized like them but made here (the table shows
the paper's tet count beside the stand-in's).
Each size runs in its own process (so that its memory is its own): import +
gradients (time and peak memory), the GL pass's per-mesh preparation, then
for each mode one untimed frame and ``--frames`` frames with the camera
turning 1 degree each (every frame a new visibility order), median reported;
each mode's first frame against the exact CPU reference (``analytic`` for the
2D modes, ``1d`` for 1d and VTK), cached in ``--out`` by bench_gl's
``reference``. VTK's ``vtkProjectedTetrahedraMapper`` renders the same turning
frames with the 1D transfer function in another process (bench_gl's
``VTKPeer``). The paper's FPS (GeForce 8800 GTS) are printed beside ours
(this machine: Mesa llvmpipe on 2 shared CPU cores). ``--method`` picks
the GL path (``pt``, the paper's projected tetrahedra; ``rays``; ``auto``,
the planner's choice, which the table names per row). Writes ``--md``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path


HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from bench_gl import VTKPeer, reference, turning  # noqa: E402
from standins import STANDINS, standin_camera, standin_mesh, standin_tf  # noqa: E402

SIZE = (512, 512)
MODES = (("1d", "1d", 1), ("2D analytic", "analytic", 1), ("2D approx N=10", "approx", 10))
# The paper's Table 1 (FPS on a GeForce 8800 GTS): 1D, 2D analytic, 2D approx.
PAPER = {"Blunt Fin": (224_874, 1.27, 0.16, 0.91), "Heatsink": (121_668, 1.91, 0.23, 1.00),
         "Cylinder": (762_048, 0.42, 0.07, 0.36), "M6 Wing": (287_962, 1.27, 0.11, 1.27),
         "X38": (1_943_483, 0.18, 0.04, 0.18), "Delta Wing": (3_853_502, 0.08, 0.03, 0.07)}
CASES = ("bluntfin", *STANDINS)


def paper_name(case: str) -> str:
    return "Blunt Fin" if case == "bluntfin" else STANDINS[case][0]


def load_case(case: str):
    """(mesh, tf, camera, import seconds): the Blunt Fin from its PLOT3D pair, or a stand-in built here."""
    clock = time.perf_counter()
    if case == "bluntfin":
        from bivar import gallery
        from bivar.io.documents import load_camera, load_transfer_function
        from bivar.io.readers import read_plot3d

        samples = ROOT / "samples"
        item = gallery.entry("bluntfin_gaussian")
        source = gallery.MESHES[item.mesh]
        mesh = read_plot3d(samples / source.files[0], samples / source.files[1], scalar=source.scalar)
        seconds = time.perf_counter() - clock
        camera = dataclasses.replace(load_camera(item.camera_path(samples)), width=SIZE[0], height=SIZE[1])
        return mesh, load_transfer_function(item.tf_path(samples)), camera, seconds
    mesh = standin_mesh(case)
    return mesh, standin_tf(), standin_camera(*SIZE), time.perf_counter() - clock


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # Linux: KiB


def timed_reference(cache: Path, key: str, mesh, tf, camera, mode: str):
    """bench_gl's cached reference, and how long computing it took (kept beside the cache)."""
    note = cache / f"reftime_{key}_{mode}.json"
    clock = time.perf_counter()
    image = reference(cache, key, mesh, tf, camera, mode)
    seconds = time.perf_counter() - clock
    if seconds > 1.0 or not note.exists():   # computed now (a cached one loads in milliseconds)
        note.write_text(json.dumps({"seconds": seconds, "peak_mib": _peak_mib()}))
    return image, json.loads(note.read_text())["seconds"]


def reference_peak_mib(out: Path, case: str, size) -> float | None:
    """The process's peak memory when the size's references were computed (None if not recorded)."""
    key = f"table1_{case}" + ("" if tuple(size) == SIZE else f"_{size[0]}x{size[1]}")
    notes = [out / f"reftime_{key}_{mode}.json" for mode in ("analytic", "1d")]
    peaks = [json.loads(p.read_text()).get("peak_mib") for p in notes if p.exists()]
    return max(peaks) if len(peaks) == 2 and None not in peaks else None


def references(out: Path, case: str, mesh, tf, camera):
    """The CPU references of both modes at 512x512, or at 256x256 where the reference renderer
    refuses 512x512 (its memory estimate over the limit); returns (images, seconds, their camera)."""
    from bivar.core.errors import CostError

    for size in (SIZE, (SIZE[0] // 2, SIZE[1] // 2)):
        view = dataclasses.replace(camera, width=size[0], height=size[1])
        key = f"table1_{case}" + ("" if size == SIZE else f"_{size[0]}x{size[1]}")
        try:
            refs, seconds = {}, {}
            for mode in ("analytic", "1d"):
                refs[mode], seconds[mode] = timed_reference(out, key, mesh, tf, view, mode)
                print(f"  CPU reference {mode} {size[0]}x{size[1]}: {seconds[mode]:.1f} s", flush=True)
            return refs, seconds, view
        except CostError as error:
            print(f"  CPU reference {size[0]}x{size[1]} refused: {error}", flush=True)
    raise SystemExit(f"{case}: no CPU reference fits this machine")


def measure(case: str, frames: int, out: Path, method: str = "pt") -> dict:
    """One size, in this process: import, preparation, frames and errors of every mode."""
    from bivar.core.render import image_error
    from bivar.gl import GLRenderer, GLStats

    load_before = os.getloadavg()[0]
    before = _peak_mib()
    mesh, tf, camera, import_s = load_case(case)
    import_peak = _peak_mib() - before
    arrays = sum(getattr(mesh, k).nbytes for k in ("points", "tets", "scalar", "gradient", "gmag"))
    print(f"{case}: {mesh.n_tets:,} tets, import + gradients {import_s:.2f} s, peak +{import_peak:.0f} MiB",
          flush=True)
    cameras = turning(camera, SIZE, frames)
    refs, ref_s, error_camera = references(out, case, mesh, tf, cameras[0])
    renderer = GLRenderer(mesh)
    rows = []
    for label, mode, n_parts in MODES:
        first = renderer.render(tf, error_camera, mode=mode, n_parts=n_parts, method=method)
        stats = []
        for view in cameras[1:]:
            frame = GLStats()
            renderer.render(tf, view, mode=mode, n_parts=n_parts, stats=frame, method=method)
            stats.append(frame)
        error = image_error(first, refs["1d" if mode == "1d" else "analytic"])
        ms = 1e3 * statistics.median(f.frame for f in stats)
        ran = "/".join(sorted({f.method for f in stats}))
        rows.append({"mode": label, "ms": ms, "rmse": error["rmse"], "max_abs": error["max_abs"],
                     "cells_drawn": stats[-1].cells_drawn, "method": method, "ran": ran})
        print(f"  {label:15s} {method} ({ran}) {ms:8.0f} ms  RMSE {error['rmse']:.1e}  max {error['max_abs']:.1e}",
              flush=True)
    result = {"case": case, "paper": paper_name(case), "n_tets": mesh.n_tets, "import_s": import_s,
              "load_average": [load_before, os.getloadavg()[0]],
              "error_size": [error_camera.width, error_camera.height],
              "import_peak_mib": import_peak, "mesh_mib": arrays / 2**20, "prep_s": renderer.setup_seconds,
              "reference_s": ref_s, "rows": rows, "peak_mib": _peak_mib(), "frames": frames}
    renderer.release()
    return result


def vtk_measure(case: str, frames: int, out: Path) -> dict:
    """VTK's projected tetrahedra on the same mesh and turning cameras, 1D transfer function."""
    from bivar.core.render import image_error

    mesh, tf, camera, _ = load_case(case)
    peer = VTKPeer(mesh, tf, SIZE)
    cameras = turning(camera, SIZE, frames)
    first = peer.render(cameras[0])   # builds VTK's structures
    image = peer.image()
    times = [peer.render(c) for c in cameras[1:]]
    peer.close()
    refs, _, error_camera = references(out, case, mesh, tf, cameras[0])   # cached by the measuring run
    if (error_camera.width, error_camera.height) != SIZE:
        small = VTKPeer(mesh, tf, (error_camera.width, error_camera.height))
        small.render(error_camera)
        image = small.image()
        small.close()
    error = image_error(image, refs["1d"])
    return {"ms": 1e3 * statistics.median(times), "first_ms": 1e3 * first, "rmse": error["rmse"],
            "max_abs": error["max_abs"]}


def child(flag: str, case: str, frames: int, out: Path, method: str = "pt") -> dict | None:
    """Run one measurement in a fresh process; None (and the reason printed) if it failed."""
    path = out / f"{case}{'_vtk' if flag == '--vtk' else ''}.json"
    path.unlink(missing_ok=True)
    proc = subprocess.run([sys.executable, __file__, flag, case, "--frames", str(frames), "--out", str(out),
                           "--method", method])
    if proc.returncode != 0 or not path.exists():
        print(f"{case}: {flag} exited with {proc.returncode}", flush=True)
        return None
    return json.loads(path.read_text())


def _path(row: dict) -> str:
    """The GL path of a row: the method asked for, and with auto what it ran (rows of old runs: pt)."""
    method = row.get("method", "pt")
    return f"auto: {row['ran']}" if method == "auto" else method


def _fps(ms: float) -> str:
    return f"{1e3 / ms:.2f}"


def _load_note(results: dict) -> str:
    loads = [v for r in results.values() for v in r.get("load_average", [])]
    if not loads:
        return ""
    return (f"The machine was shared with other work: load average (1 minute) {min(loads):.1f} to "
            f"{max(loads):.1f} during these runs, on 2 cores, so each number may be off by tens of percent.")


def markdown(results: dict, failed: dict, out: Path) -> str:
    lines = ["# Table 1, our way", "",
             "Frame time at 512x512 of the three modes of the paper's Table 1 (`1d`, 2D Gaussian "
             "`analytic`, 2D Gaussian `approx` with N = 10), each mode's error against the exact CPU "
             "reference (RMSE / max abs over premultiplied RGBA; the 2D modes against `analytic`, 1d "
             "and VTK against `1d`), the paper's FPS beside (GeForce 8800 GTS, 2008) and VTK's "
             "projected tetrahedra (`vtkProjectedTetrahedraMapper`, 1D transfer function) on the same "
             "mesh and cameras. Here: Mesa llvmpipe (a CPU rasterizer) on 2 shared cores, no GPU, one run, "
             "so FPS are not comparable in absolute terms; the ratios between modes are. Each frame time "
             f"is the median of {', '.join(sorted({str(r['frames']) for r in results.values()})) or '-'} "
             "timed frame(s) after an untimed one, the camera turning 1 degree per frame (a new visibility order "
             "each time, as VTK sorts every frame). The last column names the GL path: `pt` (the paper's "
             "projected tetrahedra), `rays` (ray casting through the cells) or `auto` with what the planner "
             "ran (`--method`). " + _load_note(results),
             "",
             "Generated by `benchmarks/table1.py`. Only the Blunt Fin is the paper's data set (with the "
             "transfer function and camera of the gallery's two-Gaussian entry, `bluntfin_gaussian`). "
             "The other rows are **stand-ins** sized like the paper's "
             f"{', '.join(STANDINS[c][0] for c in STANDINS)} (`benchmarks/standins.py`; the paper's "
             "meshes are not public): structured grids of hexahedra over the unit cube, sheared and "
             "bent, split 6 ways into tetrahedra, with an analytic field (a bent tanh front over a slow "
             "ramp) and one 2D Gaussian on the front. They match the paper's meshes in size only.",
             "",
             "| data | tets in the paper | tets here | mode | paper FPS | FPS here | ms/frame | / VTK | RMSE "
             "| max abs | cells drawn | GL path |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for case in CASES:
        if case not in results and case not in failed:
            continue
        name = paper_name(case)
        paper = PAPER[name]
        label = name if case == "bluntfin" else f"stand-in ({name} size)"
        if case in failed:
            lines.append(f"| {label} | {paper[0]:,} | - | - | {paper[1]} / {paper[2]} / {paper[3]} | "
                         f"not measured: {failed[case]} | | | | | | |")
            continue
        r = results[case]
        vtk = r.get("vtk")
        mark = "" if tuple(r["error_size"]) == SIZE else " *"
        for k, row in enumerate(r["rows"]):
            ratio = f"{row['ms'] / vtk['ms']:.2f}" if vtk else "-"
            lines.append(f"| {label if k == 0 else ''} | {paper[0]:,} | {r['n_tets']:,} | {row['mode']} | "
                         f"{paper[1 + k]} | "
                         f"{_fps(row['ms'])} | {row['ms']:.0f} | {ratio} | {row['rmse']:.1e}{mark} | "
                         f"{row['max_abs']:.1e}{mark} | {row['cells_drawn']:,} | {_path(row)} |")
        if vtk:
            lines.append(f"| | | | VTK PT 1d | - | {_fps(vtk['ms'])} | {vtk['ms']:.0f} (first {vtk['first_ms']:.0f}) "
                         f"| 1.00 | {vtk['rmse']:.1e}{mark} | {vtk['max_abs']:.1e}{mark} | {r['n_tets']:,} | "
                         "VTK PT |")
        else:
            lines.append(f"| | | | VTK PT 1d | - | not measured: {r.get('vtk_failed', 'skipped (--no-vtk)')} "
                         "| | | | | | |")
    small = [paper_name(c) for c, r in results.items() if tuple(r["error_size"]) != SIZE]
    if small:
        lines += ["", f"\\* Errors at {SIZE[0] // 2}x{SIZE[1] // 2} (the same camera and mode, the GL frame "
                  f"rendered at that size too) for {', '.join(small)}: the exact CPU reference refuses "
                  f"{SIZE[0]}x{SIZE[1]} there, as its estimate of the time or the memory the segments "
                  "need is over the bounds of `bivar.core.limits` (the run's output names which). The frame "
                  f"times are at {SIZE[0]}x{SIZE[1]}."]
    lines += ["", "Frame time of `analytic` over that of `approx` N = 10 (above 1: approx is faster; the "
              "paper's finding):", "",
              "| data | paper | here |", "| --- | --- | --- |"]
    for case, r in results.items():
        paper = PAPER[r["paper"]]
        ms = {row["mode"]: row["ms"] for row in r["rows"]}
        lines.append(f"| {r['paper'] if case == 'bluntfin' else 'stand-in, ' + r['paper'] + ' size'} | "
                     f"{paper[3] / paper[2]:.1f} | {ms['2D analytic'] / ms['2D approx N=10']:.2f} |")
    if results:
        ratios = [next(r["ms"] for r in res["rows"] if r["mode"] == "2D analytic")
                  / next(r["ms"] for r in res["rows"] if r["mode"] == "2D approx N=10") for res in results.values()]
        paper = [PAPER[res["paper"]][3] / PAPER[res["paper"]][2] for res in results.values()]
        lines += ["", f"Reading: that ratio is {min(ratios):.2f}-{max(ratios):.2f} here, against "
                  f"{min(paper):.1f}-{max(paper):.1f} in the paper. The paper's analytic "
                  "Gaussian went through table look-ups per fragment; this GPU pass evaluates erf in the "
                  "shader and, where one widget alone lights a cell (weighted emission), closes the "
                  "colour integral as c (1 - e^-tau), so the exact mode costs about what the "
                  "approximation does, with errors near float32 rounding instead of 1e-4 to 1e-3. Both 2D "
                  "modes draw only the cells whose (s, g) range meets a widget, while VTK's projected "
                  "tetrahedra (and our `1d` where the 1D function spans most values) draw every cell: "
                  "the larger the mesh, the more that culling is worth."]
    lines += ["", "Per size: import + gradients (Blunt Fin: reading the PLOT3D pair; stand-ins: building "
              "the grid, the split and `build_mesh`'s validation and gradients), the peak memory that step "
              "added, the mesh's arrays, the GL pass's per-mesh preparation, the exact CPU references (at the size "
              "given, computed once, cached in `out/table1/`), the whole process's peak memory and the "
              "wall time of the size's run (with any reference it had to compute), and the peak memory of the "
              "run that computed the references.", "",
              "| data | tets | import + gradients | import peak memory | mesh arrays | GL preparation | "
              "CPU reference analytic / 1d | process peak memory | wall | peak memory with the references |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for case, r in results.items():
        lines.append(f"| {r['paper'] if case == 'bluntfin' else 'stand-in, ' + r['paper'] + ' size'} | "
                     f"{r['n_tets']:,} | {r['import_s']:.2f} s | +{r['import_peak_mib']:.0f} MiB | "
                     f"{r['mesh_mib']:.0f} MiB | {r['prep_s']:.2f} s | {r['reference_s']['analytic']:.1f} s / "
                     f"{r['reference_s']['1d']:.1f} s at {r['error_size'][0]}x{r['error_size'][1]} | "
                     f"{r['peak_mib']:.0f} MiB | {r['wall_s']:.0f} s | "
                     + (f"{peak:.0f} MiB |" if (peak := reference_peak_mib(out, case, r["error_size"]))
                        else "not recorded |"))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", nargs="*", default=list(CASES), choices=CASES,
                        help="sizes to measure (none, with --reuse: only rebuild the table)")
    parser.add_argument("--frames", type=int, default=2, help="timed turning frames per mode (after one untimed)")
    parser.add_argument("--method", default="pt", choices=["pt", "rays", "auto"],
                        help="the GL path: projected tetrahedra (the paper's), ray casting, or the planner's choice")
    parser.add_argument("--no-vtk", action="store_true")
    parser.add_argument("--out", default=str(ROOT / "out" / "table1"))
    parser.add_argument("--md", default=str(ROOT / "docs" / "table1.md"))
    parser.add_argument("--reuse", action="store_true",
                        help="also put the sizes not in --sizes into the table, from their last run's results "
                             "in --out")
    parser.add_argument("--measure", choices=CASES, help=argparse.SUPPRESS)
    parser.add_argument("--vtk", choices=CASES, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.measure:
        (out / f"{args.measure}.json").write_text(json.dumps(measure(args.measure, args.frames, out, args.method),
                                                             indent=1))
        return 0
    if args.vtk:
        (out / f"{args.vtk}_vtk.json").write_text(json.dumps(vtk_measure(args.vtk, args.frames, out), indent=1))
        return 0
    results, failed = {}, {}
    for case in CASES:
        if case not in args.sizes:
            if args.reuse and (out / f"{case}_table1.json").exists():
                results[case] = json.loads((out / f"{case}_table1.json").read_text())
            continue
        clock = time.perf_counter()
        result = child("--measure", case, args.frames, out, args.method)
        if result is None:
            failed[case] = "the run failed (see the benchmark's output)"
            continue
        if not args.no_vtk:
            vtk = child("--vtk", case, args.frames, out)
            if vtk is None:
                result["vtk_failed"] = "VTK's run failed"
            else:
                result["vtk"] = vtk
        result["wall_s"] = time.perf_counter() - clock
        results[case] = result
        (out / f"{case}_table1.json").write_text(json.dumps(result, indent=1))
    text = markdown(results, failed, out)
    Path(args.md).write_text(text, encoding="utf-8")
    print(text)
    print(f"wrote {args.md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
