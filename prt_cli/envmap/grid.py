"""Exact patch integrals of SH on square pixel grids (cube faces, crosses, the angular map).

Cube faces, crosses and the angular map are square grids whose pixel→direction maps commute
with the eight symmetries of the square (each acting on ω as a fixed orthogonal 3×3 matrix
G). The patch integrals are evaluated (tensor Gauss–Legendre inside each pixel, enough nodes
for ~1e-9 relative accuracy) on one eighth of one grid only, and the other seven eighths —
and, for cubes, the other five faces — are reached through exact SH rotations D(G):
Σ_p W(gp) L(gp) = D(G) Σ_p W(p) L(gp). The work is a blocked float64 matrix product of the
basis (n², pixels/8) with the gathered pixels (pixels/8, 3 × faces), eight times.
"""

from __future__ import annotations

import math

import numpy as np

from .. import sh
from ..parallel import available_cores, map_threads
from ..rotation import sh_rotation_blocks
from .basis import _apply_blocks, sh_rows

#: Target relative accuracy of the per-pixel sub-quadrature of the square-grid layouts.
_SUBQUAD_TOL = 1e-9
#: Pixels per block in the blocked basis evaluation (keeps the (n², block) basis in cache).
_BLOCK = 4096


def _subquad_nodes(pixel_angle: float, n_bands: int) -> int:
    """Gauss–Legendre nodes per axis so that the per-pixel integral of a band-(n−1) function
    is accurate to ~_SUBQUAD_TOL: the q-node error scales like (h·n/2)^(2q)/(2q)!."""
    x = max(pixel_angle * max(n_bands, 1) / 2.0, 1e-12)
    for q in range(1, 9):
        if x ** (2 * q) / math.factorial(2 * q) < _SUBQUAD_TOL:
            return q
    return 8


_GROUP = [(1, 1, False), (-1, 1, False), (1, -1, False), (-1, -1, False),
          (1, 1, True), (-1, 1, True), (1, -1, True), (-1, -1, True)]


def _group_apply(u, v, g):
    s1, s2, swap = g
    return (s1 * v, s2 * u) if swap else (s1 * u, s2 * v)


class _GridQuadrature:
    """Patch integrals on a square N×N grid with the eight symmetries of the square.

    ``cells`` lists the fundamental cells (centred coordinates u ≥ v ≥ 0, u = 2i+1−N), each
    with ``owner`` (flat pixel index receiving it), ``factor`` = |orbit|/8, and sub-quadrature
    points (``dirs`` (P, Q, 3), ``weights`` (P, Q) in steradians). ``gather[g]`` (P,) are the
    flat indices of g·owner and ``G[g]`` the (3, 3) orthogonal map with ω(g·p) = G ω(p).
    """

    def __init__(self, n: int, groups: list, dir_fn):
        self.n = n
        self.groups = groups  # list of dicts: owner, factor, dirs, weights, gather
        self.G = []
        pts = np.array([[0.31, 0.12], [-0.23, 0.27], [0.05, -0.41]]) * n
        base = dir_fn(pts[:, 0], pts[:, 1])
        for g in _GROUP:
            gu, gv = _group_apply(pts[:, 0], pts[:, 1], g)
            img = dir_fn(gu, gv)
            gm = img.T @ np.linalg.inv(base.T)
            if not np.allclose(gm @ gm.T, np.eye(3), atol=1e-9):
                raise AssertionError("grid symmetry is not orthogonal")
            self.G.append(gm)

    def pixel_solid_angles(self) -> np.ndarray:
        """Solid angle received by every pixel, (N·N,) float64 (sum 4π)."""
        out = np.zeros(self.n * self.n)
        for grp in self.groups:
            w = grp["weights"].sum(axis=1) * grp["factor"]
            for gi in range(8):
                np.add.at(out, grp["gather"][gi], w)
        return out


def _fundamental_cells(n: int):
    """Centred coordinates (u, v) of the fundamental cells and their orbit factors."""
    c = 2 * np.arange(n) + 1 - n
    uu, vv = np.meshgrid(c, c)            # uu along columns, vv along rows
    sel = (uu >= vv) & (vv >= 0)
    u = uu[sel]
    v = vv[sel]
    images = np.stack([np.stack(_group_apply(u, v, g)) for g in _GROUP])   # (8, 2, P)
    key = images[:, 0] * (2 * n + 1) + images[:, 1]                        # (8, P)
    key.sort(axis=0)
    orbit = 1 + (np.diff(key, axis=0) != 0).sum(axis=0)
    return u, v, orbit / 8.0


