"""prt_cli.render: camera conventions, sampling, Gouraud/texture shading, backgrounds, rotation.

Reference values are computed independently in the test (ray/plane intersection and
barycentrics in float64, SH evaluated directly; the texture through prt_cli.texture.sample_uv,
which tests/test_texture.py checks on its own), so a sign, a transposed frame or an
off-by-half-pixel in the renderer cannot pass. Meshes come from prt_cli.scenes. The shading
seam is tested with shaders the loop has never seen (positions, shadow rays).
"""

from __future__ import annotations

import contextlib
import math
import os

import numpy as np
import pytest

from conftest import asset
from prt_cli import render as R
from prt_cli import scenes, sh
from prt_cli.commands.options import flag_names
from prt_cli.errors import FormatError, InputError, MismatchError, ParameterError
from prt_cli.texture import sample_uv as sample_texture
from prt_cli.rotation import rotate_coeffs, rotation_from_axis_angle, rotation_from_euler

#: Embree's float32 hit points and barycentrics against float64 geometry in the test: a few
#: ulp of unit-sized scenes (the raycast tests see ≤ 2e-5); shading is linear in them.
F32_TOL = 2e-5
#: White furnace through a float EXR: float32 sums of n² ≤ 64 products of O(1) terms.
FURNACE_TOL = 1e-5

SQRT_4PI = math.sqrt(4.0 * math.pi)


# --------------------------------------------------------------------------- helpers

def sphere_mesh(subdivisions=3, radius=1.0, centre=(0, 0, 0), albedo=(0.8, 0.8, 0.8)):
    """:func:`prt_cli.scenes.icosphere` with its exact (radial) normals, as a Mesh."""
    return scenes.to_mesh(*scenes.icosphere(subdivisions, radius, centre), albedo=albedo)


def quad_mesh(size=2.0, z=0.0, uv=True, texture=None):
    """A square in the plane z = const facing +z, corners (±size/2, ±size/2)."""
    h = size / 2
    v = np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    tc = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) if uv else None
    return scenes.to_mesh(v, f, n, uv=tc, texture=texture)


def unshadowed_closed_form(normals, n_bands) -> np.ndarray:
    """T_i = (1/π) Â_l Y_i(n): the unshadowed diffuse transport (Ramamoorthi–Hanrahan)."""
    a = sh.per_coeff(sh.clamped_cosine_factors(n_bands)) / math.pi
    return (sh.eval_sh(normals, n_bands) * a).astype(np.float32)


def constant_light(n_bands, radiance=1.0) -> np.ndarray:
    c = np.zeros((n_bands * n_bands, 3))
    c[0] = SQRT_4PI * np.asarray(radiance, dtype=np.float64)
    return c


def random_light(n_bands, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(n_bands * n_bands, 3)) * 0.3
    c[0] += 3.0
    return c


def pixel_centre_rays(camera, w, h):
    j, i = np.mgrid[0:h, 0:w]
    return camera.ray_dirs(w, h, (i.ravel() + 0.5).astype(np.float32),
                           (j.ravel() + 0.5).astype(np.float32)).astype(np.float64)


def plane_hits(origin, dirs, z):
    """Float64 intersection of rays with the plane z = const: (points (N, 3), t (N,))."""
    t = (z - origin[2]) / dirs[:, 2]
    return origin + t[:, None] * dirs, t


