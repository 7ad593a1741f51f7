#!/usr/bin/env python
"""Benchmark (and accuracy report) for ``prt project``.

Default mode — the whole command against decoding the file, whole processes:
  a 2048×1024 and an 8192×4096 lat-long .exr (sky.hdr from the shared assets, upsampled
  bilinearly: its sun is split off as a light; a synthetic sky with a sun if the assets are
  absent) are timed as
    * the decode: a Python process that imports prt_cli and OpenImageIO and reads the file
      into float32 (the ceiling: what any tool that reads the map pays),
    * ``prt project MAP -o light.npz --bands N -q`` with the light split on (the default) and
      with ``--lights 0``, at 3, 9, 26 and 32 bands,
  interleaved (every repeat runs each command once, so a noisy moment hits all of them),
  medians of ``--runs`` (≥ 5), with the ratios against the targets (default command ≤ 1.5×
  the decode at 3 bands, ≤ 2.5× at 26 bands, on the 2k map). Then, in this process, the
  split's own time (``split_lights`` on the map as read, medians) and, when ducc0 is
  installed, its spherical-harmonic analysis beside prt's projection (the same map, 26 and
  32 bands).

``--layouts``: throughput (Mpixel/s, in memory, reading excluded) of the cube-face, cross and
angular paths at 3, 9, 16 and 32 bands.

``--accuracy``: the accuracy tables of docs/accuracy.md (round trip per layout at 6, 26 and 32
bands, white furnace, campus angular vs. cross, 9-term irradiance — and the same from 16
bands — against brute force on every probe of the shared assets, including the 2048² GAMES202
Skybox).

Usage: python bench/bench_project.py [--runs 5] [--sizes 2048,8192] [--layouts] [--accuracy]
                                     [--keep DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import envmap as E  # noqa: E402
from prt_cli import sh  # noqa: E402
from prt_cli.envmap.cube import _cross_faces  # noqa: E402
from prt_cli.imageio import write_image  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
#: The targets of the default command against the decode, 2048×1024 map.
TARGETS = {3: 1.5, 26: 2.5}
BANDS = (3, 9, 26, 32)
#: The measured processes' environment: bytecode caching on, as an installed prt runs (a shell
#: with PYTHONDONTWRITEBYTECODE would make every run recompile prt's sources, ~0.2 s).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
DECODE = ("import sys, prt_cli, OpenImageIO as oiio\n"
          "i = oiio.ImageInput.open(sys.argv[1])\n"
          "px = i.read_image(0, 0, 0, i.spec().nchannels, 'float'); i.close()\n")


def make_sky(width: int = 2048, height: int = 1024) -> tuple[np.ndarray, str]:
    """A realistic sky-like lat-long: sky.hdr upsampled bilinearly, else a synthetic sky."""
    src = ASSETS / "envmaps" / "sky.hdr"
    if src.exists():
        env = E.load_envmap(src)
        img = np.empty((height, width, 3), np.float32)
        u = (np.arange(width) + 0.5) / width
        v = (np.arange(height) + 0.5) / height
        step = max(1, (1 << 22) // width)
        for r0 in range(0, height, step):            # rows at a time: an 8k map is 400 MB
            rows = slice(r0, min(height, r0 + step))
            d = E.latlong_dir(u[None, :], v[rows, None]).reshape(-1, 3)
            img[rows] = env.lookup(d).reshape(-1, width, 3)
        return img, f"{src.name} upsampled bilinearly"
    dirs = E.latlong_directions(width, height).reshape(-1, 3)
    rng = np.random.default_rng(0)
    y = dirs[:, 1]
    sky = np.where(y > 0, 0.4 + 0.6 * y, 0.15)[:, None] * np.array([0.6, 0.8, 1.0])
    sun = np.array([0.3, 0.6, 0.74])
    sun /= np.linalg.norm(sun)
    sky += 5e4 * (dirs @ sun > math.cos(math.radians(0.3)))[:, None]
    img = (sky.reshape(height, width, 3) * (1 + 0.05 * rng.standard_normal((height, width, 1))))
    return np.maximum(img, 0).astype(np.float32), "synthetic sky (assets not found)"


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def process_time(cmd) -> tuple[float, float]:
    """(wall-clock seconds, CPU seconds: user + system) of one process, failing loudly. The
    CPU time is what the process itself did, much less sensitive than the wall clock to other
    work on a shared machine."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=ENV)
    dt = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))} failed: {proc.stderr.strip()}")
    return dt, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def bench_processes(args) -> None:
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="prt_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    prt_exe = Path(sys.executable).with_name("prt")
    prt = [str(prt_exe)] if prt_exe.exists() else [sys.executable, "-m", "prt_cli.cli"]
    for width in args.sizes:
        height = width // 2
        path = work / f"sky_{width}x{height}.exr"
        if not path.exists():
            img, what = make_sky(width, height)
            write_image(path, img)
            del img
        else:
            what = "kept from an earlier run"
        size_mb = path.stat().st_size / 1e6
        p = str(path)
        cmds = {"decode": [sys.executable, "-c", DECODE, p]}
        for n in BANDS:
            for lights in ("auto", "0"):
                cmds[(n, lights)] = prt + ["project", p, "-o", str(work / "light.npz"),
                                           "--bands", str(n), "--lights", lights, "-q"]
        for cmd in cmds.values():                       # warm the page cache and bytecode
            process_time(cmd)
        times = {k: [] for k in cmds}
        for _ in range(args.runs):
            for k, cmd in cmds.items():
                times[k].append(process_time(cmd))
        med = {k: statistics.median(t[0] for t in v) for k, v in times.items()}
        cpu = {k: statistics.median(t[1] for t in v) for k, v in times.items()}
        d, dc = med["decode"], cpu["decode"]
        print(f"prt project, whole processes: {path.name} ({what}; float32 EXR, "
              f"{size_mb:.0f} MB), median of {args.runs} interleaved runs; load average "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(f"  decode (python: import prt_cli, OpenImageIO; read the file)  {d:6.3f} s wall, "
              f"{dc:6.3f} s CPU")
        for n in BANDS:
            a, z = med[(n, "auto")], med[(n, "0")]
            target = TARGETS.get(n) if width == 2048 else None
            verdict = ("" if target is None else
                       f"   target <= {target}: {'meets' if a / d <= target else 'MISSES'}")
            print(f"  --bands {n:2d}: default (split on) {a:6.3f} s = {a / d:4.2f}x decode "
                  f"(CPU {cpu[(n, 'auto')] / dc:4.2f}x); --lights 0 {z:6.3f} s = {z / d:4.2f}x "
                  f"(CPU {cpu[(n, '0')] / dc:4.2f}x){verdict}")
        bench_split(path, args.runs)
        bench_ducc0(path, args.runs)
    print("  (2 cores shared with other work: the ratios are of one run, where every command "
          "met the same load; `uptime` tells what it was)")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


def bench_split(path: Path, runs: int) -> None:
    """The split's own time on the map as read: wall and CPU, medians."""
    from prt_cli.envmap.split import split_lights

    env = E.load_envmap(path)
    split_lights(env)
    wall, cpu = [], []
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        found = split_lights(env)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    read = statistics.median(timed(lambda: E.load_envmap(path)) for _ in range(3))
    print(f"  the split alone (split_lights, in process): {1e3 * statistics.median(wall):.1f} ms "
          f"wall, {1e3 * statistics.median(cpu):.1f} ms CPU, {len(found.lights)} light(s); "
          f"reading and validating the map in process: {1e3 * read:.0f} ms")


def bench_ducc0(path: Path, runs: int) -> None:
    """ducc0's SH analysis of the lat-long (Fejér-type rings, per-ring weights = the rows'
    exact solid angles) beside prt's projection, in process, when ducc0 is installed."""
    try:
        import ducc0
    except ImportError:
        print("  ducc0: not installed (pip install ducc0 to measure its SHT beside prt's)")
        return
    env = E.load_envmap(path)
    h, w = env.image.shape[:2]
    weights = E.latlong_row_solid_angles(w, h)
    threads = os.cpu_count() or 1

    def analysis(n):
        # ducc0 wants channel-major float64 maps: the copy is part of its cost
        m = np.ascontiguousarray(env.image.transpose(2, 0, 1), dtype=np.float64)
        return [ducc0.sht.experimental.adjoint_synthesis_2d(
            map=m[c:c + 1], spin=0, lmax=n - 1, geometry="F1", ringfactor=weights,
            phi0=math.pi / w, nthreads=threads) for c in range(3)]

    for n in (26, 32):
        ours = statistics.median(timed(lambda: E.project_envmap(env, n)) for _ in range(runs))
        theirs = statistics.median(timed(lambda: analysis(n)) for _ in range(runs))
        print(f"  {n} bands, in process: prt's projection {1e3 * ours:.1f} ms, ducc0 "
              f"{ducc0.__version__} adjoint_synthesis_2d {1e3 * theirs:.1f} ms ({threads} "
              "threads; a ring-weight rule, not prt's exact per-pixel patch integrals)")


def bench_layouts(args) -> None:
    img, what = make_sky(1024, 512)
    src = E.EnvMap("latlong", "mem", image=img)
    cases = []
    ang = E.EnvMap("angular", "mem", image=src.lookup(E.angular_directions(1024).reshape(-1, 3))
                   .reshape(1024, 1024, 3))
    cases.append(("angular 1024x1024", ang))
    faces = []
    for name in E.FACE_NAMES:
        c, s, t = E.FACE_TABLE[name]
        f = E.Face(name, None, c, s, t)
        f.pixels = src.lookup(E.face_directions(f, 512).reshape(-1, 3)).reshape(512, 512, 3)
        faces.append(f)
    cases.append(("cube faces 6x512x512", E.EnvMap("faces", "mem", faces=faces)))
    cross = np.zeros((4 * 512, 3 * 512, 3), np.float32)
    for name, (row, col, c, rr, d) in E.VCROSS_SLOTS.items():
        f = E.Face(name, None, c, rr, d)
        cross[row * 512:(row + 1) * 512, col * 512:(col + 1) * 512] = src.lookup(
            E.face_directions(f, 512).reshape(-1, 3)).reshape(512, 512, 3)
    vc = E.EnvMap("vcross", "mem", image=cross)
    vc.faces = _cross_faces(cross, "vcross", "mem")
    cases.append(("vertical cross 1536x2048", vc))
    cases.append(("lat-long 1024x512", src))
    print(f"projection throughput, in memory (reading excluded), median of {args.layout_runs} runs; "
          f"source: {what}")
    print(f"  {'layout':28s} {'pixels':>9s}   " + "   ".join(f"{n:2d} bands" for n in (3, 9, 16, 32)))
    for label, env in cases:
        row = []
        for n in (3, 9, 16, 32):
            E.project_envmap(env, n)  # quadrature tables
            t = statistics.median(timed(lambda: E.project_envmap(env, n))
                                  for _ in range(args.layout_runs))
            row.append(f"{env.n_pixels / t / 1e6:6.1f} Mpx/s")
        print(f"  {label:28s} {env.n_pixels / 1e6:7.2f} M   " + "  ".join(row))


# --------------------------------------------------------------------------- accuracy

def _random_coeffs(nb, seed=0):
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(nb * nb, 3))
    low = sh.reconstruct(c, sh.fibonacci_sphere(20000)).min(axis=0)
    c[0] += math.sqrt(4 * math.pi) * np.maximum(0.0, 0.05 - low + 0.05 * np.abs(low))
    return c


