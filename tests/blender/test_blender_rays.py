"""The ray path in Blender's gpu module (`bivar.blender.gpu_rays`) against the exact CPU reference, on
every Blender of the matrix.

`session_rays.py` renders each case through the installed extension's `GPUPass` with method
"rays" (compute shaders, textures and images: no storage buffers before 5.3); here each image is
compared with `render_cpu` for the same mesh, transfer function and camera. The cases are the
moderngl ray path's hard ones (tests/gl/test_gl_rays.py, the scenes of tests/support.py): every
widget type with shading and silhouette from outside, from inside (perspective, and orthographic
rays entering behind the eye), orthographic along face diagonals; a non-convex mesh with a tunnel
and a pocket (rays that leave and re-enter; an eye in no cell); the Blunt Fin sample; and the
watertight views of a 20^3 grid (axis-aligned orthographic views whose pixel centres are grid
vertices, and a diagonal one).

Tolerances: the issue's targets, 1e-4 max abs in analytic and 1d, 1e-3 in approx (its parts
approximate the integral by design; what is left is float32), and 1e-5 on the watertight views,
where a cell counted twice or skipped costs 0.05..0.6 in alpha. Measured on llvmpipe (the same
as the moderngl path, to the digit, on 4.2-5.3): grid cases <= 3e-5, holes <= 2e-5, Blunt Fin
analytic/1d 5e-6 and approx 7.3e-4, watertight <= 2e-6.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.render import image_error, render_cpu
from bivar.core.transfer import parse_transfer_function

from cpu_reference import load_world_mesh, lox_folders
from harness import run_session
from bivar.plan import View
from support import (SAMPLES, T1D, WIDGETS, beside, grid_mesh, holes_mesh, image_tiles, lox_seam, ray_cameras,
                     vertex_views, with_window_depth)

TOL = {"analytic": 1e-4, "1d": 1e-4, "approx": 1e-3}
WATERTIGHT_TOL = 1e-5
EVERYWHERE = {"type": "box", "s": [-10, 10], "g": [-10, 100], "color": [1.0, 0.5, 0.25], "opacity": 1.0}


def tf_dict(widgets, **extra):
    return {"format": "bivar-tf/1", "widgets": widgets, **extra}


ALL = tf_dict(list(WIDGETS.values()), transfer1d=T1D,
              shading={"ambient": 0.3, "diffuse": 0.5, "specular": 0.4, "shininess": 8.0}, silhouette={"power": 1.5})
HOLES = tf_dict(list(WIDGETS.values()), transfer1d=T1D)
TIGHT = tf_dict([EVERYWHERE, WIDGETS["gaussian"]])


def bluntfin_case():
    from bivar.io.documents import load_camera

    with open(SAMPLES / "bluntfin_tf.json") as handle:
        tf = json.load(handle)
    return tf, dataclasses.replace(load_camera(SAMPLES / "bluntfin_camera.json"), width=64, height=48)


def overlapping_mesh():
    """Two grids through each other: cells overlap with no shared faces (the ray path refuses it)."""
    from bivar.core.mesh import build_mesh
    from support import curved_field

    one = grid_mesh(4)
    points = np.concatenate([one.points, one.points + [0.5, 0.3, 0.2]])
    return build_mesh(points, np.concatenate([one.tets, one.tets + len(one.points)]), curved_field(points),
                      scalar_name="f")


def cases():
    """[(name, mesh key, tf dict, camera, mode, n_parts, method)]."""
    cams = ray_cameras()
    out = []
    for cam in ("perspective", "inside", "ortho-inside", "ortho-diagonal"):
        for mode in ("analytic", "approx", "1d"):
            out.append((f"grid-{cam}-{mode}", "grid", ALL, cams[cam], mode, 4, "rays"))
    for cam in ("holes-across", "holes-pocket", "holes-ortho", "perspective"):
        for mode in ("analytic", "1d"):
            out.append((f"holes-{cam}-{mode}", "holes", HOLES, cams[cam], mode, 10, "rays"))
    tf, camera = bluntfin_case()
    for mode in ("analytic", "approx", "1d"):
        out.append((f"bluntfin-{mode}", "bluntfin", tf, camera, mode, 10, "rays"))
    for name, cam in (*vertex_views(20).items(), ("diagonal", cams["ortho-diagonal"])):
        out.append((f"tight-{name}", "grid20", TIGHT, cam, "analytic", 10, "rays"))
        out.append((f"tight-{name}-beside", "grid20", TIGHT, beside(cam), "analytic", 10, "rays"))
    small = dataclasses.replace(cams["perspective"], width=8, height=6)
    out.append(("auto-pt", "grid", TIGHT, cams["perspective"], "analytic", 10, "auto"))
    out.append(("auto-rays", "grid", TIGHT, small, "analytic", 10, "auto"))
    overlap = dataclasses.replace(cams["perspective"], position=[0.7, -3.0, 0.6], target=[0.75, 0.65, 0.6],
                                  width=12, height=10)
    out.append(("overlap-rays", "overlap", tf_dict([EVERYWHERE]), overlap, "analytic", 10, "rays"))
    out.append(("overlap-auto", "overlap", tf_dict([EVERYWHERE]), overlap, "analytic", 10, "auto"))
    return out


def slabs_mesh():
    """Ten slabs of a grid along z with gaps between them: a ray along z enters the mesh ten times, more
    entry layers than the ray path's first array holds (it grows, and the peel starts again)."""
    from bivar.core.mesh import build_mesh
    from support import curved_field

    full = grid_mesh(4, z_axis=np.linspace(0.0, 1.0, 21))
    z = full.points[full.tets][:, :, 2].mean(axis=1)
    keep = np.floor(z * 20).astype(int) % 2 == 0
    return build_mesh(full.points, full.tets[keep], curved_field(full.points), scalar_name="f")


