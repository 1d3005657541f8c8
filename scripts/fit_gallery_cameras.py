"""Re-make the gallery's cameras (``samples/gallery/*_camera.json``) so that each picture's subject fills the frame.

    .venv/bin/python scripts/fit_gallery_cameras.py [--width 1024] [--height 768] [--dry-run]

The subject of a camera is what its entries show: the pixels whose opacity
is at least ``SUBJECT_ALPHA`` in a small GL render of each entry through a
camera that frames the whole mesh from the old camera's direction. The mesh
vertices that project onto those pixels (grown by ``GROW`` pixels) are the
subject's points, and ``bivar.core.camera.fit_camera`` places the eye along
the old camera's direction (its look direction, up and field of view are
kept) so that all of them are inside the image with a margin: the subject
is never cut off and fills the frame's longer side. Entries that show
different parts of a mesh have cameras of their own.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBE = (256, 192)     # the small render that finds the subject
SUBJECT_ALPHA = 0.08   # opacity of a subject pixel: faint haze at the edges may leave the frame
GROW = 2               # pixels added around the subject
FILL = 0.92            # share of the half-width / half-height the subject may reach
# A camera made for the first time takes its direction from another one.
DIRECTION_FROM = {"bluntfin_fin": "bluntfin", "lox_post": "lox", "notch_bands": "notch"}


def pixel_of(camera, points) -> tuple:
    """Column, row (float, pixel centres at integers) and depth of ``points`` seen by a perspective camera."""
    forward, right, up = camera.basis()
    v = np.asarray(points, dtype=np.float64) - camera.position
    depth = v @ forward
    half_h = camera.tan_half_fov() * depth
    x, y = (v @ right) / (half_h * camera.aspect), (v @ up) / half_h
    return (x + 1) / 2 * camera.width - 0.5, (1 - y) / 2 * camera.height - 0.5, depth


def subject_points(mesh, images, camera) -> np.ndarray:
    """The vertices that project onto a pixel some entry's render shows (see the module's docstring)."""
    mask = np.zeros(images[0].shape[:2], bool)
    for image in images:
        mask |= image[..., 3] >= SUBJECT_ALPHA
    for _ in range(GROW):
        grown = mask.copy()
        grown[1:] |= mask[:-1]
        grown[:-1] |= mask[1:]
        grown[:, 1:] |= mask[:, :-1]
        grown[:, :-1] |= mask[:, 1:]
        mask = grown
    col, row, depth = pixel_of(camera, mesh.points)
    i, j = np.round(col).astype(int), np.round(row).astype(int)
    inside = (depth > 0) & (i >= 0) & (i < camera.width) & (j >= 0) & (j < camera.height)
    keep = np.zeros(len(depth), bool)
    keep[inside] = mask[j[inside], i[inside]]
    return mesh.points[keep]


def main(argv=None) -> int:
    sys.path.insert(0, str(ROOT))
    from bivar import gallery
    from bivar.core.camera import fit_camera
    from bivar.gl import GLRenderer
    from bivar.io.documents import load_camera, load_transfer_function

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=768)
    parser.add_argument("--dry-run", action="store_true", help="print the cameras, write nothing")
    args = parser.parse_args(argv)
    samples = ROOT / "samples"
    meshes = {}
    for stem in sorted({item.camera for item in gallery.GALLERY}):
        items = [item for item in gallery.GALLERY if item.camera == stem]
        if items[0].mesh not in meshes:
            meshes[items[0].mesh] = gallery._load_mesh(items[0], samples)
        mesh = meshes[items[0].mesh]
        path = items[0].camera_path(samples)
        if not path.is_file():
            path = path.with_name(f"{DIRECTION_FROM[stem]}_camera.json")
        old = load_camera(path)
        direction = np.asarray(old.position, dtype=np.float64) - np.asarray(old.target, dtype=np.float64)
        probe = fit_camera(mesh.points, *PROBE, direction=direction, up=old.up, fov_y=old.fov_y, fill=0.98)
        renderer = GLRenderer(mesh)
        images = [renderer.render(load_transfer_function(item.tf_path(samples)), probe, mode=item.mode,
                                  n_parts=item.segments) for item in items]
        renderer.release()
        subject = subject_points(mesh, images, probe)
        camera = fit_camera(subject, args.width, args.height, direction=direction, up=old.up, fov_y=old.fov_y,
                            fill=FILL)
        text = json.dumps(camera.to_dict(), indent=1) + "\n"
        print(f"{stem}: {len(subject):,} subject vertices of {mesh.points.shape[0]:,}")
        if not args.dry_run:
            items[0].camera_path(samples).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
