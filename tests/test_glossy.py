"""Glossy PRT against independent truths: exact quadratures, closed forms, a Monte Carlo renderer.

The references here share nothing with prt's glossy code but the SH basis (tested on its own in
test_sh.py) and the ray caster: hemisphere matrices are integrated by Gauss–Legendre ×
trapezoid quadrature in a per-point frame built here, the lobe's zonal weights come from
numpy's Legendre polynomials, and the Monte Carlo renderer samples the Phong lobe directly and
evaluates a polynomial light, no SH transfer anywhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import legendre as npleg

from prt_cli import render as R
from prt_cli import scenes, sh, transport
from prt_cli.formats import Transport
from prt_cli.raycast import RayCaster
from prt_cli.render.glossy import energy_beyond, lobe_weights, sharpest_exponent
from prt_cli.rotation import rotation_from_euler
from prt_cli.transport import glossy

#: Exact tables (quadratures exact for the polynomials involved) agree to rounding: float64
#: sums of ≤ a few thousand O(1) terms.
EXACT_TOL = 1e-12
#: The bake's SH rotation in float64 (five steps, each a sum of ≤ 2l + 1 = 17 products of O(1)
#: terms, with X± tabulated to rounding): measured 2.1e-15.
ROTATION_TOL = 1e-12
#: Matrices read back from float32 storage: |M_ij| ≤ 1, float32 rounding 6e-8, sums of ≤ 225
#: products in G·v.
STORED_TOL = 2e-6
#: Unshadowed glossy on a convex mesh against the closed form, relative to the mean radiance:
#: 1e-3, a twentieth of an 8-bit sRGB step at mid grey (one step is ~2 % there). Measured
#: here: max 5.7e-4 of the mean radiance at 10,242 vertices — the interpolation of M_p·c across
#: triangles, O(h²): 2.3e-3 at 2,562 vertices, 1.4e-4 at 40,962.
CLOSED_FORM_TOL = 1e-3
#: The identity transfer (no horizon, no visibility) reproduces Σ ρ_l c_lm Y_lm(r) up to float32
#: rounding of the per-frame products (sums of 64 terms of O(1)).
IDENTITY_TOL = 1e-5
#: A user-visible target against the Monte Carlo renderer (relative RMSE of 4×4 block means):
#: the shadowed glossy image within 3 % of an independent renderer.
#: Measured 0.65 %, of which the reference's own noise (256 lobe samples per pixel) is 0.44 %;
#: the rest is the bake's 1,024 rays per vertex and the interpolation of M_p·c across the
#: contact shadow. Without shadows the error is 43 %, with exponent 3 instead of 8 16 %.
MC_BLOCK_TOL = 0.03
#: The diffuse part of a glossy bake and a shadowed bake estimate the same T with different
#: rays (uniform and cosine-weighted lattices); at 2,048 rays each their RMSE to a reference is
#: ~5e-4 (docs/accuracy.md), so their difference stays below this.
DIFFUSE_AGREE_TOL = 1.5e-3

N_BANDS = 8


# --------------------------------------------------------------------------- references

def frame_quadrature(normals, n_bands, extra=3):
    """Nodes (N, Q, 3) and weights (Q,) integrating polynomials of degree ≤ 2n + 2·extra − 1
    over each hemisphere n·ω > 0 exactly (Gauss–Legendre in cos θ × trapezoid in φ), in a
    tangent frame built here from an arbitrary helper vector."""
    n = np.asarray(normals, dtype=np.float64)
    helper = np.where(np.abs(n[:, :1]) < 0.8, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    z, wz = npleg.leggauss(n_bands + extra)
    z, wz = 0.5 * (z + 1.0), 0.5 * wz
    n_phi = 2 * n_bands + 2 * extra
    phi = 2 * math.pi * (np.arange(n_phi) + 0.3) / n_phi
    r = np.sqrt(1 - z * z)
    lx = np.outer(r, np.cos(phi)).ravel()
    ly = np.outer(r, np.sin(phi)).ravel()
    lz = np.repeat(z, n_phi)
    nodes = lx[None, :, None] * t[:, None] + ly[None, :, None] * b[:, None] + \
        lz[None, :, None] * n[:, None]
    return nodes, np.repeat(wz, n_phi) * (2 * math.pi / n_phi)


def hemisphere_matrices(normals, n_bands):
    """∫_{n·ω>0} Y_i Y_j dω per normal, (N, n², n²), by :func:`frame_quadrature`."""
    nodes, w = frame_quadrature(normals, n_bands)
    y = sh.eval_sh(nodes, n_bands)                                  # (N, Q, n²)
    return np.einsum("nqi,nqj,q->nij", y, y, w)


def phong_weights(s, n_bands):
    """ρ_l = (s+1) ∫₀¹ t^s P_l(t) dt by Gauss–Legendre (exact for integer s < 2·64 − n)."""
    t, w = npleg.leggauss(64)
    t, w = 0.5 * (t + 1), 0.5 * w
    return np.array([(s + 1) * np.sum(w * t ** s * npleg.legval(t, np.eye(n_bands)[l]))
                     for l in range(n_bands)])


def polynomial_light(dirs_rgb, floor=0.25, gain=2.0, power=6):
    """L_c(ω) = floor + gain·((1 + d_c·ω)/2)^power: a positive light of degree ``power``,
    band-limited to power + 1 bands. Returns a function (M, 3) → (M, 3)."""
    d = np.array([np.asarray(x, float) / np.linalg.norm(x) for x in dirs_rgb])

    def light(w):
        return floor + gain * ((1.0 + np.asarray(w) @ d.T) / 2.0) ** power

    return light


def project_exactly(light, n_bands):
    """l_i = ∫ L Y_i dω for a polynomial light of degree < 2·n_bands, exactly."""
    z, wz = npleg.leggauss(2 * n_bands)
    n_phi = 4 * n_bands
    phi = 2 * math.pi * np.arange(n_phi) / n_phi
    r = np.sqrt(1 - z * z)
    d = np.stack([np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi)),
                  np.repeat(z[:, None], n_phi, 1)], -1).reshape(-1, 3)
    w = np.repeat(wz, n_phi) * (2 * math.pi / n_phi)
    return sh.eval_sh(d, n_bands).T @ (light(d) * w[:, None])


LIGHT = polynomial_light([(1.0, 1.0, 0.3), (0.2, 1.0, 0.8), (-0.8, 0.8, -0.2)])


def pixel_geometry(mesh, cam, width, height):
    """Per pixel centre: hit mask, positions, interpolated shading normals and view vectors,
    from the ray caster's barycentrics (computed here, not by prt's Hits)."""
    j, i = np.mgrid[0:height, 0:width]
    d = cam.ray_dirs(width, height, (i.ravel() + 0.5).astype(np.float32),
                     (j.ravel() + 0.5).astype(np.float32)).astype(np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        h = caster.intersect(np.broadcast_to(cam.origin, d.shape), d)
    hit = h.prim >= 0
    f = mesh.faces[h.prim[hit]]
    u, v = h.u[hit].astype(np.float64), h.v[hit].astype(np.float64)
    w = np.stack([1 - u - v, u, v], axis=1)
    p = np.einsum("pk,pkc->pc", w, mesh.vertices[f])
    n = np.einsum("pk,pkc->pc", w, mesh.normals[f])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return hit, p, n, -d[hit]


def mirror(n, view):
    return 2 * np.sum(n * view, axis=1, keepdims=True) * n - view


def glossy_transport(mesh, visibility, n_bands):
    """An in-memory glossy Transport (the diffuse part from the visibility itself)."""
    t = glossy.diffuse_from_visibility(visibility, mesh.normals, n_bands).astype(np.float32)
    return Transport(t, {"kind": "glossy", "fingerprint": mesh.fingerprint}, None,
                     {"visibility": np.asarray(visibility, dtype=np.float32)})


# --------------------------------------------------------------------------- exact tables

def test_gaunt_products_are_exact_pointwise():
    # y_i(ω) y_j(ω) = Σ_k G_ij,k y_k(ω) at any direction: what makes M = G·v exact, for the
    # Monte Carlo estimate too.
    rng = np.random.default_rng(3)
    w = rng.normal(size=(200, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    for nb in (2, 5, N_BANDS):
        y = sh.eval_sh(w, nb)
        yk = sh.eval_sh(w, 2 * nb - 1)
        g = glossy.gaunt(nb)
        np.testing.assert_allclose(np.einsum("ijk,pk->pij", g, yk), y[:, :, None] * y[:, None],
                                   atol=EXACT_TOL * 10)
        assert np.array_equal(g, g.transpose(1, 0, 2))


def test_hemisphere_zonal_coefficients_are_the_integrals_of_legendre_polynomials():
    h = glossy.hemisphere_zonal(15)
    t, w = npleg.leggauss(16)
    t, w = 0.5 * (t + 1), 0.5 * w
    ref = [2 * math.pi * np.sum(w * npleg.legval(t, np.eye(15)[L])) for L in range(15)]
    np.testing.assert_allclose(h, ref, atol=EXACT_TOL)


@pytest.mark.parametrize("nb", [2, 4, N_BANDS])
def test_unoccluded_matrices_are_the_exact_hemisphere_products(nb):
    rng = np.random.default_rng(nb)
    n = rng.normal(size=(40, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[0] = (0, 0, 1)
    n[1] = (0, 0, -1)                                            # the frames' poles
    ref = hemisphere_matrices(n, nb)
    got = glossy.matrices(glossy.unshadowed_visibility(n, nb))
    np.testing.assert_allclose(got, ref, atol=EXACT_TOL * 10)
    # The band-1 columns hold the diffuse closed form (Â_l/π) Y_lm(n).
    t = glossy.diffuse_from_visibility(glossy.unshadowed_visibility(n, nb), n)
    np.testing.assert_allclose(t, transport.diffuse.unshadowed_rows(n, nb), atol=EXACT_TOL)


# --------------------------------------------------------------------------- the bake

@pytest.fixture(scope="module")
def sphere_on_plane_bake():
    v, f, n = scenes.sphere_on_plane(3, 25)
    mesh = scenes.to_mesh(v * 0.5, f, n)
    return mesh, transport.bake(mesh, "glossy", 5, 2048, seed=4)


def test_the_block_rotation_turns_the_sh_of_a_direction_into_the_sh_of_the_turned_one():
    # D(R) Y(ω) = Y(Rω) for every rotation R. The bake turns each vertex's local projections
    # (visibility at 2n − 1 bands and the diffuse part at n, stacked coefficient-major) by
    # R_v = Rz(φ) Ry(θ) Rz(α); here R_v is multiplied out from its three axis rotations and
    # the SH basis is evaluated at the turned directions. Poles (θ = 0, π) included.
    rng = np.random.default_rng(3)
    nb, n = 5, 41
    big = 2 * nb - 1
    theta = rng.uniform(0.0, math.pi, n)
    theta[:2] = 0.0, math.pi
    phi, alpha = rng.uniform(-math.pi, math.pi, n), rng.uniform(0.0, 2 * math.pi, n)

    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    frames = np.array([rz(p) @ ry(t) @ rz(a) for t, p, a in zip(theta, phi, alpha)])
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    turned = np.einsum("nij,nj->ni", frames, w)
    block = np.concatenate([sh.eval_sh(w, big).T, sh.eval_sh(w, nb).T])       # (R, n)
    got = glossy._rotate_stacked(block.copy(), theta, phi, alpha, nb)
    ref = np.concatenate([sh.eval_sh(turned, big).T, sh.eval_sh(turned, nb).T])
    assert np.abs(block - ref).max() > 0.5                  # the turn is not the identity
    np.testing.assert_allclose(got, ref, atol=ROTATION_TOL)


def test_a_convex_mesh_bakes_to_the_exact_hemisphere_matrices():
    v, f, n = scenes.icosphere(2)
    mesh = scenes.to_mesh(v, f, n)
    res = transport.bake(mesh, "glossy", 4, 32, seed=1)
    assert res.kind == "glossy" and res.meta["mode"] == "glossy"
    vis = res.arrays["visibility"]
    assert vis.shape == (mesh.n_vertices, 49) and vis.dtype == np.float32
    np.testing.assert_allclose(glossy.matrices(vis), hemisphere_matrices(mesh.normals, 4),
                               atol=STORED_TOL)


def test_matrices_are_symmetric_bounded_and_below_the_unoccluded_ones(sphere_on_plane_bake):
    mesh, res = sphere_on_plane_bake
    m = glossy.matrices(res.arrays["visibility"])
    assert np.array_equal(m, m.transpose(0, 2, 1))
    assert np.abs(m).max() <= 1 + STORED_TOL
    m0 = hemisphere_matrices(mesh.normals, 5)
    # M = M⁰ − (2π/S) Σ_blocked y yᵀ: M⁰ − M is positive semi-definite.
    assert np.linalg.eigvalsh(m0 - m).min() > -1e-5
    shadowed = np.abs(m - m0).max(axis=(1, 2)) > 1e-3
    assert 0.5 < shadowed.mean() < 0.99      # the plane sees the sphere, the sphere the plane
    # Sphere vertices with n_y ≥ 0.9 see nothing: their lowest directions (26° below the
    # horizon, from ≥ 0.95 up) reach the ground 2.17 from the axis, beyond the 3 × 3 plane's
    # corners (2.12). They are exact.
    sphere = np.arange(len(scenes.icosphere(3)[0]))
    free = sphere[mesh.normals[sphere, 1] >= 0.9]
    assert len(free) > 20
    np.testing.assert_allclose(m[free], m0[free], atol=STORED_TOL)


def test_an_occluded_vertex_matches_a_brute_force_integral(sphere_on_plane_bake):
    # M_ij = ∫ Y_i Y_j V H by a dense quadrature with its own visibility rays.
    mesh, res = sphere_on_plane_bake
    plane = np.flatnonzero(mesh.normals[:, 1] > 0.99)
    near = plane[np.argsort(np.linalg.norm(mesh.vertices[plane][:, [0, 2]], axis=1))[5:8]]
    nodes, w = frame_quadrature(mesh.normals[near], 5, extra=60)      # 65 × 76 per vertex
    eps = 1e-4 * mesh.scale
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        org = np.repeat(mesh.vertices[near] + eps * mesh.normals[near], nodes.shape[1], 0)
        vis = ~caster.occluded(org, nodes.reshape(-1, 3)).reshape(len(near), -1)
    y = sh.eval_sh(nodes, 5)
    ref = np.einsum("nqi,nqj,nq->nij", y, y, vis * w)
    got = glossy.matrices(res.arrays["visibility"][near])
    assert np.abs(ref - hemisphere_matrices(mesh.normals[near], 5)).max() > 0.05  # shadowed
    # 2,048 lattice rays against a 4,940-point product rule (whose own error at the shadow's
    # edge is ~1e-3).
    assert np.abs(got - ref).max() < 1e-2


def test_the_diffuse_part_is_the_one_the_matrices_hold_and_agrees_with_the_diffuse_bake(
        sphere_on_plane_bake):
    mesh, res = sphere_on_plane_bake
    derived = glossy.diffuse_from_visibility(res.arrays["visibility"], mesh.normals)
    np.testing.assert_allclose(res.transport, derived, atol=STORED_TOL)
    shadowed = transport.bake(mesh, "shadowed", 5, 2048, seed=4).transport
    diff = res.transport - shadowed
    assert np.sqrt(np.mean(diff ** 2)) < DIFFUSE_AGREE_TOL
    assert abs(float(np.mean(diff[:, 0]))) < DIFFUSE_AGREE_TOL / 5      # no bias in band 0
    unshadowed = transport.bake_unshadowed(mesh, 5)
    assert np.sqrt(np.mean((unshadowed - shadowed) ** 2)) > 10 * DIFFUSE_AGREE_TOL


def test_glossy_rows_are_the_same_for_any_thread_count_and_storage_halves_them():
    v, f, n = scenes.sphere_on_plane(2, 9)
    mesh = scenes.to_mesh(v, f, n)
    a = transport.bake(mesh, "glossy", 3, 64, seed=2, threads=1)
    b = transport.bake(mesh, "glossy", 3, 64, seed=2, threads=2, chunk_rays=64 * 7)
    assert a.arrays["visibility"].tobytes() == b.arrays["visibility"].tobytes()
    assert a.transport.tobytes() == b.transport.tobytes()
    h = transport.bake(mesh, "glossy", 3, 64, seed=2, storage="float16")
    assert h.arrays["visibility"].dtype == np.float16
    assert np.array_equal(h.arrays["visibility"], a.arrays["visibility"].astype(np.float16))
    assert h.meta["storage"] == "float16"


# --------------------------------------------------------------------------- the lobe

def test_lobe_weights_match_the_integrals_and_the_conventions_examples():
    for s in (1, 2, 8, 10, 20, 37):
        np.testing.assert_allclose(lobe_weights(s, 8), phong_weights(s, 8), atol=1e-12)
    assert round(lobe_weights(10, 9)[8], 4) == 0.0305       # conventions §8
    assert round(lobe_weights(20, 9)[8], 3) == 0.179


def test_energy_beyond_the_bands_is_the_lobes_l2_tail():
    # Against a direct sum of the expansion's energy to 200 bands.
    for s, nb in ((8, 6), (20, 8), (3, 2)):
        rho = lobe_weights(s, 200)
        per_band = (2 * np.arange(200) + 1) * rho ** 2 / (4 * math.pi)
        assert energy_beyond(s, nb) == pytest.approx(per_band[nb:].sum() / per_band.sum(),
                                                     abs=1e-6)
    assert [sharpest_exponent(nb) for nb in range(3, 9)] == [2, 4, 7, 11, 15, 20]
    assert energy_beyond(4, 4) <= 0.05 < energy_beyond(5, 4)


def test_the_help_states_the_exponents_each_band_count_holds():
    from click.testing import CliRunner

    from prt_cli.cli import cli

    text = " ".join(CliRunner().invoke(cli, ["render", "--help"]).output.split())
    expect = "3 bands s <= 2, 4: 4, 5: 7, 6: 11, 7: 15, 8: 20"
    assert expect in text
    stated = [int(pair.split(":")[1]) for pair in expect.replace("3 bands s <=", "3:").split(", ")]
    assert stated == [sharpest_exponent(nb) for nb in range(3, 9)]


# --------------------------------------------------------------------------- images

def test_unshadowed_glossy_on_a_convex_mesh_equals_the_closed_form():
    """Convex: V = H, so the render is ks Σ_l ρ_l Σ_m (M⁰(n) c)_lm Y_lm(r) + the diffuse closed
    form at every pixel, with M⁰(n) the exact hemisphere matrix of the pixel's normal."""
    nb, s, ks, albedo = 6, 8.0, 0.6, 0.4
    v, f, n = scenes.icosphere(5)
    mesh = scenes.to_mesh(v, f, n, albedo=albedo)
    baked = transport.bake(mesh, "glossy", nb, 4, seed=0)             # convex: exact
    t = Transport(baked.transport, {"kind": "glossy"}, None, baked.arrays)
    light = project_exactly(LIGHT, nb)
    cam = R.look_at((0.4, 0.9, 3.0), (0, 0, 0), (0, 1, 0), 44)
    width = height = 56
    with R.Renderer(mesh, t, shading={"specular": (ks,) * 3, "exponent": s}) as r:
        img = r.render(light, cam, width, height, background="transparent").image
    hit, _, normal, view = pixel_geometry(mesh, cam, width, height)
    got = img.reshape(-1, 4)[hit][:, :3]
    assert np.all(img.reshape(-1, 4)[hit][:, 3] == 1)
    rr = mirror(normal, view)
    rho = phong_weights(s, nb)[sh.degrees(nb)]
    m0 = hemisphere_matrices(normal, nb)                                 # (P, n², n²)
    glossy_part = ks * np.einsum("pij,jc,pi->pc", m0, light, sh.eval_sh(rr, nb) * rho)
    a_l = sh.clamped_cosine_factors(nb)[sh.degrees(nb)] / math.pi
    diffuse_part = albedo * (sh.eval_sh(normal, nb) * a_l) @ light
    ref = glossy_part + diffuse_part
    scale = float(np.mean(ref))
    assert np.abs(got - ref).max() <= CLOSED_FORM_TOL * scale
    # The lobe matters: a diffuse-only render is far off. And so does the horizon: the
    # prefiltered formula without it, ks Σ ρ_l c_lm Y_lm(r), is 17 % off at grazing views
    # (and 2-3 % even at normal incidence, the ringing of the 6-band lobe below the horizon).
    assert np.abs(diffuse_part - ref).max() > 0.2 * scale
    no_horizon = ks * (sh.eval_sh(rr, nb) * rho) @ light + diffuse_part
    assert np.abs(no_horizon - ref).max() > 0.1 * scale


