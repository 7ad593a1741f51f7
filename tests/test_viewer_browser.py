"""``prt view`` in a real browser: headless Chromium (WebGL2 on SwiftShader) against prt render.

The test that matters: the page's first frame — and every view the page is set to — equals
``prt render``'s PNG of the same mesh, transport, lighting, rotation, camera, exposure and tone
mapping, to 1/255 on average and 4/255 at the 99th percentile over the interior pixels. That
proves at once the vertex shader's Σ l·T (mono and per-channel), the JavaScript SH rotation,
the camera, the texture lookup, the backgrounds and the display transform.

Edges are excepted: pixels within one pixel of a silhouette, of a depth discontinuity (> 1 %
of the depth) or of a crease (> 45° between the triangles' geometric normals) in a ray-traced
hit buffer of the same camera — there a rasteriser and a ray tracer may pick different
surfaces for the same pixel centre, and either is right.

Browsers fail these tests rather than skip them: `make test` installs Chromium (conftest's
``browser``); one browser and one loopback server serve the whole session.
"""

from __future__ import annotations

import base64
import math
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from prt_cli import scenes
from prt_cli.cli import cli
from prt_cli.render import look_at

#: The page against prt render's PNG, in 8-bit display levels over interior pixels and
#: channels: a mean of one level is the PNGs' own quantisation step, and 4 levels at the 99th
#: percentile leave room for the sun's shadow-mapped penumbra pixels, which the two methods
#: may place differently. Measured means 0.004–0.033, 99th percentiles 0–1 (docs/viewer.md,
#: "Accuracy"); a missing band, a wrong rotation or a wrong display transform moves whole
#: regions by far more.
MEAN_TOL = 1.0
P99_TOL = 4.0
#: Edge mask (see the module docstring).
DEPTH_JUMP = 0.01
CREASE_DEG = 45.0
#: JS vs Python SH rotation, float64 in both (measured ~1e-14, docs/viewer.md): 1e-5 is
#: far above their rounding and far below what shows — the coefficients reach the GPU as
#: float32 (6e-8), and 1e-5 of the peak radiance is a few thousandths of a display level.
ROTATION_TOL = 1e-5
#: The SH background grid against prt's reconstruction, relative to its peak: computed in
#: float64, stored as float32 (rounding 6e-8; the bound leaves room for the recurrences).
GRID_TOL = 1e-5
#: Every test's page must be ready (first frame drawn) within this many ms (SwiftShader).
READY_MS = 60000

W, H = 160, 120
CAMERA = dict(origin=(1.8, 2.6, 6.2), target=(0.0, 0.8, 0.0), up=(0.0, 1.0, 0.0), fov=45.0)
CAMERA_FLAGS = ["--camera-origin", "1.8,2.6,6.2", "--camera-target", "0,0.8,0", "--fov", "45",
                "--width", str(W), "--height", str(H)]


# ------------------------------------------------------------------ scene and helpers

def run(*args):
    res = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res


def write_obj(path, v, f, n, colours=None, uv=None, face_uv=None, mtl=None):
    """An OBJ: vertices (with colours), normals, and per-corner UV indices when given."""
    lines = [f"mtllib {mtl}", "usemtl m"] if mtl else []
    for i, a in enumerate(v):
        c = "" if colours is None else " " + " ".join(f"{x:.6f}" for x in colours[i])
        lines.append(f"v {a[0]:.9g} {a[1]:.9g} {a[2]:.9g}{c}")
    lines += [f"vn {a[0]:.9g} {a[1]:.9g} {a[2]:.9g}" for a in n]
    if uv is not None:
        lines += [f"vt {a[0]:.9g} {a[1]:.9g}" for a in uv]
        ti = face_uv + 1
        lines += [" ".join(["f"] + [f"{a + 1}/{t}/{a + 1}" for a, t in zip(fa, ta)])
                  for fa, ta in zip(f, ti)]
    else:
        lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def read_png(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGBA"))


def interior_mask(vertices, faces, camera, width, height) -> np.ndarray:
    """(H, W) bool: pixels that are not edges (module docstring), from a ray-traced hit buffer."""
    from prt_cli.raycast import RayCaster

    dirs = camera.row_dirs(width, height, 0, height)
    origins = np.broadcast_to(camera.origin, dirs.shape).copy()     # float64: exact far away
    with RayCaster(vertices, faces, threads=1) as rc:
        hits = rc.intersect(origins, dirs)
    prim = hits.prim.reshape(height, width)
    depth = (hits.t * np.linalg.norm(dirs, axis=1)).reshape(height, width)
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-30)
    normal = np.where((prim >= 0)[..., None], fn[np.maximum(prim, 0)], 0.0)
    hit = prim >= 0
    edge = np.zeros((height, width), bool)
    cos_crease = math.cos(math.radians(CREASE_DEG))
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        a, b = tuple(a), tuple(b)
        e = hit[a] != hit[b]
        both = hit[a] & hit[b]
        jump = np.abs(depth[a] - depth[b]) > DEPTH_JUMP * np.minimum(depth[a], depth[b])
        crease = np.abs(np.sum(normal[a] * normal[b], axis=-1)) < cos_crease
        e |= both & (jump | crease)
        edge[a] |= e
        edge[b] |= e
    grown = edge.copy()                       # within one pixel of an edge
    grown[1:] |= edge[:-1]
    grown[:-1] |= edge[1:]
    grown[:, 1:] |= edge[:, :-1]
    grown[:, :-1] |= edge[:, 1:]
    return ~grown


