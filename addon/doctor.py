"""`bivar doctor`: what this machine can render, and at what cost.

One report, as a table or as JSON: the OpenGL context the gl backend gets
(vendor, renderer, version, EGL, the texture and uniform-block limits the pass
needs), whether Blender's `gpu` module can draw here (checked in a child
process with bpy and a timeout, so a missing or crashing Blender cannot take
this process down), the memory and time limits of `bivar.core.limits`, and a
small frame timed in every mode on both backends (a 6^3-cell grid, 64x64
pixels), so "will it run, and how fast" has an answer before a real render.
"""
from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

BLENDER_TIMEOUT = 120.0
PROBE_SIZE = 64

# Run in a child process: a 1x1 render through a RenderEngine with a GPU
# context (headless bpy needs one before `gpu` may draw), which draws one
# full-screen triangle into an offscreen and reads a pixel back.
_BLENDER_PROBE = r'''
import json, sys
result = {"bpy": None, "gpu_draws": False, "backend": None, "error": None}
try:
    import bpy
    result["bpy"] = bpy.app.version_string
except Exception as exc:
    result["error"] = f"bpy not importable: {exc}"
    print(json.dumps(result)); sys.exit(0)
import gpu
from gpu_extras.batch import batch_for_shader

class ProbeEngine(bpy.types.RenderEngine):
    bl_idname = "BIVAR_DOCTOR_PROBE"
    bl_label = "bivar doctor probe"
    bl_use_gpu_context = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)

    def render(self, depsgraph):
        try:
            result["backend"] = gpu.platform.backend_type_get()
            offscreen = gpu.types.GPUOffScreen(4, 4)
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                shader = gpu.shader.from_builtin("UNIFORM_COLOR")
                batch = batch_for_shader(shader, "TRIS", {"pos": [(-1, -1, 0), (3, -1, 0), (-1, 3, 0)]})
                shader.uniform_float("color", (0.25, 0.5, 0.75, 1.0))
                batch.draw(shader)
                buffer = fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")
            offscreen.free()
            pixel = [float(v) for v in buffer.to_list()[0][0]]
            result["pixel"] = pixel
            result["gpu_draws"] = abs(pixel[0] - 0.25) < 0.01 and abs(pixel[3] - 1.0) < 0.01
            result["renderer"] = gpu.platform.renderer_get()
            result["version"] = gpu.platform.version_get()
        except Exception as exc:
            result["error"] = f"{type(exc).__name__}: {exc}"

bpy.utils.register_class(ProbeEngine)
scene = bpy.context.scene
scene.render.engine = "BIVAR_DOCTOR_PROBE"
scene.render.resolution_x = scene.render.resolution_y = 1
scene.render.resolution_percentage = 100
try:
    bpy.ops.render.render()
except Exception as exc:
    result["error"] = result["error"] or f"render failed: {exc}"
print("BIVAR_DOCTOR " + json.dumps(result))
'''


def _numpy_umath():
    try:
        from numpy._core import _multiarray_umath as umath   # numpy 2
    except ImportError:
        from numpy.core import _multiarray_umath as umath    # numpy 1.26
    return umath


def avx512_off() -> str:
    """The NPY_DISABLE_CPU_FEATURES value that keeps numpy off its AVX-512 kernels (numpy 1.26 and 2).

    How the suite simulates a CPU without AVX-512 on one with it.
    """
    return " ".join(name for name in _numpy_umath().__cpu_dispatch__ if "AVX512" in name or name == "X86_V4")


