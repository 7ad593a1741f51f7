"""``prt view`` where the geometry itself is the question, in headless Chromium against ``prt
render``: scenes far from the world's origin, and the backs of surfaces (conventions §12).

**Far away.** prt bakes and renders in a frame local to the scene (prt_cli/raycast.py); the page
uploads its positions relative to the same origin and moves its camera and its lights' shadow
maps by it in float64. A unit scene moved to 1e4 must then show what ``prt render`` shows of it
— the shadow-map comparison of tests/test_viewer_lights.py included, since a shadow map in
world float32 coordinates at 1e4 rounds its receivers by a sizeable part of its depth bias.

**Backs.** A fragment is on a back when its triangle's flat normal, turned to the side of its
vertex normals, faces away from the camera — the page knows it from the triangle's winding on
screen and a flag per triangle (its winding agrees with its front or not), so a mesh whose
winding disagrees with its normals from face to face still has its fronts where its normals
say. One-sided, a back is opaque black (no SH part, no lights), as in prt render (pbrt's and
Mitsuba's rule); a two-sided bake's back shows its own transport and the lights' direct light
with the normal turned over; glossy backs are black. A bent leaf (tests/test_back_faces.py's),
seen from below with the sun below it too, against prt render of the same command line.
"""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.render import look_at
from test_viewer_browser import (Page, assert_equal_images, first_frame, interior_mask, read_png,
                                 run, view_and_references, write_obj)
from test_viewer_lights import MIN_UMBRA, assert_lit_view_equal, shadow_regions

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


# ------------------------------------------------------------------ backs

LEAF_W, LEAF_H = 128, 96
BELOW = dict(origin=(0.4, -1.0, 1.3), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=50.0)
ABOVE = dict(origin=(0.4, 1.4, 1.2), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=50.0)
#: The sky turned upside down: its sun shines on the leaf's back.
SUN_BELOW = "180,0,0"


def _camera_flags(camera):
    return ["--camera-origin", _vec(camera["origin"]), "--camera-target",
            _vec(camera["target"]), "--fov", camera["fov"], "--width", LEAF_W, "--height",
            LEAF_H]


def _leaf():
    """(vertices, faces, normals): a bent leaf, one sheet of 33 × 33 vertices, its front up."""
    v, f = scenes.grid(33, 1.0)
    v = v * [1.0, 1.0, 1.4]
    v[:, 1] = 0.35 * v[:, 0] ** 2 - 0.1 * v[:, 2]
    m = scenes.to_mesh(v, f, None, albedo=0.6)
    return m.vertices, m.faces, m.normals


@pytest.fixture(scope="module")
def leaf(tmp_path_factory):
    """The leaf as an OBJ with its normals, and the same leaf with every other triangle wound
    the other way (its normals unchanged: its fronts stay up); one-sided, two-sided and
    glossy bakes."""
    d = tmp_path_factory.mktemp("viewer_leaf")
    v, f, n = _leaf()
    write_obj(d / "leaf.obj", v, f, n)
    mixed = f.copy()
    mixed[::2] = mixed[::2][:, [0, 2, 1]]
    write_obj(d / "mixed.obj", v, mixed, n)
    common = ["--bands", 6, "--samples", 64]
    run("bake", d / "leaf.obj", "-o", d / "one.prt.npz", *common)
    run("bake", d / "leaf.obj", "-o", d / "two.prt.npz", *common, "--two-sided")
    run("bake", d / "mixed.obj", "-o", d / "mixed.prt.npz", *common)
    run("bake", d / "leaf.obj", "-o", d / "glossy.prt.npz", "--mode", "glossy", "--bands", 4,
        "--samples", 32)
    return d


