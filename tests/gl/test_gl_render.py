"""The GL pass against the exact CPU reference, image by image.

Tolerances (RMSE / max abs over RGBA) are set from measurements on llvmpipe
(Mesa 22.3, float32 everywhere) at about 3-5x what was measured; the measured
values are in the comments. The GL pass computes the same segments and the
same closed forms as the CPU reference in float32, so its error is float32
rounding (1e-7 relative) amplified by the steepest profile: a triangle or
sine band of opacity 20 over 0.02 in s turns a 1e-7 error in s into ~1e-5 in
colour; plus the F/B table (5e-6 relative, addon/shaders/ramp.glsl) and, in the
analytic mode's general case, 4-point composite Gauss-Legendre quadrature.
"""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.errors import BivarError
from bivar.core.render import image_error, render_cpu
from bivar.io.documents import load_camera, load_transfer_function
from support import COLOR_RAMPS, SAMPLES, T1D, WIDGETS, grid_mesh, make_tf as tf

@pytest.fixture(scope="module")
def grid(gl):
    mesh = grid_mesh()
    return mesh, gl.GLRenderer(mesh)


PERSP = Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=48, height=40)
INSIDE = Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=70.0, width=40, height=40)
# Rays in the grid's diagonal face planes and along its edges (exact tie rules).
ORTHO_AXIS = Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=1.0, width=16, height=16)
ORTHO_DIAG = Camera([3.0, 3.0, 3.0], [0.0, 0.0, 0.0], [0, 0, 1], ortho_height=1.6, width=32, height=32)

# Measured maxima on llvmpipe: box/gaussian 2e-6..4e-6 (RMSE 2e-7..4e-7);
# bands 2.5e-5 (RMSE 1.6e-6); trapezoid, tent, ramp 6e-7..2.4e-6 (RMSE 5e-8..1.8e-7).
TOL = {"box": (1e-6, 1.5e-5), "gaussian": (1.5e-6, 1.5e-5),
       "triangle_bands": (6e-6, 1e-4), "sine_bands": (3e-6, 1e-4),
       "trapezoid": (6e-7, 1e-5), "tent": (6e-7, 1e-5), "ramp": (6e-7, 1e-5)}


def check(img, ref, rmse, max_abs):
    err = image_error(img, ref)
    assert img.shape == ref.shape and img.dtype == np.float32
    assert err["rmse"] <= rmse and err["max_abs"] <= max_abs, err
    return err


@pytest.mark.parametrize("kind", list(WIDGETS))
@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("mode", ["analytic", "approx"])
def test_each_widget_type(grid, kind, emission, mode):
    mesh, renderer = grid
    t = tf([WIDGETS[kind]], emission=emission)
    ref = render_cpu(mesh, t, PERSP, mode=mode, n_parts=4)
    assert ref[..., 3].max() > 0.5  # the case shows something
    check(renderer.render(t, PERSP, mode=mode, n_parts=4), ref, *TOL[kind])


@pytest.mark.parametrize("kind", list(WIDGETS))
@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("mode", ["analytic", "approx"])
def test_color_ramp_on_each_widget_type(grid, kind, emission, mode):
    """A colour ramp along s: 1D weights of a linear colour (one linear widget), F/B with the ramp's
    colours (paper), quadrature (curved widgets); the ramp changes the image by 0.2..0.8."""
    mesh, renderer = grid
    t = tf([dict(WIDGETS[kind], color_ramp=COLOR_RAMPS["warm"])], emission=emission)
    ref = render_cpu(mesh, t, PERSP, mode=mode, n_parts=4)
    plain = render_cpu(mesh, tf([WIDGETS[kind]], emission=emission), PERSP, mode=mode, n_parts=4)
    assert image_error(ref, plain)["max_abs"] > 0.1   # the ramp shows
    # measured: max 5e-7..8e-6, RMSE 3e-8..3.8e-7
    check(renderer.render(t, PERSP, mode=mode, n_parts=4), ref, 1.5e-6, 4e-5)


