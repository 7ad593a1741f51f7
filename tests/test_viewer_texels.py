"""``prt view`` of per-texel transports (conventions §11) in headless Chromium, against ``prt
render`` of the same command line.

The page reads a per-texel file as prt_cli/render/texel.py does: per lighting change every
row's Σ l·T (the radiance pass over the rows; for an interreflected file with the split-off
lights' bounce light through T − T⁰), per fragment the four texels around its atlas UV through
the texel → row map, bilinearly (prt_cli.atlas.bilinear_taps' rule, renormalised where a tap
reads nothing), times the albedo; for ``glossy-texel`` the rows' lit vectors M_p·l mixed the
same way and dotted with the lobe; two-sided backs through the same atlas. So its first frame
must be prt render's image under the viewer's bounds (1/255 mean, 4/255 99th percentile over
the interior; with a sun, tests/test_viewer_lights.py's penumbra rule).

The scene is the case per-texel transport is for: a blob over a ground of 2 triangles, whose
shadow a per-vertex bake cannot hold (its 4 ground vertices see the whole sky) — so each
comparison can fail: a page that drew the per-vertex transport, or read the atlas upside
down, would miss the shadow by far more than the bounds.
"""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import (P99_TOL, Page, assert_equal_images, compare, first_frame,
                                 interior_mask, read_png, run, view_and_references, write_obj)
from test_viewer_lights import MIN_UMBRA, assert_lit_view_equal, shadow_regions

W, H = 160, 120
CAMERA = dict(origin=(1.2, 2.9, 6.0), target=(0.0, 0.7, 0.0), up=(0.0, 1.0, 0.0), fov=45.0)
CAMERA_FLAGS = ["--camera-origin", "1.2,2.9,6.0", "--camera-target", "0,0.7,0", "--fov", "45",
                "--width", W, "--height", H]
DISPLAY = ["--background", "color:0.2,0.3,0.4", "--tonemap", "aces", "--exposure", "-4.5"]
#: The sky turned so that the sun's shadow of the blob falls on the ground in view.
ROTATE = "0,200,0"
ATLAS = 128


