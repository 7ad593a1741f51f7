"""Neighbours among unit vectors, for the light splitter (:mod:`.split`): pairs of points
closer than a radius from a uniform grid of cells (a sort and binary searches: no k-d tree, no
scipy import on the common path), the connected components of such pairs (an array
union–find), and each query's distance to its nearest point within a radius."""

from __future__ import annotations

import math

import numpy as np

#: The 27 cell offsets of a cell's neighbourhood.
OFFSETS = np.stack(np.meshgrid(*([np.arange(-1, 2)] * 3), indexing="ij"), -1).reshape(-1, 3)


def near_pairs(points: np.ndarray, queries: np.ndarray, radius: float):
    """Yield, per cell offset, the candidate pairs (q, p) — indices into ``queries`` (Q, 3) and
    ``points`` (P, 3), unit vectors — that lie in the same or neighbouring cells of a grid of
    cubes of side ``radius``: a superset of every pair closer than ``radius``. The callers
    compute the distances and keep what they need, one offset at a time (bounded memory).

    Cells are keyed by one int64 (their integer coordinates, offset to be ≥ 0); the points
    are sorted by key once, and the points of each query's neighbour cell are the run of
    equal keys that two binary searches find.
    """
    side = max(float(radius), 1e-6)            # unit vectors: coordinates within ±1
    span = int(math.ceil(2.0 / side)) + 3
    def cells(x):
        return np.floor(x / side).astype(np.int64) + (span // 2)
    pc, qc = cells(points), cells(queries)
    key = (pc[:, 0] * span + pc[:, 1]) * span + pc[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    for off in OFFSETS:
        c = qc + off
        want = (c[:, 0] * span + c[:, 1]) * span + c[:, 2]
        lo = np.searchsorted(sorted_key, want, "left")
        hi = np.searchsorted(sorted_key, want, "right")
        counts = hi - lo
        total = int(counts.sum())
        if total == 0:
            continue
        q = np.repeat(np.arange(queries.shape[0]), counts)
        start = np.repeat(lo - (np.cumsum(counts) - counts), counts)
        yield q, order[start + np.arange(total)]


def squared_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b|² row by row, summed (dx² + dy²) + dz² (a k-d tree's order)."""
    d = a - b
    s = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
    s += d[:, 2] * d[:, 2]
    return s


def link_pairs(dirs: np.ndarray, reach: np.ndarray):
    """Every pair i < j of unit directions (N, 3) with |d_i − d_j| ≤ max(reach_i, reach_j):
    two index arrays."""
    firsts, seconds = [], []
    for i, j in near_pairs(dirs, dirs, float(reach.max())):
        keep = i < j
        i, j = i[keep], j[keep]
        dist = np.linalg.norm(dirs[i] - dirs[j], axis=1)
        keep = dist <= np.maximum(reach[i], reach[j])
        firsts.append(i[keep])
        seconds.append(j[keep])
    if not firsts:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(firsts), np.concatenate(seconds)


def components(n: int, first: np.ndarray, second: np.ndarray):
    """Connected components of the graph of n nodes and edges (first[e], second[e]):
    (count, label (n,) int64), components numbered in the order of their smallest node.

    Union–find on arrays: every round hooks each edge's larger root onto the smaller one and
    then halves paths until every node points at its root; edges inside one component are
    dropped as they appear. Roots only ever decrease, so it ends, in a few rounds.
    """
    parent = np.arange(n)
    a, b = np.asarray(first, np.int64), np.asarray(second, np.int64)
    while a.size:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            break
        a, b, ra, rb = a[differ], b[differ], ra[differ], rb[differ]
        np.minimum.at(parent, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
    # every node points at its root, the smallest node of its component: number the roots
    is_root = parent == np.arange(n)
    label = np.cumsum(is_root)[parent] - 1
    return int(is_root.sum()), label.astype(np.int64)


def nearest_distance(points: np.ndarray, queries: np.ndarray, radius: float) -> np.ndarray:
    """Distance from each query (Q, 3) to its nearest point (P, 3) where that is within
    ``radius``, else inf: (Q,) float64, √ of the smallest squared distance (a k-d tree's)."""
    best = np.full(queries.shape[0], np.inf)
    for q, p in near_pairs(points, queries, radius):
        d2 = squared_distance(queries[q], points[p])
        # q is sorted (runs of one query): the minimum of each run in one reduceat
        starts = np.flatnonzero(np.r_[True, q[1:] != q[:-1]])
        owners = q[starts]
        best[owners] = np.minimum(best[owners], np.minimum.reduceat(d2, starts))
    return np.sqrt(best)