def test_identity_transfer_renders_the_prefiltered_closed_form_exactly():
    """v = (√4π, 0, …) is the transfer with no horizon and no visibility: M = G·v = I, and the
    glossy term is exactly the SH closed form ks Σ_l ρ_l c_lm Y_lm(r) (interpolating a
    constant changes nothing). With a rotated light it must be the rotated closed form."""
    nb, s = N_BANDS, 8.0
    v, f, n = scenes.blob(3)
    mesh = scenes.to_mesh(v, f, n, albedo=0.0)
    vis = np.zeros((mesh.n_vertices, glossy.visibility_size(nb)))
    vis[:, 0] = math.sqrt(4 * math.pi)
    np.testing.assert_allclose(glossy.matrices(vis[:1])[0], np.eye(nb * nb), atol=EXACT_TOL)
    t = glossy_transport(mesh, vis, nb)
    light = project_exactly(LIGHT, nb)
    rot = rotation_from_euler([20, 75, -10])
    cam = R.look_at((0, 0.8, 3.4), (0, 0, 0), (0, 1, 0), 50)
    width, height = 64, 48
    with R.Renderer(mesh, t, albedo=(0, 0, 0),
                    shading={"specular": (1, 0.5, 0.25), "exponent": s}) as r:
        img = r.render(light, cam, width, height, background="transparent",
                       rotation=rot).image
    hit, _, normal, view = pixel_geometry(mesh, cam, width, height)
    rr = mirror(normal, view)
    # L'(ω) = L(R⁻¹ω): evaluate the closed form of the unrotated light at R⁻¹r.
    rho = phong_weights(s, nb)[sh.degrees(nb)]
    ref = (sh.eval_sh(rr @ rot, nb) * rho) @ light * np.array([1, 0.5, 0.25])
    got = img.reshape(-1, 4)[hit][:, :3]
    np.testing.assert_allclose(got, ref, atol=IDENTITY_TOL * float(np.abs(ref).max()))