@pytest.fixture(scope="module")
def texels(tmp_path_factory):
    """The blob over a 2-triangle ground (grey, and coloured for a per-channel bounce), prt's
    sky with its sun split off and without lights, per-texel bakes of a 128² atlas (xatlas:
    the scene has no UVs) — shadowed, interreflected per channel, glossy — and a per-vertex
    shadowed bake of the same mesh."""
    d = tmp_path_factory.mktemp("viewer_texels")
    v, f, n = scenes.blob(3)
    v, f, n = scenes.merge((v * 0.8 + [0.0, 1.3, 0.0], f, n), scenes.plane_part(2, 6.0, 0.0))
    assert len(f) == 1280 + 2
    write_obj(d / "scene.obj", v, f, n)
    colours = np.where(np.arange(len(v))[:, None] < len(v) - 4, [0.85, 0.4, 0.3],
                       [0.7, 0.75, 0.8])
    write_obj(d / "colour.obj", v, f, n, colours=colours)
    run("sky", "-o", d / "sky.exr", "--width", 128, "--sun-elevation", 40)
    res = run("project", d / "sky.exr", "-o", d / "sky.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    run("project", d / "sky.exr", "-o", d / "nolights.npz", "--bands", 6, "--lights", 0)
    common = ["--bands", 6, "--samples", 64, "--texels", ATLAS]
    run("bake", d / "scene.obj", "-o", d / "shadowed.prt.npz", "--mode", "shadowed", *common)
    run("bake", d / "colour.obj", "-o", d / "inter.prt.npz", "--mode", "interreflected",
        "--bounces", 1, *common)
    run("bake", d / "scene.obj", "-o", d / "glossy.prt.npz", "--mode", "glossy", "--bands", 4,
        "--samples", 64, "--texels", 64)
    run("bake", d / "scene.obj", "-o", d / "vertex.prt.npz", "--mode", "shadowed", "--bands", 6,
        "--samples", 64)
    from prt_cli.meshio import load_mesh

    mesh = load_mesh(d / "scene.obj")
    return {"dir": d, "mesh": mesh,
            "mask": interior_mask(mesh.vertices, mesh.faces, look_at(**CAMERA), W, H)}


def view_and_render(texels, site_server, name, mesh, transport, lighting, flags):
    """:func:`view_and_references` of the fixture's files, from the shared camera."""
    d = texels["dir"]
    return view_and_references([d / mesh, "-t", d / transport, "-l", d / lighting],
                               site_server, name, [*CAMERA_FLAGS, *flags], d)


@pytest.mark.parametrize("case", ["shadowed", "inter"])
def test_a_per_texel_transport_equals_prt_render(browser, site_server, texels, case):
    """diffuse-texel (shadowed) and diffuse-texel-rgb (interreflected, its direct part: the
    sun's bounce light through T − T⁰), the sky's sun split off and shadow-mapped."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    mesh = "colour.obj" if case == "inter" else "scene.obj"
    flags = ["--rotate", ROTATE, *DISPLAY]
    output, ref, ref1 = view_and_render(texels, site_server, f"texel-{case}", mesh,
                                        f"{case}.prt.npz", "sky.npz", flags)
    assert "warning" not in output, output
    got, status, header = first_frame(browser, site_server, f"texel-{case}", "prtView.header")
    t = header["transports"][0]
    assert t["kind"] == ("diffuse-texel-rgb" if case == "inter" else "diffuse-texel")
    assert t["texel"]["size"] == ATLAS and f"{ATLAS}×{ATLAS} atlas" in status, status
    regions = shadow_regions(texels["mesh"], load_lighting(texels["dir"] / "sky.npz").lights,
                             parse_rotation(ROTATE), CAMERA)
    assert_lit_view_equal(got, ref, ref1, texels["mask"], regions, f"per texel, {case}")
    if case == "shadowed":
        # the comparison can fail: per vertex the ground holds no shadow of the sky
        run("render", texels["dir"] / "scene.obj", "-t", texels["dir"] / "vertex.prt.npz",
            "-l", texels["dir"] / "nolights.npz", "-o", texels["dir"] / "vertex.png",
            *CAMERA_FLAGS, *flags)
        run("render", texels["dir"] / "scene.obj", "-t", texels["dir"] / "shadowed.prt.npz",
            "-l", texels["dir"] / "nolights.npz", "-o", texels["dir"] / "texel.png",
            *CAMERA_FLAGS, *flags)
        _, p99 = compare(read_png(texels["dir"] / "vertex.png"),
                         read_png(texels["dir"] / "texel.png"), texels["mask"])
        assert p99 > 2 * P99_TOL, f"per vertex and per texel differ by p99 {p99} only"


def test_a_per_texel_transport_without_lights_and_turned(browser, site_server, texels):
    """The sky without its sun split off (the shadow is the transport's alone), then the
    light turned on the page by typed angles: equal to prt render --rotate at each."""
    flags = ["--rotate", ROTATE, *DISPLAY]
    _, ref, _ = view_and_render(texels, site_server, "texel-sh", "scene.obj",
                                "shadowed.prt.npz", "nolights.npz", flags)
    page = Page(browser, site_server.url_of("texel-sh"))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        assert_equal_images(page.capture(), ref, texels["mask"], "per texel, SH only")
        for axis, value in zip("xyz", ("10", "-60", "0")):
            page.page.fill(f"#rot{axis}", value)
            page.page.dispatch_event(f"#rot{axis}", "change")
        state = page.eval("prtView.state()")
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    d = texels["dir"]
    run("render", d / "scene.obj", "-t", d / "shadowed.prt.npz", "-l", d / "nolights.npz",
        "-o", d / "turned.png", *CAMERA_FLAGS, *DISPLAY, "--rotate", state["rotate"])
    assert_equal_images(got, read_png(d / "turned.png"), texels["mask"],
                        "per texel, light turned")


def test_a_glossy_texel_transport_equals_prt_render(browser, site_server, texels):
    """glossy-texel: the rows' M_p·l read through the atlas per fragment and dotted with the
    lobe at the mirror direction, the diffuse part per texel, the sun's highlight."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    flags = ["--rotate", ROTATE, *DISPLAY, "--specular", "0.5", "--exponent", "6"]
    _, ref, ref1 = view_and_render(texels, site_server, "texel-glossy", "scene.obj",
                                   "glossy.prt.npz", "sky.npz", flags)
    got, status, header = first_frame(browser, site_server, "texel-glossy", "prtView.header")
    assert header["transports"][0]["kind"] == "glossy-texel"
    assert "glossy raw transfer" in status, status
    regions = shadow_regions(texels["mesh"], load_lighting(texels["dir"] / "sky.npz").lights,
                             parse_rotation(ROTATE), CAMERA)
    assert (texels["mask"] & regions.umbra).sum() >= MIN_UMBRA
    assert_lit_view_equal(got, ref, ref1, texels["mask"], regions, "per texel, glossy")
    d = texels["dir"]
    run("render", d / "scene.obj", "-t", d / "glossy.prt.npz", "-l", d / "sky.npz", "-o",
        d / "matte.png", *CAMERA_FLAGS, "--rotate", ROTATE, *DISPLAY, "--specular", "0",
        "--exponent", "6")
    _, p99 = compare(ref, read_png(d / "matte.png"), texels["mask"])
    assert p99 > 2 * P99_TOL, f"the glossy part changes the image by p99 {p99} only"


def test_a_per_texel_back_reads_the_same_atlas(browser, site_server, tmp_path):
    """A two-sided per-texel bake of a bent leaf seen from below, the sky upside down (its sun
    on the back): the back rows through the front's atlas, equal to prt render; one-sided,
    black."""
    v, f = scenes.grid(9, 1.0)
    v = v * [1.0, 1.0, 1.4]
    v[:, 1] = 0.35 * v[:, 0] ** 2 - 0.1 * v[:, 2]
    m = scenes.to_mesh(v, f, None, albedo=0.6)
    write_obj(tmp_path / "leaf.obj", m.vertices, m.faces, m.normals)
    run("sky", "-o", tmp_path / "sky.exr", "--width", 64)
    run("project", tmp_path / "sky.exr", "-o", tmp_path / "sky.npz", "--bands", 4)
    common = ["--bands", 4, "--samples", 64, "--texels", 64]
    run("bake", tmp_path / "leaf.obj", "-o", tmp_path / "two.prt.npz", *common, "--two-sided")
    run("bake", tmp_path / "leaf.obj", "-o", tmp_path / "one.prt.npz", *common)
    camera = dict(origin=(0.4, -1.0, 1.3), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                  fov=50.0)
    flags = ["--camera-origin", "0.4,-1,1.3", "--camera-target", "0,0,0", "--fov", "50",
             "--width", W, "--height", H, "--rotate", "180,0,0", *DISPLAY]
    mask = interior_mask(m.vertices, m.faces, look_at(**camera), W, H)
    leaf_px = mask & covered(m, camera)
    assert leaf_px.sum() > 1000
    for name in ("two", "one"):
        inputs = [tmp_path / "leaf.obj", "-t", tmp_path / f"{name}.prt.npz", "-l",
                  tmp_path / "sky.npz"]
        run("view", *inputs, "-o", site_server.root / f"texel-leaf-{name}", *flags)
        run("render", *inputs, "-o", tmp_path / f"{name}.png", *flags)
        got, status, _ = first_frame(browser, site_server, f"texel-leaf-{name}", "prtView.header")
        ref = read_png(tmp_path / f"{name}.png")
        assert ("two-sided" in status) is (name == "two"), status
        assert_equal_images(got, ref, mask, f"per-texel leaf from below, {name}-sided")
        if name == "one":
            assert np.all(got[leaf_px][:, :3] == 0) and np.all(ref[leaf_px][:, :3] == 0)
        else:
            assert got[leaf_px][:, :3].mean() > 30


def covered(mesh, camera):
    """(H, W) bool: pixels whose primary ray hits the mesh."""
    from prt_cli.raycast import RayCaster

    cam = look_at(**camera)
    dirs = cam.row_dirs(W, H, 0, H)
    with RayCaster(mesh.vertices, mesh.faces, threads=1) as rc:
        h = rc.intersect(np.broadcast_to(cam.origin, dirs.shape).copy(), dirs)
    return (h.prim >= 0).reshape(H, W)


def test_inside_every_triangle_the_four_taps_read_rows():
    """The page mixes the four taps the way bilinear_taps does, renormalised over the taps
    that read a row; here, that inside every triangle of an xatlas atlas and of a mesh's own
    UVs all four taps read a row — the rasteriser is conservative and the gutter is wider
    than a tap's reach — so prt's renormalisation never changes a weight on a surface (and a
    GPU's own bilinear filtering of the dilated atlas image would read the same texels). Off
    the triangles, in the empty atlas beyond the gutter, taps read nothing (−1): only there
    could a lookup without renormalisation differ, and no fragment reads there."""
    from prt_cli import atlas
    from prt_cli.atlas.raster import texel_coords

    v, f, n = scenes.blob(2)
    mesh = scenes.to_mesh(*scenes.merge((v, f, n), scenes.plane_part(2, 6.0, -1.5)))
    ball = scenes.icosphere(2)
    uv_mesh = scenes.to_mesh(ball[0], ball[1], ball[2])
    rng = np.random.default_rng(4)
    checked = 0
    for a in (atlas.build_atlas(mesh, 96, "xatlas"), atlas.build_atlas(mesh, 256, "xatlas"),
              atlas.Atlas.from_uvs(_planar_uvs(uv_mesh), 64)):
        cuv, rows, size = a.corner_uv, a.texel_rows, a.size
        k = 64                                   # points per triangle, its corners too
        b = rng.random((len(cuv), k, 2))
        b = np.where(b.sum(-1, keepdims=True) > 1, 1 - b, b)
        b[:, :3] = [[0, 0], [1, 0], [0, 1]]
        w = np.concatenate([1 - b.sum(-1, keepdims=True), b], axis=-1)      # (F, k, 3)
        uv = np.einsum("fkc,fcd->fkd", w, cuv)
        xy = texel_coords(uv.reshape(-1, 2), size) - 0.5
        x0, y0 = np.floor(xy[:, 0]).astype(int), np.floor(xy[:, 1]).astype(int)
        for dx in (0, 1):
            for dy in (0, 1):
                tap = rows[np.clip(y0 + dy, 0, size - 1), np.clip(x0 + dx, 0, size - 1)]
                assert np.all(tap >= 0), f"{(tap < 0).sum()} taps read nothing on a triangle"
        checked += xy.shape[0]
        assert (rows < 0).any()                  # there is empty atlas, and it reads nothing
    assert checked > 50000


def _planar_uvs(mesh):
    """Non-overlapping corner UVs: each triangle its own small right triangle in a grid."""
    f = len(mesh.faces)
    side = int(np.ceil(np.sqrt(f)))
    cell = 1.0 / side
    i = np.arange(f)
    base = np.stack([(i % side) * cell, (i // side) * cell], axis=1)
    shape = np.array([[0.1, 0.1], [0.85, 0.1], [0.1, 0.85]]) * cell
    return base[:, None, :] + shape[None]
