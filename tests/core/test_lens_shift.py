"""A lens shift (bivar's extension of the spec camera, `Camera.shift`): the image frame moved across
the image plane. A shift by a whole number of pixels is a crop of a wider centred camera with the
same rays per pixel, which the spec defines, so every check here has an exact reference."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core.camera import Camera, camera_from_dict
from bivar.core.errors import CameraError
from bivar.core.render import image_error, render_cpu
from bivar.plan import View
from support import WIDGETS, grid_mesh, make_tf

W, H, KX, KY = 20, 16, 3, -2   # the frame moves 3 pixels right and 2 down


def _pair(ortho: bool):
    """(shifted camera, wider centred camera, (rows, cols) of the shifted image inside the wider one)."""
    common = dict(position=[2.5, -1.7, 1.9], target=[0.5, 0.5, 0.5], up=[0, 0, 1])
    wide_w, wide_h = W + 2 * abs(KX), H + 2 * abs(KY)
    if ortho:
        shifted = Camera(ortho_height=1.6, width=W, height=H, shift=(KX / W, KY / H), **common)
        wide = Camera(ortho_height=1.6 * wide_h / H, width=wide_w, height=wide_h, **common)
    else:
        tan = np.tan(np.radians(20.0))
        shifted = Camera(fov_y=40.0, width=W, height=H, shift=(KX / W, KY / H), **common)
        wide = Camera(fov_y=float(np.degrees(2 * np.arctan(tan * wide_h / H))), width=wide_w, height=wide_h, **common)
    # Pixel i of the shifted frame is pixel i + KX + |KX| of the wide one; rows count from the top.
    cols = slice(KX + abs(KX), KX + abs(KX) + W)
    rows = slice(abs(KY) - KY, abs(KY) - KY + H)
    return shifted, wide, (rows, cols)


@pytest.mark.parametrize("ortho", [False, True])
def test_shifted_rays_are_a_crop_of_a_wider_centred_camera(ortho):
    shifted, wide, (rows, cols) = _pair(ortho)
    origins, directions = shifted.rays()
    wide_o, wide_d = (a.reshape(wide.height, wide.width, 3)[rows, cols].reshape(-1, 3) for a in wide.rays())
    assert np.allclose(origins, wide_o, atol=1e-12) and np.allclose(directions, wide_d, atol=1e-12)
    plain_o, plain_d = _unshifted(shifted).rays()
    assert not (np.allclose(origins, plain_o) and np.allclose(directions, plain_d))   # the shift matters


def _unshifted(camera):
    data = camera.to_dict()
    data.pop("shift")
    return camera_from_dict(data)


@pytest.mark.parametrize("ortho", [False, True])
def test_cpu_reference_of_a_shifted_camera_is_the_crop(ortho):
    """The exact renderer's pixel picking (`core.raycast`) projects cells onto the shifted grid."""
    shifted, wide, (rows, cols) = _pair(ortho)
    mesh, tf = grid_mesh(), make_tf([WIDGETS["box"], WIDGETS["gaussian"]])
    image, full = render_cpu(mesh, tf, shifted), render_cpu(mesh, tf, wide)
    assert image[..., 3].max() > 0.5
    assert image_error(image, full[rows, cols])["max_abs"] < 1e-12


def test_shift_round_trips_and_is_validated():
    shifted, _, _ = _pair(False)
    assert camera_from_dict(shifted.to_dict()) == shifted and shifted.to_dict()["shift"] == [KX / W, KY / H]
    assert "shift" not in _unshifted(shifted).to_dict()
    for bad, message in (([1.0], "list of 2 numbers"), ([0.1, float("nan")], "shift"), ([2e3, 0.0], "at most")):
        with pytest.raises(CameraError, match=message):
            camera_from_dict({**shifted.to_dict(), "shift": bad})


@pytest.mark.parametrize("ortho", [False, True])
def test_view_from_an_off_centre_projection(ortho):
    """An OpenGL projection with a lens shift (Blender's P02, P12; P03, P13 orthographic) gives the
    View whose camera is the shifted one."""
    shifted, _, _ = _pair(ortho)
    forward, right, up = shifted.basis()
    V = np.eye(4)
    V[:3, :3] = np.stack([right, up, -forward])
    V[:3, 3] = -V[:3, :3] @ shifted.position
    P = np.zeros((4, 4))
    cx, cy = shifted.ndc_shift
    if ortho:
        P[0, 0], P[1, 1] = 2.0 / (1.6 * W / H), 2.0 / 1.6
        P[2, 2], P[2, 3], P[3, 3] = -0.02, -1.0, 1.0
        P[0, 3], P[1, 3] = -cx, -cy
    else:
        t = np.tan(np.radians(20.0))
        P[0, 0], P[1, 1] = 1.0 / (t * W / H), 1.0 / t
        P[2, 2], P[2, 3], P[3, 2] = -1.002, -0.2002, -1.0
        P[0, 2], P[1, 2] = cx, cy
    camera = View.from_matrices(V, P, W, H).to_camera()
    assert np.allclose(camera.shift, shifted.shift, atol=1e-12)
    for a, b in zip(camera.rays(), shifted.rays()):
        assert np.allclose(a, b, atol=1e-9)
