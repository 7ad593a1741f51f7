"""Per-texel bakes: throughput against the raw Embree ceiling, the atlas's cost, the memory of a
2048² atlas.

    .venv/bin/python bench/bench_texels.py [--only throughput,atlas,memory] [--texels 512]
                                           [--samples 256] [--repeats 3]

1. **throughput** — :func:`prt_cli.atlas.bake.bake_texels` in shadowed mode on the demo's
   knot over its ground (``--texels`` N atlas by xatlas, built once, outside the timing: the
   bake's own work is the sample points — into their triangles, the tangent "unocclude" rays —
   the albedo, and the kernel's chunks), against the very same occlusion rays (recorded from
   one bake) traced by a bare ``scene.run`` loop on a thread pool of the same size. The two
   are measured alternately so both see the same load; medians of ``--repeats``.
2. **atlas** — :func:`prt_cli.atlas.build_atlas` (xatlas in its child process, then the
   conservative rasteriser and the gutters) of a torus knot of 10 k triangles and the Stanford
   dragon's 100 k (../shared/assets) into a 1024² atlas, and the rasteriser alone.
3. **memory** — the peak resident memory of a 2048² shadowed bake of the knot (16 samples:
   the memory does not grow with them), in a child process, beside the estimate that
   ``prt bake --texels`` checks against available memory.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from bench_raycast import against_ceiling, print_efficiency  # noqa: E402
from prt_cli import atlas, scenes  # noqa: E402
from prt_cli.atlas.bake import bake_needs, bake_texels  # noqa: E402
from prt_cli.parallel import available_cores  # noqa: E402

SECTIONS = ("throughput", "atlas", "memory")


def knot_scene(n_along: int = 320, n_around: int = 14):
    return scenes.to_mesh(*scenes.knot_on_plane(n_along, n_around, 72), albedo=0.8)


def throughput(args) -> None:
    mesh = knot_scene()
    threads = args.threads or available_cores()
    a = atlas.build_atlas(mesh, args.texels)
    n_rays, tb, tc = against_ceiling(
        mesh, lambda caster: bake_texels(mesh, a, "shadowed", 4, args.samples, seed=0,
                                         caster=caster, threads=threads),
        threads, args.repeats)
    print(f"throughput: knot on its ground ({mesh.n_faces} faces), {a.size}x{a.size} atlas, "
          f"{a.n_texels:,} texels, {args.samples} samples, {threads} threads, "
          f"{n_rays / 1e6:.1f} M rays; medians of {args.repeats}")
    print_efficiency("prt bake --texels --mode shadowed", n_rays, tb, tc)


#: xatlas set-ups compared by ``--only atlas`` (:func:`prt_cli.atlas.unwrap.unwrap`'s options):
#: the first is prt's; ``--atlas-variants`` runs the rest too.
ATLAS_VARIANTS = {
    "prt: one pass, 3-texel padding, scaled into N": {},
    "before: 2-texel padding, packed again if too large": {"padding": 2},
    "one pass at 40 % fill, scaled up into N": {"first_fill": 0.4, "padding": 2},
    "charts on a 4-texel grid (blockAlign)": {"pack": {"bilinear": True, "blockAlign": True}},
    "charts not rotated": {"pack": {"bilinear": True, "rotate_charts": False}},
    "brute-force packing": {"pack": {"bilinear": True, "bruteForce": True}},
    "larger charts (max_cost 4)": {"chart": {"max_cost": 4.0}},
}


def density_spread(a, mesh) -> float:
    """Texel density's spread over the surface: the area-weighted 90th over 10th percentile
    of each triangle's texels per unit length (1: every triangle at the same density)."""
    from prt_cli.atlas.uvs import face_areas, uv_areas

    a3 = face_areas(mesh.vertices, mesh.faces)
    auv = np.abs(uv_areas(a.corner_uv)) * a.size ** 2
    ok = (a3 > 0) & (auv > 0)
    d = np.sqrt(auv[ok] / a3[ok])
    order = np.argsort(d)
    cum = np.cumsum(a3[ok][order]) / a3[ok].sum()
    lo, hi = d[order][np.searchsorted(cum, [0.1, 0.9])]
    return float(hi / lo)


