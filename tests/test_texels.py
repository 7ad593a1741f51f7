"""Per-texel transport against independent references, and the atlas it lives in.

The references are tests/mc_reference.py's (Embree and numpy only, none of prt's SH, transport
or shading): images of the same scene under a *band-limited* map — the SH of a smooth lobe,
so prt's SH holds it exactly and every difference is the transport's. Measured here (prt at
256 rays a row, 4×4-block relative RMSE):

- a bumpy blob over a ground of 2 triangles, 6 bands, 96×72: per texel (128²) 0.55 %
  shadowed and 0.67 % with one bounce — the reference's own noise, 0.49 % and 0.64 % (two
  seeds' difference over √2; the bake's is ~0.1 %) — against 18 % per vertex (the 4 ground
  vertices cannot hold the blob's shadow);
- an open box (floor and four walls, light through the opening), 4 bands, 64×48, against the
  stratified reference (its own noise 0.46 % between two seeds): per vertex (5 walls of 33²
  vertices) 0.53 % and per texel (its 10 triangles, 64²) 0.70 %; without the sample points
  moved off the planes of the walls that meet their edges, 20.7 % and 7.4 % (the leak lines).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mc_reference import blob_on_plane, block_relative_rmse, reference_image
from test_creases import BOX_TARGET, box_reference, lobe_light  # noqa: F401 (a fixture)
from prt_cli import atlas, scenes, sh
from prt_cli import render as R
from prt_cli import transport
from prt_cli.atlas.bake import bake_texels
from prt_cli.formats import Transport

#: Block RMSE a per-texel image may be off the reference: 1 %, shadowed or with a bounce.
#: Both measure the reference's own noise (0.55 % and 0.67 %, module docstring), so 1 % fails
#: a systematic error above ~0.8 % (in quadrature with that noise) — a shadow per texel is as
#: sharp as the reference's, where per vertex it is 18 % off.
SHADOWED_TARGET = 0.01
BOUNCE_TARGET = 0.01
#: Per vertex, the 2-triangle ground misses the shadow: measured 18 %.
PER_VERTEX_AT_LEAST = 0.08


def as_transport(res) -> Transport:
    return Transport(res.transport, {**res.meta, "kind": res.kind}, None, res.arrays)


def texel_bake(mesh, size, mode, bands, bounces=0, **kw):
    return as_transport(bake_texels(mesh, atlas.build_atlas(mesh, size), mode, bands, 256,
                                    bounces, seed=1, **kw))


# --------------------------------------------------------------------------- accuracy

@pytest.fixture(scope="module")
def ground():
    mesh, camera = blob_on_plane(3, 2)                       # the ground: 2 triangles
    assert mesh.n_faces == 1280 + 2
    coeffs, image = lobe_light((0.4, 1.0, 0.3), 6, 8.0, 0.05)
    return mesh, camera, coeffs, image


@pytest.mark.parametrize("bounces, target", [(0, SHADOWED_TARGET), (1, BOUNCE_TARGET)])
def test_a_two_triangle_ground_holds_the_shadow_per_texel_and_not_per_vertex(ground, bounces,
                                                                              target):
    mesh, camera, coeffs, image = ground
    w, h = 96, 72
    ref, cover = reference_image(mesh, image, camera, w, h, samples=256, seed=0,
                                 bounces=bounces, paths=64)
    mode = "interreflected" if bounces else "shadowed"
    per_texel = texel_bake(mesh, 128, mode, 6, bounces)
    got = R.render(mesh, per_texel, coeffs, camera, w, h).image[..., :3]
    assert block_relative_rmse(got, ref, cover) <= target
    per_vertex = transport.bake(mesh, mode, 6, 256, bounces, seed=1).transport
    vertex_img = R.render(mesh, per_vertex, coeffs, camera, w, h).image[..., :3]
    assert block_relative_rmse(vertex_img, ref, cover) >= PER_VERTEX_AT_LEAST


def test_the_open_box_corners_do_not_leak_per_texel(box_reference):
    camera, coeffs, _, ref, cover = box_reference
    low = scenes.to_mesh(*scenes.open_box(2), albedo=0.8)
    assert low.n_faces == 10
    got = R.render(low, texel_bake(low, 64, "shadowed", 4), coeffs, camera, 64, 48).image
    assert block_relative_rmse(got[..., :3], ref, cover) <= BOX_TARGET


# --------------------------------------------------------------------------- the atlas

def quad_with_uvs(uv):
    """Two triangles of a unit square in the xz plane with the given corner UVs (4, 2)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 0, -1], [0, 0, -1]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.asarray(uv, float)
    return scenes.to_mesh(v, f, np.tile([0, 1.0, 0], (4, 1)), uv=uv, corner_uv=uv[f])


