"""Cameras: the rays of spec section 3 and the validation of bivar-camera/1."""
import json
import math

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.io.documents import load_camera, save_camera
from bivar.core.errors import CameraError


def base(**changes):
    data = {"format": "bivar-camera/1", "position": [3.0, 2.0, 4.0], "target": [0.0, 0.0, 0.0],
            "up": [0.0, 0.0, 1.0], "fov_y": 35.0, "width": 8, "height": 6}
    data.update(changes)
    return {k: v for k, v in data.items() if v is not ...}


# ----------------------------------------------------------------- rays
def test_perspective_ray_of_a_hand_computed_pixel():
    # Eye on +z looking down -z with +y up: forward (0,0,-1), right (1,0,0),
    # up' (0,1,0). fov 90 gives t = 1; 4 x 2 pixels give aspect 2.
    cam = load_camera(base(position=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0],
                           fov_y=90.0, width=4, height=2))
    origins, directions = cam.rays()
    assert origins.shape == directions.shape == (8, 3)
    # Pixel (i=3, j=0), top right: x = 2*3.5/4 - 1 = 0.75, y = 1 - 2*0.5/2 = 0.5,
    # d = normalize((0,0,-1) + 0.75*1*2*(1,0,0) + 0.5*1*(0,1,0)).
    expected = np.array([1.5, 0.5, -1.0]) / math.sqrt(3.5)
    np.testing.assert_allclose(directions[0 * 4 + 3], expected, rtol=0, atol=1e-15)
    # Pixel (i=0, j=1), bottom left: x = -0.75, y = -0.5.
    np.testing.assert_allclose(directions[1 * 4 + 0], np.array([-1.5, -0.5, -1.0]) / math.sqrt(3.5),
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(origins, np.tile([0.0, 0.0, 5.0], (8, 1)))


def test_perspective_rays_of_a_general_camera_match_the_formulas():
    cam = load_camera(base(width=5, height=3, fov_y=50.0))
    origins, directions = cam.rays()
    # The frame written out by hand for position (3,2,4), target 0, up z.
    f = -np.array([3.0, 2.0, 4.0]) / math.sqrt(29.0)
    r = np.array([f[1], -f[0], 0.0]) / math.hypot(f[0], f[1])     # f x (0,0,1)
    u = np.cross(r, f)
    t = math.tan(math.radians(25.0))
    for (i, j) in [(0, 0), (4, 0), (2, 1), (1, 2)]:
        x = 2 * (i + 0.5) / 5 - 1
        y = 1 - 2 * (j + 0.5) / 3
        d = f + x * t * (5 / 3) * r + y * t * u
        np.testing.assert_allclose(directions[j * 5 + i], d / np.linalg.norm(d), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=0, atol=1e-15)
    # The centre pixel of an odd-sized image looks straight at the target.
    np.testing.assert_allclose(directions[1 * 5 + 2], f, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(origins, np.tile([3.0, 2.0, 4.0], (15, 1)))


def test_orthographic_ray_of_a_hand_computed_pixel():
    cam = load_camera(base(position=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0],
                           fov_y=..., ortho_height=2.0, width=4, height=2))
    origins, directions = cam.rays()
    # Pixel (3, 0): x = 0.75, y = 0.5; o = p + x (H aspect / 2) right + y (H / 2) up'.
    np.testing.assert_allclose(origins[3], [0.75 * 2.0, 0.5 * 1.0, 5.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(origins[4], [-1.5, -0.5, 5.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(directions, np.tile([0.0, 0.0, -1.0], (8, 1)))


def test_both_fov_and_ortho_height_means_orthographic():
    cam = load_camera(base(fov_y=40.0, ortho_height=3.0))
    assert cam.is_ortho
    _, directions = cam.rays()
    np.testing.assert_allclose(directions, np.tile(-np.array([3.0, 2.0, 4.0]) / math.sqrt(29), (48, 1)),
                               rtol=0, atol=1e-15)


def test_row_zero_is_the_top_of_the_image():
    cam = load_camera(base(position=[0, -5, 0], target=[0, 0, 0], up=[0, 0, 1], width=3, height=4))
    _, d = cam.rays()
    rows = d[:, 2].reshape(4, 3)                   # world z is image up
    assert np.all(np.diff(rows[:, 1]) < 0)
    cols = d[:, 0].reshape(4, 3)                   # world x is image right
    assert np.all(np.diff(cols[0]) > 0)


def test_basis_is_orthonormal_and_right_handed():
    forward, right, up_ = load_camera(base(up=[0.3, -0.2, 1.0])).basis()
    m = np.stack([forward, right, up_])
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.cross(right, up_), -forward, atol=1e-15)


def test_save_and_load_round_trip(tmp_path):
    for data in (base(), base(fov_y=..., ortho_height=2.5), base(ortho_height=1.0)):
        cam = load_camera(data)
        path = tmp_path / "cam.json"
        save_camera(cam, path)
        assert json.loads(path.read_text())["format"] == "bivar-camera/1"
        again = load_camera(path)
        assert again.to_dict() == cam.to_dict() == {k: (float(v) if k in ("fov_y", "ortho_height") else v)
                                                     for k, v in data.items()}
        np.testing.assert_array_equal(again.rays()[1], cam.rays()[1])
        assert again == cam and again != load_camera(base(width=9))


def test_integral_float_size_is_accepted():
    cam = load_camera(base(width=8.0))
    assert cam.width == 8 and isinstance(cam.width, int)


# ----------------------------------------------------------------- validation
@pytest.mark.parametrize("changes, field", [
    ({"format": "bivar-camera/2"}, "format"),
    ({"format": ...}, "format"),
    ({"position": ...}, "position"),
    ({"target": ...}, "target"),
    ({"up": ...}, "up"),
    ({"width": ...}, "width"),
    ({"height": ...}, "height"),
    ({"fov_y": ...}, "fov_y"),
    ({"position": [0, float("nan"), 1]}, "position"),
    ({"target": [0, 0, float("inf")]}, "target"),
    ({"up": [float("nan"), 0, 1]}, "up"),
    ({"position": [1, 2]}, "position"),
    ({"position": "1 2 3"}, "position"),
    ({"target": [0, "a", 0]}, "target"),
    ({"target": [3.0, 2.0, 4.0]}, "target"),                 # equals position
    ({"up": [3.0, 2.0, 4.0]}, "up"),                         # along the view direction
    ({"up": [-6.0, -4.0, -8.0]}, "up"),                      # against it
    ({"up": [0, 0, 0]}, "up"),
    ({"fov_y": 0.0}, "fov_y"),
    ({"fov_y": 180.0}, "fov_y"),
    ({"fov_y": -10.0}, "fov_y"),
    ({"fov_y": float("nan")}, "fov_y"),
    ({"fov_y": "35"}, "fov_y"),
    ({"fov_y": ..., "ortho_height": 0.0}, "ortho_height"),
    ({"fov_y": ..., "ortho_height": -1.0}, "ortho_height"),
    ({"fov_y": ..., "ortho_height": float("inf")}, "ortho_height"),
    ({"width": 0}, "width"),
    ({"width": -4}, "width"),
    ({"width": 8.5}, "width"),
    ({"width": "8"}, "width"),
    ({"width": True}, "width"),
    ({"height": 0}, "height"),
    ({"height": None}, "height"),
    ({"fov": 35.0}, "fov"),                                  # unknown (misspelt) field
])
def test_invalid_camera_names_the_field(changes, field):
    with pytest.raises(CameraError, match=f"'{field}'"):
        load_camera(base(**changes))


def test_missing_projection_names_both_fields():
    with pytest.raises(CameraError) as err:
        load_camera(base(fov_y=...))
    assert "fov_y" in str(err.value) and "ortho_height" in str(err.value)


def test_camera_constructor_validates_too():
    with pytest.raises(CameraError, match="'fov_y'"):
        Camera(position=[0, 0, 1], target=[0, 0, 0], up=[0, 1, 0], fov_y=200.0, width=4, height=4)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(CameraError, match="nothere.json"):
        load_camera(tmp_path / "nothere.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CameraError, match="bad.json"):
        load_camera(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(base(width=0)))
    with pytest.raises(CameraError, match=r"wrong\.json.*'width'"):
        load_camera(wrong)
    with pytest.raises(CameraError, match="JSON object"):
        wrong.write_text("[1, 2]")
        load_camera(wrong)


# ----------------------------------------------------------------- inputs the issue found (10)
@pytest.mark.parametrize("changes, message", [
    ({"position": [1e308, 0, 0]}, r"'position' has a coordinate of 1e\+308: beyond 1e\+150"),
    ({"position": [-1e308, -1e308, 1e308]}, r"'position' has a coordinate"),
    ({"target": [0, 0, 1e200]}, r"'target' has a coordinate"),
    ({"position": [1e20, 0, 0], "target": [1e20 + 1, 0, 0]}, r"'target' equals 'position' \(or lies within"),
    ({"position": [0, "1", 0]}, r"'position' \(item 1\): must be a number, got '1'"),
    ({"fov_y": True}, r"'fov_y': must be a number, got True"),
    ({"width": 10 ** 12}, r"'width' is 1000000000000 pixels, over the limit of 1,048,576"),
    ({"height": 1e300}, r"'height' is 1e\+300 pixels, over the limit"),
    ({"width": 10 ** 400}, r"'width': must be a finite number, got an integer of 401 digits"),
    ({"fov_y": ..., "ortho_height": 1e200}, r"'ortho_height' is 1e\+200, over 1e\+150"),
])
def test_sizes_that_overflow_the_basis_or_memory_are_refused(changes, message):
    with pytest.raises(CameraError, match=message):
        load_camera(base(**changes))


@pytest.mark.parametrize("raw, message", [
    (b'{"format": "bivar-camera/1", "up": ' + b"[" * 1000 + b"]" * 1000 + b"}", r"JSON nested 1001 deep"),
    (b'{"format": "bivar-c\xe4mera/1"}', r"not UTF-8 text \(byte 0xe4"),
    (b'{"format": "bivar-camera/1", "width": ' + b"7" * 400 + b"}", r"an integer of 400 digits"),
    (b'{"format": "bivar-camera/1", "width": 8, "width": 9}', r"field 'width' appears twice"),
])
def test_camera_files_that_try_to_trick_the_parser(tmp_path, raw, message):
    path = tmp_path / "cam.json"
    path.write_bytes(raw)
    with pytest.raises(CameraError, match=r"cam\.json: " + message):
        load_camera(path)
