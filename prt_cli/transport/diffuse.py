"""Direct diffuse transport: the closed form (unshadowed) and Monte Carlo (shadowed) [1].

Unshadowed (closed form). max(0, n·ω) is zonal about n, so by the Funk–Hecke theorem
∫ Y_lm(ω) max(0, n·ω) dω = Â_l Y_lm(n) with the Ramamoorthi–Hanrahan factors Â_l [2]:
T_lm = (Â_l/π) Y_lm(n) exactly — no rays, no noise.

Shadowed (Monte Carlo). Directions ω_s are drawn with the cosine density p(ω) = cos θ/π, so
V·Y·cos/π divided by p leaves V·Y: T̂_i = (1/S) Σ_s V(ω_s) Y_i(ω_s). prt uses the equivalent
control-variate form T̂_i = T^unshadowed_i − (1/S) Σ_s [1 − V(ω_s)] Y_i(ω_s): the first term is
exact, so unoccluded directions add no error at all (a convex mesh gets the closed form
exactly) and only the blocked part of the hemisphere is estimated. Band 0 stays ≤ its
unshadowed value at every vertex, since Y_00 > 0.

Sampling (see :mod:`prt_cli.sampling` and the README's table): one cosine-weighted Fibonacci
lattice of S points is shared by all vertices, and each vertex turns it about its normal by a
random angle α_v (a Cranley–Patterson shift of the azimuth), which decorrelates the error of
neighbouring vertices. Because every vertex's *local* directions are then the same, the SH
basis is evaluated once for the set, the local projection of a whole chunk is one matrix
product (visibility (V_c, S) × Y (S, n²)), and each vertex's result is rotated to the world by
its frame R_v = Rz(φ_n) Ry(θ_n) Rz(α_v) in SH space: D(R_v) = Dz(φ)·X⁻·Dz(θ)·X⁺·Dz(α), where
Dz is a cos/sin mix of the ±m pairs and X± = D(Rx(±90°)) are fixed block matrices (Ry(θ) =
Rx(−90°) Rz(θ) Rx(90°)). The per-ray work left in Python is one 3×3 rotation per direction.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
[2] R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment
    Maps", SIGGRAPH 2001.
[3] R. Green, "Spherical Harmonic Lighting: The Gritty Details", GDC 2003.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import sampling, sh


# --------------------------------------------------------------------------- closed form

def zonal_cosine(n_bands: int) -> np.ndarray:
    """(n²,) per-coefficient Â_l/π (the clamped-cosine kernel over π)."""
    return sh.per_coeff(sh.clamped_cosine_factors(n_bands)) / math.pi


def bake_unshadowed(mesh, n_bands: int) -> np.ndarray:
    """T_lm(v) = (Â_l/π) Y_lm(n_v), (V, n²) float32 (exact)."""
    nb = sh.check_bands(n_bands)
    return (sh.eval_sh(mesh.normals, nb) * zonal_cosine(nb)).astype(np.float32)


# --------------------------------------------------------------------------- SH rotation

@functools.lru_cache(maxsize=None)
def _rotation_tables(n_bands: int):
    """Index/sign tables for Dz and the fixed X± = D(Rx(±90°)) block matrices (float64)."""
    from ..rotation import rotation_from_axis_angle, sh_rotation_matrix

    m = sh.orders(n_bands)
    l = sh.degrees(n_bands)
    partner = l * (l + 1) - m
    sign = np.where(m > 0, -1.0, np.where(m < 0, 1.0, 0.0))
    xp = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], 90.0), n_bands)
    xm = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], -90.0), n_bands)
    return np.abs(m).astype(np.float64), partner, sign, xp, xm


def _rotate_z(c: np.ndarray, angle: np.ndarray, absm, partner, sign) -> np.ndarray:
    """Dz(β) c for coefficient rows c (N, n²): Y(Rz(β)ω) = Dz(β) Y(ω).

    Rz(β) turns the azimuth φ to φ + β, so cos mφ → cos m(φ+β), sin mφ → sin m(φ+β):
    c'_m = cos(mβ) c_m − sin(mβ) c_−m and c'_−m = cos(mβ) c_−m + sin(mβ) c_m (m > 0).
    """
    a = angle[:, None] * absm[None, :]
    return c * np.cos(a) + c[:, partner] * (sign * np.sin(a))


def rotate_to_world(c_local: np.ndarray, theta, phi, alpha) -> np.ndarray:
    """Apply D(R_v), R_v = Rz(φ) Ry(θ) Rz(α), to each row of c_local (N, n²) → (N, n²) float64."""
    nb = sh.bands_from_coeffs(c_local.shape[1])
    absm, partner, sign, xp, xm = _rotation_tables(nb)
    c = np.asarray(c_local, dtype=np.float64)
    c = _rotate_z(c, alpha, absm, partner, sign)
    c = c @ xp.T
    c = _rotate_z(c, theta, absm, partner, sign)
    c = c @ xm.T
    return _rotate_z(c, phi, absm, partner, sign)


def _local_directions(sampler, base, shifts, s, seed, start):
    """Per-vertex local directions (V_c, S, 3) and estimator weights f/p ÷ (V·Y) (V_c, S)."""
    n_c = shifts.shape[0]
    if sampler in ("lattice-cp", "sobol-cp"):
        u = sampling.cranley_patterson(base[None, :, :], shifts[:, None, :])
    else:
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, start)))
        if sampler == "jittered":
            u = sampling.jittered_point_sets(n_c, s, rng)
        else:
            u = rng.random((n_c, s, 2))
    if sampler == "uniform":
        w = sampling.sample_uniform_hemisphere(u)
        # f/p = V Y cos/π ÷ (1/2π) = 2 cos · V Y
        return w, 2.0 * w[..., 2]
    return sampling.sample_cosine_hemisphere(u), np.ones(u.shape[:2])