def _view(browser, site_server, leaf, name, mesh, transport, lighting, camera, rotate,
          extra=()):
    """(page capture, status line, [prt render seeds 0 and 1], mask) of one view."""
    from prt_cli.meshio import load_mesh

    d = leaf
    flags = [*_camera_flags(camera), "--rotate", rotate, "--background", "color:0.2,0.3,0.4",
             "--tonemap", "aces", "--exposure", "-4", *extra]
    inputs = [d / mesh, "-t", d / transport, "-l", lighting]
    _, *refs = view_and_references(inputs, site_server, name, flags, d)
    got, status = first_frame(browser, site_server, name)
    m = load_mesh(d / mesh)
    mask = interior_mask(m.vertices, m.faces, look_at(**camera), LEAF_W, LEAF_H)
    return got, status, refs, mask, m


def _covered(mesh, camera):
    """(H, W) bool: pixels whose primary ray hits the mesh."""
    from prt_cli.raycast import RayCaster

    cam = look_at(**camera)
    dirs = cam.row_dirs(LEAF_W, LEAF_H, 0, LEAF_H)
    with RayCaster(mesh.vertices, mesh.faces, threads=1) as rc:
        h = rc.intersect(np.broadcast_to(cam.origin, dirs.shape).copy(), dirs)
    return (h.prim >= 0).reshape(LEAF_H, LEAF_W)


@pytest.mark.parametrize("mesh,transport", [("leaf.obj", "one.prt.npz"),
                                            ("mixed.obj", "mixed.prt.npz"),
                                            ("leaf.obj", "glossy.prt.npz")])
def test_a_one_sided_back_is_black_and_its_front_is_lit(browser, site_server, sky, leaf, mesh,
                                                        transport):
    """One-sided (and glossy) backs are opaque black from below, the fronts lit from above —
    also where the winding disagrees with the normals on every other triangle, which a page
    deciding by its winding alone would draw black from above and lit from below."""
    name = f"{transport.split('.')[0]}"
    for camera, where in ((BELOW, "below"), (ABOVE, "above")):
        got, _, refs, mask, m = _view(browser, site_server, leaf, f"{name}-{where}", mesh,
                                      transport, sky, camera, "0,0,0")
        inside = mask & _covered(m, camera)
        assert inside.sum() > 1000
        if where == "below":
            assert np.all(refs[0][inside][:, :3] == 0)              # prt render: black
            assert np.all(got[inside][:, :3] == 0), "a back is not black"
            assert np.all(got[inside][:, 3] == 255)                 # covered, opaque
        else:
            assert got[inside][:, :3].mean() > 40, "a front is dark"
        assert_equal_images(got, refs[0], mask, f"{name} from {where}")


def test_a_two_sided_back_shows_its_own_light_and_the_sun_below(browser, site_server, sky,
                                                               leaf):
    """The two-sided bake from below with the sun below: the back's own transport and the
    sun's direct light with the normal turned over, shadow-mapped, as prt render shows it;
    the status line says the backs have their own transport. From above, the fronts."""
    from prt_cli.formats import load_lighting
    from prt_cli.rotation import parse_rotation

    lights = load_lighting(sky).lights
    for camera, where in ((BELOW, "below"), (ABOVE, "above")):
        got, status, refs, mask, m = _view(browser, site_server, leaf, f"two-{where}",
                                           "leaf.obj", "two.prt.npz", sky, camera, SUN_BELOW)
        assert "two-sided" in status, status
        inside = mask & _covered(m, camera)
        if where == "below":                  # lit by the sun: far from black
            assert got[inside][:, :3].mean() > 40
        regions = shadow_regions(m, lights, parse_rotation(SUN_BELOW),
                                 dict(camera), LEAF_W, LEAF_H)
        if (mask & regions.umbra).sum() >= MIN_UMBRA:
            assert_lit_view_equal(got, refs[0], refs[1], mask, regions, f"two-sided from {where}")
        else:                  # nothing in the leaf's shadow from here: lit, and the band
            assert_equal_images(got, refs[0], mask & ~regions.band, f"two-sided from {where}")
