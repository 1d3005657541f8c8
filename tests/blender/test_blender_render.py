"""The render engine and the viewport's drawing function, headless (bpy module mode, Mesa llvmpipe).

Session scripts in ``tests/blender/`` render the LOX sample (8,750 tets) through
the installed extension's engine at 48x40 (a non-square image, Blender's
sensor fit), with the object moved, rotated and non-uniformly scaled, and save
each Combined pass as a float EXR, on every Blender of the matrix; here each is compared with the exact CPU
reference `render_cpu` for the engine's camera mapped to the spec's camera
(`View.to_camera`) and the object's mesh in world coordinates.

Tolerances are from what was measured (llvmpipe, bpy 5.0.1), with headroom
of about 10x: RMSE / max over RGBA 3.7e-7 / 8.5e-6 (analytic), 4.7e-7 / 1.0e-5
(approx, 6 parts), 4.2e-6 / 1.6e-4 (1d: F/B-table interpolation), 1.6e-7 / 2.8e-6
(silhouette power 2), 3.4e-7 / 1.2e-5 (animation frames).
"""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from bivar.core.camera import camera_from_dict
from bivar.core.render import image_error, render_cpu
from bivar.core.transfer import parse_transfer_function

from cpu_reference import clipped_reference, load_world_mesh, lox_folders
from harness import run_session

TOLERANCE = {"analytic": (5e-6, 1e-4), "approx": (5e-6, 1e-4), "1d": (5e-5, 2e-3),
             "silhouette": (5e-6, 1e-4), "anim1": (5e-6, 1e-4), "anim2": (5e-6, 1e-4)}


@pytest.fixture(scope="module")
def rendered(built, blender, tmp_path_factory):
    samples, out, user = lox_folders(tmp_path_factory, "render")
    run_session("session_render.py", built, samples, out, user=user, blender=blender)
    shutil.rmtree(samples)
    run_session("session_render_reload.py", out, user=user, blender=blender)
    return out, json.loads((out / "session_render.json").read_text()), \
        json.loads((out / "session_render_reload.json").read_text())


@pytest.mark.parametrize("case", sorted(TOLERANCE))
def test_engine_matches_cpu_reference(rendered, case):
    out, first, _ = rendered
    info = first["cases"][case]
    image = np.load(out / f"{case}.npy")
    reference = render_cpu(load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"]),
                           camera_from_dict(info["camera"]), mode=info["mode"], n_parts=info["segments"])
    assert image.shape == (40, 48, 4)
    assert reference[..., 3].max() > 0.7  # something substantial is on screen
    error = image_error(image, reference)
    rmse, max_abs = TOLERANCE[case]
    print(f"\n{case}: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e} ({info['seconds']:.2f} s render)")
    assert error["rmse"] < rmse and error["max_abs"] < max_abs, error


def test_viewport_rays_end_at_the_scene_surface(rendered):
    """An opaque surface inside the volume (a plane of constant view depth in
    the depth buffer) cuts every ray where it crosses it, not at cell
    granularity: the CPU reference is the exact renderer's segments clipped
    at the plane."""
    out, first, _ = rendered
    info, plane = first["cases"]["analytic"], first["depth_plane"]
    mesh, tf = load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"])
    camera = camera_from_dict(info["camera"])
    _, directions = camera.rays()
    end = plane["view_depth"] / (directions @ np.array(plane["forward"]))       # the plane along each ray
    expected = clipped_reference(mesh, tf, camera, end=end)
    image, full = np.load(out / "viewport_depth_plane.npy"), np.load(out / "analytic.npy")
    assert 0.05 < expected[..., 3].mean() < full[..., 3].mean() - 0.05  # the plane cuts off a real part
    error = image_error(image, expected)
    print(f"\ndepth plane: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e}")
    assert error["rmse"] < 5e-6 and error["max_abs"] < 2e-4, error


def test_animation_frames_follow_keyframes(rendered):
    out, first, _ = rendered
    assert [first["cases"][f"anim{f}"]["tf"]["widgets"][0]["opacity"] for f in (1, 2)] == [0.5, 4.0]
    assert not np.array_equal(np.load(out / "anim1.npy"), np.load(out / "anim2.npy"))


