"""The split-sum BRDF table (Karis 2013): A(n·v, r) and B(n·v, r) with ∫ f (n·l) dl = F0·A + B
for Schlick's Fresnel, GGX and Smith–Schlick visibility, and its plain-quadrature reference.
"""

from __future__ import annotations

import math

import numpy as np

from ..sampling import fibonacci_lattice
from .ggx import ggx_half_vectors, ggx_ndf


#: Side of the split-sum BRDF table, and its samples per entry (≤ 3e-3 from plain quadrature
#: down to n·v = 0.05, ~1e-4 elsewhere: tests/test_prefilter.py).
LUT_SIZE = 128
LUT_SAMPLES = 4096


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
