"""Interreflected transport: the gather matrix and the bounces (Sloan et al. [1], §5).

Interreflected (gathering). The diffuse rendering equation
L_o(x) = (ρ(x)/π) ∫ L_in(x, ω) max(0, n·ω) dω, with L_in = L (the environment) where V = 1 and
L_in = L_o(h(x, ω)) (the radiance leaving the first hit h) where V = 0, gives, inserting
L_o(h) = ρ(h) Σ_i l_i T_i(h):

    T_i(x) = T⁰_i(x) + (1/π) ∫ [1 − V_x(ω)] ρ(h) T_i(h) max(0, n·ω) dω.

So T = Σ_k T^k with T^{k+1}(x) = (1/π) ∫ (1 − V) ρ(h) T^k(h) cos dω, and with the same cosine
samples (the cos/π cancels against the pdf):

    T^{k+1}(p) ≈ (1/S) Σ_s [ω_s hits] Σ_j w_j(s) ρ_j T^k_j,

where j runs over the rows the hit reads with weights w_j, its sample points' *gather basis*
(:mod:`.points`): per vertex the hit triangle's three vertices with its barycentrics — the
value a Gouraud-shaded renderer shows at the hit —, per texel the four atlas texels around the
hit's atlas UV, bilinearly. One set of closest-hit rays is traced; each ray's hit triangle
and barycentrics go through the basis into a sparse gather matrix G (P × P, row p =
(1/S) Σ_s w_j)
and every bounce is one sparse product T^{k+1} = G (ρ ⊙ T^k) (:func:`bounce_rows`, which
takes any set of G's rows: a distributed bake keeps each chunk's rows where they were traced
and multiplies them by the broadcast T^k there): cost O(P·S) rays plus
O(bounces · nnz(G) · n²), not S^bounces. With albedo 1 and constant radiance 1 ("white
furnace") the exact answer is L_o = 1 everywhere; the partial sums approach it from below.
Per-channel albedo makes T per channel, (P, n², 3); ρ_j is the albedo of row j (a vertex's,
or the albedo at a texel's sample point). Rays reaching the back of a triangle
(its flat normal, oriented like its vertex normals, facing the ray's direction) gather
nothing unless ``two_sided`` (then back faces reflect like front faces, as in Unity's
double-sided GI).

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
"""

from __future__ import annotations

import numpy as np


