"""PRT images against independent truths: white furnace, a Monte Carlo renderer, relighting.

The Monte Carlo reference in this file shares nothing with prt's shading: per pixel it takes
the same camera ray, finds the hit point and its exact normal (sphere or plane) in float64,
and integrates (ρ/π) ∫ L(ω) V(ω) max(0, n·ω) dω with stratified cosine-weighted directions
and visibility rays; L(ω) = Σ_i l_i Y_i(ω) is evaluated directly (rotated lights at R⁻¹ω, no
SH rotation code). Only the ray caster is shared.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from prt_cli import render as R
from prt_cli import scenes, sh, transport
from prt_cli.imageio import read_image, write_image
from prt_cli.raycast import RayCaster
from prt_cli.rotation import rotation_from_axis_angle, rotation_from_euler

#: White furnace through an EXR file (float32 sums of ≤ 64 products of O(1) terms).
FURNACE_TOL = 1e-5
#: A user-visible target: a PRT image within 2 % of an independent Monte Carlo renderer
#: (relative RMSE over covered pixels), with a fixed and with a rotated light.
#: Measured ≈ 1.1–1.3 %: the reference's 576 stratified samples per pixel (~1 %), the bake's
#: 1024 lattice samples per vertex, and Gouraud interpolation across the contact shadow.
MC_RMSE_TOL = 0.02
#: Two independently projected lights (Fibonacci quadrature of 40 000 points) agree to ~1e-6
#: of their size; rendered images inherit that.
PROJECTION_TOL = 1e-4

ALBEDO = 0.8
N_BANDS = 8
SPHERE_C = np.array([0.0, 0.5, 0.0])
SPHERE_R = 0.5
W, H = 64, 48


def rel_rmse(a, b):
    """sqrt(mean((a − b)²)) / mean(b) over all entries."""
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.mean(b))


def sphere_on_plane(subdivisions=3, plane_n=49):
    """:func:`prt_cli.scenes.sphere_on_plane` at half size: a sphere of radius ½ (exact radial
    normals) resting on a 3 × 3 ground plane at y = 0. Returns (mesh, number of sphere faces:
    the sphere's faces come first)."""
    v, f, n = scenes.sphere_on_plane(subdivisions, plane_n)
    n_sphere = len(scenes.icosphere(subdivisions)[1])
    return scenes.to_mesh(v * SPHERE_R, f, n, albedo=ALBEDO), n_sphere


def lobe_light(directions_rgb, kappa=6.0, floor=0.3, n_q=40000):
    """8-band projection of floor + 3·exp(κ(ω·s − 1)) per channel: a band-limited light."""
    q = sh.fibonacci_sphere(n_q)
    y = sh.eval_sh(q, N_BANDS)
    c = np.zeros((N_BANDS * N_BANDS, 3))
    for ch, s in enumerate(directions_rgb):
        s = np.asarray(s, dtype=np.float64) / np.linalg.norm(s)
        c[:, ch] = y.T @ (floor + 3.0 * np.exp(kappa * (q @ s - 1.0))) * (4 * math.pi / n_q)
    return c


LIGHT_DIRS = [(1.0, 1.0, 0.3), (0.2, 1.0, 0.8), (-0.8, 0.8, -0.2)]


@pytest.fixture(scope="module")
def scene():
    mesh, n_sphere_faces = sphere_on_plane()
    baked = transport.bake(mesh, "shadowed", N_BANDS, samples=1024, seed=1)
    cam = R.look_at((0, 1.6, 2.4), (0, 0.3, 0), (0, 1, 0), 50)
    light = lobe_light(LIGHT_DIRS)
    assert np.all(sh.sphere_minimum(light) > 0)                 # a physical (positive) light
    d = dict(mesh=mesh, n_sphere_faces=n_sphere_faces, T=baked.transport, cam=cam,
             light=light, renderer=R.Renderer(mesh, baked.transport),
             unshadowed=R.Renderer(mesh, transport.bake_unshadowed(mesh, N_BANDS)))
    yield d
    d["renderer"].close()
    d["unshadowed"].close()


def monte_carlo(scene, rotation=None, k=24, seed=0):
    """Per-pixel reference (H, W, 3) and its hit mask, exact normals (see module docstring)."""
    mesh, cam, light = scene["mesh"], scene["cam"], scene["light"]
    caster = RayCaster(mesh.vertices, mesh.faces)
    j, i = np.mgrid[0:H, 0:W]
    d = cam.ray_dirs(W, H, (i.ravel() + 0.5).astype(np.float32),
                     (j.ravel() + 0.5).astype(np.float32)).astype(np.float64)
    hits = caster.intersect(np.broadcast_to(cam.origin, d.shape), d)
    hit = hits.prim >= 0
    p = cam.origin + hits.t[hit, None].astype(np.float64) * d[hit]
    on_sphere = hits.prim[hit] < scene["n_sphere_faces"]
    n = np.where(on_sphere[:, None], (p - SPHERE_C) / SPHERE_R, [0.0, 1.0, 0.0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    grid = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), -1).reshape(-1, 2) + 0.5) / k
    rng = np.random.default_rng(seed)
    out = np.zeros((len(p), 3))
    block = 64
    for a in range(0, len(p), block):
        sl = slice(a, a + block)
        m = len(p[sl])
        u = (grid[None] + rng.random((m, 1, 2))) % 1.0             # Cranley–Patterson shift
        r, phi = np.sqrt(u[..., 0]), 2 * np.pi * u[..., 1]           # cosine-weighted disc map
        lz = np.sqrt(np.maximum(0.0, 1.0 - u[..., 0]))
        w = ((r * np.cos(phi))[..., None] * t1[sl, None] + (r * np.sin(phi))[..., None]
             * t2[sl, None] + lz[..., None] * n[sl, None]).reshape(-1, 3)
        org = np.repeat(p[sl] + 3e-4 * n[sl], k * k, axis=0)
        visible = ~caster.occluded(org, w)
        look = w if rotation is None else w @ rotation           # L(R⁻¹ω), R⁻¹ω = Rᵀω
        radiance = sh.eval_sh(look, N_BANDS) @ light
        # pdf cos/π cancels the cosine and the 1/π of the BRDF: estimate = ρ · mean(L · V).
        out[sl] = ALBEDO * (radiance * visible[:, None]).reshape(m, k * k, 3).mean(axis=1)
    caster.close()
    img = np.zeros((H * W, 3))
    img[hit] = out
    normals = np.zeros((H * W, 3))
    normals[hit] = np.where(on_sphere[:, None], n, 0.0)
    return img.reshape(H, W, 3), hit.reshape(H, W), normals.reshape(H, W, 3)


