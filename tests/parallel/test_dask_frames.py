"""Frame-parallel rendering on Dask (bivar.parallel.frames): the frames of a LocalCluster of worker
processes equal the one-process frames bit for bit, each worker reads a mesh once, a frame whose
task fails is tried again and named, and a worker killed mid-run loses no frame."""
import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from bivar.api import Renderer
from bivar.core.camera import orbit_camera
from bivar.io.documents import load_camera, load_transfer_function
from bivar.io.readers import read_mesh
from bivar.parallel import close_client, open_client
from bivar.parallel.frames import FrameJob, FrameSettings, MeshSource, render_batch, render_frames
from support import SAMPLES

LOX = str(SAMPLES / "lox_post" / "post_tets.vtu")
TF = str(SAMPLES / "lox_tf.json")
CAMERA = str(SAMPLES / "lox_camera.json")
# Frames run for a fraction of a second here; a run that takes this long has hung.
RUN_TIMEOUT = 120


def small_camera(width=24, height=18):
    from dataclasses import replace
    return replace(load_camera(CAMERA), width=width, height=height)


def one_process_frames(backend, cameras):
    mesh = read_mesh(LOX)
    tf = load_transfer_function(TF)
    with Renderer(mesh, backend=backend) as renderer:
        return [renderer.render(tf, camera, warn_bands=False).pixels for camera in cameras]


def bivar(*args, cwd):
    done = subprocess.run([sys.executable, "-m", "bivar.cli", *args], capture_output=True, text=True,
                          timeout=RUN_TIMEOUT, cwd=cwd)
    return done.returncode, done.stdout, done.stderr


@pytest.mark.parametrize("backend", ["cpu", "gl"])
def test_cli_turntable_on_two_workers_equals_one_process_bit_for_bit(tmp_path, backend):
    common = [LOX, "--tf", TF, "--camera", CAMERA, "--width", "24", "--height", "18", "--backend", backend,
              "--frames", "6", "--orbit", "360"]
    status, out, err = bivar("render", *common, "--out", "one_#.npy", cwd=tmp_path)
    assert status == 0, err
    status, out, err = bivar("render", *common, "--out", "many_#.npy", "--workers", "2", "--stats-json",
                             "stats.json", cwd=tmp_path)
    assert status == 0, err
    assert "6 of 6 frames written on 2 workers" in out
    for frame in range(1, 7):
        one, many = np.load(tmp_path / f"one_{frame}.npy"), np.load(tmp_path / f"many_{frame}.npy")
        assert one.tobytes() == many.tobytes(), f"frame {frame} differs"
    assert not np.array_equal(np.load(tmp_path / "one_1.npy"), np.load(tmp_path / "one_2.npy"))   # it turned
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert [r["frame"] for r in stats["frames"]] == list(range(1, 7)) and stats["failed"] == {}
    # The mesh is read once per worker that rendered, not once per frame.
    reads = {}
    for record in stats["frames"]:
        reads[record["worker"]] = reads.get(record["worker"], 0) + record["mesh_read"]
    assert set(reads.values()) == {1} and 1 <= len(reads) <= 2
    assert [r["degrees"] for r in stats["frames"]] == [k * 360 / 6 for k in range(6)]


