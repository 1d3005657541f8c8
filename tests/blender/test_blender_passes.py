"""The Volume Depth pass and Composite Volumes per view layer (issue 16), on every Blender of the matrix.

`session_passes.py` renders the LOX sample at 48x40 with a cube half in front of it, in five view
layers: all, the volume's collection excluded, held out, indirect only, and the cube's collection
excluded. Volume Depth is checked against the exact CPU reference `threshold_depth` (rays ended at
the cube, Moller-Trumbore in float64); the composites against the bivar engine's and Workbench's
own renders of each layer.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from bivar.core.camera import camera_from_dict
from bivar.core.render import image_error, render_cpu, threshold_depth
from bivar.core.transfer import parse_transfer_function

from cpu_reference import clipped_reference, first_hits, load_world_mesh, lox_folders
from harness import run_session

LAYERS = ("ViewLayer", "Excluded", "Held", "Indirect", "NoProps")


@pytest.fixture(scope="module")
def passes(built, blender, tmp_path_factory):
    samples, out, user = lox_folders(tmp_path_factory, f"passes{blender}")
    run_session("session_passes.py", built, samples, out, user=user, blender=blender)
    return out, json.loads((out / "session_passes.json").read_text())


def load(out, name):
    return np.load(out / f"{name}.npy")


@pytest.mark.parametrize("threshold", [0.3, 0.6])
@pytest.mark.parametrize("cube", [False, True], ids=["free", "cube"])
def test_volume_depth_is_the_first_depth_where_the_opacity_passes_the_threshold(passes, threshold, cube):
    """Exact against the CPU reference's accumulation along each ray. The GPU search brackets the
    crossing to 1/1.3 million of the volume's depth range (about 1e-5 here) and interpolates inside;
    measured within 7e-7 relative, checked at 1e-5. Rays whose whole opacity is within 1e-5 of the
    threshold may fall either side; Blender's 1e10 where it is never reached."""
    out, info = passes
    mesh, tf = load_world_mesh(out / "world_mesh.npz"), parse_transfer_function(info["tf"])
    camera = camera_from_dict(info["camera"])
    origins, directions = camera.rays()
    end = first_hits(origins, directions, info["cube"]) if cube else None
    expected = threshold_depth(mesh, tf, camera, threshold, end=end)
    total = (clipped_reference(mesh, tf, camera, end=end) if cube else render_cpu(mesh, tf, camera))[..., 3]
    depth = load(out, f"volume_depth_{threshold}" + ("_cube" if cube else ""))
    crossed = np.isfinite(expected)
    sure = np.abs(total - threshold) > 1e-5
    if cube:   # rays near the cube's edges: the rasterizer and the exact test may disagree
        small = first_hits(origins, directions, _scaled(info["cube"], 1 - 1e-4))
        large = first_hits(origins, directions, _scaled(info["cube"], 1 + 1e-4))
        sure &= (np.isinf(small) == np.isinf(large)).reshape(sure.shape)
    assert crossed.mean() > 0.04 and (~crossed).mean() > 0.3
    assert np.array_equal((depth < 1e9)[sure], crossed[sure])
    assert np.all(depth[~crossed & sure] == np.float32(1e10))
    both = crossed & sure
    error = np.abs(depth[both] - expected[both]) / expected[both]
    print(f"\nvolume depth {threshold}{' cube' if cube else ''}: max rel {error.max():.1e}")
    assert error.max() < 1e-5
    assert np.ptp(expected[crossed]) > 0.3   # a real depth image


def _scaled(triangles, factor):
    tri = np.asarray(triangles, float)
    centre = tri.reshape(-1, 3).mean(axis=0)
    return centre + factor * (tri - centre)


def test_volume_depth_threshold_moves_the_depth_back(passes):
    out, _ = passes
    low, high = load(out, "volume_depth_0.3"), load(out, "volume_depth_0.6")
    both = (low < 1e9) & (high < 1e9)
    assert both.sum() > 20 and np.all(high[both] >= low[both]) and np.all((high < 1e9) <= (low < 1e9))


def test_volume_depth_pass_is_switched_by_its_operator_and_leaves_the_image(passes):
    out, info = passes
    assert info["volume_depth_op"] == ["FINISHED"]
    assert "VolumeDepth" in info["passes"] and "VolumeDepth" not in info["passes_off"]
    assert np.array_equal(load(out, "with_volume_depth"), load(out, "without_volume_depth"))


@pytest.mark.parametrize("layer", LAYERS)
def test_composite_follows_each_view_layers_flags(passes, layer):
    """Over Workbench, each layer's composite is the bivar engine's render of that layer over
    Workbench's (exclusion and indirect only: no volume; the cube's collection excluded: the rays
    pass where it was). Holdout: the volume cuts the surfaces behind it by its coverage, colour and
    alpha, as a Cycles holdout does (1 - alpha times the surfaces)."""
    out, info = passes
    volume, surfaces, composite = (load(out, f"{k}_{layer}") for k in ("bivar", "surfaces", "composite"))
    full = load(out, "bivar_ViewLayer")
    if layer == "Held":
        assert not volume.any()    # the bivar engine's own holdout render: nothing over transparent film
        expected = (1.0 - full[..., 3:]) * surfaces
    else:
        expected = volume + (1.0 - volume[..., 3:]) * surfaces
    if layer in ("Excluded", "Indirect"):
        assert not volume.any()
    else:
        assert image_error(composite, surfaces)["max_abs"] > 0.2   # the volume changes the picture
    assert image_error(composite, expected)["max_abs"] < 1e-5
    assert info["composite_ops"] == [["FINISHED"]] * len(LAYERS)


def test_excluded_surfaces_do_not_end_the_rays(passes):
    out, _ = passes
    with_cube, without = load(out, "bivar_ViewLayer"), load(out, "bivar_NoProps")
    assert (without[..., 3] - with_cube[..., 3]).max() > 0.2 and np.all(without[..., 3] >= with_cube[..., 3] - 1e-6)


def test_companion_has_the_scenes_layers(passes):
    _, info = passes
    assert info["companion_layers"] == sorted(LAYERS)
    assert info["in_sync"] and not info["in_sync_after_pass_change"]
    assert info["remove_op"] == ["FINISHED"]


def test_composite_depth_is_surfaces_and_volume_together(passes):
    """The layer's Depth users get the companion's Depth: the bivar engine's (the volume's weighted
    depth with the surface as a last segment), which is Workbench's own depth where no volume is
    seen (two rasterizers of the same triangles in float32: within 5e-5 relative, 6e-6 measured)
    and 1e10 where nothing is."""
    out, info = passes
    assert info["depth_composite_op"] == ["FINISHED"]
    assert info["depth_linked_from"][0].startswith("bivar volumes")
    surfaces, bivar, composite = (load(out, f"depth_{k}") for k in ("surfaces", "bivar", "composite"))
    assert np.array_equal(composite, bivar)
    alpha = load(out, "bivar_ViewLayer")[..., 3]
    bare = alpha < 1.0 / 255.0
    on_surface = bare & (surfaces < 1e9)
    assert on_surface.sum() > 10 and (~bare).mean() > 0.1
    assert np.all(np.abs(composite[on_surface] - surfaces[on_surface]) <= 5e-5 * surfaces[on_surface])
    assert np.array_equal(composite[bare & (surfaces > 1e9)] > 1e9, np.ones((bare & (surfaces > 1e9)).sum(), bool))
    covered = ~bare & (surfaces < 1e9)
    assert covered.any() and np.abs(composite[covered] - surfaces[covered]).max() > 0.05   # the volume counts
