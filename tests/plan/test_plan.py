"""The frame planner and the pass interface, without GL (numpy only)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bivar.core.camera import Camera, orbit_camera
from bivar.core.errors import NumericRangeError
from bivar.plan import FramePlanner, FrameStats, PlanError, View, interface, program_defines
from support import grid_mesh, make_tf as tf


BOX = {"type": "box", "s": [0.2, 0.9], "g": [0.0, 5.0], "color": [1, 0.5, 0.1], "opacity": 2.0}
BANDS = {"type": "sine_bands", "s": [0.0, 2.0], "g": [0.0, 9.0], "period": 0.1, "color": [1, 1, 1], "opacity": 1.0}
CAMERA = Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=48, height=40)


@pytest.fixture(scope="module")
def planner():
    return FramePlanner(grid_mesh())


# ---------------------------------------------------------------------------
# The interface tables

def test_uniform_block_layout_follows_the_variant():
    t = tf([BOX, BANDS], transfer1d={"s": [0, 1, 2], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1], [0, 0, 0, 0]]})
    defines = program_defines(t, "analytic", View.from_camera(CAMERA))
    members = interface.block_members(defines)
    names = [m[0] for m in members]
    assert names[:3] == ["eye", "forward", "right"] and "wcolor" in names and "knot_s" not in names
    assert "clip_z" not in names                               # no scene depth: no clip rows
    rows = sum(r for _, _, r, _ in members)
    block = interface.pack_uniforms({"wcolor": [(1, 2, 3, 4), (5, 6, 7, 8)]}, defines)
    assert block.shape == (rows, 4) and block.dtype == np.float32
    start = sum(r for n, _, r, _ in members[:names.index("wcolor")])
    assert block[start:start + 2].tolist() == [[1, 2, 3, 4], [5, 6, 7, 8]]
    with pytest.raises(KeyError, match="knot_s"):
        interface.pack_uniforms({"knot_s": [0.0]}, defines)   # a member this variant lacks


def test_float_arrays_take_a_vec4_row_each():
    t = tf([], transfer1d={"s": [0, 1, 2], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1], [0, 0, 0, 0]]})
    defines = program_defines(t, "1d", View.from_camera(CAMERA))
    assert "float knot_s[3];" in interface.struct_source(defines)
    members = interface.block_members(defines)
    start = sum(r for n, _, r, _ in members[:[m[0] for m in members].index("knot_s")])
    block = interface.pack_uniforms({"knot_s": [0.5, 1.5, 2.5]}, defines)
    assert block[start:start + 3].tolist() == [[0.5, 0, 0, 0], [1.5, 0, 0, 0], [2.5, 0, 0, 0]]   # std140


def test_glsl_declarations_declare_every_varying_and_name_once():
    defines = program_defines(tf([BOX]), "analytic", View.from_camera(CAMERA))
    vert = interface.glsl_declarations("vertex", defines)
    frag = interface.glsl_declarations("fragment", defines)
    for name, kind in interface.varyings(defines):
        assert f"flat out {kind} {name};" in vert and f"flat in {kind} {name};" in frag
    assert "v_mask" in vert                                     # WIDGET_MASK: the mask varying
    for text in (vert, frag):
        assert text.count("uniform BivarBlock") == 1
        assert all(text.count(f"#define {name} ") == 1 for name in interface.NAMES)
    assert "out vec4 frag_color;" in frag and "frag_color" not in vert


# ---------------------------------------------------------------------------
# The cache policy

def test_a_time_series_step_keeps_the_visibility_order():
    view = View.from_camera(CAMERA)
    planner = FramePlanner(grid_mesh())
    assert planner.plan(tf([BOX]), view).stats.resorted
    step_mesh = grid_mesh(field=lambda p: np.sin(3.0 * p[:, 0]) + p[:, 2])   # the same points and cells
    step = planner.for_step(step_mesh, planner.cells.with_fields(step_mesh))
    kept = step.plan(tf([BOX]), view)
    assert not kept.stats.resorted and kept.cell_texture is not None           # the new fields go up, no sort
    fresh = FramePlanner(step_mesh).plan(tf([BOX]), view)
    assert fresh.stats.resorted and np.array_equal(kept.cell_texture, fresh.cell_texture)
    # Another geometry (a table prepared afresh): sorted anew.
    other = planner.for_step(step_mesh, FramePlanner(step_mesh).cells)
    assert other.plan(tf([BOX]), view).stats.resorted

def test_what_each_change_rebuilds(planner):
    view = View.from_camera(CAMERA)
    first = planner.plan(tf([BOX]), view)
    assert first.cell_texture is not None and first.stats.resorted and first.n_instances > 0
    again = planner.plan(tf([BOX]), view)
    assert again.cell_texture is None and not again.stats.resorted           # nothing changed
    recoloured = planner.plan(tf([dict(BOX, color=[0, 1, 0])]), view)
    assert recoloured.cell_texture is None and not np.array_equal(recoloured.uniforms, again.uniforms)
    narrower = planner.plan(tf([dict(BOX, s=[0.4, 0.6])]), view)
    assert narrower.cell_texture is not None and not narrower.stats.resorted
    assert narrower.n_instances < first.n_instances
    moved = np.eye(4)
    moved[:3, 3] = (0.3, 0.0, 0.1)
    placed = planner.plan(tf([dict(BOX, s=[0.4, 0.6])]), view, model=moved)
    assert placed.stats.resorted and placed.n_instances == narrower.n_instances   # a new eye, same cells
    cells = planner.cells
    planner.plan(tf([BOX]), View.from_camera(orbit_camera(CAMERA, 30.0)))
    assert planner.cells is cells                                              # never re-prepared


def test_tiles_pack_only_their_cells(planner):
    view = View.from_camera(CAMERA)
    whole = planner.plan(tf([BOX]), view)
    corner = planner.plan(tf([BOX]), view.tile(0, 0, 8, 8))
    assert corner.rect == (0, 0, 8, 8) and corner.cell_texture is not None
    assert corner.n_instances < whole.n_instances


def test_inputs_the_pass_cannot_draw_exactly(planner):
    view = View.from_camera(CAMERA)
    with pytest.raises(PlanError, match="1 to 1024 parts"):
        planner.plan(tf([BOX]), view, mode="approx", n_parts=2000)
    with pytest.raises(PlanError, match="too dense"):
        planner.plan(tf([dict(BANDS, period=1e-7)]), view)
    with pytest.raises(NumericRangeError, match=r"widgets\[0\]\.(half_width|period) = .* overflows"):
        planner.plan(tf([dict(BANDS, period=5e-324)]), view)        # the span / period overflows float32
    with pytest.raises(PlanError, match="singular"):
        planner.plan(tf([BOX]), view, model=np.diag([1.0, 0.0, 1.0, 1.0]))
    empty = planner.plan(tf([]), view)
    assert empty.empty and empty.cell_texture is None


def test_piece_bound_compiles_a_longer_loop_for_dense_bands(planner):
    view = View.from_camera(CAMERA)
    sparse = planner.plan(tf([BOX]), view)
    dense = planner.plan(tf([dict(BANDS, period=0.005)]), view)
    assert sparse.defines["MAX_PIECES"] == 64 and dense.defines["MAX_PIECES"] > 64
    assert dense.stats.max_pieces == dense.defines["MAX_PIECES"]


def test_more_widgets_than_mask_bits_still_cull_conservatively(planner):
    """Past the mask's 24 bits the mask is off, but no cell a later widget sees is dropped."""
    view = View.from_camera(CAMERA)
    far = dict(BOX, s=[50.0, 60.0])                       # meets no cell
    plan = planner.plan(tf([far] * 70 + [BOX]), view)      # the only visible widget is the 71st
    alone = planner.plan(tf([BOX]), view)
    assert "WIDGET_MASK" not in plan.defines and plan.n_instances == alone.n_instances > 0