def test_white_furnace_gives_one_within_the_lobes_truncation_error():
    """ks = 1, kd = 0, constant radiance 1, a lobe far above the horizon (a square seen along
    its normal). Exact answer: ∫ H f = 1 minus the lobe below the horizon (≤ 1e-12 here); the
    SH answer, Σ_{l<n} ρ_l h_l (2l+1)/(4π) P_l(n·r), differs from it by the truncation."""
    nb, s = 6, 12.0
    grid_v, grid_f = scenes.grid(8, 2.0, 0.0)
    mesh = scenes.to_mesh(grid_v, grid_f, np.tile([0, 1.0, 0], (len(grid_v), 1)), albedo=0.0)
    baked = transport.bake(mesh, "glossy", nb, 16, seed=0)
    t = Transport(baked.transport, {"kind": "glossy"}, None, baked.arrays)
    light = np.zeros((nb * nb, 3))
    light[0] = math.sqrt(4 * math.pi)
    # Off the grid's lines, so that no pixel ray runs exactly along an edge shared by two
    # triangles (Embree's fast traversal may let it through).
    cam = R.look_at((0.013, 6.0, 0.021), (0.013, 0, 0.021), (0, 0, -1), 12)
    with R.Renderer(mesh, t, albedo=(0, 0, 0), shading={"specular": (1, 1, 1),
                                                         "exponent": s}) as r:
        img = r.render(light, cam, 32, 32, background="transparent").image
    hit, _, normal, view = pixel_geometry(mesh, cam, 32, 32)
    assert hit.all()
    cos_nr = np.sum(normal * mirror(normal, view), axis=1)
    assert cos_nr.min() > math.cos(math.radians(10))           # far above the horizon
    # Below the horizon r·ω ≤ sin(10°): the exact lobe loses < (s+1)·sin(10°)^s < 1e-8 there.
    exact = 1.0
    h = glossy.hemisphere_zonal(nb)
    rho = phong_weights(s, nb)
    terms = rho * h * (2 * np.arange(nb) + 1) / (4 * math.pi)
    predicted = npleg.legval(cos_nr, terms)
    truncation = np.abs(exact - predicted)
    assert truncation.min() > 1e-3                            # the test can tell
    got = img.reshape(-1, 4)[:, :3]
    np.testing.assert_allclose(got, np.repeat(predicted[:, None], 3, 1), atol=1e-5)
    assert np.all(np.abs(got - exact) <= truncation[:, None] + 1e-5)


