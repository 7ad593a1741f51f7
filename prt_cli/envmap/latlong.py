"""The lat-long layout (conventions §3): pixel directions, exact row solid angles, lookup, and
its fast separable projection.

With u = (i+½)/W, v = (j+½)/H, θ = πv and φ = 2πu a pixel looks along
ω = (sin φ sin θ, cos θ, −cos φ sin θ) (Mitsuba 3's and Blender's mapping); the image is 2:1.

Lat-long is separable [1]: the patch integral of Y_lm factors into a row integral of the
normalised associated Legendre function (Gauss–Legendre, 8 nodes per row: exact to rounding)
and a column sum of cos/sin mφ. The projection first takes each row's Fourier modes m < n —
a float64 matrix product of blocks of rows (their channels made contiguous, a few MB at a
time) with the (W, 2n − 1) table of cos/sin mφ — and then, per m, a float64 product of the
(n − m, H) Legendre table (the θ-deconvolution folded into it: the stencil is symmetric) with
those modes. The work is O(H·W·n) rather than the O(H·W·n²/2) of applying the Legendre table
to every column first (at 26 bands 4× less on a 2048×1024 map, measured in
``bench/bench_project.py``). Besides reading the file, the whole path is one validation
pass over the pixels (:mod:`.load`) and these products; nothing evaluates n² functions per
pixel. The result is in a frame whose polar axis is the lat-long's
pole (+y); one exact SH rotation (Ivanic–Ruedenberg, :mod:`prt_cli.rotation`; this frame
change is a reflection, det −1) takes it to prt's +z-polar basis, and any ``rotation`` is
folded into that one step.

References
[1] J. R. Driscoll, D. M. Healy, "Computing Fourier transforms and convolutions on the
    2-sphere", Adv. Appl. Math. 15, 1994 (separation of variables on equiangular grids).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import sh
from ..parallel import available_cores, map_threads
from ..rotation import sh_rotation_blocks
from .base import Layout, Region
from .basis import _apply_blocks

#: Lat-long frame change: local coordinates (x', y', z') = (−z, x, y) put the pole (+y) on z'
#: and make the local azimuth equal the lat-long φ. det = −1 (a reflection).
_LATLONG_FRAME = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Gauss–Legendre nodes per lat-long row for the row integral of Λ_lm sin θ: the integrand is
#: analytic on a row of width π/H, so 8 nodes are exact to rounding for any H ≥ 16 bands.
_LATLONG_ROW_NODES = 8


def latlong_dir(u, v) -> np.ndarray:
    """Lat-long texture coordinates (u, v) ∈ [0, 1]² → unit directions (..., 3) float64:
    θ = πv, φ = 2πu, ω = (sin φ sin θ, cos θ, −cos φ sin θ) (conventions §3)."""
    u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    phi = 2.0 * np.pi * u
    theta = np.pi * v
    st = np.sin(theta)
    return np.stack([np.sin(phi) * st, np.cos(theta), -np.cos(phi) * st], axis=-1)


def latlong_directions(width: int, height: int) -> np.ndarray:
    """Pixel-centre directions of a lat-long map, (H, W, 3) float64 (conventions §3)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    return latlong_dir(u[None, :], v[:, None])


def latlong_row_solid_angles(width: int, height: int) -> np.ndarray:
    """Exact solid angle of one pixel of each row, (H,) float64: (2π/W)(cos θ_j − cos θ_j+1)."""
    j = np.arange(height)
    return (2.0 * np.pi / width) * (np.cos(np.pi * j / height) - np.cos(np.pi * (j + 1) / height))


