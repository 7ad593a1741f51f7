"""Benchmark of split-off lights in ``prt render``: a 1080p frame with and without the sun, and
the shadow rays' throughput against the raw Embree occlusion ceiling, in the same run.

    .venv/bin/python bench/bench_lights.py [--width 1920] [--height 1080] [--repeats 5]
                                           [--light-samples 16] [--threads N] [--split]

Scene: the demo's knot over its ground plane (:func:`prt_cli.scenes.knot_on_plane`), seen by
the demo's camera; lighting: ``sky.hdr`` of ../shared/assets projected to 6 bands with its sun
split off (a generated ``prt sky`` when the assets are absent). The transport is the
closed-form one marked shadowed (the render's cost does not depend on its values).

1. The frame without lights (the same SH coefficients, the lights dropped) and with them:
   wall-clock medians; the difference is what the lights cost.
2. The frame's shadow rays, recorded once, traced again by a bare ``scene.run(...,
   query="OCCLUDED")`` loop on the same number of threads, run by run (each run shares its
   origins, as the render's caster traces them) — nothing but Embree.
3. Shadow rays per second in the render = shadow rays / (time with − time without); the
   target is ≥ 80 % of the ceiling's rays per second. Render and ceiling alternate, so both
   see the same load; ``--split`` also prints where the render's extra time goes.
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

from prt_cli import formats, scenes  # noqa: E402
from prt_cli import render as R  # noqa: E402
from prt_cli.transport import bake_unshadowed  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
BANDS = 6


def sunny_lighting():
    """(lighting with its lights, the same without, a description)."""
    from prt_cli.envmap import project_file

    path = ASSETS / "envmaps" / "sky.hdr"
    with tempfile.TemporaryDirectory() as d:
        if not path.exists():
            from prt_cli.imageio import write_image
            from prt_cli.sky import SkyParams, make_sky

            path = Path(d) / "sky.exr"
            write_image(path, make_sky(1024, SkyParams(30, 150))[0])
        p = project_file(path, BANDS, lights="auto")
        name = path.name
    lit = formats.Lighting(p.coeffs, p.meta, None, p.lights)
    return lit, formats.Lighting(p.coeffs, p.meta), name


def record_shadow_rays(renderer, lighting, camera, w, h):
    """The shadow rays of one frame, as the workers asked Embree for them (a list of batches)."""
    batches = []
    caster = renderer.caster
    original = caster.occluded

    def record(origins, dirs, tfar=math.inf, *, local=False):
        # the origins as Embree gets them: float32, in the caster's local frame
        batches.append((caster._origins(origins, local),
                        np.ascontiguousarray(dirs, np.float32)))
        return original(origins, dirs, tfar, local=local)

    caster.occluded = record
    try:
        renderer.render(lighting, camera, w, h)
    finally:
        caster.occluded = original
    return batches


def ceiling(vertices, faces, batches, threads):
    """A function timing a bare embreex occlusion loop over the recorded batches."""
    from embreex import mesh_construction as mc
    from embreex import rtcore_scene as rs

    scene = rs.EmbreeScene()
    mc.TriangleMesh(scene, np.ascontiguousarray(np.asarray(vertices, np.float32)[faces]))
    scene.run(batches[0][0][:1], batches[0][1][:1], query="OCCLUDED")    # commit first
    pool = ThreadPoolExecutor(threads)

    # the render's batches share their origins between runs of rays (RayCaster.occluded):
    # trace each run with the same origins, in pieces as the caster cuts them
    pieces = []
    for o, d in batches:
        m = len(o)
        pieces += [(o, d[k:k + m]) for k in range(0, len(d), m)]

    def run() -> float:
        t0 = time.perf_counter()
        list(pool.map(lambda b: scene.run(b[0], b[1], query="OCCLUDED"), pieces))
        return time.perf_counter() - t0

    return run, pool


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--light-samples", type=int, default=R.LIGHT_SAMPLES)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--split", action="store_true")
    args = ap.parse_args(argv)
    reps = max(3, args.repeats)
    w, h = args.width, args.height

    mesh = scenes.to_mesh(*scenes.knot_on_plane())
    transport = bake_unshadowed(mesh, BANDS)                   # a bare array: shadowed lights
    lit, unlit, name = sunny_lighting()
    camera = R.look_at((0, 1.9, 6.8), (0, 0.45, 0), fov=52)
    print(f"lights bench: knot_on_plane ({mesh.n_vertices} vertices, {mesh.n_faces} "
          f"triangles), {name} at {BANDS} bands with {len(lit.lights)} light(s) split off, "
          f"{w}x{h} at 1 spp, {args.light_samples} light samples")
    shading = {"light_samples": args.light_samples}
    with R.Renderer(mesh, transport, threads=args.threads, shading=shading) as r:
        threads = r.n_threads
        batches = record_shadow_rays(r, lit, camera, w, h)
        n_shadow = sum(len(b[1]) for b in batches)
        run_ceiling, pool = ceiling(r.caster.local(r.vertices), r.faces, batches, threads)
        r.render(unlit, camera, w, h)                            # warm-up
        run_ceiling()
        without, with_, ceil, traced, shade, shade0 = [], [], [], [], [], []
        cpu_without, cpu_with, cpu_ceil = [], [], []
        for _ in range(reps):
            c0 = time.process_time()
            res0 = r.render(unlit, camera, w, h)
            c1 = time.process_time()
            res = r.render(lit, camera, w, h)
            c2 = time.process_time()
            ceil.append(run_ceiling())
            c3 = time.process_time()
            without.append(res0.timings["total"])
            with_.append(res.timings["total"])
            traced.append(res.timings["rays"])
            shade.append(res.timings["shade"])
            shade0.append(res0.timings["shade"])
            cpu_without.append(c1 - c0)
            cpu_with.append(c2 - c1)
            cpu_ceil.append(c3 - c2)
        pool.shutdown()
    assert res.timings["shadow_rays"] == n_shadow
    t0, t1, tc = (statistics.median(x) for x in (without, with_, ceil))
    extra = t1 - t0
    cpu_extra = statistics.median(cpu_with) - statistics.median(cpu_without)
    cpu_c = statistics.median(cpu_ceil)
    hits = res.coverage * w * h
    print(f"  threads {threads}; {hits / 1e6:.2f} M hits, {n_shadow / 1e6:.2f} M shadow rays "
          f"({n_shadow / hits:.1f} per hit); medians of "
          f"{reps}")
    print(f"  {'':40s}{'wall s':>10s}{'M rays/s':>12s}{'CPU s':>10s}")
    print(f"  {'render without lights':40s}{t0:10.4f}{'':12s}"
          f"{statistics.median(cpu_without):10.4f}")
    print(f"  {'render with lights':40s}{t1:10.4f}{'':12s}{statistics.median(cpu_with):10.4f}"
          f"   ({t1 / t0:.2f}x the time)")
    print(f"  {'the lights (with − without)':40s}{extra:10.4f}{n_shadow / extra / 1e6:12.2f}"
          f"{cpu_extra:10.4f}")
    print(f"  {'raw embreex occlusion ceiling':40s}{tc:10.4f}{n_shadow / tc / 1e6:12.2f}"
          f"{cpu_c:10.4f}")
    print(f"  {'shadow-ray efficiency (ceiling / lights)':40s}{tc / extra:10.1%}{'':12s}"
          f"{cpu_c / cpu_extra:10.1%}   (target ≥ 80 % wall; CPU time is steadier on a busy "
          "machine)")
    if args.split:
        print(f"  thread-seconds with lights: rays {statistics.median(traced):.4f} (primary + "
              f"shadow), shading {statistics.median(shade):.4f} (without lights "
              f"{statistics.median(shade0):.4f})")


if __name__ == "__main__":
    main()
