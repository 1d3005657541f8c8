"""Where the data folders (``lut/``, ``shaders/``) are, in the repository and in the built extension.

In the repository they sit beside the ``addon/`` package; in the extension
built by ``scripts/build_extension.py`` they are copied inside it. The same
rule as `bivar.shaderlib`: inside the package first, then next to it.
"""
from __future__ import annotations

import os
from pathlib import Path

from .core.errors import BivarError


def resource_dir(name: str) -> Path:
    """The folder ``name`` (``"lut"`` or ``"shaders"``) the package should use.

    ``$BIVAR_<NAME>_DIR`` (e.g. ``BIVAR_LUT_DIR``) overrides the search.

    Raises
    ------
    BivarError
        When neither place holds it.
    """
    env = os.environ.get(f"BIVAR_{name.upper()}_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent
    for candidate in (here / name, here.parent / name):
        if candidate.is_dir():
            return candidate
    raise BivarError(f"no {name}/ folder inside {here} or next to it; set BIVAR_{name.upper()}_DIR")