def test_cli_workers_and_scheduler_are_checked_in_one_line(tmp_path):
    common = ["render", LOX, "--tf", TF, "--camera", CAMERA, "--backend", "cpu", "--out", "x_#.npy", "--frames", "2"]
    status, _, err = bivar(*common, "--workers", "zero", cwd=tmp_path)
    assert status == 2 and err.strip().splitlines() == [
        "bivar: error: argument --workers: 'zero': give a whole number of workers from 1 to 1,024 "
        "(see bivar render --help)"]
    status, _, err = bivar(*common, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", cwd=tmp_path)
    assert status == 2 and "not allowed with argument" in err
    status, _, err = bivar(*common, "--scheduler", "tcp://127.0.0.1:1", cwd=tmp_path)
    assert status == 2 and "--scheduler tcp://127.0.0.1:1: no Dask scheduler answers there" in err
    assert "Traceback" not in err and not list(tmp_path.glob("x_*.npy"))


def test_batch_call_from_memory_equals_one_process(tmp_path):
    """The API's batch call with a mesh in memory: sent to the workers, not re-read."""
    cameras = [orbit_camera(small_camera(), angle) for angle in (0.0, 45.0, 90.0)]
    paths = [tmp_path / f"b{k}.npy" for k in range(3)]
    summary = render_batch(read_mesh(LOX), TF, cameras, paths, workers=2, backend="cpu", timeout=RUN_TIMEOUT)
    assert summary.failed == {} and summary.retried == {} and len(summary.records) == 3
    for path, expected in zip(paths, one_process_frames("cpu", cameras)):
        assert np.load(path).tobytes() == expected.tobytes()


def test_a_failing_frame_is_tried_again_and_named_while_the_others_are_written(client, tmp_path):
    cameras = [orbit_camera(small_camera(), 30.0 * k) for k in range(4)]
    missing = MeshSource(mesh=str(tmp_path / "no_such_mesh.vtu"))
    jobs = [FrameJob(k + 1, str(tmp_path / f"f{k + 1}.npy"), camera, missing if k == 2 else MeshSource(mesh=LOX))
            for k, camera in enumerate(cameras)]
    summary = render_frames(client, jobs, FrameSettings(load_transfer_function(TF), backend="cpu"), retries=2,
                            timeout=RUN_TIMEOUT)
    assert list(summary.failed) == [3] and "no_such_mesh.vtu" in summary.failed[3]
    assert "\n" not in summary.failed[3]
    assert [r["frame"] for r in summary.records] == [1, 2, 4]
    assert not (tmp_path / "f3.npy").exists()
    for frame, expected in zip((1, 2, 4), one_process_frames("cpu", [cameras[0], cameras[1], cameras[3]])):
        assert np.load(tmp_path / f"f{frame}.npy").tobytes() == expected.tobytes()


def test_a_frame_that_fails_once_is_written_on_its_second_try_and_named(client, tmp_path):
    marker = tmp_path / "failed_once"

    @dataclass(frozen=True)
    class FailsOnce(MeshSource):      # sent by value to the workers (a class local to the test)
        marker: str = ""

        def read(self, series_cache=None):
            if not os.path.exists(self.marker):
                open(self.marker, "w").close()
                raise OSError("the shared disk was not mounted yet")
            return super().read(series_cache)

    camera = small_camera()
    jobs = [FrameJob(1, str(tmp_path / "g1.npy"), camera, FailsOnce(mesh=LOX, marker=str(marker)))]
    summary = render_frames(client, jobs, FrameSettings(load_transfer_function(TF), backend="cpu"),
                            timeout=RUN_TIMEOUT)
    assert summary.failed == {} and list(summary.retried) == [1]
    assert summary.retried[1] == ["OSError: the shared disk was not mounted yet"]
    assert np.load(tmp_path / "g1.npy").tobytes() == one_process_frames("cpu", [camera])[0].tobytes()


def test_a_worker_killed_mid_run_loses_no_frame(tmp_path):
    """SIGKILL one worker process once the first frame is in: its frames move to the other worker
    (the nanny starts a new one), and every frame is written, as one process writes it."""
    client = open_client(workers=2)
    try:
        pids = client.run(os.getpid)            # {worker address: process id}
        cameras = [orbit_camera(small_camera(40, 30), 36.0 * k) for k in range(10)]
        jobs = [FrameJob(k + 1, str(tmp_path / f"k{k + 1}.npy"), camera, MeshSource(mesh=LOX))
                for k, camera in enumerate(cameras)]
        killed = []

        def kill_the_other_worker(record, done, total):
            if not killed:
                victim = next(address for address in pids if address != record["worker"])
                os.kill(pids[victim], signal.SIGKILL)
                killed.append(victim)

        summary = render_frames(client, jobs, FrameSettings(load_transfer_function(TF), backend="cpu"),
                                on_frame=kill_the_other_worker, timeout=RUN_TIMEOUT)
    finally:
        close_client(client)
    assert killed and summary.failed == {}
    assert [r["frame"] for r in summary.records] == list(range(1, 11))
    for k, expected in enumerate(one_process_frames("cpu", cameras)):
        assert np.load(tmp_path / f"k{k + 1}.npy").tobytes() == expected.tobytes(), f"frame {k + 1}"


def test_frames_over_a_time_series_on_two_workers_equal_one_process(tmp_path):
    """--frames over a .pvd's steps (issue 17) and --workers compose: each frame's step is read by
    the worker that renders it, and the frames and their steps are the one-process run's."""
    import series_samples

    series = series_samples.write_pvd(tmp_path)
    (tmp_path / "tf.json").write_text(json.dumps({"format": "bivar-tf/1", "widgets": [
        {"type": "gaussian", "center": [1.5, 2.0], "sigma": [0.8, 2.0], "color": [1.0, 0.6, 0.2], "opacity": 1.5}]}))
    (tmp_path / "camera.json").write_text(json.dumps({
        "format": "bivar-camera/1", "position": [5.0, -4.0, 3.5], "target": [1.0, 0.75, 0.5], "up": [0, 0, 1],
        "fov_y": 40.0, "width": 24, "height": 18}))
    common = ["render", str(series), "--tf", "tf.json", "--camera", "camera.json", "--backend", "cpu",
              "--frames", "5", "--orbit", "90"]
    status, _, err = bivar(*common, "--out", "one_#.npy", "--stats-json", "one.json", cwd=tmp_path)
    assert status == 0, err
    status, _, err = bivar(*common, "--out", "many_#.npy", "--stats-json", "many.json", "--workers", "2",
                           cwd=tmp_path)
    assert status == 0, err
    one, many = (json.loads((tmp_path / f"{name}.json").read_text())["frames"] for name in ("one", "many"))
    assert [(r["step"], r["time"]) for r in many] == [(r["step"], r["time"]) for r in one]
    assert [r["step"] for r in one] == [0, 1, 1, 2, 2]
    for frame in range(1, 6):
        assert np.load(tmp_path / f"one_{frame}.npy").tobytes() == np.load(tmp_path / f"many_{frame}.npy").tobytes()