@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("method", ["pt", "rays"])
def test_color_ramps_overlapping(grid, emission, method):
    """Overlapping widgets, some with ramps: the quadrature with the ramps' colours (weighted), on
    both GPU paths (they share the integration GLSL)."""
    mesh, renderer = grid
    widgets = [dict(w, color_ramp=COLOR_RAMPS["warm" if k % 2 else "cool"]) if k < 4 else w
               for k, w in enumerate(WIDGETS.values())]
    t = tf(widgets, emission=emission)
    # measured (pt): max 7.8e-6, RMSE 2.4e-7
    check(renderer.render(t, PERSP, method=method), render_cpu(mesh, t, PERSP), 1.5e-6, 4e-5)


@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
def test_all_widgets_overlapping(grid, emission, mode):
    """Overlaps of different colours: F/B for box+triangle, quadrature for Gaussian/sine."""
    mesh, renderer = grid
    t = tf(list(WIDGETS.values()), emission=emission, transfer1d=T1D)
    ref = render_cpu(mesh, t, PERSP, mode=mode, n_parts=4)
    # measured: analytic 2.5e-5 / RMSE 1.1e-6; approx 1.8e-5; 1d 2.1e-6 / 2.2e-7
    check(renderer.render(t, PERSP, mode=mode, n_parts=4), ref, 5e-6, 1e-4)