def barycentric(p, a, b, c):
    """Barycentrics (wa, wb, wc) of points p (N, 3) in triangle (a, b, c), float64."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    wb = (d11 * d20 - d01 * d21) / den
    wc = (d00 * d21 - d01 * d20) / den
    return np.stack([1 - wb - wc, wb, wc], axis=1)


@contextlib.contextmanager
def refused(param, match=None):
    """A :class:`ParameterError` whose message names the API parameter ``param`` — and names
    it by its flag when the command line shows it (prt_cli.errors)."""
    with pytest.raises(ParameterError, match=match) as exc:
        yield exc
    assert param in exc.value.params, str(exc.value)
    names = flag_names("render")
    assert names[param] in exc.value.render(names)


class FunctionEnv:
    """A stand-in for an EnvMap: radiance given by a function of the direction."""

    def __init__(self, fn):
        self.fn = fn
        self.layout = "function"
        self.calls = []

    def lookup(self, dirs):
        self.calls.append(np.asarray(dirs))
        return self.fn(np.asarray(dirs, dtype=np.float64))


# --------------------------------------------------------------------------- camera

def test_look_at_frame_follows_conventions():
    cam = R.look_at((0, 0, 0), (0, 0, 1), (0, 1, 0), 60)
    # Looking along +z with +y up, -x is on the right (conventions §1, §6).
    np.testing.assert_allclose(cam.forward, [0, 0, 1])
    np.testing.assert_allclose(cam.right, [-1, 0, 0])
    np.testing.assert_allclose(cam.up, [0, 1, 0])
    cam = R.look_at((1, 2, 3), (-2, 0.5, 7), (0.1, 1, 0.2), 30)
    frame = np.stack([cam.forward, cam.right, cam.up])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(cam.forward, cam.up), cam.right, atol=1e-12)


def test_fov_is_horizontal_and_rows_grow_downwards():
    w, h, fov = 80, 40, 70.0
    cam = R.look_at((0, 0, 0), (0, 0, -1), (0, 1, 0), fov)
    pts = np.array([[w / 2, h / 2], [0, h / 2], [w, h / 2], [w / 2, 0], [w / 2, h]], np.float32)
    d = cam.ray_dirs(w, h, pts[:, 0], pts[:, 1]).astype(np.float64)
    np.testing.assert_allclose(d[0], cam.forward, atol=1e-7)
    half = np.degrees(np.arccos(np.clip(d[1:3] @ cam.forward, -1, 1)))
    np.testing.assert_allclose(half, fov / 2, atol=1e-4)
    assert d[1] @ cam.right < 0 < d[2] @ cam.right            # column 0 is the left edge
    assert d[3] @ cam.up > 0 > d[4] @ cam.up                  # row 0 is the top
    # Square pixels: the vertical half-angle follows from the aspect ratio.
    v_half = math.degrees(math.atan(math.tan(math.radians(fov / 2)) * h / w))
    np.testing.assert_allclose(np.degrees(np.arccos(d[3] @ cam.forward)), v_half, atol=1e-4)


def test_row_tables_give_the_same_rays_as_the_general_path():
    cam = R.look_at((1, 2, 3), (0, 0, 0), (0, 1, 0), 55)
    w, h = 37, 23
    fast = cam.row_dirs(w, h, 5, 11).astype(np.float64)
    fast /= np.linalg.norm(fast, axis=1, keepdims=True)
    j, i = np.mgrid[5:16, 0:w]
    slow = cam.ray_dirs(w, h, i.ravel() + 0.5, j.ravel() + 0.5)
    np.testing.assert_allclose(fast, slow, atol=1e-6)


@pytest.mark.parametrize("bad", [
    dict(origin=(0, 0, 0), target=(0, 0, 0)),
    dict(origin=(0, 0, 0), target=(0, 1, 0), up=(0, 1, 0)),
    dict(origin=(0, 0, 0), target=(0, 0, 1), up=(0, 0, 0)),
    dict(origin=(0, 0, 0), target=(0, 0, 1), fov=180),
    dict(origin=(0, 0, 0), target=(0, 0, 1), fov=0),
    dict(origin=(0, float("nan"), 0), target=(0, 0, 1)),
])
def test_degenerate_cameras_are_refused(bad):
    with pytest.raises(ParameterError):
        R.look_at(bad["origin"], bad["target"], bad.get("up", (0, 1, 0)), bad.get("fov", 45))


@pytest.mark.parametrize("w,h", [(64, 48), (48, 96)])
def test_automatic_framing_fits_the_bounding_sphere(w, h):
    mesh = sphere_mesh(2, radius=0.7, centre=(3, -1, 2))
    cam = R.frame_bounding_sphere(mesh.vertices, w, h, fov=40)
    d = mesh.vertices - cam.origin
    x = d @ cam.right / (d @ cam.forward)
    y = d @ cam.up / (d @ cam.forward)
    tx = math.tan(math.radians(20))
    ty = tx * h / w
    assert np.all(np.abs(x) < tx) and np.all(np.abs(y) < ty)
    # Tight: the sphere fills the narrower field of view to the 5 % margin.
    fill = max(np.abs(x).max() / tx, np.abs(y).max() / ty)
    assert 0.85 < fill < 1.0
    res = R.render(mesh, unshadowed_closed_form(mesh.normals, 2), constant_light(2), None, w, h)
    assert 0.2 < res.coverage < 0.8 and not res.warnings


# --------------------------------------------------------------------------- sampling

@pytest.mark.parametrize("spp", [2, 4, 6, 7, 16])
def test_jittered_samples_put_one_sample_in_every_stratum(spp):
    off = R.sample_offsets(500, spp, np.random.default_rng(3))
    assert off.shape == (500, spp, 2) and off.min() >= 0 and off.max() < 1
    a, b = R.stratification(spp)
    assert a * b == spp
    cell = np.floor(off[..., 0] * a) + a * np.floor(off[..., 1] * b)
    assert np.all(np.sort(cell, axis=1) == np.arange(spp))
    # Jitter differs between pixels (not one pattern repeated).
    assert np.std(off[:, 0, 0]) > 0.05


def test_one_sample_per_pixel_is_the_pixel_centre():
    assert np.all(R.sample_offsets(10, 1, None) == 0.5)


def test_coverage_of_a_triangle_equals_its_projected_area():
    # A triangle facing the camera; its exact image-plane area in pixels from the projection.
    v = np.array([[-0.6, -0.5, 0.0], [0.7, -0.3, 0.0], [-0.1, 0.65, 0.0]])
    mesh = scenes.to_mesh(v, [[0, 1, 2]], np.tile([0, 0, 1.0], (3, 1)))
    w, h = 64, 48
    cam = R.look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 40)
    res = R.render(mesh, unshadowed_closed_form(mesh.normals, 1), constant_light(1), cam, w, h,
                   spp=16, background="transparent", seed=5)
    t = math.tan(math.radians(20))
    d = v - cam.origin
    px = (d @ cam.right / (d @ cam.forward) / t + 1) * w / 2
    py = (1 - d @ cam.up / (d @ cam.forward) / (t * h / w)) * h / 2
    area = 0.5 * abs((px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]))
    # 16 stratified samples per pixel: the edge pixels' coverage error averages out; ≤ 1 %.
    assert res.image[..., 3].sum() == pytest.approx(area, rel=0.01)


def test_same_seed_same_image_other_seed_other_edges():
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 3)
    cam = R.look_at((0, 0, 4), (0, 0, 0))
    a = R.render(mesh, T, random_light(3), cam, 40, 30, spp=4, seed=1).image
    b = R.render(mesh, T, random_light(3), cam, 40, 30, spp=4, seed=1).image
    c = R.render(mesh, T, random_light(3), cam, 40, 30, spp=4, seed=2).image
    assert np.array_equal(a, b) and not np.array_equal(a, c)


# --------------------------------------------------------------------------- shading

def test_white_furnace_closed_form_transport_gives_the_albedo():
    albedo = (0.9, 0.5, 0.2)
    mesh = sphere_mesh(3, albedo=albedo)
    T = unshadowed_closed_form(mesh.normals, 8)
    res = R.render(mesh, T, constant_light(8), R.look_at((0, 0.5, 3), (0, 0, 0)), 48, 36,
                   spp=2, background="transparent")
    cov = res.image[..., 3] > 0
    assert cov.sum() > 300
    np.testing.assert_allclose(res.image[cov][:, :3], np.broadcast_to(albedo, (cov.sum(), 3)),
                               atol=FURNACE_TOL)


def test_gouraud_interpolates_vertex_radiance_with_barycentrics():
    mesh = quad_mesh(2.0, uv=False)
    rng = np.random.default_rng(7)
    T = rng.uniform(0.1, 1.0, size=(4, 9)).astype(np.float32)
    light = random_light(3, seed=2)
    cam = R.look_at((0.2, -0.1, 2.5), (0, 0, 0), (0, 1, 0), 30)
    w, h = 40, 30
    res = R.render(mesh, T, light, cam, w, h)
    d = pixel_centre_rays(cam, w, h)
    p, _ = plane_hits(cam.origin, d, 0.0)
    radiance = 0.8 * (T.astype(np.float64) @ light)              # (4, 3) per vertex
    expected = np.zeros((w * h, 3))
    inside = np.zeros(w * h, bool)
    for tri in mesh.faces:
        b = barycentric(p, *mesh.vertices[tri])
        ok = np.all(b >= 1e-4, axis=1)                            # away from the diagonal
        expected[ok] = b[ok] @ radiance[tri]
        inside |= ok
    got = res.image.reshape(-1, 4)[:, :3]
    assert inside.sum() > 200
    np.testing.assert_allclose(got[inside], expected[inside], rtol=F32_TOL, atol=F32_TOL)


def test_texture_albedo_is_looked_up_per_pixel_through_interpolated_uv():
    tex = np.zeros((4, 4, 3), np.float32)
    tex[..., 0] = np.arange(4)[None, :] / 3.0                     # red grows to the right
    tex[..., 1] = np.arange(4)[:, None] / 3.0                     # green grows downwards
    tex[..., 2] = 0.25
    mesh = quad_mesh(2.0, uv=True, texture=tex)
    T = unshadowed_closed_form(mesh.normals, 2)
    cam = R.look_at((0, 0, 2.2), (0, 0, 0), (0, 1, 0), 50)
    w, h = 32, 32
    res = R.render(mesh, T, constant_light(2, 1.5), cam, w, h, background="transparent")
    d = pixel_centre_rays(cam, w, h)
    p, _ = plane_hits(cam.origin, d, 0.0)
    inside = np.all(np.abs(p[:, :2]) < 0.98, axis=1)
    uv = (p[inside, :2] + 1.0) / 2.0                              # the quad's UV = position
    expected = 1.5 * sample_texture(tex, uv)                      # irradiance factor 1.5
    got = res.image.reshape(-1, 4)[inside, :3]
    np.testing.assert_allclose(got, expected, atol=1e-4)
    # Orientation: v = 1 is the top of the texture (row 0): the top of the image is green-free.
    assert res.image[2, w // 2, 1] < res.image[-3, w // 2, 1]


def test_mary_white_furnace_shows_the_texture():
    from prt_cli.meshio import load_mesh

    from prt_cli.imageio import read_image

    mesh = load_mesh(asset("meshes/games202_mary/mary.obj"))
    # Mary's .mtl does not name its texture (GAMES202 loads it separately): pass it.
    tex = read_image(asset("meshes/games202_mary/MC003_Kozakura_Mari.png"))[..., :3]
    T = unshadowed_closed_form(mesh.normals, 2)
    res = R.render(mesh, T, constant_light(2), None, 48, 64, background="transparent",
                   texture=tex)
    cov = res.image[..., 3] == 1
    rgb = res.image[cov][:, :3]
    assert cov.sum() > 200
    # Constant light 1 and unshadowed transport: each pixel is a texture value in [0, 1],
    # with the texture's own colour variety (not one flat colour).
    assert rgb.min() >= -FURNACE_TOL and rgb.max() <= 1 + FURNACE_TOL
    assert rgb.std(axis=0).max() > 0.02


def test_band_counts_use_the_first_min_bands():
    mesh = sphere_mesh(2)
    T8 = unshadowed_closed_form(mesh.normals, 8)
    L8 = random_light(8, seed=4)
    cam = R.look_at((0, 1, 3), (0, 0, 0))
    black = "color:0,0,0"          # the sh background would show all of each lighting's bands
    with R.Renderer(mesh, T8[:, :16]) as r4:
        a = r4.render(L8, cam, 24, 18, background=black)
        b = r4.render(L8[:16], cam, 24, 18, background=black)
        assert (a.bands, a.light_bands, a.transport_bands) == (4, 8, 4)
    with R.Renderer(mesh, T8) as r8:
        c = r8.render(L8[:16], cam, 24, 18, background=black)
        assert (c.bands, c.light_bands, c.transport_bands) == (4, 4, 8)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_allclose(a.image, c.image, atol=1e-5)


def test_per_channel_transport_is_used_per_colour():
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 3)
    scale = np.array([0.5, 1.0, 2.0], np.float32)
    T3 = T[:, :, None] * scale
    L = random_light(3, seed=1)
    cam = R.look_at((0, 1, 3), (0, 0, 0))
    a = R.render(mesh, T, L, cam, 24, 18, background="transparent").image
    b = R.render(mesh, T3, L, cam, 24, 18, background="transparent").image
    np.testing.assert_allclose(b[..., :3], a[..., :3] * scale, rtol=1e-5, atol=1e-6)


def test_transport_of_another_mesh_is_refused_naming_both_files():
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 2)
    with pytest.raises(MismatchError, match=r"t\.npz.*m\.obj"):
        R.Renderer(mesh, T[:-1], mesh_path="m.obj", transport_path="t.npz")

    class Baked:
        transport = T
        fingerprint = "0123456789abcdef"
        path = "t.npz"

    with pytest.raises(MismatchError, match="fingerprint"):
        R.Renderer(mesh, Baked(), mesh_path="m.obj")


# --------------------------------------------------------------------------- the shading seam

class _Baked:
    """A transport object of a given kind (what prt_cli.formats.Transport looks like to render)."""

    def __init__(self, transport, kind, path="seam.prt.npz"):
        self.transport, self.kind, self.path = transport, kind, path


class _ProbeShader:
    """A test shader for the kind ``test-probe``: radiance = hit position (``what="position"``),
    or lit/occluded under one distant light of direction ``light`` (``what="shadow"``: one
    shadow ray per hit, rotated with the lighting). The loop knows nothing of it."""

    kind = "test-probe"
    bands = 1

    def __init__(self, surface, transport, *, what="position", light=(0.0, 1.0, 0.0)):
        self.what, self.light = what, np.asarray(light, np.float64) / np.linalg.norm(light)

    def frame(self, coeffs, rotation, lights=None):
        d = self.light if rotation is None else rotation @ self.light
        return _ProbeFrame(self.what, d)


class _ProbeFrame:
    def __init__(self, what, light):
        self.what, self.light = what, light
        self.shadow_rays_per_hit = 1 if what == "shadow" else 0
        self.seen = []

    def radiance_bound(self):
        return 10.0

    def shadow_rays(self, hits):
        if self.what != "shadow":
            return None
        o = hits.positions + 1e-4 * hits.normals
        return (o.astype(np.float32), np.broadcast_to(self.light, o.shape).astype(np.float32),
                math.inf)

    def shade(self, hits, occluded):
        self.seen.append(hits)
        if self.what == "position":
            return hits.positions.T.astype(np.float32)
        lit = (~occluded).astype(np.float32)
        return np.stack([lit, lit * hits.albedo[:, 1], hits.normals[:, 1]])


def _probe_renderer(monkeypatch, mesh, **shading):
    monkeypatch.setitem(R.SHADERS, "test-probe", _ProbeShader)
    return R.Renderer(mesh, _Baked(np.zeros((mesh.n_vertices, 1), np.float32), "test-probe"),
                      shading=shading)


def test_a_new_shader_gets_hit_positions_directions_and_distances_from_the_loop(monkeypatch):
    mesh = quad_mesh(2.0, uv=False)
    cam = R.look_at((0.2, -0.1, 2.5), (0, 0, 0), (0, 1, 0), 30)
    w, h = 40, 30
    with _probe_renderer(monkeypatch, mesh) as r:
        img = r.render(constant_light(1), cam, w, h, background="transparent").image
    d = pixel_centre_rays(cam, w, h)
    p, _ = plane_hits(cam.origin, d, 0.0)
    inside = np.all(np.abs(p[:, :2]) < 0.99, axis=1)
    got = img.reshape(-1, 4)
    assert inside.sum() > 200 and np.all(got[inside, 3] == 1)
    np.testing.assert_allclose(got[inside, :3], p[inside], atol=F32_TOL)


@pytest.mark.parametrize("spp", [1, 4])
def test_hits_derive_consistent_geometry_and_material(monkeypatch, spp):
    mesh = sphere_mesh(2, albedo=(0.9, 0.5, 0.2))
    cam = R.look_at((0.3, 0.5, 3), (0, 0, 0))
    with _probe_renderer(monkeypatch, mesh) as r:
        frame = _ProbeFrame("position", None)
        monkeypatch.setattr(r.shader, "frame", lambda *a: frame)
        r.render(constant_light(1), cam, 24, 18, spp=spp, seed=3)
    assert frame.seen
    for hits in frame.seen:
        # The ray from the camera along the unit direction reaches the hit at its distance.
        np.testing.assert_allclose(np.linalg.norm(hits.dirs, axis=1), 1, atol=1e-6)
        np.testing.assert_allclose(cam.origin + hits.distances[:, None] * hits.dirs,
                                   hits.positions, atol=1e-5)
        np.testing.assert_array_equal(hits.view, -hits.dirs)
        # On a sphere the interpolated vertex normals are close to the radial direction …
        radial = hits.positions / np.linalg.norm(hits.positions, axis=1, keepdims=True)
        assert np.all(np.sum(hits.normals * radial, axis=1) > 0.99)
        np.testing.assert_allclose(np.linalg.norm(hits.normals, axis=1), 1, atol=1e-6)
        # … facing the camera (but at grazing silhouettes), and the albedo is the mesh's.
        assert np.mean(np.sum(hits.normals * hits.dirs, axis=1) < 0) > 0.95
        np.testing.assert_allclose(hits.albedo, np.broadcast_to((0.9, 0.5, 0.2),
                                                                (len(hits), 3)), atol=1e-6)
        assert np.all(np.diff(hits.samples) > 0) and hits.samples.max() < 24 * 18 * spp


def test_shadow_rays_of_a_shader_are_traced_by_the_loop_and_rotate_with_the_light(monkeypatch):
    """A ground plane and a floating square under one distant light: the plane is dark exactly
    where the square's shadow falls, lit elsewhere (ray/square intersection in float64 here).
    A turntable turns the light by 180° about y: the shadow moves to the other side."""
    v, f, n = scenes.merge(scenes.plane_part(41, 4.0, 0.0), scenes.plane_part(2, 1.0, 0.5))
    mesh = scenes.to_mesh(v, f, n, albedo=0.5)
    cam = R.look_at((-2.5, 3.0, 0.0), (-0.5, 0.0, 0.0), (0, 1, 0), 60)
    w, h = 48, 36
    light = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    with _probe_renderer(monkeypatch, mesh, what="shadow", light=light) as r:
        frames = [res.image.reshape(-1, 4) for res in
                  r.turntable(constant_light(1), cam, w, h, 2, spin_axis="y")]
        assert r.shader.frame(None, None).shadow_rays_per_hit == 1
    d = pixel_centre_rays(cam, w, h)
    t = -cam.origin[1] / d[:, 1]
    p = cam.origin + t[:, None] * d                                   # on the plane y = 0

    def through_square(q, direction):
        """Whether the line from q along direction ((3,) or (N, 3)) crosses the square at
        y = ½: 1 yes, 0 no, −1 within ±0.05 of its edge (not tested)."""
        direction = np.broadcast_to(direction, q.shape)
        at = q + direction * ((0.5 - q[:, 1]) / direction[:, 1])[:, None]
        m = np.max(np.abs(at[:, [0, 2]]), axis=1)
        return np.where(m < 0.45, 1, np.where(m > 0.55, 0, -1))

    seen = through_square(p, -d) == 0                                 # not behind the square
    plane = (frames[0][:, 2] > 0.999) & seen & np.all(np.abs(p[:, [0, 2]]) < 1.95, axis=1)
    for img, direction in ((frames[0], light), (frames[1], light * [-1, 1, 1])):
        shadowed = through_square(p, direction)
        lit, dark = plane & (shadowed == 0), plane & (shadowed == 1)
        assert lit.sum() > 300
        np.testing.assert_array_equal(img[lit, 0], 1.0)
        np.testing.assert_array_equal(img[dark, 0], 0.0)
        np.testing.assert_allclose(img[lit, 1], 0.5, atol=1e-6)      # the albedo at the hit
    # Frame 0 shows a shadow; frame 1 (the cached hits, re-shaded) has it elsewhere.
    first = plane & (through_square(p, light) == 1)
    assert first.sum() > 30 and np.all(frames[1][first, 0] == 1.0)


def test_shaders_are_chosen_by_the_transport_kind_not_the_array_shape(monkeypatch):
    mesh = sphere_mesh(1)
    T = unshadowed_closed_form(mesh.normals, 2)
    cam = R.look_at((0, 0, 3), (0, 0, 0))
    # A kind without a shader is refused naming the file, whatever the array looks like.
    with pytest.raises(FormatError, match=r"^seam\.prt\.npz: transport kind 'anisotropic'"):
        R.Renderer(mesh, _Baked(T, "anisotropic"))
    # The recorded kind rules: a diffuse-rgb file must hold (V, n², 3).
    with pytest.raises(ValueError, match="diffuse-rgb"):
        R.Renderer(mesh, _Baked(T, "diffuse-rgb"))
    # Bare arrays are the diffuse kinds, told by their shape.
    assert R.transport_kind(T) == "diffuse" and R.transport_kind(T[:, :, None] * [1, 1, 1]) \
        == "diffuse-rgb"
    a = R.render(mesh, T, constant_light(2), cam, 12, 8).image
    b = R.render(mesh, _Baked(T, "diffuse"), constant_light(2), cam, 12, 8).image
    np.testing.assert_array_equal(a, b)
    # A registered kind renders through its own shader.
    with _probe_renderer(monkeypatch, mesh) as r:
        assert isinstance(r.shader, _ProbeShader) and r.kind == "test-probe"
    with pytest.raises(ParameterError, match="exponent"):
        R.Renderer(mesh, T, shading={"exponent": 8})       # diffuse takes no options


# --------------------------------------------------------------------------- backgrounds

def test_backgrounds_color_transparent_sh_and_rotated_env_agree():
    mesh = sphere_mesh(1, radius=0.3)
    T = unshadowed_closed_form(mesh.normals, 4)
    L = random_light(4, seed=9)
    Rm = rotation_from_euler([20, -70, 35])
    cam = R.look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 90)
    w, h = 32, 24
    d = pixel_centre_rays(cam, w, h)
    with R.Renderer(mesh, T) as r:
        col = r.render(L, cam, w, h, background="color:0.1,0.2,0.3").image
        tra = r.render(L, cam, w, h, background="transparent").image
        shb = r.render(L, cam, w, h, background="sh", rotation=Rm).image
        env = FunctionEnv(lambda dd: sh.reconstruct(L, dd))
        enb = r.render(L, cam, w, h, background="env", env=env, rotation=Rm).image
    miss = (tra[..., 3] == 0).ravel()
    assert miss.sum() > 400
    np.testing.assert_allclose(col.reshape(-1, 4)[miss, :3], np.tile([0.1, 0.2, 0.3], (miss.sum(), 1)),
                               atol=1e-7)
    assert np.all(col[..., 3] == 1) and np.all(tra.reshape(-1, 4)[miss] == 0)
    # The SH background is the rotated light's reconstruction Σ c'_i Y_i(d) …
    expect = sh.reconstruct(rotate_coeffs(L, Rm), d)
    np.testing.assert_allclose(shb.reshape(-1, 4)[miss, :3], expect[miss], rtol=1e-4, atol=1e-4)
    # … and the env background, looked up at R⁻¹d, shows the same rotated environment.
    np.testing.assert_allclose(enb.reshape(-1, 4)[miss, :3], expect[miss], rtol=1e-4, atol=1e-4)
    # The surface does not depend on the background.
    hit = ~miss
    np.testing.assert_array_equal(col.reshape(-1, 4)[hit, :3], tra.reshape(-1, 4)[hit, :3])


def test_env_background_is_looked_up_at_inverse_rotated_direction():
    mesh = sphere_mesh(1, radius=0.1, centre=(0, 0, -50))
    T = unshadowed_closed_form(mesh.normals, 1)
    env = FunctionEnv(lambda dd: (dd + 1.0) / 2.0)
    cam = R.look_at((0, 0, 0), (0, 0, 1), (0, 1, 0), 100)
    Rm = rotation_from_axis_angle([0, 1, 0], 90)
    w, h = 20, 10
    img = R.render(mesh, T, constant_light(1), cam, w, h, background="env", env=env,
                   rotation=Rm).image
    d = pixel_centre_rays(cam, w, h)
    np.testing.assert_allclose(img.reshape(-1, 4)[:, :3], (d @ Rm + 1) / 2, atol=1e-6)
    # The pixel looking along +x sees what was at +z before the light turned +90° about +y.
    cam_x = R.look_at((0, 0, 0), (1, 0, 0), (0, 1, 0), 10)
    centre = R.render(mesh, T, constant_light(1), cam_x, 2, 2, background="env", env=env,
                      rotation=Rm).image[..., :3].mean(axis=(0, 1))
    np.testing.assert_allclose(centre, [0.5, 0.5, 1.0], atol=0.02)


@pytest.mark.parametrize("text", ["colour:1,2", "color:-1,0,0", "plaid", "color:a,b,c"])
def test_bad_background_is_refused(text):
    with refused("background"):
        R.parse_background(text)


def test_env_background_without_a_map_is_refused():
    mesh = sphere_mesh(1)
    with refused("env", match="^background env needs env FILE"):
        R.render(mesh, unshadowed_closed_form(mesh.normals, 1), constant_light(1), None, 8, 8,
                 background="env")


@pytest.mark.parametrize("size", [(0, 10, 1), (10, -1, 1), (40000, 10, 1), (10, 10, 0),
                                  (20000, 20000, 16)])
def test_zero_or_absurd_image_size_is_refused(size):
    with pytest.raises(ParameterError):
        R.check_image_size(*size)


# --------------------------------------------------------------------------- warnings

def test_camera_looking_at_nothing_warns():
    mesh = sphere_mesh(1)
    res = R.render(mesh, unshadowed_closed_form(mesh.normals, 1), constant_light(1),
                   R.look_at((0, 0, 5), (0, 0, 10)), 16, 12)
    assert res.coverage == 0 and len(res.warnings) == 1 and "sees nothing" in res.warnings[0]


def test_camera_inside_a_closed_mesh_warns():
    mesh = sphere_mesh(2)
    res = R.render(mesh, unshadowed_closed_form(mesh.normals, 1), constant_light(1),
                   R.look_at((0, 0.1, 0.2), (0, 0, 1)), 16, 12)
    assert res.coverage == 1 and len(res.warnings) == 1 and "inside" in res.warnings[0]


# --------------------------------------------------------------------------- rotation, turntable

def test_rotation_about_the_axis_of_a_zonal_light_changes_nothing():
    # Zonal harmonics (m = 0) are symmetric about the SH polar axis +z (conventions §2).
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 6)
    L = np.zeros((36, 3))
    for l in range(6):
        L[l * (l + 1)] = [1.0 / (l + 1), 0.5, 2.0 / (l + 2)]
    L[0] += 3
    cam = R.look_at((1, 2, 3), (0, 0, 0))
    with R.Renderer(mesh, T) as r:
        a = r.render(L, cam, 24, 18, background="sh").image
        b = r.render(L, cam, 24, 18, background="sh",
                     rotation=rotation_from_axis_angle([0, 0, 1], 73)).image
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_turntable_frames_are_the_spun_light_and_360_degrees_is_identity(monkeypatch):
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 4)
    L = random_light(4, seed=3)
    R0 = rotation_from_euler([10, 0, 30])
    cam = R.look_at((0, 0.5, 3), (0, 0, 0))
    with R.Renderer(mesh, T) as r:
        frames = [f.image for f in r.turntable(L, cam, 24, 18, 4, spin_axis="y", rotation=R0,
                                               spp=2, background="sh")]
        for k in (0, 2):
            Rk = rotation_from_axis_angle([0, 1, 0], 90 * k) @ R0
            ref = r.render(L, cam, 24, 18, spp=2, background="sh", rotation=Rk).image
            np.testing.assert_allclose(frames[k], ref, atol=1e-6)
        full = r.render(L, cam, 24, 18, spp=2, background="sh",
                        rotation=rotation_from_axis_angle([0, 1, 0], 360) @ R0).image
        np.testing.assert_allclose(full, frames[0], atol=1e-5)
        # Without the cache of primary hits (large images) the frames are the same.
        monkeypatch.setattr(R.renderer, "CACHE_SAMPLES", 0)
        again = [f.image for f in r.turntable(L, cam, 24, 18, 4, spin_axis="y", rotation=R0,
                                              spp=2, background="sh")]
    for a, b in zip(frames, again):
        np.testing.assert_array_equal(a, b)
    assert all(np.abs(a - b).mean() > 1e-3 for a, b in zip(frames, frames[1:]))


def test_turntable_frame_names():
    assert [p.name for p in R.frame_paths("out/x.png", 3)] == ["x_0000.png", "x_0001.png",
                                                                "x_0002.png"]
    assert [str(p) for p in R.frame_paths("a.exr", 1)] == ["a.exr"]


def test_contact_sheet_tiles_frames_row_major():
    frames = [np.full((2, 3, 1), k, np.uint8) for k in range(5)]
    s = R.contact_sheet(frames)
    assert s.shape == (4, 9, 1)                                   # 3 columns, 2 rows
    assert s[0, 0, 0] == 0 and s[0, 3, 0] == 1 and s[2, 0, 0] == 3 and s[2, 3, 0] == 4
    assert s[2, 6, 0] == 0                                        # the empty last cell


def test_rotated_sky_background_and_lighting_move_the_sun_together(tmp_path):
    """Real EnvMap of a generated sky: after --rotate y:90 the camera looking along the
    rotated sun direction sees the sun, and the surface lit by the rotated light matches
    the lighting projected from the rotated map."""
    from prt_cli import envmap
    from prt_cli.imageio import write_image
    from prt_cli.sky import SkyParams, make_sky, sun_direction

    img, info = make_sky(256, SkyParams(sun_elevation=20, sun_azimuth=0))    # sun towards +z
    path = tmp_path / "sky.exr"
    write_image(path, img)
    env = envmap.load_envmap(path)
    Rm = rotation_from_axis_angle([0, 1, 0], 90)
    sun_after = Rm @ sun_direction(20, 0)                                    # now towards +x
    mesh = sphere_mesh(1, radius=0.01, centre=(0, -50, 0))                   # out of view
    T = unshadowed_closed_form(mesh.normals, 1)
    cam = R.look_at((0, 0, 0), sun_after, (0, 1, 0), 10)
    n = 21
    with R.Renderer(mesh, T) as r:
        turned = r.render(constant_light(1), cam, n, n, background="env", env=env,
                          rotation=Rm).image
        still = r.render(constant_light(1), cam, n, n, background="env", env=env).image
    lum = (turned[..., :3] @ np.array([0.2126, 0.7152, 0.0722])).ravel()
    brightest = pixel_centre_rays(cam, n, n)[np.argmax(lum)]
    # Bilinear lookup peaks at the centre of the map's sun texel: within one texel (1.4°).
    assert math.degrees(math.acos(min(1.0, brightest @ sun_after))) < 1.41
    assert lum.max() > 100 * (still[..., :3] @ np.array([0.2126, 0.7152, 0.0722])).max()
    # The surface: lighting projected from the map then rotated = projected from the map
    # rotated at projection time (prt project --rotate).
    ball = sphere_mesh(2)
    Tb = unshadowed_closed_form(ball.normals, 4)
    view = R.look_at((0, 0.5, 3), (0, 0, 0))
    with R.Renderer(ball, Tb) as r:
        a = r.render(envmap.project_envmap(env, 4), view, 24, 18, rotation=Rm).image
        b = r.render(envmap.project_envmap(env, 4, rotation=Rm), view, 24, 18).image
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4 * a.max())


# --------------------------------------------------------------------------- limits, messages

def test_degenerate_camera_messages_show_vectors_as_typed():
    for args, param, needle in [(((0, 0, 0), (0, 0, 0)), "target", "same point 0,0,0"),
                                (((0, 0, 0), (0, 0, 1), (0, 0, 0)), "up", "^up 0,0,0 is zero"),
                                (((0, 0, 3), (0, 0, 0), (0, 0, 2)), "up",
                                 "view direction 0,0,-1")]:
        with refused(param, match=needle) as exc:
            R.look_at(*args)
        assert "np.float64" not in str(exc.value) and "(" not in str(exc.value).split(";")[0]


@pytest.mark.parametrize("size,param,needle", [((16385, 8, 1), "width", "^width"),
                                               ((8, 16385, 1), "height", "^height"),
                                               ((16384, 4097, 1), "width", "Mpx"),
                                               ((8192, 8192, 17), "spp", "samples"),
                                               ((8, 8, R.MAX_SPP + 1), "spp", "^spp")])
def test_image_limits_name_the_limit(size, param, needle):
    with refused(param, match=needle):
        R.check_image_size(*size)


def test_largest_accepted_sizes_pass_the_check():
    R.check_image_size(R.MAX_SIDE, R.MAX_PIXELS // R.MAX_SIDE, 1)
    R.check_image_size(8192, 8192, R.MAX_SAMPLES // (8192 * 8192))
    R.check_image_size(R.MAX_SIDE, 16, R.MAX_SPP)


@pytest.mark.parametrize("ev", [64.5, -65, 2000, float("nan"), float("inf")])
def test_exposure_beyond_64_stops_is_refused(ev):
    with refused("exposure"):
        R.check_exposure(ev)


def test_exposure_limits_are_accepted():
    assert R.check_exposure(64) == 64 and R.check_exposure(-64) == -64


def test_turntable_gif_and_sheet_memory_limits():
    R.check_turntable_extras(640, 480, 100000)                       # frames only: streamed
    R.check_turntable_extras(8, 8, R.MAX_GIF_FRAMES, gif=True)
    with refused("gif", match="^gif takes at most"):
        R.check_turntable_extras(8, 8, R.MAX_GIF_FRAMES + 1, gif=True)   # 16-bit GIF delays
    R.check_turntable_extras(640, 480, 360, gif=True)                # 110 Mpx of 8-bit frames
    with refused("gif", match="^gif keeps all"):
        R.check_turntable_extras(640, 480, 1000, gif=True)
    with refused("sheet", match="^sheet of 360 frames"):
        R.check_turntable_extras(640, 480, 360, sheet=True)          # a 12800x9600 sheet


@pytest.mark.parametrize("w,h,spp,chunk", [(640, 480, 1, None), (640, 480, 64, None),
                                           (16384, 3, 4096, None), (37, 5, 3, 100),
                                           (16, 4, 1, 5), (7, 3, 50, 40)])
def test_pixel_chunks_cover_every_pixel_once_with_bounded_samples(monkeypatch, w, h, spp,
                                                                   chunk):
    if chunk is not None:
        monkeypatch.setattr(R.pixels, "CHUNK_SAMPLES", chunk)
    chunks = R.pixel_chunks(w, h, spp)
    starts = np.array([p for p, _ in chunks])
    sizes = np.array([n for _, n in chunks])
    assert starts[0] == 0 and np.all(starts[1:] == starts[:-1] + sizes[:-1])
    assert starts[-1] + sizes[-1] == w * h and np.all(sizes > 0)
    assert sizes.max() * spp <= max(R.pixels.CHUNK_SAMPLES, spp)


@pytest.mark.parametrize("spp", [1, 4])
def test_chunks_of_partial_rows_render_the_same_frame(monkeypatch, spp):
    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 3)
    L = random_light(3, seed=5)
    cam = R.look_at((0.3, 0.5, 2.5), (0, 0, 0))
    with R.Renderer(mesh, T) as r:
        whole = r.render(L, cam, 16, 12, spp=spp, background="transparent")
        monkeypatch.setattr(R.pixels, "CHUNK_SAMPLES", 5 * spp)          # 5 pixels per chunk
        assert R.pixel_chunks(16, 12, spp)[1] == (5, 5)
        parts = r.render(L, cam, 16, 12, spp=spp, background="transparent")
    if spp == 1:
        # Pixel centres: the same rays through the general path (float32 ray set-up).
        np.testing.assert_allclose(parts.image, whole.image, atol=F32_TOL)
    else:
        # Other jitter streams per chunk: the coverage agrees statistically (192 pixels ×
        # 4 samples; the silhouette pixels vary), and every fully covered pixel is the same
        # smooth shading up to its sub-pixel position.
        assert abs(parts.coverage - whole.coverage) < 0.02
        full = (whole.image[..., 3] == 1) & (parts.image[..., 3] == 1)
        np.testing.assert_allclose(parts.image[full], whole.image[full], atol=0.05)


def test_frame_memory_does_not_grow_with_the_sample_count(monkeypatch):
    """The hits of each chunk are dropped once it is shaded: peak numpy memory is the image
    plus a few chunks in flight, not the ~20 B/sample that keeping them all would take."""
    import tracemalloc

    mesh = sphere_mesh(2)
    T = unshadowed_closed_form(mesh.normals, 2)
    monkeypatch.setattr(R.pixels, "CHUNK_SAMPLES", 4096)
    cam = R.look_at((0, 0, 1.6), (0, 0, 0), fov=60)          # the ball fills the frame
    w = h = 64
    spp = 64                                                 # 262 144 samples, 64 chunks
    with R.Renderer(mesh, T, threads=1) as r:
        r.render(constant_light(2), cam, 8, 8)               # build the BVH outside the trace
        tracemalloc.start()
        try:
            res = r.render(constant_light(2), cam, w, h, spp=spp, background="sh")
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert res.coverage > 0.9
    samples = w * h * spp
    # Per chunk in flight: ~100 B/sample of temporaries; a few chunks plus the 16 B/px image.
    assert peak < 16 * w * h + 8 * 100 * R.pixels.CHUNK_SAMPLES
    assert peak < 0.25 * 20 * samples


def test_largest_seed_renders_and_negative_seeds_are_refused():
    mesh = sphere_mesh(1)
    T = unshadowed_closed_form(mesh.normals, 1)
    cam = R.look_at((0, 0, 3), (0, 0, 0))
    with R.Renderer(mesh, T) as r:
        a = r.render(constant_light(1), cam, 12, 8, spp=4, seed=2**63 - 1).image
        b = r.render(constant_light(1), cam, 12, 8, spp=4, seed=2**63 - 1).image
        c = r.render(constant_light(1), cam, 12, 8, spp=4, seed=0).image
        np.testing.assert_array_equal(a, b)
        assert np.any(a != c)
        for bad in (-1, 1.5, "3"):
            with refused("seed"):
                r.render(constant_light(1), cam, 12, 8, spp=4, seed=bad)


def test_mesh_beyond_float32_range_is_refused_naming_the_file():
    import warnings

    mesh = sphere_mesh(1)
    mesh.vertices[0] = (1e39, 0, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match=r"^big\.obj: vertex coordinates reach 1e\+39"):
            R.Renderer(mesh, unshadowed_closed_form(mesh.normals, 1), mesh_path="big.obj")


def test_mesh_beyond_the_coordinate_limit_is_refused_before_tracing():
    """conventions.MAX_COORDINATE (1e12, where Embree's float32 hit distances still hold) is
    the limit for rendering too, as for loading: 2e12 is refused naming the file, not passed
    on to the ray caster; a mesh at the limit renders."""
    from prt_cli.conventions import MAX_COORDINATE

    mesh = sphere_mesh(1)
    T = unshadowed_closed_form(mesh.normals, 1)
    mesh.vertices *= 2 * MAX_COORDINATE
    with pytest.raises(InputError, match=r"^far\.obj: vertex coordinates reach 2e\+12, .*1e\+12"):
        R.Renderer(mesh, T, mesh_path="far.obj")
    mesh.vertices *= 0.5
    res = R.render(mesh, T, constant_light(1), None, 8, 8)
    assert res.coverage > 0.2 and np.all(np.isfinite(res.image))


@pytest.mark.parametrize("background", ["transparent", "sh"])
def test_lighting_that_overflows_float32_is_refused_without_warnings(background):
    import warnings

    mesh = sphere_mesh(1)
    T = unshadowed_closed_form(mesh.normals, 2)
    L = constant_light(2) * (1e36 if background == "transparent" else 1.0)
    if background == "sh":
        L[3] = 1e31                   # surface fine (×Â₁/π ≈ 0.67), background Y₁ too large
        T = T * 1e-2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with R.Renderer(mesh, T, transport_path="t.prt.npz") as r:
            with pytest.raises(ParameterError, match="t.prt.npz.*float32"):
                r.render(L, R.look_at((0, 0, 3), (0, 0, 0)), 8, 8, background=background)


# --------------------------------------------------------------------------- writing frames

class _Interrupt(Exception):
    pass


def _turntable_scene():
    mesh = sphere_mesh(1)
    return mesh, unshadowed_closed_form(mesh.normals, 3), random_light(3, seed=1), \
        R.look_at((0, 0.5, 3), (0, 0, 0))


def _old_outputs(folder):
    """A previous run's frames, GIF and sheet: names and bytes."""
    old = {}
    for name in ("f_0000.png", "f_0001.png", "f_0003.png", "f.gif", "f_sheet.png"):
        (folder / name).write_bytes(b"old " + name.encode())
        old[name] = (folder / name).read_bytes()
    return old


@pytest.mark.parametrize("exc", [KeyboardInterrupt, _Interrupt])
def test_failed_turntable_write_leaves_the_folder_as_it_was(tmp_path, monkeypatch, exc):
    from prt_cli import imageio

    old = _old_outputs(tmp_path)
    real = imageio.write_image
    written = []

    def write_then_fail(path, *a, **kw):
        if len(written) == 2:                       # frames 0 and 1 written, then Ctrl-C
            raise exc()
        real(path, *a, **kw)
        written.append((path, os.path.getsize(path)))

    monkeypatch.setattr(imageio, "write_image", write_then_fail)
    mesh, T, L, cam = _turntable_scene()
    out = tmp_path / "f.png"
    with R.Renderer(mesh, T) as r:
        frames = r.turntable(L, cam, 16, 12, 4, background="sh")
        with pytest.raises(exc):
            R.write_frames(frames, R.frame_paths(out, 4), gif_path=tmp_path / "f.gif",
                           sheet_path=tmp_path / "f_sheet.png")
    # Two frames were complete on disk (as temporaries) before the failure; now gone.
    assert len(written) == 2 and all(size > 0 for _, size in written)
    assert not any(os.path.exists(p) for p, _ in written)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)
    assert {n: (tmp_path / n).read_bytes() for n in old} == old


