"""The ray-casting path (method="rays") against the exact CPU reference, on the hard cases.

Tolerances: the issue's accuracy target for the ray path, 1e-4 max abs in
analytic and 1d, 1e-3 in approx (its parts approximate the integral by
design; the CPU reference uses the same parts, so what is left is float32);
measured values on llvmpipe are in the comments (1e-7..3e-5: float32
rounding amplified by the steepest profile, as for the PT pass). The
watertight checks compare a ray through a vertex, an edge or a face with
rays 1e-6 beside it: the image changes by the field's gradient times 1e-6
there (the test fields vary by O(1) per unit), so 1e-5 separates rounding
from a cell counted twice or skipped (a whole cell: 0.05..0.6 here).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.render import image_error, render_cpu
from bivar.plan import View
from bivar.plan.cost import CostModel
from support import (SAMPLES, T1D, WIDGETS, beside, curved_field, grid_mesh, holes_mesh, image_tiles, lox_seam, make_tf as tf,
                     ray_cameras, vertex_views)

EVERYWHERE = {"type": "box", "s": [-10, 10], "g": [-10, 100], "color": [1.0, 0.5, 0.25], "opacity": 1.0}
TOL = {"analytic": 1e-4, "1d": 1e-4, "approx": 1e-3}
CAMERAS = ray_cameras()
PERSP, INSIDE, ORTHO_INSIDE, ORTHO_DIAG = (CAMERAS[k] for k in ("perspective", "inside", "ortho-inside",
                                                                "ortho-diagonal"))


@pytest.fixture(scope="module")
def grid(gl):
    mesh = grid_mesh()
    return mesh, gl.GLRenderer(mesh)


def rays(renderer, t, camera, **kwargs):
    from bivar.plan import FrameStats

    stats = FrameStats()
    image = renderer.render(t, camera, method="rays", stats=stats, **kwargs)
    assert stats.method == "rays" and stats.method_reason == "asked for"
    return image, stats


def check(image, ref, max_abs):
    err = image_error(image, ref)
    assert image.shape == ref.shape and image.dtype == np.float32
    assert err["max_abs"] <= max_abs, err
    return err


@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
@pytest.mark.parametrize("camera", [PERSP, INSIDE, ORTHO_INSIDE, ORTHO_DIAG],
                         ids=["perspective", "inside", "ortho-inside", "ortho-diagonal"])
def test_all_widgets_every_camera(grid, mode, camera):
    """Every widget type overlapping (F/B ramp and quadrature pieces), shading and silhouette; cameras
    outside, inside (the eye's cell located on the CPU; orthographic rays entering behind the eye),
    orthographic along face diagonals. measured: 2e-6..3e-5."""
    mesh, renderer = grid
    t = tf(list(WIDGETS.values()), transfer1d=T1D, shading={"ambient": 0.3, "diffuse": 0.5, "specular": 0.4,
                                                            "shininess": 8.0}, silhouette={"power": 1.5})
    ref = render_cpu(mesh, t, camera, mode=mode, n_parts=4)
    assert ref[..., 3].max() > 0.1     # the case shows something
    image, _ = rays(renderer, t, camera, mode=mode, n_parts=4)
    check(image, ref, TOL[mode])


@pytest.mark.parametrize("kind", list(WIDGETS))
@pytest.mark.parametrize("emission", ["weighted", "paper"])
def test_each_widget_type(grid, kind, emission):
    mesh, renderer = grid
    t = tf([WIDGETS[kind]], emission=emission)
    ref = render_cpu(mesh, t, PERSP)
    check(rays(renderer, t, PERSP)[0], ref, TOL["analytic"])   # measured <= 2.5e-5


@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("mode", ["analytic", "1d"])
def test_rays_along_edges_through_vertices(gl, axis, mode):
    """The issue's case: PT counts cells twice along rays through vertices there (0.32 in alpha at 35
    of 361 pixels when this was written); the walk covers each ray's length once. measured: 1.4e-6."""
    mesh = grid_mesh(20)
    renderer = gl.GLRenderer(mesh)
    camera = vertex_views(20)[axis]
    t = tf([EVERYWHERE, WIDGETS["gaussian"]], transfer1d=T1D)
    ref = render_cpu(mesh, t, camera, mode=mode)
    assert ref[..., 3].max() > 0.5
    check(rays(renderer, t, camera, mode=mode)[0], ref, TOL[mode])
    renderer.release()


