"""A UV atlas as a bake's sample points: :class:`Atlas`, the texels' sample points, their albedo,
the bilinear gather basis, and the atlas image of per-row values.

The points (:func:`texel_points`). A covered texel's sample is the point of its triangle
nearest to the texel centre (:mod:`.raster`). Two things then keep its rays honest, as
production lightmappers do:

1. **Into its own triangle.** A sample on or near a triangle's edge — every texel a chart's
   border cuts, every sample clamped onto the triangle — lies on the plane of whatever meets
   that edge (a wall standing on a floor): its rays would start on that plane and half of them
   pass through it. The sample moves towards the triangle's incentre until it is at least
   δ = min(ε, r/2) from every edge (ε the bake's ray offset, r the inradius).
2. **Out of nearby geometry** (the "unocclude" pass of Godot's lightmapper, re-derived here):
   from the sample (lifted by ε along its face's normal) 8 short rays run in the face's
   plane, one texel's world size long. A ray that meets the *back* of a triangle says the
   sample sits behind or inside geometry (a texel of a floor half under a wall, a ground
   texel inside a rock): the sample moves to just in front of the nearest such hit, where the
   surface it stands for really sees. Rays that meet fronts change nothing.

Each point's normal is the interpolated vertex normal at its sample (the shading normal the
renderer uses there), its albedo the mesh's texture at the sample's own UV or the vertex
albedo interpolated (:func:`texel_albedo`).

The gather basis (:class:`TexelGather`): a hit at (triangle, u, v) reads the four texels
around its atlas UV with bilinear weights, through the dilated texel → row map; a tap on a
texel that reads nothing (beyond the gutter) gets weight 0 and the others are renormalised.
:func:`bilinear_taps` is the one place that rule lives: the renderer's lookup of the atlas
image (:func:`atlas_image`) uses it too, so an image shows exactly what a bounce reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .raster import GUTTER, row_map, rasterise, texel_coords

#: Tangent rays per sample of the "out of nearby geometry" pass (point 2 above).
PROBE_DIRECTIONS = 8


@dataclass
class Atlas:
    """A rasterised N×N atlas of a mesh.

    size : N. corner_uv : (F, 3, 2) float64 atlas UVs per face corner (v up). texel_rows :
    (N, N) int32, the row each texel reads (−1: none; gutters read their nearest covered
    texel's). coverage : (N, N) bool, texels with a row of their own. texel_of_row,
    face_of_row : (P,) int64, each row's texel (flat index) and triangle; bary_of_row : (P, 3)
    float64, its sample's barycentrics on that triangle. charts : UV charts (0 when unknown).
    source : ``"mesh"`` (the mesh's own UVs) or ``"xatlas"``. note : why the mesh's UVs were
    not used, when they were not (one line), else None.
    """

    size: int
    corner_uv: np.ndarray
    texel_rows: np.ndarray
    coverage: np.ndarray
    texel_of_row: np.ndarray
    face_of_row: np.ndarray
    bary_of_row: np.ndarray
    charts: int = 0
    source: str = "mesh"
    note: str | None = None

    @property
    def n_texels(self) -> int:
        """Rows: covered texels (P)."""
        return int(self.texel_of_row.shape[0])

    @classmethod
    def from_uvs(cls, corner_uv: np.ndarray, size: int, usable=None, *, charts: int = 0,
                 source: str = "mesh", note: str | None = None,
                 gutter: int = GUTTER, progress=None) -> "Atlas":
        """Rasterise ``corner_uv`` (F, 3, 2) into an N×N atlas (:mod:`.raster`); ``usable``
        (F,) bool: faces that may own texels (default all); progress : ``update(0)`` per
        batch of the rasteriser.

        The UVs are rounded to float32 first — what a transport file stores — so that
        rasterising the stored UVs again (:meth:`of_transport`) finds the very same texels and
        samples."""
        cuv = np.asarray(corner_uv, dtype=np.float32).astype(np.float64)
        face, bary, _ = rasterise(cuv, size, usable, progress=progress)
        rows, coverage, texel_of_row = row_map(face, gutter)
        return cls(int(size), cuv, rows, coverage,
                   texel_of_row, face.reshape(-1)[texel_of_row],
                   bary.reshape(-1, 3)[texel_of_row], charts, source, note)

    @classmethod
    def of_transport(cls, transport, mesh) -> "Atlas":
        """The atlas of a per-texel transport file, its samples found again by rasterising
        its stored UVs (the bake rasterised the same float32 UVs: the same texels, rows and
        samples). Raises ValueError when the file's texels are not those of its UVs."""
        arrays = transport.arrays
        cuv = np.asarray(arrays["atlas_uv"], dtype=np.float64)
        from .uvs import faces_with_area

        usable = faces_with_area(mesh.vertices, mesh.faces)
        atlas = cls.from_uvs(cuv, int(np.asarray(arrays["texel_rows"]).shape[0]), usable,
                             charts=int(transport.meta.get("atlas_charts", 0) or 0),
                             source=str(transport.meta.get("atlas_source", "mesh")))
        if not np.array_equal(atlas.coverage, np.asarray(arrays["coverage"]) > 0):
            raise ValueError("the file's coverage is not that of its atlas UVs")
        return atlas

    def texels_per_unit(self, vertices, faces) -> float:
        """Median over the covered area of texels per world unit of length (texel density)."""
        from .uvs import face_areas, uv_areas

        a3 = face_areas(vertices, faces)
        auv = np.abs(uv_areas(self.corner_uv)) * self.size ** 2
        ok = (a3 > 0) & (auv > 0)
        if not ok.any():
            return 0.0
        density = np.sqrt(auv[ok] / a3[ok])
        order = np.argsort(density)
        cum = np.cumsum(a3[ok][order])
        return float(density[order][np.searchsorted(cum, 0.5 * cum[-1])])


# --------------------------------------------------------------------------- sample points

def _incentres(tri: np.ndarray):
    """Incentres (K, 3) and inradii (K,) of triangles (K, 3, 3)."""
    a = np.linalg.norm(tri[:, 1] - tri[:, 2], axis=1)
    b = np.linalg.norm(tri[:, 2] - tri[:, 0], axis=1)
    c = np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)
    per = np.maximum(a + b + c, 1e-300)
    inc = (a[:, None] * tri[:, 0] + b[:, None] * tri[:, 1] + c[:, None] * tri[:, 2]) / per[:, None]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return inc, 2.0 * area / per


def triangle_tables(tri: np.ndarray):
    """What :func:`into_triangle` needs of triangles (K, 3, 3) besides the points: (incentres
    (K, 3), inradii (K,), heights (K, 3) — from each corner to the opposite edge)."""
    inc, r = _incentres(tri)
    lengths = np.stack([np.linalg.norm(tri[:, 1] - tri[:, 2], axis=1),
                        np.linalg.norm(tri[:, 2] - tri[:, 0], axis=1),
                        np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)], axis=1)
    area2 = 2.0 * (0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                        axis=1))
    return inc, r, area2[:, None] / np.maximum(lengths, 1e-300)


