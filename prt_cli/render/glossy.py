"""The glossy shader: diffuse PRT plus a view-dependent Phong lobe through per-vertex transfer.

Exit radiance (conventions §8), with c the (rotated) lighting, M_p the glossy transfer matrix of
vertex p (held by its visibility: M_p = G·v_p, :mod:`prt_cli.transport.glossy`), n the
interpolated shading normal, v the direction to the viewer and r = 2(n·v)n − v:

    L_o = albedo · Σ_i c_i T_i  +  ks · Σ_l ρ_l Σ_m (M_p c)_lm Y_lm(r),

the first term the diffuse shader's (Gouraud, textures per pixel), the second evaluated per
pixel: M_p c is computed once per frame for every vertex (one matrix product with the lighting
multiplied into G, or for a CPCA file with the lighting multiplied into each cluster's mean and
basis once [2]), pre-scaled by ks·ρ_l, interpolated across the triangle with the hit's
barycentrics and dotted with Y(r) of the per-pixel mirror direction — the per-pixel
evaluation of Sloan et al.'s glossy PRT [1] (their per-vertex version shades the vertices).

The lobe: the normalised Phong lobe (s+1)/(2π) max(0, r·ω)^s, chosen at render time
(``specular`` ks per channel, ``exponent`` s or a named roughness, :data:`ROUGHNESS`). Its
zonal weights are ρ_0 = 1, ρ_1 = (s+1)/(s+2), ρ_l = ρ_{l−2} (s−l+2)/(s+l+1). n bands hold the
lobe's first n weights; the fraction of its energy (∫ f², by Parseval Σ_l (2l+1)/(4π) ρ_l²
of (s+1)²/(2π(2s+1))) in the bands beyond is :func:`energy_beyond`. A lobe with more than
:data:`WELL_REPRESENTED` of its energy beyond the transport's bands is blurred to a wider
one and rings: the shader says so in :attr:`GlossyShader.notes`. Without an exponent the
shader takes the sharpest one the bands represent well (:func:`sharpest_exponent`), without
a specular colour :data:`DEFAULT_SPECULAR`, and says so too.

Split-off lights (conventions §7) are shaded per pixel with the diffuse shader's shadow rays
(:class:`~prt_cli.render.lights.DirectLights`): their diffuse light as the diffuse shader draws
it, and their glossy highlight exactly, from the same rays. With the K stratified points ω_j of
light k's cap (solid angle Ω_k, radiance L_k), the visibility V_j of each shadow ray and the
horizon H_j = [n·ω_j > 0] (the transfer matrices' V_p is 0 below the tangent plane too),

    ks · (s+1)/2π · ∫_cap L V H max(0, r·ω)^s dω  ≈  ks · (s+1)/2π · L_k Ω_k/K · Σ_j V_j H_j max(0, r·ω_j)^s,

unbiased (the points are uniform on the cap). The SH part is the lighting's residual SH (the
map without the lights) through M_p, as for the diffuse part of a direct transport: the glossy
bake has no bounces, so no part of the lights' own SH belongs in the image.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002, §5 and §7.
[2] P.-P. Sloan, J. Hall, J. Hart, J. Snyder, "Clustered Principal Components for Precomputed
    Radiance Transfer", SIGGRAPH 2003, §4.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .. import sh
from ..errors import ParameterError
from ..values import parse_triple
from .shading import DiffuseShader, Hits, SidedFrame, SumFrame
from .surface import Surface

#: ks when a glossy transport is rendered without ``specular``: a grey 0.2, so that with the
#: default albedo 0.8 the surface reflects at most what it receives (kd + ks ≤ 1).
DEFAULT_SPECULAR = (0.2, 0.2, 0.2)
#: A lobe is represented well by n bands when at most this fraction of its energy lies in the
#: bands beyond (the ringing of the truncated lobe then stays a few per cent of its peak).
WELL_REPRESENTED = 0.05
#: Exponents beyond this are refused: at s = 10⁴ the lobe is 1.2° wide, which even 16 bands
#: (≈ 11°) cannot begin to resolve; such a value is a typo, not a material.
MAX_EXPONENT = 1e4
#: Named roughness → Phong exponent (``--exponent satin``).
ROUGHNESS = {"rough": 2.0, "satin": 5.0, "semigloss": 10.0, "glossy": 20.0, "polished": 40.0}
#: Hits shaded per batch: bounds the per-batch arrays ((K, n², 3) float32 interpolated
#: transfer: 8 MB at 8 bands).
SHADE_BATCH = 1 << 14


# --------------------------------------------------------------------------- the lobe

def lobe_weights(exponent: float, n_bands: int) -> np.ndarray:
    """ρ_l = (s+1) ∫₀¹ t^s P_l(t) dt for l < n_bands: (n_bands,) float64 (conventions §8)."""
    s = float(exponent)
    rho = np.zeros(n_bands)
    rho[0] = 1.0
    if n_bands > 1:
        rho[1] = (s + 1.0) / (s + 2.0)
    for l in range(2, n_bands):
        rho[l] = rho[l - 2] * (s - l + 2.0) / (s + l + 1.0)
    return rho


def energy_beyond(exponent: float, n_bands: int) -> float:
    """Fraction of the lobe's energy ∫ f² dω in the bands ≥ n_bands (module docstring)."""
    s = float(exponent)
    rho = lobe_weights(s, n_bands)
    kept = float(np.sum((2 * np.arange(n_bands) + 1) * rho ** 2)) / (4.0 * math.pi)
    total = (s + 1.0) ** 2 / (2.0 * math.pi * (2.0 * s + 1.0))
    return max(0.0, 1.0 - kept / total)


