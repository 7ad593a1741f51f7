"""The bake on a Dask cluster (dask.distributed [1]): the kernel's chunks on many machines, the
same bytes as a bake on this one.

:class:`DaskExecutor` is an executor of :func:`prt_cli.transport.bake` (its ``executor``
argument); :func:`connect` gives it a client, of a running scheduler or of a local cluster::

    with connect(scheduler="tcp://head:8786") as client:       # or connect(workers=2)
        result = bake(mesh, "interreflected", 4, 256, 2, seed=7, executor=DaskExecutor(client))

How a bake runs:

1. The client (this process) plans the chunks (:func:`.kernel.plan`) and scatters the
   :class:`.kernel.BakeScene` — the mesh arrays; it pickles without its Embree scene — once,
   broadcast (Dask sends it to one worker and copies it worker to worker, as a tree).
2. Each chunk is one task, :func:`.kernel.bake_chunk` on a worker. A worker process builds its
   Embree scene on its first chunk and keeps it, keyed by the mesh's content
   (:func:`scene_key`, which extends the mesh fingerprint), for its later chunks and later
   bakes of the same mesh (:data:`SCENES_KEPT` meshes per process).
3. Chunks' rows come back as they complete and the client writes them into the output. At
   most ``in_flight`` chunks are queued or running at any time (default
   :data:`IN_FLIGHT_PER_THREAD` per worker thread), and each result is released as soon as it
   is written, so the client holds the output plus at most that many chunks' rows — never the
   whole transport a second time.
4. Interreflected: a chunk's result (its direct rows and its gather rows) stays in its
   worker's memory; a second small task returns the direct rows to the client. Every bounce
   then broadcasts ρ ⊙ T^k, the previous bounce's transport times the albedo
   (:func:`.interreflect.reflected`, (V, n²) or (V, 3n²) float64), and runs one task per
   chunk where its gather rows are: T^{k+1} rows = G rows · (ρ ⊙ T^k)
   (:func:`.interreflect.apply_gather`). The client sums the bounces.

Why the bytes are those of a local bake (``run_here``): the tasks run the kernel's pure
functions on the same settings and the same block-aligned chunks (the kernel's module
docstring: the bytes depend on neither the plan nor where a chunk ran), every worker process
runs BLAS on one thread (set on its first chunk), and the client only copies rows into place
and adds the bounces element-wise, as ``run_here`` does. What this cannot cover is a worker
on another CPU or with another numpy/OpenBLAS build (the kernel's last caveat): the executor
compares the workers' versions of Python, prt, numpy, scipy and embreex with its own and
says when they differ (:attr:`ClusterReport.warnings`).

Faults: a worker that dies costs the chunks it was running and the results it held; Dask
reruns them (it knows how each was computed) and, the chunks being pure, the result is the
same to the bit. A scheduler that does not answer within ``scheduler_timeout`` seconds (when
connecting, or at a check whenever no chunk has completed for :data:`POLL_SECONDS`), that
drops the connection, or that has had no workers for that long raises
:class:`~prt_cli.errors.ClusterError`; the caller has written nothing.

The glossy mode and any other mode of :data:`.kernel.MODE_KERNELS` run through the same
path: the executor knows ``bake_chunk``, the gather and :attr:`.kernel.ChunkRows.fields`, not
the modes. Every per-vertex field of a chunk's rows is written at its rows of an output —
``direct`` into an array here, the others (the glossy visibility, (V, (2n−1)²)) into the
``outputs`` the caller gives, such as the member of the file :class:`prt_cli.formats.
TransportStream` is streaming (it takes blocks in any order). The interreflected bake returns
its direct part T⁰ beside the total, as the local bake does (``BakeResult.direct``).

References
[1] M. Rocklin, "Dask: Parallel Computation with Blocked algorithms and Task Scheduling",
    Proc. 14th Python in Science Conference (SciPy), 2015; https://distributed.dask.org.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import re
import statistics
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import ClusterError, ParameterError, PrtError
from .interreflect import apply_gather, first_bounce_input, reflected
from .kernel import (CHUNK_RAYS, BakeScene, BakeSettings, ChunkRows, bake_chunk, plan,
                     row_widths)
from .local import chunk_vertices

#: What to install when dask.distributed is missing (the one line the CLI prints).
INSTALL_HINT = "pip install 'prt-cli[dask]' (or: pip install 'dask[distributed]')"

#: Seconds to wait for a scheduler to answer — when connecting, and at each health check
#: during a bake — and for a cluster to have a worker. Dask's own default (30 s) is meant
#: for schedulers still starting; a bake is sent to one that runs.
SCHEDULER_TIMEOUT = 10.0

#: How long the client waits for a chunk before it checks on the scheduler and the workers.
POLL_SECONDS = 0.5

#: Chunks queued or running per worker thread: one running, one waiting (as the thread pool
#: of :mod:`.local`), so no thread idles while its next chunk travels.
IN_FLIGHT_PER_THREAD = 2

#: Default chunk size (rays) on a cluster: each task costs the client and the scheduler a few
#: milliseconds (bench/bench_dask.py measures it), so chunks are larger than the threads'
#: :data:`.kernel.CHUNK_RAYS` — up to 2²⁰ rays, ~0.1–0.2 s of one core's tracing — as long as
#: every worker thread still gets :data:`CHUNKS_PER_THREAD` of them (the finishing times of
#: the threads then stay within a chunk of each other), and never smaller than CHUNK_RAYS.
MAX_CHUNK_RAYS = 1 << 20
CHUNKS_PER_THREAD = 8

#: How far (× the in-flight bound, in chunks) the submitted chunks may run ahead of the oldest
#: unfinished one. A writer that must write rows in order — the streaming glossy file — keeps
#: the chunks that overtook a slow one (say one rerun after its worker died) in memory until
#: it lands; this bounds them, at the price of idling workers while that one chunk is late.
REORDER_WINDOW = 4

#: Meshes (BakeScene with its Embree scene) a worker process keeps between bakes.
SCENES_KEPT = 2


def require_distributed():
    """``import distributed``, or a :class:`ClusterError` saying what to install."""
    try:
        import distributed
    except ImportError as exc:
        raise ClusterError(f"a bake on a Dask cluster needs dask.distributed, which is not "
                           f"installed here ({exc}): {INSTALL_HINT}") from None
    return distributed


def default_chunk_rays(total_rays: int, threads: int) -> int:
    """Rays per chunk for a bake of ``total_rays`` on ``threads`` worker threads
    (:data:`MAX_CHUNK_RAYS`)."""
    share = int(total_rays) // max(1, CHUNKS_PER_THREAD * int(threads))
    return int(min(MAX_CHUNK_RAYS, max(CHUNK_RAYS, share)))


def scene_key(scene: BakeScene) -> str:
    """What a worker keys its scene by: the mesh fingerprint (float32 positions and faces,
    which is what the Embree scene depends on) and a digest of everything else a chunk reads —
    the float64 positions (ray origins), the normals, the traversal."""
    h = hashlib.sha256()
    for a in (scene.vertices, scene.faces, scene.normals):
        h.update(str(a.shape).encode())
        h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
    h.update(b"robust" if scene.robust else b"fast")
    return f"{scene.fingerprint}-{h.hexdigest()[:16]}"


# --------------------------------------------------------------------------- the client

def _is_scheduler_file(scheduler: str) -> bool:
    return "://" not in scheduler and Path(scheduler).is_file()


@contextlib.contextmanager
def quiet_dask_logs(level: int = logging.CRITICAL) -> Iterator[None]:
    """Keep Dask's own log lines off stderr for the duration: prt reports what matters (a lost
    worker, a lost scheduler) in its own words, one line each."""
    # Dask's configuration gives some of its loggers levels of their own
    # (distributed.client: warning), so each one is set, not just their parent.
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict
                               if n.startswith("distributed.")]
    before = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(level)
    try:
        yield
    finally:
        for n, lvl in before.items():
            logging.getLogger(n).setLevel(lvl)


@contextlib.contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            threads: int | None = None, *, scheduler_timeout: float = SCHEDULER_TIMEOUT):
    """A ``distributed.Client`` for one bake, closed on exit.

    scheduler : the address of a running Dask scheduler (``tcp://HOST:8786``, ``tls://…``) or
    the path of its scheduler file (``dask scheduler --scheduler-file``); workers : instead,
    start a cluster of this many worker processes on this machine, each with ``threads``
    threads (default: this machine's cores shared out, at least one); scheduler_timeout :
    seconds to wait for the scheduler, and for a first worker.

    Raises :class:`~prt_cli.errors.ParameterError` naming the parameter at fault, and
    :class:`~prt_cli.errors.ClusterError` when dask.distributed is not installed, no scheduler
    answers or it has no workers.
    """
    from ..parallel import available_cores, check_threads

    if (scheduler is None) == (workers is None):
        raise ParameterError("give either {scheduler} or {workers}, not "
                             + ("both" if scheduler is not None else "neither"))
    if not isinstance(scheduler_timeout, (int, float)) or not scheduler_timeout > 0:
        raise ParameterError("{scheduler_timeout} must be a positive number of seconds, "
                             "got {got!r}", got=scheduler_timeout)
    if workers is not None:
        if isinstance(workers, bool) or int(workers) != workers or workers < 1:
            raise ParameterError("{workers} must be a whole number ≥ 1, got {got!r}",
                                 got=workers)
        workers = int(workers)
        threads = check_threads(threads) or max(1, available_cores() // workers)
    else:
        scheduler = str(scheduler).strip()
        if not scheduler:
            raise ParameterError("{scheduler} must be a Dask scheduler address such as "
                                 "tcp://HOST:8786 or a scheduler file, got ''")
    distributed = require_distributed()
    timeout = float(scheduler_timeout)
    cluster = client = None
    with quiet_dask_logs():
        try:
            if workers is not None:
                cluster = distributed.LocalCluster(
                    n_workers=workers, threads_per_worker=threads, processes=True,
                    host="127.0.0.1", dashboard_address="127.0.0.1:0",
                    silence_logs=logging.CRITICAL)
                client = distributed.Client(cluster, timeout=timeout, set_as_default=False)
                where = "the local cluster"
            else:
                client = _client_of(distributed, scheduler, timeout)
                where = scheduler
            try:
                bounded(timeout + GRACE_SECONDS, client.wait_for_workers, 1, timeout=timeout)
            except TimeoutError:
                raise ClusterError(f"the Dask scheduler at {where} has no workers (waited "
                                   f"{timeout:g} s); start them with: dask worker "
                                   f"{client.scheduler.address}") from None
            yield client
        finally:
            _close(client, cluster, timeout)


#: Beyond a call's own timeout, how long :func:`bounded` waits before it gives up on it.
GRACE_SECONDS = 1.0


class BoundedTimeout(TimeoutError):
    """A call run by :func:`bounded` did not return in time."""


def bounded(seconds: float, fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or ``TimeoutError`` if it has not returned after ``seconds``.

    Some of Dask's blocking calls can wait forever on a scheduler that accepted the TCP
    connection but does not answer (distributed 2026.11: the handshake read of
    ``distributed.comm.connect`` has no timeout, so ``Client(address, timeout=…)`` hangs on a
    stopped scheduler). The call runs on a daemon thread, which is left behind if it hangs.
    """
    box = {}

    def run():
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    t = threading.Thread(target=run, name="prt-dask-call", daemon=True)
    t.start()
    t.join(seconds)
    if t.is_alive():
        raise BoundedTimeout(f"no answer within {seconds:g} s")
    if "error" in box:
        raise box["error"]
    return box["value"]


def _client_of(distributed, scheduler: str, timeout: float):
    where, kw = scheduler, {"address": scheduler}
    if _is_scheduler_file(scheduler):
        try:
            address = json.loads(Path(scheduler).read_text())["address"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ParameterError("{scheduler}: {got} is not a Dask scheduler file (JSON with "
                                 "an \"address\")", got=scheduler) from None
        where, kw = f"{address} (from {scheduler})", {"address": address}
    else:
        where = _checked_address(scheduler)
        kw = {"address": where}
    try:
        return bounded(timeout + GRACE_SECONDS, distributed.Client, timeout=timeout,
                       set_as_default=False, **kw)
    except TimeoutError as exc:
        if isinstance(exc, BoundedTimeout):
            raise ClusterError(f"the Dask scheduler at {where} accepted the connection but "
                               f"did not answer within {timeout:g} s") from None
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s"
                           ) from None
    except OSError as exc:
        raise ClusterError(f"no Dask scheduler answered at {where} within {timeout:g} s "
                           f"({_root_cause(exc)})") from None


#: The port ``dask scheduler`` listens on unless told otherwise.
DEFAULT_PORT = 8786


def _checked_address(scheduler: str) -> str:
    """``scheduler`` as Dask parses it (``HOST`` alone gets :data:`DEFAULT_PORT`), or a
    ParameterError — before any connection is tried."""
    from distributed.comm import parse_address, registry
    from distributed.comm.addressing import parse_host_port

    def bad(why):
        return ParameterError("{scheduler} must be a Dask scheduler address such as "
                              "tcp://HOST:8786 or a scheduler file, got {got!r} ({why})",
                              got=scheduler, why=why)

    if any(c.isspace() for c in scheduler):
        raise bad("it contains a space")
    try:
        scheme, loc = parse_address(scheduler)
        registry.get_backend(scheme)
        if scheme in ("tcp", "tls"):
            if loc.rsplit("]", 1)[-1].count(":") == 0:
                loc = f"{loc}:{DEFAULT_PORT}"
            parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise bad(str(exc).splitlines()[0]) from None
    return f"{scheme}://{loc}"


def _root_cause(exc: BaseException) -> str:
    """The reason inside a chain of connection errors, e.g. 'connection refused'."""
    chain = []
    while exc is not None and all(exc is not e for e in chain):
        chain.append(exc)
        exc = exc.__cause__ or exc.__context__
    for e in reversed(chain):
        if isinstance(e, OSError) and e.strerror:
            return e.strerror[0].lower() + e.strerror[1:]
    for e in reversed(chain):
        text = str(e).splitlines()[0] if str(e) else ""
        for prefix in re.findall(r"in <[^>]*>: \w+: ", text):
            text = text.replace(prefix, "")
        if text:
            return text
    return type(chain[0]).__name__


def _close(client, cluster, timeout: float) -> None:
    """Close without ever hanging on a scheduler that has stopped answering."""
    for thing in (client, cluster):
        if thing is None:
            continue
        try:
            wait = min(timeout, 5.0)
            bounded(wait + GRACE_SECONDS, thing.close, timeout=wait)
        except BaseException:  # a lost scheduler: nothing left to close politely
            pass


# --------------------------------------------------------------------------- what ran where

@dataclass
class WorkerStats:
    """One worker's share of a bake: threads, chunks traced, rays, seconds its tasks ran."""

    threads: int = 0
    chunks: int = 0
    rays: int = 0
    busy_seconds: float = 0.0


@dataclass
class ClusterReport:
    """Where a bake ran and what it cost (``stats["executor"]["cluster"]`` of the result).

    address : the scheduler; workers : address → :class:`WorkerStats` (every worker that
    traced a chunk or was there at the start); chunks, chunk_vertices : the plan;
    in_flight / peak_in_flight : the bound on queued-or-running chunks and the most there were;
    scatter_seconds : sending the mesh; trace_seconds : the chunks, wall time;
    bounce_seconds : the bounces; client_seconds : time the client spent on its own work
    (submitting, writing rows, summing bounces) rather than waiting — the serial share;
    lost / joined : workers that left or arrived during the bake; warnings : version
    mismatches between the client and the workers.
    """

    address: str = ""
    workers: dict = field(default_factory=dict)
    chunks: int = 0
    chunk_vertices: int = 0
    in_flight: int = 0
    peak_in_flight: int = 0
    scatter_seconds: float = 0.0
    trace_seconds: float = 0.0
    bounce_seconds: float = 0.0
    client_seconds: float = 0.0
    lost: list = field(default_factory=list)
    joined: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def lines(self, per_worker_limit: int = 8) -> list[str]:
        """The summary ``prt bake`` prints: workers, threads each, chunks, rays/s per worker."""
        active = {a: w for a, w in self.workers.items() if w.chunks}
        threads = sorted({w.threads for w in self.workers.values() if w.threads})
        each = (f"{threads[0]}" if len(threads) == 1 else
                f"{threads[0]}–{threads[-1]}" if threads else "?")
        n = len(self.workers)
        head = (f"ran on Dask at {self.address}: {_plural(n, 'worker')} × {each} "
                f"thread{'s' if each != '1' else ''}, {_plural(self.chunks, 'chunk')} of ≤ "
                f"{self.chunk_vertices:,} vertices, at most {self.peak_in_flight} in flight")
        out = [head]
        wall = max(self.trace_seconds, 1e-12)
        rates = {a: w.rays / wall for a, w in active.items()}
        if len(active) <= per_worker_limit:
            for a, w in sorted(active.items()):
                busy = w.busy_seconds / (wall * max(w.threads, 1))
                out.append(f"  {a}: {_plural(w.chunks, 'chunk')}, {rates[a] / 1e6:.2f} M rays/s "
                           f"(busy {100 * min(busy, 1.0):.0f} %)")
        elif rates:
            r = sorted(rates.values())
            out.append(f"  rays/s per worker: min {r[0] / 1e6:.2f} M, median "
                       f"{statistics.median(r) / 1e6:.2f} M, max {r[-1] / 1e6:.2f} M")
        return out


def _plural(n: int, word: str) -> str:
    return f"{n:,} {word}{'' if n == 1 else 's'}"


# --------------------------------------------------------------------------- the executor

class DaskExecutor:
    """Runs a bake's chunks and bounces on the cluster of ``client`` (module docstring).

    client : a ``distributed.Client`` (:func:`connect`); max_in_flight : chunks queued or
    running at a time (default :data:`IN_FLIGHT_PER_THREAD` × the workers' threads);
    scheduler_timeout : seconds the scheduler may take to answer a check.

    Call it as :func:`prt_cli.transport.bake` does: ``executor(scene, settings, albedo,
    progress, chunk_rays, outputs)`` → (transport (V, …) float64, direct part T⁰ (V, n²)
    float64, rays, info), the fields other than ``direct`` written into ``outputs`` ({name:
    anything taking ``out[a:b] = rows``}, one per :func:`.kernel.row_widths` entry), info
    ``{"threads", "workers", "trace_seconds", "cluster": ClusterReport}``.
    """

    def __init__(self, client, *, max_in_flight: int | None = None,
                 scheduler_timeout: float = SCHEDULER_TIMEOUT):
        if max_in_flight is not None and (int(max_in_flight) != max_in_flight
                                          or max_in_flight < 1):
            raise ParameterError("{max_in_flight} must be a whole number ≥ 1, got {got!r}",
                                 got=max_in_flight)
        self.client = client
        self.max_in_flight = None if max_in_flight is None else int(max_in_flight)
        self.timeout = float(scheduler_timeout)
        self._no_workers_since = None

    @property
    def address(self) -> str:
        return str(self.client.scheduler.address)

    # ------------------------------------------------------------------ the bake
    def __call__(self, scene: BakeScene, settings: BakeSettings, albedo: np.ndarray,
                 progress=None, chunk_rays: int | None = None, outputs: dict | None = None):
        client = self.client
        report = ClusterReport(address=self.address)
        # as_current: distributed.wait finds the client through it, not as the global default.
        with quiet_dask_logs(), client.as_current():
            start = self._workers()
            report.warnings = self._check_versions()
            threads = sum(start.values())
            for a, n in start.items():
                report.workers[a] = WorkerStats(threads=n)
            if chunk_rays is None:
                chunk_rays = default_chunk_rays(scene.n_vertices * settings.rays_per_vertex,
                                                threads)
            size = chunk_vertices(settings, chunk_rays)
            specs = plan(scene.n_vertices, settings, size)
            report.chunks = len(specs)
            report.chunk_vertices = specs[0].size if specs else 0
            report.in_flight = self.max_in_flight or IN_FLIGHT_PER_THREAD * threads
            token = uuid.uuid4().hex[:10]
            kept = []                       # futures whose data must stay on the cluster
            finished = False
            try:
                t0 = time.perf_counter()
                scene_f = self._scatter(scene)
                kept.append(scene_f)
                report.scatter_seconds = time.perf_counter() - t0
                total, direct, rays = self._run(scene_f, scene_key(scene), scene.n_vertices,
                                                settings, specs, albedo, progress, token, kept,
                                                report, outputs)
                finished = True
            finally:
                self._release(kept, cancel=not finished)
            end = self._workers(wait=False)
            report.lost = sorted(set(start) - set(end))
            report.joined = sorted(set(end) - set(start))
            for a, n in end.items():
                report.workers.setdefault(a, WorkerStats()).threads = n
        info = {"threads": sum(end.values()) or threads, "workers": len(end) or len(start),
                "trace_seconds": report.trace_seconds, "cluster": report}
        return total, direct, rays, info

    def _run(self, scene_f, key, n_vertices, settings, specs, albedo, progress, token, kept,
             report, outputs):
        client = self.client
        gathers = settings.gathers
        traced = {}
        out = {"rays": 0}
        # Where each per-vertex field of the rows goes (the kernel's row_widths): direct here,
        # the others (the glossy visibility) where the caller says — a file being streamed.
        fields = dict(outputs or {})
        fields.setdefault("direct", np.empty((n_vertices, settings.n_bands ** 2)))
        missing = set(row_widths(settings)) - set(fields)
        if missing:
            raise ValueError(f"the Dask executor needs an output for {sorted(missing)}")

        def submit(spec):
            f = client.submit(_trace_task, scene_f, key, settings, spec,
                              key=f"prt-chunk-{token}-{spec.index}")
            if not gathers:
                return f
            traced[spec.index] = f      # stays on its worker: the chunk's gather rows
            kept.append(f)
            return client.submit(_direct_task, f, key=f"prt-rows-{token}-{spec.index}")

        def land(spec, done):
            rows = done.rows
            for name, values in rows.fields.items():     # direct, and a mode's own fields
                fields[name][spec.start:spec.stop] = values
            out["rays"] += rows.rays
            w = report.workers.setdefault(done.worker, WorkerStats())
            w.chunks += 1
            w.rays += rows.rays
            w.busy_seconds += done.seconds
            if progress is not None:
                progress.update(spec.size)

        t0 = time.perf_counter()
        self._stream(specs, submit, land, report)
        report.trace_seconds = time.perf_counter() - t0
        direct = fields["direct"]
        if not gathers:
            return direct, direct, out["rays"]

        # The bounces, as interreflect.bounce: total = T⁰ + T¹ + … with T^{k+1} = G (ρ ⊙ T^k).
        t1 = time.perf_counter()
        tk = first_bounce_input(direct, albedo)
        total = tk.copy()
        per_channel = tk.ndim == 3
        for k in range(1, settings.bounces + 1):
            c0 = time.perf_counter()
            refl = reflected(albedo, tk)
            report.client_seconds += time.perf_counter() - c0
            refl_f = self._scatter(refl)
            del refl
            tk = np.empty_like(total)          # T^k, filled as its rows land

            def submit_bounce(spec, refl_f=refl_f, k=k):
                return client.submit(_bounce_task, traced[spec.index], refl_f, per_channel,
                                     key=f"prt-bounce{k}-{token}-{spec.index}")

            def land_bounce(spec, rows, tk=tk):
                tk[spec.start:spec.stop] = rows
                total[spec.start:spec.stop] += rows

            self._stream(specs, submit_bounce, land_bounce, report)
            refl_f.release()
        report.bounce_seconds = time.perf_counter() - t1
        return total, direct, out["rays"]

    # ------------------------------------------------------------------ plumbing
    def _stream(self, specs, submit, land, report) -> None:
        """Submit a task per spec, at most ``report.in_flight`` unfinished at a time and none
        more than :data:`REORDER_WINDOW` × in_flight chunks past the oldest unfinished one; land
        each result on this thread as it completes, then release it."""
        specs = list(specs)
        window = REORDER_WINDOW * report.in_flight
        nxt = 0
        pending = {}
        while True:
            c0 = time.perf_counter()
            oldest = min((sp.index for sp in pending.values()), default=None)
            while (nxt < len(specs) and len(pending) < report.in_flight
                   and (oldest is None or specs[nxt].index < oldest + window)):
                pending[submit(specs[nxt])] = specs[nxt]
                oldest = specs[nxt].index if oldest is None else oldest
                nxt += 1
            report.peak_in_flight = max(report.peak_in_flight, len(pending))
            report.client_seconds += time.perf_counter() - c0
            if not pending:
                return
            for f in self._wait_any(pending):
                spec = pending.pop(f)
                value = self._result(f, spec)
                c0 = time.perf_counter()
                land(spec, value)
                f.release()
                report.client_seconds += time.perf_counter() - c0

    def _wait_any(self, pending) -> set:
        from distributed import wait

        while True:
            try:
                done, _ = wait(list(pending), timeout=POLL_SECONDS,
                               return_when="FIRST_COMPLETED")
                return done
            except TimeoutError:
                self._check()
            except Exception as exc:
                if _is_cancelled(exc) or self.client.status != "running":
                    raise self._lost() from None
                raise

    def _result(self, f, spec):
        from distributed import KilledWorker

        if f.status == "cancelled":
            raise self._lost()
        try:
            return f.result(timeout=self.timeout)
        except TimeoutError:
            raise self._unanswered() from None
        except PrtError:
            raise
        except KilledWorker as exc:
            raise ClusterError(f"chunk {spec.index} (vertices {spec.start}–{spec.stop - 1}) was "
                               f"running on every worker that died, {exc.args[2] + 1} in a row, "
                               "and Dask gave up on it (is a worker running out of memory?)"
                               ) from None
        except ImportError as exc:
            raise ClusterError(f"a Dask worker cannot run prt's bake ({exc}): install prt on "
                               "every worker") from None
        except BaseException as exc:
            if self.client.status != "running" or _is_cancelled(exc):
                raise self._lost() from None
            raise

    def _check(self) -> None:
        """A chunk is taking a while: is the scheduler still there, and has it workers?"""
        if self.client.status != "running":
            raise self._lost()
        now = time.monotonic()
        workers = self._workers(wait=False)
        if workers:
            self._no_workers_since = None
        elif self._no_workers_since is None:
            self._no_workers_since = now
        elif now - self._no_workers_since > self.timeout:
            raise ClusterError(f"the Dask scheduler at {self.address} has had no workers for "
                               f"{self.timeout:g} s; no output was written")

    def _workers(self, wait: bool = True) -> dict:
        """{worker address: threads}, asking the scheduler (which must answer in time)."""
        try:
            workers = self.client.nthreads(callback_timeout=self.timeout)
        except TimeoutError:
            raise self._unanswered() from None
        except Exception as exc:
            if self.client.status != "running" or isinstance(exc, OSError) or _is_cancelled(exc):
                raise self._lost() from None
            raise
        if not workers and wait:
            try:
                bounded(self.timeout + GRACE_SECONDS, self.client.wait_for_workers, 1,
                        timeout=self.timeout)
            except TimeoutError:
                raise ClusterError(f"the Dask scheduler at {self.address} has no workers "
                                   f"(waited {self.timeout:g} s)") from None
            return self._workers(wait=False)
        return dict(workers)

    def _scatter(self, data):
        try:
            return bounded(self.timeout + GRACE_SECONDS, self.client.scatter, data,
                           broadcast=True, hash=False, timeout=self.timeout)
        except TimeoutError:
            raise self._unanswered() from None
        except Exception as exc:
            if self.client.status != "running" or isinstance(exc, OSError) or _is_cancelled(exc):
                raise self._lost() from None
            raise

    def _check_versions(self) -> list[str]:
        """Warnings for workers whose software differs from the client's (the bytes may then
        differ in the last bits), or a ClusterError for a worker that cannot import prt."""
        try:
            theirs = bounded(self.timeout + GRACE_SECONDS, self.client.run, _versions,
                             on_error="return")
        except TimeoutError:
            raise self._unanswered() from None
        except Exception as exc:
            if self.client.status != "running" or isinstance(exc, OSError):
                raise self._lost() from None
            raise
        ours = _versions()
        notes = []
        for worker, got in sorted(theirs.items()):
            if isinstance(got, BaseException):
                raise ClusterError(f"the Dask worker {worker} cannot run prt ({type(got).__name__}:"
                                   f" {got}): install prt on every worker")
            diff = [f"{k} {got.get(k)} (here {v})" for k, v in ours.items() if got.get(k) != v]
            if diff:
                notes.append(f"Dask worker {worker} runs {', '.join(diff)}: its chunks may "
                             "differ from a local bake in the last bits")
        return notes

    def _release(self, futures, cancel: bool) -> None:
        try:
            if cancel and self.client.status == "running":
                bounded(GRACE_SECONDS, self.client.cancel, list(futures))
        except BaseException:
            pass
        for f in futures:
            try:
                f.release()
            except Exception:
                pass
        futures.clear()

    def _lost(self) -> ClusterError:
        return ClusterError(f"lost the connection to the Dask scheduler at {self.address} "
                            "mid-bake; no output was written")

    def _unanswered(self) -> ClusterError:
        return ClusterError(f"the Dask scheduler at {self.address} stopped answering (no reply "
                            f"within {self.timeout:g} s); no output was written")


def _is_cancelled(exc: BaseException) -> bool:
    """Dask's cancelled futures (``FutureCancelledError``, ``FuturesCancelledError``): what the
    client's futures become when it loses the scheduler."""
    import asyncio
    import concurrent.futures

    return isinstance(exc, (asyncio.CancelledError, concurrent.futures.CancelledError))


# --------------------------------------------------------------------------- on the workers

@dataclass
class _Done:
    """A chunk's result as a task returns it: the rows, where they were made, in how long."""

    rows: ChunkRows
    worker: str
    seconds: float


_SCENES: "OrderedDict[str, BakeScene]" = OrderedDict()   # key → scene, its Embree scene built
_SCENES_LOCK = threading.Lock()
_STATE = {"builds": 0, "blas_one_thread": False}


def _scene_here(scene: BakeScene, key: str, traced: bool) -> BakeScene:
    """This process's scene for ``key``: the first copy that arrived, with its Embree scene
    built once (by the first chunk of a traced mode) and kept, so neither another chunk nor a
    later bake of the same mesh builds a BVH again."""
    with _SCENES_LOCK:
        if not _STATE["blas_one_thread"]:
            # For the life of the worker process (the kernel's point 5); not a context, which
            # two tasks on two threads would enter and leave out of order.
            from threadpoolctl import threadpool_limits

            threadpool_limits(limits=1, user_api="blas")
            _STATE["blas_one_thread"] = True
        here = _SCENES.get(key)
        if here is None:
            here = _SCENES[key] = scene
            while len(_SCENES) > SCENES_KEPT:
                _SCENES.popitem(last=False)   # freed once no running chunk holds it
        else:
            _SCENES.move_to_end(key)
        if traced and key not in _BUILT:
            here.caster                       # built now, once, under the lock
            _BUILT.add(key)
            _STATE["builds"] += 1
        for gone in _BUILT - set(_SCENES):
            _BUILT.discard(gone)
        return here


_BUILT: set = set()


def worker_cache() -> dict:
    """This process's scene cache: ``{"scenes": [scene keys kept], "builds": Embree scenes
    built since it started}`` (run it on the workers: ``client.run(worker_cache)``)."""
    with _SCENES_LOCK:
        return {"scenes": list(_SCENES), "builds": _STATE["builds"]}


def forget_scenes() -> int:
    """Drop the scenes this process keeps (run it on the workers: ``client.run(forget_scenes)``,
    e.g. to time a bake that builds its Embree scenes). Returns how many there were."""
    with _SCENES_LOCK:
        n = len(_SCENES)
        _SCENES.clear()
        _BUILT.clear()
    return n


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except Exception:                        # run outside a worker (tests, a local client)
        return "local"


def _trace_task(scene: BakeScene, key: str, settings: BakeSettings, spec) -> _Done:
    t0 = time.perf_counter()
    rows = bake_chunk(_scene_here(scene, key, settings.traced), settings, spec)
    return _Done(rows, _worker_address(), time.perf_counter() - t0)


def _direct_task(done: _Done) -> _Done:
    """The part of an interreflected chunk the client needs: its rows without the gather."""
    return _Done(dataclasses.replace(done.rows, gather=None), done.worker, done.seconds)


def _bounce_task(done: _Done, reflected_input: np.ndarray, per_channel: bool) -> np.ndarray:
    return apply_gather(done.rows.gather, reflected_input, per_channel)


def _versions() -> dict:
    """What decides a chunk's bytes besides its inputs: the software and the CPU."""
    import platform
    import sys

    import scipy

    from .. import __version__

    try:
        from importlib.metadata import version

        embree = version("embreex")
    except Exception:
        embree = "?"
    return {"python": sys.version.split()[0], "prt": __version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "embreex": embree,
            "cpu": " ".join([platform.machine(), *_vector_extensions()])}


def _vector_extensions() -> list[str]:
    """The SIMD extensions numpy's and Embree's kernels choose between (Linux; else none)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f
                          if line.startswith(("flags", "Features"))), [])
    except OSError:
        return []
    return [x for x in ("avx2", "avx512f", "sve") if x in flags]
