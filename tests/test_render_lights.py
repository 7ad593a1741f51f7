"""Split-off lights in the render (prt_cli.render.lights): the cap's irradiance in closed form,
shadows against an analytic occluder, rotation, determinism, and the CLI's --light-samples.

The references are computed here, independently of the renderer: the cap integrals by dense
quadrature in polar coordinates about the cap's axis, the visibility of a half-plane occluder
from the ray/plane intersection by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import formats, scenes
from prt_cli import render as R
from prt_cli.errors import ParameterError
from prt_cli.lights import Lights, solid_angle
from prt_cli.rotation import rotation_from_axis_angle

#: float32 shading of a value ~1: the lit side is exact up to rounding.
F32_TOL = 1e-5


def cap_quadrature(direction, alpha, weight, n_t=96, n_psi=512):
    """∫_cap weight(ω) dω by Gauss–Legendre in the angle t from the axis × the midpoint rule in
    azimuth: directions (n_t·n_psi, 3) and their solid-angle weights."""
    d = np.asarray(direction, float)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    x, w = np.polynomial.legendre.leggauss(n_t)
    t = 0.5 * alpha * (x + 1)
    wt = 0.5 * alpha * w * np.sin(t)
    psi = (np.arange(n_psi) + 0.5) / n_psi * 2 * math.pi
    T, P = np.meshgrid(t, psi, indexing="ij")
    dirs = (np.cos(T)[..., None] * d + (np.sin(T) * np.cos(P))[..., None] * e1
            + (np.sin(T) * np.sin(P))[..., None] * e2).reshape(-1, 3)
    weights = np.repeat(wt, n_psi) * (2 * math.pi / n_psi)
    return np.sum(weight(dirs) * weights, axis=-1)


_RING_NODES = np.polynomial.legendre.leggauss(200)


def ring_quadrature(cos_beta, alpha):
    """∫_cap max(0, n·ω) dω ring by ring: on the ring at angle t from the axis n·ω = a + b cos ψ
    (a = cos β cos t, b = sin β sin t), whose azimuthal integral is 2(a ψ₀ + b sin ψ₀),
    ψ₀ = acos(clip(−a/b)); then Gauss–Legendre in t on each side of the angle where the ring
    touches the horizon (t = |90° − β|), so the integrand is smooth on each piece."""
    beta = math.acos(cos_beta)
    kink = abs(math.pi / 2 - beta)
    cuts = [0.0] + ([kink] if 0 < kink < alpha else []) + [alpha]
    x, w = _RING_NODES
    total = 0.0
    for lo, hi in zip(cuts, cuts[1:]):
        t = lo + (hi - lo) * (x + 1) / 2
        a = math.cos(beta) * np.cos(t)
        b = math.sin(beta) * np.sin(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            psi0 = np.arccos(np.clip(np.where(b > 0, -a / b, np.sign(-a)), -1, 1))
        ring = np.where(b > 0, 2 * (a * psi0 + b * np.sin(psi0)), 2 * math.pi * np.maximum(a, 0))
        total += np.sum(w * ring * np.sin(t)) * (hi - lo) / 2
    return total


@pytest.mark.parametrize("alpha_deg", [0.27, 3.0, 20.0, 60.0, 90.0])
def test_cap_irradiance_is_the_cosine_integral_over_the_cap(alpha_deg):
    alpha = math.radians(alpha_deg)
    # from fully above the horizon, through straddling it, to fully below
    betas = np.radians(np.concatenate([np.linspace(0.0, 180.0, 73),
                                       [90 - alpha_deg + 1e-4, 90 + alpha_deg - 1e-4]]))
    got = R.cap_irradiance(np.cos(betas), alpha)
    ref = np.array([ring_quadrature(math.cos(b), alpha) for b in betas])
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-13 * alpha ** 2)
    # wholly above: π sin²α cos β; wholly below: 0
    assert got[0] == pytest.approx(math.pi * math.sin(alpha) ** 2, rel=1e-12)
    assert got[72] == 0.0
    # the quadrature itself against brute force over the cap (midpoint rule, kink and all)
    d = np.array([math.sin(betas[30]), math.cos(betas[30]), 0.0])
    brute = cap_quadrature(d, alpha, lambda w: np.maximum(0.0, w[:, 1]))
    assert brute == pytest.approx(ref[30], rel=1e-4)


# --------------------------------------------------------------------------- an analytic shadow

#: The light comes from 45° towards −x; a half-plane occluder at height H over x < −H casts its
#: shadow edge on the ground at x = 0 (a ray from (x, 0) towards the light reaches y = H at x − H).
TILT = math.radians(45.0)
LIGHT_DIR = np.array([-math.sin(TILT), math.cos(TILT), 0.0])
H = 1.0
RADIANCE = np.array([3.0, 2.0, 1.0])
WIDTH, HEIGHT = 200, 40            # the camera sees x ∈ [−0.5, 0.5] on the ground


def shadow_scene(albedo=1.0):
    ground = ([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    roof = ([[-20, H, -20], [-H, H, -20], [-H, H, 20], [-20, H, 20]], [[0, 1, 2], [0, 2, 3]])
    v = np.array(ground[0] + roof[0], float)
    f = np.array(ground[1] + [[a + 4 for a in t] for t in roof[1]])
    n = np.tile([0.0, 1.0, 0.0], (8, 1))
    return scenes.to_mesh(v, f, n, albedo=albedo)


CAMERA = R.look_at((0.0, 5.0, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0),
                   fov=math.degrees(2 * math.atan(0.5 / 5.0)))
#: ground x of each image column (the camera looks straight down, columns along +x)
COLUMN_X = ((np.arange(WIDTH) + 0.5) / WIDTH - 0.5) * 1.0


def render_shadow(alpha, rotation=None, light_dir=LIGHT_DIR, samples=None, transport=None,
                  threads=None, **kw):
    mesh = shadow_scene()
    t = transport if transport is not None else np.zeros((8, 1), np.float32)
    lights = Lights([light_dir], [RADIANCE], [solid_angle(alpha)])
    lighting = formats.Lighting(np.zeros((1, 3)), {}, None, lights)
    shading = {} if samples is None else {"light_samples": samples}
    with R.Renderer(mesh, t, shading=shading, threads=threads) as r:
        img = r.render(lighting, CAMERA, WIDTH, HEIGHT, rotation=rotation, **kw).image
    return img[..., :3]


def reference_profile(alpha):
    """(1/π) L ∫_cap V max(0, n·ω) dω at the ground points x, V = 0 where the ray meets the roof.
    The renderer starts its shadow rays ε above the ground (its documented offset, EPSILON_REL
    of the scene's size): from (x, ε) a ray reaches y = H at x + (H − ε) ω_x/ω_y, hidden below
    −H."""
    v = shadow_scene().vertices
    eps = R.lights.EPSILON_REL * max(np.linalg.norm(v.max(0) - v.min(0)), np.abs(v).max())
    out = []
    for x in COLUMN_X:
        def weight(w, x=x):
            visible = x + (H - eps) * w[:, 0] / w[:, 1] >= -H
            return visible * np.maximum(0.0, w[:, 1])
        out.append(cap_quadrature(LIGHT_DIR, alpha, weight, n_t=48, n_psi=256) / math.pi)
    return np.outer(out, RADIANCE)


def penumbra(alpha):
    """Ground x where the umbra ends and where the light is wholly seen: the cap's extreme
    rays in the plane of the tilt, θ = 45° ∓ α, meet the roof's edge."""
    return H * (math.tan(TILT - alpha) - 1), H * (math.tan(TILT + alpha) - 1)


@pytest.mark.parametrize("alpha_deg", [2.0, 0.27])
def test_a_half_plane_shadow_has_the_analytic_umbra_and_penumbra(alpha_deg):
    alpha = math.radians(alpha_deg)
    img = render_shadow(alpha)
    x0, x1 = penumbra(alpha)
    pixel = 1.0 / WIDTH
    umbra = COLUMN_X < x0 - pixel
    lit = COLUMN_X > x1 + pixel
    lit_value = RADIANCE * R.cap_irradiance(math.cos(TILT), alpha) / math.pi
    # wholly hidden: exactly black; wholly seen: the closed form, no noise at all
    assert np.all(img[:, umbra] == 0)
    np.testing.assert_allclose(img[:, lit], np.broadcast_to(lit_value, img[:, lit].shape),
                               rtol=F32_TOL)
    # the penumbra's width is the cap's: where the row mean crosses 10 % and 90 % of the lit
    # value, the same as for the reference, to a pixel
    ref = reference_profile(alpha)
    mean = img[..., 1].mean(axis=0)
    for level in (0.1, 0.9):
        x_img = np.interp(level, mean / lit_value[1], COLUMN_X)
        x_ref = np.interp(level, ref[:, 1] / lit_value[1], COLUMN_X)
        assert x_img == pytest.approx(x_ref, abs=pixel)
        assert x0 - pixel <= x_ref <= x1 + pixel
    # inside it, the mean over the rows (same x) equals the reference within the noise of the
    # 16 stratified samples per pixel: 4 standard errors of the row mean, plus the ratio
    # estimator's O(1/K) bias (the cosine varies by ~α tan 45° over the cap)
    cols = (COLUMN_X > x0 - pixel) & (COLUMN_X < x1 + pixel)
    mean = img[:, cols].mean(axis=0)
    err = np.abs(mean - ref[cols])
    stderr = img[:, cols].std(axis=0) / math.sqrt(HEIGHT)
    bias = 2 * alpha * lit_value / 16
    assert np.all(err <= 4 * stderr + bias + F32_TOL * lit_value), (err / lit_value).max()


def test_more_light_samples_less_noise_same_mean():
    alpha = math.radians(2.0)
    x0, x1 = penumbra(alpha)
    cols = (COLUMN_X > x0 + 0.01) & (COLUMN_X < x1 - 0.01)
    few = render_shadow(alpha, samples=4)[:, cols, 1]
    many = render_shadow(alpha, samples=64)[:, cols, 1]
    assert many.std(axis=0).mean() < 0.5 * few.std(axis=0).mean()
    ref = reference_profile(alpha)[cols, 1]
    assert np.abs(many.mean(axis=0) - ref).max() < np.abs(few.mean(axis=0) - ref).max() + 0.01


def test_the_lights_turn_with_the_rotation():
    """Rotating the lighting by R is rendering the lights at R d: outside the penumbra the two
    images are equal, inside it they agree within their noise."""
    r = rotation_from_axis_angle([0, 1, 0], 90.0)
    alpha = math.radians(2.0)
    rotated = render_shadow(alpha, rotation=r, light_dir=r.T @ LIGHT_DIR)
    direct = render_shadow(alpha)
    x0, x1 = penumbra(alpha)
    outside = (COLUMN_X < x0 - 0.005) | (COLUMN_X > x1 + 0.005)
    np.testing.assert_allclose(rotated[:, outside], direct[:, outside], rtol=F32_TOL, atol=0)
    inside = ~outside
    assert np.abs(rotated[:, inside].mean(axis=0) - direct[:, inside].mean(axis=0)).max() \
        < 0.05 * direct.max()
    # and an unrotated light at d0 lands somewhere else entirely
    assert np.abs(render_shadow(alpha, light_dir=r.T @ LIGHT_DIR) - direct).max() \
        > 0.5 * direct.max()


def test_an_unshadowed_bake_gets_unshadowed_lights():
    alpha = math.radians(2.0)
    t = formats.Transport(np.zeros((8, 1), np.float32), {"mode": "unshadowed"})
    img = render_shadow(alpha, transport=t)
    lit_value = RADIANCE * R.cap_irradiance(math.cos(TILT), alpha) / math.pi
    np.testing.assert_allclose(img, np.broadcast_to(lit_value, img.shape), rtol=F32_TOL)


def test_light_samples_do_not_depend_on_chunks_or_threads(monkeypatch):
    """Each sample picks its pattern by its frame-wide index: one thread or two, large chunks or
    small, the penumbra is the same. (One sample per pixel, at its centre: the pixel jitter of
    spp > 1 draws a stream per chunk. Across chunk sizes Embree's float32 barycentrics may
    differ in their last bit, so the images agree to rounding there, not bit for bit.)"""
    alpha = math.radians(2.0)
    a = render_shadow(alpha, seed=7)
    np.testing.assert_array_equal(a, render_shadow(alpha, seed=7, threads=1))
    monkeypatch.setattr(R.pixels, "CHUNK_SAMPLES", 1 << 11)
    np.testing.assert_allclose(render_shadow(alpha, seed=7), a, rtol=1e-6, atol=0)
    c = render_shadow(alpha, seed=8)
    assert np.abs(c - a).max() > 0.01 * a.max()   # another seed, other patterns


def test_light_samples_are_checked():
    for bad in (0, -3, R.MAX_LIGHT_SAMPLES + 1, 2.5, True):
        with pytest.raises(ParameterError) as info:
            R.check_light_samples(bad)
        assert info.value.params == ["light_samples"]


def test_the_sh_background_shows_the_sh_part_and_the_lights_as_discs():
    """--background sh is what the lighting holds: the SH part (the map without its lights)
    plus each light drawn as its disc (a uniform cap, conventions §7), rotated like both —
    never the lights' own SH, whose ringing would cover the sky."""
    from prt_cli import sh
    from prt_cli.rotation import rotate_coeffs

    alpha = math.radians(5.0)
    lights = Lights([LIGHT_DIR], [RADIANCE * 50], [solid_angle(alpha)])
    coeffs = np.zeros((16, 3))
    coeffs[0] = 1.0
    lighting = formats.Lighting(coeffs, {}, None, lights)
    up = R.look_at((0.0, 5.0, 0.0), (0.3, 10.0, 0.0), up=(0.0, 0.0, -1.0), fov=120)
    r = rotation_from_axis_angle([0, 0, 1], -30.0)
    with R.Renderer(shadow_scene(), np.zeros((8, 16), np.float32)) as ren:
        res = ren.render(lighting, up, 32, 24, background="sh", rotation=r)
    assert res.coverage == 0
    d = up.ray_dirs(32, 24, np.tile(np.arange(32) + 0.5, 24), np.repeat(np.arange(24) + 0.5, 32))
    expected = sh.reconstruct(rotate_coeffs(coeffs, r), d.astype(np.float64))
    inside = d @ (r @ lights.direction[0]) >= math.cos(alpha)
    assert 0 < inside.sum() < inside.size / 4                   # the disc is in the frame
    expected[inside] += lights.radiance[0]
    np.testing.assert_allclose(res.image[..., :3], expected.reshape(24, 32, 3), rtol=1e-4,
                               atol=1e-5)


# --------------------------------------------------------------------------- interreflection

def test_the_lights_sh_goes_through_the_indirect_part_only():
    """L_o = ρ [T·l + (T − T⁰)·l_L] + the lights' rays: with the direct part T⁰ kept beside the
    total T, the lights' own SH l_L adds only what bounced (conventions §5, §7)."""
    from prt_cli import sh

    mesh = shadow_scene()
    rng = np.random.default_rng(4)
    n = 3
    total = rng.normal(size=(8, n * n, 3)).astype(np.float32)
    direct = rng.normal(size=(8, n * n)).astype(np.float32)
    c = rng.normal(size=(n * n, 3))
    lights = Lights([[0.0, -1.0, 0.0]], [[4.0, 5.0, 6.0]], [0.3])
    t = formats.Transport(total, {"mode": "interreflected", "bounces": 2}, None,
                          {"direct": direct})
    shader = R.DiffuseShader(R.resolve_surface(mesh), t, per_channel=True)
    c_l = lights.sh(n)
    expected = np.einsum("vic,ic->vc", total, c) + np.einsum(
        "vic,ic->vc", total - direct[:, :, None], c_l)
    np.testing.assert_allclose(shader.vertex_light(c, c_l), expected, rtol=1e-5, atol=1e-5)
    frame = shader.frame(c, None, lights)
    assert frame.warnings == []
    np.testing.assert_allclose(frame.parts[0].table, shader.corner_table(c, c_l), rtol=1e-6)
    # without its direct part the same bake renders the lights' rays only, and says so
    old = formats.Transport(total, {"mode": "interreflected", "bounces": 2}, "old.prt.npz")
    frame = R.DiffuseShader(R.resolve_surface(mesh), old, per_channel=True).frame(c, None, lights)
    assert len(frame.warnings) == 1 and "old.prt.npz keeps no direct part" in frame.warnings[0]
    np.testing.assert_allclose(frame.parts[0].table, shader.corner_table(c), rtol=1e-6)
    # a shadowed (direct) transport has no indirect part and nothing to warn about
    flat = formats.Transport(total[..., 0], {"mode": "shadowed"})
    assert R.DiffuseShader(R.resolve_surface(mesh), flat).frame(c, None, lights).warnings == []
    assert sh.bands_from_coeffs(c_l.shape[0]) == n


def test_a_version_1_interreflected_transport_renders_with_lights_and_a_warning():
    from pathlib import Path

    from prt_cli.meshio import load_mesh

    v1 = Path(__file__).parent / "data" / "v1"
    mesh = load_mesh(v1 / "tiny.obj")
    t = formats.load_transport(v1 / "tiny.interreflected.prt.npz")
    coeffs = np.zeros((t.bands ** 2, 3))
    coeffs[0] = 1.0
    lighting = formats.Lighting(coeffs, {}, None,
                                Lights([[0.0, 1.0, 0.0]], [[5.0, 5.0, 5.0]], [0.01]))
    res = R.render(mesh, t, lighting, None, 24, 16)
    assert any("keeps no direct part" in w for w in res.warnings)
    assert np.isfinite(res.image).all() and res.coverage > 0
    res = R.render(mesh, t, formats.Lighting(coeffs, {}), None, 24, 16)
    assert not any("direct part" in w for w in res.warnings)


def test_baked_vertex_colours_carry_the_lights_and_their_shadows():
    """prt export's COLOR_0 (prt_cli.export.baked_colors): the SH part plus each light's direct
    light at the vertex, shadowed with rays; a vertex in the sphere's shadow gets only the SH
    part, a bare one the SH part + ρ/π L E(n) exactly."""
    from prt_cli.export import baked_colors

    v, f, n = scenes.merge(scenes.icosphere(2, 0.5, (0.0, 1.0, 0.0)),
                           scenes.plane_part(21, 4.0, 0.0))
    mesh = scenes.to_mesh(v, f, n, albedo=0.5)
    t = formats.Transport(np.zeros((len(v), 4), np.float32), {"mode": "shadowed"})
    coeffs = np.zeros((4, 3))
    coeffs[0] = 0.3
    alpha = math.radians(0.27)
    lights = Lights([[0.0, 1.0, 0.0]], [[1e3, 1e3, 1e3]], [solid_angle(alpha)])
    colours = baked_colors(mesh, t, formats.Lighting(coeffs, {}, None, lights))
    plane = np.arange(len(v)) >= len(scenes.icosphere(2)[0])
    under = plane & (np.hypot(v[:, 0], v[:, 2]) < 0.3)
    bare = plane & (np.hypot(v[:, 0], v[:, 2]) > 1.0)
    lit = 0.5 / math.pi * 1e3 * R.cap_irradiance(1.0, alpha)
    np.testing.assert_allclose(colours[bare], lit, rtol=1e-5)
    assert under.sum() >= 4 and np.all(colours[under] == 0)
    # an unshadowed transport: no shadow under the sphere either
    flat = formats.Transport(t.transport, {"mode": "unshadowed"})
    np.testing.assert_allclose(baked_colors(mesh, flat, formats.Lighting(coeffs, {}, None,
                                                                         lights))[under],
                               lit, rtol=1e-5)