@functools.lru_cache(maxsize=8)
def _latlong_tables(height: int, n_bands: int):
    """(P, ls, ms): P (K, H) float64 row integrals of Λ_lm sin θ (deconvolved along θ) for the
    K = n(n+1)/2 pairs 0 ≤ m ≤ l < n, grouped by m (ls, ms: their l and m)."""
    n = n_bands
    xg, wg = sh.gauss_legendre(_LATLONG_ROW_NODES)
    j = np.arange(height)[:, None]
    half = 0.5 * np.pi / height
    theta = (np.pi * (j + 0.5) / height + half * xg[None, :])              # (H, q)
    st = np.sin(theta)
    weight = half * wg[None, :] * st                                       # dθ sin θ
    # One pass of the recurrence (sh._normalised_legendre) in the order it runs — m, then
    # l ≥ m — which is the row order P wants: Q_lm sin^m θ, integrated over each row's nodes.
    ls, ms = [], []
    p = np.empty((n * (n + 1) // 2, height))
    s_pow = weight.copy()                                                  # sin^m θ · weight
    current = 0
    for row, (l, m, q) in enumerate(sh._normalised_legendre(np.cos(theta), n)):
        if m != current:
            s_pow *= st
            current = m
        np.einsum("hq,hq->h", q, s_pow, out=p[row])
        ls.append(l)
        ms.append(m)
    ls = np.array(ls)
    ms = np.array(ms)
    # Deconvolve along θ with the symmetric zero-flux stencil, applied to the table instead of
    # the image (Σ_j P_j (S L)_j = Σ_j (S P)_j L_j): P ← P − Δ_j P / 24. Row sums are kept.
    d = np.diff(p, axis=1)
    lap = np.zeros_like(p)
    lap[:, :-1] += d
    lap[:, 1:] -= d
    return p - lap / 24.0, ls, ms


@functools.lru_cache(maxsize=8)
def _fourier_table(width: int, n_bands: int) -> np.ndarray:
    """The column factors, (W, 2n − 1) float64: column 0 is Δφ (m = 0), columns 2m − 1 and
    2m are Δφ·√2 cos mφ_i and Δφ·√2 sin mφ_i (m > 0).

    Along φ the pixel-average of a mode is sinc(m/W) × its centre value, and the exact column
    integral of the average carries the same sinc back: the two cancel, leaving the periodic
    rectangle rule on the centres, exact for every m < W/2. (Modes at or above the Nyquist
    limit m ≥ W/2 cannot be deconvolved: they keep the plain column integral, which still
    integrates a constant row to zero.)
    """
    phi = 2.0 * np.pi * (np.arange(width) + 0.5) / width
    delta = 2.0 * np.pi / width
    out = np.zeros((width, 2 * n_bands - 1))
    out[:, 0] = delta
    for m in range(1, n_bands):
        f = math.sqrt(2.0) * delta * (1.0 if 2 * m < width else np.sinc(m / width))
        out[:, 2 * m - 1] = f * np.cos(m * phi)
        out[:, 2 * m] = f * np.sin(m * phi)
    return out


@functools.lru_cache(maxsize=16)
def _latlong_frame_blocks(n_bands: int) -> list:
    return sh_rotation_blocks(_LATLONG_FRAME.T, n_bands)


@functools.lru_cache(maxsize=16)
def _latlong_frame_blocks_inverse(n_bands: int) -> list:
    return sh_rotation_blocks(_LATLONG_FRAME, n_bands)


#: Rows whose Fourier modes are taken in one product: their (3, W) channel-major copy stays a
#: few MB even for a 16384-wide map.
_ROW_BLOCK = 32


def _project_latlong(img: np.ndarray, n: int) -> np.ndarray:
    """Coefficients in the lat-long's own frame (pole on z'), (n², 3) float64."""
    h, w = img.shape[:2]
    p, ls, ms = _latlong_tables(h, n)
    table = _fourier_table(w, n)                             # (W, 2n − 1) float64
    modes = np.empty((h, 3, 2 * n - 1))                      # per row and channel

    def rows(block):
        # float64 on single-threaded BLAS (see prt_cli.parallel), one block of rows per call:
        # each row's modes come from its own pixels only, so the result does not depend on
        # the blocks or the thread count, and a white map's zero coefficients stay at
        # rounding (float32 sums over a row's 2048 pixels drifted by 2e-6).
        a, b = block
        x = np.array(img[a:b].transpose(0, 2, 1), dtype=np.float64).reshape(-1, w)
        np.matmul(x, table, out=modes[a:b].reshape(-1, 2 * n - 1))

    map_threads(rows, [(a, min(h, a + _ROW_BLOCK)) for a in range(0, h, _ROW_BLOCK)],
                available_cores())
    out = np.zeros((n * n, 3))
    k0 = 0
    for m in range(n):
        k1 = k0 + (n - m)
        lm = ls[k0:k1] * (ls[k0:k1] + 1)
        legendre = p[k0:k1]                                  # (n − m, H)
        if m == 0:
            out[lm] = legendre @ modes[:, :, 0]
        else:
            out[lm + m] = legendre @ modes[:, :, 2 * m - 1]
            out[lm - m] = legendre @ modes[:, :, 2 * m]
        k0 = k1
    return out


class LatLong(Layout):
    """The lat-long layout: one 2:1 image, every pixel used, separable projection."""

    name = "latlong"
    title = "lat-long"
    size_rule = "lat-long map must be 2:1 (width = 2 x height), got {w}x{h}"

    def fits(self, width: int, height: int) -> bool:
        return width == 2 * height

    def directions(self, region: Region, rows: slice, cols: slice = slice(None)) -> np.ndarray:
        h, w = region.shape
        v = (np.arange(h)[rows] + 0.5) / h
        u = (np.arange(w)[cols] + 0.5) / w
        return latlong_dir(u[None, :], v[:, None])

    def solid_angles(self, region: Region, rows: slice) -> np.ndarray:
        # every pixel of a row covers the same solid angle: a read-only broadcast view, not
        # an (H, W) array of copies (16 MB for a 2048×1024 map)
        h, w = region.shape
        om = latlong_row_solid_angles(w, h)[rows]
        return np.broadcast_to(om[:, None], (om.size, w))

    def lookup(self, env, dirs: np.ndarray, sampler) -> np.ndarray:
        x, y, z = dirs[:, 0], dirs[:, 1], dirs[:, 2]
        h, w = env.image.shape[:2]
        phi = np.mod(np.arctan2(x, -z), 2.0 * np.pi)
        theta = np.arccos(np.clip(y, -1.0, 1.0))
        px = phi / (2.0 * np.pi) * w - 0.5
        py = theta / np.pi * h - 0.5
        return sampler(env.image, px, py, wrap_x=True)

    def project(self, env, n_bands: int, rotation: np.ndarray | None) -> np.ndarray:
        local = _project_latlong(env.image, n_bands)
        # local coefficients c' = D(M) c, M = _LATLONG_FRAME; world c = D(Mᵀ) c'; rotated: D(R Mᵀ)
        blocks = (_latlong_frame_blocks(n_bands) if rotation is None
                  else sh_rotation_blocks(np.asarray(rotation, dtype=np.float64)
                                          @ _LATLONG_FRAME.T, n_bands))
        return _apply_blocks(blocks, local)


#: The lat-long layout object.
LATLONG = LatLong()