def compare(viewer: np.ndarray, reference: np.ndarray, mask: np.ndarray):
    """(mean, 99th percentile) of |viewer − reference| in 8-bit levels over masked pixels."""
    d = np.abs(viewer[..., :3].astype(np.int32) - reference[..., :3].astype(np.int32))[mask]
    return float(d.mean()), float(np.percentile(d, 99))


def assert_equal_images(viewer, reference, mask, what):
    mean, p99 = compare(viewer, reference, mask)
    assert mask.mean() > 0.5, f"{what}: the edge mask leaves only {mask.mean():.0%} of pixels"
    assert mean <= MEAN_TOL and p99 <= P99_TOL, (
        f"{what}: viewer vs prt render mean {mean:.3f}, p99 {p99:.1f} levels (limits "
        f"{MEAN_TOL}, {P99_TOL})")
    worst = int(np.abs(viewer[..., :3].astype(int) - reference[..., :3].astype(int))[mask].max())
    print(f"\n{what}: mean {mean:.3f}, p99 {p99:.0f}, max {worst}")   # pytest -s: docs/viewer.md
    return mean, p99


class Page:
    """A viewer page, with every console message and page error since it was opened."""

    def __init__(self, browser, url):
        self.page = browser.new_page()
        self.messages = []
        self.page.on("console", lambda m: self.messages.append((m.type, m.text)))
        self.page.on("pageerror", lambda e: self.messages.append(("pageerror", str(e))))
        self.page.goto(url)
        self.page.wait_for_function("window.prtReady || window.prtError", timeout=READY_MS)

    def eval(self, js, arg=None):
        return self.page.evaluate(js, arg)

    def capture(self) -> np.ndarray:
        h = self.eval("prtView.header.view")
        raw = base64.b64decode(self.eval("prtView.capture()"))
        return np.frombuffer(raw, np.uint8).reshape(h["height"], h["width"], 4)

    def problems(self):
        return [m for m in self.messages if m[0] in ("error", "warning", "pageerror")]

    def close(self):
        self.page.close()


def view_and_references(inputs, site_server, name, flags, folder, render_extra=()):
    """Write the viewer site ``name`` of ``prt view INPUTS FLAGS`` and render prt render's
    references of the same command line (seeds 0 and 1) into ``folder``: returns (the view's
    output text, reference, reference of the other seed). render_extra : flags for the
    render only."""
    res = run("view", *inputs, "-o", site_server.root / name, *flags)
    refs = []
    for seed in (0, 1):
        out = folder / f"{name}-{seed}.png"
        run("render", *inputs, "-o", out, *flags, "--seed", seed, *render_extra)
        refs.append(read_png(out))
    return res.output, refs[0], refs[1]