def _flat(u, v, n):
    return ((v + n - 1) // 2) * n + (u + n - 1) // 2


def _tensor_points(u, v, q, n):
    """Sub-points (P, q², 2) in centred coordinates and their GL weights in (u, v) units."""
    xg, wg = sh.gauss_legendre(q)
    du, dv = np.meshgrid(xg, xg)
    wu, wv = np.meshgrid(wg, wg)
    pu = u[:, None] + du.reshape(1, -1)
    pv = v[:, None] + dv.reshape(1, -1)
    w = np.broadcast_to((wu * wv).reshape(1, -1), pu.shape)
    return pu, pv, w


def _group(owner, factor, dirs, weights, gather) -> dict:
    """Store a group of fundamental cells for the blocked projection: sub-point coordinates
    as three contiguous (Q, P) arrays and the weights × orbit factor as (Q, P), so a block of
    cells is a slice [:, s:e] and the per-cell sum runs over contiguous rows."""
    xyz = np.ascontiguousarray(dirs.transpose(2, 1, 0))                 # (3, Q, P)
    return {"owner": owner, "factor": factor, "weights": weights, "gather": gather,
            "xyz": xyz, "wq": np.ascontiguousarray((weights * factor[:, None]).T)}


def deconvolve(pixels: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Pixel-centre samples → pixel averages, to O(h⁴): L − Δ_h L / 24 (5-point stencil).

    ``pixels`` (N, M, C); ``mask`` (N, M) bool of used pixels (neighbours outside it, and
    outside the grid, contribute no flux). Constants are unchanged, so the white furnace
    stays exact. Returns float32.
    """
    x = np.array(pixels, dtype=np.float32)
    lap = np.zeros_like(x)
    d = x[1:] - x[:-1]
    if mask is not None:
        d *= (mask[1:] & mask[:-1])[..., None]
    lap[:-1] += d
    lap[1:] -= d
    d = x[:, 1:] - x[:, :-1]
    if mask is not None:
        d *= (mask[:, 1:] & mask[:, :-1])[..., None]
    lap[:, :-1] += d
    lap[:, 1:] -= d
    lap *= np.float32(1.0 / 24.0)
    x -= lap
    return x


def _project_grid(quad: _GridQuadrature, pixels: np.ndarray, n_bands: int) -> np.ndarray:
    """X (8, n², k): for each symmetry g, Σ_{fundamental cells} W(cell) · pixels[g·owner].

    ``pixels`` : (N·N, k) float32/float64, columns = channels × faces. Blocks of cells are
    shared between the worker threads (numpy and BLAS release the GIL); each block costs
    one basis evaluation at its sub-points and one (n², B) × (B, 8k) product.
    """
    nb = n_bands
    k = pixels.shape[1]
    jobs = []
    # ~1 M basis values per block: big enough to amortise the Python work per block, small
    # enough to stay in cache
    points = max(_BLOCK, (1 << 20) // (nb * nb))
    for grp in quad.groups:
        p_count, qn = grp["weights"].shape
        step = max(1, points // qn)
        jobs += [(grp, s, min(p_count, s + step)) for s in range(0, p_count, step)]

    def run(batch):
        acc = np.zeros((nb * nb, 8 * k))
        for grp, s, e in batch:
            xyz = grp["xyz"]
            rows = sh_rows(xyz[0, :, s:e], xyz[1, :, s:e], xyz[2, :, s:e], nb)  # (n², Q, B)
            basis = np.einsum("fqb,qb->fb", rows, grp["wq"][:, s:e])            # (n², B)
            vals = pixels[grp["gather"][:, s:e].T].reshape(e - s, 8 * k)        # (B, 8k)
            acc += basis @ vals.astype(np.float64)
        return acc

    workers = max(1, min(available_cores(), len(jobs)))
    # every worker sums its own share of the blocks; the shares are added in a fixed order
    total = sum(map_threads(run, [jobs[i::workers] for i in range(workers)], workers))
    return total.reshape(nb * nb, 8, k).transpose(1, 0, 2)


def _combine(quad: _GridQuadrature, x: np.ndarray, frames: list[np.ndarray], n_bands: int,
             n_channels: int = 3) -> np.ndarray:
    """Σ_f D(frame_f) Σ_g D(G_g) X_g[:, f-th channel group] → (n², 3)."""
    gblocks = [sh_rotation_blocks(gm, n_bands) for gm in quad.G]
    total = np.zeros((n_bands * n_bands, n_channels))
    for fi, frame in enumerate(frames):
        cols = slice(fi * n_channels, (fi + 1) * n_channels)
        canon = np.zeros((n_bands * n_bands, n_channels))
        for gi in range(8):
            canon += _apply_blocks(gblocks[gi], x[gi][:, cols])
        total += _apply_blocks(sh_rotation_blocks(frame, n_bands), canon)
    return total