def test_film_not_transparent_composites_over_world(rendered):
    out, first, _ = rendered
    image, opaque = np.load(out / "analytic.npy"), np.load(out / "opaque.npy")
    expected = image.copy()
    expected[..., :3] += (1.0 - image[..., 3:]) * np.array(first["world_color"], np.float32)
    expected[..., 3] = 1.0
    assert image_error(opaque, expected)["max_abs"] < 1e-6


def test_viewport_draw_function(rendered):
    """The viewport's `draw_view` on an offscreen, with the camera's matrices: the engine's image.

    The handler itself (a window's POST_VIEW) cannot run headless; only its
    registration is checked (here and in test_blender_addon's lifecycle).
    """
    out, first, _ = rendered
    engine_image = np.load(out / "analytic.npy")
    assert np.array_equal(np.load(out / "viewport_no_depth.npy"), engine_image)
    assert np.array_equal(np.load(out / "viewport_depth_far.npy"), engine_image)  # depth buffer at 1: all pass
    assert not np.load(out / "viewport_depth_near.npy").any()                      # depth 0: all hidden
    vp = first["viewport"]
    assert not vp["same_view"]["resorted"] and not vp["same_view"]["reuploaded"]
    assert not vp["colour_edit"]["resorted"] and not vp["colour_edit"]["reuploaded"]  # uniforms only
    assert not vp["range_edit"]["resorted"] and vp["range_edit"]["reuploaded"]        # re-cull, no re-sort
    assert vp["range_edit"]["cells_drawn"] < vp["colour_edit"]["cells_drawn"]
    assert vp["view_change"]["resorted"]
    assert first["viewport_registered"]
    assert first["stats_panel"]["cells_drawn"] + first["stats_panel"]["cells_culled"] == 8750


def test_engine_tiles_progress_and_esc(rendered):
    """A render in 6 tiles is the one-tile image; progress rises after each tile; Esc stops between tiles."""
    out, first, _ = rendered
    assert np.array_equal(np.load(out / "tiled.npy"), np.load(out / "analytic.npy"))
    rows = [min(7 * k, 40) / 40 for k in range(1, 7)]    # bands of 7 rows: the share of rows done
    assert first["tile_progress"] == pytest.approx(rows)
    assert first["cancel"] == "cancelled" and first["cancel_progress"] == pytest.approx(rows[:2])


def test_progressive_viewport(rendered):
    """The draw handler's ProgressiveView: a preview at once, exact tiles until complete, then the cached image."""
    out, first, _ = rendered
    assert first["progressive_preparing"] <= 1, first["progressive_preparing"]   # the programs' compile at most
    states = [s["state"] for s in first["progressive"]]
    assert states[0] == "preview" and states[-3] == "complete" and states[-2] == "cached" and states[-1] == "preview"
    assert set(states[1:-3]) == {"refining"} and len(states) - 3 == 40 // 8   # one 48x8 tile per redraw
    assert [s["tiles_left"] for s in first["progressive"][:-2]] == list(range(5, -1, -1))
    exact, final = np.load(out / "progressive_exact.npy"), np.load(out / "progressive_final.npy")
    assert exact[..., 3].max() > 0.3
    assert image_error(final, exact)["max_abs"] <= 1e-6                       # tiles: the exact image
    assert np.array_equal(np.load(out / "progressive_cached.npy"), final)     # nothing changed: the same pixels
    preview = np.load(out / "progressive_preview.npy")
    assert image_error(preview, exact)["max_abs"] > 1e-3                       # a real preview
    # Shown by the composite shader from the small image and the tiles' own textures: the pixels of the
    # preview upsampled on the CPU with the tiles pasted over it, at every step.
    assert first["progressive_preview_factor"] > 1
    assert np.array_equal(preview, np.load(out / "progressive_preview_upsampled.npy"))
    assert len(first["progressive_halfway_off"]) == 4 and max(first["progressive_halfway_off"]) == 0.0
    first_keyed, again, moved, bumped = first["progressive_keyed"]
    assert again["state"] == "cached" and again["split_ms"]["depth"] == 0.0   # no depth read, no pass
    assert np.array_equal(np.load(out / "progressive_keyed.npy"), final)
    assert bumped["generation_bumped"] and moved["state"] == "preview"        # a moved object: new image
    # Refining with the handler's scene key: only the first redraw reads the scene's depth; each shows the
    # pieces so far, and the tiles drawn into one texture end as the exact image.
    keyed_refining = first["progressive_keyed_refining"]
    states = [state for state, _, _ in keyed_refining]
    assert states[0] == "preview" and set(states[1:-1]) == {"refining"} and states[-1] == "complete", states
    assert all(depth == 0.0 for _, depth, _ in keyed_refining[1:]) and keyed_refining[0][1] > 0.0, keyed_refining
    assert max(off for _, _, off in keyed_refining) == 0.0
    assert np.array_equal(np.load(out / "progressive_keyed_final.npy"), final)
    # A second image of the same view object (another colour): the tiles' texture is reused, cleared first.
    second = first["progressive_second_image"]
    assert second[0][0] == "preview" and second[-1][0] == "complete" and len(second) > 3, second
    assert max(off for _, off in second) == 0.0, second


