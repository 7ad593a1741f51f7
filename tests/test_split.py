"""prt_cli.envmap.split: bright compact sources taken out of a map as lights (conventions §7).

Synthetic maps of known content (a band-limited sky plus uniform caps painted in by their exact
pixel coverage, in lat-long and in cube faces) must give the caps back; real maps must conserve
energy to rounding, keep no hole and no negative pixel, and find no light where there is none.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import asset, modules_imported_by
from prt_cli import sh
from prt_cli.envmap import EnvMap, latlong_dir, load_envmap, project_envmap
from prt_cli.envmap.cube import FACE_NAMES, FACE_TABLE, Face
from prt_cli.envmap.split import (AUTO_MAX_LIGHTS, MAX_LIGHTS, parse_light_count,
                                  split_lights)
from prt_cli.errors import ParameterError
from prt_cli.lights import direction_from_azimuth_elevation, solid_angle

#: What the split must give back on the painted maps, as a user sees it (docs/accuracy.md,
#: "Lights split off the map"): each light's direction within 0.5° (a shadow's edge moves by
#: 9 mm per metre between occluder and ground), its energy within 1 % (the lit side's
#: brightness), and the residual's SH equal to the sky's within 1 % (the SH part of the
#: image). The two-cap map measures far inside (0.02°, 0.2 %, 5e-6); the same bounds hold
#: for the sub-pixel, seam, pole, clipped and cube-edge suns below.
DIRECTION_TOL_DEG = 0.5
ENERGY_TOL = 0.01
RESIDUAL_SH_TOL = 0.01
#: What leaves the map is what the lights carry: both are float64 sums of the same float32
#: differences, so they agree to summation rounding (measured ≤ 3e-13); 1e-9 leaves room.
PIXEL_ENERGY_TOL = 1e-9
#: The same identity seen through the projection (band 0): the projection turns pixel-centre
#: samples into pixel averages with the stencil L − ΔL/24, which moves ~h²/24 of a light's
#: energy between its pixels and their neighbours of other solid angles (measured 1.6e-6 on
#: the 1k lat-long maps, 1.2e-5 for campus_cross's 11° light across cube texels).
PROJECTED_ENERGY_TOL = 3e-5
#: Supersampling per pixel axis when painting a cap (coverage error ≲ 1e-3 of a cap's energy).
SUPERSAMPLE = 32

#: A positive band-limited sky (3 bands): brighter above, bluish, a little asymmetric.
SKY = np.zeros((9, 3))
SKY[0] = np.array([1.0, 0.9, 1.2]) * math.sqrt(4 * math.pi)
SKY[1] = [-0.8, -0.7, -0.9]
SKY[2] = [0.3, 0.2, 0.1]
SKY[6] = [0.2, 0.2, 0.3]
SKY[8] = [0.15, 0.1, 0.05]


# --------------------------------------------------------------------------- painting maps

def _latlong_subpixels(h, w, rows, cols, s):
    o = (np.arange(s) + 0.5) / s
    u = (cols[:, None, None] + o[None, :, None]) / w
    v = (rows[:, None, None] + o[None, None, :]) / h
    return latlong_dir(u, v).reshape(len(rows), s * s, 3)


def _face_subpixels(face, rows, cols, s):
    n = face.size
    o = (np.arange(s) + 0.5) / s
    a, b = np.broadcast_arrays(2 * (cols[:, None, None] + o[None, :, None]) / n - 1,
                               2 * (rows[:, None, None] + o[None, None, :]) / n - 1)
    d = face.C + a[..., None] * face.S + b[..., None] * face.T
    return (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(len(rows), s * s, 3)


def painted_map(layout: str, size: int, caps, sky=SKY, clip: float | None = None) -> EnvMap:
    """A map of ``sky`` (SH, sampled at the pixel centres) plus uniform caps, each added with
    its pixel coverage (``SUPERSAMPLE``² points per pixel). caps: (direction, half-angle rad,
    radiance (3,)). ``clip`` caps every pixel value, as a saturated camera would."""
    if layout == "latlong":
        env = EnvMap("latlong", "synthetic.hdr",
                     image=np.zeros((size // 2, size, 3), np.float32))
        subs = [lambda rr, cc, s: _latlong_subpixels(size // 2, size, rr, cc, s)]
    else:
        faces = [Face(n, np.zeros((size, size, 3), np.float32), *FACE_TABLE[n], f"{n}.hdr")
                 for n in FACE_NAMES]
        env = EnvMap("faces", "synthetic", faces=faces)
        subs = [(lambda f: lambda rr, cc, s: _face_subpixels(f, rr, cc, s))(f) for f in faces]
    for region, sub in zip(env.regions(), subs):
        d = region.directions()
        region.pixels[...] = np.maximum(sh.reconstruct(sky, d.reshape(-1, 3)), 0).reshape(
            region.pixels.shape)
        for direction, alpha, radiance in caps:
            rr, cc = np.nonzero(d @ direction >= math.cos(alpha + math.radians(1.5)))
            if rr.size:
                cover = (sub(rr, cc, SUPERSAMPLE) @ direction >= math.cos(alpha)).mean(axis=1)
                region.pixels[rr, cc] += (cover[:, None] * radiance).astype(np.float32)
        if clip is not None:
            np.minimum(region.pixels, np.float32(clip), out=region.pixels)
    return env


def map_energy(env: EnvMap) -> np.ndarray:
    return sum(np.einsum("hw,hwc->c", r.solid_angles(), r.pixels.astype(np.float64))
               for r in env.regions())


def angle_deg(a, b) -> float:
    return math.degrees(math.acos(min(1.0, float(np.dot(a, b)))))


#: The painted map: a sun of the real sun's size (0.27° radius, ~36 % of the energy) and a
#: 3° cap (a softbox's size).
SUN_DIR = direction_from_azimuth_elevation(40.0, 35.0)[0]
SUN_ALPHA = math.radians(0.27)
SUN_RADIANCE = np.array([1.0, 0.95, 0.85]) * 8.0 / solid_angle(SUN_ALPHA)
CAP_DIR = direction_from_azimuth_elevation(-120.0, 10.0)[0]
CAP_ALPHA = math.radians(3.0)
CAP_RADIANCE = np.array([0.8, 0.9, 1.0]) * 2.0 / solid_angle(CAP_ALPHA)
CAPS = [(SUN_DIR, SUN_ALPHA, SUN_RADIANCE), (CAP_DIR, CAP_ALPHA, CAP_RADIANCE)]


@pytest.mark.parametrize("layout, size", [("latlong", 1024), ("faces", 256)])
def test_a_sun_and_a_cap_come_back_and_the_residual_is_the_sky(layout, size):
    env = painted_map(layout, size, CAPS)
    split = split_lights(env)
    assert split.found == 2 and len(split.lights) == 2
    for k, (direction, alpha, radiance) in enumerate(CAPS):   # the sun carries more energy
        light = split.lights
        assert angle_deg(light.direction[k], direction) <= DIRECTION_TOL_DEG
        exact = radiance * solid_angle(alpha)
        np.testing.assert_allclose(light.energy[k], exact, rtol=ENERGY_TOL)
        # the size comes from the energy's spread, the pixel footprint taken out (measured:
        # 0.269° and 3.00° in lat-long, 0.274° and 3.00° in cube faces)
        assert light.half_angle[k] == pytest.approx(alpha, rel=0.1)
    residual = project_envmap(split.env, 6)
    expected = np.zeros_like(residual)
    expected[:9] = SKY
    assert np.linalg.norm(residual - expected) <= RESIDUAL_SH_TOL * np.linalg.norm(expected)
    # the input map is untouched
    np.testing.assert_allclose(map_energy(env), map_energy(split.env) + split.lights.energy.sum(0),
                               rtol=PIXEL_ENERGY_TOL)


@pytest.mark.parametrize("radius_deg, azimuth, elevation, clip", [
    (0.1, 40.0, 35.0, None),        # sub-pixel: one or two pixels of a 1k map
    (0.27, 180.0, 20.0, None),      # on the lat-long's seam (u = 0 = 1)
    (0.27, 17.0, 86.0, None),       # near the pole, where the pixels are slivers
    (0.27, 40.0, 35.0, 3e4),        # clipped at 3e4, as a camera saturates
    (0.5, -75.0, 2.0, 1e5),         # clipped, just above the horizon
])
def test_small_suns_anywhere_clipped_or_not(radius_deg, azimuth, elevation, clip):
    d = direction_from_azimuth_elevation(azimuth, elevation)[0]
    alpha = math.radians(radius_deg)
    radiance = np.array([1.0, 0.9, 0.8]) * 10.0 / solid_angle(alpha)
    env = painted_map("latlong", 1024, [(d, alpha, radiance)], clip=clip)
    split = split_lights(env)
    assert len(split.lights) == 1
    assert angle_deg(split.lights.direction[0], d) <= DIRECTION_TOL_DEG
    taken = split.lights.energy[0]
    if clip is None:
        np.testing.assert_allclose(taken, radiance * solid_angle(alpha), rtol=ENERGY_TOL)
    else:
        # a clipped sun carries what is left of it: the map's energy above the sky
        sky_only = painted_map("latlong", 1024, [])
        np.testing.assert_allclose(taken, map_energy(env) - map_energy(sky_only),
                                   rtol=ENERGY_TOL)
        assert np.all(taken < radiance * solid_angle(alpha))
    assert np.all(split.removed == pytest.approx(split.lights.energy.sum(0),
                                                 rel=PIXEL_ENERGY_TOL))


def test_a_sun_across_cube_face_edges_is_one_light():
    # the corner shared by +x, +y and +z faces, and an edge
    for d in (np.array([1.0, 1.0, 1.0]) / math.sqrt(3), np.array([0.0, 1.0, 1.0]) / math.sqrt(2)):
        alpha = math.radians(1.0)
        radiance = np.full(3, 5.0 / solid_angle(alpha))
        split = split_lights(painted_map("faces", 128, [(d, alpha, radiance)]))
        assert len(split.lights) == 1
        assert angle_deg(split.lights.direction[0], d) <= DIRECTION_TOL_DEG
        np.testing.assert_allclose(split.lights.energy[0], radiance * solid_angle(alpha),
                                   rtol=ENERGY_TOL)


def test_the_same_sun_in_every_layout_gives_the_same_light(tmp_path):
    from prt_cli.imageio import write_image

    env = painted_map("latlong", 512, [(SUN_DIR, math.radians(1.0), np.full(3, 2e3))])
    lat = split_lights(env).lights
    # resample it into an angular map and a cross (bilinear lookup, as prt reads any layout)
    from prt_cli.envmap import angular_directions
    from prt_cli.envmap.cube import VCROSS_SLOTS

    n = 512
    ang = env.lookup(angular_directions(n).reshape(-1, 3)).reshape(n, n, 3)
    write_image(tmp_path / "probe.exr", ang)
    f = 128
    cross = np.zeros((4 * f, 3 * f, 3), np.float32)
    for name, (row, col, c, r, dd) in VCROSS_SLOTS.items():
        face = Face(name, np.zeros((f, f, 3), np.float32), c, r, dd)
        from prt_cli.envmap import face_directions

        cross[row * f:(row + 1) * f, col * f:(col + 1) * f] = env.lookup(
            face_directions(face).reshape(-1, 3)).reshape(f, f, 3)
    write_image(tmp_path / "cross.exr", cross)
    for path in ("probe.exr", "cross.exr"):
        other = split_lights(load_envmap(tmp_path / path)).lights
        assert len(other) == 1
        assert angle_deg(other.direction[0], lat.direction[0]) <= DIRECTION_TOL_DEG
        # resampling blurs and moves a little energy; the lights still agree to a few percent
        np.testing.assert_allclose(other.energy[0], lat.energy[0], rtol=0.05)


# --------------------------------------------------------------------------- real maps

REAL_MAPS = [("envmaps/sky.hdr", None, 1), ("envmaps/winter_sky_1k.hdr", None, 1),
             ("envmaps/studio.hdr", None, 2), ("envmaps/apartment.hdr", None, 0),
             ("envmaps/debevec/campus_probe.hdr", None, 1),
             ("envmaps/debevec/campus_cross.hdr", None, 1),
             ("envmaps/games202_cubemaps/GraceCathedral", 2.2, 0)]


@pytest.mark.parametrize("path, gamma, count", REAL_MAPS, ids=[p[0].split("/")[-1] for p in REAL_MAPS])
def test_real_maps_conserve_energy_and_keep_no_hole(path, gamma, count):
    env = load_envmap(asset(path), gamma=gamma)
    before = [r.pixels.copy() for r in env.regions()]
    split = split_lights(env)
    assert len(split.lights) == count == split.found
    for r, b in zip(env.regions(), before):          # the input map is left as it was
        np.testing.assert_array_equal(r.pixels, b)
    if not count:
        assert split.env is env
        return
    carried = split.lights.energy.sum(axis=0)
    np.testing.assert_allclose(split.removed, carried, rtol=PIXEL_ENERGY_TOL)
    np.testing.assert_allclose(map_energy(env) - map_energy(split.env), carried,
                               rtol=PIXEL_ENERGY_TOL)
    c_map, c_res = project_envmap(env, 1)[0], project_envmap(split.env, 1)[0]
    np.testing.assert_allclose(c_map - c_res, split.lights.sh(1)[0], rtol=PROJECTED_ENERGY_TOL)
    # No negative pixel and no hole: every pixel that changed is now its light's background,
    # never below it (per channel: min(L, background)).
    backgrounds = np.array([s.background for s in split.sources])
    for r, b in zip(split.env.regions(), before):
        assert np.all(r.pixels >= 0) and np.all(np.isfinite(r.pixels))
        changed = np.any(r.pixels != b, axis=-1)
        if changed.any():
            new = r.pixels[changed]
            at_a_background = np.any(np.all(np.isclose(new[:, None, :], backgrounds[None], rtol=0)
                                            | (new[:, None, :] == b[changed][:, None, :]),
                                            axis=-1), axis=1)
            assert np.all(at_a_background)
    assert sum(s.share for s in split.sources) < 1


def test_real_suns_where_they_are():
    sky = split_lights(load_envmap(asset("envmaps/sky.hdr")))
    winter = split_lights(load_envmap(asset("envmaps/winter_sky_1k.hdr")))
    # the brightest pixel of each map, found by hand (row 119, column 609 of sky.hdr; row 203,
    # column 826 of winter_sky_1k.hdr), gives the sun's direction to within a pixel or two
    for split, (row, col) in ((sky, (119.5, 609.5)), (winter, (203.5, 826.5))):
        d = latlong_dir(col / 1024, row / 512)
        assert angle_deg(split.lights.direction[0], d) <= 0.7
    # sky.hdr's sun carries ~52 % of the map's energy (SOURCES.md: 53 % in 0.1 % of the sphere),
    # winter_sky_1k.hdr's ~84 %
    assert sky.sources[0].share == pytest.approx(0.52, abs=0.02)
    assert winter.sources[0].share == pytest.approx(0.84, abs=0.02)
    # the winter sun is resolved at about the real sun's size (0.27° radius)
    assert math.degrees(winter.lights.half_angle[0]) == pytest.approx(0.27, abs=0.1)
    # what an SH-only target receives, the residual's SH + the caps' own, is the map's SH:
    # a sun is a cap to within its shape (measured 2.9e-4 and 5.7e-4 at 6 bands)
    for path, split in (("envmaps/sky.hdr", sky), ("envmaps/winter_sky_1k.hdr", winter)):
        whole = project_envmap(split.env, 6) + split.lights.sh(6)
        original = project_envmap(load_envmap(asset(path)), 6)
        assert np.linalg.norm(whole - original) <= 1e-3 * np.linalg.norm(original)


def test_a_constant_map_and_soft_light_have_no_lights():
    env = EnvMap("latlong", "white.hdr", image=np.full((64, 128, 3), 2.5, np.float32))
    split = split_lights(env)
    assert len(split.lights) == 0 and split.found == 0 and split.env is env
    # a soft band-limited sky neither
    assert len(split_lights(painted_map("latlong", 256, [])).lights) == 0
    # nor a black map
    black = EnvMap("latlong", "black.hdr", image=np.zeros((64, 128, 3), np.float32))
    assert len(split_lights(black).lights) == 0


def test_n_takes_the_most_energetic_and_says_how_many_there_are():
    env = painted_map("latlong", 512, CAPS)
    one = split_lights(env, 1)
    assert len(one.lights) == 1 and one.found == 2
    assert angle_deg(one.lights.direction[0], SUN_DIR) <= DIRECTION_TOL_DEG
    many = split_lights(env, 5)
    assert len(many.lights) == 2 and many.found == 2 and many.requested == 5
    none = split_lights(env, 0)
    assert len(none.lights) == 0 and none.env is env


def test_a_light_too_faint_or_too_large_stays_in_the_sh():
    # 0.5 % of the energy: below the 1 % share
    faint = np.full(3, 0.005 * 4 * math.pi / solid_angle(math.radians(0.5)) * 1.05)
    env = painted_map("latlong", 512, [(SUN_DIR, math.radians(0.5), faint)])
    assert len(split_lights(env).lights) == 0
    # a bright disc 25° across: not compact (0.6 sr > 0.2 sr)
    big = np.full(3, 60.0)
    env = painted_map("latlong", 256, [(SUN_DIR, math.radians(25.0), big)])
    assert len(split_lights(env).lights) == 0


@pytest.mark.parametrize("value, expected", [("auto", "auto"), ("AUTO", "auto"), ("0", 0),
                                             ("3", 3), (2, 2), (MAX_LIGHTS, MAX_LIGHTS)])
def test_light_counts(value, expected):
    assert parse_light_count(value) == expected
    assert AUTO_MAX_LIGHTS <= MAX_LIGHTS


@pytest.mark.parametrize("value", ["-1", "two", "1.5", "", str(MAX_LIGHTS + 1), -1, 1.5, True,
                                   None])
def test_bad_light_counts_name_the_parameter(value):
    with pytest.raises(ParameterError) as info:
        parse_light_count(value)
    assert info.value.params == ["lights"]
    assert "must be auto or a whole number from 0 to 64" in str(info.value)


# --------------------------------------------------------------------------- the fast path

def _kd_link_pairs(dirs, reach):
    """The reference of split._link_pairs: scipy's k-d tree, as prt split maps before the
    grid of cells replaced it (pairs within the largest reach, then each pair's own)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(dirs).query_pairs(float(reach.max()), output_type="ndarray")
    if not pairs.size:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    dist = np.linalg.norm(dirs[pairs[:, 0]] - dirs[pairs[:, 1]], axis=1)
    keep = dist <= np.maximum(reach[pairs[:, 0]], reach[pairs[:, 1]])
    return pairs[keep, 0], pairs[keep, 1]


def _kd_components(n, first, second):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(first)), (first, second)), shape=(n, n))
    count, label = connected_components(graph, directed=False)
    return count, label


