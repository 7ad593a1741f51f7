"""Benchmarks and measured figures of ``prt bake`` (the README's tables come from here).

    .venv/bin/python bench/bench_bake.py [--only mary,bunny,rmse,furnace,memory] [--repeats 3]

Sections (medians of ``--repeats`` runs where a time is reported):

- ``mary``: shadowed bake of the GAMES202 Mary mesh at 1,024 samples — the bake call itself and
  the whole ``prt bake`` command in a subprocess (with its printed phase times). GAMES202's C++
  reference: 8.4 s on this machine. Targets: bake ≤ 0.8 s, command ≤ 1.5 s.
- ``bunny``: interreflected, 3 bounces, 100 samples on games202_bunny.obj (reference 13.3 s;
  target ≤ 0.15 s).
- ``rmse``: sampling quality on the Stanford bunny: RMSE over all vertices and 16 coefficients
  of 256-sample shadowed transport against a 16,384-sample reference, per sampler, with and
  without the control variate (≈ 2 minutes).
- ``furnace``: white furnace (albedo 1, constant radiance 1): mean exit radiance over the
  vertices after 0 … 10 bounces for a sphere on a plane, a box open on one side and the
  Stanford dragon (dragon_luke.obj).
- ``memory``: peak RSS (``/usr/bin/time -v``) and time of the command for 10 k, 100 k and 1 M
  vertex shadowed bakes at 16 coefficients (a wavy height field, binary PLY), target ≤ 2 GB.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import scenes, transport  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402
from prt_cli.raycast import RayCaster  # noqa: E402

ASSETS = REPO.parent / "shared" / "assets" / "meshes"
PRT = [sys.executable, "-m", "prt_cli.cli"]
SQRT_4PI = math.sqrt(4 * math.pi)


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def run_command(args, timer=False):
    cmd = (["/usr/bin/time", "-v"] if timer and Path("/usr/bin/time").exists() else []) + args
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"command failed ({p.returncode}): {' '.join(args)}\n{p.stderr}")
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    phases = re.search(r"time: (.*)", p.stdout)
    return wall, (int(rss.group(1)) / 1024 if rss else None), (phases.group(1) if phases else "")


# --------------------------------------------------------------------------- sections

def bench_mary(repeats):
    path = ASSETS / "games202_mary" / "mary.obj"
    if not path.exists():
        return print("mary: skipped (asset missing)")
    mesh = load_mesh(path)
    t_bake = median_time(lambda: transport.bake(mesh, "shadowed", 4, 1024, seed=0), repeats)
    with tempfile.TemporaryDirectory() as d:
        runs = [run_command(PRT + ["bake", str(path), "-o", f"{d}/m.npz", "--samples", "1024",
                                   "--no-progress"]) for _ in range(repeats)]
    wall = statistics.median(r[0] for r in runs)
    print(f"mary ({mesh.n_vertices} v, {mesh.n_faces} f), shadowed, 1024 samples, 16 coeffs:")
    print(f"  bake call     {t_bake:6.3f} s   (target <= 0.8 s; GAMES202 C++ reference 8.4 s)")
    print(f"  whole command {wall:6.3f} s   (target <= 1.5 s)  last run: {runs[-1][2]}")


def bench_bunny(repeats):
    path = ASSETS / "games202_bunny.obj"
    if not path.exists():
        return print("bunny: skipped (asset missing)")
    mesh = load_mesh(path)
    transport.bake(mesh, "interreflected", 4, 100, bounces=3, seed=0)  # warm-up (imports)
    t_bake = median_time(lambda: transport.bake(mesh, "interreflected", 4, 100, bounces=3,
                                                seed=0), repeats)
    with tempfile.TemporaryDirectory() as d:
        runs = [run_command(PRT + ["bake", str(path), "-o", f"{d}/b.npz", "--samples", "100",
                                   "--mode", "interreflected", "--bounces", "3",
                                   "--no-progress"]) for _ in range(repeats)]
    print(f"games202 bunny ({mesh.n_vertices} v), interreflected, 3 bounces, 100 samples:")
    print(f"  bake call     {t_bake:6.3f} s   (target <= 0.15 s; GAMES202 reference 13.3 s)")
    print(f"  whole command {statistics.median(r[0] for r in runs):6.3f} s   "
          f"last run: {runs[-1][2]}")


def bench_rmse(_repeats):
    path = ASSETS / "stanford-bunny.obj"
    if not path.exists():
        return print("rmse: skipped (asset missing)")
    mesh = load_mesh(path)
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        t = time.perf_counter()
        ref = transport.bake(mesh, "shadowed", 4, 16384, seed=12345,
                             caster=caster).transport.astype(np.float64)
        print(f"stanford bunny ({mesh.n_vertices} v): 16,384-sample reference in "
              f"{time.perf_counter() - t:.1f} s; RMSE of 256 samples over all vertices "
              f"(mean T_00 = {ref[:, 0].mean():.4f}):")
        print("| sampler | control variate | RMSE (16 coeffs) | RMSE (T_00) | bake s |")
        print("|---|---|---|---|---|")
        for sampler in transport.SAMPLERS:
            for cv in (True, False):
                t = time.perf_counter()
                r = transport.bake(mesh, "shadowed", 4, 256, seed=1, caster=caster,
                                   sampler=sampler, control_variate=cv).transport
                dt = time.perf_counter() - t
                e = r - ref
                print(f"| {sampler} | {'yes' if cv else 'no'} | {np.sqrt(np.mean(e ** 2)):.3e} "
                      f"| {np.sqrt(np.mean(e[:, 0] ** 2)):.3e} | {dt:.2f} |")


def _sphere_on_plane():
    """A unit sphere (icosphere, 4 subdivisions) resting on an 8×8 plane of 61×61 vertices."""
    sphere = scenes.icosphere(4, centre=(0.0, 1.0, 0.0))
    return scenes.to_mesh(*scenes.merge(sphere, scenes.plane_part(61, 8.0, 0.0)), albedo=1.0)


def _open_box(n=25):
    """The unit cube [0, 1]³ without its top, five n×n walls facing inwards."""
    return scenes.to_mesh(*scenes.open_box(n, size=1.0, centre=(0.5, 0.5, 0.5), open_side="+y"),
                          albedo=1.0)


def furnace_curve(mesh, samples=256, bounces=10):
    direct, g, _ = transport.trace_direct(mesh, 1, samples, seed=0, gather=True)
    tk, total = direct[:, 0], direct[:, 0].copy()
    out = [SQRT_4PI * total.mean()]
    for _ in range(bounces):
        tk = g @ tk
        total += tk
        out.append(SQRT_4PI * total.mean())
    return out, SQRT_4PI * total.max()


def bench_furnace(_repeats):
    scenes = [("sphere on plane", _sphere_on_plane()), ("box open on one side", _open_box())]
    dragon = ASSETS / "dragon_luke.obj"
    if dragon.exists():
        m = load_mesh(dragon)
        m.vertex_albedo[:] = 1.0
        scenes.append(("dragon_luke", m))
    print("white furnace (albedo 1, radiance 1), mean exit radiance after k bounces, 256 samples:")
    print("| scene | vertices | " + " | ".join(str(k) for k in range(11)) + " | max |")
    print("|---|---|" + "---|" * 12)
    for name, mesh in scenes:
        curve, mx = furnace_curve(mesh)
        print(f"| {name} | {mesh.n_vertices} | " + " | ".join(f"{c:.4f}" for c in curve)
              + f" | {mx:.4f} |")


def _height_field(n):
    """n×n vertices over [−1, 1]², y = a wavy function of (x, z): (vertices, faces)."""
    v, f = scenes.grid(n, 2.0)
    x, z = v[:, 0], v[:, 2]
    v[:, 1] = 0.15 * (np.sin(9 * x) * np.cos(7 * z) + 0.5 * np.sin(23 * x + 11 * z))
    return v, f


def bench_memory(_repeats):
    import trimesh

    print("shadowed bake, 256 samples, 4 bands (16 coefficients), wavy height field, command:")
    print("| vertices | faces | wall s | bake s (printed) | peak RSS MB |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for n in (100, 317, 1000):
            v, f = _height_field(n)
            p = Path(d) / f"hf{n}.ply"
            trimesh.Trimesh(v, f, process=False).export(p)
            wall, rss, phases = run_command(PRT + ["bake", str(p), "-o", f"{d}/o.npz",
                                                   "--samples", "256", "--no-progress"],
                                            timer=True)
            bake_s = re.search(r"bake ([\d.]+) s", phases)
            print(f"| {len(v):,} | {len(f):,} | {wall:.2f} | "
                  f"{bake_s.group(1) if bake_s else '?'} | "
                  f"{'?' if rss is None else f'{rss:.0f}'} |")
            os.unlink(p)


SECTIONS = {"mary": bench_mary, "bunny": bench_bunny, "rmse": bench_rmse,
            "furnace": bench_furnace, "memory": bench_memory}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated sections: {', '.join(SECTIONS)}")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for name in args.only.split(","):
        SECTIONS[name.strip()](args.repeats)
        print(flush=True)


if __name__ == "__main__":
    main()
