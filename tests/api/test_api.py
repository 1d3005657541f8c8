"""The Python API (`bivar.api`, reached as ``bivar.<name>``): one door to a render for every front end."""
import json
import os
import struct
import subprocess
import sys
import zlib

import numpy as np
import pytest

import bivar
from bivar.core.errors import BivarError, TransferFunctionError
from bivar.core.render import render_cpu
from bivar.io.grid import RawGrid, grid_to_mesh
from support import LOX, ROOT, grid_mesh

SMALL = (48, 36)


def test_import_bivar_loads_nothing_heavy():
    code = ("import sys, bivar; heavy = [m for m in ('numpy', 'bpy', 'moderngl', 'matplotlib', 'pyvista', "
            "'meshio', 'bivar.api') if m in sys.modules]; print(heavy)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
    assert "render" in dir(bivar) and bivar.render is bivar.api.render
    with pytest.raises(AttributeError, match="no attribute 'rendr'"):
        _ = bivar.rendr


def test_read_a_pyvista_grid_as_the_file():
    import pyvista as pv

    from_file = bivar.read(LOX, scalar="Pressure")
    from_memory = bivar.read(pv.read(str(LOX)), scalar="Pressure")
    assert from_memory.n_tets == from_file.n_tets and from_memory.n_points == from_file.n_points
    np.testing.assert_array_equal(from_memory.tets, from_file.tets)
    np.testing.assert_array_equal(from_memory.scalar, from_file.scalar)
    np.testing.assert_array_equal(from_memory.gmag, from_file.gmag)
    # A dataset that is not an unstructured grid is cast to one: an image's voxels become 6 tets each.
    image = pv.ImageData(dimensions=(3, 3, 3))
    image.point_data["f"] = np.arange(27, dtype=float)
    assert bivar.read(image).n_tets == 6 * 8


def test_read_a_meshio_mesh():
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
                       [0, 0, 2]], float)
    mesh = meshio.Mesh(points, [("hexahedron", np.arange(8)[None]), ("tetra", np.array([[4, 5, 7, 8]])),
                                ("triangle", np.array([[0, 1, 2]]))],
                       point_data={"T": points[:, 2] * 3.0}, cell_data={"id": [[7], [8], [9]]})
    tets = bivar.read(mesh)
    assert tets.n_tets == 6 + 1 and tets.scalar_name == "T"
    np.testing.assert_allclose(tets.scalar, tets.points[:, 2] * 3.0)
    assert any("triangle" in note or "dropped" in note for note in tets.notes)
    # A cell array averaged to the points, as from a file.
    by_cell = bivar.read(mesh, scalar="id")
    assert 7.0 <= by_cell.scalar.min() and by_cell.scalar.max() <= 8.0


def test_read_refuses_what_it_cannot_take():
    with pytest.raises(BivarError, match="not a int"):
        bivar.read(42)
    mesh = bivar.read(LOX, scalar="Pressure")
    assert bivar.read(mesh) is mesh
    with pytest.raises(BivarError, match="already holds 'Pressure'"):
        bivar.read(mesh, scalar="Temperature")


def test_builders_name_the_bad_field():
    good = bivar.Gaussian(center=(0.5, 1.0), sigma=(0.1, 0.3), color=(1, 0, 0), opacity=2.0)
    with pytest.raises(TransferFunctionError, match=r"GaussianWidget\.sigma\[1\]: must be > 0"):
        bivar.Gaussian(center=(0.5, 1.0), sigma=(0.1, -0.3), color=(1, 0, 0), opacity=2.0)
    with pytest.raises(TransferFunctionError, match=r"TriangleBandsWidget\.period"):
        bivar.TriangleBands(s=(0, 1), g=(0, 1), period=0.0, color=(1, 1, 1), opacity=1.0)
    with pytest.raises(TransferFunctionError, match=r"TransferFunction\.widgets\[1\]: must be a widget"):
        bivar.TransferFunction(widgets=[good, {"type": "box"}])
    with pytest.raises(TransferFunctionError, match=r"TransferFunction\.unit_distance"):
        bivar.TransferFunction(widgets=[good], unit_distance=-1.0)
    with pytest.raises(TransferFunctionError, match=r"TransferFunction\.emission"):
        bivar.TransferFunction(widgets=[good], emission="glow")
    with pytest.raises(TransferFunctionError, match=r"TransferFunction\.shading\.diffuse"):
        bivar.TransferFunction(widgets=[good], shading=bivar.Shading(diffuse=-0.5))
    tf = bivar.TransferFunction(widgets=[good])
    assert tf.widgets == (good,)
    # The builder and the file format are one model: the dict reads back as the same function.
    assert bivar.load_tf(tf.to_dict()) == tf


