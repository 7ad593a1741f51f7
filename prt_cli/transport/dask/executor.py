"""The Dask executor of :func:`prt_cli.transport.bake`: plans the chunks, scatters the
scene, streams chunks to the workers with a bounded number in flight, writes their rows as
they land, runs the bounces where the gather rows are, and reports where the work ran
(:class:`ClusterReport`). The package docstring says how and why the bytes are a local bake's."""


from __future__ import annotations

import statistics
import time
import uuid
from dataclasses import dataclass, field

import numpy as np

from ...errors import ClusterError, ParameterError, PrtError
from ..interreflect import first_bounce_input, reflected
from ..kernel import CHUNK_RAYS, BakeScene, BakeSettings, plan, row_widths
from ..local import chunk_points
from .client import GRACE_SECONDS, SCHEDULER_TIMEOUT, bounded, quiet_dask_logs
from .worker import _bounce_task, _direct_task, _trace_task, _versions, scene_key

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

def default_chunk_rays(total_rays: int, threads: int) -> int:
    """Rays per chunk for a bake of ``total_rays`` on ``threads`` worker threads
    (:data:`MAX_CHUNK_RAYS`)."""
    share = int(total_rays) // max(1, CHUNKS_PER_THREAD * int(threads))
    return int(min(MAX_CHUNK_RAYS, max(CHUNK_RAYS, share)))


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

    def lines(self, per_worker_limit: int = 8, rows: str = "points") -> list[str]:
        """The summary ``prt bake`` prints: workers, threads each, chunks (of ``rows``: the
        sample points, which ``prt bake`` names vertices or texels), rays/s per worker."""
        active = {a: w for a, w in self.workers.items() if w.chunks}
        threads = sorted({w.threads for w in self.workers.values() if w.threads})
        each = (f"{threads[0]}" if len(threads) == 1 else
                f"{threads[0]}–{threads[-1]}" if threads else "?")
        n = len(self.workers)
        head = (f"ran on Dask at {self.address}: {_plural(n, 'worker')} × {each} "
                f"thread{'s' if each != '1' else ''}, {_plural(self.chunks, 'chunk')} of ≤ "
                f"{self.chunk_vertices:,} {rows}, at most {self.peak_in_flight} in flight")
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
                chunk_rays = default_chunk_rays(scene.n_points * settings.rays_per_vertex,
                                                threads)
            size = chunk_points(settings, chunk_rays)
            specs = plan(scene.n_points, settings, size)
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
                total, direct, rays = self._run(scene_f, scene_key(scene), scene.n_points,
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
        fields.setdefault("direct", np.empty((n_vertices, row_widths(settings)["direct"])))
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
        workers = self._asking(self.client.nthreads, callback_timeout=self.timeout)
        if not workers and wait:
            try:
                bounded(self.timeout + GRACE_SECONDS, self.client.wait_for_workers, 1,
                        timeout=self.timeout)
            except TimeoutError:
                raise ClusterError(f"the Dask scheduler at {self.address} has no workers "
                                   f"(waited {self.timeout:g} s)") from None
            return self._workers(wait=False)
        return dict(workers)

    def _asking(self, call, *args, **kwargs):
        """call(*args, **kwargs), a request to the scheduler: a timeout is an unanswering
        scheduler, a closed client or connection a lost one (ClusterError either way)."""
        try:
            return call(*args, **kwargs)
        except TimeoutError:
            raise self._unanswered() from None
        except Exception as exc:
            if self.client.status != "running" or isinstance(exc, OSError) or _is_cancelled(exc):
                raise self._lost() from None
            raise

    def _scatter(self, data):
        return self._asking(bounded, self.timeout + GRACE_SECONDS, self.client.scatter, data,
                            broadcast=True, hash=False, timeout=self.timeout)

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