LOX_SEAM = lox_seam()


def _brighter(tf: dict, factor: float) -> dict:
    """`tf` with every widget and its 1D table `factor` times as opaque."""
    out = dict(tf, widgets=[dict(w, opacity=factor * w["opacity"]) for w in tf["widgets"]])
    if tf.get("transfer1d"):
        table = tf["transfer1d"]
        out["transfer1d"] = dict(table, rgba=[[*rgba[:3], factor * rgba[3]] for rgba in table["rgba"]])
    return out


SLABS_CAMERA = Camera([0.5, 0.4, 2.5], [0.5, 0.5, 0.5], [0, 1, 0], fov_y=30.0, width=24, height=24)
CASES = cases() + [("slabs-analytic", "slabs", tf_dict([dict(EVERYWHERE, opacity=0.3), WIDGETS["gaussian"]]),
                    SLABS_CAMERA, "analytic", 10, "rays"),
                   ("tiles-holes-tunnel", "holes", HOLES, ray_cameras()["holes-tunnel"], "analytic", 10, "rays"),
                   # Coplanar boundary faces crossing a ray at the same z at a seam (support.lox_seam).
                   ("lox-seam-1d", "lox_seam", _brighter(LOX_SEAM[1].to_dict(), 4.0), LOX_SEAM[2], "1d", 10, "rays"),
                   # An eye inside (the volume on every pixel), 48 x 40: a preview of factor 3 reads past the top.
                   ("preview-inside", "grid", ALL, dataclasses.replace(ray_cameras()["inside"], width=48, height=40),
                    "analytic", 4, "rays")]
#: The case the session draws as previews (`View.scaled`) with a scene depth, and their factors.
PREVIEWED, PREVIEW_FACTORS = "preview-inside", (2, 3, 7)
#: Cases the session draws again in tiles (`image_tiles`), each tile with the faces that reach it.
TILED = ("tiles-holes-tunnel", "holes-holes-pocket-analytic", "holes-holes-ortho-1d", "grid-inside-analytic",
         "tight-x")
#: Cases the session draws again with every entry layer drawing the first layer's faces.
LAYERED = ("tiles-holes-tunnel", "slabs-analytic")
MESHES = {"grid": lambda: grid_mesh(4), "holes": holes_mesh, "grid20": lambda: grid_mesh(20),
          "overlap": overlapping_mesh, "slabs": slabs_mesh, "lox_seam": lambda: LOX_SEAM[0]}


