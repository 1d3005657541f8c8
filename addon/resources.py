"""Where the package's data folders (``lut/``, ``shaders/``, ``presets/``) are.

They live inside the package (``addon/lut/`` and ``addon/shaders/`` in the
repository), so one rule serves a checkout, an installed wheel and the Blender
extension: :func:`importlib.resources.files` of this package. The
``BIVAR_<NAME>_DIR`` variables point elsewhere, for development.
"""
from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from .core.errors import BivarError

#: The folders the package reads at run time, and the variable that overrides each.
RESOURCE_ENV = {"lut": "BIVAR_LUT_DIR", "shaders": "BIVAR_SHADER_DIR", "presets": "BIVAR_PRESET_DIR"}


def resource_dir(name: str) -> Path:
    """The folder ``name`` (``"lut"``, ``"shaders"`` or ``"presets"``) the package should use.

    ``$BIVAR_LUT_DIR`` / ``$BIVAR_SHADER_DIR`` / ``$BIVAR_PRESET_DIR`` override the package's own folder.

    Raises
    ------
    BivarError
        When the folder is missing (a broken install, or a zipped package,
        which the GL backends cannot read files from).
    """
    variable = RESOURCE_ENV[name]
    env = os.environ.get(variable)
    if env:
        return Path(env)
    folder = files(__package__) / name
    # A package installed as plain files gives a pathlib.Path; anything else
    # (a zip import) has no folder the loaders could open.
    if not isinstance(folder, Path) or not folder.is_dir():
        raise BivarError(f"the {__package__} package has no {name}/ folder ({folder}); reinstall it "
                         f"(pip install bivar) or set {variable}")
    return folder
