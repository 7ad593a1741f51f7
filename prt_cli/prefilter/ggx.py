"""The GGX (Trowbridge–Reitz) lobe as the prefilter uses it: the normal distribution, its
half-vector samples, the lobe weight K_α(r·l) of a direction about the mirror direction, and the
roughness of each mip level (see the package docstring).
"""

from __future__ import annotations

import math

import numpy as np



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
