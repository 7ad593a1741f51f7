"""Real spherical harmonics: evaluation, index helpers, zonal convolution and windows.

Conventions (docs/conventions.md §2):

- real, orthonormal over the sphere: ∫ Y_i Y_j dω = δ_ij;
- evaluated on the world direction ω = (x, y, z), polar axis +z, φ = atan2(y, x);
- **with** the Condon–Shortley phase (Sloan's "Stupid SH Tricks", D3DX, google/spherical-harmonics);
- flat index ``i = l(l+1) + m`` for ``l = 0 … n−1``, ``m = −l … l``; "n bands" = n²
  coefficients, up to :data:`~prt_cli.conventions.MAX_BANDS` = 32.

For m > 0, Y_lm = √2 K_l^m P_l^m(z) cos(mφ), Y_l−m = √2 K_l^m P_l^m(z) sin(mφ), Y_l0 = K_l^0 P_l(z),
where P_l^m carries the (−1)^m phase. Evaluation uses the Cartesian form
sin^m θ · (cos mφ, sin mφ) = (Re, Im)(x + iy)^m and a three-term recurrence on the normalised
polynomial part, so there are no factorials to overflow at high bands.

References
[1] P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008.
[2] R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
    SIGGRAPH 2001.
[3] P.-P. Sloan, "Deringing Spherical Harmonics", SIGGRAPH Asia 2017 technical brief.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .conventions import MAX_BANDS  # re-exported: the largest band count prt accepts
from .errors import ParameterError

WINDOWS = ("none", "hann", "lanczos", "sinc")


def sh_index(l: int, m: int) -> int:
    """Flat index of (l, m): ``l(l+1) + m``."""
    return l * (l + 1) + m


def bands_from_coeffs(n: int) -> int:
    """Band count of a vector of ``n`` coefficients; raises if n is not a perfect square."""
    b = math.isqrt(int(n))
    if b * b != n or b < 1:
        raise ValueError(f"{n} coefficients is not a whole number of bands")
    return b


def degrees(n_bands: int) -> np.ndarray:
    """l of every flat index, ``(n²,) int``."""
    return np.repeat(np.arange(n_bands), 2 * np.arange(n_bands) + 1)


def orders(n_bands: int) -> np.ndarray:
    """m of every flat index, ``(n²,) int``."""
    return np.concatenate([np.arange(-l, l + 1) for l in range(n_bands)]).astype(int)


def check_bands(n_bands: int, max_bands: int = MAX_BANDS, what: str = "n_bands") -> int:
    """Validate a user-supplied band count (1 … max_bands) and return it as int.

    ``what`` is the name of the caller's parameter, which the ParameterError names."""
    try:
        nb = int(n_bands)
    except (TypeError, ValueError):
        raise ParameterError("{%s} must be a whole number, got {got!r}" % what,
                             got=n_bands) from None
    if nb != n_bands or nb < 1 or nb > max_bands:
        raise ParameterError("{%s} must be between 1 and {hi}, got {got}" % what,
                             hi=max_bands, got=n_bands)
    return nb


def _normalised_legendre(z: np.ndarray, n_bands: int):
    """The one Legendre recurrence of prt: yields (l, m, Q_lm) for m = 0 … n−1, l = m … n−1,
    where Q_lm(z) = K_l^m P_l^m(z) / sin^m θ (normalised, Condon–Shortley phase, without the
    sin^m θ that the azimuthal part supplies).

    ``z`` : float64 array of any shape. Q_mm is the constant K_m^m·(−1)^m (2m−1)!!, Q_{m+1,m} =
    √(2m+3) z Q_mm, and Q_lm = a (z Q_{l−1,m} − b Q_{l−2,m}) on the normalised functions, so
    no factorial appears and nothing overflows at high bands. The yielded array is a buffer the
    next step overwrites: use it (or copy it) before advancing.
    """
    z = np.asarray(z, dtype=np.float64)
    q0 = np.empty(z.shape)
    q1 = np.empty(z.shape)
    q2 = np.empty(z.shape)
    t = np.empty(z.shape)
    diag = 1.0 / math.sqrt(4.0 * math.pi)  # K_0^0
    for m in range(n_bands):
        if m > 0:
            diag *= -math.sqrt((2.0 * m + 1.0) / (2.0 * m))
        q1.fill(diag)
        yield m, m, q1
        if m + 1 >= n_bands:
            continue
        np.multiply(z, math.sqrt(2.0 * m + 3.0) * diag, out=q0)
        l = m + 1
        while True:
            yield l, m, q0
            l += 1
            if l >= n_bands:
                break
            a = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
            b = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
            np.multiply(q1, -a * b, out=q2)
            np.multiply(z, q0, out=t)
            t *= a
            q2 += t
            q1, q0, q2 = q0, q2, q1


