"""GGX-prefiltered environment maps and the split-sum BRDF table (Karis 2013) — ``prt prefilter``.

Real-time engines light glossy surfaces with the *split-sum* approximation [1]: the specular
integral ∫ L(l) f(l, v) (n·l) dl is split into a prefiltered radiance, looked up per pixel in
a mip chain whose level k was convolved with the GGX lobe of roughness r_k, and a 2-D table
of the BRDF's directional albedo (scale A and bias B of F0) indexed by (n·v, roughness).

**The prefiltered radiance** of a direction r at GGX width α (α = roughness², the usual
"perceptual" mapping [1], [2]) assumes n = v = r, which makes the lobe symmetric about r:

    P_α(r) = ∫ L(l) K_α(r·l) dl / ∫ K_α(r·l) dl,   K_α(t) = max(t, 0) · D_α(√((1+t)/2)),

with D_α(cos θ_h) = α² / (π ((α² − 1) cos² θ_h + 1)²) the GGX (Trowbridge–Reitz) normal
distribution: the half vector of r and l makes cos θ_h = √((1 + r·l)/2) with r, so the weight
depends on r·l alone. :func:`prefilter_reference` evaluates this integral by brute force over
every pixel of the source map (exact per-pixel solid angles, conventions §3): the reference the
tests and the benchmark measure against.

**The fast path** (:func:`prefilter_latlong_rows`) is the same sum, exactly, organised so that
it is cheap. On a lat-long grid, the weight between an output direction on row θ and a source
pixel on row θ' depends on their columns only through the azimuth difference Δφ, so the sum over
each source row is a circular convolution along φ: one FFT per source row, and for each output
row the spectra of the kernel rows times the source rows, summed, and one inverse FFT. The lobe
out to an angle of :data:`NEAR_ALPHAS`·α is summed over the source's own pixels (only the source
rows that close to the output row contribute; the source mip used has pixels ≤ α /
:data:`PIXELS_PER_ALPHA` and ≤ :data:`MAX_SOURCE_PIXEL`); GGX's long tail (∝ α²/γ⁴) beyond
it, split off with a smooth partition of unity, is summed over a coarser mip
(:data:`FAR_PIXELS`). Whenever a mip stands in for the map, the :data:`BRIGHT_PIXELS`
brightest pixels are taken out of it and summed exactly at their own centres (a mip would
move a sun to the centre of its pixel block). Cube levels are computed on a pole-to-pole lat-long grid at least as fine as their texels
and the lobe (:data:`GRID_OVERSAMPLE`, :data:`GRID_PER_ALPHA`) and read with Catmull–Rom
bicubic interpolation at the texel centres. Measured against
:func:`prefilter_reference` on the shared 1k HDR maps (a sun holding half the energy in 0.1 %
of the sphere included): ≤ 0.06 % relative RMSE at every level (bench/bench_prefilter.py,
docs/accuracy.md). Filtered importance sampling [3] was tried first: with 128 GGX samples per
texel it stayed 6–17 % from brute force on the sunny map, because the sun is either missed by
the samples or smeared over a mip texel.

**Outputs** are in the layouts prt reads (conventions §3): each level a folder of six cube
faces ``posx … negz`` (the OpenGL faces of three.js, Babylon and glTF's
``EXT_lights_image_based``), or a lat-long image; ``prt project`` reads every level back.
Level k of N has roughness k/(N−1) (level 0 is the map itself, roughness 0) and size
``size >> k``.

**The BRDF table** (:func:`brdf_lut`): A(n·v, r) and B(n·v, r) with
∫ f (n·l) dl = F0·A + B for Schlick's Fresnel, the GGX distribution and Smith–Schlick
visibility with k = α/2 (Karis's choice for image-based lighting [1]), integrated by GGX importance
sampling of the half vector on the Fibonacci lattice (the BRDF is smooth: no source image to
miss), checked against plain quadrature over the hemisphere (:func:`brdf_reference`).

References
[1] B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course notes (split sum,
    prefiltered environment map, environment BRDF).
[2] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models for Refraction through
    Rough Surfaces", EGSR 2007 (GGX).
[3] J. Křivánek, M. Colbert, "Real-time Shading with Filtered Importance Sampling", EGSR 2008
    (the approach measured and not kept, see above).
[4] T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .envmap.cube import FACE_NAMES, FACE_TABLE, face_directions, Face
from .errors import ParameterError
from .sampling import fibonacci_lattice

#: Output layouts of ``prt prefilter``.
LAYOUTS = ("faces", "latlong")
#: Largest output face size (and base cube size): 2048² × 6 float32 is 300 MB per level.
MAX_SIZE = 2048
#: Side of the split-sum BRDF table, and its samples per entry (≤ 3e-3 from plain quadrature
#: down to n·v = 0.05, ~1e-4 elsewhere: tests/test_prefilter.py).
LUT_SIZE = 128
LUT_SAMPLES = 4096

# --------------------------------------------------------------------------- GGX

def ggx_ndf(cos_h, alpha: float) -> np.ndarray:
    """GGX normal distribution D_α(cos θ_h) = α² / (π ((α²−1) cos²θ_h + 1)²), per sr."""
    c2 = np.asarray(cos_h, dtype=np.float64) ** 2
    a2 = float(alpha) ** 2
    return a2 / (math.pi * ((a2 - 1.0) * c2 + 1.0) ** 2)


def ggx_half_vectors(u: np.ndarray, alpha: float) -> np.ndarray:
    """Half vectors (M, 3) in the local frame (+z = n) for points u (M, 2) in [0, 1)²,
    distributed with density D_α(h) cos θ_h (the inverse of the GGX CDF in cos² θ_h)."""
    a2 = float(alpha) ** 2
    c2 = (1.0 - u[:, 0]) / (1.0 + (a2 - 1.0) * u[:, 0])
    c = np.sqrt(c2)
    s = np.sqrt(np.maximum(0.0, 1.0 - c2))
    phi = 2.0 * math.pi * u[:, 1]
    return np.stack([s * np.cos(phi), s * np.sin(phi), c], axis=1)


def lobe_weight(t, alpha: float) -> np.ndarray:
    """K_α(t) = max(t, 0) · D_α(√((1+t)/2)): the prefilter weight of a direction l at
    t = r·l (see the module docstring). Same dtype as ``t`` (float32 stays float32)."""
    t = np.asarray(t)
    if t.dtype.kind != "f":
        t = t.astype(np.float64)
    a2 = t.dtype.type(float(alpha) ** 2)
    c2 = (1 + t) * t.dtype.type(0.5)                       # cos² θ_h of the half vector
    d = a2 / (t.dtype.type(math.pi) * ((a2 - 1) * c2 + 1) ** 2)
    return np.maximum(t, 0) * d


def default_roughness(levels: int) -> np.ndarray:
    """Roughness of each of ``levels`` levels: k/(N−1) (0 for a single level)."""
    return np.linspace(0.0, 1.0, levels) if levels > 1 else np.zeros(1)


# --------------------------------------------------------------------------- cube pyramid

def cube_directions(size: int) -> np.ndarray:
    """Pixel-centre directions of a cube of face size ``size`` in prt's face order and
    orientation (conventions §3), (6, s, s, 3) float64."""
    return np.stack([face_directions(_face(name, size)) for name in FACE_NAMES])


def _face(name: str, size: int) -> Face:
    c, s, t = FACE_TABLE[name]
    return Face(name, np.zeros((size, size, 3), np.float32), c, s, t)


def _onb(n: np.ndarray):
    """Tangent and bitangent (N, 3) completing unit normals n to orthonormal frames [4]."""
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    bt = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, bt


# --------------------------------------------------------------------------- prefiltering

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


def _latlong_levels(env) -> list:
    """The map as a lat-long image and its mips: [(H, 2H, 3) float64, …] halving down to 2×1.

    A lat-long map is used as stored; any other layout is resampled (2×2 bilinear lookups
    per pixel) at the power-of-two height with about as many pixels as the map. Each mip is
    the solid-angle-weighted mean of 2×2 pixels, so every level integrates the map exactly
    as the level above."""
    from .envmap.latlong import latlong_directions, latlong_row_solid_angles

    if env.layout == "latlong" and env.image.shape[0] % 2 == 0:
        img = env.image.astype(np.float64)
    else:
        h = int(min(MAX_SIZE, 2 ** max(1, round(math.log2(math.sqrt(max(env.n_pixels, 2) / 2.0))))))
        fine = latlong_directions(4 * h, 2 * h).reshape(-1, 3)
        img = env.lookup(fine).astype(np.float64).reshape(2 * h, 2, 2 * h, 2, 3)
        om = latlong_row_solid_angles(4 * h, 2 * h).reshape(h, 2)
        img = (img * om[:, :, None, None, None]).sum(axis=(1, 3)) / (2.0 * om.sum(axis=1))[:, None, None]
    return _mips(img)


def _mips(img: np.ndarray) -> list:
    """``img`` and its solid-angle-weighted 2×2 means down to 2 rows."""
    from .envmap.latlong import latlong_row_solid_angles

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
    from .envmap.latlong import latlong_directions, latlong_row_solid_angles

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
    from .envmap.latlong import latlong_row_solid_angles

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
    from .envmap.latlong import latlong_dir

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
    from .envmap.load import EnvMap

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


@dataclass
class PrefilterLevel:
    """One level: ``roughness`` (α = roughness²), ``size`` (face size, or lat-long height),
    ``image`` — (6, s, s, 3) float32 faces in prt's order, or (s, 2s, 3) lat-long."""

    roughness: float
    size: int
    image: np.ndarray

    @property
    def alpha(self) -> float:
        return self.roughness ** 2

    @property
    def faces(self) -> list:
        """The six faces as a list (faces layout only)."""
        return list(self.image)


