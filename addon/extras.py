"""The optional front ends and the pip extra that brings each.

The core (data model, exact CPU reference, tables, native readers, the CLI on
the CPU backend) needs numpy only; the rest come with pyproject.toml's extras.
A front end whose module is missing stops with one line naming the install.
"""
from __future__ import annotations

import importlib

from .core.errors import BivarError

#: Optional module -> the extra of pyproject.toml's [project.optional-dependencies] that installs it.
EXTRA_OF = {"moderngl": "gl", "pyvista": "vtk", "vtk": "vtk", "meshio": "vtk", "matplotlib": "plot", "PIL": "plot"}

# Frame- and brick-parallel rendering (bivar.parallel) on Dask.
EXTRA_OF.update({"distributed": "dask", "dask": "dask"})


class MissingExtraError(BivarError):
    """An optional dependency of the front end asked for is not installed."""


def install_hint(module: str) -> str:
    """The command that brings `module`, e.g. ``pip install 'bivar[gl]'``."""
    return f"pip install 'bivar[{EXTRA_OF[module]}]'"


def require(module: str, purpose: str):
    """Import `module` for `purpose` (e.g. "the gl backend"), or raise `MissingExtraError` naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise MissingExtraError(f"{purpose} needs {module}, which is not installed ({error}); "
                                f"{install_hint(module)}") from None
