"""Threads: how many cores prt may use, the one shared worker pool, and BLAS thread control.

prt's matrix products are small and interleaved with Embree or with its own worker threads.
OpenBLAS's idle workers busy-wait after every call and, on a 2-core machine, steal the cores
from the threads doing the real work. Measured here: Mary's 1,024-sample bake 1.15 s → 0.68 s,
a 1080p render 62 % → 85 % of the Embree ceiling, a 2048×1024 projection 104 → 56 ms under
load, all by running BLAS on one thread while prt parallelises itself.
"""

from __future__ import annotations

import contextlib
import functools
import os
from typing import Iterator


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), the default thread count everywhere."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


@functools.lru_cache(maxsize=1)
def _controller():
    # Inspecting the loaded libraries costs a few ms: do it once per process.
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextlib.contextmanager
def blas_threads(n: int = 1) -> Iterator[None]:
    """Limit numpy's BLAS to ``n`` threads for the duration (restored afterwards)."""
    with _controller().limit(limits=n, user_api="blas"):
        yield


def check_threads(threads) -> int | None:
    """A user's thread count: ``None`` (= every core) or a whole number ≥ 1.

    Raises :class:`~prt_cli.errors.ParameterError` naming the ``threads`` parameter.
    """
    if threads is None:
        return None
    from .conventions import MAX_THREADS

    if (isinstance(threads, bool) or int(threads) != threads or threads < 1
            or threads > MAX_THREADS):
        from .errors import ParameterError

        raise ParameterError("{threads} must be a whole number from 1 to {hi}, got {got}",
                             hi=MAX_THREADS, got=threads)
    return int(threads)


@functools.lru_cache(maxsize=None)
def shared_pool(workers: int):
    """The process-wide pool of ``workers`` threads (one per size, created on first use).

    prt's parallel work (Embree batches, image chunks, projection blocks) releases the GIL,
    so threads are enough; sharing one pool per size means no command creates and joins
    threads for every call.
    """
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=int(workers), thread_name_prefix="prt")


def map_threads(fn, items, workers: int | None = None) -> list:
    """``[fn(x) for x in items]`` on :func:`shared_pool`, in order; one worker runs inline.

    If any call raises (or the caller is interrupted while waiting), the calls that have not
    started are cancelled before the exception propagates, so a Ctrl-C stops the work.
    """
    items = list(items)
    n = available_cores() if workers is None else int(workers)
    if n <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    pool = shared_pool(n)
    futures = [pool.submit(fn, x) for x in items]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        raise
