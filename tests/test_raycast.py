"""RayCaster (Embree) against an independent brute-force ray/triangle test in numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from prt_cli.raycast import FAR, RayCaster

#: Embree works in float32; hit distances/barycentrics agree with float64 brute force to a few ulp
#: of the scene size (unit-sized scenes here).
F32_TOL = 2e-5

#: Leak budget of the non-robust traversal: measured ~1–2 per million rays from inside a
#: closed icosphere (see raycast.py); 2e-5 leaves a ×10 margin but would catch a broken
#: scene (e.g. wrong winding/indices) that leaks percent-level.
NONROBUST_LEAK_RATE = 2e-5


def brute_force_closest(vertices, faces, origins, dirs):
    """Möller–Trumbore over every (ray, triangle) pair in float64: (prim, u, v, t)."""
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(dirs[:, None, :], e2[None])                   # (N, F, 3)
    det = np.einsum("nfk,fk->nf", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = origins[:, None, :] - v0[None]
        u = np.einsum("nfk,nfk->nf", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("nk,nfk->nf", dirs, q) * inv
        t = np.einsum("fk,nfk->nf", e2, q) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    t = np.where(ok, t, np.inf)
    prim = np.argmin(t, axis=1)
    tmin = t[np.arange(len(t)), prim]
    hit = np.isfinite(tmin)
    idx = np.arange(len(t))
    return (np.where(hit, prim, -1), u[idx, prim], v[idx, prim], tmin)


def random_rays(rng, n, spread=1.5):
    o = rng.uniform(-spread, spread, size=(n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d


@pytest.fixture(scope="module")
def blob():
    """A small, non-convex, closed mesh: a bumpy icosphere."""
    m = trimesh.creation.icosphere(subdivisions=2)
    r = 1.0 + 0.25 * np.sin(3 * m.vertices[:, 0]) * np.cos(2 * m.vertices[:, 1])
    return m.vertices * r[:, None], m.faces


def test_closest_hit_matches_brute_force(blob):
    v, f = blob
    rng = np.random.default_rng(1)
    o, d = random_rays(rng, 3000)
    with RayCaster(v, f, threads=2) as rc:
        h = rc.intersect(o, d)
    prim, u, w, t = brute_force_closest(v, f, o, d)
    hit = prim >= 0
    assert hit.sum() > 500 and (~hit).sum() > 200
    # Rays grazing an edge can legitimately pick either neighbour: compare distances always and
    # triangle ids where the brute-force choice is unambiguous.
    assert np.array_equal(h.prim >= 0, hit)
    assert np.allclose(h.t[hit], t[hit], atol=F32_TOL * 10)
    same = h.prim == prim
    assert same[hit].mean() > 0.995
    both = hit & same
    assert np.allclose(h.u[both], u[both], atol=F32_TOL * 10)
    assert np.allclose(h.v[both], w[both], atol=F32_TOL * 10)
    assert np.all(h.t[~hit] == np.float32(FAR))


def test_hit_point_from_barycentrics_equals_ray_point(blob):
    v, f = blob
    rng = np.random.default_rng(2)
    o, d = random_rays(rng, 5000)
    with RayCaster(v, f) as rc:
        h = rc.intersect(o, d)
    k = h.prim >= 0
    tri = v[f[h.prim[k]]]
    uu, vv = h.u[k, None], h.v[k, None]
    p_bary = (1 - uu - vv) * tri[:, 0] + uu * tri[:, 1] + vv * tri[:, 2]
    p_ray = o[k] + h.t[k, None] * d[k]
    assert np.abs(p_bary - p_ray).max() < 1e-4


def test_occluded_equals_closest_hit_within_tfar(blob):
    v, f = blob
    rng = np.random.default_rng(3)
    o, d = random_rays(rng, 20000)
    tfar = rng.uniform(0.05, 3.0, size=len(o))
    with RayCaster(v, f) as rc:
        occ = rc.occluded(o, d, tfar)
        h = rc.intersect(o, d)
        occ_inf = rc.occluded(o, d)
    expected = (h.prim >= 0) & (h.t < tfar)
    # Rays whose closest hit lies within float32 rounding of tfar may go either way.
    borderline = np.abs(h.t - tfar) < 1e-4
    assert np.array_equal(occ[~borderline], expected[~borderline])
    assert np.array_equal(occ_inf, h.prim >= 0)


def test_intersect_respects_tfar(blob):
    v, f = blob
    rng = np.random.default_rng(4)
    o, d = random_rays(rng, 5000)
    with RayCaster(v, f) as rc:
        full = rc.intersect(o, d)
        near = rc.intersect(o, d, tfar=0.5)
    keep = full.t < 0.5 - 1e-4
    assert np.array_equal(near.prim[keep], full.prim[keep])
    assert np.all(near.prim[full.t > 0.5 + 1e-4] == -1)


@pytest.mark.parametrize("robust", [True, False])
def test_rays_from_inside_closed_icosphere_all_hit(robust):
    m = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(5)
    n = 400_000
    # Half from random interior points, half from just inside the surface at vertices
    # (the bake's origins: p + ε·n with inward normals), where edges and vertices are nearby.
    o1 = rng.uniform(-0.5, 0.5, size=(n // 2, 3))
    vi = rng.integers(0, len(m.vertices), n // 2)
    nin = -m.vertex_normals[vi]
    o2 = m.vertices[vi] + 1e-4 * nin
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[n // 2:] *= np.sign((d[n // 2:] * nin).sum(1))[:, None]
    with RayCaster(m.vertices, m.faces, robust=robust) as rc:
        occ = rc.occluded(np.vstack([o1, o2]), d)
        hit = rc.intersect(np.vstack([o1, o2]), d).prim >= 0
    if robust:
        assert occ.all() and hit.all()
    else:
        assert (~occ).mean() <= NONROBUST_LEAK_RATE
        assert (~hit).mean() <= NONROBUST_LEAK_RATE


def test_results_do_not_depend_on_threads_or_chunking(blob):
    v, f = blob
    rng = np.random.default_rng(6)
    o, d = random_rays(rng, 50_000)
    with RayCaster(v, f, threads=1) as a, RayCaster(v, f, threads=2, chunk=777) as b:
        assert np.array_equal(a.occluded(o, d), b.occluded(o, d))
        ha, hb = a.intersect(o, d), b.intersect(o, d)
    for x, y in zip(ha, hb):
        assert np.array_equal(x, y)


def test_origins_shared_by_runs_of_rays(blob):
    """occluded(origins (m, 3), dirs (k·m, 3)): ray i starts at origins[i mod m], the same
    answers as with the origins spelled out (the render's shadow rays, sample-major)."""
    v, f = blob
    rng = np.random.default_rng(7)
    o, _ = random_rays(rng, 20_000)
    _, d = random_rays(rng, 5 * 20_000)
    for threads, chunk in ((1, 1 << 17), (2, 3001)):
        with RayCaster(v, f, threads=threads, chunk=chunk) as rc:
            assert np.array_equal(rc.occluded(o, d), rc.occluded(np.tile(o, (5, 1)), d))
            with pytest.raises(ValueError, match="origins has 7 rows"):
                rc.occluded(o[:7], d[:100])


def test_scale_is_bounding_box_diagonal():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0], [0, 0, 6.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    rc = RayCaster(v, f, threads=1)
    assert rc.scale == pytest.approx(7.0)
    assert rc.threads == 1
    rc.close()


def test_empty_batch_and_bad_shapes(blob):
    v, f = blob
    with RayCaster(v, f) as rc:
        assert rc.occluded(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
        assert rc.intersect(np.zeros((0, 3)), np.zeros((0, 3))).prim.shape == (0,)
        with pytest.raises(ValueError):
            rc.occluded(np.zeros((3, 3)), np.zeros((2, 3)))
        with pytest.raises(ValueError):
            rc.occluded(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError):
        RayCaster(v, np.zeros((0, 3), int))
    with pytest.raises(ValueError):
        RayCaster(v, np.array([[0, 1, len(v)]]))
    bad = v.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError):
        RayCaster(bad, f)


def test_hit_distances_stay_exact_up_to_max_coordinate_and_beyond_is_refused():
    # Embree's hit distance is a ratio of a triple product of coordinates (∝ x³): with a
    # power-of-two scale k it must be k times the unit scene's, bit for bit, as long as
    # float32 does not overflow. MAX_COORDINATE promises that.
    from prt_cli.raycast import MAX_COORDINATE

    m = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(8)
    d = rng.normal(size=(5000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.zeros_like(d)
    k = 2.0 ** math.floor(math.log2(MAX_COORDINATE))
    with RayCaster(m.vertices, m.faces, threads=1) as unit, \
            RayCaster(m.vertices * k, m.faces, threads=1) as big:
        a, b = unit.intersect(o, d), big.intersect(o, d)
        assert big.occluded(o, d).all()
    assert np.array_equal(a.prim, b.prim) and (b.prim >= 0).all()
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v)
    assert np.array_equal(a.t.astype(np.float64) * k, b.t.astype(np.float64))
    with pytest.raises(ValueError, match="float32"):
        RayCaster(m.vertices * MAX_COORDINATE * 1.01, m.faces)
