"""One version, bivar.__version__: pyproject.toml, the Blender manifest and zip name, `bivar --version`,
the stats JSON."""
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import bivar
from bivar.cli import main
from support import ROOT, SAMPLES

sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402


def test_pyproject_reads_the_package_version():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "bivar.__version__"}


def test_blender_manifest_gets_the_package_version(tmp_path):
    assert "version" not in tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert build_extension.package_version() == bivar.__version__
    folder = build_extension.assemble(tmp_path)
    manifest = tomllib.loads((folder / "blender_manifest.toml").read_text())
    assert manifest["version"] == bivar.__version__
    # The rest of the manifest is the repository's, unchanged.
    assert {k: v for k, v in manifest.items() if k != "version"} == \
        tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def test_extension_zip_is_named_with_the_version(tmp_path):
    assert build_extension.main(["--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.zip")) == [f"bivar-{bivar.__version__}.zip"]


def test_cli_version():
    bivar_script = Path(sys.executable).parent / "bivar"
    done = subprocess.run([str(bivar_script), "--version"], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (0, f"bivar {bivar.__version__}\n", "")


def test_stats_json_names_the_version(tmp_path):
    stats = tmp_path / "stats.json"
    assert main(["render", str(SAMPLES / "lox_post" / "post_tets.vtu"), "--tf", str(SAMPLES / "lox_tf.json"),
                 "--camera", str(SAMPLES / "lox_camera.json"), "--width", "8", "--height", "6",
                 "--backend", "cpu", "--out", str(tmp_path / "f.npy"), "--stats-json", str(stats)]) == 0
    assert json.loads(stats.read_text())["bivar_version"] == bivar.__version__