@pytest.mark.parametrize("camera", [*vertex_views(20).values(), ORTHO_DIAG, PERSP],
                         ids=["axis-x", "axis-y", "axis-z", "ortho-diagonal", "perspective"])
def test_watertight(gl, camera):
    """Rays through vertices, along edges and in shared faces give what rays 1e-6 beside them give."""
    mesh = grid_mesh(20)
    renderer = gl.GLRenderer(mesh)
    t = tf([EVERYWHERE])
    on, _ = rays(renderer, t, camera)
    off, _ = rays(renderer, t, beside(camera))
    assert on[..., 3].max() > 0.5
    err = image_error(on, off)
    assert err["max_abs"] <= 1e-5, err   # measured: 3e-7..1.7e-6
    renderer.release()


def boundary_plane_views(n: int = 4) -> dict:
    """Views larger than the n^3 grid whose pixel rays lie exactly in its boundary planes, all six sides.

    Orthographic, along each axis both ways: 2n + 1 pixel centres 1/n apart from -1/2 to 3/2, so the
    rays run in the planes x, y, z = 0 and 1 (and along the boundary edges). Perspective: eyes on the
    lines where two boundary planes meet, looking along them; the middle row and column (ndc 0,
    exact) are the rays in those two planes (z = 1 and x = 1, z = 0 and x = 0, and so on)."""
    h, size = (2 * n + 1) / n, 2 * n + 1
    views = {}
    for axis in range(3):
        for sign in (1, -1):
            eye = np.full(3, 0.5)
            eye[axis] += 2.5 * sign
            target = np.full(3, 0.5)
            target[axis] = 0.0
            up = [0, 1, 0] if axis == 2 else [0, 0, 1]
            views[f"ortho{'+-'[sign < 0]}{'xyz'[axis]}"] = Camera(eye, target, up, ortho_height=h,
                                                               width=size, height=size)
    for name, eye, target in (("persp-x1z1", [1, -3, 1], [1, 0.5, 1]), ("persp-x0z0", [0, -3, 0], [0, 0.5, 0]),
                              ("persp-y1z0", [-3, 1, 0], [0.5, 1, 0]), ("persp-y0z1", [4, 0, 1], [0.5, 0, 1])):
        views[name] = Camera(eye, target, [0, 0, 1], fov_y=40.0, width=33, height=33)
    return views


@pytest.mark.parametrize("name", list(boundary_plane_views()))
def test_rays_in_boundary_planes_follow_the_tie_rule(grid, name):
    """A ray lying in a boundary face's plane is inside only where the face's inward normal is
    lexicographically positive (x = 0, y = 0, z = 0 here; raycast.py's rule). It was counted inside on
    x, y, z = 1 too when the walk ignored the planes it ran parallel to after a tie at a vertex had led
    it into a cell it only touched (0.63 in alpha in the orthographic views, 0.96 in persp-y0z1), and
    the pixel rays' float32 offset from the plane (1e-8, from rounding the ndc) made the tie a coin
    toss (that hit PT too). measured: 6e-8..2.4e-6, float32 rounding of a fully inside ray."""
    mesh, renderer = grid
    camera = boundary_plane_views()[name]
    t = tf([EVERYWHERE, WIDGETS["gaussian"]])
    ref = render_cpu(mesh, t, camera)
    assert ref[..., 3].max() > 0.5   # the case shows something
    check(rays(renderer, t, camera)[0], ref, TOL["analytic"])
    check(renderer.render(t, camera, method="pt"), ref, TOL["analytic"])


