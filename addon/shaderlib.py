"""Assemble GLSL sources from the package's ``shaders/`` files (no GL needed).

The integration math lives once, in ``shaders/*.glsl`` (``addon/shaders/``); each GPU backend
(moderngl here, Blender's ``gpu`` module later) turns those files into a
program source with :func:`assemble`:

- ``#include "name.glsl"`` lines are replaced by the named file (searched in
  the shader folder), each file at most once per program (``#pragma once``
  semantics); a missing file is a :class:`ShaderError`, never silent.
- The backend's preamble comes first (``#version`` and ``#define`` lines), and
  every switch between files is marked with ``#line N FILE_NUMBER``, where
  ``N = FILE_NUMBER * 100000 + LINE`` (Mesa reports the line of a ``#line``
  but not its file number), so that compiler messages can be traced to the
  line of the file: :meth:`ShaderSource.explain` turns them into
  ``name.glsl:LINE``.
- Variants (widget types, emission model, mode, shading) are ``#define``\\ s;
  the files never declare uniforms, samplers or varyings: the interface is
  declared once in `bivar.plan.interface`, from which the moderngl backend
  generates ``declarations`` text and the Blender backend a
  ``GPUShaderCreateInfo``.

Examples
--------
>>> src = assemble("pt.frag", defines={"N_WIDGETS": 1}, preamble="#version 330")  # doctest: +SKIP
>>> src.text.splitlines()[0]                                                     # doctest: +SKIP
'#version 330'
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .core.errors import BivarError

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')


# #line numbers are FILE * _LINE_BASE + LINE: Mesa reports the line of a
# #line directive but not its source-string number, so the file is encoded in
# the line as well; ShaderSource.explain decodes both forms.
_LINE_BASE = 100000


class ShaderError(BivarError):
    """A shader file that is missing, or a program that fails to compile."""


def shader_dir() -> Path:
    """Folder holding the GLSL files: the package's ``shaders/`` (``addon/shaders/``
    in the repository), or ``$BIVAR_SHADER_DIR`` if set."""
    from .resources import resource_dir

    try:
        return resource_dir("shaders")
    except BivarError as exc:
        raise ShaderError(str(exc)) from None


_CACHE: dict = {}


def read_shader(name: str, folder: Path | None = None) -> str:
    """Text of one shader file (cached by path and modification time)."""
    folder = Path(folder) if folder is not None else shader_dir()
    path = folder / name
    try:
        stat = path.stat()
    except OSError:
        raise ShaderError(f"shader file {name!r} not found in {folder}") from None
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _CACHE:
        _CACHE[key] = path.read_text(encoding="utf-8")
    return _CACHE[key]


@dataclass
class ShaderSource:
    """An assembled program source and the files that went into it."""

    text: str
    files: list = field(default_factory=list)  # index = the FILE_NUMBER of #line

    def explain(self, log: str) -> str:
        """Rewrite the ``FILE:LINE(COL)`` (Mesa) / ``FILE(LINE)`` (NVIDIA) of a log as ``name.glsl:LINE``."""
        def where(number: str, line: str) -> str:
            k, line = int(number), int(line)
            if line >= _LINE_BASE:
                k, line = divmod(line, _LINE_BASE)
            name = self.files[k] if 0 <= k < len(self.files) else f"file {k}"
            return f"{name}:{line}"

        log = re.sub(r"(?m)^(\d+):(\d+)\((\d+)\)", lambda m: f"{where(m.group(1), m.group(2))}:{m.group(3)}", log)
        return re.sub(r"(?m)^(\d+)\((\d+)\)", lambda m: where(m.group(1), m.group(2)), log)


def format_define(name: str, value) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ShaderError(f"invalid define name {name!r}")
    if value is True or value is None:
        return f"#define {name}"
    if value is False:
        return ""
    if isinstance(value, float):
        return f"#define {name} {value!r}"
    if isinstance(value, (list, tuple)):
        return f"#define {name} {', '.join(str(v) for v in value)}"
    return f"#define {name} {value}"


def assemble(name: str, *, defines: dict | None = None, preamble: str = "", declarations: str = "",
             folder: Path | None = None) -> ShaderSource:
    """Assemble ``name`` with its includes resolved, after ``preamble`` and ``defines``.

    Parameters
    ----------
    name : str
        Top-level file in the shader folder (``pt.vert``, ``pt.frag``, ...).
    defines : dict
        ``{NAME: value}``; ``True``/``None`` defines the name without a value,
        ``False`` leaves it out, lists become comma-separated values.
    preamble : str
        The backend's first lines, normally ``#version ...``.
    declarations : str
        The backend's interface declarations, after the defines.
    folder : Path, optional
        Shader folder (default :func:`shader_dir`).

    Raises
    ------
    ShaderError
        A missing file, or an include cycle.
    """
    folder = Path(folder) if folder is not None else shader_dir()
    files: list = ["<preamble>"]
    out: list = []
    if preamble:
        out.extend(preamble.rstrip("\n").splitlines())
    for key, value in (defines or {}).items():
        line = format_define(key, value)
        if line:
            out.append(line)
    if declarations:
        out.extend(declarations.rstrip("\n").splitlines())
    included: set = set()

    def emit(fname: str, stack: tuple):
        if fname in stack:
            raise ShaderError(f"include cycle: {' -> '.join(stack + (fname,))}")
        text = read_shader(fname, folder)
        number = len(files)
        files.append(fname)
        included.add(fname)
        out.append(f"#line {_LINE_BASE * number + 1} {number}")
        for lineno, line in enumerate(text.splitlines(), start=1):
            match = _INCLUDE.match(line)
            if match:
                child = match.group(1)
                if child not in included:
                    try:
                        emit(child, stack + (fname,))
                    except ShaderError as error:
                        if "not found" in str(error) and child in str(error) and f"(from {fname}" not in str(error):
                            raise ShaderError(f"{error} (from {fname}:{lineno})") from None
                        raise
                    out.append(f"#line {_LINE_BASE * number + lineno + 1} {number}")
                else:
                    out.append("")
            else:
                out.append(line)

    emit(name, ())
    return ShaderSource("\n".join(out) + "\n", files)
