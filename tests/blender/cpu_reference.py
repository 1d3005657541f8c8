"""Exact CPU references for renders whose rays end early: at scene surfaces, at a camera's clip planes.

`clipped_reference` is `render_cpu`'s pipeline (trace, integrate, shade,
composite) with every ray's segments cut to [start, end] (distances along
the ray); `first_hits` gives the exact distance to the nearest of a set of
triangles along each ray (Moller-Trumbore in float64). `lox_folders` sets up
the folders the LOX render sessions take.
"""
from __future__ import annotations

import shutil

import numpy as np

from bivar.core.integrate import composite_front_to_back, integrate_segments
from bivar.core.mesh import TetMesh
from bivar.core.raycast import TetInterpolator, trace_camera
from bivar.core.render import shade_segments
from bivar.core.transfer import visible_cells


def lox_folders(tmp_path_factory, name):
    """(samples, out, user) under a new temporary folder, with the LOX sample and its TF in samples."""
    from support import ROOT
    base = tmp_path_factory.mktemp(name)
    samples, out, user = base / "samples", base / "out", base / "user"
    shutil.copytree(ROOT / "samples" / "lox_post", samples / "lox_post")
    shutil.copy(ROOT / "samples" / "lox_tf.json", samples / "lox_tf.json")
    out.mkdir()
    user.mkdir()
    return samples, out, user


def load_world_mesh(path) -> TetMesh:
    d = np.load(path)
    return TetMesh(points=d["points"], tets=d["tets"], scalar=d["scalar"], scalar_name="s",
                   gradient=d["gradient"], gmag=d["gmag"], degenerate=d["degenerate"])


def clipped_reference(mesh, tf, camera, start=None, end=None, depth_along=None):
    """(h, w, 4) premultiplied RGBA, row 0 at the top; `start`, `end`: per-ray distances (or None).

    With `depth_along` (the view depth per unit distance of each ray), also the
    Depth pass as the engine defines it: sum T_k alpha_k z_k / sum T_k alpha_k
    over the ray's segments k, z_k the view depth of the segment's middle
    (nan where the alpha is below 1/255).
    """
    keep = visible_cells(mesh, tf)
    mesh = TetMesh(points=mesh.points, tets=mesh.tets[keep], scalar=mesh.scalar, scalar_name="s",
                   gradient=mesh.gradient, gmag=mesh.gmag, degenerate=mesh.degenerate[keep])
    segments = trace_camera(mesh, camera)
    origins, directions = camera.rays()
    ray = segments.ray
    l_in, l_out = segments.l_in, segments.l_out
    if start is not None:
        l_in = np.maximum(l_in, start[ray])
    if end is not None:
        l_out = np.minimum(l_out, end[ray])
    live = l_out > l_in
    ray, tet, l_in, l_out = ray[live], segments.tet[live], l_in[live], l_out[live]
    o, d = origins[ray], directions[ray]
    fields = TetInterpolator(mesh)
    s_f, g_f, _ = fields(tet, o + l_in[:, None] * d)
    s_b, g_b, _ = fields(tet, o + l_out[:, None] * d)
    _, _, grad = fields(tet, o + (0.5 * (l_in + l_out))[:, None] * d)
    tau, rgb = integrate_segments(tf, l_out - l_in, s_f, g_f, s_b, g_b)
    rgb, alpha = shade_segments(tf, rgb, tau, grad, d)
    color, through = composite_front_to_back(ray, camera.n_rays, rgb, 1.0 - alpha)
    image = np.concatenate([color, (1.0 - through)[:, None]], axis=1).reshape(camera.height, camera.width, 4)
    if depth_along is None:
        return image
    z_mid = 0.5 * (l_in + l_out) * depth_along[ray]
    weighted, _ = composite_front_to_back(ray, camera.n_rays, np.repeat((alpha * z_mid)[:, None], 3, axis=1),
                                          1.0 - alpha)
    total = image[..., 3].ravel()
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(total >= 1.0 / 255.0, weighted[:, 0] / total, np.nan)
    return image, depth.reshape(camera.height, camera.width)


def first_hits(origins, directions, triangles) -> np.ndarray:
    """Distance along each ray (unit directions) to the nearest triangle hit, inf where none."""
    tri = np.asarray(triangles, float).reshape(-1, 3, 3)
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    d = directions[:, None, :]
    p = np.cross(d, e2[None])
    det = np.einsum("rtk,tk->rt", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = origins[:, None, :] - a[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rtk,rk->rt", q, directions) * inv
        t = np.einsum("rtk,tk->rt", q, e2) * inv
    hit = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(hit, t, np.inf).min(axis=1)