# ---------------------------------------------------------------------------
# The ray path's tables and the choice between the paths

def test_ray_tables_neighbours_are_mutual_and_share_their_plane(planner):
    """Across every face with a neighbour, the neighbour's slot points back and holds the exactly
    negated plane (both cells compute the same crossing, bit for bit); the faces without one are the
    mesh's boundary."""
    tables = planner.rays
    nb = tables.geo[:, 16:].view(np.int32)
    has = nb >= 0
    cell, face = np.divmod(nb[has], 4)
    assert np.array_equal(nb[cell, face], np.nonzero(has.ravel())[0])
    planes = tables.geo[:, :16].reshape(-1, 4, 4)
    here = np.nonzero(has.ravel())[0]
    assert np.array_equal(planes.reshape(-1, 4)[here], -planes[cell, face])
    assert tables.n_faces == planner.cells.adjacency.n_boundary_faces == 6 * 2 * 4 * 4   # a 4^3 grid's surface
    assert len(tables.faces) == 3 * tables.n_faces
    assert planner.rays is tables                 # built once


def test_locate_finds_the_cell_around_a_point(planner):
    tables = planner.rays
    origin = planner.cells.origin
    rng = np.random.default_rng(3)
    for point in rng.uniform(0.01, 0.99, (20, 3)):
        cell = tables.locate(point - origin, 1e-9)
        assert cell >= 0
        planes = tables.planes[cell].astype(np.float64)
        assert (planes[:, :3] @ (point - origin) + planes[:, 3]).min() >= -1e-6
    assert tables.locate(np.array([2.0, 0.5, 0.5]) - origin, 1e-9) == -1
    # On the mesh's surface, at a corner and on a face, beyond its box by less than the tolerance: a cell there.
    for point in ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.0 + 1e-7, 0.5, 0.5]):
        assert tables.locate(np.array(point) - origin, 1e-6) >= 0, point
    assert tables.locate(np.array([1.0 + 1e-5, 0.5, 0.5]) - origin, 1e-6) == -1