def _synth(layout, fn, n):
    if layout == "latlong":
        return E.EnvMap("latlong", "mem", image=fn(E.latlong_directions(2 * n, n)).astype(np.float32))
    if layout == "angular":
        return E.EnvMap("angular", "mem", image=fn(E.angular_directions(n)).astype(np.float32))
    if layout == "faces":
        fs = []
        for name in E.FACE_NAMES:
            c, s, t = E.FACE_TABLE[name]
            f = E.Face(name, None, c, s, t)
            f.pixels = fn(E.face_directions(f, n)).astype(np.float32)
            fs.append(f)
        return E.EnvMap("faces", "mem", faces=fs)
    slots = E.VCROSS_SLOTS if layout == "vcross" else E.HCROSS_SLOTS
    img = np.zeros((4 * n, 3 * n, 3) if layout == "vcross" else (3 * n, 4 * n, 3), np.float32)
    for name, (row, col, c, r, d) in slots.items():
        f = E.Face(name, None, c, r, d)
        img[row * n:(row + 1) * n, col * n:(col + 1) * n] = fn(E.face_directions(f, n))
    env = E.EnvMap(layout, "mem", image=img)
    env.faces = _cross_faces(img, layout, "mem")
    return env


def accuracy(args) -> None:
    print("round trip of random band-limited functions (relative L2 error of the coefficients, "
          "all and without the DC term), and white furnace (max |coeff| beyond the DC term, "
          "radiance 1, 32 bands)")
    print(f"  {'bands':>5s} {'layout':10s} {'size':>16s} {'round trip':>11s} {'non-DC':>10s} "
          f"{'furnace':>10s}")
    for nb, cases in ((6, (("latlong", 256), ("angular", 256), ("faces", 128), ("vcross", 128),
                           ("hcross", 128), ("latlong", 1024))),
                      (26, (("latlong", 256), ("angular", 512), ("faces", 128), ("vcross", 128),
                            ("hcross", 128))),
                      (32, (("latlong", 256), ("angular", 512), ("faces", 128), ("vcross", 128),
                            ("hcross", 128), ("latlong", 1024)))):
        coeffs = _random_coeffs(nb, seed=nb)
        fn = (lambda c: lambda d: sh.reconstruct(c, d.reshape(-1, 3)).reshape(
            d.shape[:-1] + (3,)))(coeffs)
        for lay, n in cases:
            est = E.project_envmap(_synth(lay, fn, n), nb)
            white = E.project_envmap(_synth(lay, lambda d: np.ones(d.shape[:-1] + (3,)), n), 32)
            size = {"latlong": f"{2 * n}x{n}", "angular": f"{n}x{n}", "faces": f"6 x {n}x{n}",
                    "vcross": f"{3 * n}x{4 * n}", "hcross": f"{4 * n}x{3 * n}"}[lay]
            e = np.linalg.norm(est - coeffs) / np.linalg.norm(coeffs)
            e_ac = np.linalg.norm(est[1:] - coeffs[1:]) / np.linalg.norm(coeffs[1:])
            print(f"  {nb:5d} {lay:10s} {size:>16s} {e:11.2e} {e_ac:10.2e} "
                  f"{np.abs(white[1:]).max():10.1e}", flush=True)

    probe = ASSETS / "envmaps" / "debevec"
    if (probe / "campus_probe.hdr").exists():
        a = E.project_envmap(E.load_envmap(probe / "campus_probe.hdr"), 4)
        b = E.project_envmap(E.load_envmap(probe / "campus_cross.hdr"), 4)
        s = float((a * b).sum() / (b * b).sum())
        print(f"campus_probe.hdr (angular) vs campus_cross.hdr (vertical cross), 16 coefficients: "
              f"scale {s:.4f}, relative difference {np.linalg.norm(a - s * b) / np.linalg.norm(a):.2%}")

    probes = [("sky.hdr", None), ("apartment.hdr", None), ("studio.hdr", None),
              ("winter_sky_1k.hdr", None), ("debevec/campus_probe.hdr", None),
              ("debevec/campus_cross.hdr", None), ("games202_cubemaps/CornellBox", 2.2),
              ("games202_cubemaps/GraceCathedral", 2.2), ("games202_cubemaps/Indoor", 2.2),
              ("games202_cubemaps/Skybox", 2.2)]
    normals = sh.fibonacci_sphere(args.normals)
    print(f"9-term irradiance (Ramamoorthi-Hanrahan) vs brute-force summation over the pixels, "
          f"{args.normals} normals, all channels")
    print(f"  {'probe':34s} {'layout':32s} {'mean rel':>9s} {'max rel':>9s} {'mean|dE|/mean E':>16s}"
          f" {'16 bands: mean rel':>19s}")
    for rel, gamma in probes:
        path = ASSETS / "envmaps" / rel
        if not path.exists():
            continue
        env = E.load_envmap(path, gamma=gamma)
        exact = np.zeros((normals.shape[0], 3))
        for dirs, om, rad in env.iter_samples():
            for s in range(0, dirs.shape[0], 1 << 16):
                w = om[s:s + (1 << 16), None] * rad[s:s + (1 << 16)]
                exact += np.maximum(normals @ dirs[s:s + (1 << 16)].T, 0.0) @ w
        e9 = sh.reconstruct(sh.irradiance_coeffs(E.project_envmap(env, 3)), normals)
        r = np.abs(e9 - exact) / exact
        norm = np.abs(e9 - exact).mean() / exact.mean()
        # the same irradiance from 16 bands of the map: what the kernel's truncation costs
        e16 = sh.reconstruct(sh.irradiance_coeffs(E.project_envmap(env, 16)), normals)
        print(f"  {rel:34s} {env.describe():32s} {r.mean():9.2%} "
              f"{r.max():9.2%} {norm:16.2%} {np.mean(np.abs(e16 - exact) / exact):19.2%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="interleaved runs (median; >= 5)")
    ap.add_argument("--sizes", default="2048,8192",
                    help="widths of the lat-long maps timed (height = width / 2)")
    ap.add_argument("--layouts", action="store_true", help="cube/cross/angular throughput")
    ap.add_argument("--layout-runs", type=int, default=3)
    ap.add_argument("--accuracy", action="store_true", help="print the accuracy tables")
    ap.add_argument("--normals", type=int, default=256, help="normals for the irradiance table")
    ap.add_argument("--keep", default=None, help="keep the generated EXRs in this folder")
    ap.add_argument("--no-latlong", action="store_true", help="skip the default benchmark")
    args = ap.parse_args()
    args.sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
    if not args.no_latlong:
        bench_processes(args)
    if args.layouts:
        bench_layouts(args)
    if args.accuracy:
        accuracy(args)


if __name__ == "__main__":
    main()
