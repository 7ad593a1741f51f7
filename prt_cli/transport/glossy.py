"""Glossy transfer: M_p = ∫ Y_i V_p H_p Y_j dω per vertex, held exactly by a vector (Sloan et al. [1], §5).

Definition (conventions §8). The glossy transfer matrix of vertex p maps the lighting vector c
(l_j = ∫ L Y_j dω) to the SH vector of the *transferred incident radiance* L·V_p·H_p:

    (M_p)_ij = ∫ Y_i(ω) V_p(ω) H_p(ω) Y_j(ω) dω,      i, j < n²,

V_p the visibility of the sky from p, H_p = 1 above the tangent plane (light from below never
arrives). M_p is symmetric, |M_ij| ≤ 1, and M_p ⪯ M⁰ (the unoccluded matrix) in the Loewner
order.

**What is stored: the visibility, not the matrix.** A product Y_i Y_j of two functions of bands
< n is a polynomial of degree ≤ 2n − 2 on the sphere, so it is exactly a combination of the
(2n − 1)² functions of bands < 2n − 1 with the real Gaunt coefficients G_ij,k = ∫ Y_i Y_j Y_k dω
[2]. Hence, exactly,

    M_p = G · v_p,      v_p,k = ∫ Y_k(ω) V_p(ω) H_p(ω) dω,   k < (2n − 1)²,

the SH projection of V_p·H_p to 2n − 1 bands — and the Monte Carlo estimate of M_p from any set
of rays equals G times the estimate of v_p from the same rays, because y_i(ω) y_j(ω) =
Σ_k G_ij,k y_k(ω) holds direction by direction. So a glossy bake is a visibility bake at 2n − 1
bands: (2n − 1)² numbers per vertex instead of the n²(n² + 1)/2 of a packed symmetric matrix
(121 instead of 666 at 6 bands, 225 instead of 2,080 at 8), one matrix product per block of
vertices instead of one per vertex, and the diffuse bake's vector rotation instead of a
matrix rotation. :func:`matrices` expands M_p when it is wanted; the renderer never does: per
frame it multiplies the lighting into G once (:func:`lighting_table`, (2n−1)² matrices
G_k c) and each vertex's M_p c is then one row of a matrix product.

Band 1 of the lighting side holds the diffuse transport: n·ω = (4π/3) Σ_m Y_1m(n) Y_1m(ω), so

    T_i = (1/π) ∫ Y_i V H max(0, n·ω) dω = (1/π) Σ_{j ∈ band 1} (M_p)_ij (4π/3) Y_j(n),

exact for the estimated M_p too. The bake stores that T beside v (the diffuse part of the file,
conventions §5).

**The estimator** — a control variate, as the diffuse bake's. The unoccluded part is exact:
H_n is zonal about n with coefficients h_L = 2π ∫₀¹ P_L(t) dt (2π, π, 0, −π/4, 0, π/8, …), so
v⁰_k = h_L Y_k(n) by Funk–Hecke. Only the blocked part is estimated, with S directions uniform
in solid angle over the hemisphere (density 1/2π: the integrand has no cosine, and the diffuse
bake's cosine-weighted rays would weigh a ray near the horizon by π/cos θ, whose variance
diverges):

    v_p = v⁰(n_p) − (2π/S) Σ_s [ray s blocked] Y(ω_s).

An unoccluded vertex gets M⁰ exactly, and a convex mesh is exact.

**Sampling.** The default set is the uniform-area Fibonacci lattice (z_i = (i + ½)/S,
φ_i = 2πi/φ_golden) turned about the normal by the vertex's random angle α_v — the diffuse
bake's lattice with the uniform warp instead of Malley's and the same per-vertex random numbers
(:func:`.diffuse.point_randoms`): every vertex sees the same local directions, the local
projection of a block is one product blocked (B, S) × Y (S, (2n−1)²), and each row is turned
to the world by :func:`.diffuse.rotate_to_world`. The other samplers give each vertex its own
points (warped uniformly too, so ``random`` and ``uniform`` are the same sampler) and evaluate
the SH per ray, for comparisons.

What this form cannot hold: interreflection. Light bounced off other surfaces arrives with a
direction-dependent radiance of its own, and its transfer (∫ Y_i (1 − V) ρ T_k(h(ω)) dω) is not
a product of two SH functions; a glossy bake with bounces would need full n² × n² matrices
(a kind of its own). prt's glossy bake is direct (shadowed) only.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
[2] R. Ng, R. Ramamoorthi, P. Hanrahan, "Triple Product Wavelet Integrals for All-Frequency
    Relighting", SIGGRAPH 2004 (triple products of basis functions; Gaunt coefficients for SH).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import sh
from ..errors import ParameterError
from . import diffuse

#: Band counts of a glossy bake: at least 2 (band 1 carries the diffuse part, above), at most
#: 8 (64 × 64 matrices; the visibility then has 15 bands, 225 numbers per vertex).
MIN_GLOSSY_BANDS = 2
MAX_GLOSSY_BANDS = 8

#: Y_10(ω) = √(3/4π) z: the local frame's cosine as an SH function.
_Y10 = math.sqrt(3.0 / (4.0 * math.pi))


def check_glossy_bands(n_bands) -> int:
    """A glossy band count (2 … 8) as int; ParameterError naming ``n_bands`` otherwise."""
    nb = diffuse.check_n_bands(n_bands)
    if not MIN_GLOSSY_BANDS <= nb <= MAX_GLOSSY_BANDS:
        raise ParameterError("{n_bands} of a glossy bake must be between {lo} and {hi}, got "
                             "{got}", lo=MIN_GLOSSY_BANDS, hi=MAX_GLOSSY_BANDS, got=nb)
    return nb


def visibility_bands(n_bands: int) -> int:
    """Bands of the stored visibility of an n-band glossy transport: 2n − 1."""
    return 2 * int(n_bands) - 1


def visibility_size(n_bands: int) -> int:
    """Numbers per vertex of an n-band glossy transport's visibility: (2n − 1)²."""
    return visibility_bands(n_bands) ** 2