def test_choose_method_cost_model():
    from bivar.plan.rays import RAYS_CELLS_PER_PIXEL, choose_method

    assert choose_method("pt", 10 ** 6, 10.0, True) == ("pt", "asked for")
    assert choose_method("rays", 1, 1e6, True) == ("rays", "asked for")
    assert choose_method("auto", int(2 * RAYS_CELLS_PER_PIXEL * 1000), 1000.0, True)[0] == "rays"
    assert choose_method("auto", int(0.5 * RAYS_CELLS_PER_PIXEL * 1000), 1000.0, True)[0] == "pt"
    method, why = choose_method("auto", 10 ** 6, 1000.0, False)
    assert method == "pt" and "compute shaders" in why
    # A tile the mesh's box does not reach: rays (no cell goes through a vertex stage), said so, not "per pixel".
    method, why = choose_method("auto", 10, 0.0, True)
    assert method == "rays" and "covers none of the region's pixels" in why
    with pytest.raises(ValueError, match="unknown method"):
        choose_method("fast", 1, 1.0, True)


def test_a_frames_miss_scales_both_paths_until_the_other_is_drawn():
    """What a frame taught (its measured over predicted ms) scales its own path, and the other path of the
    same variant until that one is drawn: a slow machine slows both, so auto's choice stays the model's."""
    from bivar.plan.cost import CostModel, FrameFeatures

    model = CostModel({"pt/analytic": [1.0, 1e-3, 1e-3, 0.0], "rays/analytic": [1.0, 0.0, 1e-3, 0.0]})
    f = FrameFeatures(cells=1e5, fragments=1e6, visits=1e6, pixels=1e5, faces=1e4, units=1.0)
    pt, rays = model.predict(f, "pt", "analytic", "v"), model.predict(f, "rays", "analytic", "v")
    assert rays < pt
    model.observe(f, "rays", "analytic", "v", 4.0 * rays)         # rays drawn 4x slower than predicted
    assert model.predict(f, "rays", "analytic", "v") == pytest.approx(4.0 * rays)
    assert model.predict(f, "pt", "analytic", "v") == pytest.approx(4.0 * pt)   # the choice stays rays
    assert model.predict(f, "pt", "analytic", "other") == pytest.approx(pt)     # another variant: untaught
    model.observe(f, "pt", "analytic", "v", 2.0 * pt)             # now pt has its own
    assert model.predict(f, "pt", "analytic", "v") == pytest.approx(2.0 * pt)
    assert model.predict(f, "rays", "analytic", "v") == pytest.approx(4.0 * rays)


