"""The automatic camera (`bivar.core.camera.fit_camera`) and the starter transfer function (`bivar.core.starter`)."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core.errors import BivarError
from bivar.core.camera import fit_camera
from bivar.core.mesh import build_mesh
from bivar.core.render import render_cpu
from bivar.core.starter import starter_transfer_function
from bivar.core.tetrahedralize import freudenthal_structured
from bivar.core.transfer import parse_transfer_function
from support import grid_mesh


def _ndc(camera, points):
    """Where the spec's camera puts `points` in NDC (the inverse of its pixel rays)."""
    forward, right, up = camera.basis()
    rel = np.asarray(points, float) - camera.position
    x, y, z = rel @ right, rel @ up, rel @ forward
    if camera.is_ortho:
        return x / (camera.ortho_height * camera.aspect / 2), y / (camera.ortho_height / 2), z
    t = camera.tan_half_fov()
    return x / (z * t * camera.aspect), y / (z * t), z


def _box_mesh(offset, scale, rng):
    pts = rng.normal(size=(400, 3)) * np.array([3.0, 1.0, 0.5]) * scale + offset
    return pts


@pytest.mark.parametrize("ortho", [False, True])
@pytest.mark.parametrize("offset,scale", [(0.0, 1.0), (1e5, 1.0), (-3e3, 1e-3), (0.0, 1e4), (1e5, 1e-2)])
@pytest.mark.parametrize("direction", [(1.0, -1.6, 0.9), (0.0, 0.0, 1.0), (-1.0, 0.2, -0.3)])
def test_fitted_camera_shows_every_point_and_fills_the_frame(ortho, offset, scale, direction):
    rng = np.random.default_rng(7)
    pts = _box_mesh(offset, scale, rng)
    fill = 0.9
    cam = fit_camera(pts, 320, 200, direction=direction, ortho=ortho, fill=fill)
    x, y, z = _ndc(cam, pts)
    assert np.all(z > 0) or ortho
    # Never cut off: every point inside the fill; most of the image: one side reaches it.
    # float64 geometry around an offset of 1e5 leaves ~1e-11 relative: 1e-9 is safe.
    assert max(np.abs(x).max(), np.abs(y).max()) == pytest.approx(fill, rel=1e-9)
    assert np.abs(x).max() <= fill * (1 + 1e-9) and np.abs(y).max() <= fill * (1 + 1e-9)
    # centred: the extremes balance on the side that touches
    side = x if np.abs(x).max() >= np.abs(y).max() else y
    assert side.max() == pytest.approx(-side.min(), rel=1e-6) or not ortho
    if ortho:
        assert np.all(z > 0)   # the eye is outside, in front of nothing


def test_fitted_camera_refuses_what_it_cannot_frame():
    with pytest.raises(BivarError, match="no finite point"):
        fit_camera(np.full((3, 3), np.nan))
    with pytest.raises(BivarError, match="direction"):
        fit_camera(np.eye(3), direction=(0, 0, 0))
    with pytest.raises(BivarError, match="fill"):
        fit_camera(np.eye(3), fill=0)


def _two_materials(n=10, scale=1.0, offset=0.0):
    """A cube with a smooth step at x = 0.5 (about a cell wide): two homogeneous regions (s = -1, +1),
    one boundary."""
    mesh = grid_mesh(n, field=lambda p: np.tanh((p[:, 0] - 0.5) / 0.08))
    return build_mesh(mesh.points * scale + offset, mesh.tets, mesh.scalar, scalar_name="step")


def test_starter_puts_a_widget_on_the_boundary_and_leaves_the_regions_clear():
    mesh = _two_materials()
    doc = starter_transfer_function(mesh)
    tf = parse_transfer_function(doc)
    assert 1 <= len(tf.widgets) <= 3
    centre = min(tf.widgets, key=lambda w: abs(w.center[0]))
    # the boundary sits at s = 0, where |grad s| is largest (1 / 0.08 in the middle)
    assert abs(centre.center[0]) < 0.25 and centre.center[1] > 3.0
    peak = sum(w.opacity for w in tf.widgets)
    homogeneous = sum(float(w.opacity * np.exp(-0.5 * ((s - w.center[0]) / w.sigma[0]) ** 2
                                               - 0.5 * (w.center[1] / w.sigma[1]) ** 2))
                      for w in tf.widgets for s in (-1.0, 1.0))
    assert homogeneous < 0.05 * peak
    assert doc["transfer1d"]["s"] == sorted(set(doc["transfer1d"]["s"]))


def test_starter_image_does_not_depend_on_the_mesh_units_or_position():
    """The same mesh in millimetres and far from the origin: the same widgets in s, the same picture."""
    small = _two_materials()
    big = _two_materials(scale=1e3, offset=1e5)
    tf_small, tf_big = starter_transfer_function(small), starter_transfer_function(big)
    assert tf_big["unit_distance"] == pytest.approx(1e3 * tf_small["unit_distance"], rel=1e-9)
    # Structured grids repeat values exactly; float rounding of the scaled mesh's gradients
    # moves some of them across a histogram bin edge, which moves a widget by a fraction of
    # a bin (the g histogram's bins are 1/64 of its range): hence 1e-2 here, not rounding.
    assert len(tf_big["widgets"]) == len(tf_small["widgets"])
    for a, b in zip(tf_small["widgets"], tf_big["widgets"]):
        assert b["center"][0] == pytest.approx(a["center"][0], rel=1e-2, abs=1e-2)
        assert b["center"][1] == pytest.approx(1e-3 * a["center"][1], rel=1e-2)
    images = [render_cpu(m, parse_transfer_function(tf), fit_camera(m.points, 24, 18))
              for m, tf in ((small, tf_small), (big, tf_big))]
    assert images[0][..., 3].max() > 0.3   # something to see
    # the same picture up to those fractions of a bin
    np.testing.assert_allclose(images[1], images[0], atol=2e-2)
    assert np.abs(images[1] - images[0]).mean() < 2e-3


def test_starter_on_a_constant_field_is_still_valid():
    axis = np.linspace(0.0, 1.0, 4)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    pts = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    mesh = build_mesh(pts, freudenthal_structured((4, 4, 4), pts), np.full(len(pts), 7.0), scalar_name="c")
    parse_transfer_function(starter_transfer_function(mesh))
