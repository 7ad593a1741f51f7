#!/usr/bin/env python
"""Benchmark (and accuracy report) for ``prt project``.

Default mode — issue 2's performance target, measured in one run:
  a 2048×1024 lat-long .exr (sky.hdr from the shared assets, upsampled bilinearly; a synthetic
  sky if the assets are absent) is timed for
    * the OpenImageIO read alone (the ceiling: ImageInput → float32 array),
    * read + validate + project at 9 and 16 bands through the Python API
      (``load_envmap`` + ``project_envmap``), and the whole work of the command
      (``project_file``: + minima of radiance and irradiance, + writing the .npz),
    * one run of the real CLI process (``prt project``), wall clock and its own timing,
  as medians of ``--runs`` interleaved runs, with the ratios against the targets
  (≤ 1.5× the read at 9 bands, ≤ 2× at 16 bands).

``--layouts``: throughput (Mpixel/s, in memory, reading excluded) of the cube-face, cross and
angular paths at 3, 9 and 16 bands.

``--accuracy``: the accuracy tables of the README (round trip per layout at the sizes of the
issue, white furnace, campus angular vs. cross, 9-term irradiance against brute force on every
probe of the shared assets, including the 2048² GAMES202 Skybox).

Usage: python bench/bench_project.py [--runs 7] [--layouts] [--accuracy] [--keep DIR]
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
from prt_cli import formats, sh  # noqa: E402
from prt_cli.envmap.cube import _cross_faces  # noqa: E402
from prt_cli.imageio import write_image  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
TARGET_9 = 1.5
TARGET_16 = 2.0


def make_sky(width: int = 2048, height: int = 1024) -> tuple[np.ndarray, str]:
    """A realistic sky-like lat-long: sky.hdr upsampled bilinearly, else a synthetic sky."""
    src = ASSETS / "envmaps" / "sky.hdr"
    dirs = E.latlong_directions(width, height).reshape(-1, 3)
    if src.exists():
        env = E.load_envmap(src)
        return env.lookup(dirs).reshape(height, width, 3), f"{src.name} upsampled bilinearly"
    rng = np.random.default_rng(0)
    y = dirs[:, 1]
    sky = np.where(y > 0, 0.4 + 0.6 * y, 0.15)[:, None] * np.array([0.6, 0.8, 1.0])
    sun = np.array([0.3, 0.6, 0.74])
    sun /= np.linalg.norm(sun)
    sky += 5e4 * (dirs @ sun > math.cos(math.radians(0.3)))[:, None]
    img = (sky.reshape(height, width, 3) * (1 + 0.05 * rng.standard_normal((height, width, 1))))
    return np.maximum(img, 0).astype(np.float32), "synthetic sky (assets not found)"


def oiio_read(path: str) -> np.ndarray:
    """The ceiling: OpenImageIO's own read of the file into float32."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(path)
    spec = inp.spec()
    px = inp.read_image(0, 0, 0, spec.nchannels, "float")
    inp.close()
    return px


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench_latlong(args) -> None:
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="prt_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    path = work / "sky_2048x1024.exr"
    img, what = make_sky()
    write_image(path, img)
    size_mb = path.stat().st_size / 1e6
    p = str(path)

    def api(n):
        return lambda: E.project_envmap(E.load_envmap(p), n)

    def api_full(n, lights="auto"):  # everything prt project does: + minima, writing the .npz
        def run():
            res = E.project_file(p, n, lights=lights)
            formats.save_lighting(work / "full.npz", res.coeffs, res.meta)
        return run

    for f in (lambda: oiio_read(p), api(9), api(16), api_full(9)):  # warm caches and tables
        f()
    times = {k: [] for k in ("read", "p9", "p16", "f9", "f16", "f9-0")}
    for _ in range(args.runs):  # interleaved, so a noisy moment hits every measurement
        times["read"].append(timed(lambda: oiio_read(p)))
        times["p9"].append(timed(api(9)))
        times["p16"].append(timed(api(16)))
        times["f9"].append(timed(api_full(9)))
        times["f16"].append(timed(api_full(16)))
        times["f9-0"].append(timed(api_full(9, lights=0)))
    med = {k: statistics.median(v) for k, v in times.items()}

    prt_exe = Path(sys.executable).with_name("prt")
    cmd = ([str(prt_exe)] if prt_exe.exists() else [sys.executable, "-m", "prt_cli.cli"])
    out = work / "light.npz"
    t = time.perf_counter()
    proc = subprocess.run(cmd + ["project", p, "-o", str(out), "--bands", "9", "-q"],
                          capture_output=True, text=True)
    cli_wall = time.perf_counter() - t
    cli_own = float("nan")
    if proc.returncode == 0:
        meta = formats.load_lighting(out).meta
        cli_own = meta["time_read_s"] + meta["time_project_s"]

    # the same read in a fresh process (first use of OpenImageIO: plugin and thread start-up)
    cold = subprocess.run([sys.executable, "-c",
                           "import time, OpenImageIO as o\n"
                           f"t = time.perf_counter(); i = o.ImageInput.open({p!r})\n"
                           "i.read_image(0, 0, 0, i.spec().nchannels, 'float'); i.close()\n"
                           "print(time.perf_counter() - t)"], capture_output=True, text=True)
    cold_read = float(cold.stdout.strip()) if cold.returncode == 0 else float("nan")

    r = med["read"]
    print(f"prt project benchmark: {path.name} ({what}; float32 EXR, {size_mb:.1f} MB), "
          f"median of {args.runs} interleaved runs")
    print(f"  OpenImageIO read alone (ceiling)            {1e3 * r:8.1f} ms")
    for n, key, target in ((9, "p9", TARGET_9), (16, "p16", TARGET_16)):
        ratio = med[key] / r
        verdict = "meets" if ratio <= target else "MISSES"
        print(f"  read + validate + project, {n:2d} bands        {1e3 * med[key]:8.1f} ms   "
              f"ratio {ratio:4.2f} (target <= {target}: {verdict})")
    for n, key, what in ((9, "f9", "--lights auto"), (16, "f16", "--lights auto"),
                         (9, "f9-0", "--lights 0   ")):
        print(f"  whole command work (+ minima, write .npz), {n:2d} bands, {what}  "
              f"{1e3 * med[key]:6.1f} ms   ratio {med[key] / r:4.2f}")
    if proc.returncode == 0:
        print(f"  CLI process, 9 bands: {cli_wall:.2f} s wall (Python start-up and imports "
              f"included); its own read + project {1e3 * cli_own:.1f} ms, against a cold "
              f"OpenImageIO read in a fresh process of {1e3 * cold_read:.1f} ms "
              f"(ratio {cli_own / cold_read:.2f})")
    else:
        print(f"  CLI process failed: {proc.stderr.strip()}")
    print("  (2 cores; OpenImageIO and BLAS both use them. Other load on the machine "
          "inflates both sides of each ratio.)")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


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
    print(f"  {'layout':28s} {'pixels':>9s}   " + "   ".join(f"{n:2d} bands" for n in (3, 9, 16)))
    for label, env in cases:
        row = []
        for n in (3, 9, 16):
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
    nb = 6
    coeffs = _random_coeffs(nb)
    fn = lambda d: sh.eval_sh(d, nb) @ coeffs
    print("round trip of a random 6-band function (relative L2 error of the coefficients), and "
          "white furnace (max |coeff| beyond the DC term, radiance 1, 16 bands)")
    print(f"  {'layout':10s} {'size':>16s} {'round trip':>11s} {'non-DC':>10s} {'furnace':>10s}")
    for lay, n in (("latlong", 256), ("angular", 256), ("faces", 128), ("vcross", 128),
                   ("hcross", 128), ("latlong", 1024)):
        est = E.project_envmap(_synth(lay, fn, n), nb)
        white = E.project_envmap(_synth(lay, lambda d: np.ones(d.shape[:-1] + (3,)), n), 16)
        size = {"latlong": f"{2 * n}x{n}", "angular": f"{n}x{n}", "faces": f"6 x {n}x{n}",
                "vcross": f"{3 * n}x{4 * n}", "hcross": f"{4 * n}x{3 * n}"}[lay]
        e = np.linalg.norm(est - coeffs) / np.linalg.norm(coeffs)
        e_ac = np.linalg.norm(est[1:] - coeffs[1:]) / np.linalg.norm(coeffs[1:])
        print(f"  {lay:10s} {size:>16s} {e:11.2e} {e_ac:10.2e} {np.abs(white[1:]).max():10.1e}")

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
    print(f"  {'probe':34s} {'layout':32s} {'mean rel':>9s} {'max rel':>9s} {'mean|dE|/mean E':>16s}")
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
        print(f"  {rel:34s} {env.describe():32s} {r.mean():9.2%} "
              f"{r.max():9.2%} {norm:16.2%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=7, help="interleaved runs (median; >= 5)")
    ap.add_argument("--layouts", action="store_true", help="cube/cross/angular throughput")
    ap.add_argument("--layout-runs", type=int, default=3)
    ap.add_argument("--accuracy", action="store_true", help="print the accuracy tables")
    ap.add_argument("--normals", type=int, default=256, help="normals for the irradiance table")
    ap.add_argument("--keep", default=None, help="keep the generated EXR in this folder")
    ap.add_argument("--no-latlong", action="store_true", help="skip the default benchmark")
    args = ap.parse_args()
    if not args.no_latlong:
        bench_latlong(args)
    if args.layouts:
        bench_layouts(args)
    if args.accuracy:
        accuracy(args)


if __name__ == "__main__":
    main()
