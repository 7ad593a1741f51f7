"""``prt view`` of glossy transports in headless Chromium, against ``prt render``.

The page evaluates what prt render's glossy shader evaluates (prt_cli/render/glossy.py,
conventions §8): per lighting change M_p·l for every vertex — a raw file's visibilities times
the lighting multiplied into the Gaunt coefficients, or a CPCA file's cluster means and bases
lit once and combined per vertex — then per pixel the three corners' vectors interpolated and
dotted with ks·ρ_l·Y(r) at the mirror direction of the view, plus each split-off light's
highlight with the same visibility as its diffuse light. So:

- the transferred radiance the page computes equals Python's M_p·l (raw and CPCA) to float32
  rounding (:data:`LIT_TOL`);
- its first frame equals ``prt render``'s PNG of the same command line — raw and CPCA, with a
  rotated lighting, from a camera that is not the default one, without lights and with the sun
  of a sky split off by ``prt project`` (and of Poly Haven's real sunny sky) — under the
  viewer's bounds (1/255 mean, 4/255 99th percentile over interior pixels; with a sun, the
  shadow comparison of tests/test_viewer_lights.py: those bounds on lit and umbra, the
  penumbra band against prt render's range and noise);
- a mouse orbit moves the highlight exactly as ``prt render`` from the new camera shows it;
- the page's controls — the glossy part off, another specular colour and exponent — give the
  images ``prt render`` gives with those options.

Each comparison is shown to be able to fail: the glossy part changes the image far beyond the
bounds (``prt render --specular 0`` is the diffuse part alone), and the orbit moves it so.
"""

from __future__ import annotations

import base64
import math

import numpy as np
import pytest

from conftest import asset
from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import (P99_TOL, Page, assert_equal_images, compare, interior_mask,
                                 read_png, run, seam_ball, view_and_references, write_obj)
from test_viewer_lights import assert_lit_view_equal, shadow_regions

W, H = 160, 120
#: Not the default camera (prt's frames the bounding sphere): from the left, above.
CAMERA = dict(origin=(-2.6, 3.4, 5.2), target=(0.0, 0.6, 0.0), up=(0.0, 1.0, 0.0), fov=42.0)
CAMERA_FLAGS = ["--camera-origin", "-2.6,3.4,5.2", "--camera-target", "0,0.6,0", "--fov", "42",
                "--width", W, "--height", H]
#: The lobe of the first frame (--specular, --exponent) and the display.
LOBE = ["--specular", "0.45,0.4,0.35", "--exponent", "9"]
DISPLAY = ["--background", "sh", "--tonemap", "aces", "--exposure", "-4.5"]
#: The lighting turned so that the sun's mirror image lies on the visible side of the sphere.
ROTATE = "0,-120,0"
#: The page's M_p·l against Python's, relative to the largest |value|: both float32 products of
#: ~121 terms (float32 rounding ~1e-7 each, measured 4e-7); the bound leaves room for the
#: table's float32 rounding.
LIT_TOL = 1e-5
#: The glossy part must change the image by more than this (p99, levels) for a comparison to
#: be able to tell a page that left it out.
CHANGE_P99 = 2 * P99_TOL


