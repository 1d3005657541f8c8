"""Input files are regular files, checked by `os.stat` before anything opens them.

Every reader (meshes, PLOT3D, transfer functions, cameras, reference images,
the VTK child process, the pieces of a collection) asks `check_input_file`
first, so that:

- a FIFO, a socket or a device is refused with one line, never opened (a
  FIFO blocks ``open()`` until someone writes to it; ``/dev/zero`` reads
  forever);
- a file larger than its format allows is refused from its size, before a
  byte is read;
- a symbolic-link loop says so (``ELOOP``) instead of "file not found", and
  a link to a missing file names both.

`read_input_bytes` then opens with ``O_NONBLOCK`` and checks the open file
again with ``fstat``, so that a file swapped for a FIFO between the two
steps still cannot hang the reader. stdlib only: the numpy-only core and the
Blender add-on use it.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["check_input_file", "read_input_bytes", "file_identity", "special_kind"]

_SPECIAL_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                  (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"))


def special_kind(mode: int) -> str | None:
    """What a non-regular, non-directory file is ("a FIFO (named pipe)", ...), or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    for test, name in _SPECIAL_KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _stat_error(path: Path, exc: OSError, what: str) -> str:
    """One line for an `os.stat` failure of an input: missing, a loop of links, a dangling link, ..."""
    if exc.errno == errno.ELOOP:
        return f"{path}: a loop of symbolic links (ELOOP), not a {what}"
    if exc.errno == errno.ENOENT:
        if os.path.islink(path):
            return f"{path}: a symbolic link to {os.readlink(path)}, which does not exist"
        return f"{path}: {what} not found"
    if exc.errno == errno.ENAMETOOLONG:
        return f"{path}: the file name is too long"
    return f"{path}: cannot read the {what} ({exc.strerror or exc})"


def check_input_file(path, error: type, what: str = "file", max_bytes: int | None = None,
                     limit_reason: str = "") -> os.stat_result:
    """`os.stat` of an input `path` that is a regular file of at most `max_bytes`; else ``error(one line)``.

    ``what`` names the file in messages ("mesh file", "transfer function");
    ``limit_reason`` says where `max_bytes` comes from ("the memory free now").
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except OSError as exc:
        raise error(_stat_error(path, exc, what)) from None
    except ValueError as exc:   # an embedded NUL byte
        raise error(f"{path!r}: not a usable file name ({exc})") from None
    kind = special_kind(info.st_mode)
    if kind == "a directory":
        raise error(f"{path}: is a directory, not a {what}")
    if kind is not None:
        raise error(f"{path}: is {kind}, not a regular file: give the {what} itself")
    if max_bytes is not None and info.st_size > max_bytes:
        reason = f" ({limit_reason})" if limit_reason else ""
        raise error(f"{path}: {info.st_size:,} bytes, over the {max_bytes:,}-byte limit of a {what}{reason}")
    return info


def read_input_bytes(path, error: type, what: str = "file", max_bytes: int | None = None,
                     limit_reason: str = "", count: int | None = None) -> bytes:
    """The bytes of input `path` (the first `count` of them if given), after `check_input_file`.

    The file is opened without blocking and checked again on the open
    descriptor, so a FIFO put in its place after the check is refused too.
    """
    path = Path(path)
    check_input_file(path, error, what, max_bytes, limit_reason)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(_stat_error(path, exc, what)) from None
    try:
        info = os.fstat(fd)
        kind = special_kind(info.st_mode)
        if kind is not None:
            raise error(f"{path}: is {kind}, not a regular file: give the {what} itself")
        if max_bytes is not None and info.st_size > max_bytes:
            raise error(f"{path}: {info.st_size:,} bytes, over the {max_bytes:,}-byte limit of a {what}")
        # At most one byte past the limit: a file that grows while it is read is still caught.
        limit = -1 if max_bytes is None else max_bytes + 1
        if count is not None:
            limit = count if limit < 0 else min(count, limit)
        with os.fdopen(fd, "rb", closefd=True) as handle:
            fd = -1
            data = handle.read(limit)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if count is None and max_bytes is not None and len(data) > max_bytes:
        raise error(f"{path}: over the {max_bytes:,}-byte limit of a {what} (it grew while being read)")
    return data


def file_identity(path) -> tuple | None:
    """``(st_dev, st_ino)`` of the file `path` names after following links, or None if there is none.

    Two names with the same identity are one file: a symbolic link, a hard
    link, ``a/../b``.
    """
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def mesh_file_limit() -> int:
    """The largest mesh file a reader takes: it is read whole, so at most `bivar.core.limits.memory_limit`."""
    from ..core.limits import memory_limit
    return memory_limit()


#: Why a mesh file has that limit, for the message.
MESH_LIMIT_REASON = "a mesh file is read whole: at most half the memory free now"


def read_mesh_bytes(path, what: str = "mesh file") -> bytes:
    """`read_input_bytes` of a mesh file (a `MeshError` naming it), limited to `mesh_file_limit`."""
    from ..core.errors import MeshError
    return read_input_bytes(path, MeshError, what, mesh_file_limit(), MESH_LIMIT_REASON)
