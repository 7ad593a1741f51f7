"""Clustered principal components of the glossy transfer (Sloan, Hall, Hart & Snyder [1]).

CPCA approximates every vertex's transfer by the mean of its cluster plus N principal
directions of that cluster:

    v_p ≈ m_k + Σ_{n<N} w_pn b_kn,        k = cluster(p),

so a file holds K means and K·N basis vectors (small) and N weights per vertex instead of the
vertex's own transfer. Rendering applies it directly [1, §4]: per frame the lighting is
multiplied into each cluster's mean and basis once (K(N + 1) products), and each vertex's
transferred radiance M_p c is then its N weights times its cluster's N lit basis vectors.

prt compresses the visibility v_p that holds M_p exactly (M_p = G v_p, :mod:`.glossy`), in the
metric of the matrices: ‖M_p − M̂_p‖²_F = (v − v̂)ᵀ GᵀG (v − v̂), so with GᵀG = L Lᵀ (Cholesky)
the points z = Lᵀ v are clustered and their principal components taken in the plain
Euclidean norm; means and bases are mapped back to v by L⁻ᵀ. The reported error is the
relative RMS Frobenius error of the matrices, √(Σ_p ‖M_p − M̂_p‖²_F / Σ_p ‖M_p‖²_F).

The iteration is [1]'s iterative CPCA: start from k-means++ seeds on the points, then repeat
(a) each cluster's mean and its N leading principal components (the eigenvectors of the
cluster's W × W scatter matrix, W = (2n − 1)²), (b) every point moves to the cluster whose
affine subspace reconstructs it best (‖z − m_k‖² − ‖B_k(z − m_k)‖²); a cluster left empty
takes the worst-reconstructed point. It stops when no point moves or after ``iterations``
rounds. Everything is a function of the data, K, N and the seed: the points are processed in
fixed blocks, so the result does not depend on the thread count.

References
[1] P.-P. Sloan, J. Hall, J. Hart, J. Snyder, "Clustered Principal Components for Precomputed
    Radiance Transfer", SIGGRAPH 2003.
[2] D. Arthur, S. Vassilvitskii, "k-means++: The Advantages of Careful Seeding", SODA 2007.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..parallel import available_cores, blas_threads, check_threads, map_threads
from . import glossy

#: Points per block of the assignment step (bounded memory: a block holds its K·N
#: projections), a fixed size so that the result does not depend on the thread count.
BLOCK_POINTS = 4096
#: Points k-means++ seeds from (a fixed subsample: seeding is O(K · points)).
SEED_POINTS = 20000
#: Default rounds of the iteration; [1] reports convergence in 10-20, and the error curve of
#: docs/accuracy.md flattens after about 10 here.
ITERATIONS = 16


def parse_compress(text) -> tuple[int, int]:
    """``"K:N"`` → (K clusters, N components); ParameterError naming ``compress``."""
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", str(text))
    if not m:
        raise ParameterError("{compress} must be K:N (clusters:components, e.g. 64:8), got "
                             "{got!r}", got=text)
    return int(m.group(1)), int(m.group(2))


def check_sizes(clusters: int, components: int, n_vertices: int, width: int) -> None:
    """Refuse K or N the data cannot take: 1 ≤ K ≤ V, 0 ≤ N < W (ParameterError naming
    ``compress``)."""
    if not 1 <= clusters <= n_vertices:
        raise ParameterError("{compress}: K = {k} clusters must be between 1 and the mesh's "
                             "{v} vertices", k=clusters, v=n_vertices)
    if not 0 <= components < width:
        raise ParameterError("{compress}: N = {n} components must be between 0 and {hi} (the "
                             "visibility has {w} numbers per vertex; N ≥ {w} would store more "
                             "than the raw transfer)", n=components, hi=width - 1, w=width)


@dataclass
class Cpca:
    """A CPCA of N-vector per-vertex transfer (module docstring), in the visibility's space.

    mean : (K, W) float32; basis : (K, N, W) float32; weights : (V, N) float32;
    cluster : (V,) int32; error : relative RMS Frobenius error of the matrices;
    iterations : rounds run.
    """

    mean: np.ndarray
    basis: np.ndarray
    weights: np.ndarray
    cluster: np.ndarray
    error: float
    iterations: int

    @property
    def arrays(self) -> dict:
        """The members of a ``glossy-cpca`` transport file."""
        return {"cpca_mean": self.mean, "cpca_basis": self.basis,
                "cpca_weights": self.weights, "cpca_cluster": self.cluster}


@functools.lru_cache(maxsize=None)
def frobenius_factor(n_bands: int) -> np.ndarray:
    """L with GᵀG = L Lᵀ (lower triangular, (W, W) float64): z = v L has ‖z‖ = ‖G v‖_F."""
    g = glossy.gaunt(n_bands)
    g = g.reshape(-1, g.shape[-1])
    return np.linalg.cholesky(g.T @ g)


def reconstruct(mean, basis, weights, cluster) -> np.ndarray:
    """v̂_p = m_k + Σ_n w_pn b_kn for every vertex: (V, W) float64."""
    mean = np.asarray(mean, dtype=np.float64)
    basis = np.asarray(basis, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    k = np.asarray(cluster)
    return mean[k] + np.einsum("vn,vnw->vw", w, basis[k])


def _blocks(n: int):
    return [(a, min(a + BLOCK_POINTS, n)) for a in range(0, n, BLOCK_POINTS)]


def _seed(z: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ [2] on a fixed subsample of the points: (k, W) centres."""
    n = len(z)
    sub = z if n <= SEED_POINTS else z[np.sort(rng.choice(n, SEED_POINTS, replace=False))]
    centres = [sub[rng.integers(len(sub))]]
    d2 = np.sum((sub - centres[0]) ** 2, axis=1)
    for _ in range(1, k):
        total = d2.sum()
        i = int(rng.choice(len(sub), p=d2 / total)) if total > 0 else int(rng.integers(len(sub)))
        centres.append(sub[i])
        d2 = np.minimum(d2, np.sum((sub - sub[i]) ** 2, axis=1))
    return np.array(centres)


