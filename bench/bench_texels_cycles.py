"""prt per texel against Blender Cycles: the direct diffuse light of the Stanford bunny over a
2-triangle ground under apartment.hdr, baked into the same atlas by both, each against an
independent converged reference; CPU time at equal error.

    .venv/bin/python bench/bench_texels_cycles.py [--texels 256] [--reference-samples 8192]
        [--bands 6,8,12,16] [--samples 16,...,1024] [--cycles-samples 1,4,...,512]
        [--repeats 3] [--adaptive]

(≈ 8 minutes on a quiet 2-core machine; ``--reference-samples 2048 --repeats 1`` for a
quick look.)

- **The scene**: ../shared/assets' bunny (69 k triangles) on a ground of 2 triangles four
  times its size, one xatlas atlas of ``--texels`` N for both bakers, built once and counted
  in neither's time.
- **The reference**: E/π at each texel's sample point by brute-force Monte Carlo with Embree
  and numpy (tests/mc_reference.py's stratified importance sampler of the map's pixels,
  ``--reference-samples`` per texel, twice with independent seeds) — none of prt's SH,
  transport or sampler, nor Cycles'. The two halves' mean is the reference; their
  difference gives its own noise, σ_ref = rms(A − B)/2, which is taken out of every error
  below in quadrature (e_true = √(e² − σ_ref²)).
- **The error**: relative RMS over the texels that, with their 4 neighbours, have their
  centres inside triangles (where both bakers sample the same surface point).
- **prt** (its best per target): for each band count of ``--bands`` and each ray count of
  ``--samples``, ``prt project`` of the map at that many bands (apartment.hdr has no light
  bright and compact enough to split off: its windows are at most 15× its mean), a
  shadowed per-texel bake (the lattice sampler, prt's default) and the lightmap
  (:meth:`prt_cli.render.texel.TexelShader.atlas_image`, the white surface's exit radiance
  E/π). CPU seconds (``time.process_time``: both threads) of the three, the bake's own
  Embree scene and sample points included; medians of ``--repeats``.
- **Cycles** (bpy, bench/cycles_bake.py): a DIFFUSE bake of the DIRECT pass without COLOR
  (E/π) into the same atlas at S samples a texel, the CPU seconds of the bake operator (both
  render threads; its scene sync, BVH build and world importance map included, as prt's
  Embree scene is), medians of ``--repeats``. Its settings: Cycles' defaults for a bake (the
  tabulated Sobol pattern, no clamping); adaptive sampling off (``--adaptive`` adds a sweep
  of its noise threshold at 1,024 samples, to show it does not help here) and no denoiser
  (Cycles denoises renders, not bakes). Cycles jitters its samples within each texel's
  footprint; the centre reference does not penalise it (at 512 samples it is 0.57 % off the
  centre reference and 0.66 % off a footprint-averaged one, measured once).
- **At equal error**: the CPU time at 2 % and at 1 % is interpolated log-log between the two
  runs that bracket it; prt's is the least over its band counts (the band count named). Both
  sides' set-up (the time at the fewest samples: Cycles' at 1 sample, prt's Embree scene and
  points) is printed, and the ratio is given with it (what a user waits) and without it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from prt_cli import atlas, scenes  # noqa: E402
from prt_cli.atlas.bake import bake_texels  # noqa: E402
from prt_cli.envmap import load_envmap, project_file  # noqa: E402
from prt_cli.formats import Transport  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402

ASSETS = REPO.parent / "shared" / "assets"
BLENDER = REPO / ".venv-blender" / "bin" / "python"
PRT_SAMPLES = (16, 32, 64, 128, 256, 512, 1024)
PRT_BANDS = (6, 8, 12, 16)
CYCLES_SAMPLES = (1, 4, 8, 16, 32, 64, 128, 256, 512)
ADAPTIVE_THRESHOLDS = (0.05, 0.02, 0.01, 0.005)
TARGETS = (0.02, 0.01)


def bunny_on_ground():
    bunny = load_mesh(ASSETS / "meshes" / "stanford-bunny.obj")
    v = bunny.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    size = 4.0 * float(np.max(hi - lo))
    cx, cz = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[2] + hi[2])
    g = np.array([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], float) * [size / 2, 0, size / 2]
    g += [cx, lo[1], cz]
    ground = (g, np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0, 1.0, 0], (4, 1)))
    return scenes.to_mesh(*scenes.merge((v, bunny.faces, bunny.normals), ground), albedo=1.0)


def interior(a: atlas.Atlas) -> np.ndarray:
    """(P,) bool: rows whose texel and its 4 neighbours have centres inside triangles."""
    from scipy import ndimage

    _, _, centre = atlas.raster.rasterise(a.corner_uv, a.size)
    cross = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool)
    keep = ndimage.binary_erosion(centre, cross, border_value=0)
    return keep.reshape(-1)[a.texel_of_row]


def reference(mesh, a, image, samples, seed=0):
    """E/π at the rows' samples, (P, 3), by the map's importance sampler."""
    from mc_reference import _MapSampler, _direct
    from prt_cli.raycast import RayCaster
    from prt_cli.transport.interreflect import front_normals

    pts = atlas.texel_points(a, mesh, 1e-4 * mesh.scale)
    g = front_normals(mesh)[a.face_of_row]
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    sampler = _MapSampler(image)
    rng = np.random.default_rng(seed)
    out = np.zeros((len(pts), 3))
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        for start in range(0, len(pts), 4096):
            sl = slice(start, start + 4096)
            out[sl] = _direct(caster, sampler, pts.positions[sl], pts.normals[sl], g[sl],
                              np.ones((len(pts.positions[sl]), 3)), samples,
                              1e-5 * mesh.scale, rng)
    return out


def rel_rms(got, ref, keep):
    return math.sqrt(np.mean((got[keep] - ref[keep]) ** 2) / np.mean(ref[keep] ** 2))


def at_error(points, target):
    """CPU seconds at ``target`` error, interpolated log-log between bracketing runs
    (points: (cpu, error) in order of work); the first run's time when it is there already,
    None when no run reaches it."""
    if points and points[0][1] <= target:
        return points[0][0]
    for (c0, e0), (c1, e1) in zip(points[:-1], points[1:]):
        if e0 > target >= e1:
            t = (math.log(e0) - math.log(target)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(c0) + t * (math.log(c1) - math.log(c0)))
    return None


def prt_lightmap(mesh, a, hdr, n_bands, samples, threads):
    """prt project + bake --texels + the lightmap: the (N, N, 3) image of E/π."""
    from prt_cli.render.surface import resolve_surface
    from prt_cli.render.texel import TexelShader

    p = project_file(hdr, n_bands)
    res = bake_texels(mesh, a, "shadowed", n_bands, samples, seed=1, threads=threads)
    t = Transport(res.transport, {**res.meta, "kind": res.kind}, None, res.arrays)
    shader = TexelShader(resolve_surface(mesh, "vertex"), t)
    return shader.atlas_image(np.asarray(p.coeffs, np.float64)), len(p.lights)


def run_cycles(mesh, a, hdr, samples, threads, configs):
    """{config: {S: (cpu seconds, image (N, N, 3))}} from bench/cycles_bake.py, or None."""
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp, "scene.npz")
        np.savez(scene, vertices=mesh.vertices, normals=mesh.normals, faces=mesh.faces,
                 atlas_uv=a.corner_uv, size=np.int64(a.size), hdr=np.array(str(hdr)),
                 samples=np.array(samples), threads=np.int64(threads),
                 settings=np.array(json.dumps(configs)))
        out = Path(tmp, "baked.npz")
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        r = subprocess.run([str(BLENDER), str(REPO / "bench" / "cycles_bake.py"), str(scene),
                            str(out)], capture_output=True, text=True, env=env)
        if r.returncode != 0:
            print(f"Cycles failed:\n{(r.stderr or r.stdout)[-3000:]}")
            return None
        with np.load(out) as got:
            return {name: {s: (float(got[f"{name}/cpu_{s}"]), got[f"{name}/image_{s}"])
                           for s in samples} for name in configs}


def blender_version() -> str:
    r = subprocess.run([str(BLENDER), "-c", "import bpy; print(bpy.app.version_string)"],
                       capture_output=True, text=True)
    return (r.stdout.strip().splitlines() or ["?"])[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--texels", type=int, default=256)
    ap.add_argument("--reference-samples", type=int, default=8192,
                    help="samples a texel of each of the reference's two halves")
    ap.add_argument("--bands", default=",".join(map(str, PRT_BANDS)))
    ap.add_argument("--samples", default=",".join(map(str, PRT_SAMPLES)))
    ap.add_argument("--cycles-samples", default=",".join(map(str, CYCLES_SAMPLES)))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--adaptive", action="store_true",
                    help="also Cycles with adaptive sampling, noise thresholds "
                         + ", ".join(map(str, ADAPTIVE_THRESHOLDS)))
    args = ap.parse_args()
    bands = [int(b) for b in args.bands.split(",")]
    samples = [int(s) for s in args.samples.split(",")]
    cycles_samples = [int(s) for s in args.cycles_samples.split(",")]
    hdr = ASSETS / "envmaps" / "apartment.hdr"
    if not hdr.exists() or not BLENDER.exists():
        print("skip: needs ../shared/assets and .venv-blender (make clients)")
        return
    print(f"load: {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} "
          f"{os.getloadavg()[2]:.1f} (uptime's 1, 5, 15 min)")
    mesh = bunny_on_ground()
    a = atlas.build_atlas(mesh, args.texels, "xatlas")
    keep = interior(a)
    print(f"bunny on a 2-triangle ground: {mesh.n_faces:,} faces, {a.size}x{a.size} atlas, "
          f"{a.n_texels:,} texels, {int(keep.sum()):,} interior ones compared")
    t = time.perf_counter()
    image = load_envmap(hdr).image
    ref_a = reference(mesh, a, image, args.reference_samples, seed=0)
    ref_b = reference(mesh, a, image, args.reference_samples, seed=1)
    ref = 0.5 * (ref_a + ref_b)
    noise = 0.5 * rel_rms(ref_a, ref_b, keep)
    print(f"reference: 2 x {args.reference_samples} importance samples a texel "
          f"({time.perf_counter() - t:.0f} s); its own noise {100 * noise:.2f} % (the halves "
          f"differ by {100 * 2 * noise:.2f} %); errors below are measured, and in brackets "
          "with that noise taken out in quadrature")

    def error(img):
        e = rel_rms(img.reshape(-1, 3)[a.texel_of_row], ref, keep)
        return e, math.sqrt(max(e * e - noise * noise, 0.0))

    prt_points = {}
    for nb in bands:
        prt_points[nb] = []
        for s in samples:
            cpus = []
            for _ in range(args.repeats):
                c0 = time.process_time()
                img, n_lights = prt_lightmap(mesh, a, hdr, nb, s, args.threads)
                cpus.append(time.process_time() - c0)
            cpu = statistics.median(cpus)
            e, true = error(img)
            prt_points[nb].append((cpu, true))
            print(f"  prt {nb:2d} bands {s:5d} rays a texel: {cpu:7.2f} CPU s, {100 * e:5.2f} % "
                  f"({100 * true:.2f} %)", flush=True)
    prt_setup = min(c for pts in prt_points.values() for c, _ in pts)

    configs = {"plain": {}}
    if args.adaptive:
        configs.update({f"adaptive {th:g}": {"use_adaptive_sampling": True,
                                             "adaptive_threshold": th}
                        for th in ADAPTIVE_THRESHOLDS})
    runs = []
    for _ in range(args.repeats):
        got = run_cycles(mesh, a, hdr, cycles_samples, args.threads, {"plain": {}})
        if got is None:
            return
        runs.append(got["plain"])
    print(f"Cycles {blender_version()} (bpy), {args.threads} threads:")
    cycles_points = []
    for s in cycles_samples:
        cpu = statistics.median(r[s][0] for r in runs)
        e, true = error(runs[0][s][1])
        cycles_points.append((cpu, true))
        print(f"  Cycles {s:5d} samples:          {cpu:7.2f} CPU s, {100 * e:5.2f} % "
              f"({100 * true:.2f} %)", flush=True)
    cycles_setup = cycles_points[0][0]
    if args.adaptive:
        extra = {k: v for k, v in configs.items() if k != "plain"}
        got = run_cycles(mesh, a, hdr, [1024], args.threads, extra)
        for name in extra if got else ():
            cpu, img = got[name][1024]
            e, true = error(img)
            print(f"  Cycles {name}, at most 1024 samples: {cpu:7.2f} CPU s, {100 * e:5.2f} % "
                  f"({100 * true:.2f} %)")
    print(f"set-up: Cycles {cycles_setup:.2f} CPU s (its bake at {cycles_samples[0]} "
          f"sample{'s' if cycles_samples[0] > 1 else ''}), prt {prt_setup:.2f} CPU s (its "
          f"cheapest run)")
    # the runs in order of work, for the interpolation; Cycles' set-up run is not one
    cyc = cycles_points[1:] if cycles_samples[0] == 1 else cycles_points
    for target in TARGETS:
        b_ = at_error(cyc, target)
        best = None
        for nb in bands:
            a_ = at_error(prt_points[nb], target)
            if a_ is not None and (best is None or a_ < best[0]):
                best = (a_, nb)
        if best is None or b_ is None:
            print(f"at {100 * target:g} %: prt {best and f'{best[0]:.2f} CPU s'}, Cycles "
                  f"{b_ and f'{b_:.2f} CPU s'}: not bracketed")
            continue
        a_, nb = best
        net_a, net_b = max(a_ - prt_setup, 1e-3), max(b_ - cycles_setup, 1e-3)
        print(f"at {100 * target:g} % (noise taken out): prt {a_:.2f} CPU s ({nb} bands), "
              f"Cycles {b_:.2f} CPU s: {b_ / a_:.1f}x less CPU for prt; set-up taken out of "
              f"both: {net_a:.2f} against {net_b:.2f} CPU s, {net_b / net_a:.1f}x")


if __name__ == "__main__":
    main()