def test_slivers(gl):
    """A layer of cells 1e-4 thick (slivers, nearly flat faces) between two ordinary ones."""
    mesh = grid_mesh(4, z_axis=[0.0, 0.25, 0.5, 0.5001, 0.75, 1.0])
    renderer = gl.GLRenderer(mesh)
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    for camera in (PERSP, ORTHO_DIAG):
        for mode in ("analytic", "1d"):
            ref = render_cpu(mesh, t, camera, mode=mode)
            check(rays(renderer, t, camera, mode=mode)[0], ref, TOL[mode])   # measured <= 3e-5
    renderer.release()


def test_non_convex_mesh_with_holes(gl):
    """Cells taken out of the grid (a tunnel through it and a pocket inside): rays leave and re-enter, the
    walk goes on at the next entry layer; a perspective eye in the pocket starts from the entry layers."""
    mesh = holes_mesh()
    renderer = gl.GLRenderer(mesh)
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    across, in_pocket, ortho = (CAMERAS[k] for k in ("holes-across", "holes-pocket", "holes-ortho"))
    for camera in (across, in_pocket, ortho, PERSP):
        for mode in ("analytic", "1d"):
            ref = render_cpu(mesh, t, camera, mode=mode)
            image, stats = rays(renderer, t, camera, mode=mode)
            check(image, ref, TOL[mode])                 # measured <= 2e-5
            assert stats.ray_layers >= 2                 # some rays re-entered
    assert renderer.planner._eye_cell == -1              # the pocket's eye is in no cell
    renderer.release()


def test_overlapping_cells_are_refused_by_name(gl):
    """Two grids through each other (cells overlapping, no shared faces): a walk through face neighbours
    sees one sheet where a ray is inside both, and was off by 0.43 in alpha here. The walk counts the
    rays that enter the mesh through a face's triangle while inside it, and the frame is refused by
    name; auto draws it with PT instead, exactly, and says why."""
    from bivar.gl.renderer import RayPathRefused
    from bivar.plan import FrameStats

    one = grid_mesh(4)
    points = np.concatenate([one.points, one.points + [0.5, 0.3, 0.2]])
    mesh = build_mesh(points, np.concatenate([one.tets, one.tets + len(one.points)]), curved_field(points),
                      scalar_name="f")
    renderer = gl.GLRenderer(mesh)
    renderer.cost_model = CostModel()   # no fitted coefficients: auto follows the cells-per-pixel rule
    t = tf([EVERYWHERE])
    camera = Camera([0.7, -3.0, 0.6], [0.75, 0.65, 0.6], [0, 0, 1], fov_y=40.0, width=12, height=10)
    with pytest.raises(RayPathRefused, match="overlapping cells"):
        renderer.render(t, camera, method="rays")
    stats = FrameStats()
    image = renderer.render(t, camera, method="auto", stats=stats)
    assert stats.method == "pt" and "per pixel >" in stats.method_reason   # auto took rays first
    assert "refused by the ray path" in stats.method_reason
    check(image, render_cpu(mesh, t, camera), TOL["analytic"])
    renderer.release()


def test_opaque_segments_stop_early(grid):
    """Opacity 1e3 per unit: rays saturate in their first cells and stop (fewer cell visits than rays
    that see through), and the image is still the exact one."""
    mesh, renderer = grid
    clear = tf([dict(EVERYWHERE, opacity=0.01)])
    opaque = tf([dict(EVERYWHERE, opacity=1000.0)])
    _, seen_through = rays(renderer, clear, PERSP)
    image, stopped = rays(renderer, opaque, PERSP)
    check(image, render_cpu(mesh, opaque, PERSP), TOL["analytic"])
    assert stopped.cells_visited < 0.5 * seen_through.cells_visited


