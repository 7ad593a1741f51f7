"""The direct light of the lights split off a map (conventions §7), shadowed with rays per pixel.

A shader whose lighting carries lights composes its SH frame with a :class:`LightsFrame`
(:class:`~prt_cli.render.shading.SumFrame`), which adds, at every primary hit x with shading
normal n and albedo ρ,

    L_lights(x) = ρ/π · Σ_k L_k ∫_cap_k V(x, ω) max(0, n·ω) dω,

the visibility V coming from shadow rays traced through Embree from x towards K stratified
points of each cap (``light_samples``). The estimator is the ratio

    ∫_cap L V max(0, n·ω) dω  ≈  L · E_k(n) · Σ_j V_j c_j / Σ_j c_j,    c_j = max(0, n·ω_j),

with E_k(n) = ∫_cap max(0, n·ω) dω in closed form (:func:`cap_irradiance`, a cap clipped by
the horizon included): exact, without noise, wherever the cap is wholly seen or wholly hidden,
so that noise is confined to the penumbrae; its bias there is O(1/K) times the variation of c
over the cap, far below its noise (a sun's c varies by 1e-4 across its disc).

Sampling: every frame warps :data:`PATTERNS` independent stratified (jittered) sets of K
points of [0, 1)² onto each light's cap once (:meth:`prt_cli.lights.Lights.sample`), and every
sample picks one set by a hash of (seed, frame-wide sample index, light), so pixels get
decorrelated patterns that do not depend on how the frame is cut into chunks, and the per-ray
work is a gather, not a warp. The rays are laid out sample-major (sample s of every hit, then
sample s + 1), so that every run of them shares the hits as its origins (the ray caster takes
origins shared by runs: no copy per ray), and the cosine weights come from the samples' planar
coordinates in the light's frame. Rays start at the hit lifted onto the smooth surface of the
vertex normals (:func:`terminator_safe`), offset along the triangle's geometric normal (turned
to the side of the shading normal) by :data:`EPSILON_REL` of the scene's size.

References
[1] J. M. Snyder, "Area Light Sources for Real-Time Graphics", Microsoft Research
    MSR-TR-96-11, 1996 (the irradiance of a spherical source cut by the horizon).
[2] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., §12.5
    (sampling spherical lights by the cone they subtend).
[3] J. Hanika, "Hacking the Shadow Terminator", Ray Tracing Gems II, ch. 4, 2021 (shadow-ray
    origins on the surface the vertex normals describe).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..lights import Lights, sample_uniform_cap
from ..raycast import local_frame
from ..sampling import jittered_point_sets

#: Shadow-ray samples per light per pixel sample (``--light-samples``): 16 stratified points
#: resolve a sun's penumbra to a few percent per sample before pixel filtering.
LIGHT_SAMPLES = 16
#: The most ``--light-samples`` accepts (rays per light per pixel sample).
MAX_LIGHT_SAMPLES = 1024
#: Stratified sets warped per light and frame; each sample picks one.
PATTERNS = 256
#: Shadow-ray origins are offset along the geometric normal by this fraction of the scene's
#: size (the larger of its bounding-box diagonal and its largest |coordinate| in the ray
#: caster's local frame, :func:`prt_cli.raycast.local_frame`). The origin is on the triangle
#: to float64 rounding; Embree's float32 copy of both, in that frame, is off by at most
#: ~1.2e-7 of the largest local coordinate, so 1e-5 leaves a margin of 80 while moving a
#: shadow's edge by no more than 1e-5 of the scene (the bake's 1e-4 starts rays at exact
#: vertices). Measured in world coordinates instead, a unit scene at 1e4 was offset by 0.14 —
#: a seventh of itself, lifting the rays past the occluders of contact shadows.
EPSILON_REL = 1e-5


def check_light_samples(k) -> int:
    """``light_samples``: a whole number 1 … :data:`MAX_LIGHT_SAMPLES` (ParameterError)."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= MAX_LIGHT_SAMPLES:
        raise ParameterError("{light_samples} must be a whole number from 1 to {hi}, got {got!r}",
                             hi=MAX_LIGHT_SAMPLES, got=k)
    return int(k)