# --------------------------------------------------------------------------- Monte Carlo

BLOB_C = np.array([0.0, 1.02, 0.0])


@pytest.fixture(scope="module")
def blob_scene():
    bv, bf, _ = scenes.blob(4, amplitude=0.2)
    bv = bv * 0.8 + BLOB_C
    ground = bv[:, 1].min() - 0.03
    v, f, _ = scenes.merge((bv, bf, np.zeros_like(bv)), scenes.plane_part(33, 5.0, ground))
    normals = scenes.area_weighted_normals(v, f)
    mesh = scenes.to_mesh(v, f, normals, albedo=0.0)
    baked = transport.bake(mesh, "glossy", N_BANDS, 1024, seed=3)
    return mesh, Transport(baked.transport, {"kind": "glossy"}, None, baked.arrays)


def tangents(axes):
    """Two unit vectors completing each unit row of ``axes`` (N, 3) to an orthonormal frame."""
    helper = np.where(np.abs(axes[:, :1]) < 0.8, [[1.0, 0, 0]], [[0, 0, 1.0]])
    t1 = np.cross(axes, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(axes, t1)


def monte_carlo_glossy(mesh, cam, width, height, s, light, k=16, seed=0):
    """Per pixel, ∫ L V H (s+1)/(2π) max(0, r·ω)^s dω by k² stratified samples of the lobe
    itself (pdf = the lobe: the estimate is the mean of L·V·H)."""
    hit, p, n, view = pixel_geometry(mesh, cam, width, height)
    r = mirror(n, view)
    t1, t2 = tangents(r)
    grid = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2) + 0.5) / k
    rng = np.random.default_rng(seed)
    out = np.zeros((len(p), 3))
    eps = 1e-4 * mesh.scale
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        for a in range(0, len(p), 256):
            sl = slice(a, a + 256)
            m = len(p[sl])
            u = (grid[None] + rng.random((m, 1, 2))) % 1.0
            cos_t = u[..., 0] ** (1.0 / (s + 1.0))             # P(cos θ ≤ x) = x^(s+1)
            sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t ** 2))
            phi = 2 * math.pi * u[..., 1]
            w = ((sin_t * np.cos(phi))[..., None] * t1[sl, None]
                 + (sin_t * np.sin(phi))[..., None] * t2[sl, None]
                 + cos_t[..., None] * r[sl, None])              # (m, k², 3)
            above = np.einsum("msc,mc->ms", w, n[sl]) > 0
            org = np.repeat(p[sl] + eps * n[sl], k * k, axis=0)
            visible = ~caster.occluded(org, w.reshape(-1, 3)).reshape(m, -1)
            out[sl] = (light(w.reshape(-1, 3)).reshape(m, -1, 3)
                       * (above & visible)[..., None]).mean(axis=1)
    img = np.zeros((width * height, 3))
    img[hit] = out
    return img.reshape(height, width, 3), hit.reshape(height, width)


