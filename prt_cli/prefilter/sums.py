"""The prefiltered radiance, summed exactly over the map's own pixels and fast: one FFT per
lat-long row for the near lobe, a coarser mip for its far tail, the brightest pixels always
at their own centres; and the brute-force reference it is measured against (the package
docstring explains the method and its measured accuracy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .ggx import lobe_weight


#: Largest output face size (and base cube size): 2048² × 6 float32 is 300 MB per level.
MAX_SIZE = 2048


#: The near part of the lobe is summed exactly over the source's own pixels out to this many
#: α of angle (or the whole sphere for wide lobes); beyond it the GGX tail (∝ α²/γ⁴) is smooth
#: and is summed over a coarser mip. 24α keeps ≥ 99.3 % of the lobe's weight in the exact part.
NEAR_ALPHAS = 24.0
#: The source pixel must be at most α / this wide for the exact sum to resolve the lobe …
PIXELS_PER_ALPHA = 8.0
#: … and at most this wide (rad) whatever α: a bright source smaller than a pixel (the sun)
#: is placed at the pixel's centre, which a wide lobe still sees (π/256: 0.7°).
MAX_SOURCE_PIXEL = math.pi / 256
#: The tail beyond NEAR_ALPHAS·α is summed over a mip with pixels of at most that angle / this.
FAR_PIXELS = 16.0
#: A cube level is computed on a pole-to-pole lat-long grid with at least this many rows per
#: cube texel angle (and GRID_PER_ALPHA per α, at least MIN_GRID_ROWS), then read bicubically:
#: the interpolation adds ≤ 0.2 % at every level (bench/bench_prefilter.py).
GRID_OVERSAMPLE = 1
MIN_GRID_ROWS = 32


#: A map in another layout (cube faces, a cross, an angular map) is resampled to a lat-long of
#: this many times the height that holds about as many pixels as the map (capped at MAX_SIZE):
#: bilinear resampling at the map's own density blurs it by about a pixel: against brute force
#: over the map's own pixels, sky.hdr as an angular map was 0.72 % off at its sharpest level
#: and 0.3 % at the rough ones, 0.31 % and 0.02 % at twice the height (crosses and faces:
#: 0.22 → 0.17 %; bench/bench_prefilter.py --layouts); tests/test_prefilter.py's 32² faces
#: 0.9–1.1 → 0.70 % at roughness 0.2.
RESAMPLE_OVERSAMPLE = 2
#: Lat-long pixels resampled per block (2×2 lookups each): bounds the memory of the lookups.
RESAMPLE_BLOCK_PIXELS = 1 << 18


def _latlong_levels(env) -> list:
    """The map as a lat-long image and its mips: [(H, 2H, 3) float64, …] halving down to 2×1.

    A lat-long map of even height is used as stored; any other map (every other layout, an
    odd lat-long) is resampled at a power-of-two height (:data:`RESAMPLE_OVERSAMPLE` times
    the one with about as many pixels as the map), each pixel the solid-angle-weighted mean
    of 2×2 bilinear lookups. Each mip is the solid-angle-weighted mean of 2×2 pixels, so every
    level integrates the map exactly as the level above."""
    if env.layout == "latlong" and env.image.shape[0] % 2 == 0:
        return _mips(env.image.astype(np.float64))
    same = 2 ** max(1, round(math.log2(math.sqrt(max(env.n_pixels, 2) / 2.0))))
    return _mips(_resampled_latlong(env, int(min(MAX_SIZE, RESAMPLE_OVERSAMPLE * same))))


def _resampled_latlong(env, h: int) -> np.ndarray:
    """``env`` as an (h, 2h, 3) float64 lat-long: each pixel the solid-angle-weighted mean of
    2×2 bilinear lookups at the centres of its quarters, in blocks of rows."""
    from ..envmap.latlong import latlong_dir, latlong_row_solid_angles

    out = np.empty((h, 2 * h, 3))
    om = latlong_row_solid_angles(4 * h, 2 * h).reshape(h, 2)           # sub-row solid angles
    u = (np.arange(4 * h) + 0.5) / (4 * h)
    rows = max(1, RESAMPLE_BLOCK_PIXELS // (2 * h))
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        v = (np.arange(2 * r0, 2 * r1) + 0.5) / (2 * h)
        fine = env.lookup(latlong_dir(u[None, :], v[:, None]).reshape(-1, 3))
        block = fine.astype(np.float64).reshape(r1 - r0, 2, 2 * h, 2, 3)
        w = om[r0:r1]
        out[r0:r1] = ((block * w[:, :, None, None, None]).sum(axis=(1, 3))
                      / (2.0 * w.sum(axis=1))[:, None, None])
    return out


def _mips(img: np.ndarray) -> list:
    """``img`` and its solid-angle-weighted 2×2 means down to 2 rows."""
    from ..envmap.latlong import latlong_row_solid_angles

    levels = [img]
    while levels[-1].shape[0] >= 2 and levels[-1].shape[0] % 2 == 0 and levels[-1].shape[1] % 2 == 0:
        a = levels[-1]
        h, w = a.shape[0] // 2, a.shape[1] // 2
        om = latlong_row_solid_angles(a.shape[1], a.shape[0]).reshape(h, 2)
        b = (a.reshape(h, 2, w, 2, 3) * om[:, :, None, None, None]).sum(axis=(1, 3))
        levels.append(b / (2.0 * om.sum(axis=1))[:, None, None])
        if h < 2:
            break
    return levels


#: The brightest pixels (by energy Ω·L) taken out of the mips and summed exactly. A mip moves a
#: compact bright source (the sun) to the centre of its pixel block: an error of first order in
#: the pixel size where the lobe is steep (0.6 % at roughness 0.43 on the 1k winter sky with its
#: 1.9e5-bright sun), which summing these pixels at their own centres removes.
BRIGHT_PIXELS = 1024


@dataclass
class Source:
    """A map prepared for prefiltering: ``levels`` its lat-long mips (see
    :func:`latlong_pyramid`); ``rest`` the same with the :data:`BRIGHT_PIXELS` brightest
    pixels of the base level set to 0; ``bright_dirs`` (K, 3) their directions and
    ``bright_energy`` (K, 3) their Ω·L."""

    levels: list
    rest: list
    bright_dirs: np.ndarray
    bright_energy: np.ndarray


def latlong_pyramid(env) -> Source:
    """The map as lat-long mips [(H, 2H, 3) float64, …] halving down to 2×1, and the same
    without its brightest pixels (:class:`Source`).

    A lat-long map is used as stored; any other layout is resampled (2×2 bilinear lookups
    per pixel) at the power-of-two height with about as many pixels as the map. Each mip is
    the solid-angle-weighted mean of 2×2 pixels, so every level integrates the map exactly
    as the level above."""
    from ..envmap.latlong import latlong_directions, latlong_row_solid_angles

    levels = _latlong_levels(env)
    base = levels[0]
    h, w = base.shape[:2]
    omega = np.repeat(latlong_row_solid_angles(w, h)[:, None], w, axis=1).reshape(-1)
    energy = base.reshape(-1, 3) * omega[:, None]
    k = min(BRIGHT_PIXELS, energy.shape[0])
    pick = np.argpartition(energy.max(axis=1), -k)[-k:]
    rest_base = base.copy().reshape(-1, 3)
    rest_base[pick] = 0.0
    rest = _mips(rest_base.reshape(h, w, 3))
    dirs = latlong_directions(w, h).reshape(-1, 3)[pick]
    return Source(levels, rest, dirs, energy[pick])


def _pick_level(levels: list, texel: float) -> np.ndarray:
    """The coarsest level whose pixels (π/H rad) are at most ``texel`` wide (else the base)."""
    best = levels[0]
    for lv in levels:
        if math.pi / lv.shape[0] <= texel:
            best = lv
    return best


def _row_sums(src: np.ndarray, theta_out: np.ndarray, w_out: int, alpha: float, near: float,
              part: str, chunk: int = 8):
    """Σ over the pixels of lat-long ``src`` of K_α(r·l) · window · Ω · L for output
    directions on rows ``theta_out`` (R,) and ``w_out`` pixel-centred columns: (R, w_out, 3)
    sums and (R,) weight totals.

    For one output row θ and one source row θ', K depends on the columns only through
    Δφ, so the sum over the row is a circular convolution along φ: one FFT per source row,
    products summed over the rows, one inverse FFT per output row. ``part`` is ``"near"``
    (the lobe out to angle ``near``, tapered over its last half; only source rows within
    ``near`` of θ contribute) or ``"far"`` (the rest of the lobe; every row)."""
    from ..envmap.latlong import latlong_row_solid_angles

    h, w = src.shape[:2]
    theta = (np.arange(h) + 0.5) * math.pi / h
    omega = latlong_row_solid_angles(w, h)
    spec = np.fft.rfft(src, axis=1).astype(np.complex64)                  # (h, w/2+1, 3)
    n = np.arange(w)
    whole = near >= math.pi                            # the whole lobe, no taper, every row
    span = min(h, int(math.ceil(near / (math.pi / h))) * 2 + 2)
    every_row = whole or part == "far" or span >= h
    sums = np.zeros((len(theta_out), w_out, 3))
    totals = np.zeros(len(theta_out))
    cos_n = np.cos(2.0 * math.pi * n / w).astype(np.float32)
    lo = math.cos(near)
    inv = 1.0 / max(math.cos(0.5 * near) - lo, 1e-12)
    for s0 in range(0, len(theta_out), chunk):
        th = theta_out[s0:s0 + chunk]                                      # (c,)
        if not every_row:
            first = np.clip(np.floor(th / (math.pi / h)).astype(int) - span // 2, 0, h - span)
            rows = first[:, None] + np.arange(span)[None, :]               # (c, span)
        else:
            rows = np.broadcast_to(np.arange(h), (len(th), h))
        # cos γ of every (output row, source row, column offset), in float32: the kernel
        # and its FFT are the cost, and float32 keeps ~1e-7 of a lobe that varies over ≥ 1e-3
        ct = (np.cos(th)[:, None, None] * np.cos(theta[rows])[:, :, None]).astype(np.float32)
        st = (np.sin(th)[:, None, None] * np.sin(theta[rows])[:, :, None]).astype(np.float32)
        cos_g = np.clip(ct + st * cos_n[None, None, :], -1.0, 1.0)
        k = lobe_weight(cos_g, alpha)
        if not whole:
            # a smooth partition of unity in cos γ: 1 inside γ = near/2, 0 beyond γ = near
            taper = np.clip((cos_g - lo) * inv, 0.0, 1.0)
            taper = taper * taper * (3.0 - 2.0 * taper)                     # smoothstep
            k = k * (taper if part == "near" else 1.0 - taper)
        k *= omega[rows][:, :, None].astype(np.float32)
        kspec = np.fft.rfft(k, axis=2)                                      # (c, r, w/2+1)
        totals[s0:s0 + chunk] = kspec[:, :, 0].real.sum(axis=1, dtype=np.float64)
        conv = np.einsum("crm,crmk->cmk", kspec, spec[rows])               # (c, w/2+1, 3)
        sums[s0:s0 + chunk] = _at_columns(conv, w, w_out)
    return sums, totals


def _at_columns(spectrum: np.ndarray, w: int, w_out: int) -> np.ndarray:
    """Values at ``w_out`` pixel-centred columns of a periodic row given by the rfft (of
    length ``w``) of its samples at ``w`` pixel-centred columns: (c, w_out, 3).

    The circular convolution above gives the sums at output azimuths equal to the source's
    column centres; other centres are reached exactly (w_out dividing w, by decimation of a
    half-column-shifted row) or by trigonometric interpolation (w_out > w: the far part is
    smooth)."""
    m = np.arange(spectrum.shape[1])
    if w_out <= w and w % w_out == 0:
        step = w // w_out
        shift = (step - 1) / 2.0                         # output centre in source columns
        phase = np.exp(2j * math.pi * m * shift / w)[None, :, None]
        full = np.fft.irfft(spectrum * phase, n=w, axis=1)
        return full[:, ::step]
    phase = np.exp(1j * math.pi * m * (1.0 / w_out - 1.0 / w))[None, :, None]
    spec = spectrum * phase
    if w % 2 == 0:
        spec[:, -1] = 0.0                                  # drop the ambiguous Nyquist term
    return np.fft.irfft(spec, n=w_out, axis=1) * (w_out / w)


def _level_sums(src: Source, theta: np.ndarray, w_out: int, alpha: float):
    """The sums of :func:`_row_sums` (near part and tail) for rows ``theta`` and ``w_out``
    columns, and whether they left the brightest pixels out (``split``: the caller adds
    :func:`_bright_sums`). The exact near part on the base level keeps every pixel; on a mip
    it runs on the mips without the brightest pixels, and so does the tail."""
    near = min(math.pi, NEAR_ALPHAS * alpha)
    want = min(alpha / PIXELS_PER_ALPHA, MAX_SOURCE_PIXEL)
    index = max((i for i, lv in enumerate(src.levels) if math.pi / lv.shape[0] <= want),
                default=0)
    split = index > 0
    pyramid = src.rest if split else src.levels
    fine = pyramid[index]
    if fine.shape[1] < w_out or fine.shape[1] % w_out:
        j = next((i for i in range(len(pyramid) - 1, -1, -1)
                  if pyramid[i].shape[1] >= w_out and pyramid[i].shape[1] % w_out == 0), 0)
        fine = pyramid[j]
        split = split and j > 0
        pyramid = src.rest if split else src.levels
        fine = pyramid[j]
    sums, totals = _row_sums(fine, theta, w_out, alpha, near, "near")
    if near < math.pi:
        coarse = _pick_level(pyramid, near / FAR_PIXELS)
        far_sums, far_totals = _row_sums(coarse, theta, w_out, alpha, near, "far")
        sums += far_sums
        totals += far_totals
    return sums, totals, split


def _bright_sums(src: Source, dirs: np.ndarray, alpha: float, chunk: int = 65536) -> np.ndarray:
    """Σ_k K_α(r·l_k) Ω_k L_k over the brightest pixels, at unit ``dirs`` (N, 3): (N, 3)."""
    out = np.empty((dirs.shape[0], 3))
    for s0 in range(0, dirs.shape[0], chunk):
        t = dirs[s0:s0 + chunk] @ src.bright_dirs.T
        out[s0:s0 + chunk] = lobe_weight(t, alpha) @ src.bright_energy
    return out


def prefilter_latlong_rows(src: Source, height: int, alpha: float,
                           theta: np.ndarray | None = None, width: int | None = None) -> np.ndarray:
    """P_α on a lat-long grid of ``height`` rows (2:1, conventions §3), (H, 2H, 3) float64:
    exact sums over the source's pixels for the lobe out to :data:`NEAR_ALPHAS`·α (the
    source mip with pixels ≤ α / :data:`PIXELS_PER_ALPHA`), the tail over a mip with pixels
    ≤ 1/:data:`FAR_PIXELS` of that angle, the brightest pixels at their own centres.
    ``theta`` : the rows' polar angles (default the pixel centres (i + ½)π/H); ``width`` :
    the columns (default 2H), always pixel-centred in φ."""
    from ..envmap.latlong import latlong_dir

    if theta is None:
        theta = (np.arange(height) + 0.5) * math.pi / height
    w_out = 2 * height if width is None else int(width)
    sums, totals, split = _level_sums(src, theta, w_out, alpha)
    if split:
        u = (np.arange(w_out) + 0.5) / w_out
        grid = latlong_dir(u[None, :], (theta / math.pi)[:, None]).reshape(-1, 3)
        sums += _bright_sums(src, grid, alpha).reshape(len(theta), w_out, 3)
    return sums / totals[:, None, None]


def prefilter_directions(src: Source, dirs: np.ndarray, alpha: float,
                         height: int | None = None) -> np.ndarray:
    """P_α along any unit ``dirs`` (N, 3), (N, 3) float32: computed on a grid of ``height``
    rows from pole to pole (θ_i = iπ/(H−1), so the poles are samples) and 2(H−1)
    pixel-centred columns, then read with Catmull–Rom bicubic interpolation (periodic in φ, continued across
    the poles). Default height: :data:`GRID_PER_ALPHA` rows per α. ``alpha`` = 0 reads the map
    itself (its finest level, bilinearly)."""
    from ..envmap.load import EnvMap

    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    if alpha <= 0.0:
        grid = EnvMap("latlong", "", image=np.ascontiguousarray(src.levels[0], np.float32))
        return grid.lookup(d)
    if height is None:
        height = grid_rows(alpha)
    theta = np.arange(height) * math.pi / (height - 1)
    sums, totals, split = _level_sums(src, theta, 2 * (height - 1), alpha)
    # the kernel's total weight depends on θ only through the discretisation: linear in θ
    total_at = np.interp(np.arccos(np.clip(d[:, 1], -1.0, 1.0)), theta, totals)
    out = _bicubic_polar(sums / totals[:, None, None], d)
    if split:                        # the brightest pixels, exactly at each direction
        out += _bright_sums(src, d, alpha) / total_at[:, None]
    return out.astype(np.float32)


#: Rows of the interpolation grid per α of lobe width (bicubic: ≤ 0.2 % at every level of the
#: benchmark's maps), and the fewest rows.
GRID_PER_ALPHA = 3.0


def grid_rows(alpha: float, texel: float | None = None) -> int:
    """Rows (a power of two plus one, pole to pole) of the grid a level is computed on:
    :data:`GRID_PER_ALPHA` per α and :data:`GRID_OVERSAMPLE` per output texel angle."""
    need = max(GRID_PER_ALPHA * math.pi / alpha,
               GRID_OVERSAMPLE * math.pi / texel if texel else 0.0, MIN_GRID_ROWS)
    return int(min(MAX_SIZE, 2 ** math.ceil(math.log2(need)))) + 1


def _catmull_rom(t: np.ndarray) -> np.ndarray:
    """The four Catmull–Rom weights (N, 4) of the taps at −1, 0, 1, 2 for fractions t."""
    t2, t3 = t * t, t * t * t
    return np.stack([-0.5 * t3 + t2 - 0.5 * t, 1.5 * t3 - 2.5 * t2 + 1.0,
                     -1.5 * t3 + 2.0 * t2 + 0.5 * t, 0.5 * t3 - 0.5 * t2], axis=1)


def _bicubic_polar(img: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bicubic lookup of a pole-to-pole grid ``img`` (H, W, 3) (rows θ_i = iπ/(H−1), columns
    φ_j = 2π(j + ½)/W in prt's lat-long mapping, conventions §3) at unit directions ``d``."""
    h, w = img.shape[:2]
    # rows beyond a pole continue on the opposite meridian: row −k is row k at φ + π
    half = w // 2
    top = np.roll(img[1:3][::-1], half, axis=1)
    bottom = np.roll(img[-3:-1][::-1], half, axis=1)
    padded = np.concatenate([top, img, bottom])                          # rows −2 … H+1
    theta = np.arccos(np.clip(d[:, 1], -1.0, 1.0))
    phi = np.mod(np.arctan2(d[:, 0], -d[:, 2]), 2.0 * math.pi)
    y = theta / (math.pi / (h - 1))
    x = phi / (2.0 * math.pi / w) - 0.5
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 2)
    x0 = np.floor(x).astype(np.int64)
    wy = _catmull_rom(y - y0)
    wx = _catmull_rom(x - x0)
    flat = padded.reshape(-1, img.shape[2])
    out = np.zeros((d.shape[0], img.shape[2]))
    for i in range(4):
        base = (y0 + i + 1) * w                                          # padded row y0+i−1
        for j in range(4):
            out += (wy[:, i] * wx[:, j])[:, None] * flat[base + (x0 + j - 1) % w]
    return out


def prefilter_reference(env, dirs: np.ndarray, alpha: float, chunk: int = 8) -> np.ndarray:
    """P_α along ``dirs`` (N, 3) by brute force over every pixel of ``env`` (exact solid
    angles): the reference of the tests and the benchmark. (N, 3) float64. Slow: N × pixels."""
    src_dirs, omega, rad = env.samples()
    rad = rad.astype(np.float64)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    out = np.empty((d.shape[0], 3))
    for s in range(0, d.shape[0], chunk):
        t = d[s:s + chunk] @ src_dirs.T                                 # (k, P)
        w = lobe_weight(t, alpha) * omega
        out[s:s + chunk] = (w @ rad) / w.sum(axis=1, keepdims=True)
    return out
