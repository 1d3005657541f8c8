"""The `bivar` command line, end to end on the bundled samples."""
import json

import numpy as np
import pytest

from bivar.cli import main
from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")
BLUNTFIN = ["--xyz", str(SAMPLES / "bluntfin" / "bluntfinxyz.bin"), "--q", str(SAMPLES / "bluntfin" / "bluntfinq.bin")]


def small_camera(tmp_path, size=24):
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera.update(width=size, height=size)
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(camera))
    return str(path)


def test_info_on_plot3d_prints_the_papers_numbers(capsys):
    assert main(["info", *BLUNTFIN]) == 0
    out = capsys.readouterr().out
    assert "224,874" in out and "213" in out and "Density" in out
    assert "max band frequency" in out


def test_info_json(capsys):
    assert main(["info", LOX, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["summary"]["tets"] == 8750 and report["summary"]["degenerate"] == 0
    assert report["bands"]["max_frequency"] > 0


def test_render_npy_and_png(tmp_path, capsys):
    camera = small_camera(tmp_path)
    out = tmp_path / "lox.npy"
    assert main(["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", camera, "--out", str(out),
                 "--backend", "cpu"]) == 0
    image = np.load(out)
    assert image.shape == (24, 24, 4) and image.dtype == np.float32 and image[..., 3].max() > 0.1
    png = tmp_path / "lox.png"
    assert main(["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", camera, "--out", str(png),
                 "--backend", "cpu", "--mode", "approx", "--segments", "4", "--reference", str(out)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "culled" in printed and "RMSE" in printed


def test_histogram(tmp_path):
    out = tmp_path / "hist.png"
    assert main(["histogram", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_histogram_of_extension_widgets_zoomed_and_linear(tmp_path, capsys):
    """Trapezoid, tent and ramp footprints (with a colour ramp) draw; --scale and --s-range change the picture."""
    from matplotlib.image import imread

    tf = tmp_path / "tf.json"
    tf.write_text(json.dumps({"format": "bivar-tf/1", "widgets": [
        {"type": "trapezoid", "s": [0.6, 1.2], "top": [0.8, 1.0], "g": [0, 30], "color": [1, 0, 0], "opacity": 1},
        {"type": "tent", "s": [0.9, 1.5], "g": [5, 40], "opacity": 1,
         "color_ramp": {"s": [0.9, 1.5], "rgb": [[0, 1, 0], [0, 0, 1]]}},
        {"type": "ramp", "s": [0.4, 1.6], "g": [0, 50], "axis": "g", "color": [1, 1, 0], "opacity": 1}]}))
    pictures = {}
    for name, extra in (("log", []), ("linear", ["--scale", "linear"]), ("zoom", ["--s-range", "0.8,1.1", "--g-min", "2"])):
        out = tmp_path / f"{name}.png"
        assert main(["histogram", LOX, "--tf", str(tf), "--bins", "64", "--out", str(out), *extra]) == 0
        pictures[name] = imread(out)
    assert pictures["log"].shape == pictures["linear"].shape == pictures["zoom"].shape
    assert not np.array_equal(pictures["log"], pictures["linear"])
    assert not np.array_equal(pictures["log"], pictures["zoom"])
    for bad, message in ((["--s-range", "1.1,0.8"], "--s-range '1.1,0.8': give two finite numbers LO,HI with LO < HI"),
                         (["--g-min", "9", "--g-max", "3"], "--g-max 3: the g axis must end above its start")):
        capsys.readouterr()
        assert main(["histogram", LOX, "--out", str(tmp_path / "x.png"), *bad]) == 2
        assert message in error_line(capsys.readouterr().err)


@pytest.mark.parametrize("args, message", [
    (["info", "missing.vtu"], "missing.vtu"),
    (["info", "--xyz", "a.bin"], "needs both --xyz and --q"),
    (["info"], "no mesh given"),
    (["info", LOX, "--scalar", "Nope"], "Nope"),
    (["render", LOX, "--tf", "missing.json", "--camera", "c.json", "--out", "x.npy"], "missing.json"),
    (["render", LOX, "--tf", str(SAMPLES / "lox_tf.json"), "--camera", str(SAMPLES / "lox_camera.json"),
      "--out", "x.tiff"], "unsupported image format '.tiff': use .npy, .png, .exr"),
])
def test_bad_input_is_one_line_and_status_2(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("bivar: error:") and message in err and "Traceback" not in err


def error_line(err: str) -> str:
    """The one error line of a failed command (after any notes), with no traceback."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err and lines and lines[-1].startswith("bivar: error:"), err
    assert sum(line.startswith("bivar: error:") for line in lines) == 1, err
    return lines[-1]


def _render(tmp_path, *extra, tf=None, camera=None, out="x.npy"):
    return ["render", LOX, "--tf", tf or str(SAMPLES / "lox_tf.json"), "--camera", camera or small_camera(tmp_path, 8),
            "--out", str(tmp_path / out), "--backend", "cpu", *extra]


def _json_file(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data if isinstance(data, bytes) else json.dumps(data).encode())
    return str(path)


# Every option's bad values (the issue found tracebacks, or exit 0 with the option ignored).
BAD_OPTIONS = [
    (["--width", "0"], "--width '0': give a whole number from 1 to 1,048,576"),
    (["--height", "0"], "--height '0': give a whole number"),
    (["--width", "-3"], "--width '-3'"),
    (["--width", "2.5"], "--width '2.5'"),
    (["--height", "10000000"], "--height '10000000'"),
    (["--width", "100000", "--height", "100000"], "would need about"),
    (["--segments", "0", "--mode", "approx"], "--segments '0'"),
    (["--segments", "-1", "--mode", "approx"], "--segments '-1'"),
    (["--segments", "1000000000", "--mode", "approx"], "--segments '1000000000'"),
    (["--segments", "ten"], "--segments 'ten'"),
    (["--background", "1,1"], "--background '1,1': give three finite numbers"),
    (["--background", "1,nan,1"], "--background '1,nan,1'"),
    (["--background", "a,b,c"], "--background 'a,b,c'"),
    (["--background=-1,0,0"], "--background '-1,0,0'"),
    (["--frames", "0"], "--frames 0"),
    (["--frames", "1e9"], "--frames '1e9'"),
    (["--orbit", "inf"], "--orbit 'inf'"),
    (["--mode", "fast"], "invalid choice: 'fast'"),
    (["--widht", "8"], "unrecognized arguments: --widht"),
]


@pytest.mark.parametrize("extra, message", BAD_OPTIONS, ids=[" ".join(e) for e, _ in BAD_OPTIONS])
def test_bad_option_is_one_line_and_status_2(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as stop:
        code = main(_render(tmp_path, *extra))
        raise SystemExit(code)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("bivar: error:") and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.npy").exists()


def test_reference_of_the_wrong_kind_is_refused_before_rendering(tmp_path, capsys):
    wrong_shape = tmp_path / "shape.npy"
    np.save(wrong_shape, np.zeros((3, 3)))
    text = tmp_path / "text.npy"
    text.write_text("hello")
    pickled = tmp_path / "objects.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    nan = tmp_path / "nan.npy"
    np.save(nan, np.full((8, 8, 4), np.nan, np.float32))
    for path, message in [(wrong_shape, "a float64 array of shape (3, 3), expected float RGBA of shape (8, 8, 4)"),
                          (text, "not a .npy file (no NumPy header)"), (pickled, "not a .npy array"),
                          (nan, "holds NaN or inf values"), (tmp_path / "none.npy", "--reference image not found")]:
        assert main(_render(tmp_path, "--reference", str(path))) == 2
        assert message in error_line(capsys.readouterr().err)
        assert not (tmp_path / "x.npy").exists()


@pytest.mark.parametrize("tf, message", [
    ({"format": "bivar-tf/1", "widgets": [{"type": "box", "s": [0, 1], "g": [0, 1], "color": [1e308, 1, 1],
                                           "opacity": 1}]}, "beyond float32 images"),
    ({"format": "bivar-tf/1", "unit_distance": 5e-324,
      "widgets": [{"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 1}]}, "optical depths"),
    ({"format": "bivar-tf/1", "widgets": [{"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1],
                                           "opacity": "2"}]}, "widgets[0].opacity: must be a number, got '2'"),
    (b"[" * 1000 + b"]" * 1000, "JSON nested 1000 deep"),
])
@pytest.mark.parametrize("backend", ["cpu", "gl"])
def test_transfer_functions_that_overflow_or_trick_are_one_line(tmp_path, capsys, tf, message, backend):
    args = _render(tmp_path, tf=_json_file(tmp_path, "tf.json", tf))
    args[args.index("--backend") + 1] = backend
    assert main(args) == 2
    assert message in error_line(capsys.readouterr().err)
    assert not (tmp_path / "x.npy").exists()


def test_camera_at_1e308_is_one_line(tmp_path, capsys):
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    camera["position"] = [1e308, -1e308, 0]
    assert main(_render(tmp_path, camera=_json_file(tmp_path, "c.json", camera))) == 2
    assert "'position' has a coordinate of 1e+308" in error_line(capsys.readouterr().err)


HUGE_VALUES_VTK = """# vtk DataFile Version 3.0
scalars near the float64 limit: their gradient overflows
ASCII
DATASET UNSTRUCTURED_GRID
POINTS 4 double
0 0 0  1 0 0  0 1 0  0 0 1
CELLS 1 5
4 0 1 2 3
CELL_TYPES 1
10
POINT_DATA 4
SCALARS f double 1
LOOKUP_TABLE default
0 1.7e308 -1.7e308 0
"""


@pytest.mark.parametrize("command", [["info", "--json"], ["info"], ["histogram", "--out", "h.png"]])
def test_an_infinite_gradient_is_one_line_not_infinity(tmp_path, capsys, command):
    """Scalars near 1e307 overflow the gradient: `info --json` printed Infinity (not JSON)."""
    path = tmp_path / "huge.vtk"
    path.write_text(HUGE_VALUES_VTK)
    args = [command[0], str(path), *[str(tmp_path / a) if a.endswith(".png") else a for a in command[1:]]]
    assert main(args) == 2
    line = error_line(capsys.readouterr().err)
    assert "Infinity" not in line and ("overflow" in line or "not finite" in line), line


def test_render_with_no_tf_and_no_camera_makes_both_and_writes_them(tmp_path, capsys):
    """A new user's first command: a mesh and an output, nothing else."""
    out = tmp_path / "first.npy"
    assert main(["render", LOX, "--out", str(out), "--backend", "cpu", "--width", "48", "--height", "36"]) == 0
    image = np.load(out)
    assert image.shape == (36, 48, 4) and image[..., 3].max() > 0.3   # something to see
    err = capsys.readouterr().err
    assert "starter" in err and "framing the whole mesh" in err and "chosen by default" in err
    tf_path, camera_path = tmp_path / "first_tf.json", tmp_path / "first_camera.json"
    # what was written renders the same image when given back
    again = tmp_path / "again.npy"
    assert main(["render", LOX, "--tf", str(tf_path), "--camera", str(camera_path), "--out", str(again),
                 "--backend", "cpu"]) == 0
    np.testing.assert_array_equal(np.load(again), image)   # same process, same inputs: the same bits


def test_render_with_a_camera_but_no_tf_writes_only_the_tf(tmp_path):
    out = tmp_path / "frame_##.npy"
    assert main(["render", LOX, "--camera", small_camera(tmp_path, 16), "--out", str(out), "--backend", "cpu",
                 "--frames", "2", "--orbit", "90"]) == 0
    assert (tmp_path / "frame_tf.json").is_file() and not (tmp_path / "frame_camera.json").exists()
    assert (tmp_path / "frame_01.npy").is_file() and (tmp_path / "frame_02.npy").is_file()


def test_starter_files_never_replace_an_input(tmp_path, capsys):
    mesh = tmp_path / "m_tf.json"     # a mesh whose name is what the starter TF of m.png would take
    mesh.write_bytes((SAMPLES / "lox_post" / "post_tets.vtu").read_bytes())
    before = mesh.read_bytes()
    assert main(["render", str(mesh), "--out", str(tmp_path / "m.png"), "--backend", "cpu",
                 "--width", "8", "--height", "8"]) == 2
    assert "m_tf.json" in capsys.readouterr().err and mesh.read_bytes() == before