def block_means(img, mask, b=4):
    h, w = mask.shape
    hb, wb = h // b, w // b
    full = mask[:hb * b, :wb * b].reshape(hb, b, wb, b).all(axis=(1, 3))
    means = img[:hb * b, :wb * b].reshape(hb, b, wb, b, -1).mean(axis=(1, 3))
    return means[full]


def test_shadowed_glossy_matches_an_independent_monte_carlo_renderer(blob_scene):
    mesh, t = blob_scene
    s, width, height = 8.0, 96, 72
    light = project_exactly(LIGHT, N_BANDS)
    cam = R.look_at((0.3, 2.4, 3.3), (0, 0.75, 0), (0, 1, 0), 48)
    ref, hit = monte_carlo_glossy(mesh, cam, width, height, s, LIGHT)
    blocks_ref = block_means(ref, hit)
    assert len(blocks_ref) > 150

    def err(transfer, exponent=s):
        with R.Renderer(mesh, transfer, albedo=(0, 0, 0),
                        shading={"specular": (1, 1, 1), "exponent": exponent}) as r:
            img = r.render(light, cam, width, height, background="transparent").image
        a = block_means(img[..., :3], hit)
        return float(np.sqrt(np.mean((a - blocks_ref) ** 2)) / np.mean(blocks_ref))

    e = err(t)
    assert e <= MC_BLOCK_TOL, f"relative RMSE of 4×4 blocks {e:.4f}"
    # It can fail: without shadows, or with another lobe, it does.
    unshadowed = glossy_transport(mesh, glossy.unshadowed_visibility(mesh.normals, N_BANDS),
                                  N_BANDS)
    assert err(unshadowed) > 3 * MC_BLOCK_TOL
    assert err(t, exponent=3.0) > 2 * MC_BLOCK_TOL


