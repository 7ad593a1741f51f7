"""``prt view`` with lights split off the map, in headless Chromium, against ``prt render``.

What prt render computes with lights (prt_cli/render/shading.py, conventions §7), the page must
compute too: the SH part, the lights' direct light per pixel (shadowed unless the bake is
``unshadowed``), for an interreflected transport that keeps its direct part T⁰ the lights'
bounce light c_L·(T − T⁰) (c_L their own SH, rotated with the lighting), for one that does not
the direct light only (and both say so), and the ``sh`` background showing the whole map.

The lighting comes from real pipelines: ``prt sky`` then ``prt project`` (whose default
``--lights auto`` splits the sun off), ``prt sky --lighting`` (the sun as an exact light), and a
real sunny map (``../shared/assets/envmaps/sky.hdr``, projected the same way; skipped cleanly
when the assets are absent).

**Shadows.** The page's shadow map with percentage-closer filtering and prt render's shadow
rays (16 stratified points of the cap per pixel) agree exactly wherever the cap is wholly seen
or wholly hidden, and cannot be pixel-equal inside the penumbra: a sun's penumbra here is
narrower than a pixel, so a pixel straddling it takes any value between lit and umbra depending
on where each method puts the edge (the shadow map's texel, its offset and depth bias move
it by a fraction of a pixel), and prt render's own value there is noisy. So:

- the **penumbra band** is found by an independent ray-traced reference written here
  (test_viewer_browser's ``sun_reference``: Embree rays from every primary hit to 16 × 16
  points of each cap): pixels whose visibility is strictly between 0 and 1, grown by one pixel;
- everywhere else on the interior — **lit and umbra** — test_viewer_browser's bounds hold
  (1/255 mean, 4/255 at the 99th percentile: measured 0.003–0.03 and 0–1, docs/viewer.md),
  and the test checks that there is an umbra to compare;
- inside the band, (a) every viewer pixel lies within the range prt render has in the pixel's
  3 × 3 neighbourhood, ± P99_TOL (the edge is at most a pixel off), and (b) the mean
  difference is at most :data:`PENUMBRA_MEAN_TOL` plus prt render's own noise there, measured
  in the same test as the mean difference between two renders with different seeds (by the
  triangle inequality, |viewer − render| ≤ |viewer − converged| + |converged − render|, and
  the second is below the seed-to-seed difference);
- the **shadow terminator** is kept out of (a) — not of (b): pixels whose triangle faces away
  from a light while the interpolated normal faces it (n_g·ω < 0 < n·ω, grown by a pixel),
  where prt render's rays leave the flat facet and hit its neighbours (the shadow-terminator
  problem of smooth normals on a tessellated surface; Hanika, "Hacking the shadow terminator",
  Ray Tracing Gems II, 2021) while the shadow map's bias keeps the facet lit, so the two
  disagree by design over several pixels of a curved surface lit at grazing incidence (the
  knot of the README screenshot, at n·ω < 0.12).
"""

from __future__ import annotations

import os
from pathlib import Path

from typing import NamedTuple

import numpy as np
import pytest

from conftest import asset
from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import (CAMERA, CAMERA_FLAGS, H, P99_TOL, W, Page, assert_equal_images,
                                 compare, first_frame, interior_mask, read_png, run, sun_reference,
                                 view_and_references, write_obj)

#: Mean difference (8-bit levels) allowed inside the penumbra band between the page and a
#: converged ray-traced penumbra. The page's shadow edge may lie a fraction of a pixel off the
#: rays' (the shadow map's texels, its depth bias of 1.5 texels), and a pixel straddling a
#: sun's sub-pixel penumbra takes any value between lit and umbra: measured 0.5–1.0 levels
#: against prt render with 1024 light samples in the seven cases below (1.2–2.3 before the
#: shadow lookup was offset towards the light instead of along the normal); 1.5 leaves room.
#: The test compares with prt render's default 16 samples and adds their noise (measured
#: 0.75–2.3, seeds 0 and 1).
PENUMBRA_MEAN_TOL = 1.5
#: The ray-traced visibility is "partial" strictly between these (16 × 16 cap points: one
#: point is 0.4 %).
VIS_LO, VIS_HI = 0.001, 0.999
#: A case must show this many interior pixels in the umbra, or it would not test shadows.
MIN_UMBRA = 100
#: Turntable of the drag test: frames, and the drag in pixels that turns the light by one
#: frame's angle (360° / frames at the page's 0.5° per pixel).
TURNTABLE_FRAMES = 12
DRAG_PIXELS = 60