def sharpest_exponent(n_bands: int, threshold: float = WELL_REPRESENTED) -> int:
    """The largest whole exponent s ≥ 1 whose energy beyond ``n_bands`` is ≤ ``threshold``
    (1 when none is: two bands hold no Phong lobe well)."""
    best = 1
    for s in range(1, int(MAX_EXPONENT) + 1):
        if energy_beyond(s, n_bands) <= threshold:
            best = s
        elif s > 4 * n_bands * n_bands:
            break
    return best


def parse_exponent(value) -> float:
    """A Phong exponent: a number in (0, MAX_EXPONENT] or a name of :data:`ROUGHNESS`."""
    if isinstance(value, str):
        name = value.strip().lower()
        if name in ROUGHNESS:
            return ROUGHNESS[name]
        if not re.fullmatch(r"[+-]?[0-9.eE+-]+", name):
            raise ParameterError("{exponent} must be a number or one of {names}, got {got!r}",
                                 names=", ".join(ROUGHNESS), got=value)
    try:
        s = float(value)
    except (TypeError, ValueError):
        raise ParameterError("{exponent} must be a number or one of {names}, got {got!r}",
                             names=", ".join(ROUGHNESS), got=value) from None
    if not (math.isfinite(s) and 0.0 < s <= MAX_EXPONENT):
        raise ParameterError("{exponent} must be > 0 and ≤ {hi:g} (a Phong exponent), got "
                             "{got}", hi=MAX_EXPONENT, got=value)
    return s


def parse_specular(value) -> tuple[float, float, float]:
    """ks: ``R,G,B`` or one grey value, each in [0, 1] (linear)."""
    vals = parse_triple(value, lo=0.0, hi=1.0, grey=True)
    if vals is None:
        raise ParameterError("{specular} must be R,G,B (or one grey value), each in [0, 1], "
                             "got {got!r}", got=value)
    return vals


# --------------------------------------------------------------------------- transfer

class RawTransfer:
    """Per-vertex visibility v (V, (2n−1)²): M_p c = v_p · (G c) for every vertex."""

    def __init__(self, visibility: np.ndarray, n_bands: int):
        self.visibility = np.ascontiguousarray(visibility, dtype=np.float32)
        self.bands = n_bands

    def transferred(self, table: np.ndarray) -> np.ndarray:
        """(V, n²·3) float32 from the lit table ((2n−1)², n²·3)."""
        return self.visibility @ table.astype(np.float32)