def atlas_cost(args) -> None:
    from prt_cli.atlas.unwrap import unwrap
    from prt_cli.atlas.uvs import face_areas

    size = args.atlas_size
    print(f"atlas: {size}x{size}, xatlas in its child process + rasteriser + gutters; medians "
          f"of {args.repeats}")
    meshes = [("torus knot", lambda: scenes.to_mesh(*scenes.torus_knot(n_along=358,
                                                                         n_around=14)))]
    dragon = REPO.parent / "shared" / "assets" / "meshes" / "dragon_luke.obj"
    if dragon.exists():
        from prt_cli.meshio import load_mesh

        meshes.append(("Stanford dragon", lambda: load_mesh(dragon)))
    variants = list(ATLAS_VARIANTS.items())
    if not args.atlas_variants:
        variants = variants[:2]
    for name, make in meshes:
        mesh = make()
        area = face_areas(mesh.vertices, mesh.faces)
        usable = area > 1e-12 * float(area.max())
        print(f"  {name}, {mesh.n_faces:,} triangles:")
        for label, options in variants:
            times, raster = [], []
            for _ in range(args.repeats):
                t = time.perf_counter()
                cuv, charts = unwrap(mesh.vertices, mesh.faces, size, options=options)
                t_x = time.perf_counter() - t
                t = time.perf_counter()
                a = atlas.Atlas.from_uvs(cuv, size, usable, charts=charts, source="xatlas")
                raster.append(time.perf_counter() - t)
                times.append(t_x + raster[-1])
            print(f"    {label:48s} {statistics.median(times):6.2f} s (rasteriser "
                  f"{statistics.median(raster):5.2f} s); {a.charts:,} charts, "
                  f"{100 * a.n_texels / size ** 2:4.1f} % covered, "
                  f"{a.texels_per_unit(mesh.vertices, mesh.faces):.0f} texels a unit, "
                  f"density p90/p10 {density_spread(a, mesh):.2f}", flush=True)


_MEMORY_CHILD = """
import json, resource, sys, time
sys.path.insert(0, {repo!r})
from prt_cli import atlas, scenes
from prt_cli.atlas.bake import bake_texels
mesh = scenes.to_mesh(*scenes.knot_on_plane(), albedo=0.8)
t = time.perf_counter()
a = atlas.build_atlas(mesh, {size})
t_atlas = time.perf_counter() - t
t = time.perf_counter()
r = bake_texels(mesh, a, "shadowed", 4, 16, seed=0)
print(json.dumps({{"texels": a.n_texels, "atlas_s": t_atlas, "bake_s": time.perf_counter() - t,
                  "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "faces": mesh.n_faces}}))
"""


def memory(args) -> None:
    size = 2048
    out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD.format(repo=str(REPO), size=size)],
                         capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    need = bake_needs(size, got["faces"], "shadowed", 4, 16, 0, False)
    print(f"memory: {size}x{size} atlas of the knot, shadowed, 4 bands, 16 samples: "
          f"{got['texels']:,} texels; atlas {got['atlas_s']:.1f} s, bake {got['bake_s']:.1f} s")
    print(f"  peak resident {got['peak'] / 1e9:.2f} GB (the whole process); the estimate "
          f"prt bake checks: {need / 1e9:.2f} GB (every texel counted as covered)")
    need_ir = bake_needs(size, got["faces"], "interreflected", 4, 256, 1, False)
    print(f"  interreflected at 256 samples the estimate is {need_ir / 1e9:.0f} GB (the gather "
          "matrix): refused on this machine, as it should be")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default=",".join(SECTIONS))
    ap.add_argument("--texels", type=int, default=512)
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--atlas-size", type=int, default=1024)
    ap.add_argument("--atlas-variants", action="store_true",
                    help="--only atlas: every xatlas set-up of ATLAS_VARIANTS, not only prt's "
                         "and the one before it")
    args = ap.parse_args()
    for name in args.only.split(","):
        {"throughput": throughput, "atlas": atlas_cost, "memory": memory}[name](args)


if __name__ == "__main__":
    main()
