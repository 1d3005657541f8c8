"""Rendering on more than one process or machine, with Dask (the ``dask`` extra).

- `bivar.parallel.frames`: many frames (a turntable, time steps), one frame a task,
  each worker keeping its own renderer (GL context, uploaded mesh) between frames;
- `bivar.parallel.bricks`: one frame of a mesh cut into k-d bricks, one brick a
  worker (the CPU reference or the GL ray path), the brick images composited front
  to back (sort-last);
- `bivar.parallel.pieces`: the same from a partitioned file (.pvtu pieces, .vtm
  blocks), each piece read by one worker and re-bricked on the workers.

Both take ``workers=K`` (a LocalCluster on this machine) or ``scheduler=ADDRESS``
(a running Dask cluster) and give the single-process image: bit for bit for
frames, within `bivar.core.bricks.BRICK_TOLERANCE` for bricks. docs/parallel.md.
"""
from __future__ import annotations

from ..core.errors import BivarError


def require_dask():
    """``distributed``, or one line saying how to install it."""
    from ..extras import require
    return require("distributed", "parallel rendering (--workers, --scheduler)")


def open_client(*, workers: int | None = None, scheduler: str | None = None, processes: bool = True,
                threads_per_worker: int = 1, env: dict | None = None):
    """A Dask client: on a new LocalCluster of ``workers`` processes, or on the running
    scheduler at ``scheduler`` (``tcp://host:8786``). The caller closes it (and its cluster).

    ``env`` is set in each local worker process before it starts (``LP_NUM_THREADS``, say).
    A local scheduler serves its HTTP pages (the dashboard, with bokeh) on a free port: a
    fixed one would clash with every other cluster on the machine.
    """
    distributed = require_dask()
    if (workers is None) == (scheduler is None):
        raise BivarError("give either a number of workers (a local cluster) or a scheduler address, not both")
    if scheduler is not None:
        _check_reachable(scheduler)
        try:
            return distributed.Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as error:
            raise BivarError(f"--scheduler {scheduler}: no Dask scheduler answers there ({error})") from None
    if not 1 <= workers <= 1024:
        raise BivarError(f"--workers {workers}: give a whole number of workers from 1 to 1,024")
    kwargs = {"env": dict(env)} if env and processes else {}
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=threads_per_worker,
                                       processes=processes, dashboard_address=":0",
                                       silence_logs=40, **kwargs)
    client = distributed.Client(cluster)
    client.bivar_own_cluster = cluster      # closed with the client by close_client
    return client


def _check_reachable(address: str) -> None:
    """A refused or unreachable ``tcp://host:port`` named at once (the client itself waits 30 s)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp":
        return      # tls://, ucx://, inproc://: the client's own check
    try:
        port = parts.port or 8786
        with socket.create_connection((parts.hostname or "localhost", port), timeout=5):
            pass
    except ValueError:
        raise BivarError(f"--scheduler {address}: not an address; give tcp://host:port") from None
    except OSError as error:
        raise BivarError(f"--scheduler {address}: no Dask scheduler answers there ({error.strerror or error})") from None


def close_client(client) -> None:
    """Close a client from `open_client`, and the local cluster it started."""
    cluster = getattr(client, "bivar_own_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def dashboard_link(client) -> str | None:
    """The address of the Dask dashboard, when one is up (the scheduler has bokeh to draw it)."""
    import importlib.util
    if importlib.util.find_spec("bokeh") is None:
        return None     # the scheduler's HTTP pages without bokeh only say it is missing
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link
    except Exception:   # noqa: BLE001 - a link is a courtesy; no dashboard is not an error
        return None


def worker_count(text: str) -> int:
    """``--workers K``: a whole number from 1 to 1,024 (checked before any file is read)."""
    import argparse
    try:
        count = int(text)
    except ValueError:
        count = 0
    if not 1 <= count <= 1024:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number of workers from 1 to 1,024")
    return count


def add_frame_arguments(parser) -> None:
    """``bivar render``'s --workers and --scheduler (`bivar.parallel.frames.cli_render_frames`)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--workers", metavar="K", type=worker_count,
                       help="render the frames on K local worker processes (a Dask LocalCluster; the dask extra), "
                            "each reading the mesh once; the images equal the one-process run's bit for bit")
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="render the frames on the Dask cluster at ADDRESS (tcp://host:8786); the mesh and "
                            "--out paths must be the same files on every worker (a shared file system)")
