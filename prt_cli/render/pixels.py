"""Pixels and samples: the chunks of a frame, sub-pixel sample positions, a chunk's primary rays
and hits, and the reduction of samples to pixels.

Sampling (conventions §6 for the camera). Pixel (i, j) covers [i, i+1) × [j, j+1) in image
coordinates; a sample at offset (s, t) ∈ [0, 1)² inside it looks through image point
(i + s, j + t) (:meth:`~prt_cli.render.camera.Camera.ray_dirs`). One sample per pixel goes
through the pixel centre (s = t = ½); N > 1 samples are jittered on a stratified a × b grid
(a·b = N, a the largest divisor of N not above √N), with a fresh random offset in every stratum
of every pixel, seeded by ``seed``.

A frame is traced and shaded in chunks (:func:`pixel_chunks`), each independent of the others:
chunk k draws its jitter from the stream ``[seed, k]`` (:class:`ChunkRays`), so the image does
not depend on which worker takes which chunk, and its temporaries are dropped once its pixels
are written, so memory grows with the pixels, not with the samples.

Output pixels (:func:`resolve_samples`): (H, W, 4) float32 linear RGBA with **straight** (not
premultiplied) alpha. With a transparent background alpha is the fraction of a pixel's samples
that hit the mesh and the colour is the mean over those samples only; otherwise alpha is 1 and
the colour is the mean over all samples, background included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera

#: Samples traced and shaded per chunk (about 80 bytes each of temporaries: ~20 MB per worker):
#: 8 chunks for a 1080p frame at 1 spp, so the worker pool overlaps one chunk's numpy work
#: with another's tracing. A chunk is whole image rows when a row fits, else a run of pixels,
#: so the temporaries stay bounded at any width × spp.
CHUNK_SAMPLES = 1 << 18
#: Back-facing test on about this many hits per chunk (a strided subsample is plenty).
BACKFACE_PROBE = 1 << 8


def pixel_chunks(width: int, height: int, spp: int, *, cost: int = 1) -> list[tuple[int, int]]:
    """Work items of a frame: (first pixel, pixel count) in row-major pixel order.

    ``cost`` : rays traced per sample (1 primary ray + a shader's shadow rays per hit); a chunk
    holds at most ⌊CHUNK_SAMPLES / cost⌋ samples, so its rays stay within :data:`CHUNK_SAMPLES`.
    Whole rows, as many as fit, when one row fits; else runs of ⌊budget / spp⌋ pixels (wide
    images at high spp), so no chunk holds more than max(budget, spp) samples.
    """
    budget = max(1, CHUNK_SAMPLES // max(1, int(cost)))
    if width * spp <= budget:
        rows = budget // (width * spp)
        return [(r * width, min(rows, height - r) * width) for r in range(0, height, rows)]
    per = max(1, budget // spp)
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


@dataclass(frozen=True)
class ChunkRays:
    """The primary rays of chunk ``index``: pixels [p0, p0 + n_pix) in row-major order, ``spp``
    samples each (samples pixel-major, sample-minor), all from the camera's origin.

    The rays are a pure function of these fields, so a chunk's directions can be rebuilt at
    any time (a shader asking for them on a turntable's cached hits) instead of being kept.
    """

    camera: Camera
    width: int
    height: int
    spp: int
    seed: int
    index: int
    p0: int
    n_pix: int

    @property
    def n(self) -> int:
        """Samples in the chunk."""
        return self.n_pix * self.spp

    @property
    def first_sample(self) -> int:
        """Frame-wide index of the chunk's first sample (pixel-major: p·spp + s)."""
        return self.p0 * self.spp

    def dirs(self) -> np.ndarray:
        """Un-normalised directions of the chunk's samples: (n, 3) float32, f + x·right + y·up.

        Chunk ``index`` seeds its own jitter stream ([seed, index]), so the image does not
        depend on which worker traces which chunk.
        """
        cam, width, height, spp, p0, n_pix = (self.camera, self.width, self.height, self.spp,
                                               self.p0, self.n_pix)
        if spp == 1 and p0 % width == 0 and n_pix % width == 0:
            return cam.row_dirs(width, height, p0 // width, n_pix // width)
        rng = None if spp == 1 else np.random.default_rng([int(self.seed), self.index])
        off = sample_offsets(n_pix, spp, rng)
        pix = p0 + np.arange(n_pix)
        px = (pix % width).astype(np.float32)[:, None] + off[:, :, 0]
        py = (pix // width).astype(np.float32)[:, None] + off[:, :, 1]
        return cam.ray_dirs(width, height, px.reshape(-1), py.reshape(-1), normalize=False)


@dataclass
class Trace:
    """Primary hits of one chunk of pixels (samples pixel-major, sample-minor).

    This is all a turntable keeps of a frame (about 20 bytes per hit): shading, backgrounds and
    shadow rays are derived from it again for every frame.
    """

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


def trace_chunk(caster, rays: ChunkRays, origins: np.ndarray, keep_misses: bool,
                normals: np.ndarray, faces: np.ndarray) -> Trace:
    """Closest hits of one chunk's primary rays through ``caster`` (a single-threaded
    :class:`~prt_cli.raycast.RayCaster`; the calling worker is the parallelism).

    origins : (≥ n, 3) float32 rows of the camera origin in the caster's local frame
    (:meth:`~prt_cli.raycast.RayCaster.local`; one shared read-only buffer).
    keep_misses : record the missing samples and their unit directions (the ``env`` and ``sh``
    backgrounds look them up). normals (V, 3), faces (F, 3) : for the back-facing probe.
    """
    dirs = rays.dirs()
    n = dirs.shape[0]
    hits = caster.intersect(origins[:n], dirs, local=True)
    hit = np.flatnonzero(hits.prim >= 0)
    # Only the env and sh backgrounds need to know which samples missed.
    miss = np.flatnonzero(hits.prim < 0) if keep_misses and hit.size < n else hit[:0]
    miss_dirs = None
    if keep_misses and miss.size:
        miss_dirs = dirs[miss]
        miss_dirs /= np.linalg.norm(miss_dirs, axis=1, keepdims=True)
    prim, u, v = hits.prim[hit], hits.u[hit], hits.v[hit]
    probe = slice(None, None, max(1, hit.size // BACKFACE_PROBE))
    return Trace(rays.p0, rays.n_pix, n, hit, prim, u, v, miss, miss_dirs,
                 count_backfacing(normals, faces, prim[probe], u[probe], v[probe],
                                  dirs[hit[probe]]))


def count_backfacing(normals, faces, prim, u, v, dirs) -> tuple[int, int]:
    """(back-facing, probed) counts of hits (prim, u, v) seen along ``dirs``: the
    interpolated vertex normal · ray direction > 0."""
    if prim.size == 0:
        return 0, 0
    corners = normals[faces[prim]]             # (k, 3, 3)
    w = np.stack([1.0 - u - v, u, v], axis=1)[:, :, None]
    n = np.sum(w * corners, axis=1)
    return int(np.count_nonzero(np.sum(n * dirs, axis=1) > 0)), int(prim.size)


def sample_buffer(image: np.ndarray, p0: int, n_pix: int, spp: int):
    """(block, samples): the chunk's pixels in ``image`` (n_pix, 4) and the (n_pix·spp, 4)
    float32 buffer its samples are written to — the block itself at 1 spp (no accumulation)."""
    block = image.reshape(-1, 4)[p0:p0 + n_pix]
    if spp == 1:
        return block, block
    return block, np.empty((n_pix * spp, 4), dtype=np.float32)


def resolve_samples(block: np.ndarray, samples: np.ndarray, spp: int,
                    transparent: bool) -> None:
    """Average each pixel's ``spp`` samples (n_pix·spp, 4) into ``block`` (n_pix, 4).

    Straight alpha: with a transparent background (sample alpha 1 on the mesh, 0 off it) the
    colour is the mean over the samples that hit and alpha their fraction.
    """
    if spp == 1:
        return
    s = samples.reshape(-1, spp, 4)
    if transparent:
        cnt = s[:, :, 3].sum(axis=1)
        block[:, :3] = (s[:, :, :3] * s[:, :, 3:]).sum(axis=1) / np.maximum(cnt, 1.0)[:, None]
        block[:, 3] = cnt / spp
    else:
        block[:, :3] = s[:, :, :3].mean(axis=1)
        block[:, 3] = 1.0