@pytest.fixture(scope="session")
def scenes(tmp_path_factory):
    """The cases' folder (cases.json, meshes.npz), the meshes and the CPU references (once for all Blenders)."""
    from bivar.io.readers import read_mesh

    folder = tmp_path_factory.mktemp("ray_cases")
    meshes = {key: make() for key, make in MESHES.items()}
    meshes["bluntfin"] = read_mesh(SAMPLES / "bluntfin" / "bluntfin_tets.vtu")
    arrays = {}
    for key, mesh in meshes.items():
        if key != "bluntfin":
            arrays.update({f"{key}_points": mesh.points, f"{key}_tets": mesh.tets.astype(np.int64),
                           f"{key}_scalar": mesh.scalar, f"{key}_gmag": mesh.gmag})
    preview = with_window_depth(View.from_camera(_case(PREVIEWED)[3]), 0.3, slice(0, 20))
    arrays.update(preview_depth=preview.scene_depth, preview_clip_rows=preview.clip_rows)
    np.savez(folder / "meshes.npz", **arrays)
    spec = {"meshes": {key: str(SAMPLES / "bluntfin" / "bluntfin_tets.vtu") if key == "bluntfin" else None
                       for key in meshes},
            "cases": [{"name": name, "mesh": key, "tf": tf, "camera": camera.to_dict(), "mode": mode,
                       "n_parts": n_parts, "method": method}
                      for name, key, tf, camera, mode, n_parts, method in CASES],
            "tiles": {name: image_tiles(_case(name)[3].width, _case(name)[3].height) for name in TILED},
            "layers": list(LAYERED),
            "previews": {"case": PREVIEWED, "factors": list(PREVIEW_FACTORS)}}
    (folder / "cases.json").write_text(json.dumps(spec))
    references = {name: render_cpu(meshes[key], parse_transfer_function(tf), camera, mode=mode, n_parts=n_parts)
                  for name, key, tf, camera, mode, n_parts, method in CASES if not name.startswith("overlap-rays")}
    return folder, references


@pytest.fixture(scope="module")
def rendered(built, blender, scenes, tmp_path_factory):
    folder, references = scenes
    samples, out, user = lox_folders(tmp_path_factory, "rays")
    run_session("session_rays.py", built, folder, samples, out, user=user, blender=blender, timeout=600)
    info = json.loads((out / "session_rays.json").read_text())
    info["out"] = str(out)
    with np.load(out / "images.npz") as images:
        return info, {k: images[k] for k in images.files}, references


def _session_out(rendered):
    from pathlib import Path
    return Path(rendered[0]["out"])


def _case(name):
    return next(c for c in CASES if c[0] == name)


@pytest.mark.parametrize("name", [c[0] for c in CASES
                                  if c[0].split("-")[0] in ("grid", "holes", "bluntfin", "slabs", "lox")])
def test_ray_path_matches_cpu_reference(rendered, name):
    info, images, references = rendered
    entry = info["cases"][name]
    assert "error" not in entry, entry
    assert entry["method"] == "rays" and entry["reason"] == "asked for"
    ref, image = references[name], images[name]
    assert ref[..., 3].max() > 0.1   # the case shows something
    mode = _case(name)[4]
    error = image_error(image, ref)
    print(f"\n{name} (Blender {info['blender_version']}): max {error['max_abs']:.1e}, {entry['seconds']:.2f} s")
    assert image.shape == ref.shape and image.dtype == np.float32
    assert error["max_abs"] <= TOL[mode], error
    if name.startswith("holes-"):
        assert entry["layers"] >= 2   # some rays left the mesh and entered it again
    if name.startswith("slabs-"):
        assert entry["layers"] >= 10 > info["first_layers"]   # the entry array grew


@pytest.mark.parametrize("view", ["x", "y", "z", "diagonal"])
def test_watertight_views(rendered, view):
    """Rays through vertices, along edges and in shared faces: the CPU reference's image, and the image
    of rays 1e-6 beside them (the fields change by ~1e-6 there; a cell counted twice or skipped by 0.05+)."""
    info, images, references = rendered
    on, off = images[f"tight-{view}"], images[f"tight-{view}-beside"]
    ref = references[f"tight-{view}"]
    assert on[..., 3].max() > 0.5
    to_ref, to_beside = image_error(on, ref), image_error(on, off)
    print(f"\ntight-{view} (Blender {info['blender_version']}): {to_ref['max_abs']:.1e} to the reference, "
          f"{to_beside['max_abs']:.1e} to rays beside")
    assert to_ref["max_abs"] <= WATERTIGHT_TOL, to_ref
    assert to_beside["max_abs"] <= WATERTIGHT_TOL, to_beside