def render(scene, light=None, rotation=None, which="renderer"):
    return scene[which].render(scene["light"] if light is None else light, scene["cam"], W, H,
                               background="transparent", rotation=rotation).image


# --------------------------------------------------------------------------- white furnace

@pytest.mark.parametrize("albedo", [(0.8, 0.8, 0.8), (0.9, 0.35, 0.1)])
def test_white_furnace_every_covered_pixel_equals_the_albedo_in_exr(tmp_path, albedo):
    mesh, _ = sphere_on_plane(subdivisions=2, plane_n=9)
    mesh.vertex_albedo = np.tile(albedo, (mesh.n_vertices, 1))
    T = transport.bake_unshadowed(mesh, N_BANDS)
    light = np.zeros((N_BANDS * N_BANDS, 3))
    light[0] = math.sqrt(4 * math.pi)                            # constant radiance 1
    res = R.render(mesh, T, light, R.look_at((0.3, 1.2, 2.5), (0, 0.3, 0)), W, H, spp=4,
                   background="transparent", seed=2)
    path = tmp_path / "furnace.exr"
    write_image(path, res.image)
    img = read_image(path)
    covered = img[..., 3] > 0
    assert covered.sum() > 0.3 * W * H
    np.testing.assert_allclose(img[covered][:, :3], np.broadcast_to(albedo, (covered.sum(), 3)),
                               atol=FURNACE_TOL)


# --------------------------------------------------------------------------- Monte Carlo