def test_good_uvs_are_kept_and_overlapping_ones_replaced():
    good = quad_with_uvs([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]])
    a = atlas.build_atlas(good, 32)
    assert a.source == "mesh" and a.note is None
    assert np.array_equal(a.corner_uv, good.corner_uv.astype(np.float32))   # as stored
    # Both triangles on the same half of the texture: stacked charts.
    stacked = quad_with_uvs([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.9, 0.1]])
    problem = atlas.uv_problem(stacked, 32)
    assert problem and "overlap" in problem
    b = atlas.build_atlas(stacked, 32)
    assert b.source == "xatlas" and "overlap" in b.note
    assert atlas.uv_problem(type("M", (), {"vertices": stacked.vertices, "faces": stacked.faces,
                                            "corner_uv": b.corner_uv})(), 32) is None
    tiled = quad_with_uvs([[0, 0], [2, 0], [2, 2], [0, 2]])
    assert "outside [0, 1]" in atlas.uv_problem(tiled, 32)
    with pytest.raises(Exception, match="cannot be a lightmap atlas"):
        atlas.build_atlas(tiled, 32, "mesh")


def test_every_texel_a_triangle_touches_is_covered_and_gutters_fill_around():
    # One triangle at an angle, through texels in every kind of partial coverage.
    uv = np.array([[[0.13, 0.21], [0.81, 0.33], [0.37, 0.88]]])
    n = 32
    face, _, centre = atlas.raster.rasterise(uv, n)
    rows, coverage, texel_of_row = atlas.raster.row_map(face)
    # Brute force: a texel is touched when one of 64² points of its square is inside.
    k = 64
    s = (np.arange(k) + 0.5) / k
    jj, ii = np.mgrid[0:n, 0:n]
    px = ii[:, :, None, None] + s[None, None, None, :] + 0 * s[None, None, :, None]
    py = jj[:, :, None, None] + s[None, None, :, None] + 0 * s[None, None, None, :]
    p = np.stack([px.ravel(), py.ravel()], 1)
    tc = atlas.raster.texel_coords(uv[0], n)
    b = atlas.raster._barycentric(p, *[np.broadcast_to(t, p.shape) for t in tc])
    touched = np.all(b >= 0, axis=1).reshape(n, n, k * k).any(axis=2)
    assert np.all(coverage[touched]) and coverage.sum() - touched.sum() <= 2  # + slivers
    centres = np.stack([ii[coverage] + 0.5, jj[coverage] + 0.5], 1).astype(float)
    _, dist = atlas.raster.closest_point(centres, *[np.broadcast_to(t, centres.shape)
                                                    for t in tc])
    assert dist.max() <= math.sqrt(0.5) + 1e-12               # each one within its square
    assert centre.sum() < coverage.sum()                      # some texels only partly
    assert np.array_equal(rows.reshape(-1)[texel_of_row], np.arange(texel_of_row.size))
    from scipy import ndimage

    dist = ndimage.distance_transform_edt(~coverage)
    assert np.all((rows >= 0) == (dist <= atlas.GUTTER))
    # Anywhere on the triangle, a bilinear lookup reads four texels that have rows.
    rng = np.random.default_rng(0)
    r = rng.random((4000, 2))
    r = np.where(r.sum(1, keepdims=True) > 1, 1 - r, r)
    prim = np.zeros(4000, np.int32)
    taps, w = atlas.bilinear_taps(uv, rows, prim, r[:, 0].astype(np.float32),
                                  r[:, 1].astype(np.float32))
    x = atlas.raster.texel_coords(uv[0][0] * (1 - r.sum(1))[:, None] + uv[0][1] * r[:, :1]
                                  + uv[0][2] * r[:, 1:], n) - 0.5
    x0 = np.floor(x).astype(int)
    assert np.all(rows[np.clip(x0[:, 1], 0, n - 1), np.clip(x0[:, 0], 0, n - 1)] >= 0)
    assert np.allclose(w.sum(1), 1.0)
    assert np.all((w > 0) <= (taps >= 0))


