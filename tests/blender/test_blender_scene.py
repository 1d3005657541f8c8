"""The bivar engine inside a scene (bpy module mode, Mesa llvmpipe): surfaces, clip range, render
region, resolution %, World background, proxies in other engines, the composite.

`session_render_scene.py` renders, on every Blender of the matrix (the `blender` fixture), the
LOX sample (moved, rotated) at 48x40 with an opaque cube
between the camera and the volume and one inside it. Surfaces and clip planes are checked
against the exact CPU reference with every ray cut where it meets the nearest cube triangle
(Moller-Trumbore in float64) or the clip planes; pixels whose ray passes within 1e-4 of a
cube's size from a cube edge are left out (the rasterizer and the exact test may disagree
there), and there are few of them.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from bivar.core.camera import camera_from_dict
from bivar.core.render import image_error
from bivar.core.transfer import parse_transfer_function

from cpu_reference import clipped_reference, first_hits, load_world_mesh, lox_folders
from harness import run_session


@pytest.fixture(scope="module")
def scene_renders(built, blender, tmp_path_factory):
    """The session's outputs, once per Blender of the matrix (tests/blender/harness.py)."""
    samples, out, user = lox_folders(tmp_path_factory, f"scene{blender}")
    run_session("session_render_scene.py", built, samples, out, user=user, blender=blender)
    return out, json.loads((out / "session_render_scene.json").read_text())


def _scaled(triangles, factor):
    """Each cube's triangles scaled about the cube's centre."""
    tri = np.asarray(triangles, float)
    centre = tri.reshape(-1, 3).mean(axis=0)
    return centre + factor * (tri - centre)


@pytest.mark.parametrize("projection", ["perspective", "ortho"])
def test_opaque_objects_hide_and_cut_the_volume(scene_renders, projection):
    out, info = scene_renders
    mesh, tf = load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"])
    ortho = projection == "ortho"
    camera = camera_from_dict(info["camera_ortho" if ortho else "camera"])
    origins, directions = camera.rays()
    hit = first_hits(origins, directions, info["cubes"]["front"] + info["cubes"]["inside"])
    sure = np.ones(camera.n_rays, bool)
    for key in ("front", "inside"):
        small = first_hits(origins, directions, _scaled(info["cubes"][key], 1 - 1e-4))
        large = first_hits(origins, directions, _scaled(info["cubes"][key], 1 + 1e-4))
        sure &= np.isinf(small) == np.isinf(large)
    sure = sure.reshape(camera.height, camera.width)
    expected = clipped_reference(mesh, tf, camera, end=hit)
    free = clipped_reference(mesh, tf, camera)
    image = np.load(out / ("surfaces_ortho.npy" if ortho else "surfaces.npy"))
    assert sure.mean() > 0.9
    # The cubes matter: the front one hides a good part, the inside one cuts rays short.
    hidden = np.isfinite(hit).reshape(camera.height, camera.width)
    assert hidden.mean() > 0.1 and (free[..., 3] - image[..., 3])[hidden & sure].max() > 0.2
    error = image_error(image[sure], expected[sure])
    print(f"\nsurfaces, {projection}: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e} "
          f"({(~sure).sum()} edge pixels left out)")
    assert error["rmse"] < 5e-6 and error["max_abs"] < 2e-4, error
    if not ortho:
        assert image_error(np.load(out / "free.npy"), free)["max_abs"] < 1e-4


def test_timed_bands_give_the_same_pixels_and_progress_per_band(scene_renders):
    out, info = scene_renders
    assert info["banded_progress"] == pytest.approx([rows / 40 for rows in range(5, 41)])   # 5 rows, then 1 by 1
    assert info["rate_progress"] == pytest.approx([1.0])   # 30 rows from the rate; the 10 left join the band
    assert image_error(np.load(out / "banded.npy"), np.load(out / "surfaces.npy"))["max_abs"] < 1e-6