def into_triangle(tri: np.ndarray, bary: np.ndarray, delta: float, tables=None) -> np.ndarray:
    """Points (K, 3) of triangles (K, 3, 3) at ``bary`` (K, 3), moved towards the incentre until
    at least min(δ, r/2) from every edge (r the inradius; a point already that far stays).
    tables : :func:`triangle_tables` of ``tri`` when already known (the same numbers)."""
    p = np.einsum("kj,kjc->kc", bary, tri)
    inc, r, heights = triangle_tables(tri) if tables is None else tables
    # Distance of the point to edge i (opposite corner i) is bary_i × the height from corner i.
    d = np.clip(bary, 0.0, 1.0) * heights                         # (K, 3) distances to edges
    want = np.minimum(delta, 0.5 * r)[:, None]
    # Along p → incentre every edge distance goes linearly from d_i to r.
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d < want, (want - d) / np.maximum(r[:, None] - d, 1e-300), 0.0)
    t = np.clip(t.max(axis=1), 0.0, 1.0)
    return p + t[:, None] * (inc - p)


def _face_frames(vertices, faces, normals):
    """Unit front normals (F, 3) (:func:`prt_cli.meshio.topology.front_normals`: turned to
    the vertex normals' side) and a unit tangent (F, 3) along each triangle's first edge."""
    from ..meshio.topology import front_normals

    v, f = vertices, faces
    geo = front_normals(v, f, normals)
    geo /= np.maximum(np.linalg.norm(geo, axis=1, keepdims=True), 1e-300)
    t = v[f[:, 1]] - v[f[:, 0]]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    return geo, t


#: Rows per block of :func:`texel_points`: the blocks run on the bake's threads (numpy and
#: Embree release the GIL), and every row's arithmetic is its own, element-wise, so the
#: points are the same bytes whatever the blocks and threads (a block of 2¹⁴ rows keeps its
#: tangent rays, ~1.5 MB, in cache and two threads busy on 20 k texels).
POINT_BLOCK_ROWS = 1 << 14


