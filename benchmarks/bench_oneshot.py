"""One-shot `bivar render` of the 616,050-tet LOx Post mesh, process start to written PNG, beside VTK's first frame.

    .venv/bin/python benchmarks/bench_oneshot.py [--size 1024x768] [--methods pt rays auto] [--mode analytic]
                                                 [--runs 1] [--no-vtk]

The mesh is the whole LOx Post grid of VTK's test data (PLOT3D ``postxyz.bin``
+ ``postq.bin``, 38 x 76 x 38 points, 102,675 hexahedra split 6 ways into
616,050 tets; the samples' ``post.vtk`` is an 8,750-tet piece of it). It is
not in the repository: copy ``Data/postxyz.bin`` and ``Data/postq.bin`` of
https://github.com/pyvista/vtk-data into ``out/lox_full/`` (an ignored
folder). The first run writes ``out/lox_full/lox616_tets.vtu`` from them
(bivar's PLOT3D reader, Density as the point scalar), with a starter
transfer function and a fitted camera beside it, so that both renderers
read the same tetrahedra from the same file, at the same size, with the
same camera and (for VTK) the transfer function's 1D part.

Timed, each in a fresh process, by the parent from spawning it to its exit:

- ``bivar render lox616_tets.vtu --tf ... --camera ... --out x.png --method M``
  (the command a user types);
- the same steps through the Python API in a child that stamps each one:
  Python start to its first line (interpreter and site), imports, reading the
  .vtu (with the gradients), the per-mesh preparation, the GL context, the
  first frame (shader compilation and the draw; a second, untimed-by-the-CLI
  frame of the same view gives the draw alone, so compile = first - second),
  writing the PNG;
- VTK: ``vtkXMLUnstructuredGridReader``, ``vtkProjectedTetrahedraMapper`` in an
  off-screen EGL window, the first ``Render()`` finished, the PNG written
  (``vtkPNGWriter``), with the same stamps.

Timings on a shared machine are noisy: the load average is printed before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "out" / "lox_full"
VTU = DATA / "lox616_tets.vtu"
TF, CAMERA = DATA / "lox616_tf.json", DATA / "lox616_camera.json"
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def process_age() -> float:
    """Seconds since this process started (the kernel's start time, 10 ms resolution)."""
    import psutil

    return time.time() - psutil.Process().create_time()


def prepare(size) -> None:
    """Write the tet .vtu, the starter transfer function and the fitted camera once."""
    if VTU.exists() and TF.exists() and CAMERA.exists():
        return
    xyz, q = DATA / "postxyz.bin", DATA / "postq.bin"
    if not (xyz.exists() and q.exists()):
        sys.exit(f"missing {xyz} / {q}: copy Data/postxyz.bin and Data/postq.bin of "
                 "https://github.com/pyvista/vtk-data there (see this script's docstring)")
    import numpy as np

    import bivar
    from bivar.io.grid import RawGrid
    from bivar.io.readers import read_plot3d
    from bivar.io.write_vtu import write_vtu

    mesh = read_plot3d(xyz, q, scalar="Density")
    m = mesh.n_tets
    grid = RawGrid(points=mesh.points, types=np.full(m, 10, np.int64), offsets=np.arange(0, 4 * m + 1, 4),
                   conn=mesh.tets.reshape(-1), point_arrays={mesh.scalar_name: mesh.scalar}, cell_arrays={},
                   active=mesh.scalar_name, notes=[], dims=None)
    write_vtu(grid, VTU)
    bivar.save_tf(bivar.starter_tf(mesh), TF)
    bivar.save_camera(bivar.Camera.fit(mesh, *size), CAMERA)
    print(f"wrote {VTU} ({m:,} tets), {TF.name}, {CAMERA.name}", flush=True)


def bivar_child(out: Path, method: str, mode: str) -> dict:
    stamps = {"start": process_age()}
    clock = time.perf_counter()

    def stamp(name):
        stamps[name] = time.perf_counter() - clock

    import bivar
    from bivar.gl import GLRenderer, GLStats
    from bivar.gl.context import shared_context
    from bivar.plan import prepare_cells
    stamp("import")
    mesh = bivar.read(VTU)
    stamp("read")
    tf, camera = bivar.load_tf(TF), bivar.load_camera(CAMERA)
    cells = prepare_cells(mesh)
    stamp("prepare")
    shared_context()
    stamp("context")
    renderer = GLRenderer(mesh, cells=cells)
    stats = GLStats()
    pixels = renderer.render(tf, camera, mode=mode, method=method, stats=stats)
    stamp("first frame")
    renderer.render(tf, camera, mode=mode, method=method)
    stamp("second frame")
    bivar.Image(pixels, {}).save(out)
    stamp("write")
    stamps["method"] = stats.method
    stamps["rays_tables_s"] = renderer.planner._rays.seconds if renderer.planner._rays is not None else 0.0
    return stamps


def vtk_child(out: Path) -> dict:
    stamps = {"start": process_age()}
    clock = time.perf_counter()

    def stamp(name):
        stamps[name] = time.perf_counter() - clock

    import vtk

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from vtk_property import vtk_volume_property

    from bivar.io.documents import load_camera, load_transfer_function
    stamp("import")
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(VTU))
    reader.Update()
    stamp("read")
    tf, camera = load_transfer_function(TF), load_camera(CAMERA)
    mapper = vtk.vtkProjectedTetrahedraMapper()
    mapper.SetInputConnection(reader.GetOutputPort())
    mapper.SetScalarModeToUsePointData()
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(vtk_volume_property(tf))
    renderer = vtk.vtkRenderer()
    renderer.SetBackground(0, 0, 0)
    renderer.AddVolume(volume)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetAlphaBitPlanes(1)
    window.SetSize(camera.width, camera.height)
    window.AddRenderer(renderer)
    cam = renderer.GetActiveCamera()
    cam.SetPosition(*camera.position)
    cam.SetFocalPoint(*camera.target)
    cam.SetViewUp(*camera.up)
    cam.SetViewAngle(camera.fov_y)
    renderer.ResetCameraClippingRange()
    stamp("context")
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGBA()
    grab.Update()                        # reads the pixels: llvmpipe has drawn them
    stamp("first frame")
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(str(out))
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    stamp("write")
    return stamps


