"""The GL pass (projected tetrahedra and the ray caster: addon/shaders/camera_ray.glsl) with a
lens-shifted camera against the exact CPU reference of the same camera (`Camera.shift`), and a
fractional shift in a region (a render tile) of the image."""
from __future__ import annotations

import pytest

from bivar.core.camera import Camera
from bivar.core.render import image_error, render_cpu
from bivar.plan import View
from support import WIDGETS, grid_mesh, make_tf

COMMON = dict(position=[2.5, -1.7, 1.9], target=[0.5, 0.5, 0.5], up=[0, 0, 1], width=48, height=40)
CAMERAS = {"perspective": Camera(fov_y=40.0, shift=(0.137, -0.081), **COMMON),
           "ortho": Camera(ortho_height=1.6, shift=(-0.21, 0.113), **COMMON)}


@pytest.fixture(scope="module")
def scene(gl):
    mesh = grid_mesh()
    return mesh, gl.GLRenderer(mesh), make_tf([WIDGETS["box"], WIDGETS["gaussian"]])


@pytest.mark.parametrize("method", ["pt", "rays"])
@pytest.mark.parametrize("kind", sorted(CAMERAS))
def test_shifted_camera_matches_cpu_reference(scene, kind, method):
    mesh, renderer, tf = scene
    camera = CAMERAS[kind]
    reference = render_cpu(mesh, tf, camera)
    assert reference[..., 3].max() > 0.5
    image = renderer.render(tf, camera, method=method)
    error = image_error(image, reference)
    # The unshifted cases of test_gl_render measure <= 4e-6 max for these widgets.
    assert error["rmse"] < 1.5e-6 and error["max_abs"] < 1.5e-5, error
    # A region of the shifted image (a render band): the same pixels.
    tile = renderer.render(tf, View.from_camera(camera).tile(5, 7, 30, 20), method=method)
    assert image_error(tile, image[40 - 27:40 - 7, 5:35])["max_abs"] < 1e-6