# --------------------------------------------------------------------------- split-off lights

#: The glossy highlight of a split-off light against the Monte Carlo reference below (relative
#: RMSE of 4×4 block means, as for the SH part). prt traces LIGHT_RAYS shadow rays per pixel,
#: the reference 256, both stratified on the cap: measured 0.31 %, of which the reference's own
#: noise is 0.22 % (two seeds of it differ by that); exponent 3 instead of 8 gives 58 %, no
#: shadow rays 66 %. The bound is three times the measurement.
LIGHTS_BLOCK_TOL = 0.01
LIGHT_RAYS = 64
#: A small light behind the blob, 26° up: the plane mirrors it towards the camera, and the blob
#: hides part of that reflection (the shadow rays decide which pixels keep the highlight).
SMALL_LIGHT_DIR = np.array([-0.15, 0.45, -1.0]) / np.linalg.norm([-0.15, 0.45, -1.0])
SMALL_LIGHT_HALF_ANGLE = math.radians(6.0)
SMALL_LIGHT_RADIANCE = np.array([40.0, 30.0, 20.0])


def monte_carlo_light_highlight(mesh, cam, width, height, s, direction, half_angle, radiance,
                                k=16, seed=1):
    """Per pixel ∫_cap L V H (s+1)/(2π) max(0, r·ω)^s dω by k² stratified points uniform on the
    cap (pdf 1/Ω), shadow rays from p + 1e-4·scale·n: written here, not prt's light code."""
    hit, p, n, view = pixel_geometry(mesh, cam, width, height)
    r = mirror(n, view)
    d = np.asarray(direction, float)
    (t1,), (t2,) = tangents(d[None])
    omega = 2 * math.pi * (1 - math.cos(half_angle))
    grid = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2) + 0.5) / k
    rng = np.random.default_rng(seed)
    out = np.zeros((len(p), 3))
    eps = 1e-4 * mesh.scale
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        for a in range(0, len(p), 256):
            sl = slice(a, a + 256)
            m = len(p[sl])
            u = (grid[None] + rng.random((m, 1, 2))) % 1.0
            cos_t = 1.0 - u[..., 0] * (1.0 - math.cos(half_angle))
            sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t ** 2))
            phi = 2 * math.pi * u[..., 1]
            w = ((sin_t * np.cos(phi))[..., None] * t1 + (sin_t * np.sin(phi))[..., None] * t2
                 + cos_t[..., None] * d)                                 # (m, k², 3)
            above = np.einsum("msc,mc->ms", w, n[sl]) > 0
            org = np.repeat(p[sl] + eps * n[sl], k * k, axis=0)
            visible = ~caster.occluded(org, w.reshape(-1, 3)).reshape(m, -1)
            lobe = (s + 1) / (2 * math.pi) * np.maximum(
                0.0, np.einsum("msc,mc->ms", w, r[sl])) ** s
            out[sl] = omega * (lobe * above * visible).mean(axis=1)[:, None] * radiance
    img = np.zeros((width * height, 3))
    img[hit] = out
    return img.reshape(height, width, 3), hit.reshape(height, width)


