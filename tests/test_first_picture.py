"""The first picture a newcomer gets: prt's defaults on the repository's real maps and meshes,
and the rules behind them (automatic exposure, framing, orbit turntables).

The bounds on the real assets are what a first render must look like to be useful at all:
at most 2 % of the mesh's pixels with a channel at 255 (clipped highlights lose shape), the
lit mesh's median encoded luminance between 0.18 and 0.6 of white (neither murky nor washed
out), and the mesh on at least 15 % of the frame (not a speck in a corner).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from conftest import asset
from prt_cli import render as R
from prt_cli.imageio import read_image, tonemap

MAPS = ("sky.hdr", "studio.hdr", "apartment.hdr")
MESHES = ("stanford-bunny.obj", "games202_mary/mary.obj", "teapot.obj")
#: Rec. 709 weights, applied to the encoded 8-bit values as the bound is stated.
LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def baked(tmp_path_factory, request):
    """Each real map projected and each real mesh baked, with prt's defaults (Mary with the
    texture its material does not name)."""
    from click.testing import CliRunner

    from prt_cli.cli import cli

    d = tmp_path_factory.mktemp("first")

    def run(*args):
        r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        return r

    lights = {m: d / f"{m.split('.')[0]}.light.npz" for m in MAPS}
    for m, out in lights.items():
        run("project", asset(f"envmaps/{m}"), "-o", out, "-q")
    meshes = {}
    for m in MESHES:
        path = asset(f"meshes/{m}")
        out = d / f"{path.stem}.prt.npz"
        extra = (["--texture", path.parent / "MC003_Kozakura_Mari.png"]
                 if "mary" in m else [])
        run("bake", path, "-o", out, "-q", *extra)
        meshes[m] = (path, out)
    return d, run, lights, meshes


@pytest.mark.parametrize("mesh", MESHES)
@pytest.mark.parametrize("env", MAPS)
def test_the_default_render_is_exposed_framed_and_unclipped(baked, env, mesh):
    d, run, lights, meshes = baked
    path, transport = meshes[mesh]
    out = d / f"{path.stem}-{env}.png"
    r = run("render", path, "-t", transport, "-l", lights[env], "-o", out)
    ev = float(re.search(r"exposure auto: ([-+]?[\d.]+) EV", r.output).group(1))
    assert "background env" in r.output                  # the map the lighting came from
    # the mesh's pixels: the same render over a transparent background (the same EV)
    cover = d / f"{path.stem}-{env}-alpha.png"
    r2 = run("render", path, "-t", transport, "-l", lights[env], "-o", cover,
             "--background", "transparent")
    assert f"exposure auto: {ev:+.2f} EV" in r2.output
    mask = read_image(cover)[..., 3] == 1.0
    rgb = np.rint(read_image(out, gamma=1.0)[..., :3] * 255).astype(int)   # the 8-bit codes
    mesh_px = rgb[mask]
    clipped = np.mean((mesh_px == 255).any(axis=1))
    y = (mesh_px / 255.0) @ LUMA
    lit = y > np.percentile(y, 25)
    median = float(np.median(y[lit]))
    coverage = float(mask.mean())
    print(f"\n{mesh} under {env}: EV {ev:+.2f}, clipped {clipped:.2%}, lit median {median:.3f}, "
          f"coverage {coverage:.1%}")
    assert clipped <= 0.02
    assert 0.18 <= median <= 0.6
    assert coverage >= 0.15


# --------------------------------------------------------------------------- the exposure rule

def _encoded(linear, ev, kind="aces"):
    from prt_cli.imageio import linear_to_srgb

    return np.rint(linear_to_srgb(tonemap(linear * 2.0 ** ev, kind)) * 255)


def test_the_key_puts_the_lit_median_at_18_percent_grey_times_0_6():
    rng = np.random.default_rng(1)
    grey = np.repeat(rng.uniform(0.5, 1.5, 10000)[:, None], 3, axis=1) * 7.0
    e = R.auto_exposure(grey)
    lit = grey[:, 0][grey[:, 0] >= np.percentile(grey[:, 0], 25)]
    assert not e.capped
    assert abs(np.median(lit) * 2 ** e.ev - R.exposure.KEY) <= R.exposure.KEY * 0.01 * math.log(2)
    assert e.ev == round(e.ev, 2) and e.ev <= math.log2(R.exposure.KEY / np.median(lit)) + 1e-9


@pytest.mark.parametrize("kind", ["aces", "reinhard", "clamp"])
def test_highlights_keep_at_most_one_percent_of_the_subject_at_white(kind):
    """A subject whose brightest 5 % is 5000× its median: the key alone would clip them; the
    rule lowers the EV until at most 1 % of it encodes a channel as 255, whatever the curve."""
    rng = np.random.default_rng(2)
    y = np.where(rng.random(20000) < 0.05, 5000.0, 1.0) * rng.uniform(0.8, 1.2, 20000)
    rgb = np.stack([y, 0.9 * y, 0.8 * y], axis=1)
    e = R.auto_exposure(rgb, tonemap=kind)
    assert e.capped
    clipped = (_encoded(rgb, e.ev, kind) == 255).any(axis=1).mean()
    assert clipped <= 0.01
    # and the white is the curve's own: 0.4 stops more would clip more than 1 %
    assert (_encoded(rgb, e.ev + 0.4, kind) == 255).any(axis=1).mean() > 0.01


def test_display_white_is_the_last_value_below_255():
    for kind in ("aces", "reinhard", "clamp"):
        w = R.display_white(kind)
        assert _encoded(np.array([w]), 0.0, kind)[0] <= 254
        assert _encoded(np.array([w / 0.99 * 1.001]), 0.0, kind)[0] == 255


def test_nothing_to_meter_is_ev_zero_and_nan_is_ignored():
    assert R.auto_exposure(np.zeros((10, 3))).ev == 0.0
    assert R.auto_exposure(np.zeros((0, 3))).pixels == 0
    a = np.ones((100, 3))
    a[0] = np.nan
    assert R.auto_exposure(a).ev == R.auto_exposure(np.ones((99, 3))).ev


def test_a_maps_exposure_weights_its_texels_by_solid_angle():
    """A lat-long whose polar rows (small solid angle) are bright: weighted, the median is the
    dark equator's; unweighted it would be pulled up by the many polar texels."""
    img = np.full((64, 128, 3), 0.1, np.float32)
    img[:12], img[-12:] = 10.0, 10.0
    e = R.latlong_exposure(img)
    assert abs(e.lit_median - 0.1) < 1e-6 and not e.capped