def cap_irradiance(cos_beta: np.ndarray, half_angle) -> np.ndarray:
    """E/L = ∫_cap max(0, n·ω) dω of a uniform cap of angular radius α whose axis makes the
    angle β with the normal n, in closed form (Snyder [1]), broadcast over both.

    Fully above the horizon (cos β ≥ sin α) it is π sin²α cos β; fully below (cos β ≤ −sin α)
    0; in between, with x = cot α and y = −x cot β,
    (cos β · acos y − x sin β √(1 − y²)) sin²α + atan(sin β √(1 − y²) / x).
    """
    c = np.clip(np.asarray(cos_beta, dtype=np.float64), -1.0, 1.0)
    a = np.asarray(half_angle, dtype=np.float64)
    s2 = np.sin(a) ** 2
    out = math.pi * s2 * np.maximum(c, 0.0)
    partial = c * c <= s2
    if np.any(partial):
        c_p, s2_p, a_p = np.broadcast_arrays(c, s2, a)
        c_p, s2_p, a_p = c_p[partial], s2_p[partial], a_p[partial]
        sin_b = np.sqrt(np.maximum(1.0 - c_p * c_p, 0.0))
        x = np.cos(a_p) / np.sin(a_p)
        y = np.clip(-x * c_p / np.maximum(sin_b, 1e-300), -1.0, 1.0)
        q = sin_b * np.sqrt(np.maximum(1.0 - y * y, 0.0))
        value = (c_p * np.arccos(y) - x * q) * s2_p + np.arctan2(q, x)
        out = np.array(np.broadcast_to(out, np.broadcast(c, a).shape))
        out[partial] = np.maximum(value, 0.0)
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Σ_c a[..., c] b[..., c] component by component (broadcast): the same rounding for every
    element whatever the array's length, unlike a BLAS product, so that an image does not
    depend on how its frame is cut into chunks."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _mix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser on uint64 arrays: a counter-based hash (wrapping arithmetic)."""
    x = x ^ (x >> np.uint64(30))
    x = x * np.uint64(0xBF58476D1CE4E5B9)
    x = x ^ (x >> np.uint64(27))
    x = x * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def pattern_index(seed: int, samples: np.ndarray, light: int, n_patterns: int) -> np.ndarray:
    """(K,) int64 pattern of each frame-wide sample index for one light: a hash of (seed,
    sample, light), independent of chunking and threads."""
    # (one-element arrays: numpy wraps uint64 arithmetic on arrays silently, on scalars it warns)
    key = np.array([int(seed) & 0xFFFFFFFFFFFFFFFF], dtype=np.uint64)
    key = _mix64(key * np.uint64(0x9E3779B97F4A7C15) + np.uint64(light + 1))
    h = _mix64(np.asarray(samples, dtype=np.uint64) ^ key)
    return (h % np.uint64(n_patterns)).astype(np.int64)


def terminator_safe(hits) -> np.ndarray:
    """(H, 3) float64 shadow-ray origins lifted off a coarse mesh's flat triangles onto the
    smooth surface its vertex normals describe (Hanika [3]): p' = p − Σ_i w_i min(0,
    (p − v_i)·n_i) n_i over the hit triangle's corners (barycentric weights w_i, positions v_i,
    unit normals n_i). Where the shading normal still sees a light that the flat neighbouring
    triangles hide (the shadow terminator), p' is above their planes, so the shadow does not
    come in early in triangle-shaped steps; on flat parts p' = p. Hits shaded as backs
    (``back_side``) are lifted onto the back's smooth surface, the normals negated."""
    s = hits.surface
    corners = s.faces[hits.prim]                                   # (H, 3)
    p = hits.positions
    lift = np.zeros_like(p)
    w = hits.weights
    side = -1.0 if getattr(hits, "back_side", False) else 1.0     # a back's own normals
    for k in range(3):
        n = side * s.normals[corners[:, k]].astype(np.float64)
        below = np.minimum(_dot(p - s.vertices[corners[:, k]], n), 0.0)
        lift -= (w[:, k] * below)[:, None] * n
    return p + lift