class CpcaTransfer:
    """The CPCA form: M_p c = m_k c + Σ_n w_pn (b_kn c), the lighting multiplied into each
    cluster's mean and basis once per frame."""

    def __init__(self, mean, basis, weights, cluster, n_bands: int):
        self.mean = np.asarray(mean, dtype=np.float64)
        self.basis = np.asarray(basis, dtype=np.float64)
        self.weights = np.ascontiguousarray(weights, dtype=np.float32)
        cluster = np.asarray(cluster, dtype=np.int64)
        self.bands = n_bands
        self.order = np.argsort(cluster, kind="stable")
        self.bounds = np.searchsorted(cluster[self.order], np.arange(len(self.mean) + 1))
        self.n_vertices = len(cluster)

    def transferred(self, table: np.ndarray) -> np.ndarray:
        k, n, w = self.basis.shape
        lit_mean = (self.mean @ table).astype(np.float32)                    # (K, n²·3)
        lit_basis = (self.basis.reshape(k * n, w) @ table).astype(np.float32)
        lit_basis = lit_basis.reshape(k, n, -1)
        out = np.empty((self.n_vertices, table.shape[1]), dtype=np.float32)
        for c in range(k):
            idx = self.order[self.bounds[c]:self.bounds[c + 1]]
            if len(idx):
                out[idx] = lit_mean[c] + self.weights[idx] @ lit_basis[c]
        return out


def transfer_of(transport, n_bands: int):
    """The transfer of a glossy or glossy-cpca :class:`~prt_cli.formats.Transport`."""
    arrays = getattr(transport, "arrays", {}) or {}
    if "visibility" in arrays:
        return RawTransfer(arrays["visibility"], n_bands)
    if "cpca_mean" in arrays:
        return CpcaTransfer(arrays["cpca_mean"], arrays["cpca_basis"], arrays["cpca_weights"],
                            arrays["cpca_cluster"], n_bands)
    raise ValueError("a glossy transport needs 'visibility' or the 'cpca_*' members")


# --------------------------------------------------------------------------- shader

class GlossyShader:
    """Diffuse PRT plus the glossy lobe (module docstring), for the ``glossy`` and
    ``glossy-cpca`` kinds.

    surface : :class:`~prt_cli.render.surface.Surface`; transport : a
    :class:`~prt_cli.formats.Transport` of one of those kinds; specular : ks (R, G, B) or its
    text, default :data:`DEFAULT_SPECULAR`; exponent : s or a roughness name, default
    :func:`sharpest_exponent` of the bands. :attr:`notes` says which defaults were taken and
    whether the lobe is too sharp for the bands.
    """

    def __init__(self, surface: Surface, transport, *, specular=None, exponent=None,
                 light_samples: int | None = None):
        self.kind = str(getattr(transport, "kind", "glossy"))
        self.diffuse = self.make_diffuse(surface, transport, light_samples)
        self.surface = surface
        self.bands = self.diffuse.bands
        self.notes: list[str] = []
        defaults = []
        if specular is None:
            self.specular = DEFAULT_SPECULAR
            defaults.append("specular 0.2 (grey)")
        else:
            self.specular = specular if isinstance(specular, tuple) else parse_specular(specular)
        if exponent is None:
            self.exponent = float(sharpest_exponent(self.bands))
            defaults.append(f"exponent {self.exponent:g} (the sharpest lobe {self.bands} bands "
                            f"hold well)")
        else:
            self.exponent = parse_exponent(exponent)
        if defaults:
            self.notes.append("glossy transport rendered with the default " + " and ".join(
                defaults) + "; choose them with --specular and --exponent")
        self.energy_beyond = energy_beyond(self.exponent, self.bands)
        if self.energy_beyond > WELL_REPRESENTED:
            self.notes.append(
                f"exponent {self.exponent:g} is too sharp for {self.bands} bands: "
                f"{100 * self.energy_beyond:.0f} % of the lobe's energy lies beyond them, so "
                f"the highlight is blurred and rings; {self.bands} bands hold exponents up to "
                f"{sharpest_exponent(self.bands)} well (bake more bands for sharper ones)")
        self.transfer = transfer_of(transport, self.bands)
        self.rho = lobe_weights(self.exponent, self.bands)

    def bands_for(self, light_bands: int) -> int:
        return min(int(light_bands), self.bands)

    #: The lights' own SH never enters a glossy image: the bake has no bounces (module
    #: docstring), so there is no indirect part for it to go through.
    lights_bounce = False

    @property
    def lights_shadowed(self) -> bool:
        """Whether the lights' light is shadowed (always, for a glossy bake's own files)."""
        return self.diffuse.direct_lights.shadowed

    def lit(self, coeffs: np.ndarray) -> np.ndarray:
        """ks · ρ_l · (M_p c)_i for every vertex: (V, n², 3) float32 (before Y(r))."""
        from ..transport.glossy import lighting_table

        nb = self.bands
        table = lighting_table(coeffs, nb)                               # (W, n², 3)
        table = table * (sh.per_coeff(self.rho)[None, :, None]
                         * np.asarray(self.specular)[None, None, :])
        g = self.transfer.transferred(table.reshape(table.shape[0], -1))
        return g.reshape(-1, nb * nb, 3)

    def make_diffuse(self, surface: Surface, transport, light_samples):
        """The shader of the diffuse part (its bare array: a glossy bake keeps no direct part
        and no backs): per vertex here, through the atlas per texel."""
        return DiffuseShader(surface, np.asarray(transport.transport), per_channel=False,
                             light_samples=light_samples)

    def lit_frame(self, base, coeffs: np.ndarray):
        """The glossy part of a frame on top of ``base`` (the diffuse part and the lights)."""
        return GlossyFrame(base, self.lit(coeffs), self.surface.faces, self.bands)

    def frame(self, coeffs: np.ndarray, rotation=None, lights=None) -> SidedFrame:
        """The frame of the rotated ``coeffs`` (the residual SH when lights were split off) and
        of ``lights`` (rotated by ``rotation`` here): module docstring."""
        base = self.diffuse.base_frame(coeffs)
        if lights is not None and len(lights):
            world = lights if rotation is None else lights.rotated(rotation)
            base = SumFrame(base, GlossyLightsFrame(self.diffuse.direct_lights.frame(world),
                                                    self.specular, self.exponent))
        # A glossy bake has no back: the backs of its surfaces are black (conventions §12).
        return SidedFrame(self.lit_frame(base, coeffs), None, self.diffuse.front_normals)


