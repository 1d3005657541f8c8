"""Render farms (issue 20): a .blend with a bivar volume renders the same frames bit for bit from
any working folder and in any folder it is copied to (the volume is inside the file, the output path
'//'-relative), and frames rendered in chunks by separate processes (-s FIRST -e LAST -a, a farm's
split) equal one -a run;
each process exits with status 0 (run_session checks it)."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from harness import run_session
from support import SAMPLES


@pytest.fixture(scope="module")
def farm(built, blender, tmp_path_factory):
    base = tmp_path_factory.mktemp(f"farm{blender}")
    made, user, elsewhere = base / "made_here", base / "user", base / "some_working_folder"
    for path in (made, user, elsewhere):
        path.mkdir()
    # The inputs are gone once the .blend is saved: the volume and its transfer function are inside it.
    inputs = base / "inputs"
    (inputs / "lox_post").mkdir(parents=True)
    shutil.copy(SAMPLES / "lox_post" / "post_tets.vtu", inputs / "lox_post")
    shutil.copy(SAMPLES / "lox_tf.json", inputs)
    run_session("session_farm.py", "make", built, inputs, made, user=user, blender=blender)
    shutil.rmtree(inputs)
    # The whole animation where it was made, from the folder it was saved in.
    run_session("session_farm.py", "render", made / "farm.blend", 1, 3, user=user, blender=blender, cwd=made)
    # A farm: the file copied to another machine's folder, the frames in chunks (the last first), each
    # chunk a process run from elsewhere.
    worker = base / "farm_worker" / "job"
    worker.mkdir(parents=True)
    shutil.copy(made / "farm.blend", worker / "farm.blend")
    for first, last in ((3, 3), (1, 2)):
        run_session("session_farm.py", "render", worker / "farm.blend", first, last, user=user, blender=blender,
                    cwd=elsewhere)
    return base, made, worker, elsewhere


def test_the_blend_needs_no_path_of_the_machine_it_was_made_on(farm):
    """The output path is '//'-relative and the folder it was saved in is nowhere in the file. The one
    absolute path is the volume's import source (Object > bivar > Source file), which only "change the
    scalar" reads: it was deleted before the renders, which did not need it."""
    base, made, _, _ = farm
    data = (made / "farm.blend").read_bytes()
    assert b"//frames/f_####" in data and str(made).encode() not in data
    source = json.loads((made / "session_farm_make.json").read_text())["source"]
    assert source == str(base / "inputs" / "lox_post" / "post_tets.vtu")
    assert data.count(str(base).encode()) == data.count(source.encode())


def test_frames_split_over_processes_and_folders_equal_one_animation_run(farm):
    _, made, worker, elsewhere = farm
    frames = {}
    for frame in (1, 2, 3):
        whole, split = made / "frames" / f"f_{frame:04d}", worker / "frames" / f"f_{frame:04d}"
        # '//' is the .blend's folder, not the working folder.
        assert whole.with_suffix(".exr").exists() and split.with_suffix(".exr").exists()
        frames[frame] = np.load(whole.with_suffix(".npy"))
        assert np.load(split.with_suffix(".npy")).tobytes() == frames[frame].tobytes(), f"frame {frame}"
    assert not list(elsewhere.iterdir())                   # nothing written to the working folder
    assert frames[1][..., 3].max() > 0.05
    assert np.abs(frames[1] - frames[3]).max() > 1e-3      # the keyframed turn shows
    report = json.loads((worker / "session_farm_render_1_2.json").read_text())
    assert report["cwd"] == str(elsewhere) and report["engine"] == "BIVAR"