def texel_points(atlas: Atlas, mesh, epsilon: float, caster=None, threads=None):
    """The atlas's covered texels as :class:`~prt_cli.transport.SamplePoints` (module
    docstring): into their triangles by δ = min(ε, r/2), out of nearby geometry by tangent
    rays, normals interpolated. epsilon : the bake's ray offset (world units); caster : a
    :class:`~prt_cli.raycast.RayCaster` of the mesh (default: one built here); threads : how
    many blocks of :data:`POINT_BLOCK_ROWS` rows run at once (default every core).

    What depends on a triangle only (its incentre, heights, tangent frame and probe
    directions) is computed once per face and gathered per row: the same numbers as per row,
    with a texel-dense face's arithmetic done once instead of once a texel."""
    from ..parallel import map_threads
    from ..raycast import RayCaster
    from ..transport.points import SamplePoints
    from .uvs import face_areas, uv_areas

    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    vn = np.asarray(mesh.normals, dtype=np.float64)
    n_rows = atlas.n_texels
    positions, normals = np.empty((n_rows, 3)), np.empty((n_rows, 3))
    if n_rows == 0:
        return SamplePoints(positions, normals, "texels")
    # per face: only the faces that own texels
    used, face_of_row = np.unique(atlas.face_of_row, return_inverse=True)
    tri = v[f[used]]
    inc, r, heights = triangle_tables(tri)
    front, tangent = _face_frames(v, f, vn)
    probes = _ProbeRays(front[used], tangent[used])
    # the world length of one texel on each face: how far the tangent rays look
    reach = np.sqrt(face_areas(v, f[used]) / np.maximum(
        np.abs(uv_areas(atlas.corner_uv[used])) * atlas.size ** 2, 1e-300))
    own = caster is None
    caster = RayCaster(v, f, threads=1) if own else caster

    def block(start: int) -> None:
        rows = slice(start, min(start + POINT_BLOCK_ROWS, n_rows))
        face, bary = face_of_row[rows], atlas.bary_of_row[rows]
        pos = into_triangle(tri[face], bary, epsilon, (inc[face], r[face], heights[face]))
        n = np.einsum("kj,kjc->kc", bary, vn[f[used[face]]])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        normals[rows] = np.where(length > 1e-12, n / np.maximum(length, 1e-300),
                                 probes.front[face])
        positions[rows] = _unocclude(pos, face, probes, front, reach[face], epsilon, caster)

    try:
        map_threads(block, range(0, n_rows, POINT_BLOCK_ROWS), threads)
    finally:
        if own:
            caster.close()
    return SamplePoints(positions, normals, "texels")


class _ProbeRays:
    """The tangent rays of point 2 of the module docstring, per face: front normals (F', 3)
    and PROBE_DIRECTIONS directions in each face's plane, (F', k, 3) float64 and float32."""

    def __init__(self, front, tangent):
        self.front = front
        k = PROBE_DIRECTIONS
        ang = 2.0 * np.pi * np.arange(k) / k
        bitangent = np.cross(front, tangent)
        self.dirs = (np.cos(ang)[None, :, None] * tangent[:, None, :]
                     + np.sin(ang)[None, :, None] * bitangent[:, None, :])     # (F', k, 3)
        self.dirs32 = self.dirs.astype(np.float32)


def _unocclude(pos, face, probes, front, reach, epsilon, caster):
    """Point 2 of the module docstring: move samples that tangent rays find behind a back
    face. pos (K, 3), face (K,) their triangles (rows of ``probes``), front (F, 3) every face's
    front normal, reach (K,) how far the rays look (world units)."""
    from ..transport.diffuse import repeat_rows       # here: importing atlas stays light

    k = PROBE_DIRECTIONS
    origin = pos + epsilon * probes.front[face]
    hits = caster.intersect(repeat_rows(origin, k), probes.dirs32[face].reshape(-1, 3),
                            np.repeat(reach, k))
    # Only the rays that hit something can have met a back (most miss: no work for them).
    hit = np.flatnonzero(hits.prim >= 0)
    if hit.size == 0:
        return pos
    row, j = np.divmod(hit, k)
    hit_front = front[hits.prim[hit]]
    dirs = probes.dirs[face[row], j]
    back = np.einsum("pc,pc->p", hit_front, dirs) > 0.0
    t = np.full(pos.shape[0] * k, np.inf)
    t[hit[back]] = hits.t[hit[back]].astype(np.float64)
    t = t.reshape(-1, k)
    best = np.argmin(t, axis=1)
    moved = np.isfinite(t[np.arange(t.shape[0]), best])
    if not moved.any():
        return pos
    i = np.flatnonzero(moved)
    j = best[i]
    d = probes.dirs[face[i], j]
    where = origin[i] + t[i, j, None] * d
    out = pos.copy()
    out[i] = where + epsilon * front[hits.prim[i * k + j]]
    return out