def _fit(z: np.ndarray, assign: np.ndarray, k: int, n: int, threads: int):
    """Each cluster's mean (k, W) and N leading principal directions (k, N, W)."""
    import scipy.linalg

    w = z.shape[1]
    mean = np.zeros((k, w))
    basis = np.zeros((k, n, w))
    order = np.argsort(assign, kind="stable")
    bounds = np.searchsorted(assign[order], np.arange(k + 1))

    def one(c):
        idx = order[bounds[c]:bounds[c + 1]]
        if not len(idx):
            return
        pts = z[idx].astype(np.float64)
        mean[c] = pts.mean(axis=0)
        if n:
            d = pts - mean[c]
            # The N largest eigenpairs only (LAPACK's MRRR driver).
            _, vecs = scipy.linalg.eigh(d.T @ d, subset_by_index=[w - n, w - 1], driver="evr",
                                        check_finite=False)
            top = vecs[:, ::-1].T                              # (n, W), largest first
            # A fixed sign per direction (its largest entry positive): eigh's signs are
            # arbitrary, and weights must not flip between runs.
            flip = np.sign(top[np.arange(n), np.argmax(np.abs(top), axis=1)])
            basis[c] = top * np.where(flip == 0, 1.0, flip)[:, None]

    map_threads(one, range(k), threads)
    return mean, basis


def _residuals(z: np.ndarray, mean, basis, threads: int):
    """Squared reconstruction error of every point in every cluster's subspace: (V, K)."""
    k, n, w = basis.shape
    m32 = mean.astype(np.float32)
    b32 = basis.reshape(k * n, w).astype(np.float32)
    mm = np.sum(mean ** 2, axis=1).astype(np.float32)
    bm = np.einsum("knw,kw->kn", basis, mean).astype(np.float32)
    out = np.empty((len(z), k), dtype=np.float32)

    def one(span):
        a, b = span
        x = z[a:b]
        d = np.einsum("vw,vw->v", x, x)[:, None] - 2.0 * (x @ m32.T) + mm[None, :]
        if n:
            p = (x @ b32.T).reshape(len(x), k, n) - bm[None]
            d -= np.einsum("vkn,vkn->vk", p, p)
        out[a:b] = np.maximum(d, 0.0)

    map_threads(one, _blocks(len(z)), threads)
    return out