def test_a_typical_segment_spans_the_mean_chord_within_the_value_box():
    """The cost model's typical segment through a cell (`bivar.plan.cost.typical_segments`): centred in the
    value box, each field changing by |gradient| x the mean chord 4 V / S (less than the cell's width along
    the gradient, so within the box)."""
    from bivar.core.mesh import build_mesh
    from bivar.plan.cells import prepare_cells
    from bivar.plan.cost import typical_segments

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    for field, scale in ((points[:, 0] * 0.5, 0.5), (points[:, 0] * 1e-3, 1e-3)):
        cells = prepare_cells(build_mesh(points, np.array([[0, 1, 2, 3]]), field, scalar_name="f"))
        s0, s1, g0, g1 = (v[0] for v in typical_segments(cells, np.array([0])))
        faces = 1.5 + 0.5 * np.sqrt(3.0)              # three right triangles and one equilateral
        chord = 4.0 * (1.0 / 6.0) / faces
        lo, hi = cells.boxes[0][0], cells.boxes[1][0]
        assert np.isclose(s1 - s0, min(scale * chord, hi - lo), rtol=1e-5) and np.isclose(s0 + s1, lo + hi)
        assert cells.boxes[2][0] <= g0 <= g1 <= cells.boxes[3][0]


def test_auto_draws_the_other_path_once_where_the_model_puts_it_close(planner):
    """A cold prediction's pick is kept by the scaling above; where the other path was predicted within
    TRY_WITHIN of it, auto draws the next frame of the variant with that path, then takes the faster by
    both paths' own frames. Farther apart, it stays."""
    from bivar.plan.cost import TRY_WITHIN, CostModel

    view, box = View.from_camera(CAMERA), tf([BOX])

    def frame(model, variant, took=None):
        stats = FrameStats()
        method, why = planner.choose(box, view, method="auto", cost_model=model, stats=stats, variant=variant)
        if took is not None:
            model.observe(stats.features, method, "analytic", variant, took[method] * stats.predicted[method])
        return method, why, stats.predicted

    model = CostModel({"pt/analytic": [1.0, 1e-3, 1e-3, 0.0], "rays/analytic": [1.0, 0.0, 1e-3, 0.0]})
    first, _, predicted = frame(model, "probe")
    slower = "pt" if first == "rays" else "rays"
    assert predicted[slower] / predicted[first] < TRY_WITHIN   # this scene's two paths are close
    # The first pick turns out 3x slower than predicted, the other path half its prediction.
    took = {first: 3.0, slower: 0.5}
    assert frame(model, "v", took)[0] == first
    method, why, _ = frame(model, "v", took)
    assert method == slower and "once" in why, why
    method, why, predicted = frame(model, "v")
    assert method == slower and "once" not in why and predicted[slower] < predicted[first], why
    # Predicted farther apart than TRY_WITHIN: no trial.
    far = CostModel({f"{first}/analytic": model.coefficients[f"{first}/analytic"],
                     f"{slower}/analytic": 2.0 * TRY_WITHIN * model.coefficients[f"{slower}/analytic"]})
    assert frame(far, "w", took)[0] == first
    assert frame(far, "w", took)[0] == first


def test_ray_plan_mask_only_when_the_culling_changes(planner):
    view = View.from_camera(CAMERA)
    first = planner.plan_rays(tf([BOX]), view)
    assert first.defines["RAY_CAST"] and first.mask is not None and first.eye_cell == -1
    assert planner.plan_rays(tf([dict(BOX, color=[0, 1, 0])]), view).mask is None   # colour only
    assert planner.plan_rays(tf([dict(BOX, s=[0.3, 0.9])]), view).mask is not None   # a new range
    inside = View.from_camera(Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=70.0, width=8, height=8))
    assert planner.plan_rays(tf([BOX]), inside).eye_cell >= 0