def _kd_nearest(points, queries, radius):
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(points).query(queries)
    return dist


def _split_both_ways(env, lights, monkeypatch):
    from prt_cli.envmap import split as S

    fast = split_lights(env, lights)
    with monkeypatch.context() as m:
        m.setattr(S, "_link_pairs", _kd_link_pairs)
        m.setattr(S, "_components", _kd_components)
        m.setattr(S, "_nearest_distance", _kd_nearest)
        slow = split_lights(env, lights)
    return fast, slow


def _assert_same_split(fast, slow):
    assert (fast.found, len(fast.lights)) == (slow.found, len(slow.lights))
    for name in ("direction", "radiance", "solid_angle"):
        np.testing.assert_array_equal(getattr(fast.lights, name), getattr(slow.lights, name))
    for a, b in zip(fast.env.regions(), slow.env.regions()):
        np.testing.assert_array_equal(a.pixels, b.pixels)
    assert [(s.pixels, s.bright_pixels, s.resolved) for s in fast.sources] == \
        [(s.pixels, s.bright_pixels, s.resolved) for s in slow.sources]


PAINTED = [("latlong", 512, CAPS, None), ("faces", 64, CAPS, None),
           ("latlong", 512, [(direction_from_azimuth_elevation(17.0, 86.0)[0],
                              math.radians(0.27), np.full(3, 3e5))], None),      # near the pole
           ("latlong", 512, [(direction_from_azimuth_elevation(180.0, 20.0)[0],
                              math.radians(0.5), np.full(3, 3e5))], 3e4),        # seam, clipped
           ("faces", 64, [(np.array([1.0, 1.0, 1.0]) / math.sqrt(3), math.radians(2.0),
                           np.full(3, 2e3))], None)]                             # a cube corner


