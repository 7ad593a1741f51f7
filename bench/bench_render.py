"""Benchmark of ``prt render``: a 1080p frame against the raw Embree closest-hit ceiling.

    .venv/bin/python bench/bench_render.py [--mesh MESH] [--width 1920] [--height 1080]
                                           [--repeats 5] [--threads N] [--frames 24]

1. One frame, 1 spp: the wall-clock time of :meth:`prt_cli.render.Renderer.render` (ray
   generation, closest hits through RayCaster, per-vertex PRT radiance, Gouraud interpolation,
   image assembly) next to the ceiling: the same primary rays, generated beforehand, traced by
   a bare ``scene.run(origins, dirs, output=1)`` loop over 128 k-ray chunks on a pool of the
   same number of threads — nothing but Embree's closest-hit query and embreex's output
   arrays. Efficiency = ceiling time / render time. The two are measured alternately, so both
   see the same machine load; the figures are medians of ``--repeats`` runs. The frame is
   drawn over a constant background (``color:0,0,0``), as the ceiling leaves its misses: the
   SH background of the default (``auto`` for a lighting without a recorded map) evaluates
   the lighting's SH at every missed pixel, work the ceiling does not do, so it is timed on a
   line of its own.
2. A turntable of the demo scene (:func:`prt_cli.scenes.knot_on_plane`, the geometry of
   ``scenes/knot_on_plane.obj``): seconds per frame, first frame (which traces the primary
   rays) and the rest (which re-use them), env background of a generated sky.

The mesh defaults to the Stanford dragon of ../shared/assets (100 k triangles), else a
generated icosphere of similar size (:func:`prt_cli.scenes.icosphere`, subdivision 6). Transport: the closed-form unshadowed bake (the render
cost does not depend on how the transport was made, only on its band count).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import render as R  # noqa: E402
from prt_cli import scenes  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402
from prt_cli.raycast import CHUNK_RAYS  # noqa: E402
from prt_cli.transport import bake_unshadowed  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))


#: The measured frame's background: constant, as the ceiling leaves its misses (docstring).
BACKGROUND = "color:0,0,0"


def light(n_bands: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    c = rng.normal(size=(n_bands * n_bands, 3)) * 0.2
    c[0] += math.sqrt(4 * math.pi)
    return c


def ceiling(vertices, faces, camera, width, height, threads):
    """A function timing the bare embreex closest-hit loop over the frame's primary rays."""
    from embreex import mesh_construction as mc
    from embreex import rtcore_scene as rs

    scene = rs.EmbreeScene()
    mc.TriangleMesh(scene, np.ascontiguousarray(np.asarray(vertices, np.float32)[faces]))
    dirs = camera.row_dirs(width, height, 0, height)
    origins = np.empty_like(dirs)
    origins[:] = camera.origin.astype(np.float32)
    scene.run(origins[:1], dirs[:1], output=1)                     # commit outside the timing
    n = dirs.shape[0]
    spans = [(a, min(a + CHUNK_RAYS, n)) for a in range(0, n, CHUNK_RAYS)]
    pool = ThreadPoolExecutor(threads)

    def run() -> tuple[float, float]:
        c0, t0 = time.process_time(), time.perf_counter()
        list(pool.map(lambda ab: scene.run(origins[ab[0]:ab[1]], dirs[ab[0]:ab[1]], output=1),
                      spans))
        return time.perf_counter() - t0, time.process_time() - c0

    return run, n, pool


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=None)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--bands", type=int, default=4)
    ap.add_argument("--frames", type=int, default=24)
    args = ap.parse_args(argv)
    reps = max(3, args.repeats)

    path = args.mesh or ASSETS / "meshes" / "dragon_luke.obj"
    if Path(path).exists():
        mesh, name = load_mesh(path), Path(path).name
    else:
        mesh = scenes.to_mesh(*scenes.icosphere(6))
        name = "generated icosphere (subdivision 6)"
    T = bake_unshadowed(mesh, args.bands)
    L = light(args.bands)
    w, h = args.width, args.height
    print(f"render bench: {name}, {mesh.n_vertices} vertices, {mesh.n_faces} triangles, "
          f"{args.bands} bands, {w}x{h} at 1 spp")

    with R.Renderer(mesh, T, threads=args.threads) as r:
        cam = R.frame_bounding_sphere(r.vertices, w, h)
        threads = r.n_threads
        run_ceiling, n_rays, pool = ceiling(r.vertices, r.faces, cam, w, h, threads)
        r.render(L, cam, w, h, background=BACKGROUND)              # warm-up (pools, caches)
        run_ceiling()
        ours, ceil, rays, shade, cpu_ours, cpu_ceil = [], [], [], [], [], []
        for _ in range(reps):
            c0 = time.process_time()
            res = r.render(L, cam, w, h, background=BACKGROUND)
            cpu_ours.append(time.process_time() - c0)
            ours.append(res.timings["total"])
            rays.append(res.timings["rays"])
            shade.append(res.timings["shade"])
            wall, cpu = run_ceiling()
            ceil.append(wall)
            cpu_ceil.append(cpu)
        pool.shutdown()
        r.render(L, cam, w, h)
        default_bg = statistics.median(r.render(L, cam, w, h).timings["total"]
                                       for _ in range(reps))
    t_ours, t_ceil = statistics.median(ours), statistics.median(ceil)
    c_ours, c_ceil = statistics.median(cpu_ours), statistics.median(cpu_ceil)
    print(f"  threads {threads}; coverage {res.coverage:.1%} of {n_rays / 1e6:.2f} M primary rays; "
          f"medians of {reps}")
    print(f"  {'':34s}{'wall s':>10s}{'M rays/s':>10s}{'CPU s':>10s}")
    print(f"  {'prt render (rays + shading)':34s}{t_ours:10.4f}{n_rays / t_ours / 1e6:10.2f}"
          f"{c_ours:10.4f}")
    print(f"  {'raw embreex closest-hit ceiling':34s}{t_ceil:10.4f}{n_rays / t_ceil / 1e6:10.2f}"
          f"{c_ceil:10.4f}")
    print(f"  {'efficiency (ceiling / render)':34s}{t_ceil / t_ours:10.1%}{'':10s}"
          f"{c_ceil / c_ours:10.1%}   (target ≥ 80 % wall; CPU time is the same ratio on an "
          "idle machine, steadier on a busy one)")
    print(f"  thread-seconds inside the render: rays {statistics.median(rays):.4f}, "
          f"shading {statistics.median(shade):.4f}")
    print(f"  the same frame over the default background (the lighting's SH at every missed "
          f"pixel): {default_bg:.4f} s wall ({default_bg / t_ours:.2f}x)")

    # ---- turntable of the demo-sized scene
    from prt_cli.sky import SkyParams, make_sky

    scene, scene_name = scenes.to_mesh(*scenes.knot_on_plane()), "knot_on_plane (prt_cli.scenes)"
    tw, th, spp, frames = 320, 200, 2, args.frames
    T = bake_unshadowed(scene, args.bands)
    sky, _ = make_sky(256, SkyParams())
    env = None
    bg = "color:0,0,0"
    try:
        from prt_cli.envmap import load_envmap
        from prt_cli.imageio import write_image

        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "sky.exr"
            write_image(p, sky)
            env = load_envmap(p)
        bg = "env"
    except ImportError:
        pass
    firsts, rests = [], []
    with R.Renderer(scene, T, threads=args.threads) as r:
        cam = R.look_at((0, 3.2, 6.4), (0, -0.3, 0), (0, 1, 0), 50)
        for _ in range(reps):
            times = [res.timings["total"] for res in
                     r.turntable(L, cam, tw, th, frames, spp=spp, background=bg, env=env)]
            firsts.append(times[0])
            rests.append(statistics.mean(times[1:]))
    print(f"turntable: {scene_name} ({scene.n_vertices} vertices), {tw}x{th}, {spp} spp, "
          f"{frames} frames, background {bg}; medians of {reps}")
    print(f"  first frame (traces the primary rays) {statistics.median(firsts):.4f} s; "
          f"other frames {statistics.median(rests):.4f} s per frame "
          f"({1 / statistics.median(rests):.0f} frames/s)")


if __name__ == "__main__":
    main()