def test_depth_pass_is_the_alpha_weighted_depth(scene_renders):
    """The Depth pass through F12 and the compositor: the alpha-weighted mean view depth of the
    volume's segments' middles (rays ending at the cubes) with the cube a ray ends on as a last,
    opaque segment: A z_volume + (1 - A) z_cube (A the volume's alpha); the cube's depth where no
    volume is in front of it; Blender's 1e10 where neither is seen."""
    out, info = scene_renders
    mesh, tf = load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"])
    camera = camera_from_dict(info["camera"])
    origins, directions = camera.rays()
    hit = first_hits(origins, directions, info["cubes"]["front"] + info["cubes"]["inside"])
    along = directions @ np.asarray(info["forward"])
    image, volume_depth = clipped_reference(mesh, tf, camera, end=hit, depth_along=along)
    alpha = image[..., 3].astype(np.float64)
    surface = (hit * along).reshape(alpha.shape)
    on_surface = np.isfinite(surface)
    expected = np.where(on_surface, alpha * np.nan_to_num(volume_depth) + (1.0 - alpha) * np.where(on_surface, surface, 0.0),
                        volume_depth)
    depth = np.load(out / "depth_pass.npy")
    seen = np.isfinite(expected)
    assert on_surface.mean() > 0.1 and (on_surface & (alpha < 1e-3)).any()   # bare cube pixels too
    assert seen.mean() > 0.2 and np.all(depth[~seen] > 1e9)
    # Pixels on the alpha threshold may fall either side; the rest agree to float32.
    sure = np.ones(camera.n_rays, bool)   # rays not within 1e-4 of a cube's size of its edges
    for key in ("front", "inside"):
        small = first_hits(origins, directions, _scaled(info["cubes"][key], 1 - 1e-4))
        large = first_hits(origins, directions, _scaled(info["cubes"][key], 1 + 1e-4))
        sure &= np.isinf(small) == np.isinf(large)
    sure = sure.reshape(alpha.shape)
    close = np.abs(depth - np.where(seen, expected, 1e10)) <= 1e-4 * np.where(seen, expected, 1e10)
    close = close[sure]
    assert close.mean() > 0.99, np.abs(depth[seen] - expected[seen]).max()
    spread = np.ptp(expected[seen])
    assert spread > 0.5   # a real depth image, not a constant


def test_camera_clip_start_and_end_bound_the_rays(scene_renders):
    out, info = scene_renders
    mesh, tf = load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"])
    camera = camera_from_dict(info["camera"])
    _, directions = camera.rays()
    along = directions @ np.asarray(info["forward"])     # view depth per unit distance
    start, end = (np.full(camera.n_rays, depth) / along for depth in info["clip"])
    expected = clipped_reference(mesh, tf, camera, start=start, end=end)
    image = np.load(out / "clipped.npy")
    assert 0.02 < image[..., 3].mean() < np.load(out / "free.npy")[..., 3].mean() - 0.02
    error = image_error(image, expected)
    print(f"\nclip range: rmse {error['rmse']:.2e}, max {error['max_abs']:.2e}")
    assert error["rmse"] < 5e-6 and error["max_abs"] < 2e-4, error


def test_render_region_with_and_without_crop_and_percentage(scene_renders):
    out, info = scene_renders
    full = np.load(out / "surfaces.npy")
    x0, y0, w, h = info["region"]
    assert (x0, y0, w, h) == (9, 12, 24, 26)   # Blender's float32 border x size, truncated
    inside = full[40 - y0 - h:40 - y0, x0:x0 + w]
    assert inside[..., 3].max() > 0.3
    # Other tiles, other cell subsets per draw: the same pixels within float32 rounding (2e-7 measured).
    crop, border = np.load(out / "crop.npy"), np.load(out / "border.npy")
    assert crop.shape == (h, w, 4) and image_error(crop, inside)["max_abs"] < 1e-6
    assert border.shape == full.shape
    assert image_error(border[40 - y0 - h:40 - y0, x0:x0 + w], inside)["max_abs"] < 1e-6
    outside = np.ones(border.shape[:2], bool)
    outside[40 - y0 - h:40 - y0, x0:x0 + w] = False
    assert not border[outside].any()
    assert image_error(np.load(out / "percent.npy"), full)["max_abs"] < 1e-6   # 96x80 at 50%: the 48x40 image


def test_world_background_shader_colour(scene_renders):
    out, info = scene_renders
    image, opaque = np.load(out / "surfaces.npy"), np.load(out / "world.npy")
    expected = image.copy()
    expected[..., :3] += (1.0 - image[..., 3:]) * np.array(info["world_background"], np.float32)
    expected[..., 3] = 1.0
    assert image_error(opaque, expected)["max_abs"] < 1e-6


def test_proxy_renders_as_nothing_in_other_engines(scene_renders):
    out, info = scene_renders
    assert "bivar: not in renders" in info["proxy_modifiers"]
    assert np.array_equal(np.load(out / "workbench.npy"), np.load(out / "workbench_no_volume.npy"))


def test_composite_is_the_volume_over_the_scene_render(scene_renders):
    """One render of the Workbench scene after the set-up: the bivar image (rays ending at the
    cubes) over the scene's own render, exactly."""
    out, info = scene_renders
    assert info["composite_op"] == ["FINISHED"] and "Scene (bivar volumes)" in info["scenes"]
    volume, surfaces, composite = (np.load(out / f"{k}.npy") for k in ("surfaces", "workbench", "composite"))
    expected = volume + (1.0 - volume[..., 3:]) * surfaces
    assert image_error(composite, surfaces)["max_abs"] > 0.2          # the volume is there
    assert image_error(composite, expected)["max_abs"] < 1e-5
    assert info["companion_follows"] == ["cam2", "Scene"]   # the scene's camera; the scene as background set
    x0, y0, w, h = info["region"]
    crop = np.load(out / "composite_crop.npy")
    assert crop.shape == (h, w, 4) and image_error(crop, composite[40 - y0 - h:40 - y0, x0:x0 + w])["max_abs"] < 1e-5
