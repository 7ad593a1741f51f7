"""prt_cli.lights: the container of conventions §7 and its cap geometry (inverse pairs
round-trip; validation names the parameter)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import lights as L
from prt_cli.errors import ParameterError
from prt_cli.lights import Lights

#: The sun seen from the earth: 0.53° across, so Ω = 2π(1 − cos 0.265°) ≈ 6.72e-5 sr.
SUN_HALF_ANGLE = math.radians(0.265)


def test_half_angle_and_solid_angle_are_inverse():
    alpha = np.array([1e-7, 1e-4, SUN_HALF_ANGLE, 0.1, 1.0, math.pi / 2])
    np.testing.assert_allclose(L.half_angle(L.solid_angle(alpha)), alpha, rtol=1e-14)
    omega = L.solid_angle(alpha)
    # the textbook form, exact enough above α = 1e-4 (below it 1 − cos α cancels)
    np.testing.assert_allclose(omega[1:], 2 * math.pi * (1 - np.cos(alpha[1:])), rtol=1e-7)
    assert omega[-1] == pytest.approx(2 * math.pi)                      # the hemisphere
    # A small cap is a disc of radius α: Ω ≈ π α² (the next term is relative −α²/12).
    assert omega[2] == pytest.approx(math.pi * SUN_HALF_ANGLE ** 2, rel=2e-6)


def test_azimuth_elevation_round_trip_and_frame():
    rng = np.random.default_rng(0)
    az = rng.uniform(-179, 180, 50)
    el = rng.uniform(-89, 89, 50)
    d = L.direction_from_azimuth_elevation(az, el)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(L.azimuth_elevation(d), np.stack([az, el], axis=1), atol=1e-9)
    # azimuth from +z towards +x, elevation above the horizon (+y up): conventions §1.
    np.testing.assert_allclose(L.direction_from_azimuth_elevation([0, 90, 0], [0, 0, 90]),
                               [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)


def test_angles_match_the_sky_sun():
    from prt_cli.sky import sun_direction

    for el, az in ((30, 150), (5, -40), (80, 0)):
        np.testing.assert_allclose(L.direction_from_azimuth_elevation(az, el)[0],
                                   sun_direction(el, az), atol=1e-12)


def test_irradiance_is_the_cap_integral_of_the_cosine():
    """E = ∫_cap L cos θ dω = L π sin²α (conventions §7); ≈ L Ω for a small cap."""
    omega = np.array([6.7e-5, 0.05, 1.0, 2 * math.pi])
    lights = Lights(np.tile([0.0, 1.0, 0.0], (4, 1)), np.ones((4, 3)), omega)
    alpha = lights.half_angle
    # ∫_0^α cos θ sin θ dθ · 2π, by quadrature.
    t = np.linspace(0, 1, 20001)[:, None] * alpha
    integrand = np.cos(t) * np.sin(t)
    quad = 2 * math.pi * np.trapezoid(integrand, t, axis=0)
    np.testing.assert_allclose(lights.irradiance[:, 0], quad, rtol=1e-7)
    assert lights.irradiance[0, 0] == pytest.approx(omega[0], rel=1e-4)
    assert lights.irradiance[3, 0] == pytest.approx(math.pi)


def test_rotation_moves_directions_like_the_lighting():
    # +90° about +y carries light from +z to +x (conventions §4).
    r = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    lights = Lights([[0.0, 0, 1]], [[1.0, 2, 3]], [0.1]).rotated(r)
    np.testing.assert_allclose(lights.direction, [[1.0, 0, 0]], atol=1e-15)
    np.testing.assert_array_equal(lights.radiance, [[1.0, 2, 3]])


def test_directions_are_renormalised_copies_and_read_only():
    d = np.array([[0.0, 0.6, 0.8 * (1 + 4e-6)]])
    lights = Lights(d, [[1.0, 1, 1]], [0.1])
    assert np.linalg.norm(lights.direction) == pytest.approx(1.0, abs=1e-15)
    d[0, 0] = 5.0
    assert lights.direction[0, 0] == 0.0
    with pytest.raises(ValueError):
        lights.radiance[0, 0] = 2.0


def test_no_lights():
    none = Lights.none()
    assert len(none) == 0 and none.azimuth_elevation().shape == (0, 2)
    assert {k: v.shape for k, v in none.to_arrays().items()} == {
        "lights_direction": (0, 3), "lights_radiance": (0, 3), "lights_solid_angle": (0,)}


@pytest.mark.parametrize("args, text", [
    (([1.0, 0, 0], [[1.0, 1, 1]], [0.1]), r"direction must be a \(K, 3\) array"),
    (([[1.0, 0, 0]], [[1.0, 1]], [0.1]), r"radiance must be a \(1, 3\) array like direction"),
    (([[1.0, 0, 0]], [[1.0, 1, 1]], 0.1), r"solid_angle must be a \(1,\) array like direction"),
    (([[1.0, 1, 0]], [[1.0, 1, 1]], [0.1]), "direction must be unit vectors .light 1: length "
                                            "1.414214"),
    (([[np.nan, 1, 0]], [[1.0, 1, 1]], [0.1]), "direction must be unit vectors"),
    (([[1.0, 0, 0]], [[1.0, -1, 1]], [0.1]), "radiance must be finite, >= 0 and <= 1e.30"),
    (([[1.0, 0, 0]], [[1.0, np.inf, 1]], [0.1]), "radiance must be finite"),
    (([[1.0, 0, 0]], [[1.0, 1e31, 1]], [0.1]), "radiance must be finite"),
    (([[1.0, 0, 0]], [[1.0, 1, 1]], [0.0]), r"solid_angle must be in \(0, 2 pi\] sr"),
    (([[1.0, 0, 0]], [[1.0, 1, 1]], [6.3]), r"solid_angle must be in \(0, 2 pi\] sr"),
    (([[1.0, 0, 0]], [[1.0, 1, 1]], [np.nan]), r"solid_angle must be in"),
])
def test_invalid_lights_name_the_parameter(args, text):
    with pytest.raises(ParameterError, match=text) as info:
        Lights(*args)
    assert info.value.params[0] in ("direction", "radiance", "solid_angle")


# --------------------------------------------------------------------------- cap sampling

#: Caps from a sun (6.7e-5 sr) to the hemisphere.
CAP_SOLID_ANGLES = [L.solid_angle(SUN_HALF_ANGLE), 0.05, 1.0, 2 * math.pi]
CAP_IDS = ["sun", "small", "large", "hemisphere"]


@pytest.mark.parametrize("omega", CAP_SOLID_ANGLES, ids=CAP_IDS)
def test_cap_invert_undoes_sample(omega):
    u = np.random.default_rng(0).random((2000, 2))
    w = L.sample_uniform_cap(u, omega)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-15)
    # every sample inside the cap: 1 − cos θ ≤ Ω/2π, also for the sun's 1e-5
    assert np.all((w[:, 0] ** 2 + w[:, 1] ** 2) / (1 + w[:, 2]) <= omega / (2 * math.pi) * (1 + 1e-12))
    np.testing.assert_allclose(L.invert_uniform_cap(w, omega), u, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("omega", CAP_SOLID_ANGLES, ids=CAP_IDS)
def test_cap_pdf_integrates_to_one_and_vanishes_outside(omega):
    # Midpoint rule in (s = 1 − cos θ, φ), dω = ds dφ, over twice the cap's extent: the cells
    # outside add nothing, and the cap's edge falls on a cell boundary (k even).
    k = 400
    s_max = min(2.0, 2 * omega / (2 * math.pi))
    s = (np.arange(k) + 0.5) / k * s_max
    phi = (np.arange(k) + 0.5) / k * 2 * math.pi
    S, P = np.meshgrid(s, phi)
    sin_t = np.sqrt(S * (2 - S))
    w = np.stack([sin_t * np.cos(P), sin_t * np.sin(P), 1 - S], axis=-1).reshape(-1, 3)
    total = L.uniform_cap_pdf(w, omega).sum() * (s_max / k) * (2 * math.pi / k)
    assert total == pytest.approx(1.0, rel=1e-9)
    outside = L.uniform_cap_pdf(w, omega).reshape(k, k)[:, s > omega / (2 * math.pi)]
    assert np.all(outside == 0)


@pytest.mark.parametrize("omega", CAP_SOLID_ANGLES[1:], ids=CAP_IDS[1:])
def test_cap_pdf_is_the_inverse_jacobian_of_the_warp(omega):
    u = np.random.default_rng(1).uniform(0.05, 0.95, size=(200, 2))
    h = 1e-6
    du0 = (L.sample_uniform_cap(u + [h, 0], omega) - L.sample_uniform_cap(u - [h, 0], omega)) / (2 * h)
    du1 = (L.sample_uniform_cap(u + [0, h], omega) - L.sample_uniform_cap(u - [0, h], omega)) / (2 * h)
    area = np.linalg.norm(np.cross(du0, du1), axis=1)
    np.testing.assert_allclose(1.0 / area, L.uniform_cap_pdf(L.sample_uniform_cap(u, omega), omega),
                               rtol=1e-5)


def test_lights_sample_their_own_caps_in_the_world():
    d = L.direction_from_azimuth_elevation([40.0, -120.0, 0.0], [35.0, 5.0, -89.0])
    omega = np.array([L.solid_angle(SUN_HALF_ANGLE), 0.02, 0.3])
    lights = Lights(d, np.ones((3, 3)), omega)
    frames = lights.frames()
    np.testing.assert_allclose(frames @ frames.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (3, 3, 3)),
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-15)
    np.testing.assert_allclose(frames[:, :, 2], d, atol=1e-15)
    rng = np.random.default_rng(2)
    w = lights.sample(rng.random((3, 20000, 2)))
    cos = np.einsum("kmi,ki->km", w, d)
    alpha = lights.half_angle
    assert np.all(np.arccos(np.clip(cos, -1, 1)) <= alpha[:, None] * (1 + 1e-6) + 1e-7)
    # uniform on the cap: E[1 − cos θ] = (1 − cos α)/2 = Ω/4π
    np.testing.assert_allclose((1 - cos).mean(axis=1), omega / (4 * math.pi),
                               rtol=0.02)


# --------------------------------------------------------------------------- SH projection

def test_cap_zonal_factors_match_the_closed_form():
    """k_l = 2π (P_{l−1}(x) − P_{l+1}(x))/(2l+1), x = cos α (l ≥ 1), k_0 = Ω: the closed form
    is accurate for large caps, where its cancellation costs nothing."""
    omega = np.array([0.05, 0.5, 2.0, 2 * math.pi])
    x = 1 - omega / (2 * math.pi)
    n = 16
    k = L.cap_zonal_factors(omega, n)
    p = L.legendre_polynomials(x, n + 1)
    closed = np.empty_like(k)
    closed[:, 0] = omega
    for l in range(1, n):
        closed[:, l] = 2 * math.pi * (p[l - 1] - p[l + 1]) / (2 * l + 1)
    np.testing.assert_allclose(k, closed, rtol=1e-9, atol=1e-13)
    # the hemisphere: ∫_0^1 P_l = 0 for even l > 0
    assert np.all(np.abs(k[3, 2::2]) < 1e-14)


def test_small_caps_are_point_lights_in_sh():
    """As Ω → 0 the cap's SH is L Ω Y(d): with s = 1 − cos α = Ω/2π, Taylor's series of P_l
    at 1 (P_l'(1) = l(l+1)/2, P_l''(1) = (l−1)l(l+1)(l+2)/8) gives
    k_l/Ω = 1 − l(l+1)s/4 + (l−1)l(l+1)(l+2)s²/48 + O(s³)."""
    omega = L.solid_angle(SUN_HALF_ANGLE)
    k = L.cap_zonal_factors([omega], 16)[0]
    l = np.arange(16)
    s = omega / (2 * math.pi)
    series = 1 - l * (l + 1) * s / 4 + (l - 1) * l * (l + 1) * (l + 2) * s**2 / 48
    # the O(s³) term is below l⁶s³/100 ≈ 1.4e-11 at l = 15
    np.testing.assert_allclose(k / omega, series, rtol=1e-10)


def test_lights_sh_is_the_integral_over_each_cap():
    """Brute force: a dense spherical Fibonacci set, the points inside each cap summed with
    weight 4π/N (independent of the cap sampler and the zonal factors)."""
    from prt_cli import sh

    d = L.direction_from_azimuth_elevation([70.0, -150.0], [20.0, 60.0])
    lights = Lights(d, [[1.0, 2.0, 3.0], [0.5, 0.25, 4.0]], [0.6, 1.5])
    n = 6
    pts = sh.fibonacci_sphere(1 << 21)
    brute = np.zeros((n * n, 3))
    for k in range(2):
        inside = pts[pts @ d[k] >= math.cos(lights.half_angle[k])]
        brute += np.outer(sh.eval_sh(inside, n).sum(axis=0) * 4 * math.pi / len(pts),
                          lights.radiance[k])
    got = lights.sh(n)
    # the boundary of a cap holding ~10⁵ points is resolved to ~1/√N of its ring: 1e-3
    assert np.abs(got - brute).max() <= 2e-3 * np.abs(brute).max()
    # band 0 is exactly the energy: Σ L Ω / √(4π)
    np.testing.assert_allclose(got[0], lights.energy.sum(axis=0) / math.sqrt(4 * math.pi),
                               rtol=1e-14)
    assert np.all(Lights.none().sh(3) == 0) and Lights.none().sh(3).shape == (9, 3)


def test_lights_sh_rotates_like_the_lighting():
    from prt_cli.rotation import rotate_coeffs, rotation_from_euler

    lights = Lights(L.direction_from_azimuth_elevation([10.0], [45.0]), [[3.0, 2.0, 1.0]], [0.2])
    r = rotation_from_euler([20.0, -70.0, 35.0])
    np.testing.assert_allclose(lights.rotated(r).sh(8), rotate_coeffs(lights.sh(8), r),
                               atol=1e-12)