def spawn(command) -> tuple:
    clock = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - clock
    if done.returncode:
        sys.exit(f"{' '.join(map(str, command))} failed:\n{done.stdout}\n{done.stderr}")
    return seconds, done.stdout


def split_text(stamps: dict) -> str:
    names = [n for n in stamps if n not in ("start", "method", "rays_tables_s")]
    parts, last = [f"python start {stamps['start']:.2f}"], 0.0
    for name in names:
        if name == "second frame":
            last = stamps[name]
            continue
        parts.append(f"{name} {stamps[name] - last:.2f}")
        last = stamps[name]
    if "second frame" in stamps:
        draw = stamps["second frame"] - stamps["first frame"]
        parts.append(f"(of the first frame: draw {draw:.2f}, compile and per-frame setup "
                     f"{stamps['first frame'] - stamps['context'] - draw:.2f})")
    return ", ".join(parts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="1024x768")
    parser.add_argument("--methods", nargs="+", default=["pt", "rays", "auto"], choices=["pt", "rays", "auto"])
    parser.add_argument("--mode", default="analytic", choices=["analytic", "approx", "1d"])
    parser.add_argument("--runs", type=int, default=1, help="rounds (each run once per round), each run's fastest reported")
    parser.add_argument("--no-vtk", action="store_true")
    parser.add_argument("--child", choices=["bivar", "vtk"], help=argparse.SUPPRESS)
    parser.add_argument("--method", default="auto", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    work = ROOT / "out" / "bench_oneshot"
    work.mkdir(parents=True, exist_ok=True)
    if args.child:
        stamps = (bivar_child(work / f"api_{args.method}.png", args.method, args.mode) if args.child == "bivar"
                  else vtk_child(work / "vtk.png"))
        print(json.dumps(stamps))
        return 0
    width, height = map(int, args.size.lower().split("x"))
    prepare((width, height))
    camera = json.loads(CAMERA.read_text())
    if (camera["width"], camera["height"]) != (width, height):
        camera["width"], camera["height"] = width, height
        CAMERA.write_text(json.dumps(camera, indent=1))
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    bivar_exe = Path(sys.executable).parent / "bivar"
    # Round by round, every run once per round (a shared machine's speed drifts: each row sees the same
    # rounds), keeping each run's fastest round.
    best = {}
    for _ in range(args.runs):
        for method in args.methods:
            seconds, _ = spawn([bivar_exe, "render", VTU, "--tf", TF, "--camera", CAMERA, "--mode", args.mode,
                                "--method", method, "--out", work / f"cli_{method}.png"])
            api_seconds, text = spawn([sys.executable, __file__, "--child", "bivar", "--method", method,
                                       "--mode", args.mode])
            if method not in best or seconds < best[method][0]:
                best[method] = (seconds, api_seconds, json.loads(text.strip().splitlines()[-1]))
        if not args.no_vtk:
            seconds, text = spawn([sys.executable, __file__, "--child", "vtk"])
            if "vtk" not in best or seconds < best["vtk"][0]:
                best["vtk"] = (seconds, seconds, json.loads(text.strip().splitlines()[-1]))
    rows = []
    for method in args.methods:
        seconds, api_seconds, stamps = best[method]
        rows.append((f"bivar render --method {method} ({stamps['method']})", seconds, api_seconds, stamps))
        print(f"bivar --method {method}: {seconds:.2f} s (API child {api_seconds:.2f} s: {split_text(stamps)})")
    if not args.no_vtk:
        rows.append(("VTK PT 1d, first frame", *best["vtk"]))
        print(f"VTK: {best['vtk'][0]:.2f} s ({split_text(best['vtk'][2])})")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    vtk_s = rows[-1][1] if not args.no_vtk else None
    print(f"\n{width}x{height}, mode {args.mode} (VTK: the transfer function's 1D part), process start to PNG:\n")
    print("| run | seconds | / VTK | split (s) |\n| --- | --- | --- | --- |")
    for name, seconds, _, stamps in rows:
        ratio = f"{seconds / vtk_s:.2f}" if vtk_s else ""
        print(f"| {name} | {seconds:.2f} | {ratio} | {split_text(stamps)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
