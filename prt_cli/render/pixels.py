"""Pixels and samples: chunks of a frame, stratified sub-pixel offsets, a chunk's primary hits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Samples traced and shaded per chunk (about 80 bytes each of temporaries: ~20 MB per worker):
#: 8 chunks for a 1080p frame at 1 spp, so the worker pool overlaps one chunk's numpy work
#: with another's tracing. A chunk is whole image rows when a row fits, else a run of pixels,
#: so the temporaries stay bounded at any width × spp.
CHUNK_SAMPLES = 1 << 18


def pixel_chunks(width: int, height: int, spp: int) -> list[tuple[int, int]]:
    """Work items of a frame: (first pixel, pixel count) in row-major pixel order.

    Whole rows, as many as fit in :data:`CHUNK_SAMPLES` samples, when one row fits; else runs
    of ⌊CHUNK_SAMPLES / spp⌋ pixels (wide images at high spp), so no chunk holds more than
    max(CHUNK_SAMPLES, spp) samples.
    """
    if width * spp <= CHUNK_SAMPLES:
        rows = CHUNK_SAMPLES // (width * spp)
        return [(r * width, min(rows, height - r) * width) for r in range(0, height, rows)]
    per = max(1, CHUNK_SAMPLES // spp)
    n = width * height
    return [(p, min(per, n - p)) for p in range(0, n, per)]


def stratification(spp: int) -> tuple[int, int]:
    """(a, b) with a·b = spp, a the largest divisor ≤ √spp: columns a, rows b of the strata."""
    a = int(math.isqrt(spp))
    while spp % a:
        a -= 1
    return a, spp // a


def sample_offsets(n_pixels: int, spp: int, rng: np.random.Generator | None) -> np.ndarray:
    """Sub-pixel sample positions, (n_pixels, spp, 2) float32 in [0, 1)², (x right, y down).

    spp = 1 → the pixel centre. spp > 1 → one jittered sample in each cell of the a × b grid of
    :func:`stratification`, with independent jitter per pixel (``rng``).
    """
    if spp == 1:
        return np.full((n_pixels, 1, 2), 0.5, dtype=np.float32)
    a, b = stratification(spp)
    k = np.arange(spp)
    base = np.stack([(k % a).astype(np.float32), (k // a).astype(np.float32)], axis=1)
    jitter = rng.random((n_pixels, spp, 2), dtype=np.float32)
    out = (base[None] + jitter) / np.array([a, b], dtype=np.float32)
    # float32 rounding could give exactly 1.0: keep samples inside their pixel.
    return np.minimum(out, np.float32(1.0 - 2 ** -24))


@dataclass
class _Trace:
    """Primary hits of one chunk of pixels (samples pixel-major, sample-minor)."""

    p0: int                   # first pixel (row-major index)
    n_pix: int                # pixels in the chunk
    n: int                    # samples in the chunk
    hit: np.ndarray           # (K,) int64 indices of hitting samples
    prim: np.ndarray          # (K,) int32 triangle of each hit
    u: np.ndarray             # (K,) float32 barycentrics of each hit
    v: np.ndarray             # (K,) float32
    miss: np.ndarray          # (M,) int64 indices of missing samples (env/sh backgrounds only)
    miss_dirs: np.ndarray | None  # (M, 3) float32 unit directions (env/sh backgrounds only)
    backfacing: tuple = (0, 0)  # (back-facing, probed) hits