def bands_from_visibility(n_coeffs: int) -> int:
    """The glossy band count n whose visibility has ``n_coeffs`` = (2n − 1)² numbers;
    ValueError if there is none."""
    w = sh.bands_from_coeffs(n_coeffs)
    if w % 2 == 0:
        raise ValueError(f"{n_coeffs} = {w}² coefficients is not the visibility of a glossy "
                         "transport (an odd number of bands, 2n − 1)")
    return (w + 1) // 2


def packed_size(n_coeffs: int) -> int:
    """Numbers in the upper triangle of an (n_coeffs, n_coeffs) symmetric matrix."""
    return n_coeffs * (n_coeffs + 1) // 2


# --------------------------------------------------------------------------- exact tables

@functools.lru_cache(maxsize=None)
def hemisphere_zonal(n_bands: int) -> np.ndarray:
    """h_L = 2π ∫₀¹ P_L(t) dt, L < n_bands: the hemisphere indicator's zonal coefficients,
    ∫ H_n(ω) Y_LM(ω) dω = h_L Y_LM(n). (n_bands,) float64.

    The recurrence of the lobe weights of conventions §8 at s = 0: h_0 = 2π, h_1 = π,
    h_L = h_{L−2} (2 − L)/(L + 1).
    """
    h = np.zeros(n_bands)
    h[0] = 2.0 * math.pi
    if n_bands > 1:
        h[1] = math.pi
    for L in range(2, n_bands):
        h[L] = h[L - 2] * (2.0 - L) / (L + 1.0)
    return h


