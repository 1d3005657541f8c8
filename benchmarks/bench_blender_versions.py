"""What an artist waits for in each Blender of the matrix: add-on start, first viewport image, F12, memory.

    .venv/bin/python benchmarks/bench_blender_versions.py [--blenders 4.2,5.0] [--width 1920 --height 1080]

For each Blender of pyproject.toml's ``[tool.bivar.blenders]`` (its venv, as
the tests use) and each mesh (the Blunt Fin sample, 224,874 tets, and a
609,684-tet stand-in grid, `standins.standin_points` at 47 x 47 x 46 cells,
written once as a .vtu), a fresh bpy process (``--child``) installs the
built extension zip and measures:

- ``import``: ``import bpy`` plus installing and enabling the extension;
- ``mesh``: File > Import of the mesh (read, check, store in the .blend);
- ``first render``: a 1x1 F12, which gives 4.2-5.0 their GPU context and
  builds the mesh's GPU pass (cell tables, culling boxes) once;
- ``viewport``: then the first viewport image, the drawing function on a
  512x512 offscreen with the camera's matrices;
- ``F12``: ``bpy.ops.render.render()`` at the given size (the first render of
  the mesh at that size: culling tables, sort, bands, result);
- ``path``: which path the F12 drew the volume with (the volume's Method is Auto: projected
  tetrahedra or ray casting, as the cost model chose);
- ``peak``: the process's peak resident memory (``ru_maxrss``).

Prints one table (Markdown) with a row per Blender and mesh. The machine's
load moves these numbers by tens of percent: run it on a quiet machine.
"""
from __future__ import annotations

import argparse
import atexit
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID_SHAPE = (47, 47, 46)   # 6 tets per cell: 609,684