@pytest.mark.parametrize("name", TILED)
def test_tiles_rasterize_only_their_faces(rendered, name):
    """Tiles of the frame (`image_tiles`: one row and one column up to half the image), each tile's entry
    layers drawing only the boundary faces that reach its pixels (`RayPlan.faces`), put together are the
    whole frame bit for bit; the frame is the CPU reference's (the tunnel: faces reaching behind the eye)."""
    info, images, references = rendered
    tiled = info["tiles"][name]
    assert "error" not in info["cases"][name], info["cases"][name]
    assert tiled["same"], tiled
    assert tiled["fewest"] < 0.5 * tiled["faces"], tiled     # some tiles left most faces out
    assert image_error(images[name], references[name])["max_abs"] <= TOL[_case(name)[4]]


@pytest.mark.parametrize("name", LAYERED)
def test_later_entry_layers_draw_only_faces_of_re_entering_rays(rendered, name):
    """Each entry layer after the first draws only the faces that can reach a pixel that took an entry in
    the layer before (`RayPlan.next_layer_corners`): the frame is the one whose layers all draw the first
    layer's faces, bit for bit. In the tunnel the last layer draws fewer; the slabs (ten layers, more than
    the first array holds: the peel starts again) keep all of theirs, every ray re-entering."""
    info, _, _ = rendered
    layered = info["layers"][name]
    assert "error" not in info["cases"][name], info["cases"][name]
    assert layered["same"], layered
    first = layered["layer_faces"][0]
    assert set(layered["every_layer_faces"]) == {first}
    if name == "slabs-analytic":
        assert layered["layer_faces"] == [first] * 10, layered
    else:
        assert len(layered["layer_faces"]) >= 3 and layered["layer_faces"][-1] < 0.7 * first, layered