@pytest.mark.parametrize("n, size, where", [(6, 128, "inside"), (8, 96, "inside"), (14, 96, "outside")])
def test_the_cost_model_counts_the_cells_rays_visit(gl, n, size, where):
    """The cost model's count of a frame's visits (`bivar.plan.cost.covered_fragments`, counted before
    drawing) against the cells the walk visited, with every cell drawn and no ray stopping early. Measured:
    1.28-1.33 with the eye inside, 0.84 outside; Cauchy's S / (4 d^2) alone counted 2.7-2.8x with the eye
    inside (each cell next to it covering the whole image), and the fit learnt the walk's cost wrong."""
    from bivar.plan.calibrate import grid as calibration_grid, scene_camera

    renderer = gl.GLRenderer(calibration_grid(n))
    renderer.cost_model = CostModel()   # features counted, nothing predicted
    _, stats = rays(renderer, tf([dict(EVERYWHERE, opacity=1e-6)]), scene_camera(where, size))
    assert 0.6 <= stats.features.visits / stats.cells_visited <= 1.6, (stats.features.visits, stats.cells_visited)
    renderer.release()


def test_view_range_and_regions(grid):
    """A view range (clip start inside the mesh) and a region of the image, as the PT pass draws them."""
    from bivar.plan import View

    mesh, renderer = grid
    t = tf(list(WIDGETS.values()))
    view = View.from_camera(PERSP)
    full, _ = rays(renderer, t, view)
    x0, y0, w, h = 10, 5, 20, 17
    tile, _ = rays(renderer, t, view.tile(x0, y0, w, h))
    rows = slice(PERSP.height - y0 - h, PERSP.height - y0)
    assert np.array_equal(tile, full[rows, x0:x0 + w])
    pt = renderer.render(t, dataclasses.replace(view, view_range=(3.4, 3.9)))
    ranged, _ = rays(renderer, t, dataclasses.replace(view, view_range=(3.4, 3.9)))
    assert 0 < ranged[..., 3].max() < full[..., 3].max()
    check(ranged, pt, TOL["analytic"])


#: An eye in the middle of test_slivers' layer of cells 1e-4 thick, its middle row of rays inside the layer.
IN_SLIVERS = Camera([2.5, 0.4, 0.50005], [0.5, 0.45, 0.50005], [0, 0, 1], fov_y=40.0, width=48, height=41)


@pytest.mark.parametrize("case", ["axis-x", "perspective", "inside", "holes-pocket", "holes-ortho", "holes-tunnel",
                                  "slivers"])
def test_tiles_rasterize_only_their_faces(gl, case):
    """A tile's entry layers rasterize only the boundary faces that can reach its pixels
    (`RayPlan.faces`; the whole frame those in the image), the frame matches the CPU reference, and the tiles
    put together are the frame, bit for bit: rays through vertices
    and along faces (an axis view of a grid), an eye inside, an eye in a pocket or a tunnel and rays
    that leave and re-enter (the mesh with holes), rays inside a layer of slivers, orthographic and
    perspective."""
    mesh = {"axis-x": lambda: grid_mesh(20), "slivers": lambda: grid_mesh(4, z_axis=[0.0, 0.25, 0.5, 0.5001, 0.75, 1.0])
            }.get(case, holes_mesh if case.startswith("holes") else grid_mesh)()
    camera = {"axis-x": vertex_views(20)["x"], "slivers": IN_SLIVERS}.get(case) or CAMERAS[case]
    renderer = gl.GLRenderer(mesh)
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    view = View.from_camera(camera)
    full, _ = rays(renderer, t, view)
    check(full, render_cpu(mesh, t, camera), TOL["analytic"])   # the whole frame culls faces too
    assert full[..., 3].max() > 0.1
    picked = []
    out = np.zeros_like(full)
    for x0, y0, w, h in image_tiles(camera.width, camera.height):
        tile, stats = rays(renderer, t, view.tile(x0, y0, w, h))
        picked.append(stats.entry_faces)
        out[camera.height - y0 - h:camera.height - y0, x0:x0 + w] = tile
    assert np.array_equal(out, full)
    assert min(picked) < 0.5 * renderer.planner.rays.n_faces, picked   # the tiles left faces out
    renderer.release()


