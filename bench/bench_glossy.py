"""Glossy PRT: bake throughput against the raw occlusion ceiling, a 1080p frame against the
diffuse one, and the memory of 100 k vertices at 6 bands, raw and CPCA — all in one run.

    .venv/bin/python bench/bench_glossy.py [--mesh MESH] [--samples 256] [--bands 6]
                                           [--threads N] [--repeats 5]
                                           [--skip-memory | --memory-only]

1. Memory (first, while this process is small: a child's peak RSS includes its parent's at
   the fork): a 100 k-vertex knot on a plane (:func:`prt_cli.scenes.knot_on_plane`) baked by
   ``prt bake --mode glossy`` in a child process, raw float32, float16 and ``--compress 64:8``:
   the file's members, the file size and the child's peak resident memory (getrusage), beside
   what the n² × n² matrices would take and a shadowed bake of the same mesh for scale.

2. Bake: :func:`prt_cli.transport.bake` in glossy mode (visibility at 2n − 1 bands, the
   diffuse part beside it) on ``--threads`` threads, next to the ceiling: the very rays it
   traced (recorded from one bake) through a bare ``scene.run(..., query="OCCLUDED")`` loop on
   a pool of the same size (bench_raycast.py's ceiling). The shadowed bake of the same mesh is
   printed beside it. Efficiency = ceiling time / glossy bake time (target ≥ 80 %); the runs
   alternate, so all see the same machine load; medians of ``--repeats``, and the medians of
   the per-repeat ratios of wall and of CPU time (process time: not the other processes'
   turns on a shared machine's cores).
3. Frame: one 1920×1080 frame at 1 spp of the same mesh, glossy (ks 0.3, s = 11) against the
   diffuse shader on the same diffuse part, under 6-band SH alone and with one split-off light
   (16 shadow rays per pixel); medians of ``--repeats``, alternated.

The mesh defaults to the Stanford dragon of ../shared/assets (50 k vertices, 100 k faces).
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_raycast import DEFAULT_MESH, RecordingCaster, ceiling  # noqa: E402

from prt_cli import render as R  # noqa: E402
from prt_cli import scenes, transport  # noqa: E402
from prt_cli.formats import Lighting, Transport  # noqa: E402
from prt_cli.lights import Lights, solid_angle  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402
from prt_cli.parallel import available_cores  # noqa: E402
from prt_cli.raycast import RayCaster  # noqa: E402


#: A child running the CLI that prints its own peak resident memory (KiB) as its last line.
PEAK_RSS = ("import resource, sys\nfrom prt_cli.cli import cli\ntry:\n"
            "    cli.main(sys.argv[1:], standalone_mode=False)\nfinally:\n"
            "    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)")


def mb(n_bytes: float) -> str:
    return f"{n_bytes / 1e6:8.1f} MB"


def bench_bake(mesh, args, threads):
    rec = RecordingCaster(mesh.vertices, mesh.faces, threads=1)
    transport.bake(mesh, "glossy", args.bands, args.samples, seed=0, caster=rec,
                   threads=threads)
    pieces = [(o[a:b], d[a:b]) for o, d in rec.batches for a, b in rec._spans(len(o))]
    n_rays = sum(len(p[0]) for p in pieces)
    rec.batches = []
    caster = RayCaster(mesh.vertices, mesh.faces, threads=1)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    t_glossy, t_shadowed, t_ceil, ratios, cpu_ratios = [], [], [], [], []
    res = None
    for _ in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        res = transport.bake(mesh, "glossy", args.bands, args.samples, seed=0, caster=caster,
                             threads=threads)
        t_glossy.append(time.perf_counter() - t)
        c_glossy = time.process_time() - c
        c = time.process_time()
        t_ceil.append(ceiling(caster, pool, pieces))
        ratios.append(t_ceil[-1] / t_glossy[-1])
        cpu_ratios.append((time.process_time() - c) / c_glossy)
        t = time.perf_counter()
        transport.bake(mesh, "shadowed", args.bands, args.samples, seed=0, caster=caster,
                       threads=threads)
        t_shadowed.append(time.perf_counter() - t)
    tg, ts, tc = (statistics.median(x) for x in (t_glossy, t_shadowed, t_ceil))
    print(f"2. bake: {mesh.n_vertices} vertices, {mesh.n_faces} faces; {args.bands} bands "
          f"(visibility {(2 * args.bands - 1) ** 2} per vertex); {args.samples} samples; "
          f"{threads} threads; {n_rays / 1e6:.1f} M rays; medians of {args.repeats}")
    print(f"  prt bake --mode glossy   : {tg:6.3f} s  {n_rays / tg / 1e6:6.2f} M rays/s")
    print(f"  prt bake --mode shadowed : {ts:6.3f} s  {n_rays / ts / 1e6:6.2f} M rays/s")
    print(f"  raw embreex ceiling      : {tc:6.3f} s  {n_rays / tc / 1e6:6.2f} M rays/s")
    print(f"  glossy efficiency        : {100 * tc / tg:5.1f} %  (target >= 80 %)")
    # On a shared machine the load can change between the parts of a run; a repeat's glossy
    # bake and ceiling run back to back, and CPU time does not count the other processes'
    # turns on the cores: both ratios below are medians over the repeats.
    print(f"  per repeat, median       : {100 * statistics.median(ratios):5.1f} % of the "
          f"ceiling's wall time, {100 * statistics.median(cpu_ratios):5.1f} % of its CPU time")
    caster.close()
    rec.close()
    if pool is not None:
        pool.shutdown()
    return Transport(res.transport, {"kind": "glossy", "mode": "glossy"}, None, res.arrays)


def bench_frame(mesh, glossy_t, args, threads):
    nb = args.bands
    rng = np.random.default_rng(0)
    c = rng.normal(size=(nb * nb, 3)) * 0.2
    c[0] += math.sqrt(4 * math.pi)
    sun = Lights([[0.48, 0.8, 0.36]], [[2000.0, 1900.0, 1700.0]],
                 [float(solid_angle(np.radians(0.27)))])
    diffuse_t = Transport(glossy_t.transport, {"kind": "diffuse", "mode": "shadowed"})
    width, height = 1920, 1080
    cam = R.frame_bounding_sphere(mesh.vertices, width, height, fov=40.0)
    shading = {"specular": (0.3, 0.3, 0.3), "exponent": 11.0}
    renderers = {"diffuse": R.Renderer(mesh, diffuse_t, threads=threads),
                 "glossy": R.Renderer(mesh, glossy_t, threads=threads, shading=shading)}
    print(f"3. frame: {width}x{height}, 1 spp, {nb} bands, {threads} threads; "
          f"medians of {args.repeats}")
    for label, lighting in (("SH only", c), ("SH + 1 light", Lighting(c, {}, None, sun))):
        times = {k: [] for k in renderers}
        for _ in range(args.repeats):
            for k, r in renderers.items():
                t = time.perf_counter()
                r.render(lighting, cam, width, height)
                times[k].append(time.perf_counter() - t)
        td, tg = statistics.median(times["diffuse"]), statistics.median(times["glossy"])
        print(f"  {label:13s}: diffuse {td:6.3f} s, glossy {tg:6.3f} s "
              f"({tg / td:4.2f}x the diffuse frame)")
    for r in renderers.values():
        r.close()


def bench_memory(args, threads):
    import trimesh

    from prt_cli.formats import read_npz

    v, f, n = scenes.knot_on_plane(n_along=2400, n_around=40)
    nb = 6
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        obj = d / "knot100k.ply"
        trimesh.Trimesh(v, f, vertex_normals=n, process=False).export(obj)
        nv = len(v)
        w = (2 * nb - 1) ** 2
        print(f"1. memory: knot on a plane, {nv} vertices, {len(f)} faces, {nb} bands, "
              f"64 samples, {threads} threads (the bake's memory does not depend on samples)")
        print(f"  n² x n² matrices, float32 : {mb(nv * nb ** 4 * 4)}  (packed upper "
              f"triangle {mb(nv * nb * nb * (nb * nb + 1) // 2 * 4)})")
        for label, extra in (("shadowed", ["--mode", "shadowed"]),
                             ("raw float32", ["--mode", "glossy"]),
                             ("raw float16", ["--mode", "glossy", "--storage", "float16"]),
                             ("CPCA 64:8", ["--mode", "glossy", "--compress", "64:8"])):
            out = d / f"{label.replace(' ', '_').replace(':', '_')}.npz"
            cmd = [sys.executable, "-c", PEAK_RSS, "-q", "bake", str(obj), "-o", str(out),
                   "--bands", str(nb), "--samples", "64", "--threads", str(threads), *extra]
            t = time.perf_counter()
            run = subprocess.run(cmd, check=True, capture_output=True, text=True)
            dt = time.perf_counter() - t
            peak = int(run.stderr.strip().splitlines()[-1]) * 1024
            data = read_npz(out)
            members = {k: a.nbytes for k, a in data.items()
                       if isinstance(a, np.ndarray) and a.ndim >= 1 and k != "transport"
                       and a.dtype.kind in "fi" and a.size > 16}
            glossy_bytes = sum(members.values())
            print(f"  {label:12s}: glossy members {mb(glossy_bytes)} "
                  f"({glossy_bytes / nv:6.0f} B/vertex), file {mb(out.stat().st_size)}, "
                  f"diffuse part {mb(data['transport'].nbytes)}, bake peak RSS "
                  f"{mb(peak)}, {dt:5.1f} s")
        print(f"  (visibility {w} numbers per vertex holds the {nb * nb}x{nb * nb} matrix "
              f"exactly)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=str(DEFAULT_MESH))
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--bands", type=int, default=6)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--memory-only", action="store_true")
    args = ap.parse_args()
    threads = args.threads or available_cores()
    # The memory first: a child's peak RSS on Linux includes what this process held when it
    # forked (ru_maxrss survives exec), so it is measured while this process is still small.
    if not args.skip_memory:
        bench_memory(args, threads)
    if args.memory_only:
        return
    if Path(args.mesh).exists():
        mesh = load_mesh(args.mesh)
    else:
        print(f"(mesh {args.mesh} not found: a generated blob instead)")
        v, f, n = scenes.blob(6)
        mesh = scenes.to_mesh(v, f, n)
    glossy_t = bench_bake(mesh, args, threads)
    bench_frame(mesh, glossy_t, args, threads)


if __name__ == "__main__":
    main()