@pytest.mark.parametrize("method", ["rays", "pt"])
def test_preview_reads_its_own_pixels_depths(rendered, method):
    """`View.scaled` (a preview, with the viewport's scene depth: a surface over a third of the image) keeps
    only the depths its pixel centres read, the texels the shaders took from the whole depth image
    (``ivec2(pixel * depth_scale)``), so a preview draws the same pixels. Where such a texel falls past the
    image (factor 3 here: the top row) it takes the last row: GL leaves a fetch out of range undefined
    (llvmpipe clamps; 0 would read as a surface at the near plane, a blank row)."""
    info, images, _ = rendered
    camera = _case(PREVIEWED)[3]
    for factor in PREVIEW_FACTORS:
        new, old = images[f"preview-{method}-{factor}-new"], images[f"preview-{method}-{factor}-old"]
        height, width = new.shape[:2]
        past = int((height - 0.5) * np.float32(camera.width / width) >= camera.height)
        assert np.array_equal(new[past:], old[past:]), factor
        assert new[..., 3].max() > 0.1 and not np.array_equal(new[:, :width // 3], new[:, -(width // 3):])
        if past:
            assert new[0, :, 3].min() > 0.1   # the eye is inside: every pixel sees the volume
    assert info["previews_depth_shapes"] == [[-(-camera.height // f), -(-camera.width // f)] for f in PREVIEW_FACTORS]


def test_auto_records_its_choice(rendered):
    """method auto: the frame planner's cost model (`FramePlanner.choose`) picks the path, recorded with why
    in the stats; a small and a large image of one mesh, both exact whichever path ran."""
    from bivar.plan import FramePlanner, View

    info, images, references = rendered
    planner = FramePlanner(grid_mesh(4))
    for name in ("auto-pt", "auto-rays"):
        _, _, tf, camera, mode, _, _ = _case(name)
        expected = planner.choose(parse_transfer_function(tf), View.from_camera(camera), method="auto", mode=mode,
                                  rays_available=True)
        entry = info["cases"][name]
        assert entry["method"] == expected[0] and entry["reason"].startswith(expected[1] + " (no cost model is kept")
        assert expected[1].startswith("auto:") and "bpy.ops.bivar.calibrate()" in entry["reason"]
        assert image_error(images[name], references[name])["max_abs"] <= TOL["analytic"]
    assert info["cases"]["auto-rays"]["method"] == "rays"   # 384 cells over 48 pixels


def test_overlapping_cells_are_refused_by_name(rendered):
    """Overlapping cells: the walk counts rays entering the mesh while inside it and refuses the frame, as
    on moderngl; auto then draws it with PT, exactly, and says why."""
    from bivar.plan import FramePlanner, View

    info, images, references = rendered
    refused, auto = info["cases"]["overlap-rays"], info["cases"]["overlap-auto"]
    assert refused["error_type"] == "RayPathRefused" and "overlapping cells" in refused["error"], refused
    _, _, tf, camera, mode, _, _ = _case("overlap-auto")
    chosen, why = FramePlanner(overlapping_mesh()).choose(parse_transfer_function(tf), View.from_camera(camera),
                                                          method="auto", mode=mode, rays_available=True)
    assert auto["method"] == "pt", auto
    why += (" (no cost model is kept for this GPU yet: the bivar Volume panel's Time This GPU "
            "(bpy.ops.bivar.calibrate()) fits one)")
    if chosen == "rays":   # the rule's first choice, then the refusal
        assert auto["reason"] == f"{why}; then refused by the ray path: {refused['error']}", auto
    else:
        assert auto["reason"] == why, auto
    assert image_error(images["overlap-auto"], references["overlap-auto"])["max_abs"] <= TOL["analytic"]


def test_tables_over_many_texture_layers_draw_the_same_image(rendered):
    """The Blunt Fin case again with texture layers of 2,048 cells (110 of them): bit for bit the same."""
    result = rendered[0]
    assert result["layered_same"] and result["layered_alpha"] > 0.1


def test_draw_composites_the_ray_image(rendered):
    """`GPUPass.draw` with method rays blends the walk's image over the bound framebuffer (cleared to 0 here:
    the image itself, to float32 rounding of the blend)."""
    info, images, _ = rendered
    assert info["draw_method"] == "rays" and info["compute"]
    first = CASES[0][0]
    assert images[first][..., 3].max() > 0.1
    assert image_error(images["draw"], images[first])["max_abs"] <= 1e-6


def test_method_setting_renders_and_is_saved(rendered):
    """The volume's Method (default Auto): Ray Casting draws F12's image (the LOX sample moved and turned,
    the engine's camera), exact against the CPU reference; the Statistics record says which path ran
    and why; the setting survives a save and reopen. The import, with a GPU context, uploaded the ray
    tables that F12 draws with."""
    from bivar.core.camera import camera_from_dict

    info, images, _ = rendered
    assert info["uploaded_at_import"] and info["method_default"] == "auto"
    # The imports compiled the first viewport draw's programs: it draws at once, compiling nothing.
    first = info["first_viewport_draw"]
    assert info["programs_at_import"] >= 1 and first["method"] == "rays"
    assert first["state"] != "preparing" and first["programs"] == info["programs_at_import"], first
    assert info["lox_record"]["method"] == "rays" and info["lox_record"]["method_reason"] == "asked for"
    # Refined to the exact image in tiles, the last of them beside the volume: the record keeps auto's reason
    # for the volume's pixels.
    refined = info["refined_record"]
    assert refined["states"][0] == "preview" and refined["states"][-1] == "complete" and len(refined["states"]) > 2
    assert refined["method_reason"].startswith("auto: ") and "covers none" not in refined["method_reason"], refined
    assert info["method_reloaded"] == "rays"
    out = _session_out(rendered)
    reference = render_cpu(load_world_mesh(out / "lox_world_mesh.npz"), parse_transfer_function(info["lox_tf"]),
                           camera_from_dict(info["lox_camera"]))
    assert reference[..., 3].max() > 0.5
    error = image_error(images["lox_rays"], reference)
    print(f"\nLOX F12 with rays (Blender {info['blender_version']}): max {error['max_abs']:.1e}")
    assert error["max_abs"] <= TOL["analytic"], error