def test_a_split_off_light_gets_its_glossy_highlight_with_shadow_rays(blob_scene):
    from prt_cli.formats import Lighting
    from prt_cli.lights import Lights, solid_angle

    mesh, t = blob_scene
    s, width, height = 8.0, 96, 72
    cam = R.look_at((0.3, 2.4, 3.3), (0, 0.75, 0), (0, 1, 0), 48)
    lights = Lights(SMALL_LIGHT_DIR[None], SMALL_LIGHT_RADIANCE[None],
                    solid_angle(np.array([SMALL_LIGHT_HALF_ANGLE])))
    # The SH part is zero: what lights the image is the light alone.
    lighting = Lighting(np.zeros((N_BANDS * N_BANDS, 3)), {}, None, lights)
    ref, hit = monte_carlo_light_highlight(mesh, cam, width, height, s, SMALL_LIGHT_DIR,
                                           SMALL_LIGHT_HALF_ANGLE, SMALL_LIGHT_RADIANCE)
    blocks_ref = block_means(ref, hit)
    assert np.count_nonzero(blocks_ref.max(axis=1) > 0.05 * blocks_ref.max()) > 30

    def render(exponent=s, shadowed=True, specular=(1, 1, 1)):
        with R.Renderer(mesh, t, albedo=(0, 0, 0),
                        shading={"specular": specular, "exponent": exponent,
                                 "light_samples": LIGHT_RAYS}) as r:
            r.shader.diffuse.direct_lights.shadowed = shadowed
            return r.render(lighting, cam, width, height, background="transparent").image

    def err(img):
        a = block_means(img[..., :3], hit)
        return float(np.sqrt(np.mean((a - blocks_ref) ** 2)) / np.mean(blocks_ref))

    e = err(render())
    assert e <= LIGHTS_BLOCK_TOL, f"relative RMSE of 4×4 blocks {e:.4f}"
    # It can fail: with another lobe, or without the shadow rays, it does.
    assert err(render(exponent=3.0)) > 3 * LIGHTS_BLOCK_TOL
    assert err(render(shadowed=False)) > 3 * LIGHTS_BLOCK_TOL
    # ks = 0 leaves the light's diffuse term, exactly the diffuse shader's (albedo 0 here: none)
    assert np.all(render(specular=(0, 0, 0))[..., :3] == 0)