@functools.lru_cache(maxsize=32)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.cos(np.pi * (np.arange(1, n + 1) - 0.25) / (n + 0.5))   # Tricomi's first guess
    for _ in range(100):
        p0, p1 = np.ones_like(x), x.copy()
        for k in range(2, n + 1):                                  # Bonnet: P_k(x)
            p0, p1 = p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k
        dp = n * (x * p1 - p0) / (x * x - 1.0)                     # P_n'(x)
        step = p1 / dp
        x = x - step
        if np.max(np.abs(step)) <= 1e-16:
            break
    p0, p1 = np.ones_like(x), x.copy()
    for k in range(2, n + 1):
        p0, p1 = p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k
    dp = n * (x * p1 - p0) / (x * x - 1.0)
    w = 2.0 / ((1.0 - x * x) * dp * dp)
    x, w = x[::-1].copy(), w[::-1].copy()
    x.flags.writeable = w.flags.writeable = False
    return x, w


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes and weights on [−1, 1], ascending: (x (n,), w (n,)) float64,
    read-only; exact for polynomials of degree ≤ 2n − 1.

    Newton's iteration on P_n from Tricomi's guesses, as numpy's ``leggauss`` refines its
    eigenvalues (they agree to ~1e-16), without importing ``numpy.polynomial`` — 12 ms of a
    ~0.3 s ``prt project`` process.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"Gauss–Legendre needs n >= 1 nodes, got {n!r}")
    return _gauss_legendre(int(n))


def legendre_table(cos_theta: np.ndarray, sin_theta: np.ndarray, n_bands: int) -> np.ndarray:
    """Normalised associated Legendre functions Λ[l, m] = K_l^m P_l^m(cos θ), 0 ≤ m ≤ l.

    Includes the Condon–Shortley phase and the sin^m θ factor, excludes √2 and the azimuthal
    part, so that Y_lm = √2 Λ[l, |m|] (cos mφ | sin |m|φ) for m ≠ 0 and Y_l0 = Λ[l, 0].

    ``cos_theta``, ``sin_theta`` : (N,) float64. Returns (n_bands, n_bands, N) float64
    (entries with m > l are 0).
    """
    z = np.asarray(cos_theta, dtype=np.float64)
    s = np.asarray(sin_theta, dtype=np.float64)
    out = np.zeros((n_bands, n_bands) + z.shape)
    s_pow = np.ones_like(s)
    current = 0
    for l, m, q in _normalised_legendre(z, n_bands):
        if m != current:
            s_pow = s_pow * s
            current = m
        np.multiply(q, s_pow, out=out[l, m])
    return out


