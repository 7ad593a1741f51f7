"""prt per texel against Blender Cycles: the direct diffuse light of the Stanford bunny over a
2-triangle ground under apartment.hdr, baked into the same atlas by both, each against an
independent converged reference; CPU time at equal error.

    .venv/bin/python bench/bench_texels_cycles.py [--texels 256] [--reference-samples 4096]

- **The scene**: ../shared/assets' bunny (69 k triangles) on a ground of 2 triangles four
  times its size, one xatlas atlas of ``--texels`` N for both bakers.
- **prt**: ``prt project --bands 6`` (the map's bright lights split off, the rest in SH), a
  shadowed per-texel bake at S rays per texel, and the lights' direct light with 16 shadow rays
  each per texel — the white surface's exit radiance E/π (:func:`prt_cli.export.baked_texels`).
  CPU seconds: ``time.process_time`` of the bake and the lights (both threads).
- **Cycles** (bpy, bench/cycles_bake.py): a DIFFUSE bake of the DIRECT pass without COLOR
  (E/π) into the same atlas at S samples; its CPU seconds likewise. (Cycles averages over each
  texel's footprint where prt samples its centre; the two agree where the light is smooth.)
- **The reference**: E/π at each texel's sample by brute-force Monte Carlo with Embree and
  numpy (tests/mc_reference.py's importance sampler of the map, ``--reference-samples`` per
  texel) — none of prt's SH, transport or Cycles.
- **The error**: relative RMS over the texels that, with their 4 neighbours, have their centres
  inside triangles (where both bakers sample the same surface point), for each S, measured and
  with the reference's own noise (from a second reference of a quarter of the samples) taken
  out in quadrature; the CPU time at 2 % and 1 % is interpolated (log-log) between the two
  sample counts that bracket it. prt at 6 and 8 bands: its error has a floor, the part of the
  map that its bands and its lights (uniform caps) do not hold.
"""

from __future__ import annotations

import argparse
import math
import os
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
from prt_cli.export import baked_texels  # noqa: E402
from prt_cli.formats import Lighting, Transport  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402

ASSETS = REPO.parent / "shared" / "assets"
BLENDER = REPO / ".venv-blender" / "bin" / "python"
PRT_SAMPLES = (16, 32, 64, 128, 256, 512)
PRT_BANDS = (6, 8)
CYCLES_SAMPLES = (4, 8, 16, 32, 64, 128, 256, 512)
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
    """CPU seconds at ``target`` error, interpolated log-log between bracketing runs."""
    pts = sorted(points)                                    # (cpu, error)
    for (c0, e0), (c1, e1) in zip(pts[:-1], pts[1:]):
        if e0 >= target >= e1 and e0 > e1:
            t = (math.log(e0) - math.log(target)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(c0) + t * (math.log(c1) - math.log(c0)))
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--texels", type=int, default=256)
    ap.add_argument("--reference-samples", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    hdr = ASSETS / "envmaps" / "apartment.hdr"
    if not hdr.exists() or not BLENDER.exists():
        print("skip: needs ../shared/assets and .venv-blender (make clients)")
        return
    mesh = bunny_on_ground()
    a = atlas.build_atlas(mesh, args.texels, "xatlas")
    keep = interior(a)
    print(f"bunny on a 2-triangle ground: {mesh.n_faces:,} faces, {a.size}x{a.size} atlas, "
          f"{a.n_texels:,} texels, {int(keep.sum()):,} interior ones compared")
    t = time.perf_counter()
    ref = reference(mesh, a, load_envmap(hdr).image, args.reference_samples)
    print(f"reference: {args.reference_samples} importance samples per texel "
          f"({time.perf_counter() - t:.0f} s)")
    ref2 = reference(mesh, a, load_envmap(hdr).image, args.reference_samples // 4, seed=1)
    # var(ref2 − ref) = 4σ² + σ² for a reference of noise σ: its own share of every error below
    noise = rel_rms(ref2, ref, keep) / math.sqrt(5.0)
    print(f"  its noise: {100 * noise:.2f} % (a quarter of the samples is "
          f"{100 * rel_rms(ref2, ref, keep):.2f} % off it); errors below are measured, and in "
          "brackets with that noise taken out in quadrature")

    def error(rows):
        e = rel_rms(rows, ref, keep)
        return e, math.sqrt(max(e * e - noise * noise, 0.0))

    prt_points = {}
    for nb in PRT_BANDS:
        p = project_file(hdr, nb)
        lighting = Lighting(p.coeffs, p.meta, None, p.lights)
        prt_points[nb] = []
        for s in PRT_SAMPLES:
            c0 = time.process_time()
            res = bake_texels(mesh, a, "shadowed", nb, s, seed=1, threads=args.threads)
            t_ = Transport(res.transport, {**res.meta, "kind": res.kind}, None, res.arrays)
            light = baked_texels(mesh, t_, lighting).light
            cpu = time.process_time() - c0
            e, true = error(light.reshape(-1, 3)[a.texel_of_row])
            prt_points[nb].append((cpu, true))
            print(f"  prt {nb} bands {s:5d} rays/texel: {cpu:7.2f} CPU s, {100 * e:5.2f} % "
                  f"({100 * true:.2f} %)")

    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp, "scene.npz")
        np.savez(scene, vertices=mesh.vertices, normals=mesh.normals, faces=mesh.faces,
                 atlas_uv=a.corner_uv, size=np.int64(a.size), hdr=np.array(str(hdr)),
                 samples=np.array(CYCLES_SAMPLES), threads=np.int64(args.threads))
        out = Path(tmp, "baked.npz")
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        r = subprocess.run([str(BLENDER), str(REPO / "bench" / "cycles_bake.py"), str(scene),
                            str(out)], capture_output=True, text=True, env=env)
        if r.returncode != 0:
            print(f"Cycles failed:\n{(r.stderr or r.stdout)[-3000:]}")
            return
        got = np.load(out)
        cycles_points = []
        for s in CYCLES_SAMPLES:
            e, true = error(got[f"image_{s}"].reshape(-1, 3)[a.texel_of_row])
            cycles_points.append((float(got[f"cpu_{s}"]), true))
            print(f"  Cycles {s:5d} samples:         {cycles_points[-1][0]:7.2f} CPU s, "
                  f"{100 * e:5.2f} % ({100 * true:.2f} %)")
    for target in TARGETS:
        b_ = at_error(cycles_points, target)
        for nb in PRT_BANDS:
            a_ = at_error(prt_points[nb], target)
            if a_ is None and prt_points[nb][0][1] <= target:
                a_ = prt_points[nb][0][0]                 # already there at the fewest rays
            ratio = f"{b_ / a_:.1f}x less CPU for prt" if a_ and b_ else "not bracketed"
            print(f"at {100 * target:g} % (noise taken out): prt {nb} bands "
                  f"{a_ and f'{a_:.2f}'} CPU s, Cycles {b_ and f'{b_:.2f}'} CPU s: {ratio}")


if __name__ == "__main__":
    main()