def grow(m: np.ndarray, steps: int = 1) -> np.ndarray:
    """``m`` dilated by ``steps`` pixels (4-neighbourhood)."""
    g = m.copy()
    for _ in range(steps):
        h = g.copy()
        h[1:] |= g[:-1]
        h[:-1] |= g[1:]
        h[:, 1:] |= g[:, :-1]
        h[:, :-1] |= g[:, 1:]
        g = h
    return g


class Regions(NamedTuple):
    """Where the shadow comparison differs (module docstring), each (height, width) bool."""
    band: np.ndarray          # penumbra: partly visible, grown by a pixel
    umbra: np.ndarray         # a light wholly hidden, outside the band
    terminator: np.ndarray    # n_g·ω < 0 < n·ω for a light, grown by a pixel


def shadow_regions(mesh, lights, rotation, camera=CAMERA, width=W, height=H) -> Regions:
    """The :class:`Regions` of ``lights`` turned by ``rotation``, from the ray-traced
    visibility of every light and a hit buffer of the camera (``camera``: look_at's
    keywords)."""
    from prt_cli.lights import Lights
    from prt_cli.raycast import RayCaster

    partial = np.zeros((height, width), bool)
    hidden = np.zeros((height, width), bool)
    cam = look_at(**camera)
    for k in range(len(lights)):
        one = Lights(lights.direction[k:k + 1], lights.radiance[k:k + 1],
                     lights.solid_angle[k:k + 1])
        _, vis = sun_reference(mesh, cam, one, rotation, width, height)
        partial |= (vis > VIS_LO) & (vis < VIS_HI)
        hidden |= vis <= VIS_LO
    band = grow(partial)

    dirs = cam.row_dirs(width, height, 0, height)
    origins = np.broadcast_to(cam.origin, dirs.shape).copy()     # float64: exact far away
    with RayCaster(mesh.vertices, mesh.faces, threads=1) as rc:
        h = rc.intersect(origins, dirs)
    hit = np.flatnonzero(h.prim >= 0)
    tri = mesh.vertices[mesh.faces[h.prim[hit]]]
    geometric = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    w = np.stack([1 - h.u[hit] - h.v[hit], h.u[hit], h.v[hit]], 1)
    shading = np.einsum("kc,kcd->kd", w, mesh.normals[mesh.faces[h.prim[hit]]])
    world = lights.direction @ np.asarray(rotation).T                    # (L, 3)
    flat = np.zeros(height * width, bool)
    flat[hit] = ((geometric @ world.T < 0) & (shading @ world.T > 0)).any(axis=1)
    return Regions(band, hidden & ~band, grow(flat.reshape(height, width)))


def neighbourhood_range(img: np.ndarray, radius: int = 1):
    """(min, max) of each pixel's (2·radius + 1)² neighbourhood, (H, W, 3) int."""
    r = radius
    a = np.pad(img[..., :3].astype(int), ((r, r), (r, r), (0, 0)), mode="edge")
    stack = np.stack([a[r + dy:r + dy + img.shape[0], r + dx:r + dx + img.shape[1]]
                      for dy in range(-r, r + 1) for dx in range(-r, r + 1)])
    return stack.min(axis=0), stack.max(axis=0)