def test_samples_stay_inside_their_triangle_and_off_its_edges():
    mesh = scenes.to_mesh(*scenes.open_box(2), albedo=0.8)
    a = atlas.build_atlas(mesh, 32)
    eps = 1e-3
    pts = atlas.texel_points(a, mesh, eps)
    assert len(pts) == a.n_texels and pts.what == "texels"
    tri = mesh.vertices[mesh.faces[a.face_of_row]]
    # every sample on its triangle's plane, at least min(ε, r/2) inside each edge
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.allclose(np.einsum("kc,kc->k", pts.positions - tri[:, 0], normal), 0, atol=1e-12)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e = tri[:, j] - tri[:, i]
        inward = np.cross(normal, e)
        inward /= np.linalg.norm(inward, axis=1, keepdims=True)
        d = np.einsum("kc,kc->k", pts.positions - tri[:, i], inward)
        assert d.min() >= eps * (1 - 1e-9)


def wall_on_floor():
    """A floor quad crossed by a wall standing on it (not at the floor's edge), with UVs: the
    floor's own, the wall's in a corner; and its 64² atlas."""
    floor = scenes.plane_part(2, 2.0, 0.0)
    wv, wf = scenes.grid(2, 1.0, 0.0)
    wall = (wv @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]).T + [0, 0.5, 0.01], wf,
            np.tile([0, 0, 1.0], (4, 1)))          # faces +z, stands at z = 0.01
    v, f, n = scenes.merge(floor, wall)
    uv = np.zeros((len(f), 3, 2))
    uv[:2] = (v[f[:2]][..., [0, 2]] / 2.0 + 0.5) * [1, -1] + [0, 1]
    uv[2:] = [[0.9, 0.9], [0.95, 0.9], [0.9, 0.95]]
    mesh = scenes.to_mesh(v, f, n, uv=None, corner_uv=uv)
    a = atlas.Atlas.from_uvs(uv, 64)
    return mesh, a


def test_a_sample_behind_a_wall_moves_in_front_of_it():
    # A floor quad crossed by a wall standing on it (the wall is not at the floor's edge): the
    # floor texels under the wall's foot and just behind it get their samples moved to the
    # wall's front, so none of them starts behind it.
    mesh, a = wall_on_floor()
    pts = atlas.texel_points(a, mesh, 1e-4)
    on_floor = a.face_of_row < 2
    start = atlas.texels.into_triangle(mesh.vertices[mesh.faces[a.face_of_row]],
                                       a.bary_of_row, 1e-4)
    behind = on_floor & (start[:, 2] < 0.01) & (start[:, 2] > 0.01 - 2 / 64) & \
        (np.abs(start[:, 0]) < 0.5)
    assert behind.sum() >= 30
    assert np.all(pts.positions[behind, 2] > 0.01)           # in front of the wall now
    far = on_floor & (start[:, 2] < 0.01 - 3 / 64)
    assert np.array_equal(pts.positions[far], start[far])    # nothing to move


