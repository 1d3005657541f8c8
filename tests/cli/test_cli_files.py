"""The command line and the user's own files (issue 19): an output never destroys an input, a failed write
leaves the old file whole, an unwritable output is refused before the work, special files never hang,
and every refusal is one line naming the problem (exit 2), with no numpy warning before it."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from bivar.cli import main
from bivar.io import output
from support import SAMPLES

LOX = SAMPLES / "lox_post" / "post_tets.vtu"
TF = SAMPLES / "lox_tf.json"


def one_error_line(err: str) -> str:
    """The one line a refusal prints: no warning, note-free of 'Warning', no traceback."""
    assert "Traceback" not in err and "Warning" not in err, err
    errors = [line for line in err.strip().splitlines() if line.startswith("bivar: error:")]
    assert len(errors) == 1, err
    return errors[0]


def bivar(*args, timeout=120, env=None):
    """`bivar ARGS` as a process (a hang fails the test at `timeout` instead of blocking the run)."""
    return subprocess.run([sys.executable, "-m", "bivar.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture
def work(tmp_path):
    """Copies of the LOx mesh, its transfer function and an 8x8 camera in a folder of their own."""
    shutil.copy(LOX, tmp_path / "mesh.vtu")
    shutil.copy(TF, tmp_path / "tf.json")
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=8, height=8)
    (tmp_path / "cam.json").write_text(json.dumps(camera))
    return tmp_path


def render_args(work, *extra, out="out.npy"):
    return ["render", work / "mesh.vtu", "--tf", work / "tf.json", "--camera", work / "cam.json",
            "--backend", "cpu", "--out", work / out, *extra]


def snapshot(folder) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and not p.is_symlink()}


# --------------------------------------------------------------------------- outputs aliasing inputs

@pytest.mark.parametrize("case", ["histogram --out MESH.png link", "histogram --out hard link to mesh",
                                  "render --stats-json MESH", "render --stats-json TF", "render --out CAMERA link",
                                  "convert IN hard link", "convert IN symlink", "render --out = --stats-json"])
def test_an_output_never_replaces_an_input(work, capsys, case):
    os.symlink(work / "mesh.vtu", work / "mesh.png")
    os.link(work / "mesh.vtu", work / "hard.png")
    os.link(work / "mesh.vtu", work / "hard.vtu")
    os.symlink(work / "mesh.vtu", work / "soft.vtu")
    os.symlink(work / "cam.json", work / "cam.npy")
    argv = {
        "histogram --out MESH.png link": ["histogram", work / "mesh.vtu", "--out", work / "mesh.png"],
        "histogram --out hard link to mesh": ["histogram", work / "mesh.vtu", "--out", work / "hard.png"],
        "render --stats-json MESH": render_args(work, "--stats-json", work / "mesh.vtu"),
        "render --stats-json TF": render_args(work, "--stats-json", work / "tf.json"),
        "render --out CAMERA link": render_args(work, out="cam.npy"),
        "convert IN hard link": ["convert", work / "mesh.vtu", work / "hard.vtu"],
        "convert IN symlink": ["convert", work / "mesh.vtu", work / "soft.vtu"],
        "render --out = --stats-json": render_args(work, "--stats-json", work / "out.npy"),
    }[case]
    before = snapshot(work)
    assert main([str(a) for a in argv]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "which writing it would destroy" in line
    assert snapshot(work) == before


# ------------------------------------------------------------------------ checked before the work

def test_an_unwritable_output_is_refused_before_the_render(work, capsys, monkeypatch):
    import bivar.core.render as render

    monkeypatch.setattr(render, "render_cpu", lambda *a, **k: pytest.fail("rendered before the output check"))
    assert main([str(a) for a in render_args(work, out="missing/out.npy")]) == 2
    assert "missing does not exist" in one_error_line(capsys.readouterr().err)
    # A read-only folder (root writes into one anyway: os.access is what the check asks, mocked here).
    read_only = work / "ro"
    read_only.mkdir()
    real_access = os.access
    monkeypatch.setattr(output.os, "access", lambda p, mode: False if str(p).startswith(str(read_only))
                        else real_access(p, mode))
    for extra, out in (((), "ro/out.png"), (("--stats-json", read_only / "s.json"), "out.npy")):
        assert main([str(a) for a in render_args(work, *extra, out=out)]) == 2
        assert "ro is not writable" in one_error_line(capsys.readouterr().err)
    assert main(["histogram", str(work / "mesh.vtu"), "--out", str(read_only / "h.png")]) == 2
    assert "ro is not writable" in one_error_line(capsys.readouterr().err)
    assert main(["convert", str(work / "mesh.vtu"), str(read_only / "c.vtu")]) == 2
    assert "ro is not writable" in one_error_line(capsys.readouterr().err)
    assert not (work / "out.npy").exists()


# --------------------------------------------------------------------- failing writes (a full disk)

FULL_DISK = {
    "render .npy": lambda w: render_args(w, "--width", "64", "--height", "64", out="old.npy"),
    "render .png": lambda w: render_args(w, "--width", "64", "--height", "64", out="old.png"),
    "histogram": lambda w: ["histogram", w / "mesh.vtu", "--out", w / "old.png"],
    "convert": lambda w: ["convert", w / "mesh.vtu", w / "old.vtu"],
    "stats json": lambda w: render_args(w, "--stats-json", w / "old.json"),
}
LIMITED = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
           "resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096)); "
           "from bivar.cli import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("case", sorted(FULL_DISK))
def test_a_write_that_fails_midway_leaves_the_old_file_whole(work, case):
    """``ulimit -f 4``: each output is over 4 KB, so its write fails; the old file must stay as it was."""
    argv = [str(a) for a in FULL_DISK[case](work)]
    if case == "stats json":   # the stats are small: pad the report with many frames
        argv[argv.index("--out") + 1] = str(work / "f_####.npy")
        argv += ["--frames", "60"]
    old = next(work / a for a in map(os.path.basename, argv) if a.startswith("old."))
    old.write_bytes(b"the old good file\n" * 1000)
    done = subprocess.run([sys.executable, "-c", LIMITED, *argv], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr[-2000:]
    line = one_error_line(done.stderr)
    assert old.name in line and "not written (" in line and "the file there before is unchanged" in line
    assert old.read_bytes() == b"the old good file\n" * 1000
    assert not [p for p in work.iterdir() if p.name.endswith(".part")]


# ------------------------------------------------------------------------ special input files

@pytest.mark.parametrize("role", ["mesh .vtu", "mesh .exo (VTK child)", "--tf", "--camera", "--xyz", "--q",
                                  "--reference"])
def test_a_fifo_as_any_input_is_refused_at_once(work, role):
    fifo = work / {"mesh .vtu": "pipe.vtu", "mesh .exo (VTK child)": "pipe.exo"}.get(role, "pipe.json")
    os.mkfifo(fifo)
    argv = render_args(work)
    if role.startswith("mesh"):
        argv[1] = fifo
    elif role in ("--xyz", "--q"):
        pair = {"--xyz": SAMPLES / "bluntfin" / "bluntfinxyz.bin", "--q": SAMPLES / "bluntfin" / "bluntfinq.bin"}
        pair[role] = fifo
        argv = ["info", "--xyz", pair["--xyz"], "--q", pair["--q"]]
    elif role == "--reference":
        argv += ["--reference", fifo]
    else:
        argv[argv.index(role) + 1] = fifo
    clock = time.perf_counter()
    done = bivar(*argv, timeout=60)
    assert done.returncode == 2 and time.perf_counter() - clock < 30
    assert "is a FIFO (named pipe), not a regular file" in one_error_line(done.stderr)


def test_devices_and_link_loops_are_named(work):
    clock = time.perf_counter()
    done = bivar("info", "/dev/zero", timeout=60)
    assert done.returncode == 2 and time.perf_counter() - clock < 30
    assert "/dev/zero: is a character device" in one_error_line(done.stderr)
    os.symlink(work / "loop2.vtu", work / "loop1.vtu")
    os.symlink(work / "loop1.vtu", work / "loop2.vtu")
    done = bivar("info", work / "loop1.vtu")
    assert done.returncode == 2 and "a loop of symbolic links (ELOOP)" in one_error_line(done.stderr)


# --------------------------------------------------------------------------- collection messages

PVTU = """<?xml version="1.0"?>
<VTKFile type="PUnstructuredGrid" version="0.1"><PUnstructuredGrid GhostLevel="0">
<PPoints><PDataArray type="Float32" NumberOfComponents="3"/></PPoints>
<Piece Source="mesh.vtu"/><Piece Source="missing_piece.vtu"/></PUnstructuredGrid></VTKFile>"""
PVD = """<?xml version="1.0"?>
<VTKFile type="Collection" version="0.1"><Collection>
<DataSet timestep="0" file="{}"/></Collection></VTKFile>"""


def test_collection_errors_name_the_entry(work):
    (work / "parts.pvtu").write_text(PVTU)
    done = bivar("info", work / "parts.pvtu")
    assert done.returncode == 2
    assert "piece 2 of 2 ('missing_piece.vtu')" in one_error_line(done.stderr)
    (work / "self.pvd").write_text(PVD.format("self.pvd"))
    (work / "a.pvd").write_text(PVD.format("b.pvd"))
    (work / "b.pvd").write_text(PVD.format("a.pvd"))
    for name in ("self.pvd", "a.pvd"):
        done = bivar("info", work / name)
        assert done.returncode == 2
        line = one_error_line(done.stderr)
        assert "leads back to a collection that contains it" in line and "recursion" not in line


# ---------------------------------------------------------------------------------- messages

FLAT = """# vtk DataFile Version 3.0
flat
ASCII
DATASET UNSTRUCTURED_GRID
POINTS 4 double
0 0 0
1 0 0
0 1 0
{fourth}
CELLS 1 5
4 0 1 2 3
CELL_TYPES 1
10
POINT_DATA 4
SCALARS f double 1
LOOKUP_TABLE default
{values}
"""


def test_histogram_names_only_the_options_given(work, capsys):
    (work / "flat.vtk").write_text(FLAT.format(fourth="1 1 0", values="0 1 2 3"))   # four points in a plane
    assert main(["histogram", str(work / "flat.vtk"), "--out", str(work / "h.png")]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "zero volume" in line and "--g-max" not in line and "None" not in line
    assert main(["histogram", str(LOX), "--g-max", "-5", "--out", str(work / "h.png")]) == 2
    assert "--g-max -5: the g axis must end above" in one_error_line(capsys.readouterr().err)


def test_a_linear_field_has_a_histogram(work):
    """A constant |grad s| makes the default g axis end at its minimum: the axis is widened, exit 0."""
    text = FLAT.format(fourth="0 0 1", values="0 1 2 5")   # f = x + 2y + 5z over one tetrahedron
    (work / "linear.vtk").write_text(text)
    assert main(["histogram", str(work / "linear.vtk"), "--out", str(work / "h.png")]) == 0
    assert (work / "h.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scalars_near_1e307_give_one_line_and_no_warning(work):
    text = FLAT.format(fourth="0 0 1", values="1e307 -1e307 5e306 -3e306")
    (work / "huge.vtk").write_text(text)
    for argv in (["info", work / "huge.vtk"], ["histogram", work / "huge.vtk", "--out", work / "h.png"],
                 render_args(work)[:1] + [work / "huge.vtk"] + render_args(work)[2:]):
        done = bivar(*argv)
        assert done.returncode == 2
        assert "overflow" in one_error_line(done.stderr)


@pytest.mark.parametrize("field, value, message", [
    ("ortho_height", 1e-308, "'ortho_height' is 1e-308: give"),
    ("fov_y", 1e-300, "'fov_y' is 1e-300 degrees: give 1e-06 to 179.999999"),
    ("fov_y", 179.9999999999, "'fov_y' is 179.9999999999 degrees: give 1e-06 to 179.999999"),
])
def test_degenerate_cameras_are_refused_with_their_range(work, capsys, field, value, message):
    camera = json.loads((work / "cam.json").read_text())
    camera[field] = value
    (work / "cam.json").write_text(json.dumps(camera))
    assert main([str(a) for a in render_args(work)]) == 2
    assert message in one_error_line(capsys.readouterr().err)
    assert not (work / "out.npy").exists()


def test_ten_thousand_widgets_draw_as_a_few_collections(work):
    """10,000 widgets are drawn, and as batched collections: the figure's artists do not grow with the
    widget count (one artist per mark would take minutes). Counted, not timed: the machine may be shared."""
    from bivar.core.transfer import parse_transfer_function
    from bivar.plots import histogram_figure

    kinds = [{"type": "box", "s": [0.5, 0.9], "g": [0, 5]},
             {"type": "gaussian", "center": [1.0, 2.0], "sigma": [0.05, 0.5]},
             {"type": "triangle_bands", "s": [0.4, 1.6], "g": [0, 8], "period": 0.05},
             {"type": "sine_bands", "s": [0.4, 1.6], "g": [0, 8], "period": 0.1}]

    def document(n):
        return {"format": "bivar-tf/1",
                "widgets": [{**kinds[k % 4], "color": [1, 0.5, 0.1], "opacity": 1} for k in range(n)]}

    (work / "many.json").write_text(json.dumps(document(10_000)))
    assert main(["histogram", str(work / "mesh.vtu"), "--tf", str(work / "many.json"),
                 "--out", str(work / "many.png")]) == 0
    assert (work / "many.png").stat().st_size > 10_000
    edges = np.linspace(0.0, 2.0, 9)
    artists = {}
    for n in (4, 10_000):
        tf = parse_transfer_function(document(n))
        footprints = [w.footprint(k, 0.0, 2.0) for k, w in enumerate(tf.widgets)]
        fig = histogram_figure(np.ones((8, 8)), edges, edges, footprints)
        artists[n] = len(fig.axes[0].get_children())
    assert artists[10_000] <= artists[4] + 10, artists


def test_too_many_footprint_marks_are_refused_before_drawing():
    from bivar.core.errors import CostError
    from bivar.plots import MAX_FOOTPRINT_MARKS, histogram_figure

    footprints = [{"box": (0, 1, 0, 1), "kind": "sine_bands", "peaks": list(np.linspace(0, 1, 1000))}] \
        * (MAX_FOOTPRINT_MARKS // 1000 + 1)
    with pytest.raises(CostError, match="footprint marks .* over the limit"):
        histogram_figure(np.zeros((2, 2)), [0, 0.5, 1], [0, 0.5, 1], footprints, "never_written.png")
    assert not os.path.exists("never_written.png")