#: (holes_mesh size, camera, whether the last entry layer draws fewer faces than the first)
LAYERED = [(10, "perspective", True), (10, "holes-across", True), (6, "holes-across", True), (10, "holes-tunnel", True),
           (6, "ortho-inside", False), (6, "inside", False), (6, "holes-ortho", False)]


@pytest.mark.parametrize("n, case, fewer", LAYERED)
def test_entry_layers_leave_out_faces_no_ray_enters_by(gl, n, case, fewer, monkeypatch):
    """The entry layers leave out the faces that face away from every ray (`rays.facing_away`), and each
    layer after the first draws only the faces that can reach a pixel that took an entry in the layer
    before (`RayPlan.next_layer_corners`): the frame is the one whose layers all draw every face, bit for
    bit, and matches the CPU reference. The mesh with holes, whose rays leave and re-enter it (3 or 4
    layers), an eye inside it and in its tunnel, perspective and orthographic."""
    from bivar.plan import planner, rays as ray_tables

    mesh, camera = holes_mesh(n), CAMERAS[case]
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    renderer = gl.GLRenderer(mesh)
    image, stats = rays(renderer, t, camera)
    renderer.release()
    monkeypatch.setattr(planner, "LAYER_FACES_KEPT", 0.0)          # every layer draws the first layer's faces
    monkeypatch.setattr(ray_tables, "FACING_AWAY_COSINE", np.inf)  # and those are all the faces in view
    renderer = gl.GLRenderer(mesh)
    every, every_stats = rays(renderer, t, camera)
    renderer.release()
    assert np.array_equal(image, every)
    check(image, render_cpu(mesh, t, camera), TOL["analytic"])
    assert image[..., 3].max() > 0.1
    first = every_stats.layer_faces[0]
    assert set(every_stats.layer_faces) == {first} and stats.layer_faces[0] < 0.75 * first, stats.layer_faces
    if fewer:   # few rays re-enter: the last layers draw the faces near them
        assert len(stats.layer_faces) >= 3 and stats.layer_faces[-1] < 0.7 * stats.layer_faces[0], stats.layer_faces


@pytest.mark.parametrize("case", ["perspective", "inside", "ortho-diagonal", "holes-tunnel"])
def test_placed_mesh_leaves_out_faces_facing_away(gl, case):
    """A mesh placed by rotation, non-uniform scale, shear and translation (`model`): the faces left out as
    facing away from every ray (`rays.facing_away`, in the mesh's frame) are a third or more of those in
    view, and the frame is the CPU reference's for the mesh moved into world space. The cameras see the
    placed mesh as they see the unit cube: each is the test camera carried by the placement."""
    A = np.array([[1.3, 0.2, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 1.1]])
    angle = 0.7
    A = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]) @ A
    t_world = np.array([0.3, -0.2, 0.15])
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = A, t_world
    mesh = holes_mesh() if case.startswith("holes") else grid_mesh()
    world = dataclasses.replace(mesh, points=mesh.points @ A.T + t_world, gradient=mesh.gradient @ np.linalg.inv(A))
    c = CAMERAS[case]
    eye, target = A @ np.asarray(c.position) + t_world, A @ np.asarray(c.target) + t_world
    camera = dataclasses.replace(c, position=list(eye), target=list(target), up=list(A @ np.asarray(c.up)))
    t = tf(list(WIDGETS.values()), transfer1d=T1D)
    renderer = gl.GLRenderer(mesh)
    image, stats = rays(renderer, t, camera, model=M)
    assert stats.entry_faces < 0.67 * renderer.planner.rays.n_faces, stats.entry_faces
    renderer.release()
    reference = render_cpu(world, t, camera)
    assert reference[..., 3].max() > 0.1
    check(image, reference, TOL["analytic"])