def texel_albedo(atlas: Atlas, mesh) -> np.ndarray:
    """(P, 3) float64 linear albedo at each row's sample: the mesh's texture at the sample's
    own UV when it has one, else the vertex albedo interpolated."""
    f = np.asarray(mesh.faces)[atlas.face_of_row]
    bary = atlas.bary_of_row
    tex, cuv = getattr(mesh, "texture", None), getattr(mesh, "corner_uv", None)
    if tex is not None and cuv is not None:
        from ..texture import sample_uv

        uv = np.einsum("kj,kjc->kc", bary, np.asarray(cuv, np.float64)[atlas.face_of_row])
        return np.clip(sample_uv(np.asarray(tex, np.float32)[:, :, :3], uv), 0.0, 1.0
                       ).astype(np.float64)
    return np.einsum("kj,kjc->kc", bary, np.asarray(mesh.vertex_albedo, np.float64)[f])


# --------------------------------------------------------------------------- lookups

def bilinear_taps(corner_uv: np.ndarray, texel_rows: np.ndarray, prim: np.ndarray,
                  u: np.ndarray, v: np.ndarray):
    """The rows a hit reads and their weights: (rows (K, 4) int32, weights (K, 4) float64).

    corner_uv : (F, 3, 2) atlas UVs; texel_rows : (N, N) int32; prim, u, v : (K,) hits
    (Embree's barycentrics). The hit's atlas UV is interpolated from its triangle's corners;
    the four texels around it weigh bilinearly (texel centres at (i + ½, j + ½), edges
    clamped); taps on texels that read nothing weigh 0 and the rest are renormalised (a hit
    with no tap at all reads nothing: weights 0).
    """
    n = texel_rows.shape[0]
    uf = u.astype(np.float64)
    vf = v.astype(np.float64)
    c = corner_uv[prim]                                              # (K, 3, 2)
    uv = c[:, 0] * (1.0 - uf - vf)[:, None] + c[:, 1] * uf[:, None] + c[:, 2] * vf[:, None]
    xy = texel_coords(uv, n) - 0.5
    x0 = np.floor(xy[:, 0])
    y0 = np.floor(xy[:, 1])
    fx, fy = xy[:, 0] - x0, xy[:, 1] - y0
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    xs = np.clip(np.stack([x0, x0 + 1, x0, x0 + 1], axis=1), 0, n - 1)
    ys = np.clip(np.stack([y0, y0, y0 + 1, y0 + 1], axis=1), 0, n - 1)
    w = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    rows = texel_rows[ys, xs]
    w = np.where(rows >= 0, w, 0.0)
    total = w.sum(axis=1, keepdims=True)
    w = np.divide(w, total, out=np.zeros_like(w), where=total > 0)
    return np.maximum(rows, 0).astype(np.int32), w


class TexelGather:
    """The per-texel gather basis (:mod:`prt_cli.transport.points`): a hit reads the four
    texels around its atlas UV, bilinearly (:func:`bilinear_taps`).

    corner_uv : (F, 3, 2) atlas UVs; texel_rows : (N, N) int32; n_rows : P."""

    def __init__(self, corner_uv, texel_rows, n_rows: int):
        self.corner_uv = np.ascontiguousarray(corner_uv, dtype=np.float64)
        self.texel_rows = np.ascontiguousarray(texel_rows, dtype=np.int32)
        self.n_columns = int(n_rows)

    @classmethod
    def of(cls, atlas: Atlas) -> "TexelGather":
        return cls(atlas.corner_uv, atlas.texel_rows, atlas.n_texels)

    def lookup(self, prim, u, v):
        return bilinear_taps(self.corner_uv, self.texel_rows, prim, u, v)

    def key_arrays(self) -> tuple:
        return (self.corner_uv, self.texel_rows)


def atlas_image(row_values: np.ndarray, texel_rows: np.ndarray) -> np.ndarray:
    """Per-row values (P, C) as the N×N atlas image (N, N, C) of the same dtype: every texel
    shows the row it reads (gutters their nearest covered texel's), 0 where it reads none."""
    vals = np.asarray(row_values)
    rows = np.asarray(texel_rows)
    out = np.zeros(rows.shape + vals.shape[1:], dtype=vals.dtype)
    got = rows >= 0
    out[got] = vals[rows[got]]
    return out