@dataclass
class Prefiltered:
    """The levels of :func:`prefilter_cube` / :func:`prefilter_latlong` and how they were
    made (``meta``: base size, samples, layout)."""

    levels: list
    meta: dict = field(default_factory=dict)


def check_levels(size: int, levels: int | None, roughness=None) -> np.ndarray:
    """Validate ``size`` (a power of two, 1 … MAX_SIZE), ``levels`` (1 … log2(size)+1,
    default all of them) and explicit ``roughness`` values; returns the roughness per level."""
    if not (isinstance(size, (int, np.integer)) and 1 <= size <= MAX_SIZE
            and size & (size - 1) == 0):
        raise ParameterError("{size} must be a power of two from 1 to {hi}, got {got}",
                             hi=MAX_SIZE, got=size)
    most = int(math.log2(size)) + 1
    if roughness is not None:
        r = np.asarray(roughness, dtype=np.float64).reshape(-1)
        if r.size < 1 or r.size > most or not np.all((r >= 0) & (r <= 1)):
            raise ParameterError("{roughness} must be 1 to {most} values in [0, 1] (one per "
                                 "level), got {got}", most=most, got=", ".join(f"{v:g}" for v in r))
        return r
    n = most if levels is None else levels
    if not (isinstance(n, (int, np.integer)) and 1 <= n <= most):
        raise ParameterError("{levels} must be from 1 to {most} for size {size_value}, got {got}",
                             most=most, size_value=size, got=levels)
    return default_roughness(int(n))


