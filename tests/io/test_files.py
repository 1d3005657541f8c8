"""`bivar.io.output` and `bivar.io.inputs`: outputs checked before the work and written whole or not at
all, inputs that are regular files of a sane size, named clearly otherwise.

CI runs as root, who may write into a read-only folder: a read-only folder is simulated by mocking
`os.access`, a full disk by a file-size limit (RLIMIT_FSIZE) in a child process or a failing write."""
from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from bivar.core.errors import MeshError, OutputError
from bivar.io import output
from bivar.io.inputs import check_input_file, read_input_bytes
from bivar.io.output import check_output, open_output, same_file, write_output

OLD = b"the good file that was there before\n" * 400   # 14 KB: past a 4 KB file-size limit


def leftovers(folder) -> list:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


# ----------------------------------------------------------------------------------------- outputs

def test_write_output_replaces_a_file_whole_and_keeps_its_permissions(tmp_path):
    target = tmp_path / "out.json"
    target.write_bytes(OLD)
    target.chmod(0o640)
    write_output(target, "new\n")
    assert target.read_bytes() == b"new\n"
    assert target.stat().st_mode & 0o777 == 0o640
    assert leftovers(tmp_path) == []


def test_a_writer_that_fails_midway_leaves_the_old_file_untouched(tmp_path):
    target = tmp_path / "out.npy"
    target.write_bytes(OLD)
    with pytest.raises(RuntimeError, match="the writer broke"):
        with open_output(target) as handle:
            handle.write(b"half of the new file")
            raise RuntimeError("the writer broke")
    assert target.read_bytes() == OLD and leftovers(tmp_path) == []