def test_coplanar_entries_at_a_seam_take_the_face_the_ray_enters_by(gl):
    """Of boundary faces that cross a ray at the same z, the entry layers keep the one whose triangle the
    crossing lies in (`support.lox_seam`: coplanar faces on both sides of a seam that the mesh's faces do
    not match across; before, the face beside its triangle was kept, the walk left the mesh at the seam and
    the pixel lost 0.039 of alpha). The tile around that ray, against the CPU reference."""
    mesh, t, camera, (x0, y0, w, h) = lox_seam()
    renderer = gl.GLRenderer(mesh)
    image, _ = rays(renderer, t, View.from_camera(camera).tile(x0, y0, w, h), mode="1d")
    renderer.release()
    reference = render_cpu(mesh, t, camera, mode="1d")[camera.height - y0 - h:camera.height - y0, x0:x0 + w]
    assert reference[..., 3].max() > 0.05
    check(image, reference, TOL["1d"])


def test_tables_built_once_and_kept(grid):
    """The per-mesh tables are the planner's, reused across views, widget edits and modes."""
    mesh, renderer = grid
    rays(renderer, tf([WIDGETS["box"]]), PERSP)
    tables = renderer.planner.rays
    rays(renderer, tf([WIDGETS["gaussian"]]), ORTHO_DIAG)
    rays(renderer, tf([WIDGETS["box"]], transfer1d=T1D), INSIDE, mode="1d")
    assert renderer.planner.rays is tables


def test_auto_method_records_its_choice(grid):
    from bivar.plan import FrameStats

    mesh, renderer = grid
    t = tf([WIDGETS["box"]])
    stats = FrameStats()
    kept, renderer.cost_model = renderer.cost_model, CostModel()   # the rule (tests/gl/test_gl_cost_model.py: the model)
    small = renderer.render(t, PERSP, method="auto", stats=stats)
    # 384 cells over ~1.9e3 covered pixels: the cost model takes PT.
    assert stats.method == "pt" and stats.method_reason.startswith("auto:")
    big = dataclasses.replace(PERSP, width=8, height=6)
    renderer.render(t, big, method="auto", stats=stats)
    assert stats.method == "rays" and "per pixel >" in stats.method_reason
    assert small.shape == (PERSP.height, PERSP.width, 4)
    renderer.cost_model = kept


@pytest.fixture(scope="module")
def bluntfin(gl):
    from bivar.io.documents import load_camera, load_transfer_function
    from bivar.io.readers import read_mesh

    mesh = read_mesh(SAMPLES / "bluntfin" / "bluntfin_tets.vtu")
    return (mesh, load_transfer_function(SAMPLES / "bluntfin_tf.json"), load_camera(SAMPLES / "bluntfin_camera.json"),
            gl.GLRenderer(mesh))


@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
def test_bluntfin_sample(bluntfin, mode):
    """A real mesh (224,874 cells, 213 of them flat, a curved non-convex boundary): the sample's view at
    64x48. measured: analytic 2.8e-6, 1d 4.8e-6, approx 7.3e-4 (PT's too, to the digit: the shared
    approx integration's float32, not the walk)."""
    mesh, t, camera, renderer = bluntfin
    camera = dataclasses.replace(camera, width=64, height=48)
    ref = render_cpu(mesh, t, camera, mode=mode)
    assert ref[..., 3].max() > 0.3
    check(rays(renderer, t, camera, mode=mode)[0], ref, TOL[mode])