# --------------------------------------------------------------------------- the CLI's use of it

@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A sphere on a plane under prt's sky (kcd/m²: EV about −7), baked unshadowed."""
    from click.testing import CliRunner

    from prt_cli import scenes
    from prt_cli.cli import cli

    d = tmp_path_factory.mktemp("small")
    v, f, n = scenes.sphere_on_plane(subdivisions=2, plane_n=10)
    lines = [f"v {a} {b} {c}" for a, b, c in v] + [f"f {i} {j} {k}" for i, j, k in f + 1]
    (d / "m.obj").write_text("\n".join(lines) + "\n")

    def run(*args):
        r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        return r

    run("sky", "-o", d / "sky.exr", "--width", 64, "--lighting", d / "sky.npz", "--bands", 3)
    run("bake", d / "m.obj", "-o", d / "m.prt.npz", "--mode", "unshadowed", "--bands", 3, "-q")
    return d, run


def test_the_printed_ev_repeats_the_picture_and_float_outputs_stay_radiance(small):
    d, run = small
    base = ["render", d / "m.obj", "-t", d / "m.prt.npz", "-l", d / "sky.npz", "--width", 48,
            "--height", 36]
    r = run(*base, "-o", d / "auto.png")
    ev = re.search(r"exposure auto: ([-+]?[\d.]+) EV .*--exposure ([-\d.]+) repeats", r.output)
    assert -9 < float(ev.group(1)) < -5                  # prt sky's kcd/m² need about −7
    run(*base, "-o", d / "fixed.png", "--exposure", ev.group(2))
    assert (d / "auto.png").read_bytes() == (d / "fixed.png").read_bytes()
    # EXR: the radiance, untouched by auto exposure, scaled by an explicit one only
    r = run(*base, "-o", d / "auto.exr")
    assert "exposure auto" not in r.output
    run(*base, "-o", d / "minus2.exr", "--exposure", -2)
    a, b = read_image(d / "auto.exr"), read_image(d / "minus2.exr")
    np.testing.assert_allclose(b[..., :3], a[..., :3] * 0.25, rtol=1e-6)


def test_a_turntable_uses_one_ev_for_every_frame(small):
    d, run = small
    base = ["render", d / "m.obj", "-t", d / "m.prt.npz", "-l", d / "sky.npz", "--width", 32,
            "--height", 24, "--frames", 3]
    r = run(*base, "-o", d / "t" / "f.png")
    assert "one EV for every frame" in r.output
    ev = re.search(r"--exposure ([-\d.]+) repeats", r.output).group(1)
    run(*base, "-o", d / "u" / "f.png", "--exposure", ev)
    for k in range(3):
        assert ((d / "t" / f"f_{k:04d}.png").read_bytes()
                == (d / "u" / f"f_{k:04d}.png").read_bytes())