def first_frame(browser, site_server, name, *values):
    """The first frame of the site ``name`` after checking it loaded cleanly (no error, no
    console problem): (capture, status line, *the page's ``values``, JavaScript expressions
    evaluated on it)."""
    page = Page(browser, site_server.url_of(name))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        got = page.capture()
        status = page.page.locator("#status").inner_text()
        extra = [page.eval(js) for js in values]
        assert page.problems() == []
        return (got, status, *extra)
    finally:
        page.close()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A coloured sphere on a plane, a sky, its 6-band lighting, and shadowed (mono) and
    interreflected (per-channel: coloured albedo) transports baked by prt itself."""
    d = tmp_path_factory.mktemp("viewer_scene")
    v, f, n = scenes.sphere_on_plane(3, 24)
    colours = np.where(np.arange(len(v))[:, None] < 642, [0.9, 0.35, 0.25], [0.75, 0.8, 0.7])
    write_obj(d / "scene.obj", v, f, n, colours=colours)
    run("sky", "-o", d / "sky.exr", "--width", 128)
    run("project", d / "sky.exr", "-o", d / "sky.npz", "--bands", 6)
    run("bake", d / "scene.obj", "-o", d / "shadowed.prt.npz", "--mode", "shadowed", "--bands",
        6, "--samples", 64)
    run("bake", d / "scene.obj", "-o", d / "inter.prt.npz", "--mode", "interreflected",
        "--bands", 6, "--samples", 64, "--bounces", 1)
    from prt_cli.meshio import load_mesh

    mesh = load_mesh(d / "scene.obj")
    return {"dir": d, "mesh": mesh, "mask": interior_mask(
        mesh.vertices, mesh.faces, look_at(**CAMERA), W, H)}


FIRST = ["--exposure", "-4.5", "--tonemap", "aces", "--rotate", "10,30,0", "--background", "env"]


@pytest.fixture(scope="module")
def main_site(scene, site_server):
    d = scene["dir"]
    run("view", d / "scene.obj", "-t", d / "shadowed.prt.npz", "-t", d / "inter.prt.npz",
        "-l", d / "sky.npz", "-o", site_server.root / "main", *CAMERA_FLAGS, *FIRST,
        "--env", d / "sky.exr")
    return site_server.url_of("main")


@pytest.fixture(scope="module")
def main_page(browser, main_site):
    page = Page(browser, main_site)
    yield page
    page.close()


def reference(scene, tmp_path, transport, *flags):
    d = scene["dir"]
    out = tmp_path / "ref.png"
    run("render", d / "scene.obj", "-t", d / transport, "-l", d / "sky.npz", "-o", out,
        *CAMERA_FLAGS, *flags)
    return read_png(out)


# ------------------------------------------------------------------ the tests

def test_first_frame_equals_prt_render_and_loads_cleanly(main_page, scene, tmp_path):
    assert main_page.eval("window.prtError") is None
    assert main_page.eval("window.prtReady") is True
    assert main_page.problems() == []
    ref = reference(scene, tmp_path, "shadowed.prt.npz", *FIRST, "--env", scene["dir"] / "sky.exr")
    assert_equal_images(main_page.capture(), ref, scene["mask"], "first frame (env background)")
    assert main_page.problems() == []


@pytest.mark.parametrize("transport,index,tonemap,background,euler", [
    ("inter.prt.npz", 1, "reinhard", "sh", (-20.0, 75.0, 5.0)),   # per-channel transport
    ("shadowed.prt.npz", 0, "clamp", "color:0.2,0.3,0.4", (0.0, -140.0, 0.0)),
])
def test_every_view_equals_prt_render(main_page, scene, tmp_path, transport, index, tonemap,
                                      background, euler):
    kind, _, colour = background.partition(":")
    if colour:
        main_page.eval("(s) => prtView.set(s)", {
            "background": {"color": [float(c) for c in colour.split(",")]}})
    # the menus, as a user picks them; the angles and exposure typed / slid
    page = main_page.page
    page.select_option("#transport", str(index))
    page.select_option("#tonemap", tonemap)
    page.select_option("#background", kind)
    for axis, value in zip("xyz", euler):
        page.fill(f"#rot{axis}", str(value))
        page.dispatch_event(f"#rot{axis}", "change")
    page.fill("#exposure", "-4")
    state = main_page.eval("prtView.state()")
    assert (state["transport"], state["tonemap"], state["background"]["kind"],
            state["exposure"]) == (index, tonemap, kind, -4)
    ref = reference(scene, tmp_path, transport, "--exposure", "-4", "--tonemap", tonemap,
                    "--background", background, "--rotate", state["rotate"])
    assert_equal_images(main_page.capture(), ref, scene["mask"], f"{transport} {tonemap}")


def test_sh_rotation_in_javascript_equals_python(main_page):
    from prt_cli.rotation import rotate_coeffs, rotation_from_euler

    rng = np.random.default_rng(7)
    cases = []
    for bands in range(1, 33):
        r = rotation_from_euler(rng.uniform(-180, 180, 3))
        if bands % 4 == 0:
            r = r @ np.diag([1.0, -1.0, 1.0])        # a reflection too (det −1)
        cases.append({"R": r.ravel().tolist(), "c": rng.normal(size=(bands * bands, 3))})
    out = main_page.eval("(cases) => cases.map((k) => Array.from(prtSH.rotateCoeffs(k.c, k.R, 3)))",
                         [{"R": k["R"], "c": k["c"].ravel().tolist()} for k in cases])
    for k, got in zip(cases, out):
        want = rotate_coeffs(k["c"], np.array(k["R"]).reshape(3, 3))
        err = np.max(np.abs(np.array(got).reshape(want.shape) - want))
        assert err <= ROTATION_TOL, f"{want.shape[0]} coefficients: {err:.3g}"


#: The JS rotation at 17 to 32 bands against a direct evaluation of the rotated function,
#: relative to its peak (float64 throughout: the recurrence's rounding grows ~linearly with the
#: band: measured 1.3e-14 at 32 bands), and the blocks' orthogonality (measured 1.9e-14).
ROTATION_32_TOL = 1e-10
ORTHOGONALITY_TOL = 1e-12


def test_sh_rotation_in_javascript_holds_to_32_bands(main_page):
    """The page lays out and rotates up to 1,024 coefficients (32 bands): there the rotated
    coefficients c' = D(R) c are those of the rotated function, Σ c'_i Y_i(ω) = Σ c_i Y_i(R⁻¹ω)
    at random directions — an independent reference: prt_cli.sh's evaluation, no rotation
    recurrence — and every block D_l is orthogonal (a reflection too)."""
    from prt_cli import sh
    from prt_cli.rotation import rotation_from_euler

    rng = np.random.default_rng(11)
    dirs = rng.normal(size=(600, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for bands in (17, 24, 32):
        r = rotation_from_euler(rng.uniform(-180, 180, 3))
        if bands == 24:
            r = r @ np.diag([1.0, 1.0, -1.0])                      # det −1
        c = rng.normal(size=(bands * bands, 3))
        got = np.array(main_page.eval("([c, R]) => Array.from(prtSH.rotateCoeffs(c, R, 3))",
                                      [c.ravel().tolist(), r.ravel().tolist()])).reshape(c.shape)
        want = sh.eval_sh(dirs @ r, bands) @ c                     # rows: R⁻¹ω = Rᵀω
        err = np.max(np.abs(sh.eval_sh(dirs, bands) @ got - want)) / np.max(np.abs(want))
        assert err <= ROTATION_32_TOL, f"{bands} bands: {err:.3g}"
        blocks = main_page.eval("([R, n]) => prtSH.shRotationBlocks(R, n).map((b) => Array.from(b))",
                                [r.ravel().tolist(), bands])
        worst = max(np.max(np.abs((b := np.reshape(d, (2 * l + 1, 2 * l + 1))) @ b.T
                                  - np.eye(2 * l + 1))) for l, d in enumerate(blocks))
        assert worst <= ORTHOGONALITY_TOL, f"{bands} bands: D Dᵀ − I up to {worst:.3g}"
        print(f"\n{bands} bands: rotation {err:.2g}, orthogonality {worst:.2g}")


#: The radiance pass at 32 bands against numpy's T·l in float64, relative to the largest
#: value: float32 products of 1,024 terms (measured 3e-7).
RADIANCE_32_TOL = 1e-5


def test_32_band_transports_are_laid_out_and_shaded_exactly(browser, site_server, tmp_path):
    """1,024 coefficients a vertex (32 bands, the most prt writes): mono (256 texels a vertex),
    per-channel (768) and interreflected-with-T⁰ transports of random values — every
    coefficient weighs — under a 32-band lighting, and under the same with a sun split off
    (its 32-band SH through T − T⁰: the second uniform block full). The radiance pass equals
    numpy's albedo · Σ l·T (with the sun, albedo · (Σ (l + l_L)·T − Σ l_L·T⁰)), and the first
    frame equals prt render's image of the same files."""
    from prt_cli.formats import load_lighting, load_transport, save_transport
    from prt_cli.lights import Lights
    from prt_cli.meshio import load_mesh

    v, f, n = scenes.icosphere(3)
    write_obj(tmp_path / "ball.obj", v, f, n)
    mesh = load_mesh(tmp_path / "ball.obj")
    rng = np.random.default_rng(5)
    c = rng.normal(size=(1024, 3)) * 0.05
    c[0] += 2.0 * math.sqrt(4 * math.pi)
    from prt_cli.formats import save_lighting

    save_lighting(tmp_path / "l32.npz", c, {"source": "test"})
    sun = Lights([np.array([0.3, 0.8, 0.52]) / np.linalg.norm([0.3, 0.8, 0.52])], [[2e3, 2e3, 2e3]],
                 [6.8e-5])
    save_lighting(tmp_path / "sun32.npz", c, {"source": "test"}, sun)
    meta = {"fingerprint": mesh.fingerprint, "mode": "unshadowed"}
    values = (rng.normal(size=(mesh.n_vertices, 1024)) * 0.02).astype(np.float32)
    values[:, 0] += 0.25
    save_transport(tmp_path / "mono.npz", values, meta)
    save_transport(tmp_path / "rgb.npz", np.stack([values, 0.8 * values[:, ::-1], 1.1 * values],
                                                  axis=2), meta)
    save_transport(tmp_path / "inter.npz", 1.2 * values, dict(meta, mode="interreflected",
                                                              bounces=1),
                   arrays={"direct": values})
    flags = ["--camera-origin", "0.4,0.9,3.2", "--camera-target", "0,0,0", "--fov", "40",
             "--width", W, "--height", H, "--exposure", "-1", "--background", "sh"]
    inputs = [tmp_path / "ball.obj", "-t", tmp_path / "mono.npz"]
    run("view", *inputs, "-t", tmp_path / "rgb.npz", "-t", tmp_path / "inter.npz", "-l",
        tmp_path / "l32.npz", "-l", tmp_path / "sun32.npz", "-o", site_server.root / "bands32",
        *flags)
    run("render", *inputs, "-l", tmp_path / "l32.npz", "-o", tmp_path / "ref.png", *flags)
    page = Page(browser, site_server.url_of("bands32"))
    try:
        assert page.eval("window.prtError") is None, page.eval("window.prtError")
        assert [t["layout"]["stride"] for t in page.eval("prtView.header.transports")] == [
            256, 768, 256]
        got = page.capture()
        radiance = []
        for index, lighting in ((0, 0), (1, 0), (2, 1)):
            page.eval("(s) => prtView.set(s)", {"transport": index, "lighting": lighting})
            raw = base64.b64decode(page.eval("prtView.vertexRadiance()"))
            radiance.append(np.frombuffer(raw, np.float32).reshape(-1, 4)[:, :3])
        assert page.problems() == []
    finally:
        page.close()
    albedo = mesh.vertex_albedo.astype(np.float64)
    lights_sh = load_lighting(tmp_path / "sun32.npz").lights.sh(32)
    for name, have in zip(("mono", "rgb", "inter"), radiance):
        t = load_transport(tmp_path / f"{name}.npz")
        tt = np.asarray(t.transport, np.float64)
        if name == "inter":
            want = tt @ (c + lights_sh) - np.asarray(t.arrays["direct"], np.float64) @ lights_sh
        else:
            want = tt @ c if tt.ndim == 2 else np.einsum("vic,ic->vc", tt, c)
        want *= albedo
        err = np.max(np.abs(have - want)) / np.max(np.abs(want))
        assert err <= RADIANCE_32_TOL, f"{name} at 32 bands: {err:.2e}"
    mask = interior_mask(mesh.vertices, mesh.faces,
                         look_at((0.4, 0.9, 3.2), (0, 0, 0), (0, 1, 0), 40.0), W, H)
    assert_equal_images(got, read_png(tmp_path / "ref.png"), mask, "32 bands, first frame")