@pytest.mark.parametrize("rotation", [None, rotation_from_euler([30, -120, 10])],
                         ids=["fixed", "rotated"])
def test_prt_matches_an_independent_monte_carlo_renderer(scene, rotation):
    ref, hit, _ = monte_carlo(scene, rotation)
    prt = render(scene, rotation=rotation)
    covered = hit & (prt[..., 3] == 1)
    assert covered.sum() > 0.5 * W * H
    err = rel_rmse(prt[..., :3][covered], ref[covered])
    assert err <= MC_RMSE_TOL, f"relative RMSE {err:.4f}"
    # The comparison can fail: without shadows, or with the inverse rotation, it does.
    un = render(scene, rotation=rotation, which="unshadowed")
    assert rel_rmse(un[..., :3][covered], ref[covered]) > 5 * MC_RMSE_TOL
    if rotation is not None:
        wrong = render(scene, rotation=rotation.T)
        assert rel_rmse(wrong[..., :3][covered], ref[covered]) > 5 * MC_RMSE_TOL


# --------------------------------------------------------------------------- relighting

def test_relit_images_differ_where_they_must_and_match_where_they_must(scene):
    spin = rotation_from_axis_angle([0, 1, 0], 180)
    a = render(scene)
    # B is projected independently from the mirrored lobes (x, z → −x, −z).
    b = render(scene, light=lobe_light([spin @ np.asarray(s) for s in LIGHT_DIRS]))
    a_rot = render(scene, rotation=spin)
    covered = a[..., 3] == 1
    scale = a[..., :3][covered].mean()
    # Same light, reached two ways: rotation of A by 180° about y ≡ projecting B.
    np.testing.assert_allclose(a_rot[..., :3][covered], b[..., :3][covered],
                               atol=PROJECTION_TOL * scale)
    # … and it is a different image: red comes from +x (the image's right) in A, from −x in B.
    half = W // 2
    red = lambda img, cols: img[:, cols, 0][covered[:, cols]].mean()  # noqa: E731
    assert red(a, slice(half, None)) > 1.2 * red(a, slice(0, half))
    assert red(b, slice(0, half)) > 1.2 * red(b, slice(half, None))
    assert np.abs(a - b)[covered].mean() > 0.05 * scale
    # A full turn about any axis is the identity.
    full = render(scene, rotation=rotation_from_axis_angle([0.3, -1, 0.5], 360))
    np.testing.assert_allclose(full, a, atol=1e-5 * scale)


def test_rotating_a_zonal_light_about_its_axis_changes_nothing(scene):
    # m = 0 harmonics are symmetric about the SH polar axis +z (conventions §2).
    zonal = np.zeros_like(scene["light"])
    for l in range(N_BANDS):
        zonal[l * (l + 1)] = scene["light"][l * (l + 1)]
    a = render(scene, light=zonal)
    b = render(scene, light=zonal, rotation=rotation_from_axis_angle([0, 0, 1], 137))
    np.testing.assert_allclose(a, b, atol=1e-5 * a[..., :3].max())
    c = render(scene, light=zonal, rotation=rotation_from_axis_angle([0, 1, 0], 60))
    assert np.abs(c - a).max() > 1e-2 * a[..., :3].max()        # other axes do change it


def test_shadows_only_remove_light_and_the_open_top_matches_unshadowed(scene):
    sh_img = render(scene)[..., :3]
    un_img = render(scene, which="unshadowed")[..., :3]
    _, hit, normals = monte_carlo(scene, k=1)
    covered = hit
    ratio = sh_img[covered].sum(axis=1) / un_img[covered].sum(axis=1)
    assert np.quantile(ratio, 0.99) <= 1.01 and np.mean(ratio < 0.8) > 0.1
    # Near the top of the sphere the ground (half-size 1.5) is below every direction of the
    # hemisphere: nothing is occluded, so shadowed = unshadowed up to bake noise.
    top = normals[..., 1] > math.cos(math.radians(20))
    assert top.sum() > 20
    np.testing.assert_allclose(sh_img[top], un_img[top], rtol=5e-3)