def _resample(levels: list, dirs: np.ndarray, texel: float, k: int = 2) -> np.ndarray:
    """The map averaged over texels of about ``texel`` rad centred on ``dirs`` (N, 3): k×k
    bilinear lookups spread over the texel, on the mip matching it. (N, 3) float32."""
    from .envmap.load import EnvMap

    img = _pick_level(levels, texel / k)
    grid = EnvMap("latlong", "", image=np.ascontiguousarray(img, dtype=np.float32))
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    t, b = _onb(d)
    offs = ((np.arange(k) + 0.5) / k - 0.5) * texel
    acc = np.zeros((d.shape[0], 3))
    for oa in offs:
        for ob in offs:
            p = d + oa * t + ob * b
            acc += grid.lookup(p / np.linalg.norm(p, axis=1, keepdims=True))
    return (acc / (k * k)).astype(np.float32)


def prefilter_cube(env, size: int = 256, levels: int | None = None, roughness=None,
                   progress=None) -> Prefiltered:
    """Prefilter ``env`` (an :class:`~prt_cli.envmap.EnvMap`) into cube levels: level k has
    face size ``size >> k`` and roughness ``roughness[k]`` (default k/(N−1)).

    size : face size of level 0, a power of two. levels : how many (default down to 1×1).
    progress : called with (levels done, level count).
    """
    r = check_levels(size, levels, roughness)
    pyramid = latlong_pyramid(env)
    out = []
    for k, rough in enumerate(r):
        s = max(1, size >> k)
        dirs = cube_directions(s).reshape(-1, 3)
        texel = 0.5 * math.pi / s
        if rough == 0.0:
            img = _resample(pyramid.levels, dirs, texel)
        else:
            alpha = rough ** 2
            img = prefilter_directions(pyramid, dirs, alpha, height=grid_rows(alpha, texel))
        out.append(PrefilterLevel(float(rough), s, img.reshape(6, s, s, 3)))
        if progress is not None:
            progress(k + 1, len(r))
    return Prefiltered(out, {"layout": "faces", "source_height": pyramid.levels[0].shape[0]})