@pytest.fixture(scope="module")
def gloss(tmp_path_factory):
    """The sphere on a plane, prt's sky projected with its sun split off (the default) and
    without lights (--lights 0), and a 6-band glossy bake, raw and CPCA (32 clusters × 8)."""
    from prt_cli.meshio import load_mesh

    d = tmp_path_factory.mktemp("viewer_glossy")
    v, f, n = scenes.sphere_on_plane(3, 24)
    colours = np.where(np.arange(len(v))[:, None] < 642, [0.9, 0.35, 0.25], [0.75, 0.8, 0.7])
    write_obj(d / "scene.obj", v, f, n, colours=colours)
    run("sky", "-o", d / "sky.exr", "--width", 128)
    res = run("project", d / "sky.exr", "-o", d / "sun.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    run("project", d / "sky.exr", "-o", d / "nolights.npz", "--bands", 6, "--lights", 0)
    run("bake", d / "scene.obj", "-o", d / "raw.prt.npz", "--mode", "glossy", "--bands", 6,
        "--samples", 64)
    run("bake", d / "scene.obj", "-o", d / "cpca.prt.npz", "--mode", "glossy", "--bands", 6,
        "--samples", 64, "--compress", "32:8")
    mesh = load_mesh(d / "scene.obj")
    return {"dir": d, "mesh": mesh,
            "mask": interior_mask(mesh.vertices, mesh.faces, look_at(**CAMERA), W, H)}


def view_and_render(gloss, site_server, name, transport, lighting, flags, camera_flags=None):
    """:func:`view_and_references` of the scene with ``transport`` and ``lighting``, from
    the shared camera unless ``camera_flags`` are given."""
    d = gloss["dir"]
    cam = CAMERA_FLAGS if camera_flags is None else camera_flags
    return view_and_references([d / "scene.obj", "-t", d / transport, "-l", d / lighting],
                               site_server, name, [*cam, *flags], d)


def render_png(gloss, name, transport, lighting, flags, camera_flags=None):
    d = gloss["dir"]
    out = d / f"{name}.png"
    run("render", d / "scene.obj", "-t", d / transport, "-l", d / lighting, "-o", out,
        *(CAMERA_FLAGS if camera_flags is None else camera_flags), *flags)
    return read_png(out)


def open_page(browser, site_server, name) -> Page:
    page = Page(browser, site_server.url_of(name))
    assert page.eval("window.prtError") is None, page.eval("window.prtError")
    return page


def status_line(page) -> str:
    page.page.wait_for_function(
        "() => !document.getElementById('status').textContent.includes('…')", timeout=30000)
    return page.page.locator("#status").inner_text()


def assert_glossy_changes(gloss, ref, transport, lighting, flags, mask, what):
    """The glossy part matters in this view: prt render with ks = 0 (the diffuse part alone)
    differs from ``ref`` by p99 > CHANGE_P99 levels on the interior."""
    plain = render_png(gloss, f"plain-{what}", transport, lighting,
                       [f for f in flags] + ["--specular", "0"])
    _, p99 = compare(plain, ref, mask)
    assert p99 > CHANGE_P99, f"{what}: the glossy part changes the image by p99 {p99} only"


# ------------------------------------------------------------------ the tests

@pytest.mark.parametrize("transport", ["raw", "cpca"])
def test_the_transferred_radiance_is_pythons(browser, site_server, gloss, transport):
    """M_p·l of every vertex, read back from the page's lit texture, against prt's Python."""
    from prt_cli.formats import load_lighting, load_transport
    from prt_cli.rotation import parse_rotation, rotate_coeffs
    from prt_cli.transport.cpca import reconstruct
    from prt_cli.transport.glossy import transferred
    from prt_cli.viewer.glossy import unpack_planar

    d = gloss["dir"]
    name = f"lit-{transport}"
    run("view", d / "scene.obj", "-t", d / f"{transport}.prt.npz", "-l", d / "nolights.npz",
        "-o", site_server.root / name, *CAMERA_FLAGS, *LOBE, "--rotate", ROTATE)
    page = open_page(browser, site_server, name)
    try:
        lit = page.eval("prtView.glossyLit()")
        assert page.problems() == []
    finally:
        page.close()
    t = load_transport(d / f"{transport}.prt.npz")
    a = t.arrays
    vis = (a["visibility"] if transport == "raw" else
           reconstruct(a["cpca_mean"], a["cpca_basis"], a["cpca_weights"], a["cpca_cluster"]))
    coeffs = rotate_coeffs(load_lighting(d / "nolights.npz").coeffs, parse_rotation(ROTATE))
    want = transferred(np.asarray(vis, np.float64), coeffs, 6)                # (V, 36, 3)
    raw = np.frombuffer(base64.b64decode(lit["data"]), np.float32)
    q = 9                                                     # texels per channel: ⌈36/4⌉
    got = unpack_planar(raw, lit["layout"], 4 * 3 * q).reshape(-1, 3, 4 * q)[:, :, :36]
    got = got.transpose(0, 2, 1)
    err = np.max(np.abs(got - want)) / np.max(np.abs(want))
    assert err <= LIT_TOL, f"{transport}: M·l off by {err:.2e} of its largest value"
    print(f"\n{transport}: M·l within {err:.2g} of its largest value")   # docs/viewer.md


@pytest.mark.parametrize("transport", ["raw", "cpca"])
@pytest.mark.parametrize("lighting", ["nolights", "sun"])
def test_the_first_frame_equals_prt_render(browser, site_server, gloss, transport, lighting):
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    d = gloss["dir"]
    flags = [*LOBE, *DISPLAY, "--rotate", ROTATE]
    name = f"first-{transport}-{lighting}"
    output, ref, ref1 = view_and_render(gloss, site_server, name, f"{transport}.prt.npz",
                                        f"{lighting}.npz", flags)
    assert "warning" not in output, output
    page = open_page(browser, site_server, name)
    try:
        got = page.capture()
        status = status_line(page)
        assert page.problems() == []
    finally:
        page.close()
    assert "glossy " + ("CPCA 32 clusters × 8" if transport == "cpca" else "raw transfer") in status
    assert "exponent 9" in status and "radiance pass" in status and "surface pass" in status
    assert "transport textures" in status and " MB" in status
    what = f"glossy {transport}, {lighting}"
    lights = load_lighting(d / f"{lighting}.npz").lights
    if len(lights):
        regions = shadow_regions(gloss["mesh"], lights, parse_rotation(ROTATE), CAMERA, W, H)
        assert_lit_view_equal(got, ref, ref1, gloss["mask"], regions, what)
    else:
        assert_equal_images(got, ref, gloss["mask"], what)
    assert_glossy_changes(gloss, ref, f"{transport}.prt.npz", f"{lighting}.npz", flags,
                          gloss["mask"], what)


def test_a_real_sunny_sky_equals_prt_render(browser, site_server, gloss):
    """Poly Haven's sunny sky.hdr, its sun split off by prt project's default, the lighting
    turned so that the sun's highlight is on the sphere's visible side, the map as background."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    hdr = asset("envmaps/sky.hdr")
    d = gloss["dir"]
    res = run("project", hdr, "-o", d / "real.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    lights = load_lighting(d / "real.npz").lights
    # turn the sun about +y to the azimuth of the camera's own sun above (prt's sky's, turned
    # by ROTATE): its highlight then lies where the test above has it
    from prt_cli.lights import direction_from_azimuth_elevation

    want = parse_rotation(ROTATE) @ direction_from_azimuth_elevation(40.0, 35.0)[0]
    have = lights.direction[0]
    turn = math.degrees(math.atan2(want[0], want[2]) - math.atan2(have[0], have[2]))
    rotate = f"0,{turn:.6f},0"
    flags = [*LOBE, "--background", "env", "--env", hdr, "--tonemap", "aces", "--exposure", "-1",
             "--rotate", rotate]
    _, ref, ref1 = view_and_render(gloss, site_server, "real", "raw.prt.npz", "real.npz", flags)
    page = open_page(browser, site_server, "real")
    try:
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    regions = shadow_regions(gloss["mesh"], lights, parse_rotation(rotate), CAMERA, W, H)
    assert_lit_view_equal(got, ref, ref1, gloss["mask"], regions, "glossy, real sunny sky")
    assert_glossy_changes(gloss, ref, "raw.prt.npz", "real.npz", flags, gloss["mask"], "real")


def test_an_orbit_moves_the_highlight_as_prt_render_shows(browser, site_server, gloss):
    """A mouse drag orbits the camera; the page then equals prt render from the camera the
    page reports, and its highlight (the glossy image minus the diffuse part, the checkbox
    off) has moved by far more than the bounds."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    flags = [*LOBE, *DISPLAY, "--rotate", ROTATE]
    view_and_render(gloss, site_server, "orbit", "raw.prt.npz", "sun.npz", flags)
    page = open_page(browser, site_server, "orbit")
    try:
        def highlight():
            page.eval("(s) => prtView.set(s)", {"glossy": False})
            plain = page.capture()
            page.eval("(s) => prtView.set(s)", {"glossy": True})
            shown = page.capture()
            return shown, shown[..., :3].astype(int) - plain[..., :3].astype(int)

        _, before = highlight()
        box = page.page.locator("#canvas").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.page.mouse.move(x, y)
        page.page.mouse.down()
        page.page.mouse.move(x - 45, y - 12, steps=5)
        page.page.mouse.up()
        cam = page.eval("prtView.state()")["camera"]
        got, after = highlight()
        assert page.problems() == []
    finally:
        page.close()
    assert np.linalg.norm(np.subtract(cam["origin"], CAMERA["origin"])) > 0.5, cam
    camera = dict(origin=tuple(cam["origin"]), target=tuple(cam["target"]),
                  up=tuple(cam["up"]), fov=cam["fov"])
    cam_flags = ["--camera-origin", ",".join(f"{c:.12g}" for c in cam["origin"]),
                 "--camera-target", ",".join(f"{c:.12g}" for c in cam["target"]),
                 "--camera-up", ",".join(f"{c:.12g}" for c in cam["up"]),
                 "--fov", f"{cam['fov']:.12g}", "--width", W, "--height", H]
    refs = [render_png(gloss, f"orbit-ref{seed}", "raw.prt.npz", "sun.npz",
                       [*flags, "--seed", seed], cam_flags) for seed in (0, 1)]
    mesh = gloss["mesh"]
    mask = interior_mask(mesh.vertices, mesh.faces, look_at(**camera), W, H)
    regions = shadow_regions(mesh, load_lighting(gloss["dir"] / "sun.npz").lights,
                             parse_rotation(ROTATE), camera, W, H)
    assert_lit_view_equal(got, refs[0], refs[1], mask, regions, "after an orbit")
    both = mask & gloss["mask"]
    moved = np.percentile(np.abs(after - before)[both], 99)
    assert moved > CHANGE_P99, f"the highlight moved by p99 {moved} levels only"


def test_the_controls_give_prt_renders_images(browser, site_server, gloss):
    """The glossy part switched off shows the diffuse part (prt render of that part saved on
    its own), a specular colour and exponent typed in give prt render's image with those
    options, and so does the light turned afterwards (typed angles: the transfer pass runs
    again)."""
    from prt_cli.formats import load_transport, save_transport

    d = gloss["dir"]
    g = load_transport(d / "raw.prt.npz")
    save_transport(d / "diffuse.prt.npz", g.transport, dict(g.meta, mode="shadowed"),
                   kind="diffuse")
    flags = [*DISPLAY, "--rotate", ROTATE]
    res = run("view", d / "scene.obj", "-t", d / "raw.prt.npz", "-l", d / "nolights.npz", "-o",
              site_server.root / "controls", *CAMERA_FLAGS, *flags)
    # no lobe given: prt render's defaults, said as prt render says them
    assert "default specular 0.2 (grey) and exponent 11" in res.output, res.output
    page = open_page(browser, site_server, "controls")
    try:
        state = page.eval("prtView.state()")
        assert state["specular"] == [0.2, 0.2, 0.2] and state["exponent"] == 11
        first = page.capture()
        page.page.uncheck("#glossy")
        diffuse = page.capture()
        page.page.check("#glossy")
        page.page.fill("#specular", "0.6,0.5,0.3")
        page.page.dispatch_event("#specular", "change")
        page.page.fill("#exponent", "4")
        page.page.dispatch_event("#exponent", "change")
        state = page.eval("prtView.state()")
        lobe = page.capture()
        page.page.fill("#exponent", "-3")                 # refused: the lobe stays
        page.page.dispatch_event("#exponent", "change")
        assert page.eval("prtView.state()")["exponent"] == 4
        # turning the light after the first frame: M·l again, the highlight with it
        page.page.fill("#roty", "-40")
        page.page.dispatch_event("#roty", "change")
        turned_state = page.eval("prtView.state()")
        turned = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    assert state["specular"] == [0.6, 0.5, 0.3] and state["exponent"] == 4
    mask = gloss["mask"]
    assert_equal_images(first, render_png(gloss, "c-first", "raw.prt.npz", "nolights.npz", flags),
                        mask, "controls: the defaults")
    plain = render_png(gloss, "c-diffuse", "diffuse.prt.npz", "nolights.npz", flags)
    assert_equal_images(diffuse, plain, mask, "controls: glossy part off")
    ref = render_png(gloss, "c-lobe", "raw.prt.npz", "nolights.npz",
                     [*flags, "--specular", "0.6,0.5,0.3", "--exponent", "4"])
    assert_equal_images(lobe, ref, mask, "controls: specular 0.6,0.5,0.3, exponent 4")
    assert compare(lobe, plain, mask)[1] > CHANGE_P99 and compare(lobe, first, mask)[1] > CHANGE_P99
    ref = render_png(gloss, "c-turned", "raw.prt.npz", "nolights.npz",
                     [*DISPLAY, "--rotate", turned_state["rotate"], "--specular", "0.6,0.5,0.3",
                      "--exponent", "4"])
    assert_equal_images(turned, ref, mask, "controls: the light turned")
    assert compare(turned, lobe, mask)[1] > CHANGE_P99


def test_a_textured_glossy_mesh_equals_prt_render(browser, site_server, tmp_path):
    """A glossy bake of a textured ball whose vertices are split along its UV seam: each
    corner reads the lit vector of its original vertex (its transport row) and the albedo
    of the texture per pixel, as prt render does."""
    from prt_cli.meshio import load_mesh

    seam_ball(tmp_path)
    run("sky", "-o", tmp_path / "sky.exr", "--width", 64)
    run("project", tmp_path / "sky.exr", "-o", tmp_path / "sky.npz", "--bands", 4, "--lights", 0)
    run("bake", tmp_path / "ball.obj", "-o", tmp_path / "ball.prt.npz", "--mode", "glossy",
        "--bands", 4, "--samples", 16)
    flags = ["--camera-origin", "0.5,0.8,3.2", "--camera-target", "0,0,0", "--fov", "40",
             "--width", W, "--height", H, "--exposure", "-4", "--background", "sh",
             "--specular", "0.5", "--exponent", "4", "--rotate", "0,70,0"]
    args = [tmp_path / "ball.obj", "-t", tmp_path / "ball.prt.npz", "-l", tmp_path / "sky.npz"]
    run("view", *args, "-o", site_server.root / "glossy-tex", *flags)
    run("render", *args, "-o", tmp_path / "ref.png", *flags)
    run("render", *args, "-o", tmp_path / "plain.png", *flags, "--specular", "0")
    page = open_page(browser, site_server, "glossy-tex")
    try:
        assert page.eval("prtView.header.mesh.split") is True
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    mesh = load_mesh(tmp_path / "ball.obj")
    mask = interior_mask(mesh.vertices, mesh.faces, look_at((0.5, 0.8, 3.2), (0, 0, 0),
                                                            (0, 1, 0), 40.0), W, H)
    ref = read_png(tmp_path / "ref.png")
    assert_equal_images(got, ref, mask, "textured glossy ball")
    assert compare(read_png(tmp_path / "plain.png"), ref, mask)[1] > CHANGE_P99
