"""What a bake's rows are: its sample points, and the gather basis that reads them back.

A bake estimates transport at P **sample points**. Each has a position — where its rays start,
before the offset ε along its normal (:meth:`.kernel.BakeSettings.ray_offset`) — and a unit
normal, about which its hemisphere is sampled. The mesh that the rays are traced against (its
vertices, faces and vertex normals: the Embree scene) is separate from the points: the points
of a per-vertex bake are the mesh's vertices (:meth:`SamplePoints.of_vertices`), those of a
per-texel bake the texels of a UV atlas (:mod:`prt_cli.atlas`). Row p of every per-point
field of a bake is point p, and every random number the bake draws is a function of
(seed, p) (:mod:`.kernel`, point 1), whatever the points are.

Interreflection needs the reverse map: a ray from one point reaches the mesh at a closest hit
(triangle, u, v), and the transport arriving there is what the rows nearest that hit hold. A
**gather basis** says which rows and with what weights:

    lookup(prim, u, v) -> (columns (K, m) int, weights (K, m) float64)

for K hits, m rows each (weights ≥ 0, summing to 1 over a hit's m rows, or 0 where the hit
reads nothing); ``n_columns`` is the number of rows it reads from (P), and ``key_arrays()``
the arrays its answers depend on beyond the mesh (for the cache key of a Dask worker's
scene). The per-vertex basis (:class:`VertexGather`) is the hit triangle's three vertices with
the barycentric weights (1 − u − v, u, v) — the value a Gouraud-shaded renderer shows at the
hit; the per-texel one reads the four texels around the hit's atlas UV, bilinearly
(:class:`prt_cli.atlas.TexelGather`). A basis whose columns go beyond P (say the rows of a
second set of points baked with negated normals, for the backs of surfaces) needs nothing else
of the kernel: the gather matrix is (P × n_columns) and the bounce multiplies it by that many
rows of ρ ⊙ T^k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class SamplePoints:
    """The P points a bake estimates transport at.

    positions : (P, 3) float64, world units — where each point's rays start before the offset
    ε along its normal. normals : (P, 3) float64, unit — the pole of its hemisphere. what :
    what the points are, for messages ("vertices", "texels").
    """

    positions: np.ndarray
    normals: np.ndarray
    what: str = "vertices"

    def __post_init__(self):
        pos = np.ascontiguousarray(self.positions, dtype=np.float64)
        nrm = np.ascontiguousarray(self.normals, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3 or nrm.shape != pos.shape:
            raise ValueError(f"sample points need positions and normals of one shape (P, 3), "
                             f"got {pos.shape} and {nrm.shape}")
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "normals", nrm)

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @classmethod
    def of_vertices(cls, vertices, normals) -> "SamplePoints":
        """The points of a per-vertex bake: the vertices themselves (arrays shared when they
        are already contiguous float64)."""
        return cls(vertices, normals, "vertices")


def vertex_points(vertices, faces, normals, delta: float) -> SamplePoints:
    """The points of a per-vertex bake: each vertex, moved off the planes of what meets it
    when it lies on an open or a shared edge.

    A vertex on a boundary edge (used by one triangle) or a non-manifold one (three or more) is
    where a surface stops or meets another — a floor's edge under a wall, a wall's foot on the
    floor. Such a vertex lies *on the neighbouring surface's plane*, and rays leaving it
    towards that surface start on it: half of them pass through (every inner corner of a room
    bakes as a bright line). It moves by min(δ, ¼ |d|) along d, the direction from the vertex
    to the mean of its triangles' centroids projected into its tangent plane — into its own
    faces, away from the edge. Every other vertex (the whole of a closed mesh) stays where it
    is. vertices (V, 3), faces (F, 3), normals (V, 3) unit; delta : δ, world units (the bake's
    ray offset ε: the same distance that lifts origins off their own surface).
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = np.ascontiguousarray(normals, dtype=np.float64)
    nv = v.shape[0]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    key = edges[:, 0] * nv + edges[:, 1]
    uniq, count = np.unique(key, return_counts=True)
    odd = uniq[count != 2]
    if odd.size == 0:
        return SamplePoints.of_vertices(v, n)
    on_edge = np.zeros(nv, dtype=bool)
    on_edge[odd // nv] = True
    on_edge[odd % nv] = True
    centroid = v[f].mean(axis=1)
    corner = f.reshape(-1)
    sums = np.zeros((nv, 3))
    for k in range(3):
        sums[:, k] = np.bincount(corner, weights=np.repeat(centroid[:, k], 3), minlength=nv)
    cnt = np.bincount(corner, minlength=nv)
    idx = np.flatnonzero(on_edge & (cnt > 0))
    d = sums[idx] / cnt[idx, None] - v[idx]
    d -= np.einsum("ik,ik->i", d, n[idx])[:, None] * n[idx]
    length = np.linalg.norm(d, axis=1)
    step = np.minimum(float(delta), 0.25 * length)
    ok = length > 0
    positions = v.copy()
    positions[idx[ok]] += (step[ok] / length[ok])[:, None] * d[ok]
    return SamplePoints(positions, n, "vertices")


class VertexGather:
    """The per-vertex gather basis: a hit reads the hit triangle's three vertices with its
    barycentric weights (1 − u − v, u, v).

    faces : (F, 3) int, the mesh's; n_vertices : V (the columns).
    """

    def __init__(self, faces, n_vertices: int):
        self.faces32 = np.ascontiguousarray(faces, dtype=np.int32)
        self.n_columns = int(n_vertices)

    def lookup(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray):
        """(columns (K, 3) int32, weights (K, 3) float64) of hits on triangles ``prim`` (K,)
        at Embree's barycentrics u, v (K,) float32."""
        u = u.astype(np.float64)
        v = v.astype(np.float64)
        w = np.empty((prim.shape[0], 3))
        w[:, 0] = 1.0 - u - v
        w[:, 1] = u
        w[:, 2] = v
        return self.faces32[prim], w

    def key_arrays(self) -> tuple:
        """Nothing beyond the mesh: the faces are already part of the scene's key."""
        return ()