@pytest.mark.parametrize("size, pixel", [(512, (307, 135)), (512, (239, 129))])
def test_bluntfin_rays_just_beside_the_boundary(bluntfin, size, pixel):
    """33x33 pixels of the sample view at size x size (the same pixel size), centred on one of two rays
    of it that pass beside a boundary edge within the entry faces' cover (1/32 pixel) and slack:
    taken in by a boundary face crossed just beside its triangle (or by the wrong one of two faces
    at an edge), after which the walk counted the length from there through cells the ray
    misses: 5.4e-3 and 1.6e-3 here (PT: 1e-5). measured: 1.1e-5 and 3.7e-6, as PT."""
    mesh, t, camera, renderer = bluntfin
    big = dataclasses.replace(camera, width=size, height=size)
    origins, directions = big.rays()
    ray = pixel[0] * big.width + pixel[1]
    reach = np.linalg.norm(np.asarray(camera.target) - camera.position)
    zoom = dataclasses.replace(big, target=origins[ray] + reach * directions[ray], fov_y=camera.fov_y * 33 / size,
                               width=33, height=33)
    ref = render_cpu(mesh, t, zoom)
    assert ref[..., 3].max() > 0.1
    check(rays(renderer, t, zoom)[0], ref, TOL["analytic"])


def test_bluntfin_sample_view_at_256(bluntfin):
    """The sample view at 256x256, whole, against PT (which is within 8.4e-6 of the CPU reference
    there, measured; a CPU reference of it takes 10 s): one ray passes 1/1400 pixel inside the
    2-degree tip of a boundary triangle 31 pixels long, which the entry pass did not rasterize while
    its corners' cover was clamped at 1/32 of the mitre; the ray was lost (3.2e-2 in alpha).
    measured: 2.4e-6."""
    mesh, t, camera, renderer = bluntfin
    camera = dataclasses.replace(camera, width=256, height=256)
    check(rays(renderer, t, camera)[0], renderer.render(t, camera, method="pt"), TOL["analytic"])


def test_bluntfin_approx_error_bound_at_128(bluntfin):
    """The sample view at 128x128 in approx with an error bound, rays against PT (the same mode and
    parts rule): Mesa 22.3's llvmpipe compiled the walk's `continue` past the entry face as a `break`
    in this program, so one ray found no exit plane and the frame was refused ("lost 1 rays").
    measured: 1.2e-6 after."""
    mesh, t, camera, renderer = bluntfin
    camera = dataclasses.replace(camera, width=128, height=128)
    options = dict(mode="approx", approx_error=0.03)
    check(rays(renderer, t, camera, **options)[0], renderer.render(t, camera, method="pt", **options), TOL["approx"])


def test_tables_over_many_texture_layers_draw_the_same_image(gl, monkeypatch):
    """The per-cell textures hold a mesh past 16.7M cells in layers of RAY_CELLS_PER_LAYER cells (the walk
    compiled with RAY_LAYERED). With layers from 3 rows on, of 2 rows each (2,048 cells), an 8^3 grid's
    3,072 cells span 2 layers and a 12^3 grid's 10,368 span 6, the last one part full: the same image,
    bit for bit, as one layer."""
    from bivar.plan import interface

    t = tf([WIDGETS["gaussian"], WIDGETS["triangle_bands"]], transfer1d=T1D)
    for n in (8, 12):
        mesh = grid_mesh(n)
        one = rays(gl.GLRenderer(mesh), t, PERSP)[0]
        with monkeypatch.context() as patch:
            patch.setattr(interface, "RAY_ROWS_ONE_LAYER", 2)
            patch.setattr(interface, "RAY_ROWS_PER_LAYER", 2)
            patch.setattr(interface, "RAY_CELLS_PER_LAYER", 2 * interface.CELLS_PER_ROW)
            renderer = gl.GLRenderer(mesh)
            layered = rays(renderer, t, PERSP)[0]
            assert renderer.rays._buffers["geo_tex"].layers == -(-mesh.n_tets // 2048) > 1
            assert "RAY_LAYERED" in renderer.planner.plan_rays(t, View.from_camera(PERSP)).defines
        assert one[..., 3].max() > 0.3
        assert np.array_equal(layered, one)
