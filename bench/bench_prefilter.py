#!/usr/bin/env python
"""Benchmark (and accuracy report) for ``prt prefilter``: a 1k lat-long map → a 256² cube with 8
levels — the size a real-time engine's reflection probe takes — in seconds, each level within
1 % relative RMSE of brute force (less than a reflection's brightness can show).

For each map (the shared 1k HDR maps when they are there; a synthetic sunny sky otherwise):

* the time of ``prefilter_cube(env, size=256, levels=8)`` (median of ``--runs``), beside the
  ceiling measured in the same run: the FFTs and the spectral products alone of the exact sum
  (the kernel evaluation and the bookkeeping are what prt adds), and the brute-force reference
  (:func:`prt_cli.prefilter.prefilter_reference`) extrapolated to every texel of every level;
* per level, the relative RMSE against brute force at ``--texels`` random texels;
* the split-sum BRDF table (128², 4096 samples) time;
* with ``--layouts``, the same for the first map stored in every other layout prt reads
  (angular map, both crosses, cube faces; each of about the map's pixel count, filled by
  bilinear lookups of it), each against brute force over its own pixels: prefilter resamples
  those to a lat-long first (:data:`prt_cli.prefilter.sums.RESAMPLE_OVERSAMPLE`).

Usage: python bench/bench_prefilter.py [--runs 3] [--texels 150] [--maps sky,apartment]
       [--layouts]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import prefilter as P  # noqa: E402
from prt_cli.envmap import EnvMap, latlong_directions, load_envmap  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
MAPS = ("sky", "winter_sky_1k", "apartment", "studio")
SIZE, LEVELS = 256, 8
TARGET_RMSE = 0.01


def synthetic() -> EnvMap:
    d = latlong_directions(1024, 512)
    sky = 0.3 + 0.7 * np.clip(d[..., 1], 0, 1)
    img = np.stack([0.6 * sky, 0.8 * sky, sky], axis=-1)
    img[d[..., 1] < 0] = [0.25, 0.2, 0.15]
    sun = np.array([0.5, 0.6, -0.62]) / np.linalg.norm([0.5, 0.6, -0.62])
    img[(d @ sun) > math.cos(math.radians(0.6))] = [3e4, 2.8e4, 2.5e4]
    return EnvMap("latlong", "synthetic sunny sky", image=img.astype(np.float32))


def fft_ceiling(env) -> float:
    """The FFT work of the exact sum at every level (kernel rFFT, spectral products, inverse
    FFT), on arrays of the shapes prt uses, without evaluating the kernel: seconds."""
    pyr = P.latlong_pyramid(env).levels
    total = 0.0
    for k in range(1, LEVELS):
        r = k / (LEVELS - 1)
        alpha = r * r
        texel = 0.5 * math.pi / (SIZE >> k)
        height = P.grid_rows(alpha, texel)
        near = min(math.pi, P.NEAR_ALPHAS * alpha)
        fine = P._pick_level(pyr, min(alpha / P.PIXELS_PER_ALPHA, P.MAX_SOURCE_PIXEL))
        h, w = fine.shape[:2]
        span = h if near >= math.pi else min(h, int(math.ceil(near / (math.pi / h))) * 2 + 2)
        spec = np.fft.rfft(fine, axis=1).astype(np.complex64)
        kern = np.ones((8, span, w), np.float32)
        t0 = time.perf_counter()
        for _ in range(0, height, 8):
            ks = np.fft.rfft(kern, axis=2)
            conv = np.einsum("crm,crmk->cmk", ks, spec[:span][None].repeat(8, 0))
            np.fft.irfft(conv, n=w, axis=1)
        total += time.perf_counter() - t0
    return total


def in_layout(env, layout: str) -> EnvMap:
    """``env`` stored in ``layout`` with about as many pixels, by bilinear lookups of it."""
    from prt_cli.envmap import FACE_NAMES, FACE_TABLE, Face

    n = env.n_pixels
    f = max(8, int(round(math.sqrt(n / 6.0))))
    if layout == "faces":
        out = EnvMap("faces", "faces", faces=[
            Face(k, np.zeros((f, f, 3), np.float32), *FACE_TABLE[k], source=k)
            for k in FACE_NAMES])
    else:
        w, h = {"angular": (int(math.sqrt(4 * n / math.pi)),) * 2, "vcross": (3 * f, 4 * f),
                "hcross": (4 * f, 3 * f)}[layout]
        out = EnvMap(layout, layout, image=np.zeros((h, w, 3), np.float32))
    for region in out.regions():
        region.pixels[...] = env.lookup(region.directions().reshape(-1, 3)).reshape(
            region.pixels.shape)
    return out


def report(name, env, runs: int, texels: int) -> None:
    rng = np.random.default_rng(0)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        res = P.prefilter_cube(env, size=SIZE, levels=LEVELS)
        times.append(time.perf_counter() - t0)
    ceiling = statistics.median(fft_ceiling(env) for _ in range(runs))
    errors, ref_time, n_ref, n_all = [], 0.0, 0, 0
    for lvl in res.levels[1:]:
        dirs = P.cube_directions(lvl.size).reshape(-1, 3)
        pick = rng.choice(len(dirs), size=min(len(dirs), texels), replace=False)
        t0 = time.perf_counter()
        ref = P.prefilter_reference(env, dirs[pick], lvl.alpha)
        ref_time += time.perf_counter() - t0
        n_ref += len(pick)
        n_all += len(dirs)
        got = lvl.image.reshape(-1, 3)[pick]
        errors.append(float(np.sqrt(np.mean((got - ref) ** 2)) / np.sqrt(np.mean(ref ** 2))))
    brute = ref_time / n_ref * n_all
    med = statistics.median(times)
    print(f"  {name:14s} {med:6.2f} s  (FFT work alone {ceiling:5.2f} s: {med / ceiling:4.1f}x;"
          f" brute force would take ~{brute:,.0f} s)")
    worst = max(errors)
    print("    rel. RMSE vs brute force per level: "
          + " ".join(f"{e * 100:.2f}%" for e in errors)
          + f"  (worst {worst * 100:.2f}%, target <= {TARGET_RMSE * 100:.0f}%: "
          + ("ok" if worst <= TARGET_RMSE else "MISSED") + ")")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--texels", type=int, default=150)
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--layouts", action="store_true",
                    help="also the first map in every other layout")
    args = ap.parse_args()
    envs = []
    for name in args.maps.split(","):
        p = ASSETS / "envmaps" / f"{name}.hdr"
        if p.exists():
            envs.append((name, load_envmap(p)))
    if not envs:
        envs = [("synthetic", synthetic())]
    print(f"prefilter: 1k lat-long -> {SIZE}² cube, {LEVELS} levels (roughness k/{LEVELS - 1}),"
          f" medians of {args.runs} runs")
    for name, env in envs:
        report(name, env, args.runs, args.texels)
    if args.layouts:
        name, env = envs[0]
        for layout in ("angular", "vcross", "hcross", "faces"):
            other = in_layout(env, layout)
            report(f"{name} {layout}", other, args.runs, args.texels)
    t0 = time.perf_counter()
    P.brdf_lut()
    print(f"  BRDF table {P.LUT_SIZE}², {P.LUT_SAMPLES} samples: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
