"""32 bands (1,024 coefficients) wherever no per-vertex matrix is involved: bakes, renders,
lighting files and exports, ``prt info``, and the refusals at the limits.

Each test checks an identity that a wrong high band would break: the closed form against an
exact quadrature, a 32-band bake whose first bands are the low-band bake, a render that
reads only the first min(n_light, n_transport)² coefficients.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import trimesh

from conftest import sphere_over_box
from prt_cli import sh
from prt_cli.conventions import MAX_BANDS
from prt_cli.formats import load_lighting, load_transport, save_lighting
from prt_cli.formats.games202 import read_games202_light
from prt_cli.formats.lighting_json import read_lighting_json
from prt_cli.imageio import read_image

N = MAX_BANDS


def _light(bands: int, seed: int = 0) -> np.ndarray:
    """A positive-on-average random lighting whose high bands are not small."""
    c = np.random.default_rng(seed).normal(size=(bands * bands, 3)) * 0.2
    c[0] = 3.5
    return c


@pytest.fixture
def scene(tmp_path):
    """A small sphere over a box: the sphere shadows the box and the box reflects."""
    return sphere_over_box(tmp_path / "scene.obj")


def test_clamped_cosine_factors_at_the_band_limit_match_an_exact_quadrature():
    # Funk–Hecke: Â_l = 2π ∫_0^1 t P_l(t) dt; Gauss–Legendre with 40 nodes on [0, 1] is exact
    # for these polynomials of degree ≤ 32. The closed form's factorials stay finite there.
    t, w = np.polynomial.legendre.leggauss(40)
    t, w = 0.5 * (t + 1), 0.5 * w
    numeric = [2 * np.pi * np.sum(w * t * np.polynomial.legendre.legval(t, [0] * l + [1]))
               for l in range(N)]
    np.testing.assert_allclose(sh.clamped_cosine_factors(N), numeric, atol=1e-13)


def test_unshadowed_transport_at_32_bands_is_the_cosine_integral_of_the_light():
    # Σ_i l_i T_i(n) = (1/π) ∫ L(ω) max(0, n·ω) dω for a 32-band L, by an exact quadrature of
    # the product (Gauss–Legendre in cos θ × trapezoid in φ on each normal's own frame is not
    # needed: L·max(0, n·ω) is integrated on a fine Fibonacci-free product grid around +z
    # after rotating L so that n is +z).
    from prt_cli.rotation import rotate_coeffs, rotation_from_axis_angle
    from prt_cli.transport import diffuse

    c = _light(N, seed=1)[:, :1]
    normals = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    t = diffuse.unshadowed_rows(normals, N)
    lhs = t @ c[:, 0]
    z, wz = np.polynomial.legendre.leggauss(64)          # cos θ on [0, 1]: the hemisphere
    z, wz = 0.5 * (z + 1), 0.5 * wz
    phi = 2 * np.pi * np.arange(128) / 128
    zz, pp = np.meshgrid(z, phi, indexing="ij")
    r = np.sqrt(1 - zz ** 2)
    dirs = np.stack([r * np.cos(pp), r * np.sin(pp), zz], -1).reshape(-1, 3)
    weights = (wz[:, None] * z[:, None] * np.full(128, 2 * np.pi / 128)).reshape(-1)
    for n, value in zip(normals, lhs):
        # the rotation taking +z to n, applied to the directions: L(R ω) over the +z hemisphere
        axis = np.cross([0.0, 0.0, 1.0], n)
        angle = math.degrees(math.acos(np.clip(n[2], -1, 1)))
        rot = np.eye(3) if np.linalg.norm(axis) < 1e-12 else rotation_from_axis_angle(axis, angle)
        if np.linalg.norm(axis) < 1e-12 and n[2] < 0:
            rot = rotation_from_axis_angle([1.0, 0.0, 0.0], 180.0)
        local = rotate_coeffs(c, rot.T)                   # L'(ω) = L(R ω)
        exact = float(sh.reconstruct(local, dirs)[:, 0] @ weights) / math.pi
        assert value == pytest.approx(exact, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("mode", ["shadowed", "interreflected"])
def test_a_32_band_bake_holds_the_low_band_bake_in_its_first_coefficients(prt, scene, tmp_path,
                                                                         mode):
    # The same rays (same seed, samples and blocks) projected to 32 bands: the first 9
    # coefficients are the 3-band bake's up to the rounding of the longer products.
    outs = {}
    for bands in (3, N):
        out = tmp_path / f"{mode}{bands}.npz"
        r = prt("bake", scene, "-o", out, "--mode", mode, "--bands", bands, "--samples", 32,
                "--seed", 4, "-q")
        assert r.exit_code == 0, r.output
        outs[bands] = load_transport(out)
    high, low = outs[N], outs[3]
    assert high.bands == N and high.transport.shape[1] == N * N
    assert np.all(np.isfinite(high.transport))
    np.testing.assert_allclose(high.transport[:, :9], low.transport, rtol=1e-5, atol=1e-6)


def test_rendering_32_bands_reads_the_first_min_squared_coefficients(prt, scene, tmp_path):
    light3, light32 = tmp_path / "l3.npz", tmp_path / "l32.npz"
    c = _light(N, seed=2)
    save_lighting(light32, c, {})
    save_lighting(light3, c[:9], {})
    t3, t32 = tmp_path / "t3.npz", tmp_path / "t32.npz"
    for out, bands in ((t3, 3), (t32, N)):
        assert prt("bake", scene, "-o", out, "--mode", "unshadowed", "--bands", bands,
                   "-q").exit_code == 0
    images = {}
    for name, t, light in (("3x3", t3, light3), ("32x3", t32, light3), ("3x32", t3, light32),
                           ("32x32", t32, light32)):
        out = tmp_path / f"{name}.exr"
        r = prt("render", scene, "-t", t, "-l", light, "-o", out, "--width", 48,
                "--height", 32, "--background", "color:0", "-q")
        assert r.exit_code == 0, r.output
        images[name] = read_image(out)[..., :3]
    for name in ("32x3", "3x32"):
        np.testing.assert_allclose(images[name], images["3x3"], rtol=1e-5, atol=1e-6)
    # all 1,024 terms change the picture (the high bands of this light are not small)
    assert np.abs(images["32x32"] - images["3x3"]).max() > 1e-3
    assert np.all(np.isfinite(images["32x32"]))


def test_lighting_files_and_exports_hold_32_bands(prt, tmp_path):
    from prt_cli.envmap import reconstruct_latlong
    from prt_cli.imageio import write_image

    # a band-limited 32-band map, written and projected: every file that holds more than 3
    # bands keeps all 1,024 coefficients
    c = _light(N, seed=3)
    c[0] += 10.0 * math.sqrt(4 * math.pi)          # keep the map positive
    img = reconstruct_latlong(c, 512, 256)
    assert img.min() > 0
    write_image(tmp_path / "map.exr", img.astype(np.float32))
    npz, js, txt = tmp_path / "l.npz", tmp_path / "l.json", tmp_path / "light.txt"
    for out in (npz, js, txt):
        r = prt("project", tmp_path / "map.exr", "-o", out, "--bands", N, "--lights", 0, "-q")
        assert r.exit_code == 0, r.output
    got = load_lighting(npz).coeffs
    assert got.shape == (N * N, 3)
    # 256 rows of a 32-band function: the projection's own round-trip bound (test_envmap's
    # ROUND_TRIP_TOL, docs/accuracy.md), measured 4.2e-6 here — the deconvolution's error
    assert np.linalg.norm(got - c) <= 1e-4 * np.linalg.norm(c)
    np.testing.assert_allclose(read_lighting_json(js)[0], got, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(read_games202_light(txt), got, rtol=1e-6, atol=1e-5)
    r = prt("info", npz)
    assert r.exit_code == 0 and re.search(r"^bands\s+32$", r.output, re.M)


def test_bands_beyond_the_limit_are_refused_in_one_line(prt, scene, tmp_path):
    write = tmp_path / "l.npz"
    for args in (("project", "missing.hdr", "-o", write), ("bake", scene, "-o", write)):
        r = prt(*args, "--bands", N + 1)
        assert r.exit_code == 2
        assert r.output.strip().splitlines() == [
            line for line in r.output.strip().splitlines() if "--bands" in line]
        assert f"--bands must be between 1 and {N}, got {N + 1}" in r.output
    assert not write.exists()


def test_a_diffuse_bake_memory_cannot_hold_is_refused_with_its_size(prt, scene, tmp_path,
                                                                    monkeypatch):
    from prt_cli import resources

    monkeypatch.setattr(resources, "available_memory", lambda: 10_000_000)
    out = tmp_path / "t.npz"
    r = prt("bake", scene, "-o", out, "--bands", N, "--samples", 4096)
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1
    assert f"a {N}-band shadowed bake" in r.output and "of memory" in r.output
    assert "are available" in r.output and not out.exists()
    # what it asks for grows with the lattice's table, S × n² float64
    from prt_cli.transport.diffuse import bake_needs

    assert bake_needs(1000, 2000, N, samples=4096)["memory"] >= 4096 * N * N * 8
    assert bake_needs(1000, 2000, 3, samples=4096)["memory"] < 4096 * N * N * 8


def test_prt_view_refuses_more_bands_than_the_page_reads(prt, scene, tmp_path, monkeypatch):
    # The page reads all 32 bands prt writes (tests/test_viewer_browser.py): a page that
    # read fewer must refuse the rest in one line.
    monkeypatch.setattr("prt_cli.viewer.MAX_VIEW_BANDS", N - 1)
    from prt_cli.viewer import MAX_VIEW_BANDS

    t = tmp_path / "t.npz"
    assert prt("bake", scene, "-o", t, "--mode", "unshadowed", "--bands", N, "-q").exit_code == 0
    light = tmp_path / "l.npz"
    save_lighting(light, _light(3), {})
    site = tmp_path / "site"
    r = prt("view", scene, "-t", t, "-l", light, "-o", site)
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1
    assert f"has {N} bands; the viewer reads at most {MAX_VIEW_BANDS}" in r.output
    assert not site.exists()


@pytest.mark.parametrize("bands", [4, N])
def test_each_vertex_frame_rotation_is_the_exact_sh_rotation(bands):
    # The bake turns every vertex's local coefficients to the world by
    # D(Rz(φ) Ry(θ) Rz(α)), factored through X± = D(Rx(±90°)) — dense up to 16 bands, band by
    # band above: both must equal the recurrence's matrix of the whole rotation.
    from prt_cli.rotation import rotation_from_axis_angle as axis_angle
    from prt_cli.rotation import sh_rotation_matrix
    from prt_cli.transport import diffuse

    rng = np.random.default_rng(bands)
    c = rng.normal(size=(3, bands * bands))
    theta, phi, alpha = rng.uniform(0, 3, size=(3, 3))
    out = diffuse.rotate_to_world(c, theta, phi, alpha)
    for i in range(3):
        r = (axis_angle([0, 0, 1], math.degrees(phi[i])) @ axis_angle([0, 1, 0], math.degrees(theta[i]))
             @ axis_angle([0, 0, 1], math.degrees(alpha[i])))
        np.testing.assert_allclose(out[i], sh_rotation_matrix(r, bands) @ c[i], atol=1e-12)


def test_mesh_exports_and_the_sky_hold_32_bands(prt, scene, tmp_path):
    import trimesh

    from prt_cli.formats import gltf

    t = tmp_path / "t.npz"
    assert prt("bake", scene, "-o", t, "--mode", "unshadowed", "--bands", N, "-q").exit_code == 0
    transport = load_transport(t).transport
    light = tmp_path / "l.npz"
    save_lighting(light, _light(N, seed=5), {})
    r = prt("export", scene, "-t", t, "-l", light, "-o", tmp_path / "m.glb")
    assert r.exit_code == 0, r.output
    doc, binary = gltf.read_glb(tmp_path / "m.glb")
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    arr = {k: gltf.accessor_array(doc, binary, i) for k, i in attrs.items()}
    assert sum(k.startswith(gltf.TRANSPORT_PREFIX) for k in arr) == N * N // 4   # 256 VEC4
    np.testing.assert_array_equal(gltf.attributes_to_transport(arr, N * N, False), transport)
    assert prt("export", scene, "-t", t, "-l", light, "-o", tmp_path / "m.ply",
               "-q").exit_code == 0
    raw = trimesh.load(tmp_path / "m.ply", process=False).metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_allclose(raw[f"t{N * N - 1}"], transport[:, -1], rtol=1e-6)
    # prt sky's lighting at 32 bands: the sky without its sun, and the sun as a light
    r = prt("sky", "-o", tmp_path / "s.exr", "--lighting", tmp_path / "s.npz", "--bands", N,
            "--width", 128, "-q")
    assert r.exit_code == 0, r.output
    sky = load_lighting(tmp_path / "s.npz")
    assert sky.bands == N and len(sky.lights) == 1 and np.all(np.isfinite(sky.coeffs))