def prefilter_latlong(env, size: int = 256, levels: int | None = None, roughness=None,
                      progress=None) -> Prefiltered:
    """As :func:`prefilter_cube`, each level a lat-long image of ``size >> k`` rows
    (2:1, conventions §3), computed on its own pixel centres."""
    from .envmap.latlong import latlong_directions

    r = check_levels(size, levels, roughness)
    pyramid = latlong_pyramid(env)
    out = []
    for k, rough in enumerate(r):
        h = max(1, size >> k)
        if rough == 0.0:
            same = [lv for lv in pyramid.levels if lv.shape[0] == h]
            img = (same[0].astype(np.float32) if same else
                   _resample(pyramid.levels, latlong_directions(2 * h, h).reshape(-1, 3),
                             math.pi / h)
                   .reshape(h, 2 * h, 3))
        else:
            img = prefilter_latlong_rows(pyramid, h, rough ** 2).astype(np.float32)
        out.append(PrefilterLevel(float(rough), h, img.reshape(h, 2 * h, 3)))
        if progress is not None:
            progress(k + 1, len(r))
    return Prefiltered(out, {"layout": "latlong", "source_height": pyramid.levels[0].shape[0]})


# --------------------------------------------------------------------------- BRDF table

def smith_schlick_g1(cos_t, alpha: float) -> np.ndarray:
    """Smith–Schlick G1 with k = α/2 (Karis's image-based-lighting choice [1])."""
    k = float(alpha) / 2.0
    c = np.asarray(cos_t, dtype=np.float64)
    return c / (c * (1.0 - k) + k)


def brdf_lut(size: int = LUT_SIZE, samples: int = LUT_SAMPLES) -> np.ndarray:
    """The split-sum environment BRDF [1]: (size, size, 2) float32, entry [j, i] = (A, B) at
    n·v = (i + ½)/size and roughness = (j + ½)/size (row 0 = the smoothest; α = roughness²),
    with ∫ f_GGX (n·l) dl = F0·A + B under Schlick's Fresnel.

    ``samples`` GGX half vectors per entry (the Fibonacci lattice)."""
    nv = ((np.arange(size) + 0.5) / size).astype(np.float32)
    rough = (np.arange(size) + 0.5) / size
    u = fibonacci_lattice(int(samples))
    out = np.zeros((size, size, 2), dtype=np.float64)
    vx = np.sqrt(1.0 - nv * nv)
    for j, r in enumerate(rough):
        alpha = r * r
        h = ggx_half_vectors(u, alpha).astype(np.float32)                 # (M, 3)
        vh = vx[:, None] * h[None, :, 0] + nv[:, None] * h[None, :, 2]   # (size, M)
        nl = 2.0 * vh * h[None, :, 2] - nv[:, None]                       # l = 2(v·h)h − v
        k = np.float32(alpha / 2.0)
        g_v = nv / (nv * (1 - k) + k)
        with np.errstate(divide="ignore", invalid="ignore"):     # nl ≤ 0 is masked below
            g_l = nl / (nl * (1 - k) + k)
        g_vis = np.where(nl > 0, g_l * (g_v[:, None] * vh / (h[None, :, 2] * nv[:, None])), 0)
        fc = (1 - vh) ** 5
        out[j, :, 0] = ((1 - fc) * g_vis).mean(axis=1, dtype=np.float64)
        out[j, :, 1] = (fc * g_vis).mean(axis=1, dtype=np.float64)
    return out.astype(np.float32)


