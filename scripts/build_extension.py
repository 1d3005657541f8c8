#!/usr/bin/env python3
"""Assemble the Blender extension folder and build its .zip.

    python scripts/build_extension.py                 # -> build/extension/bivar/ and build/extension/bivar-<version>.zip
    python scripts/build_extension.py --out DIR --no-zip

The extension's Python package root is the repository's ``addon/`` package
(imported by Blender as ``bl_ext.<repository>.bivar``), next to the manifest.
Of its data folders only what the package reads goes in: ``shaders/`` and the
``lut/`` tables, not the table generators (the same files as the wheel's
package data, pyproject.toml's ``[tool.setuptools.package-data]``). The zip is built and then
validated with ``blender_ext.py`` from the bpy wheel (stdlib only, no Blender
binary needed); ``--blender-ext PATH`` names another copy of that script.

Only numpy ships inside Blender: the script refuses to build when a module of
the add-on imports pyvista, vtk, matplotlib, scipy or moderngl at module level.
"""
from __future__ import annotations

import argparse
import ast
import importlib.util
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Modules Blender does not bundle; the add-on may import them only inside functions.
FORBIDDEN = {"pyvista", "vtk", "vtkmodules", "matplotlib", "scipy", "moderngl", "meshio", "mpmath"}


def package_data() -> dict:
    """`{folder: (pattern, ...)}`: the data files inside addon/ that the package reads, from
    pyproject.toml's ``[tool.setuptools.package-data]`` (the wheel's list, so both carry the same)."""
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["bivar"]
    folders: dict = {}
    for entry in listed:
        folder, pattern = entry.split("/", 1)
        folders.setdefault(folder, []).append(pattern)
    return {folder: tuple(patterns) for folder, patterns in folders.items()}


#: The data folders inside addon/ and the files of each that the package reads.
DATA_DIRS = package_data()
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", ".*")


def skip_with_data(folder, names):
    """`SKIP`, and the data folders, copied file by file after."""
    skipped = SKIP(folder, names)
    if Path(folder).resolve() == (ROOT / "addon").resolve():
        skipped |= set(DATA_DIRS) & set(names)
    return skipped


def package_version() -> str:
    """``bivar.__version__``, read from addon/__init__.py without importing it."""
    tree = ast.parse((ROOT / "addon" / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == ["__version__"]:
            return ast.literal_eval(node.value)
    raise SystemExit("build_extension: addon/__init__.py defines no __version__")


def manifest_text() -> str:
    """blender_manifest.toml with ``version = bivar.__version__`` after its ``id`` line."""
    text = (ROOT / "blender_manifest.toml").read_text()
    if "version" in tomllib.loads(text):
        raise SystemExit("build_extension: blender_manifest.toml must not set version (it is bivar.__version__)")
    lines = text.splitlines(keepends=True)
    at = next(i for i, line in enumerate(lines) if line.startswith("id ="))
    lines.insert(at + 1, f'version = "{package_version()}"\n')
    return "".join(lines)


def find_blender_ext() -> Path:
    """``blender_ext.py`` of the installed bpy wheel."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("build_extension: bpy is not installed here; pass --blender-ext PATH "
                         "(addons_core/bl_pkg/cli/blender_ext.py of a Blender 4.2+)")
    base = Path(list(spec.submodule_search_locations)[0])
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit(f"build_extension: no blender_ext.py under {base}")
    return found[-1]


def module_level_imports(path: Path) -> set:
    """Top-level module names imported at module level (not inside functions)."""
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    body = list(tree.body)
    while body:
        node = body.pop(0)
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
        elif isinstance(node, (ast.If, ast.Try, ast.With)):  # imports under if/try still run
            for field in ("body", "orelse", "finalbody", "handlers"):
                for item in getattr(node, field, []) or []:
                    body.extend(item.body if isinstance(item, ast.ExceptHandler) else [item])
    return names


def check_imports(package: Path) -> list:
    """`(file, module)` for every forbidden module-level import under `package`."""
    bad = []
    for path in sorted(package.rglob("*.py")):
        if path.relative_to(package).parts[0] in DATA_DIRS:  # tools, not shipped
            continue
        for name in sorted(module_level_imports(path) & FORBIDDEN):
            bad.append((path.relative_to(package), name))
    return bad


def assemble(out: Path) -> Path:
    """Copy manifest, package and data into ``out/bivar``; return that folder."""
    text = manifest_text()
    target = out / tomllib.loads(text)["id"]
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(ROOT / "addon", target, ignore=skip_with_data)
    (target / "blender_manifest.toml").write_text(text)
    for name, patterns in DATA_DIRS.items():
        (target / name).mkdir()
        for pattern in patterns:
            for f in sorted((ROOT / "addon" / name).glob(pattern)):
                shutil.copy2(f, target / name / f.name)
    return target


def run_blender_ext(tool: Path, *args) -> None:
    result = subprocess.run([sys.executable, str(tool), *args], capture_output=True, text=True)
    if result.returncode:
        raise SystemExit(f"build_extension: blender_ext {args[0]} failed:\n{result.stdout}{result.stderr}")
    print(result.stdout.strip())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "extension",
                        help="output folder (default build/extension)")
    parser.add_argument("--no-zip", action="store_true", help="assemble the folder only")
    parser.add_argument("--blender-ext", type=Path, help="path of blender_ext.py")
    args = parser.parse_args(argv)
    bad = check_imports(ROOT / "addon")
    if bad:
        lines = "\n".join(f"  addon/{f}: imports {m} at module level" for f, m in bad)
        raise SystemExit(f"build_extension: Blender bundles only numpy:\n{lines}")
    args.out.mkdir(parents=True, exist_ok=True)
    folder = assemble(args.out)
    print(f"assembled {folder}")
    if args.no_zip:
        return 0
    tool = args.blender_ext or find_blender_ext()
    manifest = tomllib.loads((folder / "blender_manifest.toml").read_text())
    zip_path = args.out / f"{manifest['id']}-{manifest['version']}.zip"
    if zip_path.exists():
        zip_path.unlink()
    run_blender_ext(tool, "build", "--source-dir", str(folder), "--output-filepath", str(zip_path))
    run_blender_ext(tool, "validate", str(zip_path))
    print(f"built {zip_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