def assert_lit_view_equal(got, ref, ref_other_seed, mask, regions: Regions, what,
                          shadows=True, edge_pixels=1):
    """The comparison of the module docstring; returns its figures for the failure messages.
    ``edge_pixels``: how far the page's shadow edge may lie from the rays' in check (a)."""
    band, umbra = regions.band, regions.umbra
    if not shadows:                       # nothing is shadowed: the whole interior is exact
        out = {"all": assert_equal_images(got, ref, mask, what)}
        print(f"\n{what}: all {out['all']}")
        return out
    assert (mask & umbra).sum() >= MIN_UMBRA, (
        f"{what}: only {(mask & umbra).sum()} umbra pixels in view: the case tests no shadow")
    out = {"lit+umbra": assert_equal_images(got, ref, mask & ~band, f"{what}, lit and umbra"),
           "umbra": compare(got, ref, mask & umbra)}
    assert out["umbra"][0] <= 1.0, f"{what}: umbra mean {out['umbra'][0]:.2f} levels"
    inside = mask & band
    if inside.any():
        lo, hi = neighbourhood_range(ref, edge_pixels)
        g = got[..., :3].astype(int)
        off = ((g < lo - P99_TOL) | (g > hi + P99_TOL)).any(axis=2) & inside
        off &= ~regions.terminator
        assert not off.any(), (f"{what}: {off.sum()} penumbra pixels outside prt render's "
                               f"range within {edge_pixels} pixel(s)")
        mean = compare(got, ref, inside)[0]
        noise = compare(ref_other_seed, ref, inside)[0]
        assert mean <= PENUMBRA_MEAN_TOL + noise, (
            f"{what}: penumbra band mean {mean:.2f} levels > {PENUMBRA_MEAN_TOL} + prt render's "
            f"own seed-to-seed {noise:.2f}")
        out["band"] = (mean, noise, int(inside.sum()))
        out["terminator"] = int((inside & regions.terminator).sum())
    # the figures (pytest -s shows them; docs/viewer.md quotes them)
    print(f"\n{what}: " + "; ".join(f"{k} {v}" for k, v in out.items()))
    return out


# ------------------------------------------------------------------ the scene