def test_a_failing_write_is_one_output_error_naming_file_and_reason(tmp_path, monkeypatch):
    target = tmp_path / "out.png"
    target.write_bytes(OLD)

    def full_disk(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(output.os, "fsync", full_disk)
    with pytest.raises(OutputError, match=r"out.png: not written \(No space left on device\); the file there "
                                          r"before is unchanged"):
        write_output(target, b"x" * 100_000, option="--out")
    assert target.read_bytes() == OLD and leftovers(tmp_path) == []


CHILD = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
from bivar.core.errors import OutputError
from bivar.io.output import write_output
try:
    write_output(sys.argv[1], b"n" * 100_000)
except OutputError as error:
    print(error)
    sys.exit(2)
"""


def test_a_file_size_limit_leaves_the_old_file_untouched(tmp_path):
    """A full disk or a quota, as a 4 KB file-size limit: the write fails past 4 KB, in a child process."""
    target = tmp_path / "big.npy"
    target.write_bytes(OLD)
    done = subprocess.run([sys.executable, "-c", CHILD, str(target)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "big.npy: not written (File too large)" in done.stdout
    assert target.read_bytes() == OLD and leftovers(tmp_path) == []


def test_writing_through_a_symbolic_link_replaces_its_target_and_keeps_the_link(tmp_path):
    real = tmp_path / "real.json"
    real.write_bytes(OLD)
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_output(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


@pytest.mark.parametrize("how", ["same name", "symlink", "hard link", "dotdot"])
def test_an_output_that_is_an_input_is_refused_by_any_name(tmp_path, how):
    mesh = tmp_path / "mesh.vtu"
    mesh.write_bytes(OLD)
    (tmp_path / "sub").mkdir()
    name = {"same name": mesh, "symlink": tmp_path / "link.vtu", "hard link": tmp_path / "hard.vtu",
            "dotdot": tmp_path / "sub" / ".." / "mesh.vtu"}[how]
    if how == "symlink":
        name.symlink_to(mesh)
    elif how == "hard link":
        os.link(mesh, name)
    with pytest.raises(OutputError, match="is the mesh.*give the output another name"):
        check_output(name, option="--out", inputs={"the mesh": mesh})
    assert mesh.read_bytes() == OLD
    assert same_file(name, mesh)


def test_check_output_refuses_before_the_work(tmp_path, monkeypatch):
    with pytest.raises(OutputError, match="folder .*nowhere does not exist"):
        check_output(tmp_path / "nowhere" / "x.npy", option="--out")
    with pytest.raises(OutputError, match=r"use a \.npy or \.png file name"):
        check_output(tmp_path / "x.jpg", option="--out", suffixes=(".npy", ".png"))
    (tmp_path / "dir.png").mkdir()
    with pytest.raises(OutputError, match="is a directory"):
        check_output(tmp_path / "dir.png")
    os.mkfifo(tmp_path / "pipe.png")
    with pytest.raises(OutputError, match="is a FIFO"):
        check_output(tmp_path / "pipe.png")
    with pytest.raises(OutputError, match="is a character device"):
        check_output("/dev/null")
    loop = tmp_path / "loop.png"
    loop.symlink_to(loop)
    with pytest.raises(OutputError, match="loop of symbolic links"):
        check_output(loop)
    # Read-only folder and read-only file: root may write into both, so os.access is asked and mocked.
    read_only = tmp_path / "ro"
    read_only.mkdir()
    (read_only / "old.png").write_bytes(OLD)
    real_access = os.access
    monkeypatch.setattr(output.os, "access", lambda p, mode: False if str(p).startswith(str(read_only))
                        else real_access(p, mode))
    with pytest.raises(OutputError, match="folder .*ro is not writable"):
        check_output(read_only / "new.png", option="--out")
    with pytest.raises(OutputError, match="old.png: the file is read-only"):
        check_output(read_only / "old.png", option="--out")
    assert check_output(tmp_path / "fine.png", suffixes=(".png",)) == (tmp_path / "fine.png").resolve()


def test_an_unwritable_folder_at_write_time_is_one_output_error(tmp_path, monkeypatch):
    real_open = os.open

    def refused(path, flags, mode=0o777):
        if str(path).endswith(".part"):
            raise PermissionError(13, "Permission denied")
        return real_open(path, flags, mode)
    monkeypatch.setattr(output.os, "open", refused)
    with pytest.raises(OutputError, match=r"cannot write into folder .* \(Permission denied\)"):
        write_output(tmp_path / "x.json", "{}")


# ------------------------------------------------------------------------------------------ inputs

def test_special_files_are_refused_without_being_opened(tmp_path):
    fifo = tmp_path / "mesh.vtu"
    os.mkfifo(fifo)   # opening it for reading would block until a writer came
    with pytest.raises(MeshError, match="is a FIFO .named pipe., not a regular file"):
        read_input_bytes(fifo, MeshError, "mesh file")
    with pytest.raises(MeshError, match="is a character device"):
        read_input_bytes("/dev/zero", MeshError, "mesh file")
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(tmp_path / "s.vtu"))
        with pytest.raises(MeshError, match="is a socket"):
            check_input_file(tmp_path / "s.vtu", MeshError, "mesh file")
    with pytest.raises(MeshError, match="is a directory"):
        check_input_file(tmp_path, MeshError, "mesh file")


def test_links_that_lead_nowhere_say_so(tmp_path):
    a, b = tmp_path / "a.vtu", tmp_path / "b.vtu"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(MeshError, match=r"a loop of symbolic links \(ELOOP\)"):
        check_input_file(a, MeshError, "mesh file")
    dangling = tmp_path / "d.vtu"
    dangling.symlink_to(tmp_path / "gone.vtu")
    with pytest.raises(MeshError, match="a symbolic link to .*gone.vtu, which does not exist"):
        check_input_file(dangling, MeshError, "mesh file")
    with pytest.raises(MeshError, match="mesh file not found"):
        check_input_file(tmp_path / "none.vtu", MeshError, "mesh file")


def test_the_size_limit_is_checked_from_stat_before_reading(tmp_path, monkeypatch):
    big = tmp_path / "big.json"
    big.write_bytes(b" " * 5000)
    monkeypatch.setattr(os, "read", lambda *a: pytest.fail("read before the size check"))
    with pytest.raises(MeshError, match="5,000 bytes, over the 4,096-byte limit of a camera file"):
        read_input_bytes(big, MeshError, "camera file", 4096)