def gather_rows(basis, hits, dirs, n_c, s, front_normals):
    """Rows of one block of the gather matrix: (1/S) Σ_s of the basis weights at each hit.

    basis : a gather basis (:mod:`.points`: ``lookup(prim, u, v)`` → the rows a hit reads and
    their weights; ``n_columns``), e.g. the hit triangle's vertices with its barycentrics;
    hits : :class:`~prt_cli.raycast.Hits` of the block's n_c·s point-major rays; dirs :
    (n_c·s, 3) float32 ray directions; front_normals : (F, 3) float32 from
    :func:`front_normals`, or None to gather from back faces too (two-sided).
    Returns a scipy CSR (n_c, basis.n_columns) float64.

    Rays are point-major, so the kept hits are already sorted by row and the CSR arrays are
    written directly (repeated columns stay separate entries; a product sums them anyway).
    """
    import scipy.sparse as sp

    keep = np.flatnonzero(hits.prim >= 0)
    prim = hits.prim[keep]
    if front_normals is not None:
        front = np.einsum("hk,hk->h", front_normals[prim], dirs[keep]) < 0.0
        keep, prim = keep[front], prim[front]
    columns, weights = basis.lookup(prim, hits.u[keep], hits.v[keep])
    m = columns.shape[1]
    counts = np.bincount(keep // s, minlength=n_c)
    indptr = np.zeros(n_c + 1, dtype=np.int64)
    np.cumsum(m * counts, out=indptr[1:])
    data = weights / s
    return sp.csr_matrix((data.reshape(-1), columns.reshape(-1), indptr),
                         shape=(n_c, basis.n_columns))


def front_normals(mesh) -> np.ndarray:
    """Per-face geometric normal (F, 3) float64, turned to the side its vertex normals point to.

    ``mesh`` : anything with ``vertices``, ``faces`` and ``normals`` (a Mesh, a BakeScene).

    The front/back test of a gather hit uses the flat triangle, not the interpolated shading
    normal: on a closed mesh every ray from outside meets a triangle's front, whereas
    interpolated normals tilt away from the facet where curvature is high (measured on the
    dragon: 3 % of hits would be called back faces, losing 4 % of the furnace's energy).
    Orienting by the vertex normals keeps --flip-normals and meshes with clockwise winding
    consistent.
    """
    v, f = mesh.vertices, mesh.faces
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    side = np.einsum("fk,fk->f", geo, mesh.normals[f].sum(axis=1))
    return geo * np.where(side < 0, -1.0, 1.0)[:, None]


def is_grey(albedo: np.ndarray) -> bool:
    """True when every row's albedo (P, 3) has three equal channels: one transport serves
    all channels; otherwise the bounces are per channel."""
    rho = np.asarray(albedo, dtype=np.float64)
    return bool(np.all(rho[:, 0] == rho[:, 1]) and np.all(rho[:, 1] == rho[:, 2]))


def first_bounce_input(direct: np.ndarray, albedo: np.ndarray) -> np.ndarray:
    """T⁰ in the shape the bounces carry: direct (P, n²) for a grey albedo, else one copy per
    channel (P, n², 3)."""
    if is_grey(albedo):
        return direct
    return np.repeat(direct[:, :, None], 3, axis=2)


def bounce_rows(gather_rows, albedo: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Rows of the next bounce T^{k+1} = G (ρ ⊙ T^k) for the rows of G given.

    gather_rows : scipy CSR (n, P), any rows of G (a chunk's, or all P); albedo : (P, 3)
    float64, linear, per row; previous : T^k of every row, (P, n²) (grey: channel 0 of the
    albedo is used) or (P, n², 3) (per channel). Returns (n, n²) or (n, n², 3) float64.

    ρ ⊙ T^k is element-wise and a CSR row product sums that row's entries in their stored
    order, so each row's bytes do not depend on which other rows are in ``gather_rows``.
    """
    return apply_gather(gather_rows, reflected(albedo, previous), previous.ndim == 3)


def reflected(albedo: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """ρ ⊙ T^k as the matrix the gather multiplies: (P, n²) for a grey T^k (channel 0 of the
    albedo), (P, 3n²) for a per-channel one (P, n², 3). The half of :func:`bounce_rows` that
    is the same for every chunk: a distributed bake computes it once per bounce and
    broadcasts it."""
    rho = np.asarray(albedo, dtype=np.float64)
    if previous.ndim == 2:
        return rho[:, :1] * previous
    nv, k, _ = previous.shape
    return (rho[:, None, :] * previous).reshape(nv, k * 3)


def apply_gather(gather_rows, reflected_input: np.ndarray, per_channel: bool) -> np.ndarray:
    """The other half of :func:`bounce_rows`: the gather rows (n, P) times
    :func:`reflected`'s (P, m) matrix, as (n, n²) or, ``per_channel``, (n, n², 3) float64."""
    out = gather_rows @ reflected_input
    return out.reshape(out.shape[0], -1, 3) if per_channel else out


def bounce(direct: np.ndarray, g, albedo: np.ndarray, bounces: int) -> np.ndarray:
    """T = Σ_{k=0..bounces} T^k with T^{k+1} = G (ρ ⊙ T^k); per channel unless ρ is grey.

    direct : (P, n²) float64; g : CSR (P, P), the whole gather matrix. Returns (P, n²) or
    (P, n², 3) float64.
    """
    tk = first_bounce_input(direct, albedo)
    total = tk.copy()
    for _ in range(bounces):
        tk = bounce_rows(g, albedo, tk)
        total += tk
    return total
