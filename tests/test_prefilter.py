"""prt prefilter: GGX prefiltered levels against brute-force convolution, the white furnace,
round trips through prt's own readers, the split-sum BRDF table against plain quadrature, and
the command's refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import asset
from prt_cli import prefilter as P
from prt_cli.envmap import EnvMap, latlong_directions, load_envmap

#: A user-visible target: every prefiltered level within 1 % relative RMSE of brute-force GGX
#: convolution, less than a reflection's brightness can show. Measured ≤ 0.06 % on the real
#: 1k maps (docs/accuracy.md, `bench/bench_prefilter.py`); the tests' small maps, whose sun
#: spans a few texels, come closer to the bound.
PREFILTER_REL_RMSE = 0.01
#: The BRDF table takes 4096 lattice samples per entry; plain 800×800 quadrature over the
#: hemisphere is the reference. Measured ≤ 6.5e-4 at the points below, but grazing entries
#: (n·v ≈ 0.05) vary with the sample count up to 2.7e-3 (8192 samples); below roughness ~0.3
#: the plain quadrature cannot resolve the lobe, so no point is there.
LUT_TOL = 3e-3


def sunny_map(h: int = 128) -> EnvMap:
    """A lat-long sky gradient with a small, very bright sun (most of the energy in ~0.2 % of
    the sphere, like the shared sky.hdr) and a coloured ground."""
    d = latlong_directions(2 * h, h)
    sky = 0.3 + 0.7 * np.clip(d[..., 1], 0, 1)
    img = np.stack([0.6 * sky, 0.8 * sky, sky], axis=-1)
    img[d[..., 1] < 0] = [0.25, 0.2, 0.15]
    sun = np.array([0.5, 0.6, -0.62])
    sun /= np.linalg.norm(sun)
    img[(d @ sun) > math.cos(math.radians(2.5))] = [3000.0, 2800.0, 2500.0]
    return EnvMap("latlong", "sunny", image=img.astype(np.float32))


def rel_rmse(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_ggx_is_normalised_and_the_lobe_is_its_definition():
    for alpha in (0.05, 0.3, 1.0):
        th = (np.arange(20000) + 0.5) * (math.pi / 2) / 20000
        integral = np.sum(P.ggx_ndf(np.cos(th), alpha) * np.cos(th) * np.sin(th)) * 2 * math.pi \
            * (math.pi / 2) / 20000
        assert integral == pytest.approx(1.0, abs=1e-4)
    t = np.linspace(-1, 1, 11)
    np.testing.assert_allclose(P.lobe_weight(t, 0.2),
                               np.maximum(t, 0) * P.ggx_ndf(np.sqrt((1 + t) / 2), 0.2))


def test_constant_map_stays_constant_at_every_level():
    env = EnvMap("latlong", "c", image=np.full((64, 128, 3), 2.5, np.float32))
    for lvl in P.prefilter_cube(env, size=16).levels:
        np.testing.assert_allclose(lvl.image, 2.5, rtol=1e-5)
    for lvl in P.prefilter_latlong(env, size=16, levels=4).levels:
        np.testing.assert_allclose(lvl.image, 2.5, rtol=1e-5)


@pytest.mark.parametrize("layout", ["faces", "latlong"])
def test_levels_match_brute_force_convolution_on_a_sunny_map(layout):
    env = sunny_map(128)
    fn = P.prefilter_cube if layout == "faces" else P.prefilter_latlong
    result = fn(env, size=32)
    rng = np.random.default_rng(0)
    assert [lv.roughness for lv in result.levels] == pytest.approx(np.linspace(0, 1, 6))
    for lvl in result.levels[1:]:
        dirs = (P.cube_directions(lvl.size) if layout == "faces"
                else latlong_directions(2 * lvl.size, lvl.size)).reshape(-1, 3)
        pick = rng.choice(len(dirs), size=min(len(dirs), 300), replace=False)
        ref = P.prefilter_reference(env, dirs[pick], lvl.alpha)
        err = rel_rmse(lvl.image.reshape(-1, 3)[pick], ref)
        assert err <= PREFILTER_REL_RMSE, (lvl.roughness, err)


def sunny_sky(d: np.ndarray) -> np.ndarray:
    """The sky of :func:`sunny_map` along directions ``d`` (..., 3), with a sun of 12° that
    maps of a few thousand pixels resolve, (..., 3) float32."""
    sky = 0.3 + 0.7 * np.clip(d[..., 1], 0, 1)
    img = np.stack([0.6 * sky, 0.8 * sky, sky], axis=-1)
    img[d[..., 1] < 0] = [0.25, 0.2, 0.15]
    sun = np.array([0.5, 0.6, -0.62]) / np.linalg.norm([0.5, 0.6, -0.62])
    img[(d @ sun) > math.cos(math.radians(12))] = [30.0, 28.0, 25.0]
    return img.astype(np.float32)


def map_in_layout(layout: str, width: int, height: int, radiance=sunny_sky) -> EnvMap:
    """A map in any layout prt reads, each pixel ``radiance`` of its own centre's direction."""
    from prt_cli.envmap import FACE_NAMES, FACE_TABLE, Face

    if layout == "faces":
        faces = [Face(n, np.zeros((width, width, 3), np.float32), *FACE_TABLE[n], source=n)
                 for n in FACE_NAMES]
        env = EnvMap("faces", "faces", faces=faces)
    else:
        env = EnvMap(layout, layout, image=np.zeros((height, width, 3), np.float32))
    for region in env.regions():
        region.pixels[...] = radiance(region.directions())
    return env


