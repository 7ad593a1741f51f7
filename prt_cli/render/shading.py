"""The shading seam: a shader turns a chunk's hits, the transport and the lighting into radiance.

The render loop (:class:`~prt_cli.render.renderer.Renderer`) runs, for every chunk of samples,

    trace the primary rays  →  Hits  →  (shadow pass)  →  shade

and knows nothing of what the surface is made of. What it asks of a shader:

``Shader`` — one per renderer, built from the transport by :func:`make_shader` through
:data:`SHADERS`, keyed by the transport's ``kind`` (conventions §5), never by array rank:

    kind : str                      the transport kind it renders
    bands : int                     SH bands of the transport
    frame(coeffs, rotation, lights) -> FrameShader
        coeffs : (n², 3) float64 lighting, already rotated (l' = rotation applied, §4);
        rotation : (3, 3) float64 or None, what rotated it (for directions the shader keeps
        itself, e.g. lights); lights : the lighting's split-off lights (§7) or None.
        Called once per frame on the calling thread: per-frame work goes here (the diffuse
        shader's corner table, a glossy shader's per-vertex M_p·l).

``FrameShader`` — one per frame:

    shadow_rays_per_hit : int       upper bound of shadow rays per hit (0: no shadow pass);
                                    the loop sizes its chunks so that memory stays bounded
    radiance_bound() -> float       a bound of |radiance| this frame can return (the loop
                                    refuses frames that would overflow float32)
    shadow_rays(hits) -> (origins (M, 3) float world points, dirs (M, 3) float32,
                          tfar float | (M,) float32) | None
                                    rays the loop traces any-hit, on the worker's own
                                    single-threaded caster, before shading (origins may be
                                    (M/k, 3), shared by k runs of rays: RayCaster.occluded)
    shade(hits, occluded) -> (3, K) float32
                                    linear RGB radiance of every hit, channels first;
                                    occluded : (M,) bool answers to shadow_rays (None if none)

:class:`Hits` carries what the trace found (triangle and barycentrics per hit, the camera
origin) and derives on demand everything a shader may need: unit ray and view directions, hit
positions and distances, interpolated shading normals, UVs and the albedo at the hit — so a
shader for split-off lights (shadow rays from each hit to each light) or a glossy shader
(per-vertex M_p·l interpolated, evaluated at the mirror direction of the view) needs nothing
the loop does not give.

Threads: ``shadow_rays`` and ``shade`` run on the renderer's worker threads, concurrently for
different chunks, with BLAS limited to one thread; they must not change shared state and must
not wait on :func:`prt_cli.parallel.shared_pool` work (the loop runs on that pool). Adding a
shader is one entry in :data:`SHADERS`; the loop does not change.

The diffuse shader (:class:`DiffuseShader`) is the run-time stage of Precomputed Radiance
Transfer [1]. With lighting coefficients l (n², 3) and a per-vertex transport T (V, n²) or
(V, n², 3) (conventions §5) the exit radiance of vertex v is

    L_o(v) = albedo(v) · Σ_i l_i · T_v,i          (per colour channel; T per channel if 3-D)

computed once per frame as one (V, n²) × (n², 3) matrix product. The three corner values of
the hit triangle are interpolated linearly with the hit's barycentrics — Gouraud shading, as a
GPU rasteriser would show the same per-vertex result [2]. When the surface has a texture, the
*irradiance-like* part Σ_i l_i T_v,i is interpolated per vertex and the albedo is looked up per
pixel through the interpolated UVs (bilinear, repeat-wrapped), so texture detail finer than the
mesh survives.

Lighting and transport with different band counts use the first min(n_light, n_transport)²
coefficients (the SH basis is orthonormal, so the dropped terms are simply absent).

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
[2] H. Gouraud, "Continuous Shading of Curved Surfaces", IEEE Trans. Computers C-20(6), 1971.
"""

from __future__ import annotations

import functools
from typing import Callable, Protocol

import numpy as np

from .. import sh
from ..errors import FormatError, ParameterError
from ..texture import sample_uv
from .surface import Surface


