"""The GL pass's ``analytic`` mode against the exact CPU reference where
float32 ray geometry is ill-conditioned.

The fragment stage used to build each pixel's ray from the eye: a float32
unit direction from the float32 camera basis (off the spec's float64 ray by
about 3e-8 rad) and planes made relative to the eye (rounded at eps times
the eye's distance). At a cell the ray then errs by eps times that distance,
which two kinds of pixel magnify:

- a ray that grazes a boundary face (a silhouette): its entry moves along the
  ray by that error over the slope, and the segment's length with it. On the
  LOx sample (512^2) a segment entering a face at slope 0.0057 from 9.8 away
  came 4.5e-5 too long: 2.1e-4 max abs. The ball below shows the error grow
  with the eye's distance: 4.9e-5, 1.8e-4, 5e-4 max abs at 10, 40, 160.
- a thin cell in which the shading normal nearly cancels at the segment's
  middle (Blunt Fin's no-slip wall layer: 1.4e-3 thick, per-vertex gradient
  z from -54 to +8.7, |n| 0.04 at the middle): the middle, quantized at
  ulp(20) = 1.9e-6 along the ray, moves |n.v| from 0.87 to 0.28; 2.3e-4 max abs
  at 512^2. The wall below is that cell, made to cancel exactly at the middle.

The visibility order is not involved (the GL draw order composites the exact
segments of those pixels to within 1e-8 of the reference), nor the
integration (with only the ray changed as below, the same frames are within
1.2e-5 on LOx, and Blunt Fin's remaining 8e-5 is the coverage case below).

The fix writes each pixel ray from its point on the plane through the mesh
centre normal to the view axis, computed by the planner in float64
(``u_ray_c0`` plus half-pixel steps ``u_ray_a``, ``u_ray_b``), and keeps the planes and fields in
the cell frame, so the error is eps times a cell's distance from that plane
(bivar/plan/planner.py, interface.py, addon/shaders/pt_vertex.glsl,
pt_fragment.glsl). Measured on llvmpipe, 512^2: LOx 2.08e-4 -> 1.15e-5 max
abs (RMSE 6.4e-7 -> 1.8e-7), Blunt Fin 2.27e-4 -> 8.0e-5 (9.3e-7 -> 2.9e-7);
the ball and the wall below at most 1.5e-5.

A third mechanism, coverage: the vertex stage widens each cell's outline by
1/32 px (mitred) so that a pixel centre within rounding of an outline edge
still gets its fragment, but it capped the miter at 8x, which at a needle's
tip (a sliver seen side-on, tip angle under 14 degrees) leaves a margin far
under the rasterizer's 1/256 px snapping: pixels there lose the cell's
segment. Blunt Fin 512^2: 8e-5 max abs (two sliver cells' tau at one pixel);
the sample view turned 37 degrees, 256^2: 2.8e-4 (1.5e-4 with the longer
miter alone, 4.8e-5 with both fixes). The needles below lose 17 pixels
(3.3e-3 max abs) with the old cap, none with a cap at c = 1e-4 (4.4 px).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.render import image_error, render_cpu
from bivar.core.tetrahedralize import freudenthal_structured
from bivar.core.transfer import parse_transfer_function



def box_tf(opacity, **extra):
    return parse_transfer_function({"format": "bivar-tf/1", **extra, "widgets": [
        {"type": "box", "s": [0.0, 1.0], "g": [0.0, 1e9], "color": [1.0, 0.6, 0.2], "opacity": opacity}]})


def ball(n=6):
    """A 6^3 Freudenthal grid of [-1, 1]^3 pushed onto the unit ball: a polyhedral
    sphere whose silhouette has boundary faces at every slope."""
    axis = np.linspace(-1.0, 1.0, n + 1)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    p = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    r_inf, r_2 = np.abs(p).max(axis=1), np.linalg.norm(p, axis=1)
    q = p * np.where(r_2 > 0, r_inf / np.where(r_2 > 0, r_2, 1.0), 0.0)[:, None]
    s = 0.5 + 0.3 * q[:, 0] + 0.2 * q[:, 1] - 0.1 * q[:, 2]
    return build_mesh(q, freudenthal_structured((n + 1,) * 3, p), s, scalar_name="f")


# distance: max abs measured with the ray from the eye / from the mesh (64^2)
@pytest.mark.parametrize("distance", [
    10.0,                                         # 4.9e-5 / 5.8e-6 (a control)
    40.0,                                         # 1.8e-4 / 6.9e-6
    160.0,                                        # 5.0e-4 / 8.4e-6
])
def test_grazing_silhouette_far_away(gl, distance):
    """Segments entering a boundary face at a grazing angle, from ever farther."""
    mesh, tf = ball(), box_tf(2.0)
    d = np.array([np.cos(1.1), 0.8 * np.sin(1.1), 0.45])
    camera = Camera(distance * d / np.linalg.norm(d), [0.013, -0.021, 0.017], [0, 0, 1],
                    fov_y=float(np.degrees(2 * np.arctan(1.05 / distance))), width=64, height=64)
    ref = render_cpu(mesh, tf, camera, mode="analytic")
    assert ref[..., 3].max() > 0.9
    err = image_error(gl.GLRenderer(mesh).render(tf, camera, mode="analytic"), ref)
    assert err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, err


def wall(h=1e-3, n=4, g_z=5.0):
    """One layer of cells h thick (z in [0, h]) whose per-vertex gradient's z is
    +g_z at the bottom and -g_z at the top: the shading normal's z cancels at
    every segment's middle (rays cross the layer from top to bottom), where
    |grad| is 0.058 and d(grad_z)/dz is 2 g_z / h = 1e4."""
    axis = np.linspace(0.0, 1.0, n + 1)
    k, j, i = np.meshgrid(np.array([0.0, h]), axis, axis, indexing="ij")
    p = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    mesh = build_mesh(p, freudenthal_structured((n + 1, n + 1, 2), p), 0.5 + 0.3 * p[:, 0] + 0.2 * p[:, 1],
                      scalar_name="f")
    gradient = np.column_stack([np.full(len(p), 0.05), np.full(len(p), 0.03), np.where(p[:, 2] > 0, -g_z, g_z)])
    return dataclasses.replace(mesh, gradient=gradient)


# distance: max abs measured with the ray from the eye / from the mesh (48^2)
@pytest.mark.parametrize("distance", [
    20.0,            # 4.9e-4 / 1.2e-5
    40.0,            # 9.2e-4 / 7.8e-6
])
def test_cancelling_shading_normal_in_a_thin_cell(gl, distance):
    """The normal at the middle of segments through a thin wall layer."""
    mesh, tf = wall(), box_tf(20.0, shading={"ambient": 0.6, "diffuse": 0.4})
    d = np.array([0.6, -0.8 * np.cos(0.35), np.sin(0.35)])
    camera = Camera(np.array([0.5, 0.5, 0.0]) + distance * d / np.linalg.norm(d), [0.5, 0.5, 0.0], [0, 0, 1],
                    fov_y=float(np.degrees(2 * np.arctan(0.7 / distance))), width=48, height=48)
    ref = render_cpu(mesh, tf, camera, mode="analytic")
    assert ref[..., 3].max() > 0.05
    err = image_error(gl.GLRenderer(mesh).render(tf, camera, mode="analytic"), ref)
    assert err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, err


def needles(width=128, length=40.0):
    """Thin cells whose outlines are needles (tip angle 0.3 to 0.6 degrees, 40 px
    long), each tip just short of a pixel centre: 0.25 to 1 px from the tip,
    inside the outline by 2e-4 to 2e-3 px, near its upper or lower edge (for an
    orthographic view down -z, 2 units high)."""
    px = 2.0 / width
    points, tets, k = [], [], 0
    for row in range(2, width - 2, 3):
        for col in range(2, width - int(length) - 2, int(length) + 4):
            tip, inside = [0.25, 0.5, 0.75, 1.0][k % 4], [2e-4, 5e-4, 1e-3, 2e-3][(k // 4) % 4]
            half = [0.003, 0.005][(k // 16) % 2]
            side = 1.0 if (k // 32) % 2 == 0 else -1.0
            k += 1
            centre = np.array([-1 + (col + 0.5) * px, 1 - (row + 0.5) * px])
            apex = centre - np.array([tip * px, side * (tip * px * np.tan(half) - inside * px)])
            b, c = apex + length * px * np.array([1.0, -np.tan(half)]), apex + length * px * np.array([1.0, np.tan(half)])
            n = len(points)
            points += [[*apex, 0.0], [*b, 0.0], [*c, 0.0], [*(apex + [0.5 * length * px, 0.0]), 0.1]]
            tets.append([n, n + 1, n + 2, n + 3])
    p = np.array(points)
    return build_mesh(p, np.array(tets), 0.5 + 0.1 * p[:, 0], scalar_name="f")


def test_needle_tips_keep_their_pixels(gl):
    """Pixel centres just inside a needle-shaped outline near its tip (old cap: 17 lost, 3.3e-3 max abs)."""
    mesh, tf = needles(), box_tf(2.0)
    camera = Camera([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0, 1, 0], ortho_height=2.0, width=128, height=128)
    ref = render_cpu(mesh, tf, camera, mode="analytic")
    img = gl.GLRenderer(mesh).render(tf, camera, mode="analytic")
    lost = (ref[..., 3] > 1e-5) & (img[..., 3] < 0.5 * ref[..., 3])
    err = image_error(img, ref)
    assert not lost.any() and err["max_abs"] <= 1e-4 and err["rmse"] <= 2e-6, (int(lost.sum()), err)
