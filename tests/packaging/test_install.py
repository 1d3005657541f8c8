"""The real install: wheel and sdist from `python -m build`, installed into clean venvs outside the checkout.

Each venv is made with `python -m venv` (no system site-packages, no editable install); pip brings
its dependencies from the package index (or pip's cache). The commands run from an empty folder
with no ``BIVAR_*`` variables, so the package finds its shaders and tables inside itself or not at
all. Images are compared byte for byte with the checkout's own: same machine, same numerics
(Python 3.13 with numpy 2 included: the core and both backends give the same bits).
"""
import fnmatch
import os
import re
import shlex
import shutil
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest

import bivar
from support import ROOT

VERSION = bivar.__version__
PACKAGE_DATA = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["bivar"]
#: The Python versions a clean install is checked on (pyproject.toml's classifiers give the range).
PYTHONS = ("3.11", "3.13")
#: Size of the core-only CPU render (the exact reference of the whole picture takes minutes).
CPU_SIZE = ("--width", "48", "--height", "36")


def find_python(version: str) -> str:
    """The Python X.Y interpreter: on PATH, else under pyenv (as scripts/setup.sh looks; a pyenv
    shim on PATH may name a version it does not select, so each candidate is asked)."""
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))
    candidates = [shutil.which(f"python{version}"), *sorted(map(str, pyenv.glob(f"versions/{version}*/bin/python{version}")),
                                                             reverse=True)]
    for candidate in filter(None, candidates):
        probe = subprocess.run([candidate, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                               capture_output=True, text=True)
        if probe.returncode == 0 and probe.stdout.strip() == version:
            return candidate
    raise AssertionError(f"Python {version} is needed for the install check; none on PATH or under pyenv")


def clean_env() -> dict:
    """This process's environment less every BIVAR_* variable and anything that points Python elsewhere."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith("BIVAR_") and k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}


def run(args, cwd, timeout=600):
    done = subprocess.run([str(a) for a in args], cwd=cwd, env=clean_env(), capture_output=True, text=True,
                          timeout=timeout)
    assert done.returncode == 0, f"{args} exited {done.returncode}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


def readme_render_args() -> list:
    """The arguments of the README's first `bivar render` (its first picture), with the paths made absolute."""
    text = (ROOT / "README.md").read_text()
    match = re.search(r"\.venv/bin/bivar render ([^\n&|;]+)", text)
    assert match, "README.md lost its first `.venv/bin/bivar render` command"
    args = shlex.split(match.group(1))
    out = args.index("--out")
    del args[out:out + 2]
    return [str(ROOT / a) if (ROOT / a).is_file() else a for a in args]


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    """`python -m build`: the sdist, then the wheel built from that sdist (so the sdist must be complete)."""
    out = tmp_path_factory.mktemp("dist")
    run([sys.executable, "-m", "build", "--outdir", out, ROOT], cwd=out)
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert [p.name for p in wheels] == [f"bivar-{VERSION}-py3-none-any.whl"]
    assert [p.name for p in sdists] == [f"bivar-{VERSION}.tar.gz"]
    return wheels[0], sdists[0]


def shipped_data() -> list:
    """The files of addon/ that pyproject.toml's package-data names, relative to addon/."""
    return sorted(str(p.relative_to(ROOT / "addon")) for p in (ROOT / "addon").rglob("*")
                  if p.is_file() and any(fnmatch.fnmatch(str(p.relative_to(ROOT / "addon")), pat)
                                         for pat in PACKAGE_DATA))


def test_wheel_and_sdist_carry_shaders_tables_and_licence(dist):
    wheel, sdist = dist
    data = shipped_data()
    assert {"shaders/integrate.glsl", "shaders/pt.frag", "lut/ramp.npy", "lut/tables.json",
            "presets/soft_shells.json"} <= set(data)
    # Everything in shaders/ and presets/ and all but the generators in lut/ is read at run time: a
    # file of a new kind there needs its pattern in pyproject.toml's package-data.
    runtime = sorted(str(p.relative_to(ROOT / "addon")) for folder in ("shaders", "lut", "presets")
                     for p in (ROOT / "addon" / folder).iterdir() if p.is_file() and p.suffix != ".py")
    assert data == runtime, f"not in package-data: {sorted(set(runtime) - set(data))}"
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"bivar/{name}" for name in data} <= names
    # The generators of the tables are tools of the checkout, not the package.
    assert not {"bivar/lut/generate.py", "bivar/lut/fit_special.py"} & names
    info = f"bivar-{VERSION}.dist-info"
    assert f"{info}/licenses/LICENSE" in names
    metadata = zipfile.ZipFile(wheel).read(f"{info}/METADATA").decode()
    assert f"\nVersion: {VERSION}\n" in metadata and "\nLicense-Expression: GPL-3.0-or-later\n" in metadata
    assert "\nRequires-Python: >=3.11\n" in metadata
    # The core's only dependency; everything else comes with an extra.
    assert [line for line in metadata.splitlines() if line.startswith("Requires-Dist:") and "extra ==" not in line] \
        == ["Requires-Dist: numpy>=1.26"]
    members = set(tarfile.open(sdist).getnames())
    assert {f"bivar-{VERSION}/addon/{name}" for name in data} <= members
    assert f"bivar-{VERSION}/LICENSE" in members


