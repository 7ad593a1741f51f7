"""Hemisphere sampling for the bake: warps, their pdfs and inverses, point sets, frames.

Every warp is a naming triple in the style of pbrt [1]: ``sample_X(u)`` maps points of the unit
square to directions in the local frame (+z = surface normal), ``X_pdf(w)`` is its density
with respect to solid angle and ``invert_X(w)`` maps directions back to the square. Tests check
the round trip and that each pdf integrates to 1.

Point sets on [0, 1)² (``n`` points):

- :func:`fibonacci_lattice` — the rank-1 Fibonacci lattice (i + ½)/n, frac(i/φ) [2]: the
  default. Mapped through Malley's method it is the cosine-weighted spherical Fibonacci set;
  with a random rotation per vertex it is a randomised lattice rule.
- :func:`sobol_points` — the first n points of the 2-D Sobol' sequence (unscrambled).
- :func:`jittered_points` — one uniform point in each cell of a ⌈√n⌉² grid (first n cells in
  a random permutation when n is not a square).
- :func:`random_points` — i.i.d. uniform (the plain Monte Carlo baseline).

Randomisation across vertices: :func:`cranley_patterson` (a toroidal shift [3]) and
:func:`tangent_frames` with a random azimuth, which rotates the whole set about the normal —
the Cranley–Patterson shift of the azimuthal coordinate of Malley's method, and the only one
that keeps every vertex's *local* directions equal, so the SH basis is evaluated once for the
set and each vertex's result is rotated in SH space (see :mod:`prt_cli.transport.diffuse`).
The random numbers of each vertex (its azimuth, its shift, its jittered or i.i.d. points) are
:func:`vertex_uniforms` of that vertex's index: the same whichever range of vertices is drawn.

Why the lattice (measured by bench/bench_bake.py on the Stanford bunny, RMSE of 256-sample
shadowed transport against a 16,384-sample reference, 16 coefficients): the rotated Fibonacci
lattice gives 1.3e-3, Cranley–Patterson-shifted lattice 1.4e-3, shifted Sobol' 1.9e-3,
jittered 2.2e-3, i.i.d. cosine-weighted 5.5e-3 and i.i.d. uniform hemisphere 5.7e-3 (with the
control variate of :mod:`prt_cli.transport.diffuse`; without it the two i.i.d. samplers give
1.5e-2 and 1.8e-2). The lattice has the most even spacing in both coordinates for any n (no
power-of-two requirement), and rotating it only in azimuth keeps the shared-basis fast path
that makes the bake Embree-bound.

References
[1] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., §A.5 (2023).
[2] B. Keinert, M. Innmann, M. Sänger, M. Stamminger, "Spherical Fibonacci Mapping",
    ACM TOG 34(6), 2015.
[3] R. Cranley, T. N. L. Patterson, "Randomization of Number Theoretic Methods for Multiple
    Integration", SIAM J. Numer. Anal. 13(6), 1976.
[4] T. Malley, "A Shading Method for Computer Generated Images", MSc thesis, Univ. of Utah, 1988.
"""

from __future__ import annotations

import math

import numpy as np

GOLDEN = (1.0 + math.sqrt(5.0)) / 2.0

POINT_SETS = ("lattice", "sobol", "jittered", "random")


# --------------------------------------------------------------------------- warps

def sample_cosine_hemisphere(u: np.ndarray) -> np.ndarray:
    """Malley's method [4]: uniform disk (polar map) lifted to the hemisphere.

    u : (N, 2) in [0, 1). Returns (N, 3) unit directions with z ≥ 0, density cos θ / π.
    r = √u₀, φ = 2π u₁, ω = (r cos φ, r sin φ, √(1 − u₀)).
    """
    u = np.asarray(u, dtype=np.float64)
    r = np.sqrt(u[..., 0])
    phi = 2.0 * math.pi * u[..., 1]
    z = np.sqrt(np.maximum(0.0, 1.0 - u[..., 0]))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def cosine_hemisphere_pdf(w: np.ndarray) -> np.ndarray:
    """Density of :func:`sample_cosine_hemisphere` per steradian: max(0, cos θ)/π, (N,)."""
    return np.maximum(0.0, np.asarray(w)[..., 2]) / math.pi


