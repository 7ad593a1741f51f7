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