def mirror_directions(hits: Hits) -> np.ndarray:
    """(K, 3) float32 r = 2(n·v)n − v of every hit (interpolated shading normal n, view v)."""
    n, v = hits.normals, hits.view
    return 2.0 * np.sum(n * v, axis=1, keepdims=True) * n - v


class GlossyLightsFrame:
    """The split-off lights at each hit: their diffuse light (the wrapped
    :class:`~prt_cli.render.lights.LightsFrame`) plus their glossy highlight from the same
    shadow rays (module docstring). specular : ks (R, G, B); exponent : s."""

    def __init__(self, lights_frame, specular, exponent: float):
        self.inner = lights_frame
        self.specular = np.asarray(specular, dtype=np.float32)
        self.exponent = float(exponent)
        self.shadow_rays_per_hit = lights_frame.shadow_rays_per_hit
        lights = lights_frame.lights
        #: (n_l, 3) ks·(s+1)/2π·L_k·Ω_k / K: the weight of one sample of light k
        self.scale = ((self.exponent + 1.0) / (2.0 * math.pi)
                      * lights.radiance * lights.solid_angle[:, None]
                      / lights_frame.samples * self.specular[None, :]).astype(np.float32)

    def radiance_bound(self) -> float:
        """The diffuse bound plus Σ_k max_c ks·(s+1)/2π·L_k·Ω_k (max(0, r·ω)^s ≤ 1)."""
        return self.inner.radiance_bound() + float(
            np.sum(self.scale.max(axis=1)) * self.inner.samples)

    def shadow_rays(self, hits: Hits):
        rays = self.inner.shadow_rays(hits)
        if rays is None and len(hits):
            # An unshadowed transport traces no rays: the highlight still needs the points.
            rays, _ = self.inner.rays_at(hits.positions, hits.normals,
                                         self.inner.owner.face_normals[hits.prim],
                                         hits.samples, hits.seed)
            hits.scratch["glossy_lights"] = (rays[1], None)
            return None
        if rays is not None:
            # H_j before the diffuse part scales its weights by the answers in place
            above = [w > 0 for w in hits.scratch["lights"]]
            hits.scratch["glossy_lights"] = (rays[1], above)
        return rays

    def shade(self, hits: Hits, occluded) -> np.ndarray:
        out = self.inner.shade(hits, occluded)                         # (3, H) diffuse light
        dirs, above = hits.scratch.pop("glossy_lights", (None, None))
        n_hit = len(hits)
        if dirs is None or n_hit == 0:
            return out
        k = self.inner.samples
        r = mirror_directions(hits)
        dirs = dirs.reshape(-1, k, n_hit, 3)                           # (n_l, K, H, 3)
        for j in range(dirs.shape[0]):
            d = dirs[j]
            c = d[..., 0] * r[:, 0] + d[..., 1] * r[:, 1] + d[..., 2] * r[:, 2]   # (K, H)
            np.maximum(c, 0, out=c)
            c **= np.float32(self.exponent)
            if above is not None:
                c *= above[j]
                c *= ~occluded[j * n_hit * k:(j + 1) * n_hit * k].reshape(k, n_hit)
            else:
                c *= (d[..., 0] * hits.normals[:, 0] + d[..., 1] * hits.normals[:, 1]
                      + d[..., 2] * hits.normals[:, 2]) > 0
            out += self.scale[j][:, None] * c.sum(axis=0)[None, :]
        return out