def test_a_drag_rotates_the_light_by_what_the_page_reports(main_page, scene, tmp_path):
    page = main_page.page
    main_page.eval("(s) => prtView.set(s)", {"transport": 0, "euler": [0, 0, 0],
                                             "tonemap": "aces", "exposure": -4.5,
                                             "background": {"kind": "env"}})
    before = main_page.capture()
    box = page.locator("#canvas").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    dx, dy = 80, -24
    page.keyboard.down("Shift")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=8)
    page.mouse.up()
    page.keyboard.up("Shift")
    state = main_page.eval("prtView.state()")
    per_pixel = main_page.eval("prtView.degreesPerPixel")
    # a drag right turns the lighting about the camera's up (+y), a drag up about its right
    # axis; together a rotation of (dx² + dy²)^½ · rate in total, about neither axis alone
    from prt_cli.rotation import parse_rotation

    r = parse_rotation(state["rotate"])
    angle = math.degrees(math.acos((np.trace(r) - 1) / 2))
    assert abs(angle) > 0.5 * per_pixel * abs(dx)
    assert np.allclose(r, np.array(state["rotation"]).reshape(3, 3), atol=1e-9)
    after = main_page.capture()
    assert np.abs(after.astype(int) - before.astype(int)).mean() > 2.0, "the image did not change"
    ref = reference(scene, tmp_path, "shadowed.prt.npz", *FIRST[:4], "--background", "env",
                    "--env", scene["dir"] / "sky.exr", "--rotate", state["rotate"])
    assert_equal_images(after, ref, scene["mask"], "after a light drag")
    # a pure horizontal drag is exactly a turn about +y by dx · rate
    main_page.eval("(s) => prtView.set(s)", {"euler": [0, 0, 0]})
    page.keyboard.down("Shift")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y, steps=5)
    page.mouse.up()
    page.keyboard.up("Shift")
    e = main_page.eval("prtView.state()")["euler"]
    assert np.allclose(e, [0.0, dx * per_pixel, 0.0], atol=1e-9), e
    assert main_page.problems() == []


