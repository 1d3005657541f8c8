"""The Blender extension, headless, on every configured Blender: install, import, render, save, reload.

Each Blender session runs in its own bpy process (tests/blender/harness.py),
so only the built zip is tested, and every test taking the `blender`
fixture runs once per Blender of pyproject.toml's matrix (4.2 LTS to 5.3;
``BIVAR_BLENDERS`` selects some, tests/blender/README.md). Each session must
exit with status 0. The engine's features in depth (modes, tiles, the
viewport) are tested in test_blender_render.py.
"""
from __future__ import annotations

import json
import re
import shutil
import zipfile
from pathlib import Path

import build_extension  # tests/blender/conftest.py puts scripts/ on sys.path
import numpy as np
import pytest

from harness import configured_blenders, run_session
from support import ROOT

@pytest.fixture(scope="module")
def sessions(built, blender, tmp_path_factory):
    """Session 1 imports from a copy of the samples, which is deleted before session 2 reloads.

    Returns both sessions' results, session 1's stdout (the operators' reports) and the out folder.
    """
    base = tmp_path_factory.mktemp(f"blender{blender}")
    samples, out, user = base / "samples", base / "out", base / "user"
    shutil.copytree(ROOT / "samples", samples)
    out.mkdir()
    user.mkdir()
    proc = run_session("session_import.py", built, samples, out, user=user, blender=blender)
    shutil.rmtree(samples)
    run_session("session_reload.py", out, user=user, blender=blender)
    return (json.loads((out / "session_import.json").read_text()),
            json.loads((out / "session_reload.json").read_text()), proc.stdout, out)


@pytest.fixture(scope="module")
def lifecycle(built, blender, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"lifecycle{blender}")
    (base / "user").mkdir()
    run_session("session_lifecycle.py", built, ROOT / "samples", base, user=base / "user", blender=blender)
    return json.loads((base / "session_lifecycle.json").read_text())


def test_zip_layout(built):
    names = set(zipfile.ZipFile(built).namelist())
    assert {"blender_manifest.toml", "__init__.py", "blender/__init__.py", "io/native.py",
            "lut/tables.json", "lut/ramp.npy", "shaders/integrate.glsl"} <= names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert build_extension.check_imports(ROOT / "addon") == []


def test_import_check_catches_module_level_imports(tmp_path):
    (tmp_path / "a.py").write_text("import numpy\ntry:\n    import pyvista\nexcept ImportError:\n    pass\n")
    (tmp_path / "b.py").write_text("def f():\n    import matplotlib\n")
    assert build_extension.check_imports(tmp_path) == [(Path("a.py"), "pyvista")]


def test_installed_extension_finds_its_data(sessions):
    first, *_ = sessions
    assert first["lut_dir"].endswith("extensions/user_default/bivar/lut")
    assert first["shader_dir"].endswith("extensions/user_default/bivar/shaders")
    assert not first["pyvista_loaded"]


def test_import_every_sample(sessions):
    first, *_ = sessions
    objects = first["objects"]
    for name, info in objects.items():
        assert all(info["same"].values()), (name, info["same"])
        assert info["prepared"], name   # the first viewport draw only uploads
        assert info["passes_at_import"] == [], name   # no GPU context to upload to
        assert info["proxy_faces"] == info["boundary_faces"] > 0
        assert info["tree"] and info["histogram"]
        assert info["custom_props_panel_keys"] == []  # the arrays stay out of that panel
    assert (objects["bluntfin"]["n_points"], objects["bluntfin"]["n_tets"],
            objects["bluntfin"]["n_degenerate"]) == (40960, 224874, 213)
    assert objects["lox_vtk"]["n_tets"] == 8750 and objects["notch"]["n_tets"] == 13140
    assert objects["bluntfin_vtu"]["gmag_name"] == "VelocityMagnitude"


def test_bad_file_reports_and_creates_nothing(sessions):
    first, *_ = sessions
    assert "bad.vtu: not a valid XML VTK file" in first["bad_error"]
    assert first["bad_unchanged"]


def test_reload_without_source_files(sessions):
    first, second, *_ = sessions
    for name, info in second["objects"].items():
        assert all(info["identical"].values()), (name, info["identical"])
        assert info["dtypes"]["tets"] == "int64" and info["dtypes"]["points"] == "float64"
        assert not info["source_exists"]
        expected = first["objects"]["lox_vtk" if name == "lox_vtu" else name]["tree"]  # shared
        assert info["tree"] == expected
        assert info["histogram_error"] is None
        assert info["tf"]["format"] == "bivar-tf/1"
    assert second["shared_tree"]
    assert "post_tets TF" in second["trees"]  # no longer used, kept by its fake user
    print(f"\nBlunt Fin import {first['objects']['bluntfin']['seconds']:.2f} s (PLOT3D), "
          f"{first['objects']['bluntfin_vtu']['seconds']:.2f} s (.vtu); all 5 samples: "
          f".blend {first['blend_bytes'] / 2**20:.1f} MiB, save {first['save_s']:.2f} s, "
          f"open {second['open_s']:.2f} s, Blunt Fin data load {second['objects']['bluntfin']['load_s']:.3f} s")


