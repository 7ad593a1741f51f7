"""Conservative rasterisation of a UV atlas: which triangle each texel belongs to, where on it
its sample lies, and the dilated map from texels to transport rows.

Texel (i, j) of an N×N atlas is column i, row j, row 0 at the top, and covers
[i, i+1] × [j, j+1] in texel coordinates x = u·N, y = (1 − v)·N (v up, as OBJ and prt's
textures: :func:`prt_cli.texture.sample_uv`); its centre is (i + ½, j + ½).

A texel **belongs** to the triangle that covers its centre; failing that (conservative
rasterisation, so that no texel a triangle touches is left empty and bilinear lookups inside a
triangle never read an empty texel) to the nearest, in UV space, of the triangles that cover
part of its square (exact triangle–square overlap, by separating axes). Ties go to the lower
face index. The texel's **sample** is the point of its triangle nearest to the texel centre —
the centre itself when covered, else clamped onto the triangle —, given as barycentrics.

Covered texels become the transport rows in raster order (row-major texel index), so a row
is a function of the atlas alone. The **gutter**: texels within :data:`GUTTER` texels of a
covered one (Euclidean) read the row of the nearest covered texel, so bilinear filtering and
mip levels never fetch an empty texel near a chart's edge; farther texels read nothing (−1).
"""

from __future__ import annotations

import numpy as np

#: Texels of dilation around the covered texels: 2 suffices for a bilinear lookup anywhere on a
#: triangle (its taps are within 1 texel of a covered texel); 4 keeps two mip levels clean.
GUTTER = 4

#: Candidate (face, texel) pairs processed at a time: bounds the rasteriser's temporaries
#: (~100 bytes a pair) at any atlas size.
PAIRS_PER_BATCH = 1 << 21


def texel_coords(uv: np.ndarray, size: int) -> np.ndarray:
    """UVs (…, 2) in prt's convention (v up) → texel coordinates (…, 2): x = u·N, y = (1 − v)·N."""
    uv = np.asarray(uv, dtype=np.float64)
    return np.stack([uv[..., 0] * size, (1.0 - uv[..., 1]) * size], axis=-1)


def _barycentric(p, a, b, c):
    """Barycentrics (K, 3) of points p (K, 2) in triangles (a, b, c) (K, 2) each; a degenerate
    triangle gives NaN."""
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ki,ki->k", v0, v0)
    d01 = np.einsum("ki,ki->k", v0, v1)
    d11 = np.einsum("ki,ki->k", v1, v1)
    d20 = np.einsum("ki,ki->k", v2, v0)
    d21 = np.einsum("ki,ki->k", v2, v1)
    den = d00 * d11 - d01 * d01
    with np.errstate(divide="ignore", invalid="ignore"):
        w1 = (d11 * d20 - d01 * d21) / den
        w2 = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - w1 - w2, w1, w2], axis=1)


def _closest_on_segment(p, a, b):
    ab = b - a
    t = np.einsum("ki,ki->k", p - a, ab) / np.maximum(np.einsum("ki,ki->k", ab, ab), 1e-300)
    t = np.clip(t, 0.0, 1.0)
    return a + t[:, None] * ab, t


def closest_point(p, a, b, c):
    """The point of each triangle (a, b, c) nearest to p (all (K, 2)): (barycentrics (K, 3),
    distance (K,)). Inside (all barycentrics ≥ 0) the point is p itself."""
    w = _barycentric(p, a, b, c)
    inside = np.all(w >= 0.0, axis=1)
    best = np.where(inside, 0.0, np.inf)
    out = np.where(inside[:, None], w, 0.0)
    k = p.shape[0]
    for (x, y), (i, j) in (((a, b), (0, 1)), ((b, c), (1, 2)), ((c, a), (2, 0))):
        q, t = _closest_on_segment(p, x, y)
        d = np.linalg.norm(p - q, axis=1)
        better = ~inside & (d < best)
        best = np.where(better, d, best)
        bary = np.zeros((k, 3))
        bary[:, i] = 1.0 - t
        bary[:, j] = t
        out = np.where(better[:, None], bary, out)
    return out, best


def _overlaps_square(centre, a, b, c, half: float) -> np.ndarray:
    """Whether each triangle (a, b, c) overlaps the axis-aligned square of half-side ``half``
    about ``centre`` (all (K, 2)): the separating-axis test on the triangle's edge normals (the
    square's own axes are the bounding-box test the candidates already passed)."""
    ok = np.ones(centre.shape[0], dtype=bool)
    # Orientation of each triangle, so that the edge normals point outwards.
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    sign = np.where(area2 < 0, -1.0, 1.0)
    for x, y in ((a, b), (b, c), (c, a)):
        e = y - x
        n = np.stack([e[:, 1], -e[:, 0]], axis=1) * sign[:, None]     # outward for CCW
        reach = half * (np.abs(n[:, 0]) + np.abs(n[:, 1]))
        ok &= np.einsum("ki,ki->k", n, centre - x) <= reach
    return ok