def brdf_reference(n_dot_v: float, roughness: float, f0: float, n_theta: int = 400,
                   n_phi: int = 400) -> float:
    """∫ f_GGX (n·l) dl for Schlick's Fresnel with ``f0`` by plain midpoint quadrature over
    the hemisphere of l (no importance sampling): the independent check of :func:`brdf_lut`."""
    alpha = roughness * roughness
    th = (np.arange(n_theta) + 0.5) * (math.pi / 2.0) / n_theta
    ph = (np.arange(n_phi) + 0.5) * (2.0 * math.pi) / n_phi
    T, P = np.meshgrid(th, ph, indexing="ij")
    l = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
    v = np.array([math.sqrt(1.0 - n_dot_v ** 2), 0.0, n_dot_v])
    h = l + v
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    nl, nh, vh = l[..., 2], h[..., 2], h @ v
    d = ggx_ndf(nh, alpha)
    g = smith_schlick_g1(n_dot_v, alpha) * smith_schlick_g1(nl, alpha)
    f = f0 + (1.0 - f0) * (1.0 - vh) ** 5
    integrand = d * g * f / (4.0 * nl * n_dot_v) * nl
    dw = np.sin(T) * (math.pi / 2.0 / n_theta) * (2.0 * math.pi / n_phi)
    return float(np.sum(integrand * dw))


# --------------------------------------------------------------------------- writing

def level_paths(folder, n_levels: int, layout: str, ext: str) -> list:
    """The files of each level: ``mip{k}/posx{ext}`` … (faces) or ``mip{k}{ext}`` (latlong)."""
    from pathlib import Path

    root = Path(folder)
    if layout == "faces":
        return [[root / f"mip{k}" / f"{name}{ext}" for name in FACE_NAMES]
                for k in range(n_levels)]
    return [[root / f"mip{k}{ext}"] for k in range(n_levels)]


def write_prefiltered(folder, result: Prefiltered, *, ext: str = ".exr", lut: np.ndarray | None,
                      source: str = "") -> list:
    """Write every level (and the BRDF table ``brdf_lut{ext}`` and ``prefilter.json``) into
    ``folder``, all renamed into place together (:class:`~prt_cli.atomic.StagedFiles`).
    Returns the paths written."""
    import json
    from pathlib import Path

    from .atomic import StagedFiles
    from .imageio import write_image

    root = Path(folder)
    layout = result.meta["layout"]
    paths = level_paths(root, len(result.levels), layout, ext)
    written = []
    with StagedFiles() as staged:
        manifest = {"format": "prt-prefiltered", "version": 1, "layout": layout,
                    "source": source, "base": result.meta.get("base"),
                    "samples": result.meta.get("samples"),
                    "distribution": "GGX (Trowbridge-Reitz), alpha = roughness^2, n = v = r "
                                    "(Karis 2013 split sum)",
                    "levels": []}
        for lvl, files in zip(result.levels, paths):
            files[0].parent.mkdir(parents=True, exist_ok=True)
            images = lvl.image if layout == "faces" else [lvl.image]
            for img, p in zip(images, files):
                write_image(staged.temp(p), img)
                written.append(p)
            manifest["levels"].append({"roughness": lvl.roughness, "alpha": lvl.alpha,
                                       "size": lvl.size,
                                       "path": str(files[0].parent.relative_to(root)
                                                   if layout == "faces"
                                                   else files[0].relative_to(root))})
        if lut is not None:
            p = root / f"brdf_lut{ext}"
            rgb = np.concatenate([lut, np.zeros(lut.shape[:2] + (1,), np.float32)], axis=2)
            write_image(staged.temp(p), rgb)
            written.append(p)
            manifest["brdf_lut"] = {"path": p.name, "size": int(lut.shape[0]),
                                    "channels": "R = scale A, G = bias B of F0 (B channel 0)",
                                    "axes": "column i: n.v = (i+0.5)/N; row j (top = 0): "
                                            "roughness = (j+0.5)/N",
                                    "visibility": "Smith-Schlick, k = alpha/2"}
        p = root / "prefilter.json"
        with open(staged.temp(p), "w", encoding="utf-8") as fh:
            fh.write(json.dumps(manifest, indent=1) + "\n")
        written.append(p)
    return written
