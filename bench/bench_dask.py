"""The bake on a Dask cluster against the threaded bake, its per-chunk overhead, and what it
projects for larger clusters (docs/benchmarks.md, docs/cluster.md).

    .venv/bin/python bench/bench_dask.py [--side 1000] [--samples 64] [--repeats 3]
        [--workers 2 --worker-threads 1]

- ``throughput``: a shadowed bake (4 bands) of a wavy height field of side² vertices
  (1,000,000 by default) on this machine's threads (2) and on a local Dask cluster of 2 worker
  processes × 1 thread, interleaved, medians of ``--repeats``; the ratio of their ray
  throughputs (target ≥ 0.8×) and whether the transports are byte-identical. Each Dask bake
  starts from workers that hold no scene, so it builds its Embree scene on each worker, as the
  threaded bake builds its one.
- ``overhead``: what a chunk costs besides its rays, measured — the round trip of an empty
  task through the scheduler (tasks/s with the executor's in-flight bound), serialising and
  deserialising one chunk's rows, the client's own time per chunk in the bakes above, and the
  workers' idle time per chunk (threads × wall − time in tasks).
- ``projection``: Amdahl's law from those figures for 16, 64 and 256 workers of one thread
  each, for this bake and for a 10-million-vertex scan at 1,024 samples (10¹⁰ rays: the bake
  a cluster is for, docs/cluster.md):
  T(W) = serial + max(rays / (W · r), chunks(W) · c), with r the measured rays/s of one
  worker thread, c the measured scheduler cost of one chunk (the scheduler hands out tasks one
  at a time) and serial the client's measured own work (planning, hashing and scattering the
  mesh, writing rows); the mesh's broadcast is modelled as ⌈log₂ W⌉ copies of the measured one.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_bake import _height_field, median_time  # noqa: E402
from prt_cli import scenes, transport  # noqa: E402
from prt_cli.transport import dask as tdask  # noqa: E402
from prt_cli.transport import kernel  # noqa: E402

N_BANDS = 4


def _noop(x):
    return x


def bake_threads(mesh, samples):
    t = time.perf_counter()
    res = transport.bake(mesh, "shadowed", N_BANDS, samples, seed=0, threads=2)
    return time.perf_counter() - t, res


def bake_dask(client, mesh, samples):
    client.run(tdask.forget_scenes)
    t = time.perf_counter()
    res = transport.bake(mesh, "shadowed", N_BANDS, samples, seed=0,
                         executor=tdask.DaskExecutor(client))
    return time.perf_counter() - t, res


def task_round_trip(client, in_flight, n=400):
    """Seconds per empty task, ``in_flight`` at a time, as the executor submits them."""
    from distributed import wait

    with client.as_current():
        t = time.perf_counter()
        pending = set()
        for i in range(n):
            pending.add(client.submit(_noop, i, pure=False))
            if len(pending) >= in_flight:
                done, pending = wait(pending, return_when="FIRST_COMPLETED")
                for f in done:
                    f.result()
        for f in pending:
            f.result()
        return (time.perf_counter() - t) / n


def serialisation(mesh, samples, chunk_vertices, repeats=20):
    """(serialise + deserialise seconds, bytes, vertices) of one chunk's rows as Dask sends
    them (pickle protocol 5, the arrays as out-of-band buffers: no copy)."""
    from distributed.protocol import deserialize, serialize

    settings = kernel.BakeSettings("shadowed", N_BANDS, samples)
    spec = kernel.plan(mesh.n_vertices, settings, chunk_vertices)[0]
    rows = kernel.ChunkRows(spec, np.random.default_rng(0).random((spec.size, N_BANDS ** 2)),
                            None, spec.size * samples)
    done = tdask.worker._Done(rows, "tcp://worker", 0.1)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        header, frames = serialize(done)
        deserialize(header, frames)
        ts.append(time.perf_counter() - t)
    size = sum(memoryview(f).nbytes for f in frames)
    return statistics.median(ts), size, spec.size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--side", type=int, default=1000, help="height field side (side² vertices)")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2,
                    help="local worker processes (default 2 × 1 thread: the cluster's own overhead, "
                         "process per core, against the threads on the same 2 cores)")
    ap.add_argument("--worker-threads", type=int, default=1,
                    help="threads per worker (1 × 2 shares one scene between the two cores, "
                         "as the threaded bake does; 2 × 1 holds one per process)")
    args = ap.parse_args()

    v, f = _height_field(args.side)
    mesh = scenes.to_mesh(v, f)
    rays = mesh.n_vertices * args.samples
    print(f"shadowed bake, {N_BANDS} bands, {args.samples} samples, wavy height field of "
          f"{mesh.n_vertices:,} vertices ({rays / 1e6:.0f} M rays); medians of {args.repeats}")

    t0 = time.perf_counter()
    nw, nt = args.workers, args.worker_threads
    with tdask.connect(workers=nw, threads=nt) as client:
        print(f"local Dask cluster of {nw} worker processes × {nt} thread(s) started in "
              f"{time.perf_counter() - t0:.2f} s")
        # Warm-up: the workers import prt, numpy and Embree on their first task.
        small = scenes.to_mesh(*scenes.sphere_on_plane(2, 16))
        transport.bake(small, "shadowed", N_BANDS, 16, executor=tdask.DaskExecutor(client))
        transport.bake(small, "shadowed", N_BANDS, 16, threads=2)

        # ------------------------------------------------------------ throughput
        local_t, dask_t, reports, same = [], [], [], True
        ref = None
        for _ in range(args.repeats):
            dt, res = bake_threads(mesh, args.samples)
            local_t.append(dt)
            ref = res.transport if ref is None else ref
            dt, res = bake_dask(client, mesh, args.samples)
            dask_t.append(dt)
            reports.append(res.stats["executor"]["cluster"])
            same &= res.transport.tobytes() == ref.tobytes()
        tl, td = statistics.median(local_t), statistics.median(dask_t)
        print("\n== throughput (whole bake call: plan, trace, write rows)")
        print(f"threads (2):              {tl:6.2f} s  {rays / tl / 1e6:6.2f} M rays/s  "
              f"(runs: {', '.join(f'{t:.2f}' for t in local_t)})")
        print(f"Dask, {nw} workers × {nt}:      {td:6.2f} s  {rays / td / 1e6:6.2f} M rays/s  "
              f"(runs: {', '.join(f'{t:.2f}' for t in dask_t)})")
        print(f"ratio Dask / threads:     {tl / td:.2f}×  (target ≥ 0.8×); transport "
              f"byte-identical: {same}")
        rep = reports[len(reports) // 2]
        print("\n".join("  " + line for line in rep.lines()))

        # ------------------------------------------------------------ overhead
        in_flight = rep.in_flight
        rt = statistics.median(task_round_trip(client, in_flight) for _ in range(3))
        ser, nbytes, chunk_v = serialisation(mesh, args.samples, rep.chunk_vertices)
        chunks = statistics.median(r.chunks for r in reports)
        client_per_chunk = statistics.median(r.client_seconds / r.chunks for r in reports)
        idle = statistics.median(
            (sum(w.threads for w in r.workers.values()) * r.trace_seconds
             - sum(w.busy_seconds for w in r.workers.values())) / r.chunks for r in reports)
        busy = [w.busy_seconds for r in reports for w in r.workers.values() if w.chunks]
        wrays = [w.rays for r in reports for w in r.workers.values() if w.chunks]
        per_thread = statistics.median(r_ / b for r_, b in zip(wrays, busy))
        chunk_rays = rep.chunk_vertices * args.samples
        chunk_work = chunk_rays / per_thread
        scatter = statistics.median(r.scatter_seconds for r in reports)
        print("\n== overhead per chunk")
        print(f"empty task through the scheduler, {in_flight} in flight: {rt * 1e3:.2f} ms "
              f"({1 / rt:.0f} tasks/s)")
        print(f"serialise + deserialise one chunk's rows ({chunk_v:,} vertices, {nbytes:,} "
              f"bytes): {ser * 1e6:.0f} µs")
        print(f"client's own work per chunk (submit, write rows): {client_per_chunk * 1e3:.2f} ms")
        print(f"workers idle per chunk (threads × wall − time in tasks): {idle * 1e3:.1f} ms, "
              f"against {chunk_work * 1e3:.0f} ms of tracing in a chunk of "
              f"{chunk_rays:,} rays ({int(chunks):,} chunks a bake)")
        print(f"one worker thread traces {per_thread / 1e6:.2f} M rays/s while busy; "
              f"the mesh's scatter took {scatter * 1e3:.0f} ms")

        # ------------------------------------------------------------ projection
        hash_s = median_time(lambda: tdask.scene_key(kernel.BakeScene.from_mesh(mesh)), 3)
        print("\n== projection (Amdahl), workers of one thread at the measured rate")
        print("serial on the client: hashing the mesh, scattering it, its own work per chunk; "
              "the scheduler's cost per chunk bounds the task rate")
        for name, n_v, s in (("this bake", mesh.n_vertices, args.samples),
                             ("10 M vertices × 1,024 samples", 10_000_000, 1024)):
            total = n_v * s
            scale = n_v / mesh.n_vertices
            print(f"\n{name}: {total / 1e9:.2f} G rays")
            print("| workers | chunks | serial s | parallel s | time s | speed-up vs 1 worker "
                  "| serial share |")
            print("|---|---|---|---|---|---|---|")
            t1 = None
            for w in (1, 2, 16, 64, 256):
                c_rays = tdask.default_chunk_rays(total, w)
                n_chunks = math.ceil(total / c_rays)
                serial = (hash_s * scale + scatter * scale * math.ceil(math.log2(max(w, 2)))
                          + client_per_chunk * n_chunks)
                waves = math.ceil(n_chunks / w)
                parallel = max(waves * c_rays / per_thread, n_chunks * rt)
                t = serial + parallel
                t1 = t if t1 is None else t1
                print(f"| {w} | {n_chunks:,} | {serial:.2f} | {parallel:.2f} | {t:.2f} | "
                      f"{t1 / t:.1f}× | {100 * serial / t:.0f} % |")


if __name__ == "__main__":
    main()
