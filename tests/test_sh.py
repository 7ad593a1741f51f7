"""SH core: reference values, orthonormality, addition theorem, zonal factors, windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import sh
from prt_cli.conventions import MAX_BANDS
from prt_cli.errors import ParameterError

#: CONVENTIONS §2 prints the constants to 6 decimals.
REFERENCE_TOL = 1e-6
#: Exact (Gauss–Legendre × trapezoid) quadrature leaves only float64 round-off.
ORTHONORMAL_TOL = 1e-10


def unit(n: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def exact_sphere_quadrature(n_bands: int):
    """Nodes and weights integrating every product Y_i Y_j (i, j < n²) exactly.

    Products are polynomials of degree ≤ 2(n−1) in cos θ times trig polynomials of order
    ≤ 2(n−1) in φ: Gauss–Legendre with n nodes is exact to degree 2n−1, and the trapezoid rule
    with 2n φ samples is exact for order < 2n.
    """
    z, wz = np.polynomial.legendre.leggauss(n_bands + 1)
    n_phi = 2 * n_bands + 2
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    Z, P = np.meshgrid(z, phi, indexing="ij")
    r = np.sqrt(1 - Z**2)
    dirs = np.stack([r * np.cos(P), r * np.sin(P), Z], axis=-1).reshape(-1, 3)
    w = (wz[:, None] * np.full(n_phi, 2 * np.pi / n_phi)[None, :]).reshape(-1)
    return dirs, w


def test_reference_values_match_conventions():
    d = unit(50)
    x, y, z = d.T
    expected = np.stack([
        0.282095 + 0 * x, -0.488603 * y, 0.488603 * z, -0.488603 * x,
        1.092548 * x * y, -1.092548 * y * z, 0.315392 * (3 * z * z - 1), -1.092548 * x * z,
        0.546274 * (x * x - y * y)], axis=1)
    np.testing.assert_allclose(sh.eval_sh(d, 3), expected, atol=REFERENCE_TOL)


def test_fast_evaluation_matches_textbook_formula():
    d = unit(300, seed=1)
    np.testing.assert_allclose(sh.eval_sh(d, 16), sh.eval_sh_slow(d, 16), atol=1e-10)


def scipy_real_sh(dirs: np.ndarray, n_bands: int) -> np.ndarray:
    """prt's real basis (conventions §2) from scipy's complex Y_l^m (Condon–Shortley phase
    included, its own recurrence): Y_lm = √2 Re Y_l^m, Y_l−m = √2 Im Y_l^m (m > 0)."""
    from scipy.special import sph_harm_y

    theta = np.arccos(np.clip(dirs[:, 2], -1.0, 1.0))
    phi = np.arctan2(dirs[:, 1], dirs[:, 0])
    out = np.empty((dirs.shape[0], n_bands * n_bands))
    for l in range(n_bands):
        for m in range(l + 1):
            y = sph_harm_y(l, m, theta, phi)
            if m == 0:
                out[:, sh.sh_index(l, 0)] = y.real
            else:
                out[:, sh.sh_index(l, m)] = math.sqrt(2.0) * y.real
                out[:, sh.sh_index(l, -m)] = math.sqrt(2.0) * y.imag
    return out


def test_evaluation_at_the_band_limit_matches_an_independent_library():
    # The textbook sum loses digits to cancellation beyond ~20 bands (4e-8 at 26, 4e-6 at
    # 32), so the reference at 32 bands is scipy's own recurrence; observed 4e-14.
    d = unit(300, seed=11)
    np.testing.assert_allclose(sh.eval_sh(d, MAX_BANDS), scipy_real_sh(d, MAX_BANDS),
                               atol=1e-12)


@pytest.mark.parametrize("n_bands", [16, MAX_BANDS])
def test_basis_is_orthonormal(n_bands):
    # 1,024 functions at 32 bands: observed max |gram − I| ≈ 3e-14.
    dirs, w = exact_sphere_quadrature(n_bands)
    y = sh.eval_sh(dirs, n_bands)
    gram = (y * w[:, None]).T @ y
    assert np.abs(gram - np.eye(n_bands * n_bands)).max() <= ORTHONORMAL_TOL


def test_addition_theorem():
    a, b = unit(200, seed=2), unit(200, seed=3)
    ya, yb = sh.eval_sh(a, 12), sh.eval_sh(b, 12)
    cos = np.sum(a * b, axis=1)
    for l in range(12):
        sl = slice(l * l, (l + 1) ** 2)
        lhs = np.sum(ya[:, sl] * yb[:, sl], axis=1)
        rhs = (2 * l + 1) / (4 * np.pi) * np.polynomial.legendre.legval(cos, [0] * l + [1])
        np.testing.assert_allclose(lhs, rhs, atol=1e-11)


def test_high_bands_stay_finite_and_bounded():
    # |Y_lm| ≤ sqrt((2l+1)/(4π)) for orthonormal real SH (addition theorem at a = b).
    y = sh.eval_sh(unit(500, seed=4), 40)
    assert np.all(np.isfinite(y))
    bound = np.sqrt((2 * sh.degrees(40) + 1) / (4 * np.pi)) * math.sqrt(2) + 1e-9
    assert np.all(np.abs(y) <= bound)


def test_clamped_cosine_factors_match_quadrature():
    # Funk–Hecke: Â_l = 2π ∫_0^1 t P_l(t) dt, integrated exactly by Gauss–Legendre on [0, 1].
    t, w = np.polynomial.legendre.leggauss(40)
    t, w = 0.5 * (t + 1), 0.5 * w
    numeric = [2 * np.pi * np.sum(w * t * np.polynomial.legendre.legval(t, [0] * l + [1]))
               for l in range(12)]
    np.testing.assert_allclose(sh.clamped_cosine_factors(12), numeric, atol=1e-12)
    np.testing.assert_allclose(sh.clamped_cosine_factors(3), [np.pi, 2 * np.pi / 3, np.pi / 4])


def test_legendre_table_reproduces_eval_sh():
    d = unit(100, seed=5)
    theta = np.arccos(d[:, 2])
    phi = np.arctan2(d[:, 1], d[:, 0])
    lam = sh.legendre_table(np.cos(theta), np.sin(theta), 8)
    y = sh.eval_sh(d, 8)
    for l in range(8):
        for m in range(-l, l + 1):
            am = abs(m)
            trig = 1.0 if m == 0 else math.sqrt(2) * (np.cos(m * phi) if m > 0 else np.sin(am * phi))
            np.testing.assert_allclose(lam[l, am] * trig, y[:, sh.sh_index(l, m)], atol=1e-12)


def test_index_helpers():
    assert sh.sh_index(0, 0) == 0 and sh.sh_index(1, -1) == 1 and sh.sh_index(2, 2) == 8
    assert list(sh.degrees(3)) == [0, 1, 1, 1, 2, 2, 2, 2, 2]
    assert list(sh.orders(2)) == [0, -1, 0, 1]
    assert sh.bands_from_coeffs(256) == 16
    with pytest.raises(ValueError):
        sh.bands_from_coeffs(10)


@pytest.mark.parametrize("bad", [0, -1, MAX_BANDS + 1, 2.5, "x"])
def test_check_bands_rejects_out_of_range(bad):
    with pytest.raises(ParameterError, match="^n_bands "):
        sh.check_bands(bad)


def test_windows_start_at_one_and_decrease():
    for kind in ("hann", "lanczos", "sinc"):
        w = sh.window_factors(8, kind)
        assert w[0] == 1.0
        assert np.all(np.diff(w) <= 1e-15) and np.all(w >= 0)
    assert np.all(sh.window_factors(5, "none") == 1)
    # A stronger window removes more: strength 2 zeroes bands l ≥ n/2.
    assert np.all(sh.window_factors(8, "hann", 2.0)[4:] == 0)
    with pytest.raises(ParameterError):
        sh.window_factors(4, "box")


def test_hann_window_removes_ringing_of_a_delta():
    # The SH truncation of a narrow light is negative somewhere; Hann windowing reduces that.
    n = 8
    d = np.array([[0.0, 0.0, 1.0]])
    delta = sh.eval_sh(d, n)[0][:, None]
    raw_min = sh.sphere_minimum(delta)[0]
    win_min = sh.sphere_minimum(sh.apply_window(delta, "hann"))[0]
    assert raw_min < 0 and abs(win_min) < 0.2 * abs(raw_min)


def test_irradiance_of_constant_light_is_pi():
    c = np.zeros((9, 1))
    c[0] = math.sqrt(4 * math.pi)
    e = sh.reconstruct(sh.irradiance_coeffs(c), unit(10))
    np.testing.assert_allclose(e, math.pi, atol=1e-12)