@functools.lru_cache(maxsize=None)
def gaunt(n_bands: int) -> np.ndarray:
    """G_ij,k = ∫ Y_i Y_j Y_k dω for i, j < n², k < (2n − 1)²: (n², n², (2n−1)²) float64.

    The integrand is a polynomial of degree ≤ 4n − 4: Gauss–Legendre with 2n − 1 nodes in z
    (exact to degree 4n − 3) times the trapezoid rule with 4n − 2 nodes in φ (exact for
    trigonometric degree ≤ 4n − 3) integrates it exactly. Read-only.
    """
    nb = int(n_bands)
    big = visibility_bands(nb)
    z, wz = np.polynomial.legendre.leggauss(2 * nb - 1)
    n_phi = 4 * nb - 2
    phi = 2.0 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    r = np.sqrt(1.0 - z * z)
    d = np.stack([np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi)),
                  np.repeat(z[:, None], n_phi, axis=1)], axis=-1).reshape(-1, 3)
    w = np.repeat(wz, n_phi) * (2.0 * math.pi / n_phi)
    y = sh.eval_sh(d, nb)                                            # (Q, n²)
    yk = sh.eval_sh(d, big) * w[:, None]                             # (Q, (2n−1)²)
    c = nb * nb
    g = (y[:, :, None] * y[:, None, :]).reshape(len(w), c * c).T @ yk
    g = g.reshape(c, c, -1)
    g = 0.5 * (g + g.transpose(1, 0, 2))
    g[np.abs(g) < 1e-14] = 0.0          # the selection rules' zeros, exactly
    g.setflags(write=False)
    return g


@functools.lru_cache(maxsize=None)
def _diffuse_rows(n_bands: int) -> np.ndarray:
    """(k, i) table with T_loc,i = Σ_k v_loc,k · table[k, i]: (1/π) M_loc[i, 2] / √(3/4π),
    the diffuse part in the local frame (n = +z, cos θ = Y_10/√(3/4π)). ((2n−1)², n²)."""
    return np.ascontiguousarray(gaunt(n_bands)[:, 2, :].T) / (math.pi * _Y10)


def matrices(visibility: np.ndarray, n_bands: int | None = None) -> np.ndarray:
    """The transfer matrices M = G · v: (N, n², n²) float64 from visibilities (N, (2n−1)²)."""
    v = np.asarray(visibility, dtype=np.float64)
    nb = n_bands or bands_from_visibility(v.shape[-1])
    return np.einsum("ijk,nk->nij", gaunt(nb), v)