def test_with_lights_the_glossy_image_is_the_diffuse_one_plus_the_highlights(blob_scene):
    # kd > 0, ks = 0: the glossy shader draws the lights' diffuse light (shadow rays, same
    # patterns) and the residual SH exactly as the diffuse shader does with the same transport.
    from prt_cli.formats import Lighting
    from prt_cli.lights import Lights, solid_angle

    mesh, t = blob_scene
    lights = Lights(SMALL_LIGHT_DIR[None], SMALL_LIGHT_RADIANCE[None],
                    solid_angle(np.array([SMALL_LIGHT_HALF_ANGLE])))
    lighting = Lighting(project_exactly(LIGHT, N_BANDS), {}, None, lights)
    cam = R.look_at((0.3, 2.4, 3.3), (0, 0.75, 0), (0, 1, 0), 48)
    rot = rotation_from_euler((0, 40, 0))
    diffuse = Transport(t.transport, {"kind": "diffuse", "mode": "shadowed"})
    imgs = []
    for tr, shading in ((diffuse, {}), (t, {"specular": (0, 0, 0), "exponent": 8.0})):
        with R.Renderer(mesh, tr, albedo=(0.6, 0.5, 0.4), shading=shading) as r:
            imgs.append(r.render(lighting, cam, 64, 48, rotation=rot).image)
    np.testing.assert_allclose(imgs[1], imgs[0], rtol=1e-5, atol=1e-6)
    assert imgs[0][..., :3].max() > 0.1


def test_a_turning_light_moves_the_highlight_where_the_mirror_direction_meets_it():
    # The turntable's promise: as the lighting turns (--frames, --rotate), the highlight moves
    # to the pixels whose mirror direction r points at the light (r computed here from the
    # test's own hit geometry). A sphere alone, unoccluded (its exact transfer), kd = 0.
    from prt_cli.formats import Lighting
    from prt_cli.lights import Lights, solid_angle

    v, f, n = scenes.icosphere(4)
    mesh = scenes.to_mesh(v, f, n, albedo=0.0)
    t = glossy_transport(mesh, glossy.unshadowed_visibility(mesh.normals, 4), 4)
    d = np.array([0.5, 0.4, 1.0]) / np.linalg.norm([0.5, 0.4, 1.0])
    lights = Lights([d], [[50.0, 50.0, 50.0]], [float(solid_angle(math.radians(2.0)))])
    lighting = Lighting(np.zeros((16, 3)), {}, None, lights)
    width = height = 96
    cam = R.look_at((0.0, 0.0, 6.0), (0, 0, 0), (0, 1, 0), 30)
    hit, _, normals, view = pixel_geometry(mesh, cam, width, height)
    r = mirror(normals, view)
    peaks = []
    with R.Renderer(mesh, t, albedo=(0, 0, 0),
                    shading={"specular": (1, 1, 1), "exponent": 200.0}) as rd:
        for angle in (0.0, 40.0, 80.0):
            rot = rotation_from_euler((0.0, angle, 0.0))
            img = rd.render(lighting, cam, width, height, rotation=rot).image[..., 0]
            peak = int(np.argmax(img.ravel()[hit.ravel()]))
            light_dir = lights.rotated(rot).direction[0]
            assert r[peak] @ light_dir > math.cos(math.radians(3.0))
            assert int(np.argmax(r @ light_dir)) == peak or \
                r[peak] @ light_dir > (r @ light_dir).max() - 1e-3
            peaks.append(np.argwhere(hit)[peak])
    steps = [np.linalg.norm(peaks[k + 1] - peaks[k]) for k in range(2)]
    assert min(steps) > 5                                   # pixels: it moved, frame to frame