# --------------------------------------------------------------------------- hits

class Hits:
    """The primary hits of one chunk, as a shader sees them.

    Given by the loop:
        surface : :class:`~prt_cli.render.surface.Surface`.
        prim : (K,) int32 triangle of each hit; u, v : (K,) float32 Embree barycentrics (the
            hit is (1−u−v)·p₀ + u·p₁ + v·p₂ of the triangle's corners).
        origin : (3,) float64 camera position (world units).
        samples : (K,) int64 frame-wide index p·spp + s of each hit's sample (pixel p in
            row-major order, sample s), for shaders that need a per-sample random pattern
            independent of how the frame is cut into chunks; seed : the render's seed.

    Derived on first use (then kept for the chunk): :attr:`weights`, :attr:`dirs`,
    :attr:`view`, :attr:`positions`, :attr:`distances`, :attr:`normals`, :attr:`uv`,
    :attr:`albedo`, and :meth:`interpolate` for any per-vertex quantity.
    """

    def __init__(self, surface: Surface, prim: np.ndarray, u: np.ndarray, v: np.ndarray,
                 origin: np.ndarray, ray_dirs: Callable[[], np.ndarray], *,
                 first_sample: int = 0, index: np.ndarray | None = None, seed: int = 0):
        self.surface = surface
        self.prim = prim
        self.u = u
        self.v = v
        self.origin = np.asarray(origin, dtype=np.float64)
        self.seed = seed
        self._ray_dirs = ray_dirs
        self._first = int(first_sample)
        self._index = index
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
        """(K, 3) float32 unit shading normals: the vertex normals interpolated, normalised."""
        n = self.interpolate(self.surface.normals)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), np.float32(1e-30))
        return n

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


# --------------------------------------------------------------------------- interface

class FrameShader(Protocol):
    """A shader prepared for one frame (see the module docstring)."""

    shadow_rays_per_hit: int

    def radiance_bound(self) -> float: ...

    def shadow_rays(self, hits: Hits): ...

    def shade(self, hits: Hits, occluded: np.ndarray | None) -> np.ndarray: ...


