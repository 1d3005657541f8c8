"""`bivar doctor` on this machine: Mesa's llvmpipe on EGL and headless bpy are installed here (as in
CI), so the GL context, Blender's gpu module and every mode on both backends must be reported working."""
from __future__ import annotations

import json

from bivar import doctor
from bivar.cli import main


def test_doctor_json_reports_gl_blender_and_every_mode(capsys):
    assert main(["doctor", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    gl = report["gl"]
    assert gl["egl"] and gl["context"] and gl["GL_VENDOR"] and gl["GL_RENDERER"] and gl["GL_VERSION"]
    assert gl["GL_MAX_TEXTURE_SIZE"] >= 2048 and gl["GL_MAX_UNIFORM_BLOCK_SIZE"] >= 16384
    assert report["blender"]["bpy"] and report["blender"]["gpu_draws"], report["blender"]
    assert report["memory_limit"] <= report["memory_available"] and report["time_limit_s"] > 0
    rows = {(r["backend"], r["mode"]): r for r in report["modes"]}
    assert set(rows) == {(b, m) for b in ("cpu", "gl") for m in ("analytic", "approx", "1d")}
    assert all(r["runs"] and r["ms"] > 0 for r in rows.values()), rows
    # the GL frames are the CPU reference's image (the probe is small and smooth)
    assert all(rows[("gl", m)]["max_abs_vs_cpu"] < 1e-3 for m in ("analytic", "approx", "1d"))


def test_doctor_table_has_one_row_per_fact(capsys):
    assert main(["doctor", "--no-blender"]) == 0
    out = capsys.readouterr().out
    for key in ("GL vendor", "GL renderer", "GL version", "max texture size", "max uniform block", "EGL",
                "Blender gpu", "cpu analytic", "gl 1d", "memory", "time limit", "CPU", "numpy SIMD", "BLAS"):
        assert any(line.startswith(key) for line in out.splitlines()), key
    assert "not checked (--no-blender)" in out


def test_blender_check_that_does_not_answer_in_time_is_reported_not_waited_for():
    report = doctor.blender_report(timeout=0.05)
    assert report["gpu_draws"] is False and "no answer within" in report["error"]


def test_a_mode_that_cannot_run_says_why():
    rows = doctor.mode_report(gl_ok=False)
    gl = [r for r in rows if r["backend"] == "gl"]
    assert gl and all(not r["runs"] and "no GL context" in r["error"] for r in gl)
    assert doctor.format_table({"python": "3", "numpy": "1", "platform": "x", "cpus": 1, "memory_available": 1e9,
                                "memory_limit": 5e8, "time_limit_s": 600, "cpu": doctor.cpu_report(),
                                "gl": {"egl": False, "context": False, "error": "no EGL"},
                                "blender": {"bpy": None, "gpu_draws": False, "error": "no bpy"},
                                "modes": rows}).count("does not run: no GL context") == 3


def test_doctor_bad_timeout_is_one_line(capsys):
    assert main(["doctor", "--timeout", "nan"]) == 2
    assert capsys.readouterr().err.startswith("bivar: error: --timeout nan")


def test_cpu_report_names_what_changes_float_results(monkeypatch):
    """The CPU, numpy's SIMD kernels and the BLAS: what a failure on another machine is read against."""
    cpu = doctor.cpu_report()
    assert cpu["model"] and cpu["numpy_baseline"] and cpu["blas"]
    assert cpu["avx512"] == any("AVX512" in name or name == "X86_V4" for name in cpu["numpy_dispatch"])
    assert cpu["avx512"] <= cpu["cpu_avx512"]    # kernels in use only where the CPU has them
    # the switch that simulates a CPU without AVX-512 names only kernels numpy can dispatch to
    off = doctor.avx512_off().split()
    assert off and set(off) <= set(cpu["numpy_dispatch"] + cpu["numpy_dispatch_off"])
    monkeypatch.setenv("NPY_DISABLE_CPU_FEATURES", " ".join(off))
    assert doctor.cpu_report()["disabled"] == " ".join(off)


def test_avx512_switch_turns_numpys_kernels_off():
    """In a child process started with `avx512_off()`, numpy dispatches to no AVX-512 kernel."""
    import os
    import subprocess
    import sys
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=doctor.avx512_off())
    done = subprocess.run([sys.executable, "-c", "import json; from bivar import doctor; "
                           "print(json.dumps(doctor.cpu_report()))"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    child = json.loads(done.stdout)
    assert not child["avx512"] and child["disabled"] == doctor.avx512_off()
    assert not any("AVX512" in name or name == "X86_V4" for name in child["numpy_dispatch"])


def test_auto_without_a_kept_cost_model_uses_the_rule_and_says_how_to_fit_one(tmp_path, monkeypatch, capsys):
    """On a machine where no cost model is kept, the doctor says so, and the API's auto (the CLI's
    default) renders by the cells-per-pixel rule at once instead of timing seconds of calibration."""
    import bivar
    from bivar.gl import calibrate
    from bivar.plan.calibrate import grid

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("BIVAR_CACHE_DIR", raising=False)
    monkeypatch.setattr(calibrate, "_MODELS", {})
    assert main(["doctor", "--no-blender"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("auto's cost model"))
    assert "not fitted on this machine (--calibrate" in line
    mesh = grid(4)
    image = bivar.render(mesh, size=(16, 12))
    assert image.stats["method"] in ("pt", "rays")
    assert "per pixel" in image.stats["method_reason"] and "bivar doctor --calibrate" in image.stats["method_reason"]
    assert not list(tmp_path.rglob("gl_cost_*.json"))   # nothing timed, nothing kept
