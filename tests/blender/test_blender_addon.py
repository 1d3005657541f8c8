"""The Blender extension, headless: build, install, import, save, reload, undo, enable / disable.

Each Blender session runs in its own bpy process (tests/blender/harness.py),
so only the built zip is tested.
Drawing (the render engine, the viewport's drawing function) is tested in test_blender_render.py.
"""
from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import build_extension  # tests/blender/conftest.py puts scripts/ on sys.path
import pytest

from harness import run_session
from support import ROOT


@pytest.fixture(scope="module")
def sessions(built, tmp_path_factory):
    """Session 1 imports from a copy of the samples, which is deleted before session 2 reloads."""
    base = tmp_path_factory.mktemp("blender")
    samples, out, user = base / "samples", base / "out", base / "user"
    shutil.copytree(ROOT / "samples", samples)
    out.mkdir()
    user.mkdir()
    run_session("session_import.py", built, samples, out, user=user)
    shutil.rmtree(samples)
    run_session("session_reload.py", out, user=user)
    return (json.loads((out / "session_import.json").read_text()),
            json.loads((out / "session_reload.json").read_text()))


@pytest.fixture(scope="module")
def lifecycle(built, tmp_path_factory):
    base = tmp_path_factory.mktemp("lifecycle")
    (base / "user").mkdir()
    run_session("session_lifecycle.py", built, ROOT / "samples", base, user=base / "user")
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
    first, _ = sessions
    assert first["lut_dir"].endswith("extensions/user_default/bivar/lut")
    assert first["shader_dir"].endswith("extensions/user_default/bivar/shaders")
    assert not first["pyvista_loaded"]


def test_import_every_sample(sessions):
    first, _ = sessions
    objects = first["objects"]
    for name, info in objects.items():
        assert all(info["same"].values()), (name, info["same"])
        assert info["proxy_faces"] == info["boundary_faces"] > 0
        assert info["tree"] and info["histogram"]
        assert info["custom_props_panel_keys"] == []  # the arrays stay out of that panel
    assert (objects["bluntfin"]["n_points"], objects["bluntfin"]["n_tets"],
            objects["bluntfin"]["n_degenerate"]) == (40960, 224874, 213)
    assert objects["lox_vtk"]["n_tets"] == 8750 and objects["notch"]["n_tets"] == 13140
    assert objects["bluntfin_vtu"]["gmag_name"] == "VelocityMagnitude"


def test_bad_file_reports_and_creates_nothing(sessions):
    first, _ = sessions
    assert "bad.vtu: not a valid XML VTK file" in first["bad_error"]
    assert first["bad_unchanged"]


def test_reload_without_source_files(sessions):
    first, second = sessions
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
    assert lifecycle["enable_s"] < 1.0


def test_tf_json_round_trip(lifecycle):
    for name, info in lifecycle["roundtrip"].items():
        assert info == {"json_equal": True, "tree_equal": True, "knots_equal": True,
                        "n_widgets": info["n_widgets"]}, name
    assert "s has lo > hi" in lifecycle["bad_json_error"]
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