def cpu_report() -> dict:
    """The CPU and the numerical libraries numpy runs on here: what a cross-machine difference is read from.

    numpy picks its SIMD kernels (exp, log, sin, ... differ in the last bits
    between AVX2 and AVX-512) at import, from ``__cpu_dispatch__`` less what
    NPY_DISABLE_CPU_FEATURES switches off; OpenBLAS picks its kernels by core
    type (OPENBLAS_CORETYPE overrides).
    """
    umath = _numpy_umath()
    model, flags = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as cpuinfo:
            for line in cpuinfo:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and model == (platform.processor() or platform.machine()):
                    model = value.strip()
                elif key.strip() == "flags" and not flags:
                    flags = set(value.split())
    except OSError:
        pass
    features = umath.__cpu_features__
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        blas = f"{blas.get('name')} {blas.get('version')}"
    except Exception:   # numpy builds differ in what show_config knows; the BLAS is informative only
        blas = "unknown"
    return {"model": model, "numpy_baseline": list(umath.__cpu_baseline__),
            "numpy_dispatch": [name for name in umath.__cpu_dispatch__ if features.get(name)],
            "numpy_dispatch_off": [name for name in umath.__cpu_dispatch__ if not features.get(name)],
            # numpy's AVX-512 kernels in use (numpy 2 keeps the CPU's own flag in __cpu_features__
            # when NPY_DISABLE_CPU_FEATURES turns the kernels off), and what the CPU itself has
            "avx512": any(features.get(name) and ("AVX512" in name or name == "X86_V4")
                          for name in umath.__cpu_dispatch__),
            "cpu_avx512": "avx512f" in flags if flags else bool(features.get("AVX512F")),
            "disabled": os.environ.get("NPY_DISABLE_CPU_FEATURES", ""),
            "blas": blas, "blas_coretype": os.environ.get("OPENBLAS_CORETYPE", "")}


def gl_report() -> dict:
    """The gl backend's context: vendor, renderer, version, limits; or why there is none."""
    from .core.errors import BivarError
    from .gl.context import Active, egl_available, shared_context

    out = {"egl": egl_available(), "context": False}
    try:
        ctx = shared_context()
    except BivarError as error:
        out["error"] = str(error)
        return out
    with Active(ctx):
        info = dict(ctx.info)
    out.update(context=True, backend="EGL (headless, moderngl)", version_code=int(ctx.version_code))
    for key in ("GL_VENDOR", "GL_RENDERER", "GL_VERSION", "GL_MAX_TEXTURE_SIZE",
                "GL_MAX_RENDERBUFFER_SIZE", "GL_MAX_UNIFORM_BLOCK_SIZE", "GL_MAX_TEXTURE_IMAGE_UNITS",
                "GL_MAX_VIEWPORT_DIMS"):
        value = info.get(key)
        out[key] = list(value) if isinstance(value, tuple) else value
    return out


def cost_model_report(calibrate: bool = False) -> dict:
    """Whether auto's cost model (`bivar.gl.calibrate`) is kept on this machine; with `calibrate`, fit it now."""
    from .gl.calibrate import fit_and_keep, model_path
    from .gl.renderer import GLRenderer

    path = model_path()
    out = {"path": str(path), "kept": path.is_file()}
    if calibrate:
        clock = time.perf_counter()
        fit_and_keep(GLRenderer)
        out.update(fitted_seconds=time.perf_counter() - clock, kept=path.is_file())
    return out