def sh_rows(x: np.ndarray, y: np.ndarray, z: np.ndarray, n_bands: int) -> np.ndarray:
    """All real SH of ``n_bands`` bands at unit directions (x, y, z) (arrays of any shape S),
    one basis function per contiguous row: (n², *S) float64, row ``l(l+1)+m`` holds Y_lm.

    The row layout is what products with many samples want (``basis @ pixels`` in the
    projection): each row is written once, contiguously. The azimuthal part is
    √2 (Re, Im)(x + iy)^m = √2 sin^m θ (cos mφ, sin mφ), advanced by one complex product per m.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    out = np.empty((n_bands * n_bands,) + x.shape)
    c = np.full(x.shape, math.sqrt(2.0))  # √2 Re (x+iy)^m
    s = np.zeros(x.shape)                 # √2 Im (x+iy)^m
    current = 0
    for l, m, q in _normalised_legendre(z, n_bands):
        i = l * (l + 1)
        if m == 0:
            out[i] = q
            continue
        if m != current:
            c, s = c * x - s * y, c * y + s * x
            current = m
        np.multiply(q, c, out=out[i + m])
        np.multiply(q, s, out=out[i - m])
    return out


def eval_sh(dirs: np.ndarray, n_bands: int) -> np.ndarray:
    """Evaluate all real SH basis functions of ``n_bands`` bands.

    ``dirs`` : (..., 3) float, unit world directions (not re-normalised).
    Returns (..., n²) float64 (C-contiguous), column ``l(l+1)+m`` holds Y_lm: the transpose of
    :func:`sh_rows`, the same numbers.
    """
    d = np.asarray(dirs, dtype=np.float64)
    shape = d.shape[:-1]
    d = d.reshape(-1, 3)
    rows = sh_rows(d[:, 0], d[:, 1], d[:, 2], n_bands)
    return np.ascontiguousarray(rows.T).reshape(shape + (n_bands * n_bands,))


def eval_sh_slow(dirs: np.ndarray, n_bands: int) -> np.ndarray:
    """Reference evaluation from the textbook formula (spherical angles, factorials).

    Exposed for testing the fast path only: slow, and accurate to ~1e-11 up to 16 bands
    only — the explicit sum's alternating terms cancel, so it loses digits beyond (2e-10 at
    20 bands, 4e-8 at 26, 4e-6 at 32); the tests check the band limit against scipy's own
    recurrence instead.
    ``dirs`` : (N, 3) unit. Returns (N, n²) float64.
    """
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    theta = np.arccos(np.clip(d[:, 2], -1.0, 1.0))
    phi = np.arctan2(d[:, 1], d[:, 0])
    x = np.cos(theta)
    out = np.empty((d.shape[0], n_bands * n_bands))
    for l in range(n_bands):
        for m in range(-l, l + 1):
            am = abs(m)
            k = math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - am) / math.factorial(l + am))
            p = _assoc_legendre_explicit(l, am, x)
            if m == 0:
                val = k * p
            elif m > 0:
                val = math.sqrt(2.0) * k * np.cos(m * phi) * p
            else:
                val = math.sqrt(2.0) * k * np.sin(am * phi) * p
            out[:, l * (l + 1) + m] = val
    return out


def _assoc_legendre_explicit(l: int, m: int, x: np.ndarray) -> np.ndarray:
    """P_l^m(x) with Condon–Shortley phase from the explicit sum (Rodrigues' formula)."""
    # P_l^m(x) = (-1)^m (1-x²)^{m/2} d^m/dx^m P_l(x),
    # P_l(x) = 2^-l Σ_k (-1)^k C(l,k) C(2l-2k, l) x^{l-2k}
    total = np.zeros_like(x)
    for k in range(0, (l - m) // 2 + 1):
        power = l - 2 * k - m
        coef = (
            (-1) ** k * math.comb(l, k) * math.comb(2 * l - 2 * k, l)
            * math.factorial(l - 2 * k) / math.factorial(power)
        )
        total = total + coef * x**power
    return (-1) ** m * (1 - x * x) ** (m / 2.0) * total / 2.0**l


def clamped_cosine_factors(n_bands: int) -> np.ndarray:
    """Â_l of Ramamoorthi–Hanrahan [2]: SH of max(0, cos θ) convolution, per band.

    ∫ max(0, n·ω) Y_lm(ω) dω = Â_l Y_lm(n). Â_0 = π, Â_1 = 2π/3, Â_2 = π/4, odd l > 1: 0.
    Returns (n_bands,) float64.
    """
    out = np.zeros(n_bands)
    for l in range(n_bands):
        if l == 0:
            out[l] = math.pi
        elif l == 1:
            out[l] = 2.0 * math.pi / 3.0
        elif l % 2 == 0:
            h = l // 2
            out[l] = (
                2.0 * math.pi * (-1) ** (h - 1) / ((l + 2) * (l - 1))
                * math.factorial(l) / (2.0**l * math.factorial(h) ** 2)
            )
    return out


def per_coeff(band_values: np.ndarray) -> np.ndarray:
    """Expand a per-band vector (n_bands,) to per-coefficient (n²,) (zonal convolution)."""
    band_values = np.asarray(band_values)
    return band_values[degrees(band_values.shape[0])]


def irradiance_coeffs(coeffs: np.ndarray) -> np.ndarray:
    """Irradiance E(n) = ∫ L(ω) max(0, n·ω) dω as SH: Â_l · l_lm. ``coeffs`` (n², ...)."""
    c = np.asarray(coeffs, dtype=np.float64)
    nb = bands_from_coeffs(c.shape[0])
    f = per_coeff(clamped_cosine_factors(nb))
    return c * f.reshape((-1,) + (1,) * (c.ndim - 1))


def window_factors(n_bands: int, kind: str = "none", strength: float = 1.0) -> np.ndarray:
    """Per-band deringing window w_l (n_bands,) float64, w_0 = 1.

    The window width is ``w = n_bands / strength`` (bands at l ≥ w are removed):

    - ``hann``:    w_l = (1 + cos(π l / w)) / 2          (Sloan [3])
    - ``lanczos``: w_l = sinc(l / w)                      (Lanczos σ factors)
    - ``sinc``:    w_l = sinc(l / w)²                     (stronger; Fejér-like)

    where sinc(x) = sin(πx)/(πx). ``none`` returns ones. ``strength`` must be > 0.
    """
    if kind not in WINDOWS:
        raise ParameterError("{window} must be one of {names}, got {got!r}",
                             names=", ".join(WINDOWS), got=kind)
    if kind == "none":
        return np.ones(n_bands)
    if not (strength > 0 and math.isfinite(strength)):
        raise ParameterError("{window_strength} must be > 0, got {got}", got=strength)
    width = n_bands / strength
    x = np.arange(n_bands) / width
    if kind == "hann":
        w = 0.5 * (1.0 + np.cos(np.pi * x))
    elif kind == "lanczos":
        w = np.sinc(x)
    else:
        w = np.sinc(x) ** 2
    w[x >= 1.0] = 0.0
    return w


def apply_window(coeffs: np.ndarray, kind: str = "none", strength: float = 1.0) -> np.ndarray:
    """Multiply coefficients (n², ...) by the per-band window; returns a new array."""
    c = np.asarray(coeffs, dtype=np.float64)
    nb = bands_from_coeffs(c.shape[0])
    w = per_coeff(window_factors(nb, kind, strength))
    return c * w.reshape((-1,) + (1,) * (c.ndim - 1))


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit directions (spherical Fibonacci lattice), (n, 3) float64."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - math.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


#: :func:`reconstruct` evaluates the basis for at most this many (direction, coefficient)
#: pairs at once: 32 MB of float64 whatever the band count (1,024 coefficients at 32 bands).
RECONSTRUCT_BLOCK_VALUES = 1 << 22


def reconstruct(coeffs: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Evaluate the SH expansion Σ_i c_i Y_i(ω) at unit directions (N, 3) → (N, k) float64
    (``coeffs`` (n², ...) flattened to (n², k)), in blocks of directions so that the basis
    never takes more than :data:`RECONSTRUCT_BLOCK_VALUES` values."""
    c = np.asarray(coeffs, dtype=np.float64)
    nb = bands_from_coeffs(c.shape[0])
    flat = c.reshape(c.shape[0], -1)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    step = max(1, RECONSTRUCT_BLOCK_VALUES // (nb * nb))
    if d.shape[0] <= step:
        return eval_sh(d, nb) @ flat
    out = np.empty((d.shape[0], flat.shape[1]))
    for a in range(0, d.shape[0], step):
        out[a:a + step] = eval_sh(d[a:a + step], nb) @ flat
    return out


def sphere_minimum(coeffs: np.ndarray, n_dirs: int = 20000) -> np.ndarray:
    """Minimum over the sphere of the reconstruction, per channel (a dense Fibonacci search).

    ``coeffs`` : (n², C). Returns (C,) float64.
    """
    vals = reconstruct(coeffs, fibonacci_sphere(n_dirs))
    return vals.min(axis=0)
