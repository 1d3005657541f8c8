"""Every file bivar writes goes through here: checked before the work, written whole or not at all.

The command line (``render`` images and ``--stats-json``, ``histogram``,
``convert``, ``gallery``), the Python API (`bivar.io.images.save_image`,
`bivar.io.documents`' `save_camera` and `save_transfer_function`, `bivar.plots.histogram_figure`,
`bivar.io.write_vtu`) and the Blender add-on's own JSON export write files
with this module alone:

- `check_output`, before any work: the name's suffix is one the writer
  takes, the folder exists and is writable, the name is not a directory,
  a FIFO or a device, and it is not one of the command's inputs, compared
  by real path and by (device, inode), so that a symbolic link, a hard link
  or ``dir/../name`` to an input is caught too;
- `open_output` / `write_output`: the bytes go to a temporary file in the
  same folder, are flushed to disk (``fsync``) and renamed over the name
  (``os.replace``, atomic), so that a file that was there before is either
  replaced whole or left untouched, whatever the failure (a full disk, a
  quota, a file-size limit, an exception in the writer). On failure the
  temporary file is removed and an `OutputError` names the file and the
  reason.

A name that is a symbolic link is written through: the file it points to is
replaced and the link stays. stdlib only, like `bivar.io.inputs`.
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
from pathlib import Path

from ..core.errors import OutputError
from .inputs import special_kind

__all__ = ["check_output", "open_output", "write_output", "same_file", "OutputError"]


def _label(path, option: str) -> str:
    return f"{option} {path}" if option else str(path)


def real_target(path, option: str = "") -> Path:
    """The file `path` names once its symbolic links are followed (a missing file: its would-be path)."""
    text = os.fspath(path)
    if not text:
        raise OutputError(f"{option or 'output'}: an empty file name")
    try:
        os.stat(text)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputError(f"{_label(path, option)}: a loop of symbolic links (ELOOP)") from None
    except ValueError as exc:   # an embedded NUL byte
        raise OutputError(f"{_label(repr(text), option)}: not a usable file name ({exc})") from None
    return Path(os.path.realpath(text))


def same_file(a, b) -> bool:
    """Whether names `a` and `b` are one file: the same real path, or the same (device, inode) (a hard link)."""
    try:
        if os.path.realpath(a) == os.path.realpath(b):
            return True
        first, second = os.stat(a), os.stat(b)
    except (OSError, ValueError):
        return False
    return (first.st_dev, first.st_ino) == (second.st_dev, second.st_ino)


def check_output(path, *, option: str = "", suffixes=(), inputs=None) -> Path:
    """Refuse, before any work, an output name that cannot be written or would destroy an input.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    option : str
        How the user gave it (``"--out"``), to name it in messages.
    suffixes : tuple of str
        Endings the writer takes (``(".npy", ".png")``), lower case; empty: any.
    inputs : dict, optional
        ``{label: path}`` of the files the same command reads (or the other
        files it writes): the output must be none of them.

    Returns
    -------
    Path
        The real file to write (symbolic links followed).

    Raises
    ------
    OutputError
        One line naming the file and the reason.
    """
    label = _label(path, option)
    if suffixes and Path(os.fspath(path)).suffix.lower() not in suffixes:
        raise OutputError(f"{label}: use a {' or '.join(suffixes)} file name")
    target = real_target(path, option)
    for name, other in (inputs or {}).items():
        if other is not None and same_file(target, other):
            shown = "" if os.fspath(other) == os.fspath(path) else f" ({other})"
            raise OutputError(f"{label}: is {name}{shown}, which writing it would destroy: "
                              "give the output another name")
    try:
        info = os.stat(target)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OutputError(f"{label}: cannot check the file ({exc.strerror or exc})") from None
    if info is not None:
        kind = special_kind(info.st_mode)
        if kind is not None:
            raise OutputError(f"{label}: is {kind}; bivar writes regular files only")
        if not os.access(target, os.W_OK):
            raise OutputError(f"{label}: the file is read-only")
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(f"{label}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{label}: folder {folder} is not writable")
    return target


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


@contextlib.contextmanager
def open_output(path, *, option: str = ""):
    """A binary file handle whose bytes replace `path` atomically when the ``with`` block ends.

    The handle writes a temporary file next to `path`; after the block it is
    flushed, fsynced and renamed over `path` (an existing file keeps its
    permissions). If the block or the write fails, the temporary file is
    removed and `path` is as it was; an `OSError` becomes an `OutputError`.
    """
    label = _label(path, option)
    target = real_target(path, option)
    try:
        before = os.stat(target)
    except OSError:
        before = None
    kept = "the file there before is unchanged" if before is not None else "nothing was written"
    temporary = target.with_name(f".{target.name}.{secrets.token_hex(4)}.part")
    try:
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
    except OSError as exc:
        raise OutputError(f"{label}: cannot write into folder {target.parent} ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        if before is not None:
            os.chmod(temporary, stat.S_IMODE(before.st_mode))
        os.replace(temporary, target)
    except OSError as exc:
        _remove(temporary)
        # numpy reports a short write without an errno ("16384 requested and 992 written").
        reason = exc.strerror or f"{exc}: a full disk, a quota or a file-size limit"
        raise OutputError(f"{label}: not written ({reason}); {kept}") from None
    except BaseException:
        _remove(temporary)
        raise
    # The rename itself reaches the disk with the folder's entry.
    with contextlib.suppress(OSError):
        folder = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)


def write_output(path, data, *, option: str = "") -> None:
    """Write `data` (bytes, or str as UTF-8) to `path` atomically (`open_output`)."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with open_output(path, option=option) as handle:
        handle.write(payload)


#: A run of ``#`` in an output name: where a frame (or step) number goes.
NUMBER_RUN = re.compile(r"#+")


def frame_path(pattern: Path, frame: int) -> Path:
    """``pattern`` with the last run of ``#`` in its file name replaced by ``frame``.

    The run's length is the zero-padded width (``frame_####.png``, 7 gives
    ``frame_0007.png``); a wider number is written in full, as printf and
    Blender do. Without a ``#`` the name is returned as it is.
    """
    pattern = Path(pattern)
    runs = list(NUMBER_RUN.finditer(pattern.name))
    if not runs:
        return pattern
    run = runs[-1]
    name = pattern.name
    return pattern.with_name(f"{name[:run.start()]}{frame:0{len(run.group())}d}{name[run.end():]}")