def test_progressive_viewport_sizes_tiles_from_the_ray_paths_times(rendered):
    """On the ray path the tiles take the rows that the preview's cost map and the measured rate give: each row
    drawn once, top first, into the exact image; a tile over rows the preview shows no volume at takes more."""
    out, first, _ = rendered
    adaptive = first["progressive_adaptive"]
    # At most three "preparing" redraws (the geometry's upload, the fields', the frame's programs and culling
    # mask), fewer where the passes above (auto: either path, by this machine's cost model) did some of it.
    states = adaptive["states"]
    uploads = next(i for i, state in enumerate(states) if state != "preparing")
    assert adaptive["rays"] and uploads <= 3 and states[uploads] == "preview" and states[-1] == "complete"
    # a budget of 0 s: one row per redraw (what nothing's share draws, at least a row), not TILE_PIXELS' 8
    assert adaptive["tile_rows"] == [1] * 40, adaptive
    exact = np.load(out / "progressive_exact.npy")
    assert image_error(np.load(out / "progressive_adaptive.npy"), exact)["max_abs"] <= 1e-5   # PT's exact image
    # The walk's row report: each row's visits add up to the frame's, segments at most the visits, and the
    # volume's segments are on some rows.
    report = adaptive["row_report"]
    rows = np.array(report["rows"])
    assert rows.shape == (40, 2) and rows[:, 0].sum() == report["visited"] > 0, report
    assert (rows[:, 1] <= rows[:, 0]).all() and rows[:, 1].max() > 0, report
    # The ray path's targets are never a power of two wide or high (the tiles above are 1 row: 3 texels).
    assert report["non_power_of_two"] == [3, 3, 3, 5, 9, 1280, 1025], report
    # The preview's counts stand for the full-size rows: 40 rows, each with its rays' weight at least.
    preview = np.array(adaptive["preview_rows"])
    assert preview.shape == (40, 2) and (preview[:, 0] >= 2.0 * adaptive["width"] - 1e-9).all(), preview
    # Six and a half dense rows' time: 6 dense rows, or the 20 empty ones (their rays alone, 1/11 of a dense
    # row's ms each: 1.8 dense rows) and 4 dense rows, in whole TILE_ROW_STEPs: 24.
    assert adaptive["over_dense"] == 6 and adaptive["over_empty"] == 24, adaptive
    # A redraw starts the next tile by that tile's predicted time (six dense rows), not the last one's.
    assert adaptive["dense_seconds"] == pytest.approx(1e-3 * 6 * adaptive["dense_row_ms"]), adaptive
    # The first tile after a preview: TILE_PIXELS' rows (8) at most, where the map alone would take 24.
    assert adaptive["first_tile"] == 8, adaptive
    # The fit gives known costs back (4 ms fixed); one pass alone: nothing fixed, a segment at SEGMENT_WEIGHT visits.
    assert adaptive["fit_rates"] == pytest.approx([4.0, 0.5, 3.0], rel=1e-6), adaptive
    fixed, visit, segment = adaptive["alone_rates"]
    assert fixed == 0.0 and segment == pytest.approx(adaptive["segment_weight"] * visit)
    assert visit * 100.0 + segment * 50.0 == pytest.approx(30.0)


def test_reload_without_source_renders_the_same_pixels(rendered):
    out, _, second = rendered
    assert not second["source_exists"]
    before, after = np.load(out / "before_save.npy"), np.load(out / "after_reload.npy")
    assert before[..., 3].max() > 0.5 and np.array_equal(before, after)


def test_clear_error_without_gpu_context(rendered):
    _, _, second = rendered
    assert "bivar cannot draw" in second["no_gpu_error"] and "GPU context" in second["no_gpu_error"]