def make_venv(python: str, where: Path, requirement: str) -> Path:
    """A clean venv at `where` with `requirement` installed; its bin/ folder."""
    run([python, "-m", "venv", where], cwd=where.parent)
    run([where / "bin" / "python", "-m", "pip", "install", "--quiet", "--disable-pip-version-check", requirement],
        cwd=where.parent)
    return where / "bin"


@pytest.fixture(scope="module")
def checkout_images(tmp_path_factory):
    """The README picture (gl) and its small CPU version, rendered by the checkout's editable install."""
    out = tmp_path_factory.mktemp("checkout")
    bivar_script = Path(sys.executable).parent / "bivar"
    run([bivar_script, "render", *readme_render_args(), "--out", out / "gl.png"], cwd=out)
    run([bivar_script, "render", *readme_render_args(), *CPU_SIZE, "--backend", "cpu", "--out", out / "cpu.png"],
        cwd=out)
    return {"gl": (out / "gl.png").read_bytes(), "cpu": (out / "cpu.png").read_bytes()}


def installed_where(bin_dir: Path, cwd: Path) -> Path:
    done = run([bin_dir / "python", "-c", "import bivar, sys; print(bivar.__file__); print(sys.prefix)"], cwd=cwd)
    package, prefix = map(Path, done.stdout.split())
    assert package.is_relative_to(prefix) and not package.is_relative_to(ROOT), package
    return package.parent


@pytest.mark.parametrize("python", PYTHONS)
def test_clean_install_with_gl_renders_the_readme_picture(dist, checkout_images, python, tmp_path):
    wheel, _ = dist
    bin_dir = make_venv(find_python(python), tmp_path / "venv", f"{wheel}[gl]")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert (installed_where(bin_dir, empty) / "shaders" / "integrate.glsl").is_file()
    assert run([bin_dir / "bivar", "--version"], cwd=empty).stdout == f"bivar {VERSION}\n"
    doctor = run([bin_dir / "bivar", "doctor", "--no-blender"], cwd=empty)
    assert "llvmpipe" in doctor.stdout or "renderer" in doctor.stdout.lower(), doctor.stdout
    run([bin_dir / "bivar", "render", *readme_render_args(), "--out", "picture.png"], cwd=empty)
    assert (empty / "picture.png").read_bytes() == checkout_images["gl"], \
        f"Python {python}: the installed package's README picture differs from the checkout's"
    assert sorted(p.name for p in empty.iterdir()) == ["picture.png"]


@pytest.mark.parametrize("python", PYTHONS)
def test_core_only_install_renders_on_the_cpu(dist, checkout_images, python, tmp_path):
    wheel, _ = dist
    bin_dir = make_venv(find_python(python), tmp_path / "venv", str(wheel))
    empty = tmp_path / "empty"
    empty.mkdir()
    modules = run([bin_dir / "python", "-c", "import importlib.util as u; "
                   "print(*[m for m in ('numpy', 'moderngl', 'pyvista', 'vtk', 'meshio', 'matplotlib') "
                   "if u.find_spec(m)])"], cwd=empty)
    assert modules.stdout.split() == ["numpy"]
    run([bin_dir / "bivar", "render", *readme_render_args(), *CPU_SIZE, "--backend", "cpu", "--out", "small.png"],
        cwd=empty)
    assert (empty / "small.png").read_bytes() == checkout_images["cpu"], \
        f"Python {python}: the core-only CPU render differs from the checkout's"
    # Each front end without its extra: one error line naming the install, nothing written.
    (empty / "polydata.vtp").write_text('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1"><PolyData>'
                                        '<Piece NumberOfPoints="0" NumberOfPolys="0"/></PolyData></VTKFile>\n')
    lox = [str(ROOT / "samples" / "lox_post" / "post_tets.vtu"), "--tf", str(ROOT / "samples" / "lox_tf.json")]
    for args, extra in ((["render", *readme_render_args(), "--out", "gl.png"], "gl"),
                        (["histogram", *lox, "--out", "histogram.png"], "plot"),
                        (["info", "polydata.vtp"], "vtk")):
        done = subprocess.run([bin_dir / "bivar", *args], cwd=empty, env=clean_env(), capture_output=True,
                              text=True, timeout=300)
        errors = [line for line in done.stderr.splitlines() if line.startswith("bivar: error:")]
        assert done.returncode == 2 and len(errors) == 1 and f"pip install 'bivar[{extra}]'" in errors[0], \
            done.stderr
    assert sorted(p.name for p in empty.iterdir()) == ["polydata.vtp", "small.png"]
    doctor = run([bin_dir / "bivar", "doctor", "--no-blender"], cwd=empty)
    assert "pip install 'bivar[gl]'" in doctor.stdout, doctor.stdout