class DirectLights:
    """The direct light of split-off lights on a surface: makes one :class:`LightsFrame` per
    frame. surface : :class:`~prt_cli.render.surface.Surface`. samples : K shadow rays per
    light per pixel sample (:func:`check_light_samples`). shadowed : trace shadow rays (False
    for an ``unshadowed`` transport, whose SH part has no shadows either: the lights then give
    E_k(n) exactly, with no rays)."""

    def __init__(self, surface, samples: int = LIGHT_SAMPLES, *, shadowed: bool = True):
        self.surface = surface
        self.samples = check_light_samples(samples)
        self.shadowed = bool(shadowed)
        v = surface.vertices
        f = surface.faces
        lo, hi = v.min(axis=0), v.max(axis=0)
        _, extent = local_frame(v) if v.size else (None, 0.0)
        size = max(float(np.linalg.norm(hi - lo)), extent)
        self.epsilon = EPSILON_REL * max(size, 1e-30)
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        self.face_normals = n.astype(np.float32)               # (F, 3) geometric normals
        # (PATTERNS, K, 2) stratified point sets of [0, 1)², the same for every frame
        rng = np.random.default_rng([0x5EED, self.samples])
        self.patterns = jittered_point_sets(PATTERNS, self.samples, rng)

    def frame(self, lights: Lights) -> "LightsFrame | None":
        """The frame's light term for ``lights`` (world frame, already rotated), None if none."""
        if lights is None or not len(lights):
            return None
        local = sample_uniform_cap(self.patterns, lights.solid_angle[:, None, None])
        # local: (n_l, P, K, 3) about each light's axis; the world table is sample-major
        table = np.einsum("lij,lpkj->lkpi", lights.frames(), local)    # (n_l, K, P, 3)
        planar = np.moveaxis(local, (3, 1), (1, 3))                       # (n_l, 3, K, P)
        return LightsFrame(self, lights, np.ascontiguousarray(table, dtype=np.float32),
                           np.ascontiguousarray(planar, dtype=np.float32))


class LightsFrame:
    """One frame of :class:`DirectLights`: shadow rays from every hit towards each light's
    cap, and their shaded result (see the module docstring)."""

    def __init__(self, owner: DirectLights, lights: Lights, table: np.ndarray,
                 local: np.ndarray):
        self.owner = owner
        self.lights = lights
        self.table = table                                      # (n_l, K, P, 3) float32 world
        self.local = local                                      # (n_l, 3, K, P) float32 planar
        self.frames = lights.frames().astype(np.float32)        # (n_l, 3, 3): t, b, d columns
        self.samples = owner.samples
        self.shadowed = owner.shadowed
        self.shadow_rays_per_hit = len(lights) * owner.samples if owner.shadowed else 0
        self.radiance = lights.radiance.astype(np.float32)      # (n_l, 3)

    def radiance_bound(self) -> float:
        """ρ/π · L · π sin²α summed over the lights, albedo ≤ 1: a bound of the light term."""
        return float(np.sum(self.lights.radiance.max(axis=1) * np.sin(self.lights.half_angle) ** 2))

    def shadow_rays(self, hits):
        """Rays towards each light from every hit (:meth:`rays_at` of the hits' positions,
        shading normals and triangles' normals); keeps the weights for :meth:`shade` in
        ``hits.scratch``."""
        if not self.shadowed or len(hits) == 0:
            return None
        normals = hits.normals                                     # (H, 3) float32
        fn = self.owner.face_normals[hits.prim]                    # (H, 3) float32
        rays, weights = self.rays_at(terminator_safe(hits), normals, fn, hits.samples,
                                     hits.seed)
        hits.scratch["lights"] = weights
        return rays

    def shade(self, hits, occluded) -> np.ndarray:
        """:meth:`shade_at` the hits: (3, H) float32."""
        weights = hits.scratch.pop("lights", None)
        return self.shade_at(hits.normals, hits.albedo, weights, occluded).T

    def rays_at(self, positions, normals, geometric, sample_ids, seed: int):
        """Shadow rays from points towards each light, and the cosine weights of their samples.

        positions (H, 3) float64, normals (H, 3) float32 unit shading normals, geometric (H, 3)
        float32 the surface's normals for the ray offset (turned here to the side of the
        shading normal), sample_ids (H,) int64 frame-wide indices choosing each point's
        pattern, seed : the render's seed. Returns ((origins (H, 3) float64 world points —
        the caster moves them into its local frame before rounding them to float32 —,
        directions (M, 3) float32, tfar ∞ — the lights are at infinity), weights): M =
        lights × K × H, light-
        major, then sample-major (ray (j, s, h) is sample s of point h towards light j, from
        origins[h]: :meth:`~prt_cli.raycast.RayCaster.occluded` takes origins shared by runs
        of rays, so the points are never copied K times), and weights[j] (K, H) float32 the
        c_s = max(0, n·ω_s). Every ray starts ε off the surface on the side of the shading
        normal: a light below the triangle's own plane is then hidden by it (as it is), not
        seen from inside the object. Samples below the shading horizon are traced too (their
        weight is 0): masking them out would cost more numpy work per ray than the few rays
        it saves.
        """
        fn = np.array(geometric, dtype=np.float32)
        fn[_dot(fn, normals) < 0] *= -1
        origins = positions + fn * self.owner.epsilon
        dirs, weights = [], []
        for j in range(len(self.lights)):
            pick = pattern_index(seed, sample_ids, j, PATTERNS)
            w = np.take(self.table[j], pick, axis=1)               # (K, H, 3) float32
            # n·ω_s from the samples' coordinates in the light's frame (t, b, d) and n's:
            # three gathers of contiguous rows, not a product over a length-3 axis
            nt = normals @ self.frames[j]                          # (H, 3): n·t, n·b, n·d
            c = np.take(self.local[j, 2], pick, axis=1) * nt[:, 2]     # (K, H)
            c += np.take(self.local[j, 0], pick, axis=1) * nt[:, 0]
            c += np.take(self.local[j, 1], pick, axis=1) * nt[:, 1]
            np.maximum(c, 0, out=c)
            dirs.append(w.reshape(-1, 3))
            weights.append(c)
        d = dirs[0] if len(dirs) == 1 else np.concatenate(dirs)
        return (origins, d, math.inf), weights

    def shade_at(self, normals, albedo, weights, occluded) -> np.ndarray:
        """ρ/π Σ_k L_k E_k(n) Σ_s V_s c_s / Σ_s c_s at points: (H, 3) float32. normals (H, 3)
        unit, albedo (H, 3); weights and occluded: :meth:`rays_at`'s weights and the answers
        to its rays (the ratio is 1 without shadow rays, when the lights are unshadowed)."""
        out = np.zeros((normals.shape[0], 3), dtype=np.float32)
        n_hit = normals.shape[0]
        k = self.samples
        for j in range(len(self.lights)):
            e = cap_irradiance(_dot(normals, self.lights.direction[j].astype(np.float32)),
                               self.lights.half_angle[j]).astype(np.float32)
            if self.shadowed:
                c = weights[j]                                     # (K, H)
                hidden = occluded[j * n_hit * k:(j + 1) * n_hit * k].reshape(k, n_hit)
                total = c.sum(axis=0)
                np.multiply(c, ~hidden, out=c)                     # the weights of rays seen
                seen = c.sum(axis=0)
                e *= np.divide(seen, total, out=np.zeros_like(seen), where=total > 0)
            out += (e / np.float32(math.pi))[:, None] * self.radiance[j]
        out *= albedo
        return out


