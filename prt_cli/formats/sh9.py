"""The nine-coefficient (3-band) tables that the engine formats are written in terms of.

Every engine target (three.js, Filament, Unity, Babylon, glTF ``EXT_lights_image_based``)
stores 3 bands. Written out with the symbols of ``docs/interop.md``, per coefficient
i = 0 … 8 (L00, L1−1, L10, L11, L2−2, L2−1, L20, L21, L22):

- :data:`POLYNOMIALS` (1, y, z, x, xy, yz, 3z²−1, xz, x²−y²) and :data:`BASIS_CONSTANTS` K with
  prt's basis Y_i = K_i · p_i (conventions §2, **with** the Condon–Shortley phase, so K_1, K_3,
  K_5, K_7 are negative);
- Â (π, 2π/3, π/4 per band): E = Σ Â_l c_i Y_i, the irradiance of the lighting c
  (:func:`prt_cli.sh.clamped_cosine_factors`);
- :func:`condon_shortley_signs` s = (−1)^m: the basis without the phase is s_i Y_i;
- :func:`prescaled_irradiance`: P_i = Â_l K_i c_i / π, the coefficients of E/π on the
  sign-free polynomials, E(n)/π = Σ P_i p_i(n) (Filament's and Unity's storage);
- :func:`mirror_x`: the same lighting seen in a frame with x negated (an OpenGL cube map's
  frame, Unity's and Babylon's left-handed frames; :func:`~.games202.mirror_x_signs`).

These are the building blocks; each target's conversion is one function in its own module
(conventions §2: other tools' conventions are converted on export only).
"""

from __future__ import annotations

import math

import numpy as np

from .. import sh
from .games202 import mirror_x_signs

#: Coefficients the engine formats store (3 bands).
N_COEFFS = 9
#: The polynomial of each of the nine basis functions, as the formats' shaders write them.
POLYNOMIALS = ("1", "y", "z", "x", "xy", "yz", "3z²-1", "xz", "x²-y²")
_R = 1.0 / math.sqrt(math.pi)
#: prt's basis constants: Y_i(n) = BASIS_CONSTANTS[i] · p_i(n) (conventions §2).
BASIS_CONSTANTS = np.array([
    0.5 * _R,
    -0.5 * math.sqrt(3.0) * _R, 0.5 * math.sqrt(3.0) * _R, -0.5 * math.sqrt(3.0) * _R,
    0.5 * math.sqrt(15.0) * _R, -0.5 * math.sqrt(15.0) * _R, 0.25 * math.sqrt(5.0) * _R,
    -0.5 * math.sqrt(15.0) * _R, 0.25 * math.sqrt(15.0) * _R,
])


def polynomials(normals) -> np.ndarray:
    """The nine polynomials p_i at unit ``normals`` (N, 3): (N, 9) float64."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    return np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z,
                     x * x - y * y], axis=1)


def condon_shortley_signs(n_bands: int = 3) -> np.ndarray:
    """(−1)^m per coefficient, (n²,) float64: prt's Y_i times this is the basis without the
    Condon–Shortley phase (three.js's)."""
    return (-1.0) ** np.abs(sh.orders(n_bands))


def three_bands(coeffs) -> np.ndarray:
    """``coeffs`` as (9, …) float64: a lighting of 1 or 2 bands is padded with zeros (exact:
    its higher bands are zero); more than 3 bands is a ValueError (the exporters truncate
    explicitly, with a note, before they convert)."""
    c = np.asarray(coeffs, dtype=np.float64)
    if c.shape[0] > N_COEFFS or c.shape[0] not in (1, 4, 9):
        raise ValueError(f"expected at most 9 coefficients (3 bands), got {c.shape[0]}")
    if c.shape[0] < N_COEFFS:
        c = np.concatenate([c, np.zeros((N_COEFFS - c.shape[0],) + c.shape[1:])])
    return c


def _per_coeff(values: np.ndarray, c: np.ndarray) -> np.ndarray:
    return c * values.reshape((-1,) + (1,) * (c.ndim - 1))


def irradiance(coeffs) -> np.ndarray:
    """Â_l · c_i: the SH of the irradiance E (prt's basis), (9, …) float64."""
    return sh.irradiance_coeffs(three_bands(coeffs))


def prescaled_irradiance(coeffs) -> np.ndarray:
    """P_i = Â_l K_i c_i / π, (9, …) float64: E(n)/π = Σ_i P_i p_i(n) on the sign-free
    polynomials (:func:`polynomials`)."""
    return _per_coeff(BASIS_CONSTANTS / math.pi, irradiance(coeffs))


def mirror_x(coeffs) -> np.ndarray:
    """The lighting in a frame whose x axis is negated, (n², …) float64: if L'(x, y, z) =
    L(−x, y, z) then c' = mirror_x(c) (an involution)."""
    c = np.asarray(coeffs, dtype=np.float64)
    return _per_coeff(mirror_x_signs(sh.bands_from_coeffs(c.shape[0])), c)


def truncate(coeffs, n_bands: int) -> np.ndarray:
    """The first ``n_bands``² coefficients (the SH basis is orthonormal: the dropped terms
    are simply absent)."""
    return np.asarray(coeffs, dtype=np.float64)[: n_bands * n_bands]


def dropped_irradiance(coeffs, n_bands: int, n_dirs: int = 4000) -> float:
    """How much keeping the first ``n_bands`` bands changes the irradiance: max over the
    sphere (and the channels) of |E − E_kept|, as a fraction of max E. 0 when nothing is
    dropped."""
    c = np.asarray(coeffs, dtype=np.float64)
    nb = sh.bands_from_coeffs(c.shape[0])
    if nb <= n_bands:
        return 0.0
    e = sh.irradiance_coeffs(c)
    dirs = sh.fibonacci_sphere(n_dirs)
    full = sh.reconstruct(e, dirs)
    cut = e.copy()
    cut[n_bands * n_bands:] = 0.0
    kept = sh.reconstruct(cut, dirs)
    peak = float(np.max(np.abs(full)))
    return float(np.max(np.abs(full - kept))) / peak if peak > 0 else 0.0