def test_enable_disable_twice_leaves_nothing(lifecycle):
    empty = lifecycle["before"]
    assert empty["types"] == [] and empty["props"] == [] and empty["ops"] == []
    assert empty["engines"] == [] and not empty["draw_handler"] and empty["listeners"] == 0
    for state in ("enabled_1", "enabled_2"):
        on = lifecycle[state]
        assert "BivarTransferTree" in on["types"] and "IMPORT_MESH_OT_bivar_tets" in on["types"]
        assert on["props"] == ["Mesh.bivar_tets", "Object.bivar"]
        assert on["menus"]["TOPBAR_MT_file_import"] and on["handlers"]["load_post"]
        assert on["engines"] == ["BIVAR"] and on["draw_handler"] and on["listeners"] >= 1
    for state in ("disabled_1", "disabled_2", "disabled_3"):
        assert lifecycle[state] == empty, state
    assert lifecycle["tree_after_reenable"] == lifecycle["tree_name"]
    assert lifecycle["enable_s"] < 1.0


def test_tf_json_round_trip(lifecycle):
    for name, info in lifecycle["roundtrip"].items():
        assert info == {"json_equal": True, "tree_equal": True, "knots_equal": True,
                        "n_widgets": info["n_widgets"]}, name
    assert "widgets[0].s: has lo > hi" in lifecycle["bad_json_error"]
    assert lifecycle["bad_json_unchanged"]


def test_undo_of_a_widget_edit(lifecycle):
    undo = lifecycle["undo"]
    assert undo["after_edit_tf"] == undo["before"] + 3.0
    assert undo["undo"] == ["FINISHED"] and undo["undone"] == undo["before"]
    assert undo["tf_after_undo"] == undo["before"]  # the cached transfer function followed
    assert undo["redo"] == ["FINISHED"] and undo["redone"] == undo["before"] + 3.0


def test_keyframed_widget_and_histogram(lifecycle):
    assert lifecycle["keyframes"] == {"frame1": 1.0, "frame11": 9.0}
    assert lifecycle["histogram"] == {"size": [512, 256], "changed": True, "preview": True}


def test_sessions_ran_on_their_blender(sessions, lifecycle, blender):
    first, second, *_ = sessions
    pins = dict(r.split("==") for r in configured_blenders()[blender]["requires"])
    for result in (first, second, lifecycle):
        assert result["blender_version"].startswith(blender + "."), result["blender_version"]
        assert result["numpy_version"] == pins.get("numpy", "1.26.4")  # 5.0: the .venv's numpy


def test_property_callbacks_live_in_the_top_level_module(lifecycle):
    """Blender 4.2 segfaults at exit for callbacks defined in a sub-package module (bivar/__init__.py)."""
    callbacks = lifecycle["property_callbacks"]
    assert {key for key, _ in callbacks} == {"update", "poll"}
    assert {module for _, module in callbacks} == {"bl_ext.user_default.bivar"}


def test_import_reports_the_reader_notes(sessions):
    """Notes arrive as operator reports: background mode prints them ("Info: ...", "Warning: ...")."""
    first, _, stdout, _ = sessions
    lines = stdout.splitlines()

    def reported(level, *words):
        return [line for line in lines if re.search(rf"\b{level}\b", line) and all(w in line for w in words)]

    assert reported("Info", "two_hexes:", "split into conforming tetrahedra", "2 hexahedron -> 12 tets")
    assert reported("Warning", "two_hexes:", "cell array 'temperature' averaged to points")
    assert reported("Warning", "bluntfinxyz:", "213 of 224874 tetrahedra are degenerate")
    assert reported("Info", "post:", "0 of 8750 tetrahedra are degenerate")  # nothing lost: not a warning
    assert not reported("Warning", "post:")
    assert any("averaged" in note for note in first["hex_notes"])


