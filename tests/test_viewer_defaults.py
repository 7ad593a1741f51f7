"""prt view's defaults in a real browser (headless Chromium): each lighting shows the map it was
projected from, the SH background draws the lights as discs as prt render does, the first
view's automatic exposure is prt render's, and a page opened from disk says how to serve it.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import (Page, assert_equal_images, interior_mask, read_png, run,
                                 write_obj)

W, H = 128, 96
CAMERA = ["--camera-origin", "1.8,2.6,6.2", "--camera-target", "0,0.8,0", "--fov", "45",
          "--width", str(W), "--height", str(H)]


@pytest.fixture(scope="module")
def two_skies(tmp_path_factory):
    """A sphere on a plane, two skies (the sun on either side) projected into two lightings,
    each recording its own map, and a shadowed transport."""
    d = tmp_path_factory.mktemp("two_skies")
    v, f, n = scenes.sphere_on_plane(3, 24)
    write_obj(d / "scene.obj", v, f, n)
    for name, azimuth in (("east", 60), ("west", -120)):
        run("sky", "-o", d / f"{name}.exr", "--width", 64, "--sun-azimuth", azimuth,
            "--sun-elevation", 25)
        run("project", d / f"{name}.exr", "-o", d / f"{name}.npz", "--bands", 4, "-q")
    run("bake", d / "scene.obj", "-o", d / "t.prt.npz", "--bands", 4, "--samples", 32, "-q")
    from prt_cli.meshio import load_mesh

    mesh = load_mesh(d / "scene.obj")
    mask = interior_mask(mesh.vertices, mesh.faces,
                         look_at((1.8, 2.6, 6.2), (0, 0.8, 0), fov=45.0), W, H)
    return d, mask


def _render(d, tmp_path, light, *flags):
    out = tmp_path / f"{light}.png"
    run("render", d / "scene.obj", "-t", d / "t.prt.npz", "-l", d / f"{light}.npz", "-o", out,
        *CAMERA, *flags)
    return read_png(out)


def test_each_lighting_keeps_its_own_map_as_the_background(browser, site_server, two_skies,
                                                          tmp_path):
    d, mask = two_skies
    r = run("view", d / "scene.obj", "-t", d / "t.prt.npz", "-l", d / "east.npz", "-l",
            d / "west.npz", "-o", site_server.root / "skies", *CAMERA)
    ev = re.search(r"exposure auto: ([-+][\d.]+) EV", r.output).group(1)
    page = Page(browser, site_server.url_of("skies"))
    try:
        assert page.eval("window.prtError") is None
        header = page.eval("prtView.header")
        assert [lt["env"]["name"] for lt in header["lightings"]] == ["east.exr", "west.exr"]
        assert header["env"] is None and header["view"]["background"]["kind"] == "env"
        # the first view's exposure is prt render's own automatic one
        assert header["view"]["exposure"] == pytest.approx(float(ev))
        first = page.capture()
        assert_equal_images(first, _render(d, tmp_path, "east"), mask, "east, auto exposure")
        page.page.select_option("#lighting", "1")
        second = page.capture()
        assert_equal_images(second, _render(d, tmp_path, "west", "--exposure", ev), mask,
                            "west, the same exposure")
        assert page.problems() == []
    finally:
        page.close()


def test_the_sh_background_draws_the_sun_as_its_disc_like_prt_render(browser, site_server,
                                                                     two_skies, tmp_path):
    """Looking at the sun: the viewer's SH background is the map's SH without its sun, plus
    the sun's disc — never the sun's own SH, whose ringing would cover the sky."""
    d, _ = two_skies
    from prt_cli.formats import load_lighting

    lit = load_lighting(d / "east.npz")
    sun = lit.lights.direction[0]
    # from high above the scene, looking up at the sun: only the sky in the frame
    eye = np.array([0.0, 20.0, 0.0])
    flags = ["--camera-origin", "0,20,0", "--camera-target",
             ",".join(f"{c:.6f}" for c in eye + sun),
             "--fov", "30", "--width", str(W), "--height", str(H), "--background", "sh",
             "--exposure", "-8"]
    run("view", d / "scene.obj", "-t", d / "t.prt.npz", "-l", d / "east.npz", "-o",
        site_server.root / "sun", *flags)
    out = tmp_path / "sun.png"
    run("render", d / "scene.obj", "-t", d / "t.prt.npz", "-l", d / "east.npz", "-o", out,
        *flags)
    ref = read_png(out)
    page = Page(browser, site_server.url_of("sun"))
    try:
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    disc = ref[..., :3].max(axis=2) == 255
    assert 0 < disc.sum() < 0.1 * disc.size            # the disc is there, and small
    np.testing.assert_array_equal(got[..., :3].max(axis=2) == 255, disc)
    assert_equal_images(got, ref, ~disc, "the SH background around the sun")


def test_a_page_opened_from_disk_says_how_to_serve_it(browser, two_skies, tmp_path):
    d, _ = two_skies
    run("view", d / "scene.obj", "-t", d / "t.prt.npz", "-l", d / "east.npz", "-o",
        tmp_path / "site", "--width", 32, "--height", 24)
    page = browser.new_page()
    try:
        page.goto((tmp_path / "site" / "index.html").as_uri())
        page.wait_for_function("window.prtError", timeout=10000)
        message = page.evaluate("window.prtError")
        assert "served over HTTP" in message and "--serve" in message
        assert page.is_visible("#error") and not page.is_visible("#loading")
        assert "served over HTTP" in page.inner_text("#error")
    finally:
        page.close()
