"""Sample/pdf/invert triples, point-set properties and tangent frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import sampling

#: Round trips are exact up to float64 rounding of sqrt/atan2.
ROUND_TRIP_TOL = 1e-12
#: Midpoint rule on a 400×400 grid over (cos θ, φ) integrates these smooth pdfs to ~1e-6.
QUADRATURE_TOL = 1e-5

WARPS = [
    (sampling.sample_cosine_hemisphere, sampling.cosine_hemisphere_pdf,
     sampling.invert_cosine_hemisphere),
    (sampling.sample_uniform_hemisphere, sampling.uniform_hemisphere_pdf,
     sampling.invert_uniform_hemisphere),
]
IDS = ["cosine", "uniform"]


@pytest.mark.parametrize("sample, pdf, invert", WARPS, ids=IDS)
def test_invert_undoes_sample(sample, pdf, invert):
    u = np.random.default_rng(0).random((1000, 2))
    w = sample(u)
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0, atol=ROUND_TRIP_TOL)
    assert np.all(w[:, 2] >= 0)
    assert np.allclose(invert(w), u, atol=1e-9)


@pytest.mark.parametrize("sample, pdf, invert", WARPS, ids=IDS)
def test_pdf_integrates_to_one_over_the_hemisphere(sample, pdf, invert):
    k = 400
    z = (np.arange(k) + 0.5) / k                 # cos θ
    phi = (np.arange(k) + 0.5) / k * 2 * math.pi
    Z, P = np.meshgrid(z, phi)
    r = np.sqrt(1 - Z**2)
    w = np.stack([r * np.cos(P), r * np.sin(P), Z], axis=-1).reshape(-1, 3)
    # dω = d(cos θ) dφ
    total = pdf(w).sum() * (1.0 / k) * (2 * math.pi / k)
    assert total == pytest.approx(1.0, abs=QUADRATURE_TOL)
    # and no density below the horizon
    assert np.all(pdf(w * [1, 1, -1]) == 0)


@pytest.mark.parametrize("sample, pdf, invert", WARPS, ids=IDS)
def test_pdf_is_the_inverse_jacobian_of_the_warp(sample, pdf, invert):
    # dω = |∂w/∂u₀ × ∂w/∂u₁| du, so the density per steradian is 1 / |∂w/∂u₀ × ∂w/∂u₁|.
    u = np.random.default_rng(1).uniform(0.05, 0.95, size=(200, 2))
    h = 1e-6
    du0 = (sample(u + [h, 0]) - sample(u - [h, 0])) / (2 * h)
    du1 = (sample(u + [0, h]) - sample(u - [0, h])) / (2 * h)
    area = np.linalg.norm(np.cross(du0, du1), axis=1)
    assert np.allclose(1.0 / area, pdf(sample(u)), rtol=1e-5)


def test_cosine_lattice_moments_match_the_density():
    # Under p = cos θ/π: E[cos θ] = 2/3, E[cos² θ] = 1/2, E[x] = E[y] = 0.
    w = sampling.sample_cosine_hemisphere(sampling.fibonacci_lattice(4096))
    assert w[:, 2].mean() == pytest.approx(2 / 3, abs=1e-4)
    assert (w[:, 2] ** 2).mean() == pytest.approx(0.5, abs=1e-6)
    assert abs(w[:, 0].mean()) < 1e-3 and abs(w[:, 1].mean()) < 1e-3


def _box_discrepancy(points, k=32):
    """max over anchored boxes [0,a)×[0,b) on a k×k grid of |fraction inside − a·b|."""
    a = np.arange(1, k + 1) / k
    inside = (points[:, None, None, 0] < a[:, None]) & (points[:, None, None, 1] < a[None, :])
    return np.abs(inside.mean(axis=0) - a[:, None] * a[None, :]).max()


def test_low_discrepancy_sets_beat_random_points():
    n = 1024
    rng = np.random.default_rng(2)
    d_random = _box_discrepancy(sampling.random_points(n, rng))
    for kind in ("lattice", "sobol", "jittered"):
        d = _box_discrepancy(sampling.point_set(kind, n, rng))
        assert d < d_random / 3, kind


def test_sobol_power_of_two_is_a_net():
    # A (0, m, 2)-net in base 2: every 2^a × 2^(m−a) elementary box holds exactly one point.
    n = 256
    p = sampling.sobol_points(n)
    for a in range(9):
        cx = np.floor(p[:, 0] * 2**a).astype(int)
        cy = np.floor(p[:, 1] * 2 ** (8 - a)).astype(int)
        assert len(set(zip(cx, cy))) == n


def test_jittered_points_have_one_point_per_cell():
    p = sampling.jittered_points(100, np.random.default_rng(3))
    cells = np.floor(p * 10).astype(int)
    assert len({tuple(c) for c in cells}) == 100
    q = sampling.jittered_points(90, np.random.default_rng(3))
    assert q.shape == (90, 2) and len({tuple(c) for c in np.floor(q * 10).astype(int)}) == 90


def test_cranley_patterson_keeps_points_in_the_unit_square():
    p = sampling.fibonacci_lattice(64)
    q = sampling.cranley_patterson(p, np.array([0.9, 0.75]))
    assert q.min() >= 0 and q.max() < 1
    assert np.allclose(np.sort(np.mod(q - [0.9, 0.75], 1.0), axis=0), np.sort(p, axis=0))


def test_tangent_frames_are_rotations_taking_z_to_the_normal():
    rng = np.random.default_rng(4)
    n = rng.normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[0] = [0, 0, 1]
    n[1] = [0, 0, -1]
    alpha = rng.uniform(0, 2 * math.pi, 500)
    r = sampling.tangent_frames(n, alpha)
    eye = np.einsum("vji,vjk->vik", r, r)
    assert np.allclose(eye, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)
    assert np.allclose(r[:, :, 2], n, atol=1e-12)
    # α only spins the tangent plane about n.
    r0 = sampling.tangent_frames(n)
    cos_a = np.einsum("vi,vi->v", r[:, :, 0], r0[:, :, 0])
    assert np.allclose(cos_a, np.cos(alpha), atol=1e-12)


def test_vertex_uniforms_do_not_depend_on_how_many_are_drawn():
    a = sampling.vertex_uniforms(7, 1000, 2, stream=1)
    b = sampling.vertex_uniforms(7, 300, 2, stream=1)
    assert np.array_equal(a[:300], b)
    assert not np.array_equal(a, sampling.vertex_uniforms(8, 1000, 2, stream=1))
    assert not np.array_equal(a, sampling.vertex_uniforms(7, 1000, 2, stream=2))


@pytest.mark.parametrize("start, n", [(0, 1), (1, 5), (299, 1), (700, 300), (999, 1)])
def test_vertex_uniforms_of_any_range_equal_those_rows_of_all(start, n):
    # Jump-ahead enters the stream at the range's first vertex: no draw for the vertices before.
    everything = sampling.vertex_uniforms(2**63 - 1, 1000, 3, stream=2)
    part = sampling.vertex_uniforms(2**63 - 1, n, 3, stream=2, start=start)
    assert part.tobytes() == everything[start:start + n].tobytes()


@pytest.mark.parametrize("n", [16, 20, 7])
def test_jittered_sets_from_uniforms_depend_on_their_own_row_only(n):
    u = np.random.default_rng(5).random((6, sampling.jittered_uniform_count(n)))
    sets = sampling.jittered_from_uniforms(u, n)
    assert sets.shape == (6, n, 2)
    for r in range(6):
        assert np.array_equal(sampling.jittered_from_uniforms(u[r:r + 1], n)[0], sets[r])


def test_unknown_point_set_is_refused():
    with pytest.raises(ValueError):
        sampling.point_set("halton", 16)


@pytest.mark.parametrize("n", [16, 20, 7])
def test_jittered_point_sets_put_one_point_in_each_chosen_cell(n):
    # The batched construction keeps the stratification of jittered_points in every set.
    import math

    sets = sampling.jittered_point_sets(50, n, np.random.default_rng(4))
    assert sets.shape == (50, n, 2) and np.all((sets >= 0) & (sets < 1))
    k = math.ceil(math.sqrt(n))
    cells = np.floor(sets[..., 0] * k) + k * np.floor(sets[..., 1] * k)
    for row in cells:
        assert len(np.unique(row)) == n  # no two points share a cell
    assert not np.allclose(sets[0], sets[1])  # independent sets
