"""envmap: layouts, exact solid angles, projection identities, real probes, GAMES202 faces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import asset

from prt_cli import envmap as E
from prt_cli import formats, sh
from prt_cli.conventions import MAX_BANDS
from prt_cli.envmap import (FACE_NAMES, FACE_TABLE, HCROSS_SLOTS, VCROSS_SLOTS, EnvMap, Face,
                            load_envmap, project_envmap)
from prt_cli.envmap.cube import _cross_faces
from prt_cli.envmap.load import _validate
from prt_cli.errors import InputError
from prt_cli.imageio import read_image, write_image
from prt_cli.rotation import rotate_coeffs, rotation_from_axis_angle, rotation_from_euler

#: Solid angles are exact formulas (lat-long, cube) or a ≥1e-10 sub-quadrature (angular disc),
#: so they sum to 4π to rounding; 1e-6 is the white furnace's bound (below), which a larger
#: error in the weights would break on its own.
SOLID_ANGLE_TOL = 1e-6
#: A band-limited map written in any layout projects back within 1e-4 relative (L2 of the
#: error / L2 of the coefficients) at the smallest sizes docs/accuracy.md's projection table
#: lists: lat-long 256 rows, angular 256² (512² at 26 and 32 bands), faces and crosses 128²
#: per face. One bound for every band count up to 32: prt measures ~5e-8 / 5e-7 / 5e-6 at
#: 6 bands (pixel-average deconvolution, see envmap's docstring), but the deconvolution's
#: error grows as (l·h)⁴, to 7.9e-5 for cube faces at 32 bands (HIGH_BAND_SIZES).
ROUND_TRIP_TOL = 1e-4
#: White furnace: coeffs[0] = √(4π)·value, others ≤ 1e-6 of the value. The patches tile the
#: sphere, so cube and angular maps are exact to rounding; the lat-long's float32 matrix
#: product (kept for speed) leaves ≤ ~6e-7 per unit radiance (measured up to 2048 rows).
FURNACE_TOL = 1e-6
#: Rotation commutes with projection: ≤ 1e-5 relative for bands ≤ 8. The rotated map is
#: generated analytically (no resampling); both sides carry the projection error of a
#: 512×256 lat-long (~1e-7), far below the bound, which is also what `prt project --rotate`
#: promises against re-projecting a rotated map (docs/accuracy.md).
ROTATION_TOL = 1e-5
#: Campus probe, angular vs. vertical cross, 16 coefficients after a scale fit. The two
#: files are independent resamplings of one probe (SOURCES.md), so only the resampling blur
#: separates them: prt measures 0.22 %, the same on every run (two fixed files, no sampling).
#: 0.5 % leaves room for changes of the quadrature (~1e-5 here) and fails a layout turned by
#: a quarter of a degree: the cross turned 0.5° about +y measures 1.1 %, 1° 2.2 %.
CAMPUS_TOL = 0.005
#: SOURCES.md: the cross stores ≈ 1/4.054 the angular map's radiance.
CAMPUS_SCALE = 4.054
#: Max |k(t) − k₃(t)| for the clamped cosine k(t) = max(0, t) and its 3-band truncation
#: k₃(t) = 1/4 + t/2 + (15t² − 5)/32 (Â = π, 2π/3, π/4 [Ramamoorthi–Hanrahan]): attained at
#: t = 0, 3/32 ≈ 9.4 % — R&H's "at most 9 %". So |E₉(n) − E(n)| ≤ 3/32 · ∫L dω for any map.
KERNEL_TRUNCATION_MAX = 3.0 / 32.0
#: The SH irradiance equals the brute-force sum of L·k₃(n·ω) over the pixels up to the
#: difference of the two quadratures (centre point rule vs. deconvolved patch integrals),
#: O((l·h)²/24) ≈ 1e-5 of ∫L at these sizes; 1e-4 leaves room for sharp suns.
IRRADIANCE_QUADRATURE_TOL = 1e-4
#: GAMES202's own projection loop (point rule) vs. prt's export, same faces: quadrature
#: differences only, O((l·h)²/24) ≈ 1e-5 at 3 bands and 128–512² faces.
GAMES202_TOL = 1e-3


# --------------------------------------------------------------------------- synthetic maps

def _random_coeffs(nb: int, seed: int = 0) -> np.ndarray:
    """Random N(0, 1) coefficients, with the DC term raised just enough for the function to
    be positive (radiance files may not hold negative values) — so it does not dominate."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(nb * nb, 3))
    lowest = sh.reconstruct(c, sh.fibonacci_sphere(20000)).min(axis=0)
    c[0] += math.sqrt(4 * math.pi) * np.maximum(0.0, 0.05 - lowest + 0.05 * np.abs(lowest))
    return c


def _sh_fn(coeffs):
    nb = sh.bands_from_coeffs(coeffs.shape[0])
    return lambda d: sh.eval_sh(d, nb) @ coeffs


def _face(name, n, fn, table=FACE_TABLE):
    c, s, t = table[name][-3:] if len(table[name]) == 5 else table[name]
    f = Face(name, np.zeros((n, n, 3), np.float32), c, s, t)
    f.pixels = fn(E.face_directions(f, n)).astype(np.float32)
    return f