@pytest.fixture(scope="module")
def lit(tmp_path_factory):
    """The sphere on a plane (coloured, and grey for a mono interreflected transport), prt's
    sky with its sun split off by ``prt project`` (default) and by ``prt sky --lighting``, and
    unshadowed / shadowed / interreflected transports (the last also stripped of its direct
    part, as a file baked before prt kept it)."""
    from prt_cli.formats import load_lighting, load_transport, save_transport
    from prt_cli.meshio import load_mesh

    d = tmp_path_factory.mktemp("viewer_lights")
    v, f, n = scenes.sphere_on_plane(3, 24)
    colours = np.where(np.arange(len(v))[:, None] < 642, [0.9, 0.35, 0.25], [0.75, 0.8, 0.7])
    write_obj(d / "scene.obj", v, f, n, colours=colours)
    write_obj(d / "grey.obj", v, f, n)
    run("sky", "-o", d / "sky.exr", "--width", 128, "--lighting", d / "exact.npz", "--bands", 6)
    res = run("project", d / "sky.exr", "-o", d / "sky.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    common = ["--bands", 6, "--samples", 64, "--bounces", 1]
    for mode in ("unshadowed", "shadowed", "interreflected"):
        run("bake", d / "scene.obj", "-o", d / f"{mode}.prt.npz", "--mode", mode, *common)
    run("bake", d / "grey.obj", "-o", d / "grey.prt.npz", "--mode", "interreflected", *common)
    inter = load_transport(d / "interreflected.prt.npz")
    assert inter.per_channel and "direct" in inter.arrays
    assert not load_transport(d / "grey.prt.npz").per_channel
    save_transport(d / "old.prt.npz", inter.transport, dict(inter.meta))      # no `direct`
    assert len(load_lighting(d / "sky.npz").lights) == 1
    mesh = load_mesh(d / "scene.obj")
    return {"dir": d, "mesh": mesh,
            "mask": interior_mask(mesh.vertices, mesh.faces, look_at(**CAMERA), W, H)}


def view_and_render(lit, site_server, name, mesh, transport, lighting, flags,
                    render_extra=()):
    """:func:`view_and_references` of this file's scene, from its camera."""
    return view_and_references([mesh, "-t", transport, "-l", lighting], site_server, name,
                               [*CAMERA_FLAGS, *flags], lit["dir"], render_extra)


# ------------------------------------------------------------------ the tests

CASES = {
    # name: (mesh, transport, lighting, rotate, background, tone map, exposure)
    "shadowed-env": ("scene.obj", "shadowed.prt.npz", "sky.npz", "0,120,0", "env", "aces",
                     -4.5),
    "inter-rgb-sh": ("scene.obj", "interreflected.prt.npz", "sky.npz", "-10,140,5", "sh",
                     "reinhard", -4.0),
    "inter-mono-exact": ("grey.obj", "grey.prt.npz", "exact.npz", "0,100,0",
                         "color:0.2,0.3,0.4", "clamp", -5.0),
    "unshadowed": ("scene.obj", "unshadowed.prt.npz", "sky.npz", "0,120,0", "sh", "aces",
                   -4.5),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_first_frame_with_lights_equals_prt_render(browser, site_server, lit, case):
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    mesh, transport, lighting, rotate, background, tonemap, ev = CASES[case]
    d = lit["dir"]
    flags = ["--rotate", rotate, "--background", background, "--tonemap", tonemap,
             "--exposure", ev]
    if background == "env":
        flags += ["--env", d / "sky.exr"]
    output, ref, ref1 = view_and_render(lit, site_server, case, d / mesh, d / transport,
                                        d / lighting, flags)
    assert "warning" not in output, output
    got, status = first_frame(browser, site_server, case)
    assert "bounce light is left out" not in status
    lights = load_lighting(d / lighting).lights
    regions = shadow_regions(lit["mesh"], lights, parse_rotation(rotate))
    unshadowed = transport.startswith("unshadowed")
    if unshadowed:     # prt render does not shadow an unshadowed bake's lights: nor may the page
        assert (lit["mask"] & regions.umbra).sum() >= MIN_UMBRA, "no shadow that could be wrongly drawn"
    assert_lit_view_equal(got, ref, ref1, lit["mask"], regions, case,
                          shadows=not unshadowed)


def test_the_bounce_light_of_the_lights_is_what_prt_render_adds(browser, site_server, lit):
    """An interreflected transport with and without its direct part: prt render's images
    differ by the lights' bounce light (so the comparison can fail), the page equals each,
    and both say when it is left out."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    d = lit["dir"]
    flags = ["--rotate", "0,120,0", "--background", "color:0.1,0.1,0.1", "--tonemap", "aces",
             "--exposure", "-4.5"]
    refs = {}
    for name in ("interreflected", "old"):
        output, ref, ref1 = view_and_render(lit, site_server, f"bounce-{name}", d / "scene.obj",
                                            d / f"{name}.prt.npz", d / "sky.npz", flags)
        got, status = first_frame(browser, site_server, f"bounce-{name}")
        left_out = name == "old"
        assert ("keeps no direct part" in output) is left_out, output
        assert ("the lights' bounce light is left out" in status) is left_out, status
        regions = shadow_regions(lit["mesh"], load_lighting(d / "sky.npz").lights,
                                     parse_rotation("0,120,0"))
        assert_lit_view_equal(got, ref, ref1, lit["mask"], regions, f"bounce: {name}")
        refs[name] = ref
    # the bounce light matters here (under the sphere, lit by the sunny ground): the two
    # references differ far beyond the bounds the page is held to (measured p99 26 levels),
    # so a page that left it out, or added it to the file without T⁰, fails above
    _, p99 = compare(refs["interreflected"], refs["old"], lit["mask"])
    assert p99 > 2 * P99_TOL, f"the lights' bounce light changes the image by p99 {p99} only"


@pytest.mark.parametrize("transport,rotate", [("shadowed.prt.npz", "0,200,0"),
                                              ("interreflected.prt.npz", "20,240,0")])
def test_a_real_sunny_map_equals_prt_render(browser, site_server, lit, transport, rotate):
    """Poly Haven's sunny sky.hdr, its sun split off by prt project's default, the map itself
    as the background (rotated with the lighting)."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    hdr = asset("envmaps/sky.hdr")
    d = lit["dir"]
    if not (d / "real.npz").exists():
        res = run("project", hdr, "-o", d / "real.npz", "--bands", 6)
        assert "1 split off the map" in res.output, res.output
    name = f"real-{transport.split('.')[0]}"
    flags = ["--rotate", rotate, "--background", "env", "--env", hdr, "--tonemap", "aces",
             "--exposure", "-1"]
    _, ref, ref1 = view_and_render(lit, site_server, name, d / "scene.obj", d / transport,
                                   d / "real.npz", flags)
    got, _ = first_frame(browser, site_server, name)
    regions = shadow_regions(lit["mesh"], load_lighting(d / "real.npz").lights,
                                 parse_rotation(rotate))
    assert_lit_view_equal(got, ref, ref1, lit["mask"], regions, name)


def test_a_drag_turns_the_lights_like_a_prt_render_turntable(browser, site_server, lit):
    """A shift-drag of DRAG_PIXELS to the right turns the lighting — SH part, the lights'
    bounce light and their shadows — about +y by one turntable frame's angle: the page then
    equals frame 1 of ``prt render --frames TURNTABLE_FRAMES`` from the same --rotate."""
    from prt_cli.formats import load_lighting
    from prt_cli.render.frames import turntable_rotations
    from prt_cli.rotation import parse_rotation

    d = lit["dir"]
    r0 = "0,130,0"
    flags = ["--rotate", r0, "--background", "sh", "--tonemap", "aces", "--exposure", "-4.5"]
    inputs = [d / "scene.obj", "-t", d / "interreflected.prt.npz", "-l", d / "sky.npz"]
    run("view", *inputs, "-o", site_server.root / "turntable", *CAMERA_FLAGS, *flags)
    refs = []
    for seed in (0, 1):
        run("render", *inputs, "-o", d / f"tt{seed}.png", *CAMERA_FLAGS, *flags, "--seed", seed,
            "--frames", TURNTABLE_FRAMES)
        refs.append(read_png(d / f"tt{seed}_0001.png"))
    page = Page(browser, site_server.url_of("turntable"))
    try:
        per_pixel = page.eval("prtView.degreesPerPixel")
        assert DRAG_PIXELS * per_pixel == pytest.approx(360.0 / TURNTABLE_FRAMES)
        before = page.capture()
        box = page.page.locator("#canvas").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.page.keyboard.down("Shift")
        page.page.mouse.move(x, y)
        page.page.mouse.down()
        page.page.mouse.move(x + DRAG_PIXELS, y, steps=6)
        page.page.mouse.up()
        page.page.keyboard.up("Shift")
        state = page.eval("prtView.state()")
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    frame1 = turntable_rotations(TURNTABLE_FRAMES, "y", parse_rotation(r0))[1]
    np.testing.assert_allclose(np.array(state["rotation"]).reshape(3, 3), frame1, atol=1e-9)
    assert np.abs(got.astype(int) - before.astype(int)).mean() > 2.0, "the image did not change"
    regions = shadow_regions(lit["mesh"], load_lighting(d / "sky.npz").lights, frame1)
    assert_lit_view_equal(got, refs[0], refs[1], lit["mask"], regions,
                          f"after a {DRAG_PIXELS}-pixel drag")


#: The README's screenshot (docs/viewer.png): the demo's scene, camera and display flags
#: (Makefile: CAMERA, RENDER_FLAGS), the sky turned by 30° so the sun's shadow falls across
#: the plane, at a README-sized canvas.
SHOT_W, SHOT_H = 640, 400
SHOT_CAMERA = dict(origin=(0.0, 1.9, 6.8), target=(0.0, 0.45, 0.0), up=(0.0, 1.0, 0.0),
                   fov=52.0)
SHOT_FLAGS = ["--camera-origin", "0,1.9,6.8", "--camera-target", "0,0.45,0", "--fov", "52",
              "--width", SHOT_W, "--height", SHOT_H, "--background", "env", "--exposure",
              "-5.5", "--tonemap", "aces", "--rotate", "0,-30,0"]
#: How far (pixels) the page's shadow edge may lie from the rays' in the README case: there
#: the ground is seen at a grazing angle, where the shadow map's constant depth bias (1.5 texels
#: of the scene's 8.8-unit depth range: 0.006 units) lets the sun in under a blocker that close
#: to the ground — ~0.011 units along the ground at the sun's 30°, about a pixel there — on top
#: of the pixel the edge may be off anyway. Measured: one pixel (of ~2,900 in the band) beyond
#: the 1-pixel rule, at a sub-pixel gap of light where the knot meets the plane.
README_EDGE_PIXELS = 2
#: Set to a path (``docs/viewer.png``) to write the screenshot there as well.
SCREENSHOT_ENV = "PRT_VIEWER_SCREENSHOT"


def test_the_readme_screenshot_is_the_demo_in_the_viewer_equal_to_prt_render(
        browser, site_server, tmp_path):
    """The demo pipeline (prt sky; prt project, which splits the sun off; interreflected and
    shadowed bakes of the knot on a plane) in the viewer: the page loads cleanly, its first
    frame equals prt render's under the bounds above, and a screenshot of the page — canvas,
    menus and status line — is written (to $PRT_VIEWER_SCREENSHOT too, for the README:
    ``PRT_VIEWER_SCREENSHOT=docs/viewer.png pytest tests/test_viewer_lights.py -k readme``)."""
    from prt_cli.formats import load_lighting
    from prt_cli.meshio import load_mesh
    from prt_cli.rotation import parse_rotation

    d = tmp_path
    v, f, n = scenes.knot_on_plane()
    write_obj(d / "knot.obj", v, f, n)
    run("sky", "-o", d / "sky.exr", "--width", 256, "--sun-elevation", 30, "--sun-azimuth", 150)
    res = run("project", d / "sky.exr", "-o", d / "sky.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    for mode in ("interreflected", "shadowed"):
        run("bake", d / "knot.obj", "-o", d / f"{mode}.prt.npz", "--mode", mode, "--bands", 6,
            "--samples", 64, "--bounces", 1)
    flags = [*SHOT_FLAGS, "--env", d / "sky.exr"]
    inputs = [d / "knot.obj", "-t", d / "interreflected.prt.npz", "-l", d / "sky.npz"]
    res = run("view", *inputs, "-t", d / "shadowed.prt.npz", "-o", site_server.root / "readme",
              *flags)
    assert "warning" not in res.output, res.output
    refs = []
    for seed in (0, 1):
        run("render", *inputs, "-o", d / f"ref{seed}.png", *flags, "--seed", seed)
        refs.append(read_png(d / f"ref{seed}.png"))

    page = Page(browser, site_server.url_of("readme"))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        got = page.capture()
        shot = d / "viewer.png"
        page.page.locator("main").screenshot(path=str(shot))
        assert page.problems() == []
    finally:
        page.close()
    mesh = load_mesh(d / "knot.obj")
    mask = interior_mask(mesh.vertices, mesh.faces, look_at(**SHOT_CAMERA), SHOT_W, SHOT_H)
    regions = shadow_regions(mesh, load_lighting(d / "sky.npz").lights,
                                 parse_rotation("0,-30,0"), SHOT_CAMERA, SHOT_W, SHOT_H)
    assert_lit_view_equal(got, refs[0], refs[1], mask, regions, "README screenshot",
                          edge_pixels=README_EDGE_PIXELS)
    image = read_png(shot)
    assert image.shape[0] >= SHOT_H and image.shape[1] >= SHOT_W      # the canvas and the menus
    target = os.environ.get(SCREENSHOT_ENV)
    if target:
        Path(target).parent.mkdir(parents=True, exist_ok=True)
        Path(target).write_bytes(shot.read_bytes())


def test_a_glossy_transports_diffuse_part_with_the_lights(browser, site_server, lit):
    """A glossy bake with its glossy part switched off (the page's checkbox): the page draws
    its diffuse part — with the lights' shadowed direct light — and says so in its status
    line; the image equals prt render's of that diffuse part saved on its own (a shadowed
    transport), so the glossy members are left out, not mixed in. (The glossy part itself:
    tests/test_viewer_glossy.py.)"""
    from prt_cli.formats import load_lighting, load_transport, save_transport
    from prt_cli.rotation import parse_rotation

    d = lit["dir"]
    run("bake", d / "scene.obj", "-o", d / "glossy.prt.npz", "--mode", "glossy", "--bands", 6,
        "--samples", 64)
    g = load_transport(d / "glossy.prt.npz")
    assert g.kind == "glossy" and set(g.arrays) - {"transport"}
    save_transport(d / "glossy-diffuse.prt.npz", g.transport, dict(g.meta, mode="shadowed"),
                   kind="diffuse")
    flags = ["--rotate", "0,120,0", "--background", "sh", "--tonemap", "aces", "--exposure",
             "-4.5"]
    run("view", d / "scene.obj", "-t", d / "glossy.prt.npz", "-l", d / "sky.npz", "-o",
        site_server.root / "glossy", *CAMERA_FLAGS, *flags)
    refs = []
    for seed in (0, 1):
        out = d / f"glossy-{seed}.png"
        run("render", d / "scene.obj", "-t", d / "glossy-diffuse.prt.npz", "-l", d / "sky.npz",
            "-o", out, *CAMERA_FLAGS, *flags, "--seed", seed)
        refs.append(read_png(out))
    page = Page(browser, site_server.url_of("glossy"))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        page.page.uncheck("#glossy")
        got = page.capture()
        page.page.wait_for_function("document.getElementById('status').textContent"
                                    ".includes('glossy part off')", timeout=30000)
        status = page.page.locator("#status").inner_text()
        assert page.problems() == []
    finally:
        page.close()
    assert "glossy part off (diffuse part shown)" in status, status
    regions = shadow_regions(lit["mesh"], load_lighting(d / "sky.npz").lights,
                             parse_rotation("0,120,0"))
    assert_lit_view_equal(got, refs[0], refs[1], lit["mask"], regions, "glossy: diffuse part")


#: The sunlit room of tests/mc_reference.py (the sun of sky.hdr falls through its window onto
#: its floor, and much of what the camera sees is the sun's bounce light), seen from inside.
ROOM_CAMERA = dict(origin=(1.8, 2.1, 1.4), target=(-0.8, 0.2, -0.8), up=(0.0, 1.0, 0.0),
                   fov=80.0)
ROOM_FLAGS = ["--camera-origin", "1.8,2.1,1.4", "--camera-target", "-0.8,0.2,-0.8", "--fov",
              "80", "--width", W, "--height", H, "--background", "color:0.1,0.1,0.1",
              "--tonemap", "aces", "--exposure", "-2"]


@pytest.mark.parametrize("colour", [False, True])
def test_the_lights_bounce_light_at_more_bands_equals_prt_render(browser, site_server,
                                                                   tmp_path, colour):
    """An interreflected bake with ``--light-bands 16`` keeps the indirect part at 16 bands
    (``lights_indirect``: mono for a grey room, per channel for a coloured one), and the sun
    of Poly Haven's sky.hdr — split off by prt project's default — sends its bounce light
    through it instead of through the transport's 6-band T − T⁰: the page equals prt render's
    image of that file, and prt render's images of the file with and without the member
    differ beyond the bounds (measured p99 11 levels grey, 6 coloured; a page that read
    T − T⁰ instead was measured mean 4.7 and 2.0 levels off, p99 15 and 8)."""
    from mc_reference import sunlit_room
    from prt_cli.formats import load_lighting, load_transport, save_transport
    from prt_cli.meshio import load_mesh

    d = tmp_path
    hdr = asset("envmaps/sky.hdr")
    res = run("project", hdr, "-o", d / "real.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    room, _, _ = sunlit_room()
    colours = None
    if colour:       # a warm floor, cool walls: coloured bounce light (a per-channel bake)
        floor = room.normals[:, 1] > 0.9
        colours = np.where(floor[:, None], [0.9, 0.75, 0.6], [0.7, 0.75, 0.85])
    write_obj(d / "room.obj", room.vertices, room.faces, room.normals, colours=colours)
    run("bake", d / "room.obj", "-o", d / "room.prt.npz", "--mode", "interreflected", "--bands",
        6, "--samples", 64, "--bounces", 1, "--light-bands", 16)
    t = load_transport(d / "room.prt.npz")
    ind = t.arrays["lights_indirect"]
    assert ind.shape[1] == 256 and t.per_channel is colour and (ind.ndim == 3) is colour
    save_transport(d / "plain.prt.npz", t.transport, dict(t.meta), kind=t.kind,
                   arrays={"direct": t.arrays["direct"]})      # the same, bounce via T − T⁰
    inputs = [d / "room.obj", "-t", d / "room.prt.npz", "-l", d / "real.npz"]
    res = run("view", *inputs, "-o", site_server.root / f"room-{colour}", *ROOM_FLAGS)
    assert "warning" not in res.output, res.output
    refs = []
    for seed in (0, 1):
        run("render", *inputs, "-o", d / f"ref{seed}.png", *ROOM_FLAGS, "--seed", seed)
        refs.append(read_png(d / f"ref{seed}.png"))
    got, status = first_frame(browser, site_server, f"room-{colour}")
    assert "bounce light at 16 bands" in status, status
    mesh = load_mesh(d / "room.obj")
    mask = interior_mask(mesh.vertices, mesh.faces, look_at(**ROOM_CAMERA), W, H)
    regions = shadow_regions(mesh, load_lighting(d / "real.npz").lights, np.eye(3),
                             ROOM_CAMERA)
    assert_lit_view_equal(got, refs[0], refs[1], mask, regions,
                          f"light bands 16, {'coloured' if colour else 'grey'} room")
    run("render", d / "room.obj", "-t", d / "plain.prt.npz", "-l", d / "real.npz", "-o",
        d / "plain.png", *ROOM_FLAGS)
    _, p99 = compare(refs[0], read_png(d / "plain.png"), mask)
    print(f"\nlight bands 16 vs T − T⁰: p99 {p99}")
    assert p99 > P99_TOL, f"the 16-band bounce light changes the image by p99 {p99} only"
