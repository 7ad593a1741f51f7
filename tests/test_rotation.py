"""Tests for prt_cli.rotation: 3×3 rotations, --rotate parsing and exact SH rotation.

Every SH test checks an identity against prt's own basis (``eval_sh``), so a sign, an order
or a direction mix-up in the Ivanic–Ruedenberg blocks cannot pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli.commands.options import PARAM_FLAGS
from prt_cli.conventions import MAX_BANDS
from prt_cli.errors import ParameterError
from prt_cli.rotation import (
    parse_rotation,
    rotate_coeffs,
    rotation_from_axis_angle,
    rotation_from_euler,
    rotation_from_quaternion,
    sh_rotation_blocks,
    sh_rotation_matrix,
    sh_rotation_matrix_slow,
)
from prt_cli.sh import eval_sh, fibonacci_sphere

#: Matrix identities (orthogonality, composition, identity) of blocks built by a few hundred
#: float64 multiply-adds per entry: observed ≤ 5e-15 at 16 bands and ≤ 3e-14 at 32 (the
#: recurrence's rounding grows about linearly with the band); 1e-12 still fails an entry that
#: is wrong in its twelfth digit.
BLOCK_TOL = 1e-12
#: SH function values Σ c_i Y_i(ω) with up to 1,024 unit-variance coefficients: each Y is
#: ≤ 2.3 and eval_sh itself is good to ~1e-13, observed error ≤ 1e-12 at 32 bands; 1e-10
#: leaves ample margin.
VALUE_TOL = 1e-10
#: 3×3 matrices from trigonometry in degrees (rounding of sin/cos and of π/180 only).
MATRIX_TOL = 1e-14
#: Least-squares fit of sh_rotation_matrix_slow, conditioned by 2n²+32 Fibonacci points.
SLOW_REFERENCE_TOL = 1e-10

MAX_TESTED_BANDS = MAX_BANDS
RY90 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # +z → +x
X, Y, Z = np.eye(3)


def random_rotations(seed: int, count: int) -> list[np.ndarray]:
    """Uniformly distributed rotations (normalised Gaussian quaternions)."""
    rng = np.random.default_rng(seed)
    return [rotation_from_quaternion(q) for q in rng.normal(size=(count, 4))]


def random_reflection(seed: int) -> np.ndarray:
    (r,) = random_rotations(seed, 1)
    return r @ np.diag([1.0, 1.0, -1.0])


def random_dirs(seed: int, count: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# --- 3×3 rotations ---------------------------------------------------------------------------


def test_positive_quarter_turns_are_right_handed():
    assert np.allclose(rotation_from_axis_angle(Y, 90) @ Z, X, atol=MATRIX_TOL)
    assert np.allclose(rotation_from_axis_angle(X, 90) @ Y, Z, atol=MATRIX_TOL)
    assert np.allclose(rotation_from_axis_angle(Z, 90) @ X, Y, atol=MATRIX_TOL)
    assert np.allclose(rotation_from_axis_angle(Y, 90), RY90, atol=MATRIX_TOL)


def test_euler_xyz_is_extrinsic_x_then_y_then_z():
    rx, ry, rz = 20.0, -35.0, 110.0
    expected = (
        rotation_from_axis_angle(Z, rz) @ rotation_from_axis_angle(Y, ry) @ rotation_from_axis_angle(X, rx)
    )
    assert np.allclose(rotation_from_euler((rx, ry, rz)), expected, atol=MATRIX_TOL)
    assert np.allclose(rotation_from_euler([rx, ry, rz], order="xyz"), expected, atol=MATRIX_TOL)


def test_euler_order_names_the_sequence_of_fixed_axes():
    rx, ry, rz = 20.0, -35.0, 110.0
    ax = {"x": (X, rx), "y": (Y, ry), "z": (Z, rz)}
    for order in ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx"):
        expected = np.eye(3)
        for name in order:
            expected = rotation_from_axis_angle(*ax[name]) @ expected
        assert np.allclose(rotation_from_euler((rx, ry, rz), order), expected, atol=MATRIX_TOL), order


def test_euler_axis_angle_and_quaternion_agree_on_the_same_rotation():
    axis = np.array([1.0, -2.0, 0.5])
    deg = 73.0
    k = axis / np.linalg.norm(axis)
    half = math.radians(deg) / 2
    q = np.concatenate([[math.cos(half)], math.sin(half) * k])
    r = rotation_from_axis_angle(axis, deg)
    assert np.allclose(rotation_from_quaternion(q), r, atol=MATRIX_TOL)
    assert np.allclose(rotation_from_quaternion(-3.0 * q), r, atol=MATRIX_TOL)  # sign and scale free
    # a single-axis Euler rotation is the axis-angle rotation about that axis
    assert np.allclose(rotation_from_euler((0, deg, 0)), rotation_from_axis_angle(Y, deg), atol=MATRIX_TOL)
    assert np.allclose(rotation_from_quaternion([1, 0, 0, 0]), np.eye(3), atol=MATRIX_TOL)


def test_constructed_rotations_are_proper_orthogonal():
    for r in [rotation_from_euler((10, 200, -45)), rotation_from_axis_angle((3, 1, 2), 250)] + random_rotations(0, 5):
        assert r.dtype == np.float64 and r.shape == (3, 3)
        assert np.allclose(r.T @ r, np.eye(3), atol=MATRIX_TOL)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=MATRIX_TOL)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: rotation_from_axis_angle((0, 0, 0), 10), "rotation axis must be non-zero"),
        (lambda: rotation_from_quaternion((0, 0, 0, 0)), "quaternion must be non-zero"),
        (lambda: rotation_from_euler((1, 2, 3), "xxz"), "Euler order must be a permutation of 'xyz'"),
        (lambda: rotation_from_euler((1, 2)), "Euler angles must be 3 numbers"),
        (lambda: rotation_from_axis_angle((1, 0, 0), float("nan")), "rotation angle must be finite"),
    ],
)
def test_bad_rotation_parameters_raise_parameter_error(call, message):
    with pytest.raises(ParameterError, match=message):
        call()


# --- parse_rotation ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        ("y:90", RY90),
        ("Y: 90", RY90),
        ("0,90,0", RY90),
        (" 0 , 90 , 0 ", RY90),
        ("axis:0,1,0,90", RY90),
        ("axis:0,5,0,90", RY90),
        (f"quat:{math.cos(math.pi / 4)},0,{math.sin(math.pi / 4)},0", RY90),
        ("QUAT:1,0,1,0", RY90),
        ("x:90", rotation_from_axis_angle(X, 90)),
        ("z:-30", rotation_from_axis_angle(Z, -30)),
        ("10,20,30", rotation_from_euler((10, 20, 30))),
        ("1e1,2e1,3e1", rotation_from_euler((10, 20, 30))),
    ],
)
def test_parse_rotation_forms_give_the_same_matrix(text, expected):
    r = parse_rotation(text)
    assert r.shape == (3, 3) and r.dtype == np.float64
    assert np.allclose(r, expected, atol=MATRIX_TOL)


@pytest.mark.parametrize("scale", [1e-300, 1e-160, 1e160, 1e300])
def test_parse_rotation_normalises_any_length_without_overflow(scale):
    """A quaternion or axis is normalised by its largest entry first: 1e300 squared overflows
    to inf (which made every such rotation the identity), 1e-300 squared underflows to 0."""
    q = np.array([1.0, 1.0, 0.0, 0.0]) * scale
    np.testing.assert_allclose(parse_rotation("quat:" + ",".join(repr(float(v)) for v in q)),
                               parse_rotation("x:90"), atol=1e-12)
    a = np.array([0.0, 2.0, 0.0]) * scale
    np.testing.assert_allclose(parse_rotation("axis:" + ",".join(repr(float(v)) for v in a) + ",90"),
                               parse_rotation("y:90"), atol=1e-12)


@pytest.mark.parametrize("turns", [1, 10 ** 6, 10 ** 12])
def test_parse_rotation_reduces_angles_exactly(turns):
    """Whole turns added to an angle change nothing (the reduction to one turn is exact;
    cos and sin of 10¹³ radians would keep only a few digits of the 30°)."""
    for form in ("y:{}", "axis:1,2,3,{}", "{},0,0"):
        np.testing.assert_allclose(parse_rotation(form.format(30 + 360 * turns)),
                                   parse_rotation(form.format(30)), atol=1e-12)


@pytest.mark.parametrize("text", [None, "", "   "])
def test_parse_rotation_of_nothing_is_identity(text):
    assert np.array_equal(parse_rotation(text), np.eye(3))


@pytest.mark.parametrize(
    "text, message",
    [
        ("10,20", "expected 3 comma-separated Euler angles RX,RY,RZ, got 2 in '10,20'"),
        ("10,20,30,40", "expected 3 comma-separated Euler angles"),
        ("10,,30", "expected 3 comma-separated Euler angles RX,RY,RZ, got 2"),
        ("10,abc,30", "'abc' is not a number in '10,abc,30'"),
        ("10,inf,30", "'inf' is not a finite number"),
        ("y:", "expected 1 comma-separated 'y:DEG' angle, got 0"),
        ("y:90,10", "expected 1 comma-separated 'y:DEG' angle, got 2"),
        ("w:90", "unknown form 'w' in 'w:90'; use RX,RY,RZ"),
        ("euler:1,2,3", "unknown form 'euler'"),
        ("axis:0,1,0", "expected 4 comma-separated 'axis:X,Y,Z,DEG' values, got 3"),
        ("axis:0,0,0,90", "rotation axis must be non-zero, got \\(0, 0, 0\\) in 'axis:0,0,0,90'"),
        ("quat:0,0,0,0", "quaternion must be non-zero"),
        ("quat:1,0,0", "expected 4 comma-separated 'quat:W,X,Y,Z' values, got 3"),
        ("y:nan", "'nan' is not a finite number"),
    ],
)
def test_parse_rotation_rejects_malformed_text_with_one_line(text, message):
    with pytest.raises(ParameterError, match=message) as info:
        parse_rotation(text)
    text_of_error = str(info.value)
    assert text_of_error.startswith("rotation: ")        # the API names its parameter
    assert info.value.render(PARAM_FLAGS).startswith("--rotate: ")   # the CLI, the flag
    assert "\n" not in text_of_error
    assert text_of_error.count("rotation:") == 1


def test_parse_rotation_rejects_non_text():
    with pytest.raises(ParameterError, match="^rotation: expected text"):
        parse_rotation(90)


# --- SH rotation blocks ------------------------------------------------------------------------


def test_block_shapes_follow_band_sizes():
    blocks = sh_rotation_blocks(RY90, 5)
    assert [b.shape for b in blocks] == [(2 * l + 1, 2 * l + 1) for l in range(5)]
    assert all(b.dtype == np.float64 for b in blocks)
    assert sh_rotation_blocks(RY90, 0) == []
    assert sh_rotation_matrix(RY90, 5).shape == (25, 25)


def test_identity_rotation_gives_identity_matrix():
    assert np.allclose(sh_rotation_matrix(np.eye(3), MAX_TESTED_BANDS), np.eye(MAX_TESTED_BANDS**2), atol=BLOCK_TOL)
    assert np.allclose(sh_rotation_matrix(parse_rotation("0,0,0"), 6), np.eye(36), atol=BLOCK_TOL)


def test_band1_block_is_r_in_prt_basis():
    # (Y1−1, Y10, Y11) = c(−y, z, −x): Y_1(Rω) = D_1 Y_1(ω) fixes D_1 entry by entry.
    (r,) = random_rotations(7, 1)
    p = np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0]], dtype=float)  # ω ↦ (−y, z, −x)
    assert np.allclose(sh_rotation_blocks(r, 2)[1], p @ r @ p.T, atol=BLOCK_TOL)


@pytest.mark.parametrize("seed", [1, 2])
def test_every_block_is_orthogonal_with_det_one(seed):
    for r in random_rotations(seed, 2):
        for l, d in enumerate(sh_rotation_blocks(r, MAX_TESTED_BANDS)):
            assert np.max(np.abs(d.T @ d - np.eye(2 * l + 1))) <= BLOCK_TOL, l
            assert np.linalg.det(d) == pytest.approx(1.0, abs=BLOCK_TOL), l


def test_blocks_compose_like_rotations():
    a, b = random_rotations(3, 2)
    da, db = sh_rotation_blocks(a, MAX_TESTED_BANDS), sh_rotation_blocks(b, MAX_TESTED_BANDS)
    dab = sh_rotation_blocks(a @ b, MAX_TESTED_BANDS)
    for l in range(MAX_TESTED_BANDS):
        assert np.max(np.abs(da[l] @ db[l] - dab[l])) <= BLOCK_TOL, l


def test_block_of_inverse_rotation_is_transpose():
    (r,) = random_rotations(4, 1)
    m, mt = sh_rotation_matrix(r, MAX_TESTED_BANDS), sh_rotation_matrix(r.T, MAX_TESTED_BANDS)
    assert np.max(np.abs(mt - m.T)) <= BLOCK_TOL


@pytest.mark.parametrize("n_bands", [8, MAX_TESTED_BANDS])
def test_rotated_coeffs_evaluate_to_function_at_inverse_rotated_direction(n_bands):
    # L'(ω) = L(R⁻¹ω): Σ c'_i Y_i(ω) = Σ c_i Y_i(Rᵀω) for orthogonal R (CONVENTIONS §4).
    rng = np.random.default_rng(n_bands)
    dirs = random_dirs(n_bands, 400)
    for r in random_rotations(10 + n_bands, 2):
        c = rng.normal(size=n_bands * n_bands)
        lhs = eval_sh(dirs, n_bands) @ rotate_coeffs(c, r)
        rhs = eval_sh(dirs @ r, n_bands) @ c  # row-wise Rᵀω
        assert np.max(np.abs(lhs - rhs)) <= VALUE_TOL


def test_rotation_beyond_the_band_limit_stays_exact():
    # The recurrence has no limit of its own: 40 bands (beyond MAX_BANDS) stay orthogonal and
    # exact, so the limit has margin.
    n_bands = 40
    (r,) = random_rotations(5, 1)
    blocks = sh_rotation_blocks(r, n_bands)
    assert max(np.max(np.abs(d.T @ d - np.eye(d.shape[0]))) for d in blocks) <= BLOCK_TOL
    c = np.random.default_rng(5).normal(size=n_bands * n_bands)
    dirs = random_dirs(6, 200)
    lhs = eval_sh(dirs, n_bands) @ rotate_coeffs(c, r)
    rhs = eval_sh(dirs @ r, n_bands) @ c
    assert np.max(np.abs(lhs - rhs)) <= VALUE_TOL


def test_recurrence_matches_least_squares_reference():
    (r,) = random_rotations(8, 1)
    fast = sh_rotation_matrix(r, 10)
    slow = sh_rotation_matrix_slow(r, 10)
    assert np.max(np.abs(fast - slow)) <= SLOW_REFERENCE_TOL  # incl. zero off-diagonal blocks


def test_y90_carries_light_from_plus_z_to_plus_x():
    n_bands = 8
    lobe = eval_sh(Z, n_bands)  # band-limited delta aimed at +z: coefficients Y_i(+z)
    rotated = rotate_coeffs(lobe, parse_rotation("y:90"))
    # exactly the lobe aimed at +x ...
    assert np.max(np.abs(rotated - eval_sh(X, n_bands))) <= VALUE_TOL
    # ... so its peak over the sphere is at +x, not at −x or ±z.
    dirs = np.concatenate([fibonacci_sphere(4000), np.eye(3), -np.eye(3)])
    values = eval_sh(dirs, n_bands) @ rotated
    peak = dirs[np.argmax(values)]
    assert np.allclose(peak, X, atol=1e-12)


def test_rotating_a_delta_moves_it_to_r_omega():
    # L = δ(ω − ω0) has c = Y(ω0); L'(ω) = L(R⁻¹ω) = δ(ω − Rω0) has c' = Y(Rω0).
    (r,) = random_rotations(9, 1)
    w0 = random_dirs(9, 1)[0]
    assert np.max(np.abs(rotate_coeffs(eval_sh(w0, 12), r) - eval_sh(r @ w0, 12))) <= VALUE_TOL


def test_rotate_coeffs_keeps_trailing_axes_and_returns_float64():
    (r,) = random_rotations(11, 1)
    c = np.random.default_rng(11).normal(size=(25, 3, 2)).astype(np.float32)
    out = rotate_coeffs(c, r)
    assert out.shape == c.shape and out.dtype == np.float64
    m = sh_rotation_matrix(r, 5)
    assert np.allclose(out[:, 1, 0], m @ c[:, 1, 0].astype(np.float64), atol=BLOCK_TOL)
    assert np.allclose(rotate_coeffs(c[:, 0, 0], r), out[:, 0, 0], atol=BLOCK_TOL)


def test_rotation_preserves_band_energy():
    (r,) = random_rotations(12, 1)
    c = np.random.default_rng(12).normal(size=(MAX_TESTED_BANDS**2, 3))
    out = rotate_coeffs(c, r)
    for l in range(MAX_TESTED_BANDS):
        s = slice(l * l, (l + 1) ** 2)
        assert np.allclose(np.sum(out[s] ** 2, axis=0), np.sum(c[s] ** 2, axis=0), rtol=BLOCK_TOL)


# --- reflections (det −1) ----------------------------------------------------------------------


def test_point_reflection_blocks_are_parity():
    for l, d in enumerate(sh_rotation_blocks(-np.eye(3), 9)):
        assert np.allclose(d, (-1) ** l * np.eye(2 * l + 1), atol=BLOCK_TOL)


def test_mirror_in_x_negates_odd_cosine_and_even_sine_terms():
    # x → −x is φ → π − φ: cos mφ gains (−1)^m, sin mφ gains −(−1)^m.
    n_bands = 6
    d = sh_rotation_matrix(np.diag([-1.0, 1.0, 1.0]), n_bands)
    m = np.concatenate([np.arange(-l, l + 1) for l in range(n_bands)])
    expected = np.where(m >= 0, (-1.0) ** m, -((-1.0) ** m))
    assert np.allclose(d, np.diag(expected), atol=BLOCK_TOL)


def test_reflected_coeffs_evaluate_to_function_at_reflected_direction():
    n_bands = MAX_TESTED_BANDS
    f = random_reflection(13)
    assert np.linalg.det(f) == pytest.approx(-1.0)
    c = np.random.default_rng(13).normal(size=n_bands * n_bands)
    dirs = random_dirs(14, 300)
    lhs = eval_sh(dirs, n_bands) @ rotate_coeffs(c, f)
    rhs = eval_sh(dirs @ f, n_bands) @ c  # F⁻¹ = Fᵀ
    assert np.max(np.abs(lhs - rhs)) <= VALUE_TOL


def test_reflection_blocks_are_orthogonal_with_det_parity_and_compose():
    f = random_reflection(15)
    (r,) = random_rotations(16, 1)
    df, dr = sh_rotation_blocks(f, MAX_TESTED_BANDS), sh_rotation_blocks(r, MAX_TESTED_BANDS)
    dfr = sh_rotation_blocks(f @ r, MAX_TESTED_BANDS)
    for l in range(MAX_TESTED_BANDS):
        assert np.max(np.abs(df[l].T @ df[l] - np.eye(2 * l + 1))) <= BLOCK_TOL, l
        assert np.linalg.det(df[l]) == pytest.approx((-1.0) ** l, abs=BLOCK_TOL), l
        assert np.max(np.abs(df[l] @ dr[l] - dfr[l])) <= BLOCK_TOL, l


# --- input checks ------------------------------------------------------------------------------


def test_nearly_orthogonal_float32_matrix_still_gives_orthogonal_blocks():
    (r,) = random_rotations(17, 1)
    blocks = sh_rotation_blocks(r.astype(np.float32), MAX_TESTED_BANDS)
    assert max(np.max(np.abs(d.T @ d - np.eye(d.shape[0]))) for d in blocks) <= BLOCK_TOL


@pytest.mark.parametrize(
    "matrix, message",
    [
        (np.eye(2), "shape \\(3, 3\\)"),
        (2.0 * np.eye(3), "not orthogonal"),
        (np.full((3, 3), np.nan), "non-finite"),
    ],
)
def test_non_rotation_matrices_are_refused(matrix, message):
    with pytest.raises(ValueError, match=message):
        sh_rotation_blocks(matrix, 3)


def test_coefficient_count_must_be_whole_bands():
    with pytest.raises(ValueError, match="not a whole number of bands"):
        rotate_coeffs(np.zeros(10), np.eye(3))