def synth_image(layout: str, fn, n: int) -> np.ndarray:
    """An image in ``layout`` whose pixel centres hold fn(direction); n = rows (lat-long),
    side (angular) or face size (crosses)."""
    if layout == "latlong":
        return fn(E.latlong_directions(2 * n, n)).astype(np.float32)
    if layout == "angular":
        return fn(E.angular_directions(n)).astype(np.float32)
    slots = VCROSS_SLOTS if layout == "vcross" else HCROSS_SLOTS
    shape = (4 * n, 3 * n, 3) if layout == "vcross" else (3 * n, 4 * n, 3)
    img = np.zeros(shape, np.float32)
    for name, (row, col, c, r, d) in slots.items():
        f = Face(name, img, c, r, d)
        img[row * n:(row + 1) * n, col * n:(col + 1) * n] = fn(E.face_directions(f, n))
    return img


def write_layout(tmp_path, layout: str, fn, n: int, ext: str = ".exr"):
    """Write the synthetic map to disk (a folder of six faces for ``faces``); return the path."""
    if layout == "faces":
        folder = tmp_path / "faces"
        folder.mkdir()
        for name in FACE_NAMES:
            write_image(folder / f"{name}{ext}", _face(name, n, fn).pixels)
        return folder
    path = tmp_path / f"{layout}{ext}"
    write_image(path, synth_image(layout, fn, n))
    return path


def synth_env(layout: str, fn, n: int) -> EnvMap:
    if layout == "faces":
        return EnvMap("faces", "mem", faces=[_face(nm, n, fn) for nm in FACE_NAMES])
    img = synth_image(layout, fn, n)
    env = EnvMap(layout, "mem", image=img)
    if layout in ("vcross", "hcross"):
        env.faces = _cross_faces(img, layout, "mem")
    return env