#: Maps of a few thousand pixels in each layout that is resampled to a lat-long first.
OTHER_LAYOUTS = {"angular": (160, 160), "vcross": (96, 128), "hcross": (128, 96),
                 "faces": (32, 32)}


@pytest.mark.parametrize("layout", sorted(OTHER_LAYOUTS))
def test_every_layout_prefilters_within_the_bound_of_brute_force(layout):
    """Cube faces, crosses and angular maps are resampled to a lat-long before the fast sums;
    every level stays within the bound of brute force over the map's own pixels."""
    env = map_in_layout(layout, *OTHER_LAYOUTS[layout])
    rng = np.random.default_rng(2)
    result = P.prefilter_cube(env, size=16)
    for lvl in result.levels[1:]:
        dirs = P.cube_directions(lvl.size).reshape(-1, 3)
        pick = rng.choice(len(dirs), size=min(len(dirs), 200), replace=False)
        ref = P.prefilter_reference(env, dirs[pick], lvl.alpha)
        err = rel_rmse(lvl.image.reshape(-1, 3)[pick], ref)
        assert err <= PREFILTER_REL_RMSE, (lvl.roughness, err)
    lat = P.prefilter_latlong(env, size=8, levels=2).levels[1]
    dirs = latlong_directions(2 * lat.size, lat.size).reshape(-1, 3)
    ref = P.prefilter_reference(env, dirs, lat.alpha)
    assert rel_rmse(lat.image.reshape(-1, 3), ref) <= PREFILTER_REL_RMSE


@pytest.mark.slow
def test_levels_match_brute_force_on_the_shared_sky():
    """The real 1k map (bench/bench_prefilter.py measures all four): slow, the synthetic
    sunny map above covers the same behaviour."""
    env = load_envmap(asset("envmaps/sky.hdr"))
    result = P.prefilter_cube(env, size=64)
    rng = np.random.default_rng(1)
    for lvl in result.levels[1:]:
        dirs = P.cube_directions(lvl.size).reshape(-1, 3)
        pick = rng.choice(len(dirs), size=min(len(dirs), 200), replace=False)
        ref = P.prefilter_reference(env, dirs[pick], lvl.alpha)
        assert rel_rmse(lvl.image.reshape(-1, 3)[pick], ref) <= PREFILTER_REL_RMSE


def test_roughness_zero_is_the_map_and_levels_blur_monotonically():
    env = sunny_map(64)
    result = P.prefilter_cube(env, size=16, roughness=[0.0, 0.5, 1.0])
    peaks = [float(lv.image.max()) for lv in result.levels]
    assert peaks[0] > peaks[1] > peaks[2]
    # level 0: the sun's texel sees it, in the sun's direction
    lvl = result.levels[0]
    dirs = P.cube_directions(16).reshape(-1, 3)
    brightest = dirs[np.argmax(lvl.image.reshape(-1, 3)[:, 0])]
    sun = np.array([0.5, 0.6, -0.62]) / np.linalg.norm([0.5, 0.6, -0.62])
    assert brightest @ sun > math.cos(math.radians(8))