@pytest.mark.parametrize("layout, size, caps, clip", PAINTED)
def test_the_grid_splits_painted_maps_as_a_kd_tree_does(layout, size, caps, clip, monkeypatch):
    # The same lights to the byte and the same residual: every pixel falls on the same side
    # of every distance bound.
    env = painted_map(layout, size, caps, clip=clip)
    for lights in ("auto", 1):
        _assert_same_split(*_split_both_ways(env, lights, monkeypatch))


@pytest.mark.parametrize("path, gamma, count", REAL_MAPS, ids=[p[0].split("/")[-1] for p in REAL_MAPS])
def test_the_grid_splits_real_maps_as_a_kd_tree_does(path, gamma, count, monkeypatch):
    fast, slow = _split_both_ways(load_envmap(asset(path), gamma=gamma), "auto", monkeypatch)
    assert len(fast.lights) == count
    _assert_same_split(fast, slow)


def test_near_pairs_and_components_match_brute_force():
    from prt_cli.envmap import split as S

    rng = np.random.default_rng(3)
    # clusters of points on the sphere, some across the ±x, ±y, ±z cell planes
    centres = rng.normal(size=(12, 3))
    pts = np.concatenate([c + 0.01 * rng.normal(size=(40, 3)) for c in centres])
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    reach = rng.uniform(0.002, 0.008, size=pts.shape[0])
    i, j = S._link_pairs(pts, reach)
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    want = np.argwhere(np.triu(dist <= np.maximum(reach[:, None], reach[None]), 1))
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(map(tuple, want.tolist()))
    count, label = S._components(pts.shape[0], i, j)
    ref_count, ref_label = _kd_components(pts.shape[0], i, j)
    assert count == ref_count
    np.testing.assert_array_equal(label, ref_label)
    queries = pts[::7] + 0.003 * rng.normal(size=pts[::7].shape)
    queries /= np.linalg.norm(queries, axis=1, keepdims=True)
    near = S._nearest_distance(pts, queries, 0.01)
    exact = np.linalg.norm(queries[:, None] - pts[None], axis=-1).min(axis=1)
    np.testing.assert_allclose(near, np.where(exact <= 0.01, exact, np.inf), rtol=1e-12)