def rel_err(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


#: The smallest sizes that hold 6 bands to ROUND_TRIP_TOL (n = rows / side / face size).
ROUND_TRIP_SIZES = [("latlong", 256), ("angular", 256), ("faces", 128), ("vcross", 128),
               ("hcross", 128)]


# --------------------------------------------------------------------------- geometry

def test_latlong_directions_follow_conventions():
    np.testing.assert_allclose(E.latlong_dir(0.5, 0.5), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(E.latlong_dir(0.25, 0.5), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(E.latlong_dir(0.75, 0.5), [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(E.latlong_dir(0.0, 0.5), [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(E.latlong_dir(0.3, 0.0), [0, 1, 0], atol=1e-15)


def test_angular_directions_follow_conventions():
    np.testing.assert_allclose(E.angular_dir(0, 0), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(E.angular_dir(0.5, 0), [-1, 0, 0], atol=1e-15)  # right = −x
    np.testing.assert_allclose(E.angular_dir(0, 0.5), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(E.angular_dir(0.6, 0.8), [0, 0, -1], atol=1e-15)  # rim = −z


@pytest.mark.parametrize("layout", ["vcross", "hcross"])
def test_cross_slot_centres_point_along_their_faces(layout):
    n = 4
    img = synth_image(layout, lambda d: d, n)  # store the direction itself
    slots = VCROSS_SLOTS if layout == "vcross" else HCROSS_SLOTS
    for name, (row, col, c, r, d) in slots.items():
        centre = img[row * n:(row + 1) * n, col * n:(col + 1) * n].mean(axis=(0, 1))
        assert np.dot(centre / np.linalg.norm(centre), c) > 0.99, name
    # the cross centre is the front (+z); the vertical cross's bottom slot is −z
    assert layout != "vcross" or np.allclose(VCROSS_SLOTS["negz"][2], [0, 0, -1])
    assert np.allclose((VCROSS_SLOTS if layout == "vcross" else HCROSS_SLOTS)["posz"][2], [0, 0, 1])


def test_face_frames_are_orthonormal_and_match_the_cross():
    for name in FACE_NAMES:
        c, s, t = FACE_TABLE[name]
        frame = np.stack([s, t, c], axis=1)
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-15)
        # the same picture in the vertical cross (except the bottom slot, stored upside down)
        row, col, vc, vr, vd = VCROSS_SLOTS[name]
        np.testing.assert_array_equal(vc, c)
        if name != "negz":
            np.testing.assert_array_equal(vr, s)
            np.testing.assert_array_equal(vd, t)
        else:
            np.testing.assert_array_equal(vr, -s)
            np.testing.assert_array_equal(vd, -t)


@pytest.mark.parametrize("layout,sizes", [("latlong", [1, 3, 64, 257]),
                                          ("angular", [16, 33, 128, 640]),
                                          ("faces", [1, 5, 128])])
def test_solid_angles_sum_to_four_pi(layout, sizes):
    for n in sizes:
        env = synth_env(layout, lambda d: np.ones(d.shape[:-1] + (3,)), n)
        _, om, _ = env.samples()
        assert abs(om.sum() - 4 * math.pi) < SOLID_ANGLE_TOL, (layout, n, om.sum() - 4 * math.pi)
        assert om.min() > 0


def test_cube_texel_solid_angle_matches_numerical_integral():
    n = 8
    om = E.cube_texel_solid_angles(n)
    # brute force: dω = da db / (1+a²+b²)^{3/2} on a fine grid inside texel (2, 5)
    k = 400
    a = -1 + 2 * (2 + (np.arange(k) + 0.5) / k) / n
    b = -1 + 2 * (5 + (np.arange(k) + 0.5) / k) / n
    aa, bb = np.meshgrid(a, b)
    brute = ((1 + aa ** 2 + bb ** 2) ** -1.5).sum() * (2 / n / k) ** 2
    assert abs(om[5, 2] - brute) < 1e-7 * brute


def test_sh_rows_equals_eval_sh():
    d = sh.fibonacci_sphere(777)
    for nb in (1, 2, 5, 16):
        np.testing.assert_allclose(E.sh_rows(d[:, 0], d[:, 1], d[:, 2], nb), sh.eval_sh(d, nb).T,
                                   atol=1e-13)


@pytest.mark.parametrize("layout", E.LAYOUTS)
def test_lookup_at_pixel_centres_returns_the_pixels(layout):
    rng = np.random.default_rng(3)
    n = 8
    env = synth_env(layout, lambda d: np.zeros(d.shape[:-1] + (3,)), n)
    if env.image is not None:
        env.image[...] = rng.random(env.image.shape)
    else:
        for f in env.faces:
            f.pixels[...] = rng.random(f.pixels.shape)
    dirs, _, rad = env.samples()
    for filt in ("nearest", "bilinear"):
        np.testing.assert_allclose(env.lookup(dirs, filter=filt), rad, atol=2e-5)


# --------------------------------------------------------------------------- projection

@pytest.mark.parametrize("layout,n", ROUND_TRIP_SIZES)
def test_band_limited_map_round_trips_through_a_file(tmp_path, layout, n):
    coeffs = _random_coeffs(6)
    path = write_layout(tmp_path, layout, _sh_fn(coeffs), n, ext=".pfm" if layout == "faces" else ".exr")
    env = load_envmap(path)                               # layout auto-detected
    assert env.layout == layout
    est = project_envmap(env, 6)
    err = rel_err(est, coeffs)
    err_ac = rel_err(est[1:], coeffs[1:])  # without the DC term: a stricter view
    print(f"round trip {layout} {n}: {err:.2e} (non-DC {err_ac:.2e})")
    assert err <= ROUND_TRIP_TOL and err_ac <= ROUND_TRIP_TOL


#: Sizes that hold 26 and 32 bands to ROUND_TRIP_TOL. The deconvolution's error grows as
#: (l·h)⁴, so the angular map (whose pixels span 2π/W in θ, twice a lat-long row's π/H) needs
#: 512² there; observed at 32 bands (non-DC part): lat-long 256 rows 2.4e-5, angular 512²
#: 2.7e-5, faces and crosses 128² 7.9e-5 (26 bands: 1.1e-5, 1.2e-5, 4.6e-5).
HIGH_BAND_SIZES = [("latlong", 256), ("angular", 512), ("faces", 128), ("vcross", 128),
                   ("hcross", 128)]


def _sh_fn_blocked(coeffs):
    """fn(directions (..., 3)) = Σ c_i Y_i, evaluated in blocks (32 bands at 512² pixels would
    otherwise hold a 2 GB basis)."""
    return lambda d: sh.reconstruct(coeffs, d.reshape(-1, 3)).reshape(d.shape[:-1] + (3,))


@pytest.mark.parametrize("n_bands", [26, MAX_BANDS])
@pytest.mark.parametrize("layout,n", HIGH_BAND_SIZES)
def test_band_limited_map_round_trips_at_high_bands(layout, n, n_bands):
    coeffs = _random_coeffs(n_bands, seed=n_bands)
    est = project_envmap(synth_env(layout, _sh_fn_blocked(coeffs), n), n_bands)
    err, err_ac = rel_err(est, coeffs), rel_err(est[1:], coeffs[1:])
    print(f"round trip {layout} {n}, {n_bands} bands: {err:.2e} (non-DC {err_ac:.2e})")
    assert err <= ROUND_TRIP_TOL and err_ac <= ROUND_TRIP_TOL


@pytest.mark.parametrize("layout,n", ROUND_TRIP_SIZES)
def test_higher_bands_of_a_band_limited_map_vanish(layout, n):
    coeffs = _random_coeffs(4, seed=5)
    est = project_envmap(synth_env(layout, _sh_fn(coeffs), n), 8)
    assert np.abs(est[16:]).max() <= ROUND_TRIP_TOL * np.linalg.norm(coeffs)


@pytest.mark.parametrize("layout,n", [("latlong", 256), ("latlong", 37), ("angular", 64),
                                      ("angular", 255), ("faces", 32), ("vcross", 17),
                                      ("hcross", 64)])
def test_white_furnace(layout, n):
    value = 2.5
    est = project_envmap(synth_env(layout, lambda d: np.full(d.shape[:-1] + (3,), value), n), 16)
    np.testing.assert_allclose(est[0], math.sqrt(4 * math.pi) * value, rtol=FURNACE_TOL)
    assert np.abs(est[1:]).max() <= FURNACE_TOL * value


ROTATIONS = [
    rotation_from_euler((30.0, 45.0, 60.0)),
    rotation_from_axis_angle((1.0, 2.0, 3.0), 77.0),
    rotation_from_axis_angle((0.0, 1.0, 0.0), 90.0),
    rotation_from_euler((-120.0, 10.0, 200.0)),
]


@pytest.mark.parametrize("ri", range(len(ROTATIONS)))
def test_rotation_commutes_with_projection(ri):
    R = ROTATIONS[ri]
    coeffs = _random_coeffs(8, seed=11)
    fn = _sh_fn(coeffs)
    rotated_fn = lambda d: fn(d @ R)  # L'(ω) = L(R⁻¹ω); rows: (Rᵀω)ᵀ = ωᵀR
    env = synth_env("latlong", fn, 256)
    env_rot = synth_env("latlong", rotated_fn, 256)
    for nb in range(1, 9):
        proj_of_rotated = project_envmap(env_rot, nb)
        rotated_proj = rotate_coeffs(project_envmap(env, nb), R)
        assert rel_err(proj_of_rotated, rotated_proj) <= ROTATION_TOL, nb
        # the rotation option folds R into the frame change: same result
        assert rel_err(project_envmap(env, nb, rotation=R), proj_of_rotated) <= ROTATION_TOL


def test_rotation_commutes_with_projection_on_a_cube():
    R = ROTATIONS[1]
    coeffs = _random_coeffs(6, seed=2)
    fn = _sh_fn(coeffs)
    a = project_envmap(synth_env("faces", lambda d: fn(d @ R), 128), 6)
    b = rotate_coeffs(project_envmap(synth_env("faces", fn, 128), 6), R)
    assert rel_err(a, b) <= ROTATION_TOL


def test_all_layouts_of_one_function_agree():
    coeffs = _random_coeffs(5, seed=4)
    results = {lay: project_envmap(synth_env(lay, _sh_fn(coeffs), n), 5) for lay, n in ROUND_TRIP_SIZES}
    for lay, c in results.items():
        assert rel_err(c, results["latlong"]) <= 2 * ROUND_TRIP_TOL, lay


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("shape,layout", [((64, 128, 3), "latlong"), ((64, 64, 3), "angular"),
                                          ((64, 48, 3), "vcross"), ((48, 64, 3), "hcross")])
def test_layout_is_detected_from_the_aspect_ratio(tmp_path, shape, layout):
    write_image(tmp_path / "m.exr", np.ones(shape, np.float32))
    assert load_envmap(tmp_path / "m.exr").layout == layout


def test_unknown_aspect_ratio_is_refused(tmp_path):
    write_image(tmp_path / "m.exr", np.ones((50, 70, 3), np.float32))
    with pytest.raises(InputError, match="cannot tell the layout of a 70x50"):
        load_envmap(tmp_path / "m.exr")


@pytest.mark.parametrize("shape,layout,msg", [
    ((64, 64, 3), "latlong", "lat-long map must be 2:1"),
    ((64, 128, 3), "angular", "angular map must be square"),
    ((64, 50, 3), "vcross", "vertical cross must be 3:4"),
    ((48, 64, 3), "vcross", "vertical cross must be 3:4"),
    ((64, 48, 3), "hcross", "horizontal cross must be 4:3"),
    ((64, 128, 3), "faces", "expects a folder"),
])
def test_forced_layout_checks_the_size(tmp_path, shape, layout, msg):
    write_image(tmp_path / "m.exr", np.ones(shape, np.float32))
    with pytest.raises(InputError, match=msg):
        load_envmap(tmp_path / "m.exr", layout=layout)


def test_layout_override_reads_a_square_image_as_a_cross_only_when_it_fits(tmp_path):
    write_image(tmp_path / "m.exr", np.ones((96, 72, 3), np.float32))
    assert load_envmap(tmp_path / "m.exr", layout="vertical-cross").layout == "vcross"


@pytest.mark.parametrize("bad,key", [(np.nan, "NaN/Inf"), (np.inf, "NaN/Inf"), (-1.0, "negative")])
def test_invalid_pixels_are_refused_or_sanitized(tmp_path, bad, key):
    img = np.ones((16, 32, 3), np.float32)
    img[3, 4, 1] = bad
    img[7, 9, :] = bad
    write_image(tmp_path / "m.exr", img)
    with pytest.raises(InputError, match=key):
        load_envmap(tmp_path / "m.exr")
    env = load_envmap(tmp_path / "m.exr", sanitize=True)
    counted = env.sanitized["nan_inf"] if key == "NaN/Inf" else env.sanitized["negative"]
    assert counted == 2
    assert env.image[3, 4, 1] == 0 and env.image[7, 9, 0] == 0 and env.image[3, 4, 0] == 1


def test_invalid_pixels_outside_the_angular_disc_are_ignored():
    img = np.ones((32, 32, 3), np.float32)
    img[0, 0] = np.nan  # corner: r > 1, unused
    env = EnvMap("angular", "mem", image=img)
    assert _validate(env, sanitize=False) == {"nan_inf": 0, "negative": 0}


def _face_folder(tmp_path, names, sizes=None, ext=".exr"):
    folder = tmp_path / "cube"
    folder.mkdir()
    for k, name in enumerate(names):
        n = sizes[k] if sizes else 8
        shape = n if isinstance(n, tuple) else (n, n)
        write_image(folder / f"{name}{ext}", np.ones(shape + (3,), np.float32))
    return folder


def test_face_folder_accepts_short_names(tmp_path):
    env = load_envmap(_face_folder(tmp_path, E.FACE_SHORT_NAMES))
    assert env.layout == "faces" and env.faces[0].size == 8


def test_face_folder_with_a_missing_face_is_refused(tmp_path):
    with pytest.raises(InputError, match="missing negy"):
        load_envmap(_face_folder(tmp_path, [n for n in FACE_NAMES if n != "negy"]))


def test_face_folder_with_a_differently_sized_face_is_refused(tmp_path):
    folder = _face_folder(tmp_path, FACE_NAMES, sizes=[8, 8, 8, 8, 16, 8])
    with pytest.raises(InputError, match="same size") as exc:
        load_envmap(folder)
    assert "posz" in str(exc.value)


def test_face_folder_with_a_non_square_face_is_refused(tmp_path):
    folder = _face_folder(tmp_path, FACE_NAMES, sizes=[8, (8, 12), 8, 8, 8, 8])
    with pytest.raises(InputError, match="square"):
        load_envmap(folder)


def test_face_folder_with_two_images_for_one_face_is_refused(tmp_path):
    folder = _face_folder(tmp_path, FACE_NAMES)
    write_image(folder / "px.exr", np.ones((8, 8, 3), np.float32))
    with pytest.raises(InputError, match="more than one posx"):
        load_envmap(folder)


# --------------------------------------------------------------------------- real probes

def test_campus_probe_and_cross_give_the_same_lighting():
    a = project_envmap(load_envmap(asset("envmaps/debevec/campus_probe.hdr")), 4)
    b = project_envmap(load_envmap(asset("envmaps/debevec/campus_cross.hdr")), 4)
    assert load_envmap(asset("envmaps/debevec/campus_cross.hdr")).layout == "vcross"
    s = float((a * b).sum() / (b * b).sum())
    err = rel_err(s * b, a)
    print(f"campus angular vs cross (16 coeffs): scale {s:.4f}, relative difference {err:.3%}")
    assert err <= CAMPUS_TOL
    assert abs(s / CAMPUS_SCALE - 1) < 0.01


GAMES202_SIZES = {"CornellBox": 128, "GraceCathedral": 256, "Indoor": 512, "Skybox": 2048}


@pytest.mark.parametrize("name", ["CornellBox", "GraceCathedral", "Indoor", "Skybox"])
def test_games202_face_folders_load(name):
    env = load_envmap(asset(f"envmaps/games202_cubemaps/{name}"), gamma=2.2)
    assert env.layout == "faces" and len(env.faces) == 6
    assert env.faces[0].size == GAMES202_SIZES[name]
    c = project_envmap(env, 3)
    assert np.all(np.isfinite(c)) and np.all(c[0] > 0)
    # LDR faces decoded with gamma 2.2: radiance in [0, 1], so the DC term is at most √(4π)
    assert np.all(c[0] <= math.sqrt(4 * math.pi) + 1e-9)


#: GAMES202 homework 2, prt/src/prt.cpp ``cubemapFaceDirections``: per face (X, Y, Z) with
#: dir = normalize(X·u + Y·v + Z), u = 2(x+½)/w − 1 right, v = 2(y+½)/h − 1 down, rows listed
#: under the labels of the table's comments. This is the OpenGL cube-map table except that
#: the shipped posx row has X = +z, mirroring that face; OpenGL's +X face has s along −z.
GAMES202_TABLE_AS_SHIPPED = {
    "negx": ((0, 0, 1), (0, -1, 0), (-1, 0, 0)),
    "posx": ((0, 0, 1), (0, -1, 0), (1, 0, 0)),
    "negy": ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
    "posy": ((1, 0, 0), (0, 0, 1), (0, 1, 0)),
    "negz": ((-1, 0, 0), (0, -1, 0), (0, 0, -1)),
    "posz": ((1, 0, 0), (0, -1, 0), (0, 0, 1)),
}
GAMES202_TABLE_OPENGL = dict(GAMES202_TABLE_AS_SHIPPED, posx=((0, 0, -1), (0, -1, 0), (1, 0, 0)))


def games202_projection(folder, table, n_bands=3, gamma=2.2, images=None, order=None):
    """GAMES202's PrecomputeCubemapSH, vectorised: point rule at texel centres with the
    CalcArea solid angle, SH evaluated on the OpenGL-frame direction d. ``order`` maps each
    table row to the file it is applied to (default: the row's own label)."""
    coeffs = np.zeros((n_bands * n_bands, 3))
    for name, (X, Y, Z) in table.items():
        src = (order or {}).get(name, name)
        img = (images[src] if images is not None else
               read_image(folder / f"{src}.jpg", gamma=gamma)[:, :, :3]).astype(np.float64)
        h, w = img.shape[:2]
        u = 2 * (np.arange(w) + 0.5) / w - 1
        v = 2 * (np.arange(h) + 0.5) / h - 1
        uu, vv = np.meshgrid(u, v)
        d = uu[..., None] * np.array(X) + vv[..., None] * np.array(Y) + np.array(Z)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        pre = lambda x, y: np.arctan2(x * y, np.sqrt(x * x + y * y + 1))
        x0, y0, x1, y1 = uu - 1 / w, vv - 1 / h, uu + 1 / w, vv + 1 / h
        area = pre(x0, y0) - pre(x0, y1) - pre(x1, y0) + pre(x1, y1)
        coeffs += sh.eval_sh(d.reshape(-1, 3), n_bands).T @ (area.reshape(-1, 1) * img.reshape(-1, 3))
    return coeffs


@pytest.mark.parametrize("name", ["CornellBox", "GraceCathedral", "Indoor"])
def test_games202_export_matches_games202s_own_projection(tmp_path, name):
    folder = asset(f"envmaps/games202_cubemaps/{name}")
    out = tmp_path / "light.txt"
    formats.write_games202_light(out, project_envmap(load_envmap(folder, gamma=2.2), 3))
    exported = np.loadtxt(out)
    theirs = games202_projection(folder, GAMES202_TABLE_OPENGL)
    err = rel_err(exported, theirs)
    print(f"GAMES202 {name}: prt export vs GAMES202 loop (OpenGL table) {err:.2e}")
    assert err <= GAMES202_TOL


def test_games202_shipped_posx_row_mirrors_that_face():
    # Negative control: with the shipped (mirrored) posx row the same loop disagrees, so the
    # comparison above can fail, and prt follows OpenGL (which the WebGL skybox samples).
    folder = asset("envmaps/games202_cubemaps/Indoor")
    good = games202_projection(folder, GAMES202_TABLE_OPENGL)
    shipped = games202_projection(folder, GAMES202_TABLE_AS_SHIPPED)
    assert rel_err(shipped, good) > 10 * GAMES202_TOL


REAL_PROBES = [("envmaps/sky.hdr", None), ("envmaps/apartment.hdr", None),
               ("envmaps/studio.hdr", None), ("envmaps/winter_sky_1k.hdr", None),
               ("envmaps/debevec/campus_probe.hdr", None), ("envmaps/debevec/campus_cross.hdr", None),
               ("envmaps/games202_cubemaps/CornellBox", 2.2),
               ("envmaps/games202_cubemaps/GraceCathedral", 2.2),
               ("envmaps/games202_cubemaps/Indoor", 2.2)]
#: (the 2048² Skybox faces are left to ``bench/bench_project.py --accuracy``: 25 M pixels.)


def brute_force_irradiance(env: EnvMap, normals: np.ndarray, kernel=lambda t: np.maximum(t, 0.0)):
    """E(n) = Σ_p L_p Ω_p k(n·ω_p) by direct summation over the pixels, (K, 3)."""
    total = np.zeros((normals.shape[0], 3))
    flux = np.zeros(3)
    for dirs, om, rad in env.iter_samples():
        for s in range(0, dirs.shape[0], 1 << 16):
            w = om[s:s + (1 << 16), None] * rad[s:s + (1 << 16)]
            total += kernel(normals @ dirs[s:s + (1 << 16)].T) @ w
            flux += w.sum(axis=0)
    return total, flux


def kernel_3band(t):
    return 0.25 + 0.5 * t + (15.0 * t * t - 5.0) / 32.0


@pytest.mark.parametrize("rel,gamma", REAL_PROBES)
def test_nine_term_irradiance_against_brute_force(rel, gamma):
    env = load_envmap(asset(rel), gamma=gamma)
    normals = sh.fibonacci_sphere(96)
    exact, flux = brute_force_irradiance(env, normals)
    trunc, _ = brute_force_irradiance(env, normals, kernel_3band)
    e9 = sh.reconstruct(sh.irradiance_coeffs(project_envmap(env, 3)), normals)
    # 1. prt's SH irradiance is exactly the 3-band-kernel convolution of the map
    assert np.abs(e9 - trunc).max() <= IRRADIANCE_QUADRATURE_TOL * flux.max()
    # 2. the 9-term approximation error stays within the kernel truncation bound (R&H's 9 %)
    bound = KERNEL_TRUNCATION_MAX * flux
    assert np.all(np.abs(e9 - exact) <= bound * (1 + 1e-3))
    relerr = np.abs(e9 - exact) / exact
    print(f"irradiance {rel}: mean {relerr.mean():.2%} max {relerr.max():.2%}")
    # 3. hence the mean relative error is below the mean of that bound over the normals
    assert relerr.mean() <= (bound / exact).mean()


def test_games202_nori_as_shipped_pairs_y_and_z_rows_with_the_opposite_faces():
    # GAMES202's LoadCubemapImages reads negx posx posy negy posz negz, while the rows of
    # cubemapFaceDirections are labelled negx posx negy posy negz posz: as shipped, the posy
    # image gets the negy row and so on. With faces made from a known function (the way prt
    # and three.js read them), only the OpenGL table applied by label recovers it.
    coeffs = _random_coeffs(3, seed=8)
    fn = _sh_fn(coeffs)
    images = {name: _face(name, 64, fn).pixels for name in FACE_NAMES}
    expected = coeffs * formats.mirror_x_signs(3)[:, None]             # the GAMES202 frame
    good = games202_projection(None, GAMES202_TABLE_OPENGL, images=images)
    assert rel_err(good, expected) <= GAMES202_TOL
    file_order = ["negx", "posx", "posy", "negy", "posz", "negz"]
    row_order = ["negx", "posx", "negy", "posy", "negz", "posz"]
    shipped = games202_projection(None, GAMES202_TABLE_AS_SHIPPED, images=images,
                                  order=dict(zip(row_order, file_order)))
    assert rel_err(shipped, expected) > 0.1


def test_negative_zero_pixels_are_valid_radiance():
    img = np.ones((8, 16, 3), np.float32)
    img[2, 3] = -0.0
    env = EnvMap("latlong", "mem", image=img)
    assert _validate(env, sanitize=False) == {"nan_inf": 0, "negative": 0}


def test_grid_sphere_minimum_matches_the_fibonacci_search():
    # The stored/printed minima come from a 256x128 separable grid; sh.sphere_minimum searches
    # 20 000 Fibonacci points. Both sample a smooth function finely: they agree to ~1 % of its
    # range (each misses the true minimum by a little).
    c = np.random.default_rng(9).normal(size=(64, 3))
    grid = E.sphere_minimum_latlong(c)
    fib = sh.sphere_minimum(c)
    spread = np.ptp(sh.reconstruct(c, sh.fibonacci_sphere(5000)), axis=0)
    assert np.all(np.abs(grid - fib) <= 0.01 * spread)


# --------------------------------------------------------------------------- alpha, ranges

def test_rgba_map_radiance_is_the_colour_as_stored(tmp_path):
    # straight colour 2 under alpha ½ is stored premultiplied (1.0) in the EXR: the map's
    # radiance is what it shows over black, 1.0, not the straight colour
    img = np.empty((16, 32, 4), np.float32)
    img[..., :3] = 2.0
    img[..., 3] = 0.5
    write_image(tmp_path / "rgba.exr", img)
    c = project_envmap(load_envmap(tmp_path / "rgba.exr"), 2)
    np.testing.assert_allclose(c[0], math.sqrt(4 * math.pi), rtol=FURNACE_TOL)


@pytest.mark.parametrize("exposure,scale,text", [
    (64.01, 1.0, "^exposure must be between -64 and 64 stops"),
    (-65, 1.0, "^exposure must be between -64 and 64 stops"),
    (2000, 1.0, "^exposure must be between"),           # QA 2: was an OverflowError
    (0.0, 0.0, "^scale must be > 0"),
    (0.0, -2.0, "^scale must be > 0"),
    (math.nan, 1.0, "^exposure must be a finite number"),
    (0.0, math.inf, "^scale must be a finite number"),
    (64, 1e300, "overflows"),
    (-64, 1e-310, "underflows to 0"),                     # QA 4: used to say "overflows"
])
def test_exposure_scale_refuses_out_of_range_values(exposure, scale, text):
    from prt_cli.errors import ParameterError

    with pytest.raises(ParameterError, match=text):
        E.exposure_scale(exposure, scale)


def test_exposure_scale_is_scale_times_two_to_the_stops():
    assert E.exposure_scale(64, 1.0) == 2.0 ** 64
    assert E.exposure_scale(-3, 5.0) == 5.0 / 8


def _write_layout(tmp_path, layout, value):
    """A constant map of ``value`` in ``layout``; returns its path."""
    if layout == "faces":
        folder = tmp_path / "cube"
        folder.mkdir()
        for name in FACE_NAMES:
            write_image(folder / f"{name}.exr", np.full((16, 16, 3), value, np.float32))
        return folder
    shape = {"latlong": (32, 64), "angular": (32, 32), "vcross": (64, 48)}[layout]
    path = tmp_path / f"{layout}.exr"
    write_image(path, np.full(shape + (3,), value, np.float32))
    return path


@pytest.mark.parametrize("layout", ["latlong", "angular", "vcross", "faces"])
def test_lighting_beyond_float32_is_an_input_error_without_runtime_warnings(tmp_path, layout):
    import warnings

    path = _write_layout(tmp_path, layout, 3e38)
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # any numpy RuntimeWarning fails the test
        with pytest.raises(InputError, match="the projected lighting overflows float32") as exc:
            E.project_file(path, 4)
        assert exc.value.path == str(path)
        # past float64 too (3e38 × 1e300 = inf): numpy would warn about the overflow
        with pytest.raises(InputError, match="the projected lighting overflows float32"):
            E.project_file(path, 4, scale=1e300, window="hann")
        # the same through --scale on a modest map
        (tmp_path / "modest").mkdir()
        ok = _write_layout(tmp_path / "modest", layout, 1.0)
        with pytest.raises(InputError, match="overflows float32"):
            E.project_file(ok, 4, scale=1e300)
        with pytest.raises(InputError, match="underflows float32"):
            E.project_file(ok, 4, scale=1e-300, exposure=-64)


@pytest.mark.parametrize("layout", ["latlong", "angular", "vcross", "faces"])
def test_lighting_just_inside_float32_is_accepted(tmp_path, layout):
    # √(4π)·5e37 = 1.77e38 < FLT_MAX: must pass, with the exact furnace value
    r = E.project_file(_write_layout(tmp_path, layout, 5e37), 3)
    np.testing.assert_allclose(r.coeffs[0], math.sqrt(4 * math.pi) * 5e37, rtol=FURNACE_TOL)
    assert np.isfinite(r.min_radiance).all() and np.isfinite(r.min_irradiance).all()


def test_check_float32_lighting_bounds():
    f32max = float(np.finfo(np.float32).max)
    ok = np.full((4, 3), f32max)
    E.check_float32_lighting(ok, ok, "l.exr")                 # the largest float32 itself
    E.check_float32_lighting(np.zeros((4, 3)), np.zeros((4, 3)), "black.exr")  # black is fine
    for bad in (np.nextafter(ok, np.inf), -np.nextafter(ok, np.inf), ok * np.inf, ok * np.nan):
        with pytest.raises(InputError, match="l.exr: the projected lighting overflows"):
            E.check_float32_lighting(bad, ok, "l.exr")
        with pytest.raises(InputError, match="overflows"):
            E.check_float32_lighting(ok, bad, "l.exr")     # after the window, too
    tiny = np.full((4, 3), 1e-50)
    with pytest.raises(InputError, match="underflows"):
        E.check_float32_lighting(tiny, tiny, "l.exr")


def test_input_files_lists_the_faces_of_a_complete_folder(tmp_path):
    folder = _write_layout(tmp_path, "faces", 1.0)
    files = E.input_files(folder)
    assert files[0] == folder and sorted(p.name for p in files[1:]) == sorted(
        f"{n}.exr" for n in FACE_NAMES)
    assert E.input_files(tmp_path / "a.exr") == [tmp_path / "a.exr"]
    (folder / "posx.exr").unlink()
    assert E.input_files(folder) == [folder]      # incomplete: reading reports it later


def test_unreadable_face_folder_is_an_input_error(tmp_path, monkeypatch):
    # (chmod cannot stop root, who runs CI here: the OS error is injected instead)
    from pathlib import Path

    folder = _write_layout(tmp_path, "faces", 1.0)

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "iterdir", denied)
    with pytest.raises(InputError, match="cannot read the face folder .Permission denied.") as exc:
        load_envmap(folder)
    assert exc.value.path == str(folder)
    assert E.input_files(folder) == [folder]     # the reading reports it, as above


# --------------------------------------------------------------------------- regions (the light splitter's seam)

@pytest.mark.parametrize("layout", E.LAYOUTS)
def test_regions_are_writable_views_whose_solid_angles_tile_the_sphere(layout):
    env = synth_env(layout, lambda d: np.ones(d.shape[:-1] + (3,)), 16)
    regions = env.regions()
    assert len(regions) == (1 if layout in ("latlong", "angular") else 6)
    total = 0.0
    for r in regions:
        om = r.solid_angles()
        assert om.shape == r.shape and r.directions().shape == r.shape + (3,)
        total += om[r.used].sum() if r.used is not None else om.sum()
        r.pixels[...] = 2.0                     # a view: the map itself changes
    assert abs(total - 4 * math.pi) < SOLID_ANGLE_TOL
    np.testing.assert_allclose(project_envmap(env, 2)[0], 2 * math.sqrt(4 * math.pi),
                               rtol=FURNACE_TOL)
    np.testing.assert_allclose(env.lookup(sh.fibonacci_sphere(50)), 2.0)


@pytest.mark.parametrize("layout", E.LAYOUTS)
def test_a_map_changed_in_place_projects_like_a_map_read_with_those_pixels(layout):
    env = synth_env(layout, _sh_fn(_random_coeffs(3, seed=6)), 32)
    project_envmap(env, 4)
    env.lookup(sh.fibonacci_sphere(10))       # nothing derived from the pixels may be cached
    other = synth_env(layout, _sh_fn(_random_coeffs(3, seed=7)), 32)
    for mine, theirs in zip(env.regions(), other.regions()):
        mine.pixels[...] = theirs.pixels
    np.testing.assert_array_equal(project_envmap(env, 4), project_envmap(other, 4))
    dirs = sh.fibonacci_sphere(200)
    np.testing.assert_array_equal(env.lookup(dirs), other.lookup(dirs))


@pytest.mark.parametrize("layout", E.LAYOUTS)
def test_a_copy_has_its_own_pixels(layout):
    env = synth_env(layout, lambda d: np.ones(d.shape[:-1] + (3,)), 8)
    twin = env.copy()
    assert twin.layout == env.layout and twin.describe() == env.describe()
    for r in twin.regions():
        r.pixels[...] = 5.0
    assert all(np.all(r.pixels == 1.0) for r in env.regions())
    if twin.image is not None and twin.faces:   # a cross: faces are views of the copied image
        assert all(np.shares_memory(f.pixels, twin.image) for f in twin.faces)
    np.testing.assert_allclose(project_envmap(twin, 1)[0], 5 * math.sqrt(4 * math.pi),
                               rtol=FURNACE_TOL)