def test_camera_fit_frames_a_translated_mesh():
    mesh = grid_mesh(3)
    far = grid_mesh(3)
    far.points[:] = far.points * 1e-3 + 1e5
    for target in (mesh, far):
        camera = bivar.Camera.fit(target, 64, 48)
        assert (camera.width, camera.height) == (64, 48)
        # Every vertex projects inside the image: its pixel ray's angle is within the half field of view.
        forward, right, up = camera.basis()
        rel = target.points - camera.position
        depth = rel @ forward
        assert np.all(depth > 0)
        x, y = rel @ right / depth, rel @ up / depth
        assert np.abs(y).max() <= camera.tan_half_fov() and np.abs(x).max() <= camera.tan_half_fov() * 64 / 48


def test_render_cpu_is_the_reference_and_its_record_is_the_clis(tmp_path):
    from bivar.cli import main

    mesh = bivar.read(LOX, scalar="Pressure")
    tf = bivar.starter_tf(mesh)
    camera = bivar.Camera.fit(mesh, *SMALL)
    image = bivar.render(mesh, tf, camera, backend="cpu")
    np.testing.assert_array_equal(image.pixels, render_cpu(mesh, tf, camera))
    assert image.shape == (SMALL[1], SMALL[0], 4) and np.asarray(image).dtype == np.float32
    bivar.save_tf(tf, tmp_path / "tf.json")
    bivar.save_camera(camera, tmp_path / "camera.json")
    assert main(["render", str(LOX), "--scalar", "Pressure", "--tf", str(tmp_path / "tf.json"), "--camera",
                 str(tmp_path / "camera.json"), "--backend", "cpu", "--out", str(tmp_path / "x.npy"),
                 "--stats-json", str(tmp_path / "stats.json")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "x.npy"), image.pixels)
    frame = json.loads((tmp_path / "stats.json").read_text())["frames"][0]
    assert set(frame) - {"frame", "file", "degrees"} == set(image.stats)
    for key in ("backend", "mode", "method", "width", "height", "cells_total", "cells_drawn", "segments"):
        assert frame[key] == image.stats[key]


def test_render_defaults_fit_the_mesh_and_make_a_starter():
    image = bivar.render(LOX, size=SMALL, backend="cpu")
    assert image.shape == (SMALL[1], SMALL[0], 4)
    assert image.stats["cells_drawn"] > 0 and image.pixels[..., 3].max() > 0.1
    with pytest.raises(BivarError, match="backend 'vulkan'"):
        bivar.render(LOX, backend="vulkan")
    with pytest.raises(BivarError, match="mode 'exact'"):
        bivar.render(LOX, backend="cpu", mode="exact")


