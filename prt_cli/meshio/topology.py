"""How a mesh's triangles meet: which vertices share a position, open edges, winding that
disagrees across an edge, and a consistent re-winding for the normals a file does not give.

:func:`position_groups` is the one grouping of equal positions: a file that repeats a vertex
at a seam still has its triangles meet there (:func:`welded`), and ``--weld`` bakes each
position once (:mod:`.welding`); a loaded :class:`~.mesh.Mesh` makes it once and keeps it.

Which side of a surface is its front is decided by its vertex normals (conventions §12).
Where a file gives none, prt computes them from the winding (area-weighted face normals,
counter-clockwise seen from the front), so a mesh whose neighbouring faces are wound in
opposite directions gets normals that point both ways — dark patches where they cancel, and
backs taken for fronts. :func:`edge_counts` finds such edges (an edge used by two faces in
the same direction) and the open ones (used by one face: the mesh has a boundary, and
so backs a camera can see); :func:`consistent_faces` re-winds the faces so that every
connected piece agrees with itself (trimesh's repair: a breadth-first walk over the faces'
neighbours) and, for a closed piece, faces outwards.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def front_normals(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Each triangle's flat normal (F, 3) float64 (its length twice the area), turned to the
    side its vertex normals point to: which side of a triangle is its front (conventions
    §12). The flat normal, not the interpolated one, decides — on a closed mesh every ray from
    outside meets a triangle's front, whereas interpolated normals tilt away from the facet
    where curvature is high — and the vertex normals orient it, so --flip-normals and meshes
    wound clockwise keep their fronts where their normals say."""
    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    side = np.einsum("fk,fk->f", geo, np.asarray(normals, dtype=np.float64)[f].sum(axis=1))
    return geo * np.where(side < 0, -1.0, 1.0)[:, None]


class EdgeCounts(NamedTuple):
    """boundary : edges used by one face; inconsistent : edges whose two faces run along
    them in the same direction (one of the two is wound against the other); non_manifold :
    edges used by more than two faces."""

    boundary: int
    inconsistent: int
    non_manifold: int


class PositionGroups(NamedTuple):
    """Vertices grouped by equal positions: ``inverse`` (V,) int64, each vertex's group,
    numbered in the order the groups first appear in the file; ``first`` (G,) int64, each
    group's lowest vertex index (ascending, so ``first[g]`` is where group g first appears)."""

    inverse: np.ndarray
    first: np.ndarray

    @property
    def count(self) -> int:
        """G, the distinct positions."""
        return int(self.first.shape[0])