def invert_cosine_hemisphere(w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`sample_cosine_hemisphere`: (N, 3) unit, z ≥ 0 → (N, 2) in [0, 1)."""
    w = np.asarray(w, dtype=np.float64)
    u0 = w[..., 0] ** 2 + w[..., 1] ** 2
    u1 = np.mod(np.arctan2(w[..., 1], w[..., 0]) / (2.0 * math.pi), 1.0)
    return np.stack([u0, u1], axis=-1)


def sample_uniform_hemisphere(u: np.ndarray) -> np.ndarray:
    """Uniform directions on the z ≥ 0 hemisphere: z = u₀, φ = 2π u₁. (N, 2) → (N, 3)."""
    u = np.asarray(u, dtype=np.float64)
    z = u[..., 0]
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * math.pi * u[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def uniform_hemisphere_pdf(w: np.ndarray) -> np.ndarray:
    """Density of :func:`sample_uniform_hemisphere`: 1/(2π) for z ≥ 0, else 0, (N,)."""
    return np.where(np.asarray(w)[..., 2] >= 0.0, 1.0 / (2.0 * math.pi), 0.0)


def invert_uniform_hemisphere(w: np.ndarray) -> np.ndarray:
    """Inverse of :func:`sample_uniform_hemisphere`: (N, 3) → (N, 2)."""
    w = np.asarray(w, dtype=np.float64)
    u1 = np.mod(np.arctan2(w[..., 1], w[..., 0]) / (2.0 * math.pi), 1.0)
    return np.stack([w[..., 2], u1], axis=-1)


# --------------------------------------------------------------------------- point sets

def fibonacci_lattice(n: int) -> np.ndarray:
    """Rank-1 Fibonacci lattice [2]: ((i + ½)/n, frac(i/φ)), i = 0 … n−1. Returns (n, 2)."""
    i = np.arange(n, dtype=np.float64)
    return np.stack([(i + 0.5) / n, np.mod(i / GOLDEN, 1.0)], axis=1)


def sobol_points(n: int) -> np.ndarray:
    """The first n points of the unscrambled 2-D Sobol' sequence, (n, 2) in [0, 1).

    Balanced (a (0, m, 2)-net) when n is a power of two; any n is accepted.
    """
    from scipy.stats import qmc

    m = max(0, math.ceil(math.log2(max(n, 1))))
    pts = qmc.Sobol(d=2, scramble=False).random_base2(m)
    # Sobol' point 0 is (0, 0): shift every point to the centre of its finest cell so no
    # direction lies exactly on the pole or the seam (the shift is below the net's resolution).
    return pts[:n] + 0.5 / (1 << m)


def jittered_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """Stratified (jittered) points: one uniform point per cell of a k×k grid, k = ⌈√n⌉.

    When n < k² a random subset of n cells is used. Returns (n, 2).
    """
    k = math.ceil(math.sqrt(n))
    cells = np.arange(k * k)
    if n < k * k:
        cells = rng.permutation(cells)[:n]
        cells.sort()
    cx, cy = cells % k, cells // k
    j = rng.random((n, 2))
    return np.stack([(cx + j[:, 0]) / k, (cy + j[:, 1]) / k], axis=1)


def jittered_point_sets(count: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` independent jittered sets of n points at once (one per vertex), (count, n, 2).

    Each set is :func:`jittered_points`' construction with its own random cells and jitter;
    :func:`jittered_from_uniforms` of ``count`` rows of :func:`jittered_uniform_count` draws.
    """
    return jittered_from_uniforms(rng.random((count, jittered_uniform_count(n))), n)


def jittered_uniform_count(n: int) -> int:
    """Uniforms one jittered set of n points consumes: k² cell keys (only when n < k²,
    k = ⌈√n⌉) and 2n for the jitter."""
    k = math.ceil(math.sqrt(n))
    return (k * k if n < k * k else 0) + 2 * n


def jittered_from_uniforms(u: np.ndarray, n: int) -> np.ndarray:
    """Jittered sets of n points from uniforms: u (count, :func:`jittered_uniform_count`) in
    [0, 1) → (count, n, 2). Row r of the result depends on row r of ``u`` only, so each
    vertex's set can be made from that vertex's own draws (see :func:`vertex_uniforms`)."""
    count = u.shape[0]
    k = math.ceil(math.sqrt(n))
    keys = k * k if n < k * k else 0
    if keys:
        # A random subset of n cells per set: the n smallest of k² uniform keys, in cell order.
        cells = np.sort(np.argsort(u[:, :keys], axis=1)[:, :n], axis=1)
    else:
        cells = np.broadcast_to(np.arange(k * k), (count, n))
    j = u[:, keys:keys + 2 * n].reshape(count, n, 2)
    return np.stack([(cells % k + j[..., 0]) / k, (cells // k + j[..., 1]) / k], axis=-1)


def random_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """i.i.d. uniform points on the unit square, (n, 2)."""
    return rng.random((n, 2))


def point_set(kind: str, n: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """Dispatch by name (:data:`POINT_SETS`); deterministic sets ignore ``rng``."""
    if kind == "lattice":
        return fibonacci_lattice(n)
    if kind == "sobol":
        return sobol_points(n)
    rng = rng if rng is not None else np.random.default_rng(0)
    if kind == "jittered":
        return jittered_points(n, rng)
    if kind == "random":
        return random_points(n, rng)
    raise ValueError(f"unknown point set {kind!r}; expected one of {POINT_SETS}")


def cranley_patterson(points: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Toroidal shift [3]: (points + shift) mod 1. points (..., 2), shift broadcastable."""
    return np.mod(np.asarray(points) + np.asarray(shift), 1.0)


# --------------------------------------------------------------------------- frames

def tangent_frames(normals: np.ndarray, azimuth: np.ndarray | None = None) -> np.ndarray:
    """Rotations R_v = Rz(φ) · Ry(θ) · Rz(α) taking the local frame to the world, (V, 3, 3).

    ``normals`` (V, 3) unit with polar angles θ (from +z) and azimuth φ = atan2(y, x);
    ``azimuth`` (V,) radians, α (default 0). R_v e_z = n_v, so a local direction ω maps to the
    world direction R_v ω; the columns are (tangent, bitangent, normal). The ZYZ form is what
    lets :mod:`prt_cli.transport.diffuse` rotate SH coefficients by the same R_v cheaply.
    """
    n = np.asarray(normals, dtype=np.float64)
    theta, phi = normal_angles(n)
    alpha = np.zeros(n.shape[0]) if azimuth is None else np.asarray(azimuth, dtype=np.float64)
    return zyz_frames(phi, theta, alpha)


def normal_angles(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(θ, φ) of unit vectors (V, 3): θ = arccos z ∈ [0, π], φ = atan2(y, x)."""
    n = np.asarray(normals, dtype=np.float64)
    theta = np.arccos(np.clip(n[:, 2], -1.0, 1.0))
    phi = np.arctan2(n[:, 1], n[:, 0])
    return theta, phi


def zyz_frames(phi, theta, alpha) -> np.ndarray:
    """R = Rz(φ) · Ry(θ) · Rz(α) for arrays of angles (radians, one shape): (..., 3, 3) float64."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(phi), np.sin(phi)
    r = np.empty(np.shape(phi) + (3, 3))
    # Rz(φ) Ry(θ) Rz(α), multiplied out.
    r[..., 0, 0] = cp * ct * ca - sp * sa
    r[..., 0, 1] = -cp * ct * sa - sp * ca
    r[..., 0, 2] = cp * st
    r[..., 1, 0] = sp * ct * ca + cp * sa
    r[..., 1, 1] = -sp * ct * sa + cp * ca
    r[..., 1, 2] = sp * st
    r[..., 2, 0] = -st * ca
    r[..., 2, 1] = st * sa
    r[..., 2, 2] = ct
    return r


def vertex_uniforms(seed: int, n_vertices: int, k: int = 1, stream: int = 0, *,
                    start: int = 0) -> np.ndarray:
    """k uniforms in [0, 1) for each vertex start … start + n_vertices − 1: (n_vertices, k).

    Vertex v's values are draws v·k … v·k + k − 1 of one PCG64 stream keyed by (seed,
    stream) (a SeedSequence spawn key). The stream is entered at draw start·k by PCG64's
    jump-ahead (``advance``, O(log n) steps), so any range of vertices is computed on its own
    and equals the same rows of a draw for all vertices: the values depend on the seed and the
    vertex index only, never on how the vertices are chunked or on the thread count.
    """
    bits = np.random.PCG64(np.random.SeedSequence(int(seed), spawn_key=(int(stream),)))
    # One 64-bit output per double (numpy's random() takes the top 53 bits), so draw i of the
    # stream is output i of the generator.
    bits.advance(int(start) * int(k))
    return np.random.Generator(bits).random((int(n_vertices), int(k)))