def blender_report(timeout: float = BLENDER_TIMEOUT) -> dict:
    """Whether Blender's `gpu` module can draw here: a child process with bpy, killed after ``timeout`` s."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="bivar-doctor-") as home:
        env["BLENDER_USER_RESOURCES"] = home
        clock = time.perf_counter()
        try:
            done = subprocess.run([sys.executable, "-c", _BLENDER_PROBE], capture_output=True, text=True,
                                  timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return {"bpy": None, "gpu_draws": False, "error": f"no answer within {timeout:.0f} s"}
        seconds = time.perf_counter() - clock
    for line in done.stdout.splitlines():
        if line.startswith("BIVAR_DOCTOR "):
            report = json.loads(line[len("BIVAR_DOCTOR "):])
            report["seconds"] = seconds
            return report
        if line.startswith("{"):
            return json.loads(line)
    tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
    return {"bpy": None, "gpu_draws": False, "error": f"the bpy child ended with status {done.returncode}: {tail}"}


def _probe_scene():
    from .core.camera import Camera
    from .core.mesh import build_mesh
    from .core.tetrahedralize import freudenthal_structured
    from .core.transfer import parse_transfer_function

    n = 6
    axis = np.linspace(0.0, 1.0, n + 1)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    points = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    field = points[:, 0] + 0.5 * points[:, 1] * points[:, 2]
    mesh = build_mesh(points, freudenthal_structured((n + 1,) * 3, points), field, scalar_name="probe")
    tf = parse_transfer_function({"format": "bivar-tf/1", "emission": "paper", "widgets": [
        {"type": "gaussian", "center": [0.6, 1.0], "sigma": [0.2, 0.5], "color": [1, 0.6, 0.2], "opacity": 3},
        {"type": "sine_bands", "s": [0, 2], "g": [0, 5], "period": 0.25, "color": [0.2, 0.5, 1], "opacity": 2}],
        "transfer1d": {"s": [0, 0.7, 1.5], "rgba": [[0, 0, 0, 0], [1, 0.5, 0.2, 3], [0.2, 0.5, 1, 1]]}})
    camera = Camera([2.4, -1.6, 1.8], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=PROBE_SIZE, height=PROBE_SIZE)
    return mesh, tf, camera


def mode_report(gl_ok: bool) -> list:
    """One small frame per (backend, mode): runs or not, milliseconds, error against the CPU reference."""
    from .api import Renderer
    from .core.errors import BivarError
    from .core.render import image_error

    mesh, tf, camera = _probe_scene()
    rows, reference = [], {}
    for backend in ("cpu", "gl"):
        with Renderer(mesh, backend=backend) as renderer:
            for mode in ("analytic", "approx", "1d"):
                row = {"backend": backend, "mode": mode, "runs": False, "pixels": camera.n_rays, "tets": mesh.n_tets}
                try:
                    if backend == "gl" and not gl_ok:
                        raise BivarError("no GL context (see gl above)")
                    if backend == "gl":   # compile each mode's program once, untimed
                        renderer.render(tf, camera, mode=mode, warn_bands=False)
                    clock = time.perf_counter()
                    image = renderer.render(tf, camera, mode=mode, warn_bands=False).pixels
                    row["ms"] = 1e3 * (time.perf_counter() - clock)
                    row["runs"] = True
                    if backend == "cpu":
                        reference[mode] = image
                    elif mode in reference:
                        row["max_abs_vs_cpu"] = image_error(image, reference[mode])["max_abs"]
                except BivarError as error:
                    row["error"] = str(error)
                rows.append(row)
    return rows


def collect(blender: bool = True, timeout: float = BLENDER_TIMEOUT, calibrate: bool = False) -> dict:
    """Everything `bivar doctor` reports, as plain data (with `calibrate`, auto's cost model fitted first)."""
    from .core import limits

    report = {"python": platform.python_version(), "numpy": np.__version__, "platform": platform.platform(),
              "cpus": os.cpu_count(), "memory_available": limits.available_memory(),
              "memory_limit": limits.memory_limit(), "time_limit_s": limits.time_limit_seconds()}
    report["cpu"] = cpu_report()
    report["gl"] = gl_report()
    report["blender"] = blender_report(timeout) if blender else {"skipped": True}
    report["modes"] = mode_report(report["gl"]["context"])
    report["cost_model"] = cost_model_report(calibrate) if report["gl"]["context"] else {"kept": False}
    return report


def format_table(report: dict) -> str:
    """The report as one two-column table (and the per-mode rows)."""
    gl, bl, cpu = report["gl"], report["blender"], report["cpu"]
    lines = [
        ("python / numpy", f"{report['python']} / {report['numpy']} on {report['platform']}, {report['cpus']} CPUs"),
        ("CPU", f"{cpu['model']}; AVX-512 {'present' if cpu['cpu_avx512'] else 'absent'}, numpy's AVX-512 "
                f"kernels {'in use' if cpu['avx512'] else 'not used'}"
                + (f" (NPY_DISABLE_CPU_FEATURES={cpu['disabled']})" if cpu["disabled"] else "")),
        ("numpy SIMD", " ".join(cpu["numpy_baseline"] + cpu["numpy_dispatch"])
                       + (f"; not used: {' '.join(cpu['numpy_dispatch_off'])}" if cpu["numpy_dispatch_off"] else "")),
        ("BLAS", cpu["blas"] + (f" (OPENBLAS_CORETYPE={cpu['blas_coretype']})" if cpu["blas_coretype"] else "")),
        ("memory", f"{report['memory_available'] / 1e9:.3g} GB available; a step may take {report['memory_limit'] / 1e9:.3g} GB"),
        ("time limit", f"{report['time_limit_s']:.0f} s estimated per render (BIVAR_MAX_SECONDS)"),
        ("EGL", "libEGL found" if gl["egl"] else "libEGL not found"),
    ]
    if gl["context"]:
        lines += [
            ("GL vendor", gl["GL_VENDOR"]), ("GL renderer", gl["GL_RENDERER"]),
            ("GL version", f"{gl['GL_VERSION']}, on {gl['backend']}"),
            ("max texture size", f"{gl['GL_MAX_TEXTURE_SIZE']} (cell table rows, F/B table)"),
            ("max render target", f"{gl['GL_MAX_RENDERBUFFER_SIZE']} px, viewport {gl['GL_MAX_VIEWPORT_DIMS']}"),
            ("max uniform block", f"{gl['GL_MAX_UNIFORM_BLOCK_SIZE']} bytes (widgets and 1D knots)"),
        ]
        cost = report["cost_model"]
        lines.append(("auto's cost model", (f"fitted in {cost['fitted_seconds']:.1f} s, " if "fitted_seconds" in cost
                                            else "") + (f"kept in {cost['path']}" if cost["kept"] else
                                                        "not fitted on this machine (--calibrate fits it, about "
                                                        "10 s; until then auto uses the cells-per-pixel rule)")))
    else:
        lines.append(("GL context", f"none: {gl.get('error')}"))
    if bl.get("skipped"):
        lines.append(("Blender gpu", "not checked (--no-blender)"))
    elif bl.get("bpy") is None:
        lines.append(("Blender gpu", f"bpy not usable: {bl.get('error')}"))
    else:
        state = "draws" if bl["gpu_draws"] else f"cannot draw ({bl.get('error')})"
        lines.append(("Blender gpu", f"bpy {bl['bpy']}, {bl.get('backend')} backend, {state}"
                                     + (f"; {bl.get('renderer')}" if bl.get("renderer") else "")
                                     + (f" ({bl['seconds']:.1f} s to check)" if "seconds" in bl else "")))
    for row in report["modes"]:
        key = f"{row['backend']} {row['mode']}"
        if row["runs"]:
            extra = f", max abs {row['max_abs_vs_cpu']:.1e} vs cpu" if "max_abs_vs_cpu" in row else ""
            lines.append((key, f"runs: {row['ms']:.0f} ms for {PROBE_SIZE}x{PROBE_SIZE} px, {row['tets']:,} tets{extra}"))
        else:
            lines.append((key, f"does not run: {row['error']}"))
    width = max(len(k) for k, _ in lines)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in lines)


def cmd_doctor(args) -> int:
    from .core.errors import BivarError

    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise BivarError(f"--timeout {args.timeout}: give the seconds the bpy check may take, a number > 0")
    report = collect(blender=not args.no_blender, timeout=args.timeout, calibrate=args.calibrate)
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False, default=str))
    else:
        print(format_table(report))
    return 0


def add_parser(commands) -> None:
    """Register ``bivar doctor`` on the CLI's subcommands."""
    doctor = commands.add_parser("doctor", help="report the GL context, Blender's gpu module, limits and "
                                                "what each mode costs here")
    doctor.add_argument("--json", action="store_true", help="print the report as JSON")
    doctor.add_argument("--no-blender", action="store_true", help="skip the bpy check (a child process)")
    doctor.add_argument("--calibrate", action="store_true",
                        help="time the GL paths on small scenes (a few seconds) and keep the cost model that "
                             "--method auto chooses by")
    doctor.add_argument("--timeout", type=float, default=BLENDER_TIMEOUT,
                        help=f"seconds the bpy check may take (default {BLENDER_TIMEOUT:.0f})")
    doctor.set_defaults(run=cmd_doctor)