def test_engine_render_matches_cpu_reference(sessions):
    from bivar.core.camera import camera_from_dict
    from bivar.core.mesh import TetMesh, degenerate_mask
    from bivar.core.render import image_error, render_cpu
    from bivar.core.transfer import parse_transfer_function

    first, _, _, out = sessions
    info, data = first["render"], np.load(out / "lox_vtk.npz")
    points, tets = data["points"], data["tets"]
    mesh = TetMesh(points=points, tets=tets, scalar=data["scalar"], scalar_name="s", gradient=data["gradient"],
                   gmag=data["gmag"], degenerate=degenerate_mask(points, tets))
    reference = render_cpu(mesh, parse_transfer_function(info["tf"]), camera_from_dict(info["camera"]),
                           mode=info["mode"], n_parts=info["segments"])
    image = np.load(out / "render.npy")
    assert image.shape == (48, 64, 4) and reference[..., 3].max() > 0.3
    error = image_error(image, reference)
    assert error["rmse"] < 5e-6 and error["max_abs"] < 1e-4, error   # as test_blender_render's analytic case


def test_reload_renders_the_same_pixels(sessions):
    _, second, _, out = sessions
    assert second["engine"] == "BIVAR"  # enabled before the file was opened
    assert np.array_equal(np.load(out / "render.npy"), np.load(out / "render_reloaded.npy"))


def test_spec_camera_at_non_square_sizes(sessions):
    """`View.to_camera` of Blender cameras (pixel aspect 1) projects the LOX box corners where Blender does."""
    from bivar.core.camera import camera_from_dict

    first, *_ = sessions
    assert "pixel aspect" in first["pixel_aspect_2"]
    assert len(first["spec_cameras"]) == 8
    for case in first["spec_cameras"]:
        assert "error" not in case, case
        camera = camera_from_dict(case["camera"])
        forward, right, up = camera.basis()
        rel = np.array(case["points"]) - camera.position
        depth = rel @ forward
        if camera.is_ortho:
            half_h = camera.ortho_height / 2.0
            x, y = rel @ right / (half_h * camera.aspect), rel @ up / half_h
        else:
            t = camera.tan_half_fov()
            x, y = rel @ right / (depth * t * camera.aspect), rel @ up / (depth * t)
        blender = np.array(case["blender"])
        width, height = case["size"]
        pixels = np.abs(np.stack([(x + 1) / 2 - blender[:, 0], (y + 1) / 2 - blender[:, 1]], 1)) * [width, height]
        assert pixels.max() < 1e-2, (case["type"], case["size"], pixels.max())   # in pixels
        if not camera.is_ortho:
            assert np.allclose(depth, blender[:, 2], rtol=1e-6)


def readme_module_mode_example() -> str:
    """docs/blender.md's module-mode example, as written there."""
    text = (ROOT / "docs" / "blender.md").read_text()
    match = re.search(r"<!-- module-mode example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert match, ("docs/blender.md lost its module-mode example (the block after the '<!-- module-mode "
                   "example' line)")
    return match.group(1)


def test_module_mode_readme_example(sessions, built, blender, tmp_path):
    """README's example in new processes: it installs the zip (once), enables, opens, renders with bivar.

    Opening the file before enabling (session_module_mode.py) shows EEVEE until bivar is enabled,
    as README says; enabling later brings the engine back and renders the same pixels.
    """
    from PIL import Image

    _, _, _, out = sessions
    script, work, user = tmp_path / "example.py", tmp_path / "work", tmp_path / "user"
    script.write_text(readme_module_mode_example())
    work.mkdir()
    user.mkdir()
    shutil.copy(built, work / built.name)  # the README example's name (bivar-<version>.zip)
    shutil.copy(out / "scene.blend", work / "scene.blend")
    engine_alpha = np.load(out / "render.npy")[..., 3]
    for attempt in ("first use: installs", "installed: enables only"):
        (work / "frame.png").unlink(missing_ok=True)
        run_session(script, user=user, blender=blender, cwd=work)
        alpha = np.asarray(Image.open(work / "frame.png").convert("RGBA"), np.float64)[..., 3] / 255.0
        assert alpha.shape == engine_alpha.shape and alpha.max() > 0.3, attempt
        assert np.abs(alpha - engine_alpha).max() <= 1.5 / 255.0, attempt   # the bivar engine's image
    run_session("session_module_mode.py", work / "scene.blend", tmp_path, user=user, blender=blender)
    fallback = json.loads((tmp_path / "session_module_mode.json").read_text())
    assert fallback["engine_opened_first"].startswith("BLENDER_EEVEE")
    assert fallback["engine_enabled_after"] == fallback["engine_of_the_copy"] == "BIVAR"
    assert np.array_equal(np.load(tmp_path / "render_enabled_after.npy"), np.load(out / "render.npy"))