def _decode_png(data: bytes) -> np.ndarray:
    """A PNG bivar wrote (one IDAT, filter 0 on every row), decoded independently of the encoder."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height, bits, color = struct.unpack(">IIBB", data[16:26])
    chunks, at = {}, 8
    while at < len(data):
        length, tag = struct.unpack(">I4s", data[at:at + 8])
        chunks[tag] = data[at + 8:at + 8 + length]
        at += 12 + length
    channels = {2: 3, 6: 4}[color]
    raw = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), np.uint8).reshape(height, -1)
    assert np.all(raw[:, 0] == 0)
    return raw[:, 1:].copy().view(">u2" if bits == 16 else np.uint8).reshape(height, width, channels)


def test_image_files(tmp_path):
    from bivar.core.image import premultiplied_to_srgb

    rng = np.random.default_rng(7)
    pixels = rng.random((5, 7, 4)).astype(np.float32)
    pixels[..., :3] *= pixels[..., 3:]
    image = bivar.Image(pixels, {})
    image.save(tmp_path / "x.npy")
    np.testing.assert_array_equal(np.load(tmp_path / "x.npy"), pixels)
    image.save(tmp_path / "x16.png", bit_depth=16)
    image.save(tmp_path / "x8.png")
    srgb = premultiplied_to_srgb(pixels)
    sixteen, eight = _decode_png((tmp_path / "x16.png").read_bytes()), _decode_png((tmp_path / "x8.png").read_bytes())
    assert sixteen.dtype == ">u2" and eight.dtype == np.uint8
    # Each is the sRGB value rounded to its own step: 65535 levels hold what 255 lose.
    assert np.abs(sixteen / 65535.0 - srgb).max() <= 0.5 / 65535 + 1e-12
    assert np.abs(eight / 255.0 - srgb).max() <= 0.5 / 255 + 1e-12
    with pytest.raises(BivarError, match="bit depth of 16 is for .png"):
        image.save(tmp_path / "x.npy", bit_depth=16)
    with pytest.raises(BivarError, match="unsupported image format '.tif'"):
        image.save(tmp_path / "x.tif")
    png = image._repr_png_()
    assert _decode_png(png).shape == (5, 7, 4)


def test_exr_reads_back_exactly_in_blender(tmp_path):
    """The EXR writer is bivar's own: Blender's reader (OpenEXR inside bpy) gives back the same floats."""
    rng = np.random.default_rng(3)
    pixels = rng.random((6, 9, 4)).astype(np.float32)
    pixels[..., :3] *= pixels[..., 3:]
    bivar.Image(pixels).save(tmp_path / "x.exr")
    probe = ("import sys, numpy as np, bpy\n"
             "img = bpy.data.images.load(sys.argv[1]); w, h = img.size\n"
             "np.save(sys.argv[2], np.array(img.pixels[:], np.float32).reshape(h, w, 4)[::-1])\n")
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "blender")}
    subprocess.run([sys.executable, "-c", probe, str(tmp_path / "x.exr"), str(tmp_path / "back.npy")],
                   check=True, capture_output=True, timeout=120, env=env)
    np.testing.assert_array_equal(np.load(tmp_path / "back.npy"), pixels)


def test_histogram_is_a_figure():
    from matplotlib.figure import Figure

    mesh = bivar.read(LOX, scalar="Pressure")
    figure = bivar.histogram(mesh, bivar.starter_tf(mesh), bins=32)
    assert isinstance(figure, Figure) and len(figure.axes) == 2   # the histogram and its colour bar


def _banded(period):
    return bivar.TransferFunction(widgets=[
        bivar.Gaussian(center=(0.5, 1.0), sigma=(0.1, 0.3), color=(1, 0, 0), opacity=2.0),
        bivar.TriangleBands(s=(0.0, 1.6), g=(0.0, 9.0), period=period, half_width=period / 4, color=(1, 1, 1),
                            opacity=3.0)])


def test_bands_finer_than_the_mesh_warn_naming_the_widget(tmp_path, capsys):
    from bivar.cli import main

    mesh = grid_mesh(3)   # cells span about 0.3 in s: bands 0.01 apart merge, bands 2 apart do not
    with pytest.warns(bivar.BandWarning, match=r"widget 1 \(triangle_bands\): period 0.01 is finer"):
        bivar.render(mesh, _banded(0.01), size=(8, 6), backend="cpu")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", bivar.BandWarning)
        bivar.render(mesh, _banded(2.0), size=(8, 6), backend="cpu")
    bivar.save_tf(_banded(0.01), tmp_path / "tf.json")
    assert main(["render", str(LOX), "--tf", str(tmp_path / "tf.json"), "--backend", "cpu", "--width", "8",
                 "--height", "6", "--out", str(tmp_path / "x.png")]) == 0
    err = capsys.readouterr().err
    assert "warning: widget 1 (triangle_bands): period 0.01 is finer than the mesh resolves" in err


def test_several_banded_widgets_too_fine_make_one_warning():
    from bivar.core.analysis import band_warnings

    mesh = grid_mesh(3)
    fine = bivar.TriangleBands(s=(0.0, 1.6), g=(0.0, 9.0), period=0.02, half_width=0.005, color=(1, 1, 1),
                               opacity=3.0)
    tf = bivar.TransferFunction(widgets=list(_banded(0.01).widgets) + [fine])
    lines = band_warnings(mesh, tf)
    assert len(lines) == 1, lines
    assert lines[0].startswith("widgets 1 (triangle_bands), 2 (triangle_bands): periods 0.01 to 0.02 are finer")
    assert "% of the cells each covers" in lines[0] and "periods above" in lines[0]


def test_a_normal_gl_run_is_quiet(tmp_path, gl):
    """No EGL or driver chatter on stderr: only bivar's own notes and choices."""
    done = subprocess.run([sys.executable, "-m", "bivar.cli", "render", str(LOX), "--width", "32", "--height", "24",
                           "--out", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=300,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines and all(line.startswith(("note:", "camera:", "transfer function:")) for line in lines), lines


def test_raw_grid_and_file_paths_meet_in_grid_to_mesh():
    """`bivar.read` adds no conversion of its own: a RawGrid of the same cells gives the same mesh."""
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    grid = RawGrid(points, np.array([10]), np.array([0, 4]), np.arange(4), {"f": points[:, 0]}, {}, None, [])
    import meshio

    via_api = bivar.read(meshio.Mesh(points, [("tetra", np.arange(4)[None])], point_data={"f": points[:, 0]}))
    direct = grid_to_mesh(grid)
    np.testing.assert_array_equal(via_api.tets, direct.tets)
    np.testing.assert_array_equal(via_api.scalar, direct.scalar)