def test_overlap_quadrature_hard_cases(grid):
    """Thin opaque Gaussian and opaque sine bands over a box: the general-case quadrature."""
    mesh, renderer = grid
    cases = [
        [{"type": "gaussian", "center": [0.6, 1.3], "sigma": [0.02, 0.3], "color": [0.2, 0.6, 1], "opacity": 300.0},
         {"type": "box", "s": [0.0, 1.5], "g": [0.0, 9.0], "color": [0.9, 0.2, 0.2], "opacity": 1.0}],
        [{"type": "sine_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.3, "color": [0.2, 0.6, 1], "opacity": 60.0},
         {"type": "box", "s": [0.0, 1.5], "g": [0.0, 9.0], "color": [0.9, 0.2, 0.2], "opacity": 1.0}],
    ]
    for widgets in cases:
        for emission in ("weighted", "paper"):
            t = tf(widgets, emission=emission)
            # measured: max 7.1e-5, RMSE 1.7e-6
            check(renderer.render(t, PERSP), render_cpu(mesh, t, PERSP), 6e-6, 2.5e-4)


@pytest.mark.parametrize("n_parts", [1, 2, 10, 20])
def test_approx_parts(grid, n_parts):
    mesh, renderer = grid
    t = tf(list(WIDGETS.values()))
    # measured: N=1 6.7e-5 / 2.2e-6, N=20 1.5e-5 / 1.1e-6
    check(renderer.render(t, PERSP, mode="approx", n_parts=n_parts),
          render_cpu(mesh, t, PERSP, mode="approx", n_parts=n_parts), 8e-6, 2.5e-4)


@pytest.mark.parametrize("extra", [
    {"shading": {"ambient": 0.3, "diffuse": 0.5, "specular": 0.4, "shininess": 8.0}},
    {"silhouette": {"power": 1.5}},
    {"shading": {"ambient": 0.3, "diffuse": 0.7}, "silhouette": {"power": 2.0}},
], ids=["shading", "silhouette", "both"])
@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
def test_shading_and_silhouette(grid, extra, mode):
    mesh, renderer = grid
    t = tf(list(WIDGETS.values()), transfer1d=T1D, **extra)
    # measured: 2.5e-5 / 9e-7
    check(renderer.render(t, PERSP, mode=mode, n_parts=3), render_cpu(mesh, t, PERSP, mode=mode, n_parts=3),
          5e-6, 1e-4)


@pytest.mark.parametrize("camera", [INSIDE, ORTHO_AXIS, ORTHO_DIAG], ids=["inside", "ortho-axis", "ortho-diagonal"])
@pytest.mark.parametrize("mode", ["analytic", "1d"])
def test_cameras(grid, camera, mode):
    """Camera inside the mesh (back faces only: the cell around the eye still shows) and
    orthographic views whose rays lie in face planes and run along edges."""
    mesh, renderer = grid
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    ref = render_cpu(mesh, t, camera, mode=mode)
    # measured: inside 9e-7, ortho-axis 2.9e-6, ortho-diagonal 5.7e-6
    check(renderer.render(t, camera, mode=mode), ref, 3e-6, 3e-5)


def test_uniform_medium_exact(grid):
    """A box over everything: alpha = 1 - exp(-opacity * chord), also for rays along faces."""
    mesh, renderer = grid
    t = tf([{"type": "box", "s": [-10, 10], "g": [-10, 10], "color": [1.0, 0.5, 0.25], "opacity": 0.7}])
    for camera in (PERSP, ORTHO_AXIS, INSIDE):
        check(renderer.render(t, camera), render_cpu(mesh, t, camera), 1e-6, 3e-6)  # measured 6.6e-7


# ---------------------------------------------------------------------------
# Real samples

@pytest.fixture(scope="module")
def lox(gl):
    from bivar.io.readers import read_mesh

    mesh = read_mesh(SAMPLES / "lox_post" / "post_tets.vtu")
    camera = dataclasses.replace(load_camera(SAMPLES / "lox_camera.json"), width=64, height=64)
    return mesh, load_transfer_function(SAMPLES / "lox_tf.json"), camera


@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
def test_lox_post(gl, lox, mode):
    mesh, t, camera = lox
    ref = render_cpu(mesh, t, camera, mode=mode, n_parts=4)
    stats = gl.GLStats()
    img = gl.render_gl(mesh, t, camera, mode=mode, n_parts=4, stats=stats)
    assert stats.cells_drawn <= stats.cells_total and stats.order_exact_graph
    # measured (192^2): RMSE 4.9e-7, max 2.1e-5
    check(img, ref, 2e-6, 1e-4)


def test_lox_post_order_error(gl, lox):
    """The LOx post is not convex: centroid order is visibly wrong, MPVO with
    farthest-first across the gaps is not."""
    mesh, t, camera = lox
    ref = render_cpu(mesh, t, camera)
    errors = {order: image_error(gl.GLRenderer(mesh, order=order).render(t, camera), ref)
              for order in ("mpvo", "centroid")}
    # measured at 192^2: mpvo 4.9e-7 / 2.1e-5; centroid 1.1e-4 / 7.0e-3
    assert errors["mpvo"]["max_abs"] < 1e-4
    assert errors["centroid"]["max_abs"] > 10 * errors["mpvo"]["max_abs"]
    assert errors["centroid"]["rmse"] > 10 * errors["mpvo"]["rmse"]


@pytest.fixture(scope="module")
def bluntfin(gl):
    from bivar.io.readers import read_mesh

    mesh = read_mesh(SAMPLES / "bluntfin" / "bluntfin_tets.vtu")
    camera = dataclasses.replace(load_camera(SAMPLES / "bluntfin_camera.json"), width=40, height=30)
    return mesh, load_transfer_function(SAMPLES / "bluntfin_tf.json"), camera, gl.GLRenderer(mesh)


@pytest.mark.parametrize("mode", ["analytic", "1d"])
def test_bluntfin(bluntfin, mode):
    mesh, t, camera, renderer = bluntfin
    ref = render_cpu(mesh, t, camera, mode=mode)
    renderer.order_method = "mpvo"
    # measured: analytic 1.4e-6 / 1.1e-5, 1d 4.4e-7 / 8e-6
    check(renderer.render(t, camera, mode=mode), ref, 5e-6, 5e-5)
    # Centroid order (VTK's) costs ~150x in RMSE here: measured 2.1e-4 / 5.9e-3 (analytic).
    renderer.order_method = "centroid"
    err = image_error(renderer.render(t, camera, mode=mode), ref)
    renderer.order_method = "mpvo"
    assert err["rmse"] > 1e-5


def _placement():
    """An object transform with rotation, non-uniform scale, shear and translation."""
    angle = 0.7
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    A = R @ np.array([[1.3, 0.2, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 1.1]])
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = A, [0.3, -0.2, 0.15]
    return M


@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
def test_transform_is_a_uniform(gl, grid, mode):
    """A placed mesh draws what the CPU reference draws for the mesh moved into world space,
    and moving it re-sorts (the eye moved in the mesh's frame) but re-prepares nothing."""
    mesh, renderer = grid
    M = _placement()
    A, t = M[:3, :3], M[:3, 3]
    world = dataclasses.replace(mesh, points=mesh.points @ A.T + t, gradient=mesh.gradient @ np.linalg.inv(A))
    t_ = tf(list(WIDGETS.values()), transfer1d=T1D, shading={"ambient": 0.4, "diffuse": 0.6})
    cells = renderer.planner.cells
    ref = render_cpu(world, t_, PERSP, mode=mode, n_parts=3)
    assert ref[..., 3].max() > 0.3
    stats = gl.GLStats()
    check(renderer.render(t_, PERSP, mode=mode, n_parts=3, model=M, stats=stats), ref, 3e-6, 1e-4)
    assert renderer.planner.cells is cells


@pytest.mark.parametrize("camera", [PERSP, INSIDE, ORTHO_DIAG], ids=["persp", "inside", "ortho"])
def test_regions_tile_the_image(gl, grid, camera):
    """Drawing an image as tiles (render tiles, progressive refinement) gives the whole image's pixels,
    each tile drawing only the cells whose outline reaches it."""
    from bivar.plan import View

    mesh, renderer = grid
    t_ = tf(list(WIDGETS.values()))
    view = View.from_camera(camera)
    W, H = camera.width, camera.height
    stats = gl.GLStats()
    whole = renderer.render(t_, view, stats=stats)
    tiled = np.zeros_like(whole)
    instances = []
    for x0, w in ((0, W // 3), (W // 3, W - W // 3)):
        for y0, h in ((0, H // 3), (H // 3, H - H // 3)):
            part = gl.GLStats()
            tile = renderer.render(t_, view.tile(x0, y0, w, h), stats=part)
            instances.append(part.instances)
            rows = slice(H - y0 - h, H - y0)               # regions count rows from the bottom
            tiled[rows, x0:x0 + w] = tile
    assert whole[..., 3].max() > 0.5
    assert np.abs(tiled - whole).max() <= 1e-6
    assert max(instances) <= stats.instances and min(instances) < stats.instances   # a tile draws its own cells


def test_cell_texture_limit_message(gl, monkeypatch):
    import bivar.gl.renderer as R
    from bivar.plan import interface

    monkeypatch.setattr(interface, "CELLS_PER_ROW", 1 << 20)
    with pytest.raises(R.GLRenderError, match="GL_MAX_TEXTURE_SIZE.*cells"):
        R.GLRenderer(grid_mesh(1))


# ---------------------------------------------------------------------------
# Reuse, stats, bad input

def test_resort_only_on_view_change(gl, grid):
    """The planner's cache policy: a view change re-sorts, a widget range re-packs, a colour rebuilds nothing."""
    mesh, _ = grid
    renderer = gl.GLRenderer(mesh)
    t = tf([WIDGETS["box"]])
    first, again, moved = gl.GLStats(), gl.GLStats(), gl.GLStats()
    a = renderer.render(t, PERSP, stats=first)
    b = renderer.render(t, PERSP, stats=again)
    renderer.render(t, dataclasses.replace(PERSP, position=np.array([2.4, -1.7, 1.9])), stats=moved)
    assert first.resorted and not again.resorted and moved.resorted
    renderer.render(t, PERSP)
    narrower, recoloured = gl.GLStats(), gl.GLStats()
    renderer.render(tf([dict(WIDGETS["box"], s=[0.3, 0.8])]), PERSP, stats=narrower)
    assert not narrower.resorted and narrower.reuploaded
    renderer.render(tf([dict(WIDGETS["box"], s=[0.3, 0.8], color=[0, 1, 0])]), PERSP, stats=recoloured)
    assert not recoloured.resorted and not recoloured.reuploaded
    renderer.release()
    assert np.array_equal(a, b)
    assert set(first.seconds) == {"cull", "sort", "pack", "upload", "draw", "readback"}
    assert first.reuploaded and not again.reuploaded
    assert first.cells_drawn + first.cells_culled == mesh.n_tets


def test_previews_keep_the_order_for_small_turns(gl, grid):
    from bivar.core.camera import orbit_camera

    mesh, _ = grid
    renderer = gl.GLRenderer(mesh)
    t = tf([WIDGETS["box"]])
    renderer.render(t, PERSP)
    small, large, exact = gl.GLStats(), gl.GLStats(), gl.GLStats()
    renderer.render(t, orbit_camera(PERSP, 5.0), preview=True, stats=small)
    assert small.order_stale and not small.resorted and not small.reuploaded
    renderer.render(t, orbit_camera(PERSP, 25.0), preview=True, stats=large)
    assert not large.order_stale and large.resorted
    image = renderer.render(t, orbit_camera(PERSP, 5.0), stats=exact)          # the final image re-sorts
    assert exact.resorted and not exact.order_stale
    check(image, render_cpu(mesh, t, orbit_camera(PERSP, 5.0)), 1e-6, 1.5e-5)
    renderer.release()


def test_empty_transfer_function_gives_transparent_image(grid):
    mesh, renderer = grid
    img = renderer.render(tf([]), PERSP)
    assert img.shape == (40, 48, 4) and not img.any()


def test_bad_input(gl, grid):
    mesh, renderer = grid
    with pytest.raises(BivarError, match="transfer1d"):
        renderer.render(tf([WIDGETS["box"]]), PERSP, mode="1d")
    with pytest.raises(BivarError, match="1 to 1024 parts"):
        renderer.render(tf([WIDGETS["box"]]), PERSP, mode="approx", n_parts=0)
    with pytest.raises(ValueError, match="unknown mode"):
        renderer.render(tf([WIDGETS["box"]]), PERSP, mode="fast")
    big = dataclasses.replace(PERSP, width=100000, height=4)
    with pytest.raises(BivarError, match="exceeds"):
        renderer.render(tf([WIDGETS["box"]]), big)


def test_no_egl_is_a_clear_error(monkeypatch):
    import bivar.gl.context as C

    monkeypatch.setattr(C, "_libegl", lambda: None)
    with pytest.raises(C.GLUnavailableError, match="libEGL not found.*apt-get install"):
        C.create_context()


def test_cli_gl_backend(gl, tmp_path):
    cam = dict(load_camera(SAMPLES / "lox_camera.json").to_dict(), width=32, height=32)
    (tmp_path / "cam.json").write_text(json.dumps(cam))
    args = [sys.executable, "-m", "bivar.cli", "render", str(SAMPLES / "lox_post" / "post_tets.vtu"),
            "--tf", str(SAMPLES / "lox_tf.json"), "--camera", str(tmp_path / "cam.json")]
    subprocess.run(args + ["--backend", "cpu", "--out", str(tmp_path / "cpu.npy")], check=True, capture_output=True)
    run = subprocess.run(args + ["--out", str(tmp_path / "gl.npy"), "--reference", str(tmp_path / "cpu.npy")],
                         check=True, capture_output=True, text=True)
    assert "backend gl" in run.stdout and "method " in run.stdout and "(auto: " in run.stdout   # the default
    check(np.load(tmp_path / "gl.npy"), np.load(tmp_path / "cpu.npy"), 2e-6, 1e-4)
    run = subprocess.run(args + ["--method", "pt", "--out", str(tmp_path / "pt.npy")], check=True,
                         capture_output=True, text=True)
    assert "method pt (asked for), order mpvo" in run.stdout
    check(np.load(tmp_path / "pt.npy"), np.load(tmp_path / "cpu.npy"), 2e-6, 1e-4)
    run = subprocess.run(args + ["--method", "rays", "--out", str(tmp_path / "rays.npy"),
                                 "--stats-json", str(tmp_path / "stats.json")], check=True, capture_output=True, text=True)
    assert "method rays (asked for)" in run.stdout
    frames = json.loads((tmp_path / "stats.json").read_text())["frames"]
    assert [(f["method"], f["method_reason"]) for f in frames] == [("rays", "asked for")]
    check(np.load(tmp_path / "rays.npy"), np.load(tmp_path / "cpu.npy"), 2e-6, 1e-4)


# ---------------------------------------------------------------------------
# Dense bands: no segment is cut short

@pytest.mark.parametrize("method", ["pt", "rays"])
def test_dense_bands_are_integrated_exactly(gl, grid, method):
    """Bands 1/50 of a cell's value range: every segment has far more than 64 pieces, all integrated,
    by either path (they share the integration GLSL).

    Before the planner bounded the pieces per segment, the pass cut every
    segment at 64 pieces (max abs error 0.10 on such a case).
    """
    from bivar.core.transfer import cell_value_boxes

    mesh, renderer = grid
    s_min, s_max, _, _ = cell_value_boxes(mesh)
    period = float(np.median(s_max - s_min)) / 50
    bands = {"type": "triangle_bands", "s": [-1.0, 3.0], "g": [0.0, 9.0], "period": period,
             "half_width": 0.3 * period, "color": [0.3, 1.0, 0.6], "opacity": 0.4}
    t = tf([bands, WIDGETS["gaussian"]])
    stats = gl.GLStats()
    image = renderer.render(t, PERSP, stats=stats, method=method)
    assert stats.method == method and stats.max_pieces >= 256                     # the bound the program was compiled for
    ref = render_cpu(mesh, t, PERSP)
    assert ref[..., 3].max() > 0.3
    err = check(image, ref, 2e-5, 2e-4)
    print(f"dense bands (period {period:.4g}, up to {stats.max_pieces} pieces): "
          f"RMSE {err['rmse']:.2e}, max abs {err['max_abs']:.2e}")


def test_bands_too_dense_for_a_fragment_say_so(gl, grid):
    from bivar.plan import PlanError

    mesh, renderer = grid
    bands = {"type": "sine_bands", "s": [-1.0, 3.0], "g": [0.0, 9.0], "period": 1e-6, "color": [1, 1, 1],
             "opacity": 1.0}
    with pytest.raises(PlanError, match="too dense.*--backend cpu"):
        renderer.render(tf([bands]), PERSP)


def test_pieces_bound_covers_every_segment():
    """max_pieces bounds the pieces the CPU reference cuts on segments between random points of each cell."""
    from bivar.core.integrate import _band_features, _region_interval
    from bivar.core.transfer import cell_value_boxes
    from bivar.plan.planner import max_pieces

    mesh = grid_mesh()
    boxes = cell_value_boxes(mesh)
    rng = np.random.default_rng(7)
    s_cell = mesh.scalar[mesh.tets]                       # (m, 4)
    ends = []
    for _ in range(2):
        w = rng.dirichlet(np.ones(4), size=mesh.n_tets) ** 0.2   # towards the vertices: long segments
        w /= w.sum(axis=1, keepdims=True)
        ends.append((w * s_cell).sum(axis=1))
    sf, sb = ends
    g = np.zeros_like(sf)
    for period in (0.3, 0.05, 0.01):
        t = tf([dict(WIDGETS["triangle_bands"], period=period, half_width=0.2 * period),
                dict(WIDGETS["sine_bands"], period=period * 1.3, half_width=0.7 * period), WIDGETS["box"]])
        counts = np.ones(mesh.n_tets, np.int64)
        for widget in t.widgets:
            lo, hi = _region_interval(widget.region(), sf, sb - sf, g, g)
            counts += 2 * (hi > lo)
            if widget.is_banded:
                ids, _ = _band_features(widget, sf, sb - sf, lo, hi)
                counts += np.bincount(ids, minlength=mesh.n_tets)
        bound = max_pieces(t, boxes, np.ones(mesh.n_tets, bool))
        assert counts.max() > 8 and counts.max() <= bound, (period, counts.max(), bound)
