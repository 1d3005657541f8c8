"""Per-block numpy work on every core of the machine.

numpy lets go of the GIL inside its loops (arithmetic, gathers, casts), so
independent blocks of cells run side by side on threads: the per-cell
preparation takes about half the time on this 2-core machine
(benchmarks/bench_prepare.py). Each block writes its own slice of the
outputs, so the results are the same bits in any order of the blocks.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: At most this many threads (the blocks' temporaries stay in each core's caches; more cores gain little).
MAX_THREADS = 8

_pool = None
_pool_lock = threading.Lock()
_inside = threading.local()


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system tells it), at most MAX_THREADS."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    return max(1, min(n, MAX_THREADS))


def _executor() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(cores(), thread_name_prefix="bivar-blocks")
        return _pool


def over_blocks(fn, n: int, step: int) -> list:
    """``fn(cut)`` for the slices of ``range(n)`` of `step` items, their results in order.

    On one core, for a single block, or when called from inside a block
    (the pool's threads would wait on themselves), the blocks run here, one
    after another. Elsewhere they run on the pool, each under the caller's
    numpy error state (numpy keeps it per thread).
    """
    cuts = [slice(start, min(start + step, n)) for start in range(0, n, step)]
    if len(cuts) < 2 or cores() == 1 or getattr(_inside, "active", False):
        return [fn(cut) for cut in cuts]
    state = np.geterr()

    def run(cut):
        _inside.active = True
        try:
            with np.errstate(**state):
                return fn(cut)
        finally:
            _inside.active = False

    return list(_executor().map(run, cuts))