def compress(visibility, n_bands: int, clusters: int, components: int, *, seed: int = 0,
             iterations: int = ITERATIONS, progress=None, threads: int | None = None) -> Cpca:
    """CPCA of the glossy visibilities (V, (2n−1)²) (any float array or memory map).

    clusters K, components N: checked by :func:`check_sizes`. seed : of the k-means++ seeding.
    progress : object with ``update(1)`` per round. threads : workers for the per-block and
    per-cluster work (default every core; the result is the same for any number: each block
    and cluster is computed alone, with single-threaded BLAS). Returns :class:`Cpca`.
    """
    with blas_threads(1):
        return _compress(visibility, n_bands, clusters, components, seed, iterations,
                         progress, check_threads(threads) or available_cores())


def _compress(visibility, n_bands, clusters, components, seed, iterations, progress,
              threads) -> Cpca:
    v = np.asarray(visibility)
    n_v, width = v.shape
    if width != glossy.visibility_size(n_bands):
        raise ValueError(f"visibility has {width} columns, not (2·{n_bands} − 1)²")
    check_sizes(clusters, components, n_v, width)
    lower = frobenius_factor(n_bands)
    z = np.empty((n_v, width), dtype=np.float32)
    for a, b in _blocks(n_v):
        z[a:b] = v[a:b].astype(np.float64) @ lower
    rng = np.random.default_rng(seed)
    k = clusters
    centres = _seed(z, k, rng)
    assign = np.argmin(_residuals(z, centres, np.zeros((k, 0, width)), threads), axis=1)
    rounds = 0
    for rounds in range(1, iterations + 1):
        mean, basis = _fit(z, assign, k, components, threads)
        err = _residuals(z, mean, basis, threads)
        new = np.argmin(err, axis=1)
        best = err[np.arange(n_v), new]
        empty = np.flatnonzero(np.bincount(new, minlength=k) == 0)
        if len(empty):
            # Each empty cluster takes one of the worst-reconstructed points.
            worst = np.argsort(-best, kind="stable")[:len(empty)]
            new[worst] = empty[:len(worst)]
        moved = int(np.sum(new != assign))
        assign = new
        if progress is not None:
            progress.update(1)
        if moved == 0:
            break
    mean, basis = _fit(z, assign, k, components, threads)
    weights = np.empty((n_v, components), dtype=np.float64)
    for a, b in _blocks(n_v):
        d = z[a:b].astype(np.float64) - mean[assign[a:b]]
        weights[a:b] = np.einsum("vw,vnw->vn", d, basis[assign[a:b]])
    # Back to the visibility's space: v = z L⁻¹ for means and basis rows.
    inv = np.linalg.inv(lower)
    out = Cpca((mean @ inv).astype(np.float32), (basis @ inv).astype(np.float32),
               weights.astype(np.float32), assign.astype(np.int32), 0.0, rounds)
    out.error = relative_error(v, n_bands, out.mean, out.basis, out.weights, out.cluster)
    return out


def relative_error(visibility, n_bands: int, mean, basis, weights, cluster) -> float:
    """√(Σ_p ‖M_p − M̂_p‖²_F / Σ_p ‖M_p‖²_F) of a CPCA of ``visibility``."""
    lower = frobenius_factor(n_bands)
    v = np.asarray(visibility)
    num = den = 0.0
    for a, b in _blocks(len(v)):
        x = v[a:b].astype(np.float64)
        e = (x - reconstruct(mean, basis, np.asarray(weights)[a:b],
                             np.asarray(cluster)[a:b])) @ lower
        num += float(np.sum(e * e))
        den += float(np.sum((x @ lower) ** 2))
    return float(np.sqrt(num / den)) if den > 0 else 0.0