def candidate_texels(lo: np.ndarray, counts: np.ndarray, width: np.ndarray):
    """Every (face, texel) candidate pair of faces whose texel boxes start at ``lo`` (K, 2)
    int64 and are ``width`` (K,) texels wide and ``counts`` (K,) texels in all, in batches of
    about :data:`PAIRS_PER_BATCH` pairs, faces in order (at least one face per batch): yields
    (owner (M,) index into the K faces, ix (M,), iy (M,) the texel's column and row)."""
    ends = np.cumsum(counts)
    start = 0
    while start < len(counts):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + PAIRS_PER_BATCH, side="right")), start + 1)
        sel = np.arange(start, stop)
        c = counts[sel]
        owner = np.repeat(sel, c)
        local = np.arange(owner.size) - np.repeat(np.cumsum(c) - c, c)
        wide = np.maximum(width[owner], 1)
        yield owner, lo[owner, 0] + local % wide, lo[owner, 1] + local // wide
        start = stop


def rasterise(corner_uv: np.ndarray, size: int, usable: np.ndarray | None = None,
              progress=None):
    """Each texel's triangle and sample: (face (N, N) int64, −1 where none; barycentrics
    (N, N, 3) float64 of the sample on that face; covered_centre (N, N) bool, the centre is
    inside the face).

    corner_uv : (F, 3, 2) UVs in [0, 1] (v up); usable : (F,) bool, faces that may own texels
    (degenerate ones may not), default all; progress : ``update(0)`` after each batch.
    """
    n = int(size)
    tc = texel_coords(corner_uv, n)                                   # (F, 3, 2)
    nf = tc.shape[0]
    faces = np.arange(nf) if usable is None else np.flatnonzero(usable)
    lo = np.clip(np.floor(tc[faces].min(axis=1)).astype(np.int64), 0, n - 1)
    hi = np.clip(np.ceil(tc[faces].max(axis=1)).astype(np.int64) - 1, 0, n - 1)
    hi = np.maximum(hi, lo)
    w = hi[:, 0] - lo[:, 0] + 1
    h = hi[:, 1] - lo[:, 1] + 1
    counts = w * h
    best_d = np.full(n * n, np.inf)
    best_f = np.full(n * n, -1, dtype=np.int64)
    best_w = np.zeros((n * n, 3))
    for owner, ix, iy in candidate_texels(lo, counts, w):               # owner: into faces
        centre = np.stack([ix + 0.5, iy + 0.5], axis=1)
        f = faces[owner]
        a, b, cc = tc[f, 0], tc[f, 1], tc[f, 2]
        keep = _overlaps_square(centre, a, b, cc, 0.5)
        f, ix, iy, centre = f[keep], ix[keep], iy[keep], centre[keep]
        bary, dist = closest_point(centre, a[keep], b[keep], cc[keep])
        texel = iy * n + ix
        # The nearest face per texel, ties to the lower face index (faces arrive in order,
        # and a stable sort by distance keeps that order among equals).
        order = np.lexsort((f, dist, texel))
        texel, f, dist, bary = texel[order], f[order], dist[order], bary[order]
        first = np.ones(texel.size, dtype=bool)
        first[1:] = texel[1:] != texel[:-1]
        texel, f, dist, bary = texel[first], f[first], dist[first], bary[first]
        better = (dist < best_d[texel]) | ((dist == best_d[texel]) & (f < best_f[texel]))
        t = texel[better]
        best_d[t], best_f[t], best_w[t] = dist[better], f[better], bary[better]
        if progress is not None:
            progress.update(0)
    return (best_f.reshape(n, n), best_w.reshape(n, n, 3),
            (best_d == 0.0).reshape(n, n))


def row_map(face: np.ndarray, gutter: int = GUTTER):
    """The texel → row map of a rasterised atlas.

    face : (N, N) from :func:`rasterise`. Returns (texel_rows (N, N) int32: the row each texel
    reads — its own for a covered texel, numbered in raster order, the nearest covered
    texel's within ``gutter`` texels, −1 beyond; coverage (N, N) bool; texel_of_row (P,)
    int64, the flat index of each row's own texel).
    """
    from scipy import ndimage

    covered = face >= 0
    texel_of_row = np.flatnonzero(covered.reshape(-1))
    own = np.full(face.size, -1, dtype=np.int64)
    own[texel_of_row] = np.arange(texel_of_row.size)
    rows = own.reshape(face.shape)
    if texel_of_row.size and gutter > 0:
        dist, (iy, ix) = ndimage.distance_transform_edt(~covered, return_indices=True)
        near = rows[iy, ix]
        rows = np.where(covered, rows, np.where(dist <= gutter, near, -1))
    return rows.astype(np.int32), covered, texel_of_row
