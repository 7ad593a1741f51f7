"""Transport identities: closed form vs brute force, contact shadows, white furnace, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import asset
from prt_cli import scenes, sh, transport
from prt_cli.errors import ParameterError
from prt_cli.meshio import Mesh, load_mesh
from prt_cli.raycast import RayCaster

Y00 = 0.5 / math.sqrt(math.pi)
SQRT_4PI = math.sqrt(4 * math.pi)

#: Transport is stored as float32: ~6e-8 relative, a few 1e-8 absolute for |T| < 1.
F32 = 2e-7
#: Agreement with an independent Monte Carlo estimate: 5 standard errors (false alarm < 1e-6
#: per coefficient) plus the tessellation error of the mesh against the analytic shape.
N_SIGMA = 5.0
#: A 2,562-vertex icosphere is inscribed in its sphere: its silhouette seen from the plane is
#: up to ~0.2 % smaller, which moves T_00 of plane vertices by < 1e-3 (measured: 5.6e-4 at most,
#: with the 4,096-sample bake of the contact tests).
TESSELLATION_TOL = 1e-3


# --------------------------------------------------------------------------- scenes

def make_mesh(v, f, n=None, albedo=1.0):
    """:func:`prt_cli.scenes.to_mesh` with a white albedo unless given."""
    return scenes.to_mesh(v, f, n, albedo=albedo)


def sphere_on_plane(sub: int = 4, plane_n: int = 41, albedo=1.0, size: float = 8.0):
    """A unit icosphere centred at (0, 1, 0) resting on a size × size plane y = 0 of
    plane_n² vertices (:func:`prt_cli.scenes.sphere_on_plane` is size 6), as a Mesh.
    Returns (mesh, number of sphere vertices)."""
    sphere = scenes.icosphere(sub, centre=(0.0, 1.0, 0.0))
    mesh = make_mesh(*scenes.merge(sphere, scenes.plane_part(plane_n, size, 0.0)), albedo=albedo)
    return mesh, len(sphere[0])


def open_box(n: int = 9):
    """The unit cube [0, 1]³ without its top (y = 1): five n×n walls facing inwards."""
    return make_mesh(*scenes.open_box(n, size=1.0, centre=(0.5, 0.5, 0.5), open_side="+y"))


def blob(sub: int = 3):
    """:func:`prt_cli.scenes.blob`, a bumpy, non-convex closed surface, as a white Mesh."""
    return make_mesh(*scenes.blob(sub))


# --------------------------------------------------------------------------- independent code

def unit_rows(a):
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def ray_hits_unit_sphere(origin, dirs, centre=(0.0, 1.0, 0.0)):
    """Analytic ray/sphere test (radius 1): (hit (N,) bool, t (N,))."""
    oc = origin - np.asarray(centre)
    b = dirs @ oc
    c = oc @ oc - 1.0
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return (disc > 0) & (t > 0), t


# --------------------------------------------------------------------------- unshadowed

def test_unshadowed_closed_form_equals_brute_force_monte_carlo():
    nb = 5
    rng = np.random.default_rng(10)
    normals = unit_rows(rng.normal(size=(6, 3)))
    mesh = make_mesh(np.zeros((6, 3)), np.array([[0, 1, 2]]), normals)
    closed = transport.bake_unshadowed(mesh, nb)
    n_mc = 400_000
    w = unit_rows(rng.normal(size=(n_mc, 3)))              # uniform on the sphere, p = 1/4π
    y = sh.eval_sh_slow(w, nb)                              # the textbook SH, not the fast path
    for v in range(6):
        f = y * (np.maximum(0.0, w @ normals[v]) / math.pi)[:, None] * (4 * math.pi)
        est, se = f.mean(axis=0), f.std(axis=0) / math.sqrt(n_mc)
        assert np.all(np.abs(closed[v] - est) < N_SIGMA * se + F32), v


@pytest.mark.parametrize("nb", [1, 2, 3, 4, 8, 16])
def test_white_furnace_unshadowed_sum_is_one(nb):
    rng = np.random.default_rng(nb)
    normals = unit_rows(rng.normal(size=(200, 3)))
    mesh = make_mesh(np.zeros((200, 3)), np.array([[0, 1, 2]]), normals)
    t = transport.bake_unshadowed(mesh, nb)
    coeffs = np.zeros(nb * nb)
    coeffs[0] = SQRT_4PI                                    # constant radiance 1
    assert np.allclose(t @ coeffs, 1.0, atol=1e-6)


@pytest.mark.parametrize("nb", [2, 4, 9, 16])
def test_rotate_to_world_equals_evaluating_rotated_directions(nb):
    rng = np.random.default_rng(11)
    normals = unit_rows(rng.normal(size=(40, 3)))
    normals[0] = [0, 0, 1]
    normals[1] = [0, 0, -1]
    alpha = rng.uniform(0, 2 * math.pi, 40)
    w = unit_rows(rng.normal(size=(40, 3)))
    from prt_cli.sampling import normal_angles, tangent_frames

    theta, phi = normal_angles(normals)
    got = transport.rotate_to_world(sh.eval_sh(w, nb), theta, phi, alpha)
    expected = sh.eval_sh(np.einsum("vij,vj->vi", tangent_frames(normals, alpha), w), nb)
    assert np.allclose(got, expected, atol=1e-12)


# --------------------------------------------------------------------------- shadowed

@pytest.mark.parametrize("sampler", ["lattice", "lattice-cp", "random"])
@pytest.mark.parametrize("cv", [True, False])
def test_shadowed_on_convex_mesh_equals_unshadowed(sampler, cv):
    mesh = make_mesh(*scenes.icosphere(3))
    samples = 256
    shadowed = transport.bake(mesh, "shadowed", 3, samples, seed=1, sampler=sampler,
                              control_variate=cv).transport
    closed = transport.bake_unshadowed(mesh, 3)
    if cv:
        # The control variate leaves only the blocked part to estimate: none on a convex mesh.
        assert np.allclose(shadowed, closed, atol=F32)
    else:
        # Plain (1/S) Σ Y(ω): per-coefficient sampling error. |Y_lm| ≤ √((2l+1)/4π) ≈ 0.63 for
        # l ≤ 2, so i.i.d. samples have σ ≤ 0.63/√S; the lattice is far below that.
        err = np.abs(shadowed - closed)
        bound = N_SIGMA * 0.63 / math.sqrt(samples)
        assert err.max() < bound
        assert np.sqrt(np.mean(err**2)) < bound / N_SIGMA
        if sampler != "random":
            assert err.max() < 0.1 * bound


@pytest.mark.parametrize("cv", [True, False])
def test_shadowed_band0_never_exceeds_unshadowed(cv):
    mesh = blob()
    t = transport.bake(mesh, "shadowed", 2, 64, seed=2, control_variate=cv).transport
    assert np.all(t[:, 0] <= Y00 + F32)
    assert t[:, 0].min() < 0.9 * Y00                       # the blob does shadow itself


@pytest.fixture(scope="module")
def contact_scene():
    mesh, n_sphere = sphere_on_plane()
    t = transport.bake(mesh, "shadowed", 3, 4096, seed=5).transport
    return mesh, n_sphere, t


def test_plane_near_contact_loses_the_spheres_form_factor(contact_scene):
    # From a plane point at distance r from the contact point the unit sphere subtends a cap of
    # half-angle β, sin β = 1/d (d = √(r² + 1)), whose centre is at angle γ from the normal
    # with cos γ = 1/d; the cap just touches the horizon, so its cosine-weighted fraction of the
    # hemisphere (the differential-area-to-sphere form factor) is sin²β cos γ = 1/d³.
    mesh, ns, t = contact_scene
    p = mesh.vertices[ns:]
    r = np.hypot(p[:, 0], p[:, 2])
    sel = (r > 0.15) & (r < 2.5)
    d = np.sqrt(r[sel] ** 2 + 1)
    expected = Y00 * (1 - d**-3)
    err = t[ns:][sel, 0] - expected
    assert sel.sum() > 200
    assert np.abs(err).max() < TESSELLATION_TOL
    # The vertices nearest the contact lose the most: more than half of the hemisphere's weight
    # inside r < 0.4 (1/d³ > 0.8).
    assert np.all(t[ns:][sel & (r < 0.4), 0] < 0.25 * Y00)


def test_plane_near_contact_matches_brute_force_for_every_coefficient(contact_scene):
    mesh, ns, t = contact_scene
    nb = 3
    p = mesh.vertices[ns:]
    r = np.hypot(p[:, 0], p[:, 2])
    picks = np.nonzero((r > 0.15) & (r < 1.5))[0][::25]
    rng = np.random.default_rng(12)
    n_mc = 200_000
    for i in picks:
        # Independent estimator: uniform directions on the upper hemisphere, analytic sphere.
        w = unit_rows(rng.normal(size=(n_mc, 3)))
        w[:, 1] = np.abs(w[:, 1])
        hit, _ = ray_hits_unit_sphere(p[i], w)
        f = sh.eval_sh_slow(w, nb) * ((~hit) * w[:, 1] / math.pi * 2 * math.pi)[:, None]
        est, se = f.mean(axis=0), f.std(axis=0) / math.sqrt(n_mc)
        assert np.all(np.abs(t[ns + i] - est) < N_SIGMA * se + TESSELLATION_TOL), i


# --------------------------------------------------------------------------- interreflection

def test_gather_matrix_averages_interpolated_values_at_the_hits():
    # G f at a plane vertex = (1/π) ∫ [ray hits sphere] f(h) cos dω. With f = the height y of
    # each vertex, f(h) interpolated over a flat triangle is exactly h_y, so an independent
    # estimate needs only the analytic sphere.
    mesh, ns = sphere_on_plane(sub=4, plane_n=21)
    _, g, _ = transport.trace_direct(mesh, 2, 1024, seed=3, gather=True)
    gy = g @ mesh.vertices[:, 1]
    p = mesh.vertices[ns:]
    r = np.hypot(p[:, 0], p[:, 2])
    picks = np.nonzero((r > 0.3) & (r < 1.5))[0]
    rng = np.random.default_rng(13)
    n_mc = 100_000
    for i in picks:
        u = rng.random((n_mc, 2))
        sr = np.sqrt(u[:, 0])                                # cosine-weighted about +y
        w = np.stack([sr * np.cos(2 * math.pi * u[:, 1]), np.sqrt(1 - u[:, 0]),
                      sr * np.sin(2 * math.pi * u[:, 1])], 1)
        hit, tt = ray_hits_unit_sphere(p[i], w)
        f = np.where(hit, p[i, 1] + tt * w[:, 1], 0.0)
        est, se = f.mean(), f.std() / math.sqrt(n_mc)
        # The sub-4 sphere's facets sit < 1.2e-3 inside the true sphere; the bake's own
        # 1,024-sample lattice estimate adds ~1e-3.
        assert abs(gy[ns + i] - est) < N_SIGMA * se + 4e-3, i
    # Rows of G are weights of (hits / S): never more than 1.
    assert np.asarray(g.sum(axis=1)).max() <= 1.0 + 1e-9


def test_gather_weights_follow_the_hit_triangles_corners():
    # A vertex under one big ceiling triangle sees its hits spread unevenly over the triangle,
    # so a permuted or mis-scaled barycentric weight changes G f for f = the x coordinate.
    v = np.array([[-1, 1, -1], [3, 1, -1], [-1, 1, 3],          # ceiling, facing down
                  [1.5, 0, -0.5], [1.6, 0, -0.5], [1.5, 0, -0.4]], float)
    f = np.array([[0, 1, 2], [3, 5, 4]])
    n = np.array([[0, -1, 0]] * 3 + [[0, 1, 0]] * 3, float)
    mesh = make_mesh(v, f, n)
    _, g, _ = transport.trace_direct(mesh, 1, 8192, seed=2, gather=True)
    got = (g @ v[:, 0])[3]
    rng = np.random.default_rng(14)
    u = rng.random((400_000, 2))
    sr = np.sqrt(u[:, 0])
    w = np.stack([sr * np.cos(2 * math.pi * u[:, 1]), np.sqrt(1 - u[:, 0]),
                  sr * np.sin(2 * math.pi * u[:, 1])], 1)
    h = v[3] + w / w[:, 1:2]                                     # where the ray meets y = 1
    inside = (h[:, 0] >= -1) & (h[:, 2] >= -1) & (h[:, 0] + h[:, 2] <= 2)
    fx = np.where(inside, h[:, 0], 0.0)
    est, se = fx.mean(), fx.std() / math.sqrt(len(fx))
    assert abs(got - est) < N_SIGMA * se + 2e-3
    assert abs(est) > 0.05                                       # the test is not trivially 0


def furnace_curve(mesh, bounces=10, samples=256, seed=4):
    _, g, _ = transport.trace_direct(mesh, 2, samples, seed=seed, gather=True)
    means, maxima = [], []
    for b in range(bounces + 1):
        t = transport.bake(mesh, "interreflected", 2, samples, bounces=b, seed=seed).transport
        lo = SQRT_4PI * t[:, 0].astype(np.float64)
        means.append(lo.mean())
        maxima.append(lo.max())
    return np.array(means), np.array(maxima)


def test_white_furnace_interreflection_sphere_on_plane_rises_to_one():
    mesh, _ = sphere_on_plane(sub=3, plane_n=31)
    means, maxima = furnace_curve(mesh)
    assert np.all(np.diff(means) > 0)                       # every bounce adds light
    assert maxima.max() <= 1.0 + 1e-5                       # never more than the furnace
    assert means[10] >= 0.99
    assert means[0] < 0.9


def test_white_furnace_interreflection_open_box_rises_monotonically():
    mesh = open_box(9)
    means, maxima = furnace_curve(mesh, bounces=6, samples=128)
    assert np.all(np.diff(means) > 0)
    assert maxima.max() <= 1.0 + 1e-5
    # Inside the box the direct light is the sky seen through the opening.
    assert means[0] < 0.6 and means[-1] > means[0] + 0.2


def test_zero_bounces_equals_shadowed():
    mesh = blob(2)
    a = transport.bake(mesh, "interreflected", 3, 64, bounces=0, seed=9).transport
    b = transport.bake(mesh, "shadowed", 3, 64, seed=9).transport
    assert np.array_equal(a, b)


def test_coloured_albedo_gives_per_channel_transport_equal_to_grey_bakes():
    rgb = (0.9, 0.5, 0.2)
    mesh_rgb, _ = sphere_on_plane(sub=2, plane_n=11, albedo=rgb)
    t = transport.bake(mesh_rgb, "interreflected", 2, 64, bounces=2, seed=6).transport
    assert t.shape == (mesh_rgb.n_vertices, 4, 3)
    for c, rho in enumerate(rgb):
        grey, _ = sphere_on_plane(sub=2, plane_n=11, albedo=rho)
        tg = transport.bake(grey, "interreflected", 2, 64, bounces=2, seed=6).transport
        assert tg.ndim == 2
        assert np.allclose(t[:, :, c], tg, atol=1e-6)


def test_back_faces_gather_only_when_two_sided():
    # The plane under the sphere faces down (−y): sphere rays reach its back.
    sv, sf, sn = scenes.icosphere(2, centre=(0.0, 1.2, 0.0))
    pv, pf = scenes.grid(7, 6.0)
    v, f, n = scenes.merge((sv, sf, sn), (pv, pf[:, ::-1], np.tile([0, -1.0, 0], (len(pv), 1))))
    mesh = make_mesh(v, f, n)
    bottom = np.nonzero(sn[:, 1] < -0.5)[0]
    _, g1, _ = transport.trace_direct(mesh, 2, 128, seed=1, gather=True)
    _, g2, _ = transport.trace_direct(mesh, 2, 128, seed=1, gather=True, two_sided=True)
    rows1 = np.asarray(g1.sum(axis=1)).ravel()
    rows2 = np.asarray(g2.sum(axis=1)).ravel()
    assert np.all(rows1[bottom] == 0)
    assert np.all(rows2[bottom] > 0.3)


# --------------------------------------------------------------------------- determinism

def test_same_seed_is_bitwise_identical_across_threads_and_chunk_sizes():
    mesh = blob(3)
    a = transport.bake(mesh, "interreflected", 4, 100, bounces=2, seed=42, threads=1).transport
    b = transport.bake(mesh, "interreflected", 4, 100, bounces=2, seed=42, threads=2,
                       chunk_rays=3000).transport
    assert a.tobytes() == b.tobytes()


def test_different_seeds_change_the_noise_not_the_mean():
    mesh = blob(3)
    runs = [transport.bake(mesh, "shadowed", 3, 64, seed=s).transport.astype(np.float64)
            for s in (1, 2, 3)]
    assert not np.array_equal(runs[0], runs[1])
    diff = runs[0] - runs[1]
    noisy = np.abs(diff).max(axis=1) > 0
    assert noisy.mean() > 0.3                                 # the shadowed vertices differ
    # The mean over vertices of a zero-mean per-vertex difference is ~ σ/√V.
    se = diff.std(axis=0) / math.sqrt(len(diff))
    assert np.all(np.abs(diff.mean(axis=0)) < N_SIGMA * se + F32)


# --------------------------------------------------------------------------- sampling quality

def _bunny_subset(n=300):
    """The bunny, and 300 of its vertices as the sample points to bake at."""
    mesh = load_mesh(asset("meshes/stanford-bunny.obj"))
    keep = np.linspace(0, mesh.n_vertices - 1, n).astype(int)
    keep = keep[mesh.normals[keep] @ [0, 1, 0] < 0.999]      # skip unreferenced (+y) vertices
    points = transport.SamplePoints(mesh.vertices[keep], mesh.normals[keep])
    caster = RayCaster(mesh.vertices, mesh.faces)
    return mesh, points, caster


def test_lattice_sampling_beats_plain_random_on_the_bunny():
    mesh, points, caster = _bunny_subset()
    with caster:
        ref = transport.bake(mesh, "shadowed", 4, 8192, seed=100, caster=caster,
                             points=points).transport.astype(np.float64)

        def rmse(sampler, cv=True):
            t = transport.bake(mesh, "shadowed", 4, 128, seed=1, caster=caster, points=points,
                               sampler=sampler, control_variate=cv).transport
            return float(np.sqrt(np.mean((t - ref) ** 2)))

        lattice = rmse("lattice")
        uniform = rmse("uniform", cv=False)
        cosine = rmse("random", cv=False)
    # Full-size figures (README): 256 vs 16,384 samples, lattice 1.3e-3 vs uniform 1.8e-2.
    assert lattice < uniform / 4
    assert lattice < cosine / 3


# --------------------------------------------------------------------------- API edges

class _Interrupting:
    def __init__(self):
        self.calls = 0

    def update(self, n):
        self.calls += 1
        if self.calls == 2:
            raise KeyboardInterrupt


def test_interrupt_from_progress_aborts_the_bake():
    mesh = blob(3)
    prog = _Interrupting()
    with pytest.raises(KeyboardInterrupt):
        transport.bake(mesh, "shadowed", 2, 64, seed=1, progress=prog, chunk_rays=64 * 50)
    assert prog.calls == 2


@pytest.mark.parametrize("kw", [dict(samples=0), dict(n_bands=0), dict(n_bands=33),
                                dict(mode="specular"), dict(mode="interreflected", bounces=-1),
                                dict(sampler="halton")])
def test_bad_parameters_raise_parameter_error(kw):
    args = dict(mode="shadowed", n_bands=2, samples=4)
    args.update(kw)
    with pytest.raises(ParameterError):
        transport.bake(blob(1), **args)


def test_metadata_names_what_was_baked():
    mesh = blob(1)
    res = transport.bake(mesh, "interreflected", 3, 16, bounces=2, seed=7)
    m = res.meta
    assert (m["mode"], m["bands"], m["samples"], m["bounces"], m["seed"]) == \
        ("interreflected", 3, 16, 2, 7)
    assert m["fingerprint"] == mesh.fingerprint and m["epsilon"] > 0
    assert res.transport.dtype == np.float32
    assert res.stats["rays"] == mesh.n_vertices * 16


# --------------------------------------------------------------------------- seeds and float32 range

@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, True, "3"])
def test_seed_outside_0_to_2_63_minus_1_raises_parameter_error(seed):
    # The error names the API's parameter; the CLI shows it as --seed (prt_cli.errors).
    with pytest.raises(ParameterError, match="^seed must be an integer") as err:
        transport.bake(blob(1), "shadowed", 2, 4, seed=seed)
    assert err.value.params == ["seed"]


@pytest.mark.parametrize("sampler", transport.SAMPLERS)
def test_largest_seed_works_with_every_sampler(sampler):
    mesh, _ = sphere_on_plane(sub=1, plane_n=5, size=4.0)   # plane vertices see the sphere
    top = transport.bake(mesh, "interreflected", 2, 16, bounces=1, seed=transport.MAX_SEED,
                         sampler=sampler)
    assert np.isfinite(top.transport).all() and top.meta["seed"] == 2**63 - 1
    zero = transport.bake(mesh, "interreflected", 2, 16, bounces=1, seed=0, sampler=sampler)
    assert not np.array_equal(top.transport, zero.transport)         # the seed is used


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("mode", ["shadowed", "interreflected"])
def test_scene_at_the_coordinate_limit_bakes_like_the_unit_scene(mode):
    # Scaling by a power of two is exact in floating point, and the transport is
    # scale-invariant (origins offset by a fraction of the diagonal, directions unit), so
    # the bake of the scene blown up to just under raycast.MAX_COORDINATE must equal the unit
    # one bit for bit — unless Embree's float32 arithmetic overflows or underflows there.
    from prt_cli.raycast import MAX_COORDINATE

    unit, _ = sphere_on_plane(sub=2, plane_n=9, albedo=0.7, size=4.0)
    k = 2.0 ** math.floor(math.log2(MAX_COORDINATE / np.abs(unit.vertices).max()))
    assert k * np.abs(unit.vertices).max() > MAX_COORDINATE / 2
    big = Mesh(unit.vertices * k, unit.faces, unit.normals, unit.vertex_albedo)
    a = transport.bake(unit, mode, 3, 32, bounces=2, seed=4).transport
    b = transport.bake(big, mode, 3, 32, bounces=2, seed=4).transport
    assert np.array_equal(a, b)
