"""``prt view`` where the geometry itself is the question, in headless Chromium against ``prt
render``: scenes far from the world's origin, and the backs of surfaces (conventions §12).

**Far away.** prt bakes and renders in a frame local to the scene (prt_cli/raycast.py); the page
uploads its positions relative to the same origin and moves its camera and its lights' shadow
maps by it in float64. A unit scene moved to 1e4 must then show what ``prt render`` shows of it
— the shadow-map comparison of tests/test_viewer_lights.py included, since a shadow map in
world float32 coordinates at 1e4 rounds its receivers by a sizeable part of its depth bias.
"""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import Page, interior_mask, read_png, run
from test_viewer_lights import assert_lit_view_equal, shadow_regions

W, H = 160, 120


def _obj(path, v, f):
    """An OBJ at full float64 precision (repr: 17 digits), no normals (computed by prt)."""
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
    path.write_text("\n".join(lines) + "\n")


def _vec(x) -> str:
    return ",".join(repr(float(c)) for c in x)


@pytest.fixture(scope="module")
def sky(tmp_path_factory):
    """prt's sky with its sun split off by ``prt project`` (6 bands)."""
    d = tmp_path_factory.mktemp("viewer_sides_sky")
    run("sky", "-o", d / "sky.exr", "--width", 128, "--sun-elevation", 35, "--sun-azimuth", 150)
    res = run("project", d / "sky.exr", "-o", d / "sky.npz", "--bands", 6)
    assert "1 split off the map" in res.output, res.output
    return d / "sky.npz"


def unit_scene():
    """A bumpy blob over a ground plane, about one unit across: (vertices, faces)."""
    v, f, n = scenes.blob(3)
    v, f, _ = scenes.merge((v * 0.8 + [0.0, 1.3, 0.0], f, n), scenes.plane_part(24, 6.0, 0.0))
    return v / 6.0, f


#: Camera relative to the scene's own origin.
EYE, TARGET = np.array([0.25, 0.55, 1.05]), np.array([0.0, 0.12, 0.0])


def _far_page(browser, site_server, sky, d, offset):
    """Bake, view and render the unit scene moved by ``offset``: (page capture, the page's
    frame origin, [prt render seed 0, seed 1], flags, camera keywords, mesh)."""
    from prt_cli.meshio import load_mesh

    name = f"far{offset[0]:g}"
    v, f = unit_scene()
    obj = d / f"{name}.obj"
    _obj(obj, v + offset, f)
    run("bake", obj, "-o", d / f"{name}.prt.npz", "--mode", "shadowed", "--bands", 6,
        "--samples", 64)
    flags = ["--camera-origin", _vec(EYE + offset), "--camera-target", _vec(TARGET + offset),
             "--fov", "45", "--width", W, "--height", H, "--rotate", ROTATE, "--background",
             "color:0.1,0.1,0.1", "--tonemap", "aces", "--exposure", "-4.5"]
    inputs = [obj, "-t", d / f"{name}.prt.npz", "-l", sky]
    run("view", *inputs, "-o", site_server.root / name, *flags)
    refs = []
    for seed in (0, 1):
        run("render", *inputs, "-o", d / f"{name}-{seed}.png", *flags, "--seed", seed)
        refs.append(read_png(d / f"{name}-{seed}.png"))
    page = Page(browser, site_server.url_of(name))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        origin = page.eval("prtView.header.mesh.frame_origin")
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    camera = dict(origin=tuple(EYE + offset), target=tuple(TARGET + offset), up=(0, 1, 0),
                  fov=45.0)
    return got, origin, refs, camera, load_mesh(obj)


ROTATE = "0,60,0"
#: The page of the far scene against the page of the centred one, 8-bit levels: with the
#: positions and the camera in the local frame the float32 data are the centred scene's
#: (measured: identical); in world coordinates at 1e4 they differ by up to 224 levels (a
#: pixel of the blob against one of the ground: its silhouette moved).
FAR_VS_CENTRED_MAX = 1


@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_a_far_scene_shows_what_prt_render_shows(browser, site_server, sky, tmp_path, offset):
    """The unit scene at (x, 0, x): equal to prt render (lit, umbra and penumbra as
    tests/test_viewer_lights.py holds them) and, at 1e4, to the page of the centred scene."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    shift = np.array([offset, 0.0, offset])
    got, origin, refs, camera, mesh = _far_page(browser, site_server, sky, tmp_path, shift)
    # the arrays are relative to the frame prt traces in, not to the world's origin
    assert np.linalg.norm(np.subtract(origin, shift)) < 2.0
    mask = interior_mask(mesh.vertices, mesh.faces, look_at(**camera), W, H)
    regions = shadow_regions(mesh, load_lighting(sky).lights, parse_rotation(ROTATE), camera)
    assert_lit_view_equal(got, refs[0], refs[1], mask, regions, f"scene at {offset:g}")
    if offset == 1e4:
        centred, _, _, _, _ = _far_page(browser, site_server, sky, tmp_path, np.zeros(3))
        worst = int(np.abs(got.astype(int) - centred.astype(int)).max())
        print(f"\nfar page vs centred page: max {worst}")
        assert worst <= FAR_VS_CENTRED_MAX, f"the far scene's page differs by up to {worst} levels"
