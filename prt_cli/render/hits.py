""":class:`Hits` carries what the trace found (triangle and barycentrics per hit, the camera
origin) and derives on demand everything a shader may need: unit ray and view directions, hit
positions and distances, interpolated shading normals, UVs and the albedo at the hit — so a
shader for split-off lights (shadow rays from each hit to each light) or a glossy shader
(per-vertex M_p·l interpolated, evaluated at the mirror direction of the view) needs nothing
the loop does not give.
"""

from __future__ import annotations

import functools
from typing import Callable

import numpy as np

from ..texture import sample_uv
from .surface import Surface


class Hits:
    """The primary hits of one chunk, as a shader sees them.

    Given by the loop:
        surface : :class:`~prt_cli.render.surface.Surface`.
        prim : (K,) int32 triangle of each hit; u, v : (K,) float32 Embree barycentrics (the
            hit is (1−u−v)·p₀ + u·p₁ + v·p₂ of the triangle's corners).
        origin : (3,) float64 camera position (world units). away : optional (K,) bool, the
            hits on backs (:meth:`facing_away`), when the loop has them already.
        samples : (K,) int64 frame-wide index p·spp + s of each hit's sample (pixel p in
            row-major order, sample s), for shaders that need a per-sample random pattern
            independent of how the frame is cut into chunks; seed : the render's seed.

    Derived on first use (then kept for the chunk): :attr:`weights`, :attr:`dirs`,
    :attr:`view`, :attr:`positions`, :attr:`distances`, :attr:`normals`, :attr:`uv`,
    :attr:`albedo`, and :meth:`interpolate` for any per-vertex quantity.
    """

    def __init__(self, surface: Surface, prim: np.ndarray, u: np.ndarray, v: np.ndarray,
                 origin: np.ndarray, ray_dirs: Callable[[], np.ndarray], *,
                 first_sample: int = 0, index: np.ndarray | None = None, seed: int = 0,
                 away: np.ndarray | None = None):
        self.surface = surface
        self.prim = prim
        self.u = u
        self.v = v
        self.origin = np.asarray(origin, dtype=np.float64)
        self.seed = seed
        self._ray_dirs = ray_dirs
        self._first = int(first_sample)
        self._index = index
        #: (K,) bool, which hits are on the backs of their triangles when the loop knows it
        #: already (:meth:`facing_away` otherwise)
        self._away = away
        #: The hits are on the backs of their triangles and are shaded as the back side's:
        #: :attr:`normals` turned over (:meth:`subset`).
        self.back_side = False
        #: What a frame shader keeps between its ``shadow_rays`` and ``shade`` of this chunk.
        self.scratch: dict = {}

    def __len__(self) -> int:
        return int(self.prim.shape[0])

    @functools.cached_property
    def samples(self) -> np.ndarray:
        """(K,) int64 frame-wide sample index of each hit (p·spp + s)."""
        idx = np.arange(len(self)) if self._index is None else self._index
        return self._first + np.asarray(idx, dtype=np.int64)

    @functools.cached_property
    def weights(self) -> np.ndarray:
        """(K, 3) float32 barycentric weights (1−u−v, u, v) of the triangle's corners."""
        return np.stack([1.0 - self.u - self.v, self.u, self.v], axis=1).astype(np.float32)

    @functools.cached_property
    def dirs(self) -> np.ndarray:
        """(K, 3) float32 unit directions of the primary rays (camera → hit)."""
        d = np.array(self._ray_dirs(), dtype=np.float32)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d

    @functools.cached_property
    def view(self) -> np.ndarray:
        """(K, 3) float32 unit directions from the hit towards the camera (−:attr:`dirs`)."""
        return -self.dirs

    @functools.cached_property
    def positions(self) -> np.ndarray:
        """(K, 3) float64 world hit points, from the barycentrics: on the triangle to float64
        rounding (origin + t·d would carry Embree's float32 error along the ray)."""
        return self.interpolate(self.surface.vertices, dtype=np.float64)

    @functools.cached_property
    def distances(self) -> np.ndarray:
        """(K,) float64 distance from the camera origin to each hit, world units."""
        return np.linalg.norm(self.positions - self.origin, axis=1)

    @functools.cached_property
    def normals(self) -> np.ndarray:
        """(K, 3) float32 unit shading normals: the vertex normals interpolated, normalised
        (negated for hits shaded as backs, :attr:`back_side`)."""
        n = self.interpolate(self.surface.normals)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), np.float32(1e-30))
        if self.back_side:
            np.negative(n, out=n)
        return n

    def facing_away(self, front_normals: np.ndarray) -> np.ndarray:
        """(K,) bool: the hit is on the back of its triangle — the triangle's flat normal,
        turned to the side its vertex normals point to (``front_normals`` (F, 3), as
        :func:`prt_cli.transport.interreflect.front_normals` gives them), faces away from the
        camera (conventions §12). The flat normal, not the interpolated one: near a closed
        mesh's silhouette the interpolated normal tilts away from the camera on faces it
        sees from the front."""
        if self._away is not None:
            return self._away
        return _dot3(np.take(front_normals, self.prim, axis=0), self.dirs) > 0

    def subset(self, mask: np.ndarray, *, back_side: bool = False) -> "Hits":
        """The hits where ``mask`` (K,) bool is set, as a chunk of their own (same frame-wide
        sample indices); ``back_side`` : shade them as backs (their normals turned over)."""
        idx = np.flatnonzero(mask)
        out = Hits(self.surface, self.prim[idx], self.u[idx], self.v[idx], self.origin,
                   lambda: self.dirs[idx], first_sample=0, index=self.samples[idx],
                   seed=self.seed, away=np.full(idx.size, back_side))
        out.back_side = back_side
        return out

    @functools.cached_property
    def uv(self) -> np.ndarray:
        """(K, 2) float32 texture coordinates at the hits (per-corner UVs when the surface has
        them); raises ``ValueError`` for a surface without UVs."""
        s = self.surface
        if s.corner_uv is not None:
            return self.interpolate_corners(s.corner_uv)
        if s.uv is None:
            raise ValueError("the surface has no UV coordinates")
        return self.interpolate(s.uv)

    @functools.cached_property
    def albedo(self) -> np.ndarray:
        """(K, 3) float32 linear albedo at the hits: the texture at the interpolated UVs, or
        the vertex albedo interpolated."""
        s = self.surface
        if s.textured:
            return sample_uv(s.texture, self.uv).astype(np.float32, copy=False)
        return self.interpolate(s.vertex_albedo)

    def interpolate(self, per_vertex: np.ndarray, dtype=np.float32) -> np.ndarray:
        """Barycentric interpolation of a per-vertex quantity (V, …) at the hits: (K, …)."""
        a = np.asarray(per_vertex)
        corners = self.surface.faces[self.prim]                     # (K, 3)
        return self._blend(a.reshape(a.shape[0], -1), corners, a.shape[1:], dtype)

    def interpolate_corners(self, per_corner: np.ndarray, dtype=np.float32) -> np.ndarray:
        """Barycentric interpolation of a per-face-corner quantity (F, 3, …) at the hits."""
        a = np.asarray(per_corner)
        flat = a.reshape(a.shape[0] * 3, -1)
        corners = 3 * self.prim.astype(np.int64)[:, None] + np.arange(3)
        return self._blend(flat, corners, a.shape[2:], dtype)

    def _blend(self, flat, corners, tail, dtype) -> np.ndarray:
        u, v = self.u.astype(dtype), self.v.astype(dtype)
        w = np.stack([1.0 - u - v, u, v], axis=1)
        out = flat[corners[:, 0]].astype(dtype) * w[:, 0, None]
        out += flat[corners[:, 1]] * w[:, 1, None]
        out += flat[corners[:, 2]] * w[:, 2, None]
        return out.reshape((len(self), *tail))



def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Σ_c a[:, c] b[:, c] of two (K, 3) arrays, component by component (the same rounding
    for every row, whatever the chunk)."""
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]