def test_a_missing_or_damaged_data_file_is_a_readable_message(browser, main_site, site_server):
    src = site_server.root / "main"
    for name, damage, words in (
            ("missing", lambda p: p.unlink(), "not found"),
            ("foreign", lambda p: p.write_bytes(b"GIF89a" + bytes(100)), "not a prt viewer data file"),
            ("truncated", lambda p: p.write_bytes(p.read_bytes()[:-1000]), "truncated")):
        site = site_server.root / f"broken-{name}"
        shutil.copytree(src, site)
        damage(site / "scene.prtv")
        page = Page(browser, site_server.url_of(site.name))
        try:
            error = page.eval("window.prtError")
            assert error and "scene.prtv" in error and words in error, error
            assert page.eval("window.prtReady") is False
            shown = page.page.locator("#error")
            assert shown.is_visible() and words in shown.inner_text()
        finally:
            page.close()


def seam_ball(d):
    """``d/ball.obj``: an icosphere with spherical per-corner UVs across a seam (its vertices
    are split for the GPU) and an 8-bit texture ``d/tex.png`` through ``d/m.mtl``."""
    v, f, n = scenes.icosphere(3)
    # spherical UVs with a seam: faces that straddle u = 0/1 get corners past 1
    u = 0.5 + np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi)
    t = 0.5 + np.arcsin(np.clip(v[:, 1], -1, 1)) / np.pi
    cu = u[f]
    wrap = (cu.max(axis=1) - cu.min(axis=1)) > 0.5
    cu[wrap] = np.where(cu[wrap] < 0.5, cu[wrap] + 1.0, cu[wrap])
    uv = np.stack([cu.ravel(), t[f].ravel()], axis=1)
    face_uv = np.arange(uv.shape[0]).reshape(-1, 3)
    yy, xx = np.mgrid[0:32, 0:64]
    tex = np.stack([(xx * 4) % 256, (yy * 8) % 256, ((xx // 8 + yy // 8) % 2) * 200 + 30], -1)
    Image.fromarray(tex.astype(np.uint8)).save(d / "tex.png")
    (d / "m.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd tex.png\n")
    write_obj(d / "ball.obj", v, f, n, uv=uv, face_uv=face_uv, mtl="m.mtl")


def test_a_textured_mesh_equals_prt_render(browser, site_server, tmp_path):
    """Per-corner UVs across a seam (vertices split for the GPU), an 8-bit sRGB texture and a
    float one, looked up per pixel exactly as prt render does."""
    seam_ball(tmp_path)
    from prt_cli.imageio import read_image, write_image

    write_image(tmp_path / "tex.exr", read_image(tmp_path / "tex.png") ** 0.7)
    run("sky", "-o", tmp_path / "sky.exr", "--width", 64)
    run("project", tmp_path / "sky.exr", "-o", tmp_path / "sky.npz", "--bands", 4)
    run("bake", tmp_path / "ball.obj", "-o", tmp_path / "ball.prt.npz", "--mode", "unshadowed",
        "--bands", 4)
    cam = ["--camera-origin", "0.5,0.8,3.2", "--camera-target", "0,0,0", "--fov", "40",
           "--width", str(W), "--height", str(H), "--exposure", "-4", "--background", "sh"]
    from prt_cli.meshio import load_mesh

    mesh = load_mesh(tmp_path / "ball.obj")
    assert mesh.corner_uv is not None
    mask = interior_mask(mesh.vertices, mesh.faces, look_at((0.5, 0.8, 3.2), (0, 0, 0),
                                                            (0, 1, 0), 40.0), W, H)
    for name, extra in (("tex8", []), ("texf", ["--texture", tmp_path / "tex.exr"])):
        args = [tmp_path / "ball.obj", "-t", tmp_path / "ball.prt.npz", "-l",
                tmp_path / "sky.npz", *cam, *extra]
        run("view", *args[:5], "-o", site_server.root / name, *args[5:])
        run("render", *args[:5], "-o", tmp_path / f"{name}.png", *args[5:])
        page = Page(browser, site_server.url_of(name))
        try:
            assert page.eval("window.prtError") is None
            fmt = page.eval("prtView.header.texture.format")
            assert fmt == ("srgb8" if name == "tex8" else "float16")
            assert page.eval("prtView.header.mesh.split") is True
            assert_equal_images(page.capture(), read_png(tmp_path / f"{name}.png"), mask, name)
            assert page.problems() == []
        finally:
            page.close()


#: Split-off lights against an independent reference: Embree shadow rays from every primary
#: hit to 16×16 stratified points of the cap (the direct term albedo/π ∫_cap L V max(0, n·ω) dω,
#: written here, not prt's), added to prt render's image of the SH part. Where the reference is
#: fully lit MEAN_TOL and P99_TOL hold; inside the shadow (reference visibility < 1: umbra and
#: penumbra, where the shadow map's resolution and the filter's single blocker depth show) the
#: mean may reach SHADOW_MEAN_TOL levels (measured 0.14 for a 0.27° sun, 1.23 for a 3° cap;
#: docs/viewer.md).
SHADOW_MEAN_TOL = 2.0
CAP_SAMPLES = 16


def sun_reference(mesh, camera, lights, rotation, width, height):
    """(direct radiance (H, W, 3) float32, visibility (H, W) in [0, 1] or NaN off the mesh)."""
    from prt_cli.raycast import RayCaster

    dirs = camera.row_dirs(width, height, 0, height)
    origins = np.broadcast_to(camera.origin, dirs.shape).copy()     # float64: exact far away
    rc = RayCaster(mesh.vertices, mesh.faces)
    h = rc.intersect(origins, dirs)
    hit = np.flatnonzero(h.prim >= 0)
    w = np.stack([1 - h.u[hit] - h.v[hit], h.u[hit], h.v[hit]], 1)
    corners = mesh.faces[h.prim[hit]]
    p = np.einsum("kc,kcd->kd", w, mesh.vertices[corners])
    nrm = np.einsum("kc,kcd->kd", w, mesh.normals[corners])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    albedo = np.einsum("kc,kcd->kd", w, mesh.vertex_albedo[corners])
    out = np.zeros((height * width, 3), np.float32)
    vis = np.full(height * width, np.nan)
    for d, radiance, omega, alpha in zip(lights.direction @ rotation.T, lights.radiance,
                                         lights.solid_angle, lights.half_angle):
        i = (np.arange(CAP_SAMPLES) + 0.5) / CAP_SAMPLES
        cz = 1 - i[:, None] * (1 - math.cos(alpha)) + 0 * i
        phi = 2 * math.pi * i[None, :] + 0 * i[:, None]
        sz = np.sqrt(1 - cz ** 2)
        a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
        t1 = np.cross(d, a)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(d, t1)
        ws = ((sz * np.cos(phi)).reshape(-1, 1) * t1 + (sz * np.sin(phi)).reshape(-1, 1) * t2
              + cz.reshape(-1, 1) * d)
        o = p + nrm * (1e-4 * mesh.scale) * np.sign(nrm @ d)[:, None]     # world, float64
        unblocked = np.stack([~rc.occluded(o, np.broadcast_to(s.astype(np.float32), o.shape).copy())
                              for s in ws], axis=1)
        cosw = np.maximum(nrm @ ws.T, 0.0)
        out[hit] += (albedo / math.pi * radiance
                     * ((unblocked * cosw).sum(1) * (omega / ws.shape[0]))[:, None])
        lit = (cosw > 0).sum(1)
        vis[hit] = np.where(lit > 0, (unblocked & (cosw > 0)).sum(1) / np.maximum(lit, 1), 1.0)
    rc.close()
    return out.reshape(height, width, 3), vis.reshape(height, width)


@pytest.mark.parametrize("half_angle_deg", [0.27, 3.0])
def test_a_split_off_light_is_shadowed_as_the_ray_traced_reference(
        browser, site_server, scene, tmp_path, half_angle_deg):
    from prt_cli.formats import load_lighting, save_lighting
    from prt_cli.imageio import encode_display, read_image
    from prt_cli.lights import Lights, direction_from_azimuth_elevation, solid_angle
    from prt_cli.rotation import parse_rotation

    d = scene["dir"]
    sky = load_lighting(d / "sky.npz")
    ambient = sky.coeffs * 0.05                      # a dim sky, and a sun beside it
    alpha = math.radians(half_angle_deg)
    radiance = 40.0 / (math.pi * math.sin(alpha) ** 2)   # irradiance 40 facing the light
    lights = Lights(direction_from_azimuth_elevation(150.0, 40.0), [[radiance] * 3],
                    [float(solid_angle(alpha))])
    save_lighting(tmp_path / "sun.npz", ambient, {"source": "test"}, lights)
    save_lighting(tmp_path / "ambient.npz", ambient, {"source": "test"})
    rotate = "0,40,0"
    flags = [*CAMERA_FLAGS, "--tonemap", "aces", "--background", "color:0.1,0.1,0.1",
             "--rotate", rotate]
    name = f"sun-{half_angle_deg}"
    run("view", d / "scene.obj", "-t", d / "shadowed.prt.npz", "-l", tmp_path / "sun.npz",
        "-o", site_server.root / name, *flags, "--exposure", "-4")
    # (the EXR holds the radiance: an explicit --exposure would scale it)
    run("render", d / "scene.obj", "-t", d / "shadowed.prt.npz", "-l", tmp_path / "ambient.npz",
        "-o", tmp_path / "ambient.exr", *flags)
    direct, vis = sun_reference(scene["mesh"], look_at(**CAMERA), lights, parse_rotation(rotate),
                                W, H)
    linear = read_image(tmp_path / "ambient.exr")[:, :, :3] + direct
    ref = encode_display(linear, exposure=-4.0, tonemap_kind="aces")
    page = Page(browser, site_server.url_of(name))
    try:
        assert page.eval("window.prtError") is None
        got = page.capture()
        assert page.problems() == []
    finally:
        page.close()
    mask = scene["mask"]
    shadow = mask & (vis < 0.999)
    assert shadow.sum() > 50, "the test scene has no visible shadow"
    assert_equal_images(got, ref, mask & ~shadow, f"sun of {half_angle_deg}°, lit")
    err = np.abs(got[..., :3].astype(int) - ref[..., :3].astype(int))[shadow].mean()
    assert err <= SHADOW_MEAN_TOL, f"in the shadow: mean {err:.2f} levels"
    print(f"\nsun of {half_angle_deg}°, in the shadow: mean {err:.2f}")
    # the shadow is really there: the umbra is much darker than the lit plane beside it
    umbra = mask & (vis < 0.01)
    assert umbra.sum() > 10 and got[umbra][:, 1].mean() < 0.7 * got[mask & (vis > 0.999)][:, 1].mean()


def test_the_sh_background_grid_equals_prts_sh_reconstruction(main_page):
    """shgrid.js tabulates Σ l_i Y_i at the lat-long's texel centres and at both poles."""
    from prt_cli import sh
    from prt_cli.envmap import latlong_dir

    rng = np.random.default_rng(3)
    for bands, (w, h) in ((1, (8, 4)), (5, (24, 12)), (16, (64, 32)), (32, (96, 48))):
        c = rng.normal(size=(bands * bands, 3))
        got = np.array(main_page.eval(
            "async ([c, w, h]) => Array.from((await import('./shgrid.js')).shGrid(c, w, h))",
            [c.ravel().tolist(), w, h])).reshape(h + 2, w, 3)
        u = (np.arange(w) + 0.5) / w
        v = np.concatenate([[0.0], (np.arange(h) + 0.5) / h, [1.0]])
        want = sh.reconstruct(c, latlong_dir(u[None, :], v[:, None]).reshape(-1, 3))
        err = np.max(np.abs(got - want.reshape(h + 2, w, 3))) / np.max(np.abs(want))
        assert err <= GRID_TOL, f"{bands} bands: {err:.3g}"


def test_orbit_pan_zoom_and_typed_angles(main_page):
    page = main_page.page
    main_page.eval("(s) => prtView.set(s)", {"euler": [0, 0, 0]})
    page.click("#reset-view")
    start = main_page.eval("prtView.state()")["camera"]
    dist = lambda c: float(np.linalg.norm(np.subtract(c["origin"], c["target"])))  # noqa: E731
    box = page.locator("#canvas").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 40, y + 10, steps=4)
    page.mouse.up()
    orbit = main_page.eval("prtView.state()")["camera"]
    assert orbit["target"] == start["target"]                       # turns about the target
    assert abs(dist(orbit) - dist(start)) < 1e-9 * dist(start)
    assert np.linalg.norm(np.subtract(orbit["origin"], start["origin"])) > 0.1
    page.mouse.wheel(0, -200)
    page.wait_for_function("(d) => { const c = prtView.state().camera; return Math.hypot("
                           "...c.origin.map((v, i) => v - c.target[i])) < d; }", arg=dist(orbit))
    zoom = main_page.eval("prtView.state()")["camera"]
    page.keyboard.down("Control")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 30, y, steps=3)
    page.mouse.up()
    page.keyboard.up("Control")
    pan = main_page.eval("prtView.state()")["camera"]
    assert np.linalg.norm(np.subtract(pan["target"], zoom["target"])) > 1e-3   # moved …
    np.testing.assert_allclose(np.subtract(pan["origin"], pan["target"]),      # … not turned
                               np.subtract(zoom["origin"], zoom["target"]), atol=1e-9)
    # typed Euler angles set the rotation of `--rotate RX,RY,RZ`
    for axis, value in zip("xyz", ("12", "-40", "7.5")):
        page.fill(f"#rot{axis}", value)
        page.dispatch_event(f"#rot{axis}", "change")
    from prt_cli.rotation import rotation_from_euler

    r = np.array(main_page.eval("prtView.state()")["rotation"]).reshape(3, 3)
    np.testing.assert_allclose(r, rotation_from_euler([12, -40, 7.5]), atol=1e-12)
    page.click("#reset-view")
    assert main_page.eval("prtView.state()")["camera"]["origin"] == start["origin"]
    assert main_page.problems() == []
