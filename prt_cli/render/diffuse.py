"""The diffuse shader (:class:`DiffuseShader`) is the run-time stage of Precomputed Radiance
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

import numpy as np

from .. import sh
from ..errors import ParameterError
from ..texture import sample_uv
from .compose import SidedFrame, SumFrame
from .hits import Hits
from .surface import Surface, front_normals_of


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

    so that nothing of their direct light is counted twice. A transport baked with more
    ``--light-bands`` than bands keeps that indirect part itself at those bands
    (``lights_indirect``, I): the lights' SH then goes through it, l_L · I, sharp enough that a
    sun's bounce light lands where the sun puts it and not where its n-band blur would. A file
    baked before ``direct`` existed renders without their bounce light, and the frame says so
    (``warnings``).
    """

    def __init__(self, surface: Surface, transport, *, per_channel: bool = False,
                 light_samples: int | None = None, _direct_lights=None, **options):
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
        members = getattr(transport, "arrays", None) or {}
        direct = members.get("direct")
        self.direct = None if direct is None else np.asarray(direct, dtype=np.float32)
        indirect = members.get("lights_indirect")
        #: (V, L) or (V, L, 3): the indirect part at more bands, for the lights' SH (or None)
        self.lights_indirect = (None if indirect is None
                                else np.asarray(indirect, dtype=np.float32))
        self.path = getattr(transport, "path", None) or "the transport"
        #: an interreflected bake whose bounces carry light of their own
        self.interreflected = (str(meta.get("mode", "")) == "interreflected"
                               and int(meta.get("bounces", 1) or 0) > 0)
        # The lights are shadowed like the SH part: not at all for an unshadowed bake.
        mode = str(meta.get("mode", "shadowed"))
        # (a two-sided bake's back shader is handed its front's: the same surface, samples
        # and mode, whose face normals and sample patterns need not be made twice)
        self.direct_lights = _direct_lights or DirectLights(
            surface, LIGHT_SAMPLES if light_samples is None else light_samples,
            shadowed=mode != "unshadowed")
        #: (F, 3) float32, the triangles' flat normals on their fronts' side (conventions §12)
        self.front_normals = front_normals_of(surface)
        #: The back side's shader (a two-sided bake's ``back`` members), or None: backs black.
        self.back = None
        self.one_sided_warnings = []
        if members.get("back") is not None:
            from ..formats import Transport

            side = {k[len("back_"):]: a for k, a in members.items() if k.startswith("back_")}
            side.update(self.side_members(members))
            # The back side is a shader of the same kind (a per-texel one reads its atlas too).
            self.back = type(self)(surface, Transport(np.asarray(members["back"]), meta,
                                                      f"{self.path} (its back)", side),
                                   per_channel=per_channel, light_samples=light_samples,
                                   _direct_lights=self.direct_lights)
        elif bool(meta.get("two_sided", False)) and mode != "glossy":
            self.one_sided_warnings.append(
                f"{self.path} was baked --two-sided before the backs of surfaces had a "
                "transport of their own: its backs render black (one-sided); bake it again "
                "to give them their own light")

    def side_members(self, members: dict) -> dict:
        """The members both sides share, which the back side's shader reads beside its own
        ``back_*`` ones: none per vertex (a per-texel shader's atlas)."""
        return {}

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
        T·(l + l_L) − T⁰·l_L so that no (V, n², 3) difference is ever stored; through the
        transport's ``lights_indirect`` member at its L coefficients instead when it has one
        (``lights_coeffs`` then needs ≥ L rows: :attr:`lights_sh_bands`).
        """
        k = self.bands_for(sh.bands_from_coeffs(coeffs.shape[0])) ** 2
        c = np.asarray(coeffs[:k], dtype=np.float64)
        if lights_coeffs is not None and self.lights_indirect is not None:
            t, ind = self.transport[:, :k], self.lights_indirect
            cl = np.asarray(lights_coeffs[:ind.shape[1]], dtype=np.float32)
            c = c.astype(np.float32)
            if t.ndim == 2:
                return t @ c + ind @ cl
            return (np.einsum("vic,ic->vc", t, c, dtype=np.float32)
                    + np.einsum("vic,ic->vc", ind, cl, dtype=np.float32))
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
        """The frame of each side (:meth:`side_frame`): the back side's from the ``back``
        members of a two-sided bake, else black backs (:class:`SidedFrame`)."""
        back = None if self.back is None else self.back.side_frame(coeffs, rotation, lights)
        sided = SidedFrame(self.side_frame(coeffs, rotation, lights), back,
                           self.front_normals)
        sided.warnings += self.one_sided_warnings
        return sided

    def base_frame(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None):
        """One side's SH part of a frame, the lights' bounce light included when their own SH
        ``lights_coeffs`` is given (:meth:`vertex_light`): the corner table of the rotated
        ``coeffs``. The one place a kind's way of reading its rows back differs (a per-texel
        shader reads them through its atlas)."""
        texture = self.surface.texture if self.surface.textured else None
        return DiffuseFrame(self.corner_table(coeffs, lights_coeffs), texture)

    def side_frame(self, coeffs: np.ndarray, rotation=None, lights=None):
        """One side's frame (:meth:`base_frame` of the rotated ``coeffs``), summed with the
        direct light of ``lights`` (rotated by ``rotation`` here) when there are any: one
        side's light, the normals of its hits pointing to that side."""
        if lights is None or not len(lights):
            return self.base_frame(coeffs)
        world = lights if rotation is None else lights.rotated(rotation)
        lights_sh = world.sh(self.lights_sh_bands) if self.lights_bounce else None
        return SumFrame(self.base_frame(coeffs, lights_sh), self.direct_lights.frame(world),
                        warnings=self.lights_warnings())

    @property
    def lights_bounce(self) -> bool:
        """Whether the lights' own SH goes through an indirect part (the transport keeps its
        direct part, or the indirect part itself at more bands): their bounce light is in the
        image."""
        return self.direct is not None or self.lights_indirect is not None

    @property
    def lights_sh_bands(self) -> int:
        """Bands of the lights' own SH the bounce light needs: those of ``lights_indirect``
        when the transport has it, else the transport's."""
        if self.lights_indirect is not None:
            return sh.bands_from_coeffs(self.lights_indirect.shape[1])
        return self.bands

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