def test_prt_project_imports_no_scipy_nor_numpys_extras(tmp_path):
    # scipy's spatial and sparse packages took ~0.2 s to import, numpy.ma (through numpy's
    # unique, isin, median) and numpy.polynomial (leggauss) ~25 ms: a third of the work
    # prt project adds to reading a 2048×1024 map. The whole command, lights split, needs
    # none of them.
    from prt_cli.imageio import write_image

    img = np.full((64, 128, 3), 0.5, np.float32)
    img[10:12, 40:42] = 1e5
    write_image(tmp_path / "m.exr", img)
    args = ["project", tmp_path / "m.exr", "-o", tmp_path / "l.npz", "--bands", 26, "-q"]
    assert modules_imported_by(args, "scipy", "numpy.ma", "numpy.polynomial") == []
    from prt_cli.formats import load_lighting

    assert len(load_lighting(tmp_path / "l.npz").lights) == 1


def test_the_residual_projected_in_place_is_the_residual_and_the_map_comes_back():
    env = painted_map("latlong", 256, CAPS)
    before = env.image.copy()
    split = split_lights(env)
    np.testing.assert_array_equal(env.image, before)          # the split left it as it was
    with split.applied() as residual:
        assert residual is env
        in_place = project_envmap(residual, 6)
    np.testing.assert_array_equal(env.image, before)
    np.testing.assert_array_equal(in_place, project_envmap(split.env, 6))
    assert split.env is not env and split.env is split.env     # one copy, made when asked
    with pytest.raises(RuntimeError):
        with split.applied():
            raise RuntimeError("interrupted")
    np.testing.assert_array_equal(env.image, before)
