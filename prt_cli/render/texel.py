"""The per-texel shader: PRT from transport baked at the texels of a UV atlas (conventions §11).

Per frame the exit radiance of every row (a covered texel) of a white surface is one matrix
product, s_p = Σ_i l_i T_p,i (per channel when T is), plus — for an interreflected file that
keeps its direct part — the split-off lights' bounce light through T − T⁰, exactly as the
per-vertex shader does (:class:`~prt_cli.render.shading.DiffuseShader`). Per hit, s is read at
the hit's atlas UV bilinearly (:func:`prt_cli.atlas.bilinear_taps`: the four texels around it
through the dilated texel → row map — the same taps and weights a bounce's gather reads, so the
image shows what the bake computed) and multiplied by the albedo at the hit (the texture at
the pixel's own UV, or the vertex albedo interpolated). Reading rows through the map is the
bilinear lookup of the dilated atlas image :meth:`TexelShader.atlas_image` gives (the image a
GPU would sample: gutters included), without building it.

The split-off lights are shaded per pixel with shadow rays, as for every diffuse transport
(:class:`~prt_cli.render.lights.DirectLights`), summed with the SH frame.

The ``glossy-texel`` kind (:class:`GlossyTexelShader`) is the glossy shader of
:mod:`~prt_cli.render.glossy` with its rows read the same way: per frame every row's lit
transfer ks·ρ_l·(M_p c) (P, n², 3), per hit the bilinear mix of its four texels' rows
evaluated at the mirror direction; the diffuse part is this module's texel frame.
"""

from __future__ import annotations

import numpy as np

from ..atlas import atlas_image, bilinear_taps
from .glossy import GlossyFrame, GlossyShader
from .shading import DiffuseShader, Hits


class TexelShader(DiffuseShader):
    """Diffuse PRT per texel: albedo · s(atlas UV), s the rows' Σ_i l_i T_p,i read bilinearly.

    surface : :class:`~prt_cli.render.surface.Surface`; transport : a
    :class:`~prt_cli.formats.Transport` of kind ``diffuse-texel`` (P, n²) or
    ``diffuse-texel-rgb`` (P, n², 3) with its atlas members ``texel_rows`` (N, N),
    ``atlas_uv`` (F, 3, 2); per_channel : which of the two; light_samples : as for
    :class:`DiffuseShader`.
    """

    def __init__(self, surface, transport, *, per_channel: bool = False, **options):
        super().__init__(surface, transport, per_channel=per_channel, **options)
        self.kind = "diffuse-texel-rgb" if per_channel else "diffuse-texel"
        arrays = getattr(transport, "arrays", None) or {}
        if "texel_rows" not in arrays or "atlas_uv" not in arrays:
            raise ValueError(f"a {self.kind} transport needs its atlas ('texel_rows', "
                             "'atlas_uv')")
        self.texel_rows = np.ascontiguousarray(arrays["texel_rows"], dtype=np.int32)
        self.atlas_uv = np.ascontiguousarray(arrays["atlas_uv"], dtype=np.float64)
        if self.atlas_uv.shape != (surface.n_faces, 3, 2):
            raise ValueError(f"the atlas has UVs for {self.atlas_uv.shape[0]} faces, the mesh "
                             f"has {surface.n_faces}")

    def row_light(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None
                  ) -> np.ndarray:
        """(P, 3) float32 exit radiance of a white surface at every row (the SH part; the
        lights' own SH through T − T⁰ when given and kept): :meth:`DiffuseShader.vertex_light`
        of the rows."""
        return self.vertex_light(coeffs, lights_coeffs)

    def atlas_image(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None
                    ) -> np.ndarray:
        """(N, N, 3) float32: :meth:`row_light` scattered into the atlas, gutters included
        (row 0 of the image at v = 1, conventions §11) — what a GPU samples bilinearly."""
        return atlas_image(self.row_light(coeffs, lights_coeffs), self.texel_rows)

    def side_members(self, members: dict) -> dict:
        """The atlas, which a two-sided file's back rows are read through as its front's."""
        return {k: members[k] for k in ("texel_rows", "coverage", "atlas_uv") if k in members}

    def base_frame(self, coeffs: np.ndarray, lights_coeffs: np.ndarray | None = None):
        """One side's row radiance (:meth:`row_light`), read at each hit's atlas UV
        (:meth:`DiffuseShader.side_frame` adds the lights' direct light, :meth:`frame` puts
        the two sides together, conventions §12)."""
        return TexelFrame(self.row_light(coeffs, lights_coeffs), self)


def texel_taps(hits: Hits, shader: "TexelShader"):
    """(taps (K, 4) rows, weights (K, 4) float32) of :func:`~prt_cli.atlas.bilinear_taps` at
    the hits' atlas UVs, computed once per chunk of hits and kept in its scratch: a glossy
    per-texel frame's diffuse part and its lobe both read them."""
    got = hits.scratch.get("texel_taps")
    if got is None:
        taps, w = bilinear_taps(shader.atlas_uv, shader.texel_rows, hits.prim, hits.u, hits.v)
        got = hits.scratch["texel_taps"] = (taps, w.astype(np.float32))
    return got


class TexelFrame:
    """One frame of :class:`TexelShader`: the rows' radiance, read at each hit's atlas UV."""

    shadow_rays_per_hit = 0

    def __init__(self, rows: np.ndarray, shader: TexelShader):
        self.rows = np.ascontiguousarray(rows, dtype=np.float32)
        self.shader = shader

    def radiance_bound(self) -> float:
        """max |row| (a bilinear read is a convex combination; albedo ≤ 1)."""
        return float(np.max(np.abs(self.rows))) if self.rows.size else 0.0

    def shadow_rays(self, hits: Hits) -> None:
        return None

    def shade(self, hits: Hits, occluded=None) -> np.ndarray:
        """(3, K) float32 radiance: albedo × the rows' radiance at the hits' atlas UVs."""
        taps, w = texel_taps(hits, self.shader)
        light = self.rows[taps[:, 0]] * w[:, 0, None]
        for k in range(1, 4):
            light += self.rows[taps[:, k]] * w[:, k, None]
        return (light * hits.albedo).T


# --------------------------------------------------------------------------- glossy

class GlossyTexelShader(GlossyShader):
    """Glossy PRT per texel (``glossy-texel``): :class:`~prt_cli.render.glossy.GlossyShader`'s
    lobe and lights, with its diffuse part (:class:`TexelShader`) and its per-row lit
    transfer read through the atlas (module docstring)."""

    def make_diffuse(self, surface, transport, light_samples):
        return TexelShader(surface, transport, per_channel=False, light_samples=light_samples)

    def lit_frame(self, base, coeffs):
        return GlossyTexelFrame(base, self.lit(coeffs), self.surface.faces, self.bands,
                                self.diffuse)


class GlossyTexelFrame(GlossyFrame):
    """One frame of :class:`GlossyTexelShader`: the lit rows mixed at each hit's four texels."""

    def __init__(self, base, lit, faces, n_bands, texel: TexelShader):
        super().__init__(base, lit, faces, n_bands)
        self.texel = texel

    def taps(self, hits: Hits):
        """The four texels around each hit's atlas UV and their bilinear weights, the very
        taps the diffuse part read for the same hits (:func:`texel_taps`)."""
        return texel_taps(hits, self.texel)