def grid_file(folder: Path) -> Path:
    """The ~600k-tet stand-in as a .vtu (numpy only), and its transfer function beside it."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import numpy as np

    from bivar.core.tetrahedralize import freudenthal_structured
    from bivar.io.grid import RawGrid
    from bivar.io.write_vtu import write_vtu
    from standins import standin_field, standin_points, standin_tf

    path = folder / "grid600k.vtu"
    points = standin_points(GRID_SHAPE)
    tets = freudenthal_structured(tuple(n + 1 for n in GRID_SHAPE), points).astype(np.int64)
    grid = RawGrid(points, types=np.full(len(tets), 10, np.int64), offsets=np.arange(0, 4 * len(tets) + 1, 4),
                   conn=tets.ravel(), point_arrays={"f": standin_field(points)}, active="f")
    write_vtu(grid, path)
    tf = standin_tf()
    doc = {"format": "bivar-tf/1", "unit_distance": tf.unit_distance,
           "widgets": [{"type": "gaussian", "center": list(w.center), "sigma": list(w.sigma), "support": 3.0,
                        "color": list(w.color), "opacity": w.opacity} for w in tf.widgets]}
    (folder / "grid600k_tf.json").write_text(json.dumps(doc))
    return path


def child(zip_path: str, mesh: str, tf: str, width: int, height: int) -> dict:
    """Runs inside one Blender's bpy: the measurements of one mesh."""
    import resource
    clock = time.perf_counter()
    import bpy
    import mathutils
    out = {"blender": bpy.app.version_string}
    assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                    enable_on_install=True) == {"FINISHED"}
    out["import"] = time.perf_counter() - clock
    import importlib
    sub = lambda name: importlib.import_module(f"bl_ext.user_default.bivar.{name}")  # noqa: E731
    engine, storage, viewport, gpu_pass = (sub(f"blender.{n}") for n in ("engine", "storage", "viewport", "gpu_pass"))
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    clock = time.perf_counter()
    assert bpy.ops.import_mesh.bivar_tets(filepath=mesh) == {"FINISHED"}
    out["mesh"] = time.perf_counter() - clock
    obj = bpy.context.active_object
    assert bpy.ops.bivar.tf_import(filepath=tf, new_tree=True) == {"FINISHED"}
    out["tets"] = storage.load_object(obj).n_tets
    scene = bpy.context.scene
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    points = storage.load_object(obj).points
    centre = mathutils.Vector(points.mean(axis=0).tolist())
    radius = float(((points - points.mean(axis=0)) ** 2).sum(axis=1).max() ** 0.5)
    cam.location = centre + mathutils.Vector((1.2, -1.6, 0.9)).normalized() * 2.6 * radius
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    cam.data.clip_end = 100.0 * radius
    scene.render.engine = engine.ENGINE_ID
    scene.render.film_transparent = True
    scene.render.resolution_percentage = 100
    scene.render.resolution_x = scene.render.resolution_y = 1
    bpy.context.view_layer.update()
    clock = time.perf_counter()
    bpy.ops.render.render()                  # 1x1: the GPU context (4.2-5.0 need one render first)
    out["gpu"] = time.perf_counter() - clock
    import gpu
    dg = bpy.context.evaluated_depsgraph_get()
    V = cam.matrix_world.normalized().inverted()
    P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=512, y=512)
    offscreen = gpu.types.GPUOffScreen(512, 512, format="RGBA32F")
    with offscreen.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
        clock = time.perf_counter()
        viewport.draw_view(dg, V, P, 512, 512, depth=True)
        coverage = float(gpu_pass.read_pixels(fb, 512, 512)[..., 3].mean())
        out["viewport"] = time.perf_counter() - clock
    offscreen.free()
    scene.render.resolution_x, scene.render.resolution_y = width, height
    bpy.context.view_layer.update()
    clock = time.perf_counter()
    bpy.ops.render.render()
    out["F12"] = time.perf_counter() - clock
    volumes = sub("blender.volumes")
    out["path"] = volumes.STATS.get(obj.name_full, {}).get("method", "pt")   # which path the F12 took
    out["coverage"] = coverage
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--blenders", default="", help="comma-separated labels (default: all configured)")
    parser.add_argument("--width", type=int, default=1920)
    parser.add_argument("--height", type=int, default=1080)
    parser.add_argument("--child", nargs=3, metavar=("ZIP", "MESH", "TF"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print("BENCH " + json.dumps(child(*args.child, args.width, args.height)), flush=True)
        os._exit(0)   # 4.2 and 4.5 can crash or hang at exit after a render (docs/blender.md)
    sys.path.insert(0, str(ROOT / "tests" / "blender"))
    sys.path.insert(0, str(ROOT / "scripts"))
    import build_extension
    from harness import blender_python, selected_blenders
    if args.blenders:
        os.environ["BIVAR_BLENDERS"] = args.blenders
    start_load = os.getloadavg()
    print(f"load average at the start: {start_load[0]:.1f} {start_load[1]:.1f} {start_load[2]:.1f}",
          file=sys.stderr, flush=True)
    work = Path(tempfile.mkdtemp(prefix="bivar_bench_versions_"))   # the zip, the 610k grid: removed at exit
    atexit.register(shutil.rmtree, work, True)
    assert build_extension.main(["--out", str(work)]) == 0
    zip_path = work / f"bivar-{build_extension.package_version()}.zip"
    meshes = {"Blunt Fin": (ROOT / "samples/bluntfin/bluntfin_tets.vtu", ROOT / "samples/bluntfin_tf.json"),
              "grid 610k": (grid_file(work), work / "grid600k_tf.json")}
    rows = []
    for label in selected_blenders():
        for name, (mesh, tf) in meshes.items():
            user = Path(tempfile.mkdtemp(prefix="user_", dir=work))
            env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
            env.pop("PYTHONPATH", None)
            proc = subprocess.run([str(blender_python(label)), __file__, "--child", str(zip_path), str(mesh), str(tf),
                                   "--width", str(args.width), "--height", str(args.height)],
                                  capture_output=True, text=True, env=env, cwd=work, timeout=1200)
            line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("BENCH ")), None)
            if line is None:
                print(f"Blender {label}, {name}: failed (status {proc.returncode})\n{proc.stderr[-2000:]}",
                      file=sys.stderr)
                continue
            rows.append((label, name, json.loads(line[6:])))
            print(f"Blender {label}, {name}: done", file=sys.stderr, flush=True)
    load = os.getloadavg()
    print(f"\n{args.width}x{args.height} F12, 512x512 viewport; load average (1, 5, 15 min) "
          f"{start_load[0]:.1f} {start_load[1]:.1f} {start_load[2]:.1f} at the start, "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} at the end\n")
    print("| Blender | mesh | tets | import s | mesh import s | first render (1x1) s | first viewport s | "
          f"F12 {args.width}x{args.height} s | F12 path | peak MB |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |")
    for _label, name, r in rows:
        print(f"| {r['blender']} | {name} | {r['tets']:,} | {r['import']:.2f} | {r['mesh']:.2f} | {r['gpu']:.2f} | "
              f"{r['viewport']:.2f} | {r['F12']:.2f} | {r.get('path', 'pt')} | {r['peak_mb']:,.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