def test_ray_tables_fill_one_layer_then_layers_and_are_refused_by_name_past_the_limits():
    from bivar.core.errors import BivarError
    from bivar.plan.rays import check_texture_size, texture_shape

    row, one = interface.CELLS_PER_ROW, interface.RAY_ROWS_ONE_LAYER * interface.CELLS_PER_ROW
    rows = interface.RAY_ROWS_PER_LAYER
    assert [texture_shape(m) for m in (0, row, row + 1, one, one + 1)] == \
        [(1, 1), (1, 1), (2, 1), (interface.RAY_ROWS_ONE_LAYER, 1), (rows, -(-(one // row + 1) // rows))]
    wide = row * max(texels for _, _, texels, _, _ in interface.RAY_CELL_TEXTURES)
    check_texture_size(one, size_limit=interface.RAY_ROWS_ONE_LAYER, layer_limit=1, where="here")
    layers = texture_shape(one + 1)[1]
    check_texture_size(one + 1, size_limit=wide, layer_limit=layers, where="here")
    with pytest.raises(BivarError, match=f"mesh too large for the ray path here: {one + 1:,} cells need {layers} texture"):
        check_texture_size(one + 1, size_limit=wide, layer_limit=layers - 1, where="here")
    with pytest.raises(BivarError, match="max_texture_size"):
        check_texture_size(10, size_limit=wide - 1, layer_limit=1, where="here")


# ---------------------------------------------------------------------------
# The boundary faces a region's entry layers draw

def accepted_entries(tables, origin, camera, slack):
    """(pixel, face) pairs whose ray the entry test of rays_entry_fragment.glsl keeps, in float64: the ray
    (a pixel centre's, in front of a perspective eye) crosses the face's plane inwards within `slack` of the
    cell's three other planes. Pixels are flat indices, rows from the bottom."""
    origins, directions = camera.rays()
    origins = origins - origin                                   # the cell frame (no transform)
    face_ids = tables.faces["face"][::3].astype(np.int64)
    planes = tables.geo[face_ids >> 2, :16].reshape(-1, 4, 4).astype(np.float64)     # (f, 4, 4)
    own = planes[np.arange(len(face_ids)), face_ids & 3]                                # (f, 4)
    slope = directions @ own[:, :3].T                                                   # (r, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(own[:, 3] + origins @ own[:, :3].T) / slope
    ok = (slope > 0) & (camera.is_ortho | (t > 0))
    x = origins[:, None] + np.where(ok, t, 0.0)[..., None] * directions[:, None]         # (r, f, 3)
    inside = np.einsum("rfc,fkc->rfk", x, planes[:, :, :3]) + planes[:, :, 3] >= -slack
    inside[:, np.arange(len(face_ids)), face_ids & 3] = True
    rows, faces = np.nonzero(ok & inside.all(axis=2))
    top, column = np.divmod(rows, camera.width)
    return (camera.height - 1 - top) * camera.width + column, faces


@pytest.mark.parametrize("case", ["slivers-outside", "slivers-inside-layer", "slivers-ortho", "grazing-top"])
def test_face_boxes_hold_every_entry(case):
    """Every pixel whose ray the entry test takes from a boundary face lies in that face's box
    (`bivar.plan.rays.face_bounds`), so a region drawing only the faces whose boxes reach it
    (`faces_for_rect`) misses no entry. The mesh has a layer of flat cells 1e-3 thick (dihedral angles
    near 0, boundary faces like needles) and the slack is 1e-3 of the mesh, 250x the shaders', so that how
    far the test reaches past a face's corners matters: boxes widened by the slack alone miss entries.
    The faces that face away from every ray (`facing_away`: empty boxes) take no entry, and are a third or
    more of them; rays inside the sliver layer graze its faces."""
    from bivar.plan.rays import face_bounds, faces_for_rect, facing_away

    planner = FramePlanner(grid_mesh(4, z_axis=[0.0, 0.25, 0.5, 0.501, 0.75, 1.0]))
    tables, origin = planner.rays, planner.cells.origin
    camera = {"slivers-outside": CAMERA,
              "slivers-inside-layer": Camera([2.5, 0.4, 0.5005], [0.5, 0.45, 0.5005], [0, 0, 1], fov_y=40.0,
                                             width=48, height=41),
              "slivers-ortho": Camera([3.0, 2.0, 0.5005], [0.5, 0.5, 0.5005], [0, 0, 1], ortho_height=1.6,
                                      width=40, height=41),
              # The eye 0.01 over the top face's plane, 1 degree of view: rows of rays enter by that face at
              # cosines of 0.004-0.007 to its plane.
              "grazing-top": Camera([2.5, 0.5, 1.01], [0.5, 0.5, 1.0], [0, 0, 1], fov_y=1.0, width=48, height=41)}[case]
    view, slack = View.from_camera(camera), 1e-3
    pixels, faces = accepted_entries(tables, origin, camera, slack)
    assert len(pixels) > 100

    def missed(reach):
        bounds = face_bounds(dataclasses.replace(tables, face_reach=reach), origin, view, np.eye(3), np.zeros(3),
                             slack)
        by_pixel = {}
        for pixel, face in zip(pixels, faces):
            by_pixel.setdefault(pixel, []).append(face)
        out = 0
        for pixel, wanted in by_pixel.items():
            y, x = divmod(int(pixel), camera.width)
            drawn = faces_for_rect(bounds, (x, y, 1, 1))
            out += 0 if drawn is None else len(set(wanted) - set(drawn.tolist()))
        return out

    assert missed(tables.face_reach) == 0
    assert facing_away(tables, origin, view, np.eye(3), np.zeros(3)).mean() > 0.33
    if case == "grazing-top":   # rays enter by the top faces (inward normal -z)
        ids = tables.faces["face"][::3][faces]
        assert (tables.planes[ids >> 2, ids & 3, 2] < -0.99).sum() > 10
    drawn = [faces_for_rect(face_bounds(tables, origin, view, np.eye(3), np.zeros(3), slack), (x, y, 1, 1))
             for y in range(camera.height) for x in range(camera.width)]
    assert np.median([tables.n_faces if d is None else len(d) for d in drawn]) < 0.2 * tables.n_faces
    assert missed(np.ones(tables.n_faces)) > 0        # the reach past the corners is what holds them


def test_faces_for_pixels_keeps_every_face_whose_box_holds_a_marked_pixel():
    """`faces_for_pixels` (the faces of an entry layer after the first): every face whose box holds the centre
    of a marked pixel is kept, and a face is kept only where its box reaches a marked pixel's bin; boxes
    that are infinite, empty, past the region or between pixel centres included."""
    from bivar.plan.rays import LAYER_BIN, faces_for_pixels

    rng = np.random.default_rng(7)
    rect = (13, 5, 61, 37)                      # x0, y0, w, h: a tile of a larger image
    x0, y0, w, h = rect
    lo = rng.uniform([-10, -10], [90, 60], (3000, 2))
    size = rng.exponential(3.0, (3000, 2))
    bounds = np.column_stack([lo[:, 0], lo[:, 0] + size[:, 0], lo[:, 1], lo[:, 1] + size[:, 1]])
    bounds[:5] = (-np.inf, np.inf, -np.inf, np.inf)
    bounds[5:10] = (np.inf, -np.inf, np.inf, -np.inf)
    bounds[10:20, 1] = bounds[10:20, 0] + 0.2   # narrower than a pixel: most hold no centre
    pixels = np.zeros((h, w), bool)
    pixels[rng.integers(0, h, 12), rng.integers(0, w, 12)] = True
    ys, xs = np.nonzero(pixels)
    centres_x, centres_y = x0 + xs + 0.5, y0 + ys + 0.5
    holds = ((bounds[:, 0, None] <= centres_x) & (centres_x <= bounds[:, 1, None])
             & (bounds[:, 2, None] <= centres_y) & (centres_y <= bounds[:, 3, None])).any(axis=1)
    # The bins' superset: a box holding some pixel centre of a bin with a marked pixel.
    bins = {(y // LAYER_BIN, x // LAYER_BIN) for y, x in zip(ys, xs)}
    in_bins = np.zeros(len(bounds), bool)
    for by, bx in bins:
        cx = x0 + np.arange(bx * LAYER_BIN, min(w, (bx + 1) * LAYER_BIN)) + 0.5
        cy = y0 + np.arange(by * LAYER_BIN, min(h, (by + 1) * LAYER_BIN)) + 0.5
        in_bins |= (((bounds[:, 0, None] <= cx) & (cx <= bounds[:, 1, None])).any(axis=1)
                    & ((bounds[:, 2, None] <= cy) & (cy <= bounds[:, 3, None])).any(axis=1))
    kept = np.zeros(len(bounds), bool)
    kept[faces_for_pixels(bounds, None, pixels, rect)] = True
    assert holds.sum() > 20 and not (holds & ~kept).any()
    assert not (kept & ~in_bins).any() and kept.sum() < 0.5 * len(bounds)
    assert kept[:5].all() and not kept[5:10].any()
    subset = np.arange(0, len(bounds), 3)
    assert np.array_equal(faces_for_pixels(bounds, subset, pixels, rect), subset[kept[subset]])
    assert len(faces_for_pixels(bounds, None, np.zeros((h, w), bool), rect)) == 0