def test_interrupt_while_tracing_a_turntable_frame_leaves_the_folder_as_it_was(tmp_path,
                                                                             monkeypatch):
    old = _old_outputs(tmp_path)
    monkeypatch.setattr(R.renderer, "CACHE_SAMPLES", 0)        # every frame traces: progress per frame

    class Bar:
        done = 0

        def update(self, n):
            self.done += n
            if self.done > 2.5 * 16 * 12:              # in the middle of frame 2
                raise KeyboardInterrupt

    mesh, T, L, cam = _turntable_scene()
    monkeypatch.setattr(R.pixels, "CHUNK_SAMPLES", 16 * 4)    # several chunks per frame
    with R.Renderer(mesh, T) as r:
        frames = r.turntable(L, cam, 16, 12, 4, background="sh", progress=Bar())
        with pytest.raises(KeyboardInterrupt):
            R.write_frames(frames, R.frame_paths(tmp_path / "f.png", 4),
                           gif_path=tmp_path / "f.gif")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)
    assert {n: (tmp_path / n).read_bytes() for n in old} == old


def test_completed_turntable_replaces_all_outputs_and_leaves_no_temporaries(tmp_path):
    from PIL import Image

    old = _old_outputs(tmp_path)
    mesh, T, L, cam = _turntable_scene()
    seen = []
    with R.Renderer(mesh, T) as r:
        frames = r.turntable(L, cam, 16, 12, 4, background="sh")
        R.write_frames(frames, R.frame_paths(tmp_path / "f.png", 4),
                       gif_path=tmp_path / "f.gif", sheet_path=tmp_path / "f_sheet.png",
                       on_result=lambda k, res: seen.append(k))
    assert seen == [0, 1, 2, 3]
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["f.gif", "f_0000.png", "f_0001.png", "f_0002.png", "f_0003.png",
                     "f_sheet.png"]
    for n in names:
        assert (tmp_path / n).read_bytes() != old.get(n)
    assert Image.open(tmp_path / "f.gif").n_frames == 4
    assert Image.open(tmp_path / "f_sheet.png").size == (32, 24)


def test_write_frames_refuses_a_frame_count_that_does_not_match_the_paths(tmp_path):
    mesh, T, L, cam = _turntable_scene()
    with R.Renderer(mesh, T) as r:
        with pytest.raises(ValueError):
            R.write_frames(r.turntable(L, cam, 8, 8, 2), R.frame_paths(tmp_path / "f.png", 3))
    assert not list(tmp_path.iterdir())