def test_written_levels_round_trip_through_prts_readers(tmp_path, prt):
    env = sunny_map(64)
    r = prt("prefilter", "--size", 16, "--levels", 3, "--lut-size", 8, "-o", tmp_path / "ibl",
            *_map(tmp_path, env))
    assert r.exit_code == 0, r.output
    manifest = json.loads((tmp_path / "ibl" / "prefilter.json").read_text())
    assert [lv["size"] for lv in manifest["levels"]] == [16, 8, 4]
    assert manifest["levels"][2]["roughness"] == 1.0 and (tmp_path / "ibl" / "brdf_lut.exr").exists()
    result = P.prefilter_cube(env, size=16, levels=3)
    sun = np.array([0.5, 0.6, -0.62]) / np.linalg.norm([0.5, 0.6, -0.62])
    for lvl, entry in zip(result.levels, manifest["levels"]):
        back = load_envmap(tmp_path / "ibl" / entry["path"])         # a face folder
        assert back.layout == "faces"
        got = back.lookup(P.cube_directions(lvl.size).reshape(-1, 3), filter="nearest")
        np.testing.assert_allclose(got, lvl.image.reshape(-1, 3), rtol=1e-6)
        # the orientation survives: the brightest direction is still the sun's
        d = P.cube_directions(lvl.size).reshape(-1, 3)[np.argmax(got[:, 0])]
        assert d @ sun > 0.9
    r = prt("-q", "project", tmp_path / "ibl" / "mip1", "-o", tmp_path / "l.npz")
    assert r.exit_code == 0, r.output


def test_latlong_layout_writes_images_prt_reads(tmp_path, prt):
    env = sunny_map(32)
    r = prt("-q", "prefilter", *_map(tmp_path, env), "-o", tmp_path / "ll", "--output-layout",
            "latlong", "--size", 16, "--levels", 2, "--format", "hdr", "--no-lut")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (tmp_path / "ll").iterdir()) == ["mip0.hdr", "mip1.hdr",
                                                                  "prefilter.json"]
    back = load_envmap(tmp_path / "ll" / "mip1.hdr")
    assert back.layout == "latlong" and back.image.shape == (8, 16, 3)


def _map(tmp_path, env):
    from prt_cli.imageio import write_image

    p = tmp_path / "map.exr"
    write_image(p, env.image)
    return [p]


def test_brdf_lut_matches_plain_quadrature():
    lut = P.brdf_lut(32)
    n = lut.shape[0]
    for i, j in [(4, 12), (16, 16), (28, 20), (8, 30), (30, 31), (1, 10), (2, 20)]:
        nv, r = (i + 0.5) / n, (j + 0.5) / n
        a_plus_b = P.brdf_reference(nv, r, 1.0, 800, 800)
        b = P.brdf_reference(nv, r, 0.0, 800, 800)
        assert lut[j, i, 0] == pytest.approx(a_plus_b - b, abs=LUT_TOL), (nv, r)
        assert lut[j, i, 1] == pytest.approx(b, abs=LUT_TOL), (nv, r)
    # a smooth mirror at normal incidence reflects everything when F0 = 1
    assert lut[0, -1].sum() == pytest.approx(1.0, abs=0.02)
    assert np.all(lut >= 0) and np.all(lut.sum(axis=-1) <= 1.0 + 1e-3)


@pytest.mark.parametrize("args, text", [
    (["--size", "24"], "--size must be a power of two from 1 to 2048, got 24"),
    (["--size", "16", "--levels", "9"], "--levels must be from 1 to 5 for size 16, got 9"),
    (["--roughness", "0,2"], "--roughness must be 1 to 9 values in [0, 1]"),
    (["--roughness", "0,0.5", "--levels", "3"], "--levels 3 disagrees with the 2 --roughness"),
    (["--output-layout", "cross"], "--output-layout must be one of faces, latlong"),
    (["--layout", "cross"], "--layout must be one of auto, latlong, angular"),
    (["--format", "png"], "--format must be exr or hdr"),
])
def test_prefilter_refuses_bad_options(tmp_path, prt, args, text):
    env = sunny_map(16)
    r = prt("prefilter", *_map(tmp_path, env), "-o", tmp_path / "out", *args)
    assert r.exit_code == 2 and text in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_prefilter_output_must_be_a_folder(tmp_path, prt):
    env = sunny_map(16)
    f = tmp_path / "file"
    f.write_text("x")
    r = prt("prefilter", *_map(tmp_path, env), "-o", f)
    assert r.exit_code == 2 and "is a file" in r.stderr and f.read_text() == "x"
    assert r.stderr.count("\n") == 1


def test_an_old_layout_flag_says_which_layout_it_now_names(tmp_path, prt):
    """--layout is ENV's layout in every subcommand; prefilter's levels are --output-layout.
    An old script's --layout latlong still runs, and one warning says what it now means."""
    env = sunny_map(16)
    r = prt("prefilter", *_map(tmp_path, env), "-o", tmp_path / "ibl", "--layout", "latlong",
            "--size", 4, "--levels", 1, "--no-lut")
    assert r.exit_code == 0, r.output
    assert r.stderr.strip() == ("prt: warning: --layout latlong is the layout of ENV (as in "
                                "every subcommand); the levels' layout is --output-layout "
                                "(faces)")
    assert (tmp_path / "ibl" / "mip0").is_dir()