def lighting_table(coeffs: np.ndarray, n_bands: int) -> np.ndarray:
    """The lighting multiplied into G: A_k = G_k c, ((2n−1)², n², K) float64, so that each
    vertex's transferred radiance is M_p c = Σ_k v_p,k A_k (one product (V, W) × (W, n²·K)).

    coeffs : (m², K) lighting with m ≥ 1 bands; its first min(m, n)² coefficients are used (the
    others are absent, conventions §5). Per frame, on the calling thread: (2n−1)² n⁴ K flops.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    if c.ndim == 1:
        c = c[:, None]
    k = min(sh.bands_from_coeffs(c.shape[0]), n_bands) ** 2
    g = gaunt(n_bands)
    return np.einsum("ijw,jc->wic", g[:, :k, :], c[:k])


def transferred(visibility: np.ndarray, coeffs: np.ndarray, n_bands: int | None = None
                ) -> np.ndarray:
    """M_p c for every row of ``visibility`` (N, (2n−1)²): (N, n², K) float64."""
    v = np.asarray(visibility, dtype=np.float64)
    nb = n_bands or bands_from_visibility(v.shape[-1])
    a = lighting_table(coeffs, nb)
    return (v @ a.reshape(a.shape[0], -1)).reshape(len(v), nb * nb, -1)


def diffuse_from_visibility(visibility: np.ndarray, normals: np.ndarray,
                            n_bands: int | None = None) -> np.ndarray:
    """T = (1/π) M c(n) with c(n)_j = (4π/3) Y_1j(n): the diffuse transport the glossy
    transfer holds (module docstring). visibility : (N, (2n−1)²); normals : (N, 3) unit.
    Returns (N, n²) float64."""
    v = np.asarray(visibility, dtype=np.float64)
    nb = n_bands or bands_from_visibility(v.shape[-1])
    g1 = gaunt(nb)[:, 1:4, :]                                         # (n², 3, W)
    y1 = sh.eval_sh(np.asarray(normals, dtype=np.float64), 2)[:, 1:4] * (4.0 * math.pi / 3.0)
    m1 = np.einsum("ijk,nk->nij", g1, v)                              # (N, n², 3)
    return np.einsum("nij,nj->ni", m1, y1) / math.pi


def unshadowed_visibility(normals: np.ndarray, n_bands: int) -> np.ndarray:
    """v⁰_k = h_L Y_k(n): the visibility of an unoccluded vertex, (N, (2n−1)²) float64,
    exact (+, −, × on each row's own normal, like the diffuse closed form)."""
    big = visibility_bands(n_bands)
    return sh.eval_sh(np.asarray(normals, dtype=np.float64), big) * \
        sh.per_coeff(hemisphere_zonal(big))


# --------------------------------------------------------------------------- rotation
#
# D(R_v) c for R_v = Rz(φ) Ry(θ) Rz(α): the factorisation of :func:`.diffuse.rotate_to_world`,
# Dz(φ) X⁻ Dz(θ) X⁺ Dz(α), on a whole block at once and on the visibility and the diffuse part
# together. The block is held coefficient-major, one row per coefficient and one column per
# vertex ((2n−1)² + n², B): the visibility's rows, then the diffuse part's. In that layout
# every step is a few numpy calls over long contiguous rows, whatever the band count:
#
# - Dz(β) is c' = c ⊙ cos(|m|β) + c[partner] ⊙ (∓ sin(|m|β)), where the partner of row (l, m)
#   is (l, −m): three row gathers (of c and of two small per-angle tables) and three
#   element-wise operations — the gathered form of diffuse's ``_rotate_z``, fast here because
#   a row gather copies whole contiguous rows (column gathers of the vertex-major layout were
#   slower than a loop over bands);
# - X± act on each band's own (2l+1)-row block: one small matrix product per band and part.
#
# cos(kβ), sin(kβ) (k < 2n − 1) come from the powers of e^{iβ} (one complex exp per vertex and
# a cumulative product): within ~k ulp of the libm values, far below the rounding the
# visibility is stored with. Measured on a 6-band dragon block of 256 vertices (one thread,
# warm cache): the rotation of both parts fell from 1.1 ms (vertex-major, band by band, ~150
# small numpy calls on short strided rows) to 0.45 ms, the whole block_glossy from 2.0 to
# 0.85 ms. (Still float64: a float32 lattice product, 0.13 ms less, moved v by 4e-6 and
# was not measurably faster in the two-thread bake.)

@functools.lru_cache(maxsize=None)
def _rotation_plan(n_bands: int):
    """Row tables of the stacked block [visibility ((2n−1)² rows); diffuse part (n² rows)].

    Returns (absm, partner, sine_row, x_plus, x_minus): absm (R,) the |m| of each row;
    partner (R,) the row of (l, −m) in the same part; sine_row (R,) the row of the signed sine
    table of :func:`_angle_tables` that row uses (−sin |m|β for m > 0, +sin |m|β for m < 0,
    sin 0 = 0 for m = 0); x_plus, x_minus: lists of (l, X±_l) band blocks (2l+1, 2l+1) for
    left-multiplication, l < 2n − 1.
    """
    big = visibility_bands(n_bands)
    w = big * big
    parts = [(0, big), (w, n_bands)]
    l = np.concatenate([sh.degrees(nb) for _, nb in parts])
    m = np.concatenate([sh.orders(nb) for _, nb in parts])
    offset = np.concatenate([np.full(nb * nb, off) for off, nb in parts])
    absm = np.abs(m)
    partner = offset + l * (l + 1) - m
    sine_row = np.where(m > 0, big - 1 + absm, absm)
    _, _, _, xp, xm = diffuse._rotation_tables(big)
    blocks = [[(b, np.ascontiguousarray(x[b * b:(b + 1) ** 2, b * b:(b + 1) ** 2]))
               for b in range(big)] for x in (xp, xm)]
    for t in (absm, partner, sine_row):
        t.setflags(write=False)
    return absm, partner, sine_row, blocks[0], blocks[1]


def _angle_tables(angle: np.ndarray, bands: int):
    """cos(kβ) (bands, B) and the signed sines (2·bands − 1, B): rows k < bands sin(kβ), rows
    bands − 1 + k (k ≥ 1) −sin(kβ), for angles β (B,) in radians."""
    e = np.empty((bands, angle.shape[0]), dtype=np.complex128)
    e[0] = 1.0
    e[1:] = np.exp(1j * angle)
    np.cumprod(e, axis=0, out=e)
    sines = np.empty((2 * bands - 1, angle.shape[0]))
    sines[:bands] = e.imag
    np.negative(sines[1:bands], out=sines[bands:])
    return np.ascontiguousarray(e.real), sines


def _rotate_z_rows(c: np.ndarray, tables, plan, out: np.ndarray) -> np.ndarray:
    """out = Dz(β) c for a stacked block c (R, B) (see above); ``tables`` from
    :func:`_angle_tables`."""
    absm, partner, sine_row = plan[:3]
    cos, sines = tables
    np.multiply(c, cos[absm], out=out)
    mixed = c[partner]
    mixed *= sines[sine_row]
    out += mixed
    return out


def _rotate_x_rows(c: np.ndarray, blocks, n_bands: int, out: np.ndarray) -> np.ndarray:
    """out = X c band by band for a stacked block c (R, B): X = X±, ``blocks`` its band
    blocks (:func:`_rotation_plan`)."""
    w = visibility_size(n_bands)
    for offset, bands in ((0, len(blocks)), (w, n_bands)):
        out[offset] = c[offset]                                        # band 0: X = 1
        for b, x in blocks[1:bands]:
            s = slice(offset + b * b, offset + (b + 1) ** 2)
            np.matmul(x, c[s], out=out[s])
    return out


def _rotate_stacked(c: np.ndarray, theta, phi, alpha, n_bands: int) -> np.ndarray:
    """D(R_v) applied to every column v of a stacked block c (R, B) (overwritten); returns the
    rotated block (a new array of the same shape)."""
    plan = _rotation_plan(n_bands)
    big = visibility_bands(n_bands)
    out = np.empty_like(c)
    _rotate_z_rows(c, _angle_tables(alpha, big), plan, out)
    _rotate_x_rows(out, plan[3], n_bands, c)
    _rotate_z_rows(c, _angle_tables(theta, big), plan, out)
    _rotate_x_rows(out, plan[4], n_bands, c)
    return _rotate_z_rows(c, _angle_tables(phi, big), plan, out)


# --------------------------------------------------------------------------- Monte Carlo

@functools.lru_cache(maxsize=8)
def _lattice_tables(samples: int, n_bands: int):
    """The shared uniform set's tables: Y at 2n − 1 bands, transposed ((2n−1)², S); v⁰ of the
    local +z ((2n−1)²,); and the local diffuse rows of :func:`_diffuse_rows`, transposed
    (n², (2n−1)²)."""
    big = visibility_bands(n_bands)
    y = sh.eval_sh(diffuse.lattice_directions(samples, "uniform"), big)
    exact = unshadowed_visibility(np.array([[0.0, 0.0, 1.0]]), n_bands)[0]
    tables = (np.ascontiguousarray(y.T), exact, np.ascontiguousarray(_diffuse_rows(n_bands).T))
    for t in tables:
        t.setflags(write=False)
    return tables


def block_glossy(blocked: np.ndarray, normals: np.ndarray, state, sampler: str, samples: int,
                 n_bands: int, control_variate: bool) -> tuple[np.ndarray, np.ndarray]:
    """The diffuse part T (B, n²) and the visibility v (B, (2n−1)²) of one block, float64
    (views of one block-sized array; copy them out).

    blocked : (B·S,) bool from the block's rays (:func:`.diffuse.block_rays` with
    ``warp="uniform"``); normals : (B, 3); state : from the same call. With
    ``control_variate`` the blocked part is subtracted from v⁰, otherwise the visible part is
    summed (module docstring).
    """
    s = samples
    occ = blocked.reshape(-1, s)
    scale = 2.0 * math.pi / s
    if sampler == "lattice":
        y_t, exact_local, diffuse_t = _lattice_tables(s, n_bands)
        theta, phi, alpha = state
        w = y_t.shape[0]
        # The local projection of the block, coefficient-major: one (W, S) × (S, B) product.
        c = np.empty((w + n_bands * n_bands, occ.shape[0]))
        if control_variate:
            np.matmul(y_t, occ.T.astype(np.float64), out=c[:w])
            c[:w] *= -scale
            c[:w] += exact_local[:, None]
        else:
            np.matmul(y_t, (~occ).T.astype(np.float64), out=c[:w])
            c[:w] *= scale
        np.matmul(diffuse_t, c[:w], out=c[w:])                          # T in the local frame
        world = _rotate_stacked(c, theta, phi, alpha, n_bands).T
        return world[:, w:], world[:, :w]
    d, _ = state
    y = sh.eval_sh(d, visibility_bands(n_bands))                       # (B, S, W)
    if control_variate:
        v = unshadowed_visibility(normals, n_bands) - \
            np.einsum("vs,vsk->vk", occ.astype(np.float64), y) * scale
    else:
        v = np.einsum("vs,vsk->vk", (~occ).astype(np.float64), y) * scale
    return diffuse_from_visibility(v, normals, n_bands), v


# --------------------------------------------------------------------------- resources

def bake_needs(n_vertices: int, n_faces: int, n_bands: int, storage: str = "float32",
               compress: tuple[int, int] | None = None, threads: int = 2,
               welded_vertices: int | None = None) -> dict:
    """Bytes a glossy bake needs: {"memory": …, "disk": …} (estimates of what it allocates).

    Without ``compress`` the visibility is streamed to the file as chunks land (memory holds
    the mesh, its Embree scene, the diffuse part and a few chunks); with ``compress`` (K, N)
    it is held in memory twice in float32 (the data and its whitened copy) while CPCA runs.
    welded_vertices : the distinct positions of a welded bake (``bake(weld=True)``), which
    bakes them into memory — the visibility is not streamed as it lands but held whole, then
    copied to the mesh's rows — beside the welded mesh and the diffuse part's copy.
    """
    v, f = int(n_vertices), int(n_faces)
    c, w = n_bands * n_bands, visibility_size(n_bands)
    mesh = v * (3 * 8 * 2 + 3 * 4) + f * (3 * 8 + 3 * 4 * 3 + 64)    # arrays, Embree, BVH
    diffuse_part = v * c * (8 + 4)                                     # float64 rows, float32 out
    chunk = (1 << 17) // 16 * (c + w) * 8                              # a chunk at S = 16
    memory = mesh + diffuse_part + 2 * threads * chunk
    if welded_vertices is not None:
        u = int(welded_vertices)
        memory += u * (3 * 8 * 2 + 3 * 4) + v * c * 4                  # welded mesh, copied rows
        # the welded visibility, whole (with compress it is copied to the mesh's rows before
        # the whitened copy is made, so the 2·V rows below hold the peak)
        memory += u * w * (2 if storage == "float16" else 4) if compress is None else 0
    disk = v * c * 4
    if compress is None:
        disk += v * w * (2 if storage == "float16" else 4)
    else:
        k, n = compress
        from .cpca import BLOCK_POINTS

        memory += 2 * v * w * 4 + v * n * 8 + BLOCK_POINTS * k * (n + 1) * 8 * 3
        disk += k * (n + 1) * w * 4 + v * (n + 1) * 4
    return {"memory": memory, "disk": disk}