def chart_of_faces(mesh, corner_uv):
    """(F,) the UV chart of each face: faces that share a mesh edge whose two corners have the
    same UVs on both sides are one chart (connected components)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(mesh.faces)
    uv = np.round(np.asarray(corner_uv, np.float64) * 2 ** 20).astype(np.int64)
    keys = {}
    pairs = []
    for face in range(len(f)):            # (a test's small mesh: a loop over its faces)
        for k in range(3):
            a, b = f[face, k], f[face, (k + 1) % 3]
            ua, ub = tuple(uv[face, k]), tuple(uv[face, (k + 1) % 3])
            key = (a, ua, b, ub) if a < b else (b, ub, a, ua)
            if key in keys:
                pairs.append((keys[key], face))
            keys[key] = face
    i, j = np.array(pairs).T if pairs else (np.zeros(0, int), np.zeros(0, int))
    graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(len(f), len(f)))
    return connected_components(graph, directed=False)[1]


def test_xatlas_charts_are_packed_once_and_stay_apart_in_the_texels():
    # The charts are packed once and the packed atlas scaled into N (atlas/unwrap.py): the
    # padding must survive the scaling, so that no bilinear lookup mixes two charts' texels.
    mesh = scenes.to_mesh(*scenes.torus_knot(n_along=96, n_around=8))
    n = 64
    a = atlas.build_atlas(mesh, n, "xatlas")
    chart = chart_of_faces(mesh, a.corner_uv)
    assert chart.max() + 1 == a.charts > 1
    owner = np.full(n * n, -1)
    owner[a.texel_of_row] = chart[a.face_of_row]
    owner = owner.reshape(n, n)
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):      # every neighbour, once
        here = owner[:n - dy, max(0, -dx):n - max(0, dx)]
        there = owner[dy:, max(0, dx):n - max(0, -dx) if dx < 0 else n]
        both = (here >= 0) & (there >= 0)
        assert np.all(here[both] == there[both])
    u, v = a.corner_uv[..., 0], a.corner_uv[..., 1]
    assert max(u.max(), v.max()) > 1 - 2 / n and min(u.min(), v.min()) >= 0  # fills N


def test_the_atlas_line_says_what_runs():
    import io

    from prt_cli.progress import Ticker

    out = io.StringIO()
    mesh = scenes.to_mesh(*scenes.open_box(2))
    with Ticker("atlas 16x16", enabled=True, stream=out) as ticker:
        atlas.build_atlas(mesh, 16, progress=ticker)
    text = out.getvalue()
    assert "atlas 16x16: xatlas on 10 triangles" in text and "rasterising" in text
    assert text.endswith("\n") and text.count("\n") == 1
    quiet = io.StringIO()
    with Ticker("atlas 16x16", enabled=False, stream=quiet) as ticker:
        atlas.build_atlas(mesh, 16, progress=ticker)
    assert quiet.getvalue() == ""


def test_the_sample_points_are_the_same_bytes_in_any_blocks_and_threads(monkeypatch):
    from prt_cli.atlas import texels

    mesh, a = wall_on_floor()
    whole = texels.texel_points(a, mesh, 1e-4, threads=1)
    start = texels.into_triangle(mesh.vertices[mesh.faces[a.face_of_row]], a.bary_of_row, 1e-4)
    assert np.sum(np.any(whole.positions != start, axis=1)) >= 30   # the tangent rays moved some
    monkeypatch.setattr(texels, "POINT_BLOCK_ROWS", 37)
    for threads in (1, 2):
        got = texels.texel_points(a, mesh, 1e-4, threads=threads)
        assert got.positions.tobytes() == whole.positions.tobytes()
        assert got.normals.tobytes() == whole.normals.tobytes()


# --------------------------------------------------------------------------- the bytes

def test_a_per_texel_bake_has_the_same_bytes_on_one_and_two_threads():
    mesh = scenes.to_mesh(*scenes.sphere_on_plane(1, 2), albedo=(0.9, 0.5, 0.2))
    a = atlas.build_atlas(mesh, 32)
    runs = [bake_texels(mesh, a, "interreflected", 3, 32, 2, seed=4, threads=t, chunk_rays=c)
            for t, c in ((1, None), (2, 64 * 32))]
    assert runs[0].kind == "diffuse-texel-rgb"
    assert runs[0].transport.shape == (a.n_texels, 9, 3)
    assert runs[0].transport.tobytes() == runs[1].transport.tobytes()
    assert runs[0].arrays["direct"].tobytes() == runs[1].arrays["direct"].tobytes()


def test_a_glossy_bake_per_texel_renders_as_the_dense_per_vertex_one(tmp_path):
    # Where the mesh is dense enough for both (a sphere on a 48² grid), the glossy transfer
    # read per texel renders as the per-vertex one. The two bakes trace different rays from
    # different points, so their difference is their sampling noise: at 256 rays a row
    # measured 0.22 % (0.24 % and 0.26 % with seeds 3 and 4), where two seeds of the
    # per-vertex bake differ by 0.28 % and of the per-texel one by 0.12 % (at 64 rays: 0.72 %,
    # 0.90 %, 0.39 %, which is why it bakes 256: about a second each). 0.5 % is twice that
    # noise: a systematic lookup error (wrong texels, frames or taps) above ~0.45 % — added
    # in quadrature to the 0.22 % of noise — fails, where 1 % let one of 0.97 % through.
    from prt_cli.formats import load_transport, save_transport

    mesh = scenes.to_mesh(*scenes.sphere_on_plane(3, 48), albedo=0.8)
    res = bake_texels(mesh, atlas.build_atlas(mesh, 192), "glossy", 3, 256, seed=2)
    assert res.kind == "glossy-texel" and res.arrays["visibility"].shape[1] == 25
    path = tmp_path / "g.npz"
    save_transport(path, res.transport, res.meta, kind=res.kind, arrays=res.arrays)
    per_texel = load_transport(path)
    assert per_texel.per_texel and per_texel.kind == "glossy-texel"
    per_vertex = transport.bake(mesh, "glossy", 3, 256, seed=2)
    vt = Transport(per_vertex.transport, {**per_vertex.meta, "kind": "glossy"}, None,
                   per_vertex.arrays)
    camera = R.look_at((0.0, 2.6, 5.0), (0.0, 0.8, 0.0), fov=45.0)
    coeffs, _ = lobe_light((0.4, 1.0, 0.3), 3, 4.0, 0.1)
    shading = {"specular": (0.3, 0.3, 0.3), "exponent": 3.0}
    imgs = [R.Renderer(mesh, t, shading=shading).render(coeffs, camera, 80, 60).image[..., :3]
            for t in (per_texel, vt)]
    assert np.abs(imgs[0] - imgs[1]).max() > 0                # two different lookups
    assert block_relative_rmse(imgs[0], imgs[1], np.ones((60, 80), bool)) <= 0.005


# --------------------------------------------------------------------------- failures

def test_an_xatlas_crash_is_one_line_naming_the_signal(monkeypatch, tmp_path):
    import types

    from prt_cli.atlas import unwrap
    from prt_cli.errors import InputError

    # A child that really dies of SIGSEGV, as xatlas does on some meshes, in place of the
    # Python that would run xatlas.
    crashing = tmp_path / "python"
    crashing.write_text("#!/bin/sh\nkill -SEGV $$\n")
    crashing.chmod(0o755)
    monkeypatch.setattr(unwrap, "sys", types.SimpleNamespace(executable=str(crashing)))
    mesh = scenes.to_mesh(*scenes.open_box(2))
    with pytest.raises(InputError) as err:
        atlas.build_atlas(mesh, 16, path="room.obj")
    text = str(err.value)
    assert text.startswith("room.obj: xatlas crashed (SIGSEGV)") and "\n" not in text
    assert "--uv mesh" in text


def test_a_texel_file_whose_atlas_does_not_hold_its_rows_is_refused(tmp_path):
    from prt_cli.errors import FormatError
    from prt_cli.formats import load_transport, save_transport

    mesh = scenes.to_mesh(*scenes.open_box(2))
    res = bake_texels(mesh, atlas.build_atlas(mesh, 16), "shadowed", 2, 4)
    good = tmp_path / "good.npz"
    save_transport(good, res.transport, res.meta, kind=res.kind, arrays=res.arrays)
    assert load_transport(good).per_texel
    import zipfile

    for name, change in (("texel_rows", lambda a: a * 0 + 7),
                         ("coverage", lambda a: np.roll(a, 1, axis=1)),
                         ("atlas_uv", lambda a: a + 2.0)):
        data = dict(np.load(good, allow_pickle=False))
        data[name] = change(data[name])
        bad = tmp_path / f"bad-{name}.npz"
        with zipfile.ZipFile(bad, "w") as z:
            for k, v in data.items():
                with z.open(f"{k}.npy", "w") as fh:
                    np.lib.format.write_array(fh, np.asarray(v), allow_pickle=False)
        with pytest.raises(FormatError) as err:
            load_transport(bad)
        assert "\n" not in str(err.value) and str(bad) in str(err.value)


def test_the_unwrap_does_not_depend_on_the_meshs_size_or_place():
    """xatlas's tolerances are absolute; prt unwraps every mesh at one size, so a millimetre
    scene and one far from the origin get the atlas of the same scene at unit size (a
    millimetre mesh came back as one chart of 4 texels before)."""
    v, f, n = scenes.sphere_on_plane(2, 2)
    ref = atlas.build_atlas(scenes.to_mesh(v, f, n), 64, "xatlas")
    for scale, shift in ((1e-3, 0.0), (1.0, 1e5)):
        got = atlas.build_atlas(scenes.to_mesh(v * scale + shift, f, n), 64, "xatlas")
        assert got.charts == ref.charts and got.n_texels == ref.n_texels
        np.testing.assert_allclose(got.corner_uv, ref.corner_uv, atol=1e-3)