class GlossyFrame:
    """One frame of :class:`GlossyShader`: the diffuse frame plus the lit per-vertex transfer."""

    def __init__(self, base, lit: np.ndarray, faces: np.ndarray, n_bands: int):
        self.base = base
        self.lit = lit
        self.faces = faces
        self.bands = n_bands
        self.shadow_rays_per_hit = base.shadow_rays_per_hit

    def radiance_bound(self) -> float:
        """The diffuse bound plus max_p ‖lit_p‖₂ · ‖Y(r)‖₂ (Cauchy–Schwarz, ‖Y(r)‖₂² = n²/4π
        for every r; interpolation is a convex combination)."""
        if not self.lit.size:
            return self.base.radiance_bound()
        norm = float(np.sqrt(np.max(np.sum(self.lit.astype(np.float64) ** 2, axis=1))))
        return self.base.radiance_bound() + norm * self.bands / math.sqrt(4.0 * math.pi)

    def shadow_rays(self, hits: Hits):
        return self.base.shadow_rays(hits)

    def taps(self, hits: Hits):
        """The lit rows each hit mixes and their weights: (rows (K, m) int, weights (K, m)),
        per vertex the hit triangle's m = 3 corners and its barycentrics (a per-texel frame
        reads its atlas's four texels instead)."""
        return self.faces[hits.prim], hits.weights

    def shade(self, hits: Hits, occluded=None) -> np.ndarray:
        out = self.base.shade(hits, occluded)
        rr = mirror_directions(hits)
        rows, w = self.taps(hits)
        for a in range(0, len(hits), SHADE_BATCH):
            b = min(a + SHADE_BATCH, len(hits))
            y = sh.eval_sh(rr[a:b], self.bands).astype(np.float32)      # (k, n²)
            idx, ww = rows[a:b], w[a:b]
            g = self.lit[idx[:, 0]] * ww[:, 0, None, None]
            for k in range(1, rows.shape[1]):
                g += self.lit[idx[:, k]] * ww[:, k, None, None]
            out[:, a:b] += np.einsum("kic,ki->ck", g, y)
        return out


def render_needs(shapes: dict, samples: int = 0) -> int | None:
    """Bytes of memory rendering a transport file takes beyond the mesh, from its members'
    ``{name: (shape, dtype)}`` (:func:`prt_cli.formats.npz.member_shapes`), or None for a
    kind that is not glossy. The transfer in float32 (and the stored copy while it is read),
    each frame's lit per-vertex transfer (V, n², 3) float32 and its gathered corners per
    batch, and the frame's image buffers (``samples`` = width·height·spp)."""
    if "transport" not in shapes or not ({"visibility", "cpca_weights"} & set(shapes)):
        return None
    v, c = shapes["transport"][0][:2]
    total = 0
    for name in ("visibility", "cpca_weights", "cpca_mean", "cpca_basis", "cpca_cluster"):
        if name in shapes:
            shape, dtype = shapes[name]
            n = math.prod(shape)
            total += n * np.dtype(dtype).itemsize + n * 4
    total += v * c * 3 * 4 * 2 + v * c * 4
    total += 8 * SHADE_BATCH * c * 3 * 4
    total += int(samples) * 4 * 4 * 2
    return int(total)