# --------------------------------------------------------------------------- framing

def _projected(camera, vertices, width, height):
    """(x, y) of each vertex in [-1, 1]² image coordinates (conventions §6)."""
    q = np.asarray(vertices) - camera.origin
    z = q @ camera.forward
    t = math.tan(math.radians(camera.fov) / 2)
    return (q @ camera.right) / (z * t), (q @ camera.up) / (z * t * height / width)


@pytest.mark.parametrize("direction", [None, (40.0, 10.0), (180.0, -30.0)])
def test_the_automatic_camera_fits_every_vertex_closer_than_the_bounding_sphere(direction):
    from prt_cli import scenes

    v, f, _ = scenes.knot_on_plane(n_along=64, n_around=6, plane_n=4)
    v = v * [1.0, 3.0, 0.5] + [2.0, -1.0, 0.0]                 # off centre and elongated
    cam = R.resolve_camera(v, 64, 48, direction=direction)
    x, y = _projected(cam, v, 64, 48)
    margin = 1 / R.AUTO_MARGIN
    assert np.abs(x).max() <= margin + 1e-9 and np.abs(y).max() <= margin + 1e-9
    # tight: some vertex reaches the margin in x or y, and both extents are centred
    assert max(np.abs(x).max(), np.abs(y).max()) >= margin - 1e-6
    assert abs(x.max() + x.min()) < 0.05 and abs(y.max() + y.min()) < 0.05
    view = -cam.forward
    want = R.AUTO_VIEW if direction is None else R.view_direction(*direction)
    np.testing.assert_allclose(view, want, atol=1e-12)
    sphere = R.frame_bounding_sphere(v, 64, 48, view=want)
    assert np.linalg.norm(cam.origin - cam.target) < np.linalg.norm(sphere.origin - sphere.target)


@pytest.mark.parametrize("text", ["north", "1,2,3", "0,90", "nan,10", "10"])
def test_a_bad_camera_direction_is_refused(text):
    from prt_cli.errors import ParameterError

    with pytest.raises(ParameterError, match="camera"):
        R.parse_camera(text)


def test_every_frame_of_an_orbit_holds_the_mesh_and_turns_about_its_target():
    from prt_cli import scenes
    from prt_cli.rotation import rotation_from_axis_angle

    v, f, _ = scenes.knot_on_plane(n_along=64, n_around=6, plane_n=4)
    v = v * [2.0, 1.0, 0.4]
    cam = R.frame_orbit(v, 64, 48, 8, np.array([0.0, 1.0, 0.0]))
    cams = R.orbit_cameras(cam, 8, "y")
    for k, c in enumerate(cams):
        x, y = _projected(c, v, 64, 48)
        assert np.abs(x).max() <= 1 / R.AUTO_MARGIN + 1e-9
        assert np.abs(y).max() <= 1 / R.AUTO_MARGIN + 1e-9
        rot = rotation_from_axis_angle([0, 1, 0], 45.0 * k)
        np.testing.assert_allclose(c.origin - cam.target, rot @ (cam.origin - cam.target),
                                   atol=1e-9)
        np.testing.assert_allclose(c.forward, rot @ cam.forward, atol=1e-12)


def test_orbit_frames_are_still_renders_from_the_turned_camera(small):
    """--orbit: frame k is what a still render sees from the camera turned by 360°·k/N about
    the axis through the target, under the same (unturned) lighting."""
    d, run = small
    base = ["render", d / "m.obj", "-t", d / "m.prt.npz", "-l", d / "sky.npz", "--width", 32,
            "--height", 24, "--exposure", -7, "--camera-target", "0,0.5,0"]
    run(*base, "-o", d / "o" / "f.png", "--frames", 4, "--orbit", "--camera-origin", "0,2,4")
    run(*base, "-o", d / "still0.png", "--camera-origin", "0,2,4")
    run(*base, "-o", d / "still2.png", "--camera-origin", "0,2,-4")
    assert (d / "o" / "f_0000.png").read_bytes() == (d / "still0.png").read_bytes()
    a, b = read_image(d / "o" / "f_0002.png"), read_image(d / "still2.png")
    assert np.abs(a - b).max() <= 1.5 / 255          # the same view, turned through float64
    assert np.abs(read_image(d / "o" / "f_0001.png") - a).mean() > 1e-3