class SumFrame:
    """The sum of frame shaders, e.g. an SH frame and the direct light of split-off lights
    (:class:`~prt_cli.render.lights.LightsFrame`): their shadow rays are traced in one batch
    and each part shades with the answers to its own rays."""

    def __init__(self, *parts, warnings=()):
        self.parts = [p for p in parts if p is not None]
        self.shadow_rays_per_hit = sum(p.shadow_rays_per_hit for p in self.parts)
        #: one-line messages for the render's result (e.g. light a transport cannot carry)
        self.warnings = list(warnings)

    def radiance_bound(self) -> float:
        return float(sum(p.radiance_bound() for p in self.parts))

    def shadow_rays(self, hits: Hits):
        batches = [p.shadow_rays(hits) for p in self.parts]
        counts = [0 if b is None else len(b[1]) for b in batches]
        hits.scratch["sum"] = counts
        given = [b for b in batches if b is not None]
        if not given:
            return None
        if len(given) == 1:
            return given[0]
        # origins shared by runs of rays (the lights' layout) are spelled out to one per ray
        origins = [np.tile(b[0], (len(b[1]) // len(b[0]), 1)) for b in given]
        tfar = [np.broadcast_to(np.asarray(b[2], np.float32), (len(b[1]),)) for b in given]
        return (np.concatenate(origins), np.concatenate([b[1] for b in given]),
                np.concatenate(tfar))

    def shade(self, hits: Hits, occluded: np.ndarray | None) -> np.ndarray:
        counts = hits.scratch.pop("sum", [0] * len(self.parts))
        out = None
        start = 0
        for part, n in zip(self.parts, counts):
            answer = occluded[start:start + n] if occluded is not None and n else None
            start += n
            vals = part.shade(hits, answer)
            out = vals if out is None else out + vals
        return out


class Shader(Protocol):
    """A transport kind's shader (see the module docstring)."""

    kind: str
    bands: int

    def frame(self, coeffs: np.ndarray, rotation: np.ndarray | None,
              lights=None) -> FrameShader: ...


# --------------------------------------------------------------------------- diffuse

class DiffuseShader:
    """Diffuse PRT: albedo · Σ_i l_i T_v,i per vertex, Gouraud-interpolated; textures per pixel.

    surface : :class:`~prt_cli.render.surface.Surface`. transport : a
    :class:`~prt_cli.formats.Transport` of kind ``diffuse`` (V, n²) or ``diffuse-rgb``
    (V, n², 3), or the bare array. per_channel : which of the two kinds. T already carries
    the 1/π of the diffuse BRDF (conventions §5). light_samples : shadow rays per split-off
    light per pixel sample (:mod:`~prt_cli.render.lights`); the only render-time option.

    Lights split off the map (conventions §7) are shaded exactly, per pixel, with shadow
    rays (:class:`~prt_cli.render.lights.DirectLights`), beside the SH part: the frame is the
    sum of the SH frame and the lights' frame (:class:`SumFrame`). A direct transport lets
    nothing of the lights' SH through (the rays give their whole direct light); the lights
    cast shadows unless the transport was baked ``unshadowed`` (its ``mode``). An
    interreflected transport that keeps its direct part T⁰ (member ``direct``) carries the
    light the lights put on other surfaces: with c the lighting and c_L the lights' own SH,

        L_o = albedo · [Σ_i c_i T_i + Σ_i c_L,i (T_i − T⁰_i)]  +  the lights' rays,

    so that nothing of their direct light is counted twice. A file baked before ``direct``
    existed renders without their bounce light, and the frame says so (``warnings``).
    """

    def __init__(self, surface: Surface, transport, *, per_channel: bool = False,
                 light_samples: int | None = None, **options):
        from .lights import LIGHT_SAMPLES, DirectLights

        self.kind = "diffuse-rgb" if per_channel else "diffuse"
        if options:
            raise ParameterError("{shading} options {names} do not apply to a {kind} transport",
                                 names=", ".join(sorted(options)), kind=self.kind)
        t = np.asarray(getattr(transport, "transport", transport))
        if t.ndim != (3 if per_channel else 2) or (per_channel and t.shape[2] != 3):
            shape = "(V, n², 3)" if per_channel else "(V, n²)"
            raise ValueError(f"a {self.kind} transport must be {shape}, got {t.shape}")
        self.surface = surface
        self.transport = t
        self.bands = sh.bands_from_coeffs(t.shape[1])
        meta = getattr(transport, "meta", None) or {}
        direct = (getattr(transport, "arrays", None) or {}).get("direct")
        self.direct = None if direct is None else np.asarray(direct, dtype=np.float32)
        self.path = getattr(transport, "path", None) or "the transport"
        #: an interreflected bake whose bounces carry light of their own
        self.interreflected = (str(meta.get("mode", "")) == "interreflected"
                               and int(meta.get("bounces", 1) or 0) > 0)
        # The lights are shadowed like the SH part: not at all for an unshadowed bake.
        mode = str(meta.get("mode", "shadowed"))
        self.direct_lights = DirectLights(surface, LIGHT_SAMPLES if light_samples is None
                                          else light_samples,
                                          shadowed=mode != "unshadowed")

    def bands_for(self, light_bands: int) -> int:
        """SH bands used with a light of ``light_bands``: min(n_light, n_transport)."""
        return min(int(light_bands), self.bands)

    def vertex_light(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None
                     ) -> np.ndarray:
        """Σ_i l_i T_v,i over the first min(n_light, n_transport)² terms: (V, 3) float32.

        ``coeffs`` : (n², 3) lighting (already rotated). This is the exit radiance of a white
        (albedo 1) surface: T already carries the 1/π of the diffuse BRDF (conventions §5).
        ``lights_coeffs`` : (≥ n², 3) the split-off lights' own SH, added through the indirect
        part T − T⁰ when the transport keeps its direct part (else ignored), computed as
        T·(l + l_L) − T⁰·l_L so that no (V, n², 3) difference is ever stored.
        """
        k = self.bands_for(sh.bands_from_coeffs(coeffs.shape[0])) ** 2
        c = np.asarray(coeffs[:k], dtype=np.float64)
        use_lights = lights_coeffs is not None and self.direct is not None
        if use_lights:
            cl = np.asarray(lights_coeffs[:k], dtype=np.float64)
            c = c + cl
        c = c.astype(np.float32)
        t = self.transport[:, :k]
        out = t @ c if t.ndim == 2 else np.einsum("vic,ic->vc", t, c, dtype=np.float32)
        if use_lights:
            out -= self.direct[:, :k] @ cl.astype(np.float32)
        return out

    def corner_table(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None
                     ) -> np.ndarray:
        """Per-face corner values to interpolate: (3·C, F) float32, row k·C + c = channel c
        at corner k of every face (faces last, so that gathering the hit faces and blending
        the corners are long contiguous vector operations).

        C = 3 (exit radiance albedo·Σ l T) without texture, C = 5 (Σ l T, u, v) with one.
        ``lights_coeffs`` : see :meth:`vertex_light`.
        """
        s = self.vertex_light(coeffs, lights_coeffs)
        surf = self.surface
        faces = surf.faces
        if not surf.textured:
            per_vertex = np.ascontiguousarray((s * surf.vertex_albedo).T)   # (C, V)
            corners = faces.T[:, None, :]                                   # (3, 1, F)
            return per_vertex[np.arange(3)[None, :, None], corners].reshape(-1, len(faces))
        light = np.ascontiguousarray(s.T)[:, faces.T]                   # (3, 3 corners, F)
        if surf.corner_uv is not None:
            # Per-corner UVs keep texture seams sharp (a vertex on a seam has two UVs).
            uv = surf.corner_uv.transpose(2, 1, 0)                      # (2, 3 corners, F)
        else:
            uv = np.ascontiguousarray(surf.uv.T)[:, faces.T]
        table = np.concatenate([light, uv], axis=0)                     # (5, 3, F)
        return np.ascontiguousarray(table.transpose(1, 0, 2)).reshape(-1, len(faces))

    def frame(self, coeffs: np.ndarray, rotation=None, lights=None):
        """The frame's corner table (:meth:`corner_table`) of the rotated ``coeffs``, summed
        with the direct light of ``lights`` (rotated by ``rotation`` here) when there are any."""
        texture = self.surface.texture if self.surface.textured else None
        if lights is None or not len(lights):
            return DiffuseFrame(self.corner_table(coeffs), texture)
        world = lights if rotation is None else lights.rotated(rotation)
        lights_sh = world.sh(self.bands) if self.lights_bounce else None
        base = DiffuseFrame(self.corner_table(coeffs, lights_sh), texture)
        return SumFrame(base, self.direct_lights.frame(world), warnings=self.lights_warnings())

    @property
    def lights_bounce(self) -> bool:
        """Whether the lights' own SH goes through the indirect part T − T⁰ (the transport
        keeps its direct part): their bounce light is in the image."""
        return self.direct is not None

    @property
    def lights_shadowed(self) -> bool:
        """Whether the lights' direct light is shadowed (not for an ``unshadowed`` bake)."""
        return self.direct_lights.shadowed

    def lights_warnings(self) -> list:
        """What a frame with split-off lights says about this transport (one line each):
        an interreflected bake without its direct part loses the lights' bounce light."""
        if self.direct is None and self.interreflected:
            return [f"{self.path} keeps no direct part (baked before prt kept it): the light "
                    "the split-off lights put on other surfaces is left out; bake it again to "
                    "include it"]
        return []


class DiffuseFrame:
    """One frame of :class:`DiffuseShader`: its corner table, no shadow pass."""

    shadow_rays_per_hit = 0

    def __init__(self, table: np.ndarray, texture: np.ndarray | None):
        self.table = table
        self.texture = texture

    def radiance_bound(self) -> float:
        """max |corner table|: interpolating corners is a convex combination, so it bounds
        the surface radiance (textures hold albedo ≤ 1; the texture mode's table also holds
        UVs, harmless: they are nowhere near the limit)."""
        return float(np.max(np.abs(self.table))) if self.table.size else 0.0

    def shadow_rays(self, hits: Hits) -> None:
        return None

    def shade(self, hits: Hits, occluded=None) -> np.ndarray:
        """Interpolate the corner table at the hits: (3, K) float32 radiance (channels first).

        Corner k of triangle ``prim`` weighs (1−u−v, u, v), Embree's barycentrics.
        """
        u, v = hits.u, hits.v
        g = self.table.take(hits.prim, axis=1)                        # (3·C, K)
        c = g.shape[0] // 3
        vals = g[:c] * (1.0 - u - v)
        vals += g[c:2 * c] * u
        vals += g[2 * c:] * v
        if self.texture is not None:
            return vals[:3] * sample_uv(self.texture, vals[3:5].T).T
        return vals


# --------------------------------------------------------------------------- registry

#: Transport kind (conventions §5) → shader factory ``(surface, transport, **options) ->
#: Shader``. ``options`` are the renderer's ``shading`` settings (render-time material
#: parameters such as a glossy lobe); a kind's factory refuses options it does not know.
def _glossy_shader(surface: Surface, transport, **options) -> Shader:
    """The glossy kinds' shader (:mod:`~prt_cli.render.glossy`, imported when first used)."""
    from .glossy import GlossyShader

    return GlossyShader(surface, transport, **options)


def _texel_shader(surface: Surface, transport, *, per_channel: bool, **options) -> Shader:
    """The per-texel kinds' shader (:mod:`~prt_cli.render.texel`, imported when first used)."""
    from .texel import TexelShader

    return TexelShader(surface, transport, per_channel=per_channel, **options)


def _glossy_texel_shader(surface: Surface, transport, **options) -> Shader:
    """The glossy per-texel kind's shader (:mod:`~prt_cli.render.texel`)."""
    from .texel import GlossyTexelShader

    return GlossyTexelShader(surface, transport, **options)


SHADERS: dict[str, Callable[..., Shader]] = {
    "diffuse": functools.partial(DiffuseShader, per_channel=False),
    "diffuse-rgb": functools.partial(DiffuseShader, per_channel=True),
    "glossy": _glossy_shader,
    "glossy-cpca": _glossy_shader,
    "glossy-texel": lambda surface, transport, **options: _glossy_texel_shader(
        surface, transport, **options),
    "diffuse-texel": functools.partial(_texel_shader, per_channel=False),
    "diffuse-texel-rgb": functools.partial(_texel_shader, per_channel=True),
}


def transport_kind(transport) -> str:
    """The kind of ``transport``: its ``kind`` attribute (a :class:`~prt_cli.formats.Transport`
    records it, conventions §5). A bare array — or an object without a kind — can only be one of
    the diffuse kinds, and its shape says which: (V, n²) ``diffuse``, (V, n², 3) ``diffuse-rgb``.
    """
    kind = getattr(transport, "kind", None)
    if kind is not None:
        return str(kind)
    t = np.asarray(getattr(transport, "transport", transport))
    if t.ndim == 2:
        return "diffuse"
    if t.ndim == 3 and t.shape[2] == 3:
        return "diffuse-rgb"
    raise ValueError(f"transport must be (V, n²) or (V, n², 3), got {t.shape}")


def make_shader(surface: Surface, transport, options: dict | None = None,
                path=None) -> Shader:
    """The shader of ``transport``'s kind (:data:`SHADERS`) for ``surface``.

    options : render-time settings passed to the factory. path : the transport file, named
    when its kind has no shader (:class:`~prt_cli.errors.FormatError`).
    """
    kind = transport_kind(transport)
    factory = SHADERS.get(kind)
    if factory is None:
        raise FormatError("transport kind {kind!r} has no shader; prt renders {known}", path,
                          kind=kind, known=", ".join(SHADERS))
    return factory(surface, transport, **(options or {}))
