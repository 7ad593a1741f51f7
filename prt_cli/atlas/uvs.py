"""Whether a mesh's own UVs can be its lightmap atlas: in [0, 1], not degenerate, not
overlapping — and, when not, why (one line).

A lightmap needs every point of the surface to own its texels: UVs that tile (outside
[0, 1]), fold a triangle to a segment (zero UV area while its 3D area is not zero) or map two
surfaces onto the same texels (mirrored or stacked charts, common in albedo UVs, which reuse
texture space on purpose) would make two places share one texel's light. Overlap is found by
rasterising coverage counts at the atlas's own resolution — how many triangles cover each
texel centre (strictly inside, so that triangles sharing an edge do not count twice) — which
is exact for what the atlas will hold and vectorised over all texels at once.
"""

from __future__ import annotations

import numpy as np

from .raster import _barycentric, candidate_texels, texel_coords

#: How far outside [0, 1] a UV may lie and still count as inside (float32 files, rounding).
UV_SLACK = 1e-6

#: A face whose UV area (in texels²) is below this while its 3D area is not has no texels of
#: its own: its light would have nowhere to go.
MIN_UV_AREA_TEXELS = 1e-6


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) float64 3D triangle areas."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                axis=1)


def faces_with_area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: the triangles whose 3D area is more than 1e-12 of the largest one's — the
    faces that may own texels (a degenerate one has no surface for its light to land on)."""
    area = face_areas(vertices, faces)
    scale = float(area.max()) if area.size else 0.0
    return area > 1e-12 * max(scale, 1e-300)


def uv_areas(corner_uv: np.ndarray) -> np.ndarray:
    """(F,) float64 signed UV areas (positive counter-clockwise in (u, v))."""
    t = np.asarray(corner_uv, dtype=np.float64)
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def coverage_counts(corner_uv: np.ndarray, size: int, faces=None) -> np.ndarray:
    """(N, N) int32: how many triangles cover each texel centre strictly inside."""
    n = int(size)
    tc = texel_coords(corner_uv, n)
    sel_faces = np.arange(tc.shape[0]) if faces is None else np.asarray(faces)
    # Only texel centres inside a triangle's bounding box can be inside it.
    lo = np.clip(np.ceil(tc[sel_faces].min(axis=1) - 0.5).astype(np.int64), 0, n)
    hi = np.clip(np.floor(tc[sel_faces].max(axis=1) - 0.5).astype(np.int64), -1, n - 1)
    w = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0)
    h = np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    out = np.zeros(n * n, dtype=np.int64)
    for owner, ix, iy in candidate_texels(lo, w * h, w):
        f = sel_faces[owner]
        p = np.stack([ix + 0.5, iy + 0.5], axis=1)
        bary = _barycentric(p, tc[f, 0], tc[f, 1], tc[f, 2])
        inside = np.all(bary > 1e-12, axis=1)
        out += np.bincount((iy * n + ix)[inside], minlength=n * n)
    return out.reshape(n, n).astype(np.int32)


def uv_problem(mesh, size: int) -> str | None:
    """Why ``mesh``'s own UVs cannot be an N×N lightmap atlas (one line), or None when they can.

    mesh : anything with ``vertices``, ``faces`` and ``corner_uv`` (F, 3, 2) or None.
    """
    cuv = getattr(mesh, "corner_uv", None)
    if cuv is None:
        return "it has no UV coordinates"
    cuv = np.asarray(cuv, dtype=np.float64).reshape(-1, 3, 2)
    if not np.isfinite(cuv).all():
        return "its UVs are not all finite"
    lo, hi = float(cuv.min()), float(cuv.max())
    if lo < -UV_SLACK or hi > 1.0 + UV_SLACK:
        return f"its UVs reach outside [0, 1] ({lo:.3g} … {hi:.3g}: a tiling texture's UVs)"
    real = faces_with_area(mesh.vertices, mesh.faces)
    flat = real & (np.abs(uv_areas(cuv)) * size * size < MIN_UV_AREA_TEXELS)
    if flat.any():
        return (f"{int(flat.sum())} of its {len(cuv)} triangles have no UV area (first: face "
                f"{int(np.argmax(flat))})")
    counts = coverage_counts(cuv, size, np.flatnonzero(real))
    shared = int(np.count_nonzero(counts > 1))
    if shared:
        return (f"its UV charts overlap ({shared} of the {size}×{size} texels are covered "
                f"twice or more: mirrored or stacked charts)")
    return None