def direct_light_at(surface, lights: Lights, positions, normals, geometric, albedo, *,
                    samples: int = LIGHT_SAMPLES, shadowed: bool = True, seed: int = 0,
                    caster=None, threads=None) -> np.ndarray:
    """The lights' direct exit radiance at points of ``surface``, (H, 3) float64:
    ρ/π Σ_k L_k ∫_cap V max(0, n·ω) dω with ``samples`` shadow rays per light from each point
    (``shadowed`` False: no rays, the closed form), as ``prt render`` shades a pixel.

    positions (H, 3) world points on the surface; normals (H, 3) unit shading normals;
    geometric (H, 3) unit normals the ray offset follows (:meth:`LightsFrame.rays_at`: the
    flat triangle's where the point has one); albedo (H, 3) linear. ``lights`` in the world
    frame (already rotated). caster : a :class:`~prt_cli.raycast.RayCaster` of the surface to
    trace with (default: one built here)."""
    from ..raycast import RayCaster

    frame = DirectLights(surface, samples, shadowed=shadowed).frame(lights)
    n_points = np.shape(positions)[0]
    if frame is None:
        return np.zeros((n_points, 3))
    normals = np.asarray(normals, dtype=np.float32)
    weights = occluded = None
    if shadowed:
        rays, weights = frame.rays_at(np.asarray(positions, dtype=np.float64), normals,
                                      np.asarray(geometric, dtype=np.float32),
                                      np.arange(n_points, dtype=np.int64), seed)
        if caster is None:
            with RayCaster(surface.vertices, surface.faces, threads=threads) as own:
                occluded = own.occluded(*rays)
        else:
            occluded = caster.occluded(*rays)
    return frame.shade_at(normals, np.asarray(albedo, dtype=np.float32), weights,
                          occluded).astype(np.float64)


def direct_light_at_vertices(mesh, lights: Lights, *, samples: int = LIGHT_SAMPLES,
                             shadowed: bool = True, seed: int = 0, threads=None) -> np.ndarray:
    """:func:`direct_light_at` every vertex of ``mesh`` (its albedo ρ, normals n), offset along
    its own normal: (V, 3) float64, what :func:`prt_cli.export.baked_colors` adds to the SH
    part."""
    from .surface import resolve_surface

    surface = resolve_surface(mesh, "vertex")
    return direct_light_at(surface, lights, surface.vertices, surface.normals, surface.normals,
                           surface.vertex_albedo, samples=samples, shadowed=shadowed,
                           seed=seed, threads=threads)
