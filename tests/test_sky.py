"""prt_cli.sky and ``prt sky``: frame, sun energy, Perez sky shape, ground, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import sky
from prt_cli.imageio import read_image

LUMA = np.array([0.2126, 0.7152, 0.0722])
#: Energy sums over a float32 map of 10⁴–10⁶ pixels with values from 1 to 10⁶.
ENERGY_RTOL = 1e-4


def luminance(img):
    return img @ LUMA


def expected_pixel(elevation, azimuth, w, h):
    """The sun's lat-long pixel from CONVENTIONS §3 inverted by hand.

    The sun direction (sin a cos e, sin e, cos a cos e) equals (sin φ sin θ, cos θ, −cos φ sin θ)
    for θ = 90° − e and φ = 180° − a.
    """
    theta = math.radians(90.0 - elevation)
    phi = math.radians(180.0 - azimuth) % (2 * math.pi)
    return int(phi / (2 * math.pi) * w), min(int(theta / math.pi * h), h - 1)


@pytest.mark.parametrize("elevation,azimuth", [(35, 40), (10, -60), (60, 90), (5, 180),
                                               (75, 200), (20, 0)])
def test_sun_is_the_brightest_pixel_at_the_requested_direction(elevation, azimuth):
    w, h = 256, 128
    img, info = sky.make_sky(w, sky.SkyParams(sun_elevation=elevation, sun_azimuth=azimuth))
    j, i = np.unravel_index(np.argmax(luminance(img)), (h, w))
    ei, ej = expected_pixel(elevation, azimuth, w, h)
    assert abs(j - ej) <= 1 and min(abs(i - ei), w - abs(i - ei)) <= 1
    np.testing.assert_allclose(info.sun_direction, sky.sun_direction(elevation, azimuth))


def test_azimuth_90_is_plus_x_at_a_quarter_of_the_width():
    w, h = 128, 64
    img, info = sky.make_sky(w, sky.SkyParams(sun_elevation=1.0, sun_azimuth=90.0))
    np.testing.assert_allclose(info.sun_direction, [math.cos(math.radians(1)), math.sin(math.radians(1)), 0], atol=1e-12)
    j, i = np.unravel_index(np.argmax(luminance(img)), (h, w))
    assert i == w // 4 - 1 or i == w // 4                        # u = ¼ → +x
    assert j == h // 2 - 1                                       # just above the horizon


@pytest.mark.parametrize("width", [64, 512])
def test_sun_disc_carries_exactly_its_radiance_times_solid_angle(width):
    p = sky.SkyParams(sun_elevation=40, sun_azimuth=25, turbidity=2.5)
    with_sun, info = sky.make_sky(width, p)
    no_sun, _ = sky.make_sky(width, sky.SkyParams(40, 25, 2.5, p.ground_albedo, 0.0))
    omega = sky.latlong_solid_angles(width, width // 2)[:, None, None]
    above = (np.arange(width // 2) < width // 4)[:, None, None]   # the ground changes too
    delta = ((with_sun - no_sun) * omega * above).sum(axis=(0, 1))
    np.testing.assert_allclose(delta, info.sun_radiance * info.sun_solid_angle, rtol=ENERGY_RTOL)
    # Solid angle of a 0.2667° disc, and the sun's normal illuminance = E₀ · transmittance.
    assert info.sun_solid_angle == pytest.approx(6.80e-5, rel=2e-3)
    e_normal = luminance(info.sun_radiance) * info.sun_solid_angle
    t = luminance(sky.sun_transmittance(40, 2.5))
    assert e_normal == pytest.approx(133.8 * t, rel=1e-6)
    assert 0.5 < t < 0.9                                         # a clear sky at 40°


def test_air_mass_darkens_and_reddens_a_low_sun():
    high = sky.sun_transmittance(60, 3)
    low = sky.sun_transmittance(3, 3)
    assert np.all(low < high)
    assert low[0] / low[2] > high[0] / high[2] > 1               # red survives, blue scatters


@pytest.mark.parametrize("turbidity", [2.0, 3.0, 5.0, 8.0])
@pytest.mark.parametrize("elevation", [10.0, 20.0, 45.0])
def test_horizon_is_brighter_than_zenith_at_equal_angle_from_the_sun(turbidity, elevation):
    # Perez gradation 1 + A·exp(B / cos θ) with A < 0, B < 0 grows towards the horizon. Compare
    # the zenith (γ = 90° − e) with the horizon point at the same angle γ from the sun,
    # azimuth Δ from it with cos e · cos Δ = sin e, so the scattering term is the same.
    p = sky.SkyParams(elevation, 0.0, turbidity)
    delta = math.acos(math.tan(math.radians(elevation)))
    dirs = np.array([[0.0, 1.0, 0.0], [math.sin(delta), 0.0, math.cos(delta)]])
    s = sky.sun_direction(elevation, 0.0)
    np.testing.assert_allclose(np.arccos(dirs @ s)[0], np.arccos(dirs @ s)[1], atol=1e-12)
    zenith, horizon = luminance(sky.sky_radiance(dirs, p))
    assert horizon > zenith


@pytest.mark.parametrize("turbidity", [2.0, 3.0])
def test_clear_sky_horizon_ring_outshines_the_zenith_for_a_low_sun(turbidity):
    w, h = 256, 128
    img, info = sky.make_sky(w, sky.SkyParams(20.0, 0.0, turbidity, sun_scale=0.0))
    y = luminance(img)
    assert y[h // 2 - 2].mean() > y[0].mean()                   # ring ~88° from the zenith
    # The zenith pixels carry Preetham's zenith luminance Y_z (up to the F(θ≈0) factor).
    assert y[0].mean() == pytest.approx(info.zenith_luminance, rel=0.02)


def test_zenith_luminance_matches_the_paper_formula_by_hand():
    # T = 3, sun at 35°: θs = 55°, χ = (4/9 − 3/120)(π − 2θs) = 0.512448, tan χ = 0.562577,
    # Y_z = (4.0453·3 − 4.9710)·0.562577 − 0.2155·3 + 2.4192 = 5.80351 kcd/m².
    y_z, x_z, y_zc = sky.zenith_values(3.0, math.radians(55.0))
    assert y_z == pytest.approx(5.80351, abs=1e-4)
    # Zenith chromaticity of a clear sky is bluish: below the D65 white point (0.3127, 0.3290).
    assert 0.2 < x_z < 0.3127 and 0.2 < y_zc < 0.329


def test_clear_sky_is_blue_and_circumsolar_sky_brightest():
    w, h = 256, 128
    img, _ = sky.make_sky(w, sky.SkyParams(35.0, 0.0, 2.5, sun_scale=0.0))
    zen = img[0].mean(axis=0)
    assert zen[2] > zen[1] > zen[0]
    y = luminance(img[: h // 2])
    j, i = np.unravel_index(np.argmax(y), y.shape)
    ei, ej = expected_pixel(35.0, 0.0, w, h)
    assert abs(j - ej) <= 2 and abs(i - ei) <= 2                  # aureole around the sun


def test_ground_is_lambertian_under_this_sky():
    w, h = 256, 128
    p = sky.SkyParams(30.0, 70.0, 3.0, ground_albedo=(0.3, 0.2, 0.1))
    img, info = sky.make_sky(w, p)
    d = sky.latlong_directions(w, h)
    omega = sky.latlong_solid_angles(w, h)[:, None]
    upper = d[..., 1] > 0
    sun_free, _ = sky.make_sky(w, sky.SkyParams(30.0, 70.0, 3.0, (0.3, 0.2, 0.1), 0.0))
    e_sky = np.einsum("hwc,hw->c", sun_free * upper[..., None], d[..., 1] * omega)
    e_sun = info.sun_radiance * info.sun_solid_angle * math.sin(math.radians(30.0))
    ground = img[~upper]
    np.testing.assert_allclose(ground, np.broadcast_to(np.array([0.3, 0.2, 0.1]) * (e_sky + e_sun)
                                                       / math.pi, ground.shape), rtol=1e-4)
    assert info.sun_illuminance == pytest.approx(luminance(e_sun), rel=1e-6)
    black, _ = sky.make_sky(w, sky.SkyParams(30.0, 70.0, 3.0, ground_albedo=(0, 0, 0)))
    assert np.all(black[~upper] == 0)


def test_latlong_solid_angles_sum_to_4pi_and_directions_follow_conventions():
    w, h = 64, 32
    assert sky.latlong_solid_angles(w, h).sum() * w == pytest.approx(4 * math.pi, rel=1e-12)
    d = sky.latlong_directions(w, h)
    np.testing.assert_allclose(d[h // 2, w // 2], [0, 0, 1], atol=0.06)      # centre → +z
    np.testing.assert_allclose(d[h // 2, w // 4], [1, 0, 0], atol=0.06)      # u = ¼ → +x
    assert d[0, 0, 1] > 0.99                                                 # top row → +y
    i, j = sky.latlong_pixel(d.reshape(-1, 3), w, h)
    assert np.all(i.reshape(h, w) == np.arange(w)[None]) and np.all(j.reshape(h, w) == np.arange(h)[:, None])


def test_scale_multiplies_every_pixel():
    a, _ = sky.make_sky(64, sky.SkyParams())
    b, _ = sky.make_sky(64, sky.SkyParams(scale=1e-3))
    np.testing.assert_allclose(b, a * 1e-3, rtol=1e-6)


@pytest.mark.parametrize("kw,param", [(dict(sun_elevation=-5), "sun_elevation"),
                                      (dict(sun_elevation=95), "sun_elevation"),
                                      (dict(turbidity=1.0), "turbidity"),
                                      (dict(turbidity=20), "turbidity"),
                                      (dict(ground_albedo=(2, 0, 0)), "ground_albedo"),
                                      (dict(sun_scale=-1), "sun_scale")])
def test_bad_parameters_are_refused_naming_the_parameter(kw, param):
    from prt_cli.commands.options import PARAM_FLAGS
    from prt_cli.errors import ParameterError

    with pytest.raises(ParameterError) as info:
        sky.make_sky(32, sky.SkyParams(**kw))
    # the API names its parameter; the command line renders the flag the user typed
    assert info.value.params[0] == param and str(info.value).startswith(param)
    assert info.value.render(PARAM_FLAGS).startswith("--" + param.replace("_", "-"))


@pytest.mark.parametrize("kw", [dict(scale=1e40), dict(sun_scale=1e40),
                                dict(sun_scale=1e308, scale=0.0),     # Inf · 0 = NaN
                                dict(scale=1e300, sun_scale=1e300)])   # float64 overflow
def test_scales_beyond_float32_are_refused_without_numpy_warnings(kw):
    import warnings

    from prt_cli.errors import ParameterError

    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # a RuntimeWarning fails the test
        with pytest.raises(ParameterError, match="float32") as exc:
            sky.make_sky(32, sky.SkyParams(**kw))
    assert exc.value.params == ["scale", "sun_scale"] and "\n" not in str(exc.value)


def test_largest_scale_that_fits_float32_is_accepted_and_finite():
    # The sun pixel of a 32-wide map is ~1.1e4 × the sun's radiance share: 1e30 fits.
    img, _ = sky.make_sky(32, sky.SkyParams(scale=1e30))
    assert np.all(np.isfinite(img)) and img.max() > 1e33


# --------------------------------------------------------------------------- CLI

def test_cli_writes_a_latlong_exr_in_prts_frame(prt, tmp_path):
    out = tmp_path / "sky.exr"
    # Azimuth 80° (not 90°, whose disc straddles a pixel edge): direction (sin 80 cos 30,
    # sin 30, cos 80 cos 30).
    res = prt("sky", "-o", out, "--width", 128, "--sun-elevation", 30, "--sun-azimuth", 80)
    assert res.exit_code == 0, res.output
    assert f"wrote {out}" in res.stdout and "direction 0.853,0.500,0.150" in res.stdout
    img = read_image(out)
    assert img.shape == (64, 128, 3)
    j, i = np.unravel_index(np.argmax(luminance(img)), (64, 128))
    assert (i, j) == expected_pixel(30, 80, 128, 64)
    ref, _ = sky.make_sky(128, sky.SkyParams(30, 80))
    np.testing.assert_allclose(img, ref, rtol=1e-6)


@pytest.mark.parametrize("args,needle", [(["--width", 63], "--width"),
                                         (["--width", 0], "--width"),
                                         (["--turbidity", 50], "--turbidity"),
                                         (["--sun-elevation", -1], "--sun-elevation"),
                                         (["--ground-albedo", "x"], "--ground-albedo"),
                                         (["--turbidity", "nan"], "--turbidity"),
                                         (["--sun-elevation", "inf"], "--sun-elevation"),
                                         (["--sun-azimuth", "nan"], "--sun-azimuth"),
                                         (["--scale", "1e40"], "float32"),
                                         (["--sun-scale", "1e40"], "float32"),
                                         (["--scale", "-1"], "--scale")])
def test_cli_bad_input_is_one_line_exit_2(prt, tmp_path, args, needle):
    out = tmp_path / "s.exr"
    res = prt("sky", "-o", out, *args)
    assert res.exit_code == 2 and needle in res.stderr and len(res.stderr.splitlines()) == 1
    assert "Warning" not in res.stderr
    assert not list(tmp_path.iterdir())


def test_cli_refuses_8bit_output(prt, tmp_path):
    res = prt("sky", "-o", tmp_path / "s.png")
    assert res.exit_code == 2 and "high dynamic range" in res.stderr
    assert not list(tmp_path.iterdir())


def test_cli_help_has_an_example(prt):
    res = prt("sky", "--help")
    assert res.exit_code == 0 and "prt sky -o scenes/sky.exr" in res.output


# --------------------------------------------------------------------------- the sun as a light

def test_the_sun_as_an_exact_light_and_the_sky_without_it(prt, tmp_path):
    from prt_cli import formats
    from prt_cli.envmap import EnvMap, load_envmap, project_envmap

    out, light = tmp_path / "sky.exr", tmp_path / "sky.light.npz"
    res = prt("sky", "-o", out, "--width", 256, "--sun-elevation", 30, "--sun-azimuth", 150,
              "--lighting", light, "--bands", 5)
    assert res.exit_code == 0, res.output
    lit = formats.load_lighting(light)
    params = sky.SkyParams(30, 150)
    with_sun, info = sky.make_sky(256, params)
    without, _ = sky.make_sky(256, params, sun_disc=False)
    # the light is the model's sun: direction, radiance, solid angle
    assert len(lit.lights) == 1
    np.testing.assert_allclose(lit.lights.direction[0], sky.sun_direction(30, 150), atol=1e-7)
    np.testing.assert_allclose(lit.lights.radiance[0], info.sun_radiance, rtol=1e-7)
    assert lit.lights.solid_angle[0] == pytest.approx(sky.sun_solid_angle(), rel=1e-7)
    # the coefficients are the map without its disc, whose ground is still sunlit
    np.testing.assert_allclose(lit.coeffs, project_envmap(EnvMap("latlong", "", image=without), 5),
                               rtol=1e-6, atol=1e-6)
    assert np.all(without <= with_sun) and without[70:].mean() == pytest.approx(
        with_sun[70:].mean(), rel=1e-6)         # the ground (rows below the horizon)
    # sky + sun: the energy of the full map (the disc carries exactly L_sun Ω_sun)
    full = project_envmap(load_envmap(out), 1)[0]
    np.testing.assert_allclose(lit.whole()[0], full, rtol=ENERGY_RTOL)
    # and what prt project estimates from the map agrees with the exact light
    res = prt("project", out, "-o", tmp_path / "est.npz", "--bands", 5)
    assert res.exit_code == 0 and "lights (auto): 1 split off" in res.stdout
    est = formats.load_lighting(tmp_path / "est.npz").lights
    assert math.degrees(math.acos(min(1.0, est.direction[0] @ lit.lights.direction[0]))) < 0.5
    np.testing.assert_allclose(est.energy[0], lit.lights.energy[0], rtol=0.01)


def test_no_sun_disc_and_sh_only_lighting_targets(prt, tmp_path):
    from prt_cli import formats

    res = prt("sky", "-o", tmp_path / "dome.exr", "--width", 64, "--no-sun-disc",
              "--lighting", tmp_path / "l.json", "--bands", 3)
    assert res.exit_code == 0, res.output
    img = read_image(tmp_path / "dome.exr")
    ref, _ = sky.make_sky(64, sky.SkyParams(), sun_disc=False)
    np.testing.assert_allclose(img, ref, rtol=1e-6)
    assert luminance(img).max() < 100              # no disc of ~10⁶ kcd/m²
    # JSON holds SH only: it gets the sky and the sun folded together, and says so
    assert "folded into its 3-band SH" in res.stderr
    coeffs, doc = formats.read_lighting_json(tmp_path / "l.json")
    assert doc["folded_lights"] == 1


@pytest.mark.parametrize("args, needle", [
    (["--lighting", "l.exr"], "a lighting file is named"),
    (["--lighting", "l.npz", "--bands", "0"], "--bands"),
    (["--lighting", "s.exr"], "s.exr"),
])
def test_lighting_bad_input_writes_nothing(prt, tmp_path, args, needle):
    args = [str(tmp_path / a) if a.startswith(("l.", "s.")) else a for a in args]
    res = prt("sky", "-o", tmp_path / "s.exr", "--width", 32, *args)
    assert res.exit_code == 2 and needle in res.stderr and len(res.stderr.splitlines()) == 1
    assert not list(tmp_path.iterdir())
