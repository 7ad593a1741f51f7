"""Ray throughput of the shadowed bake against the raw embreex occlusion ceiling, same run.

    .venv/bin/python bench/bench_raycast.py [--mesh MESH] [--samples 256] [--threads N]
                                            [--repeats 3]

1. The bake: :func:`prt_cli.transport.bake` in shadowed mode on ``--threads`` threads, each
   running whole chunks of the kernel (ray generation, occlusion through a single-threaded
   :class:`~prt_cli.raycast.RayCaster`, SH projection and rotation — everything but loading
   the mesh and building the BVH, which both sides share), rays / second.
2. The ceiling: the very same rays (recorded from one bake), traced by a bare
   ``scene.run(origins, dirs, query="OCCLUDED")`` loop over the same batches (one per block of
   the kernel) on a thread pool of the same size — nothing but Embree and embreex's argument
   handling.

Efficiency = bake throughput / ceiling throughput (target ≥ 85 %). The two are measured
alternately so both see the same machine load; figures are medians of ``--repeats`` runs.
The mesh defaults to the Stanford dragon of ../shared/assets (50 k vertices, 100 k faces).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import transport  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402
from prt_cli.parallel import available_cores  # noqa: E402
from prt_cli.raycast import RayCaster  # noqa: E402

DEFAULT_MESH = REPO.parent / "shared" / "assets" / "meshes" / "dragon_luke.obj"


class RecordingCaster(RayCaster):
    """A RayCaster that keeps a copy of every batch it is asked to trace."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.batches = []

    def occluded_async(self, origins, dirs, tfar=float("inf"), *, local=False):
        # the origins as Embree gets them: float32, in the caster's local frame
        self.batches.append((self._origins(origins, local).copy(),
                             np.ascontiguousarray(dirs, np.float32).copy()))
        return super().occluded_async(origins, dirs, tfar, local=local)


def ceiling(caster: RayCaster, pool, pieces) -> float:
    """Seconds for a bare scene.run loop over the recorded pieces on ``pool``."""
    scene = caster._scene

    def job(od):
        scene.run(od[0], od[1], query="OCCLUDED")

    t = time.perf_counter()
    if pool is None:
        for p in pieces:
            job(p)
    else:
        list(pool.map(job, pieces))
    return time.perf_counter() - t


def against_ceiling(mesh, bake, threads: int, repeats: int):
    """Time ``bake(caster)`` (a shadowed bake of ``mesh`` through the given single-threaded
    caster) against the raw occlusion ceiling of the very rays it traces: the rays are
    recorded once, cut into the pieces one RayCaster call traces, and a bare ``scene.run``
    loop over them on a pool of ``threads`` runs right after each bake, so both see the same
    machine. Returns (rays, median bake seconds, median ceiling seconds)."""
    # Single-threaded casters, as the kernel builds them: each chunk traces on its own thread.
    rec = RecordingCaster(mesh.vertices, mesh.faces, threads=1)
    bake(rec)
    pieces = [(o[a:b], d[a:b]) for o, d in rec.batches for a, b in rec._spans(len(o))]
    n_rays = sum(len(p[0]) for p in pieces)
    rec.close()
    caster = RayCaster(mesh.vertices, mesh.faces, threads=1)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    t_bake, t_ceil = [], []
    try:
        for _ in range(repeats):
            t = time.perf_counter()
            bake(caster)
            t_bake.append(time.perf_counter() - t)
            t_ceil.append(ceiling(caster, pool, pieces))
    finally:
        caster.close()
        if pool is not None:
            pool.shutdown()
    return n_rays, statistics.median(t_bake), statistics.median(t_ceil)


def print_efficiency(label: str, n_rays: int, tb: float, tc: float) -> None:
    """The bake's and the ceiling's rays per second and their ratio, one line each."""
    width = max(len(label), len("raw embreex ceiling"))
    print(f"  {label:{width}s} : {tb:6.3f} s  {n_rays / tb / 1e6:6.2f} M rays/s")
    print(f"  {'raw embreex ceiling':{width}s} : {tc:6.3f} s  {n_rays / tc / 1e6:6.2f} M rays/s")
    print(f"  {'efficiency':{width}s} : {100 * tc / tb:5.1f} %  (target >= 85 %)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=str(DEFAULT_MESH))
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if not Path(args.mesh).exists():
        print(f"skip: mesh {args.mesh} not found")
        return
    mesh = load_mesh(args.mesh)
    threads = args.threads or available_cores()
    n_rays, tb, tc = against_ceiling(
        mesh, lambda caster: transport.bake(mesh, "shadowed", 4, args.samples, seed=0,
                                            caster=caster, threads=threads),
        threads, args.repeats)
    print(f"mesh {Path(args.mesh).name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces; "
          f"{args.samples} samples; {threads} threads; {n_rays / 1e6:.1f} M rays; "
          f"medians of {args.repeats}")
    print_efficiency("prt bake --mode shadowed", n_rays, tb, tc)


if __name__ == "__main__":
    main()