def position_groups(vertices: np.ndarray) -> PositionGroups:
    """:class:`PositionGroups` of ``vertices`` (V, 3): equal when every coordinate compares
    equal in float64 (as the copies a file writes at its seams are). The one grouping of
    positions prt makes: :func:`welded` (edges, winding) and the weld of
    :mod:`.welding` are both built on it."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if not len(v):
        return PositionGroups(np.zeros(0, np.int64), np.zeros(0, np.int64))
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))          # equal positions side by side
    s = v[order]
    new = np.ones(len(v), dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    # lexsort is stable: the first row of each run is its group's lowest index
    run_first = order[new]
    by_appearance = np.argsort(run_first, kind="stable")
    rank = np.empty_like(by_appearance)
    rank[by_appearance] = np.arange(by_appearance.size)
    inverse = np.empty(len(v), dtype=np.int64)
    inverse[order] = rank[np.cumsum(new) - 1]
    return PositionGroups(inverse, run_first[by_appearance].astype(np.int64))


def welded(vertices: np.ndarray, faces: np.ndarray,
           groups: PositionGroups | None = None) -> np.ndarray:
    """``faces`` (F, 3) with every vertex replaced by the first vertex at the same position:
    a file that repeats a vertex at a hard edge or a UV seam (most PLY, STL and glTF files)
    still has its triangles meet there. ``groups``: the vertices' :func:`position_groups`,
    when the caller has them already."""
    g = position_groups(vertices) if groups is None else groups
    return g.first[g.inverse][np.asarray(faces, dtype=np.int64)]


def _edges(w: np.ndarray):
    """The welded faces' edges sorted by their undirected key: (key, face, forward, starts,
    uses) — each edge's key lo·N + hi, its face, whether the face runs along it lo → hi, the
    first row of every distinct edge and how many faces use it."""
    f = w.shape[0]
    a = w.reshape(-1)
    b = w[:, [1, 2, 0]].reshape(-1)
    face = np.repeat(np.arange(f), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keep = lo != hi                                 # a repeated vertex names no edge
    key = lo[keep] * (int(w.max(initial=0)) + 1) + hi[keep]
    order = np.argsort(key, kind="stable")
    key, face, forward = key[order], face[keep][order], (a < b)[keep][order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]]) if key.size else key[:0]
    uses = np.diff(np.r_[starts, key.size])
    return key, face, forward, starts, uses


def edge_counts(vertices: np.ndarray, faces: np.ndarray,
                groups: PositionGroups | None = None) -> EdgeCounts:
    """:class:`EdgeCounts` of triangles ``faces`` (F, 3) int over ``vertices`` (V, 3),
    vertices at the same position welded (:func:`welded`, ``groups`` as there); degenerate
    triangles included (a zero-area triangle still closes the edges it names)."""
    _, _, forward, starts, uses = _edges(welded(vertices, faces, groups))
    ups = np.add.reduceat(forward.astype(np.int64), starts) if starts.size else uses
    pairs = uses == 2
    return EdgeCounts(int(np.count_nonzero(uses == 1)),
                      int(np.count_nonzero(pairs & (ups != 1))),
                      int(np.count_nonzero(uses > 2)))


def consistent_faces(vertices: np.ndarray, faces: np.ndarray,
                     groups: PositionGroups | None = None) -> np.ndarray:
    """``faces`` (F, 3) re-wound so that neighbours agree, (F, 3) int64 in the same order
    (each row the same triangle, its last two corners perhaps swapped); a closed piece is then
    turned to face outwards (its signed volume positive). Vertices are untouched; ``groups``
    as in :func:`welded`.

    Faces are neighbours across an edge that exactly two of them use (welded positions). Each
    connected piece keeps the winding of its first face; every other face is turned or not by
    the parity of disagreeing edges on its path to it in a breadth-first tree (scipy), found
    for all faces at once by pointer jumping.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = f.shape[0]
    w = welded(v, f, groups)
    _, face, forward, starts, uses = _edges(w)
    pair = starts[uses == 2]
    f1, f2 = face[pair], face[pair + 1]
    disagree = (forward[pair] == forward[pair + 1]).astype(np.int8)   # one of them must turn
    graph = sp.coo_matrix((np.r_[disagree, disagree] + 1, (np.r_[f1, f2], np.r_[f2, f1])),
                          shape=(n, n)).tocsr()
    n_pieces, piece = connected_components(graph, directed=False)
    # one breadth-first walk from a root joined to the first face of every piece
    roots = np.unique(piece, return_index=True)[1]
    rooted = sp.bmat([[graph, sp.csr_matrix((np.ones(n_pieces), (roots, np.zeros(n_pieces))),
                                            shape=(n, 1))],
                      [sp.csr_matrix((np.ones(n_pieces), (np.zeros(n_pieces), roots)),
                                     shape=(1, n)), None]], format="csr")
    _, pred = breadth_first_order(rooted, n, directed=False)
    parent = pred[:n].copy()
    parent[roots] = roots                      # the pieces' first faces keep their winding
    turn = np.zeros(n, dtype=np.int8)
    child = np.flatnonzero(parent != np.arange(n))
    turn[child] = np.asarray(graph[child, parent[child]]).ravel() - 1
    while np.any(parent != parent[parent]):    # parity to the piece's first face
        turn ^= turn[parent]
        parent = parent[parent]
    out = f.copy()
    t = turn.astype(bool)
    out[t, 1], out[t, 2] = f[t, 2], f[t, 1]
    # a closed piece (no edge of its faces used once or more than twice) faces outwards
    wo = w.copy()
    wo[t, 1], wo[t, 2] = w[t, 2], w[t, 1]
    volume = np.bincount(piece, weights=np.einsum("fk,fk->f", v[wo[:, 0]],
                                                  np.cross(v[wo[:, 1]], v[wo[:, 2]])),
                         minlength=n_pieces)
    open_edge = uses != 2
    opened = np.zeros(n_pieces, dtype=bool)
    opened[piece[face[starts[open_edge]]]] = True
    inside_out = (volume < 0) & ~opened
    flip = inside_out[piece]
    out[flip, 1], out[flip, 2] = out[flip, 2].copy(), out[flip, 1].copy()
    return out
