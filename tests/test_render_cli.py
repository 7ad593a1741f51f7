"""``prt render`` through the CLI: outputs, timings, turntables, and every bad input → one line, exit 2."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from PIL import Image

from prt_cli import sh
from prt_cli.formats import save_lighting, save_transport
from prt_cli.imageio import read_image
from prt_cli.meshio import load_mesh

#: White furnace through the whole CLI and an EXR file (float32 throughout).
FURNACE_TOL = 1e-5


def write_obj(path, v, f, n):
    lines = [f"v {a:.9g} {b:.9g} {c:.9g}" for a, b, c in v]
    lines += [f"vn {a:.9g} {b:.9g} {c:.9g}" for a, b, c in n]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def closed_form_transport(normals, n_bands):
    a = sh.per_coeff(sh.clamped_cosine_factors(n_bands)) / math.pi
    return sh.eval_sh(normals, n_bands) * a


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("render_cli")
    s = trimesh.creation.icosphere(subdivisions=2)
    write_obj(d / "ball.obj", s.vertices, s.faces, s.vertices)
    s2 = trimesh.creation.icosphere(subdivisions=1)
    write_obj(d / "other.obj", s2.vertices, s2.faces, s2.vertices)
    mesh = load_mesh(d / "ball.obj")
    save_transport(d / "ball.prt.npz", closed_form_transport(mesh.normals, 3),
                   dict(mode="unshadowed", fingerprint=mesh.fingerprint,
                        n_faces=mesh.n_faces))
    moved = mesh.vertices.copy()
    moved[0] *= 1.01
    from prt_cli.formats import mesh_fingerprint

    save_transport(d / "moved.prt.npz", closed_form_transport(mesh.normals, 3),
                   dict(mode="unshadowed", fingerprint=mesh_fingerprint(moved, mesh.faces)))
    c = np.zeros((16, 3))
    c[0] = math.sqrt(4 * math.pi)
    save_lighting(d / "white.npz", c, dict(source="constant"))
    c2 = c.copy()
    c2[3] = [-1.0, 0.0, 1.0]
    save_lighting(d / "light.npz", c2, dict(source="test"))
    np.savez(d / "nocoeffs.npz", format=np.array("prt-lighting"), version=np.array(1),
             bands=np.array(4))
    np.savez(d / "foreign.npz", x=np.arange(3))
    np.savez(d / "pickled.npz", format=np.array("prt-lighting"), version=np.array(1),
             coeffs=np.array([{"a": 1}], dtype=object))
    return d


def base_args(scene, out, light="white.npz", transport="ball.prt.npz", mesh="ball.obj"):
    return ["render", scene / mesh, "--transport", scene / transport, "--light", scene / light,
            "-o", out, "--width", 32, "--height", 24]


def assert_one_line_error(res, *needles):
    assert res.exit_code == 2, res.output
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and err.startswith("prt: "), err
    assert "Traceback" not in res.output
    for n in needles:
        assert str(n) in err, err


def test_render_writes_exr_that_passes_the_white_furnace(prt, scene, tmp_path):
    out = tmp_path / "furnace.exr"
    res = prt(*base_args(scene, out), "--background", "transparent", "--spp", 2)
    assert res.exit_code == 0, res.output
    assert "time: load" in res.stdout and "rays" in res.stdout and f"wrote {out}" in res.stdout
    img = read_image(out)
    assert img.shape == (24, 32, 4)
    cov = img[..., 3] > 0
    assert cov.sum() > 100
    np.testing.assert_allclose(img[cov][:, :3], 0.8, atol=FURNACE_TOL)


def test_opaque_background_writes_rgb_png(prt, scene, tmp_path):
    out = tmp_path / "x.png"
    res = prt(*base_args(scene, out, light="light.npz"), "--background", "color:0,0,1",
              "--exposure", -1, "--tonemap", "aces")
    assert res.exit_code == 0, res.output
    img = np.asarray(Image.open(out))
    assert img.shape == (24, 32, 3)
    assert tuple(img[0, 0]) == (0, 0, 255) or img[0, 0, 2] > 200   # blue corner (tone mapped)


def test_band_mismatch_is_reported(prt, scene, tmp_path):
    res = prt(*base_args(scene, tmp_path / "b.exr", light="white.npz"))
    assert res.exit_code == 0
    assert "lighting has 4 bands, transport 3: rendering with the first 3" in res.stdout


def test_turntable_writes_numbered_frames_gif_and_sheet(prt, scene, tmp_path):
    out = tmp_path / "turn" / "f.png"
    out.parent.mkdir()
    res = prt(*base_args(scene, out, light="light.npz"), "--frames", 3, "--spin-axis", "y",
              "--gif", "--sheet")
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in out.parent.iterdir())
    assert names == ["f.gif", "f_0000.png", "f_0001.png", "f_0002.png", "f_sheet.png"]
    gif = Image.open(out.parent / "f.gif")
    assert gif.n_frames == 3
    a, b = (np.asarray(Image.open(out.parent / f"f_000{k}.png"), float) for k in (0, 1))
    assert np.abs(a - b).mean() > 0.5                           # the light moved
    assert "per frame" in res.stdout


def test_camera_looking_at_nothing_warns_and_still_writes(prt, scene, tmp_path):
    out = tmp_path / "empty.png"
    res = prt(*base_args(scene, out), "--camera-origin", "0,0,5", "--camera-target", "0,0,9")
    assert res.exit_code == 0
    assert "warning: the camera sees nothing" in res.stderr
    assert out.exists()


def test_camera_inside_the_mesh_warns(prt, scene, tmp_path):
    res = prt(*base_args(scene, tmp_path / "in.png"), "--camera-origin", "0,0,0.1",
              "--camera-target", "0,0,1")
    assert res.exit_code == 0 and "inside the mesh" in res.stderr


def test_transport_of_another_mesh_is_refused(prt, scene, tmp_path):
    out = tmp_path / "m.png"
    res = prt(*base_args(scene, out, mesh="other.obj"))
    assert_one_line_error(res, "ball.prt.npz", "other.obj", "vertices")
    assert not out.exists()


def test_transport_with_another_fingerprint_is_refused(prt, scene, tmp_path):
    out = tmp_path / "m.png"
    res = prt(*base_args(scene, out, transport="moved.prt.npz"))
    assert_one_line_error(res, "moved.prt.npz", "ball.obj", "fingerprint")
    assert not out.exists()


@pytest.mark.parametrize("light,needle", [("nocoeffs.npz", "coeffs"),
                                          ("foreign.npz", "not a prt file"),
                                          ("pickled.npz", "pickle"),
                                          ("ball.prt.npz", "prt-transport"),
                                          ("missing.npz", "no such file")])
def test_bad_lighting_files_are_refused(prt, scene, tmp_path, light, needle):
    out = tmp_path / "l.png"
    res = prt(*base_args(scene, out, light=light))
    assert_one_line_error(res, light, needle)
    assert not out.exists()


@pytest.mark.parametrize("extra,needle", [
    (["--width", 0], "--width"),
    (["--height", -5], "--height"),
    (["--width", 100000], "--width"),
    (["--width", 8192, "--height", 8192, "--spp", 64], "samples"),
    (["--width", 16385], "--width"),
    (["--width", 16384, "--height", 16384], "Mpx"),
    (["--exposure", 2000], "--exposure"),
    (["--exposure", -65], "--exposure"),
    (["--exposure", "nan"], "--exposure"),
    (["--seed", -1, "--spp", 4], "--seed"),
    (["--seed", 2**63, "--spp", 4], "--seed"),
    (["--frames", 1000, "--width", 640, "--height", 480, "--gif"], "--gif"),
    (["--frames", 400, "--width", 640, "--height", 480, "--sheet"], "--sheet"),
    (["--gamma", 0, "--env", "sky.exr"], "--gamma"),
    (["--layout", "sideways", "--env", "sky.exr"], "--layout must be one of"),
    # the old spellings still parse, and the message teaches the one every subcommand uses
    (["--env-gamma", 0, "--env", "sky.exr"], "--gamma"),
    (["--env-layout", "sideways", "--env", "sky.exr"], "--layout must be one of"),
    (["--camera-up", "0,0,0"], "--camera-up 0,0,0 is zero"),
    (["--spp", 0], "--spp"),
    (["--fov", 0], "--fov"),
    (["--camera-origin", "1,2"], "--camera-origin"),
    (["--camera-origin", "0,0,0", "--camera-target", "0,0,0"], "same point"),
    (["--camera-up", "0,0,1", "--camera-origin", "0,0,3", "--camera-target", "0,0,0"], "parallel"),
    (["--background", "plaid"], "--background"),
    (["--background", "env"], "--env"),
    (["--rotate", "y:ninety"], "--rotate"),
    (["--spin-axis", "0,0,0", "--frames", 2], "--spin-axis"),
    (["--frames", 0], "--frames"),
    (["--albedo", "2,0,0"], "--albedo"),
    (["--threads", 0], "--threads"),
    (["--light-samples", 0], "--light-samples must be a whole number from 1 to 1024"),
    (["--light-samples", 5000], "--light-samples"),
    (["--light-samples", "many"], "--light-samples"),
])
def test_bad_options_are_one_line_errors(prt, scene, tmp_path, extra, needle):
    out = tmp_path / "o.png"
    res = prt(*base_args(scene, out), *extra)
    assert_one_line_error(res, needle)
    assert "np.float64" not in res.stderr
    assert not out.exists() and not list(tmp_path.iterdir())


def test_unknown_output_extension_is_refused(prt, scene, tmp_path):
    out = tmp_path / "o.bmp"
    res = prt(*base_args(scene, out))
    assert_one_line_error(res, "o.bmp", "extension")
    assert not list(tmp_path.iterdir())


def test_a_missing_output_folder_is_created_and_removed_when_the_render_fails(prt, scene,
                                                                            tmp_path):
    res = prt(*base_args(scene, tmp_path / "new" / "o.png"))
    assert res.exit_code == 0, res.output
    assert (tmp_path / "new" / "o.png").exists()
    res = prt(*base_args(scene, tmp_path / "other" / "deep" / "o.png",
                         transport=tmp_path / "none.npz"))
    assert_one_line_error(res, "none.npz")
    assert not (tmp_path / "other").exists()


def test_help_has_a_worked_example(prt):
    res = prt("render", "--help")
    assert res.exit_code == 0
    assert "prt render bunny.obj -t bunny.prt.npz -l light.npz -o bunny.png" in res.output
    for opt in ("--camera-origin", "--background", "--tonemap", "--frames", "--spin-axis",
                "--gif", "--rotate", "--exposure", "--albedo", "--threads", "--seed"):
        assert opt in res.output


def test_quiet_prints_nothing(prt, scene, tmp_path):
    res = prt(*base_args(scene, tmp_path / "q.png"), "-q")
    assert res.exit_code == 0 and res.output == ""


def test_real_process_exit_code_and_no_traceback(scene, tmp_path):
    out = tmp_path / "p.png"
    args = [str(a) for a in base_args(scene, out, mesh="other.obj")]
    res = subprocess.run([sys.executable, "-m", "prt_cli.cli", *args], capture_output=True,
                         text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "ball.prt.npz" in res.stderr and not out.exists()


def assert_one_warning(res, *needles):
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("prt: warning: "), res.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.parametrize("ext", [".jpg", ".hdr", ".pfm"])
def test_transparent_background_into_a_format_without_alpha_warns(prt, scene, tmp_path, ext):
    out = tmp_path / f"t{ext}"
    res = prt(*base_args(scene, out), "--background", "transparent")
    assert res.exit_code == 0, res.output
    assert_one_warning(res, ext, "alpha")
    assert read_image(out).shape[2] == 3


def test_transparent_background_into_png_keeps_alpha_silently(prt, scene, tmp_path):
    out = tmp_path / "t.png"
    res = prt(*base_args(scene, out), "--background", "transparent")
    assert res.exit_code == 0 and res.stderr == ""
    assert np.asarray(Image.open(out)).shape == (24, 32, 4)


def write_env(path, pixels):
    from prt_cli.imageio import write_image

    write_image(path, np.asarray(pixels, dtype=np.float32))


def test_env_whose_layout_cannot_be_told_names_renders_option(prt, scene, tmp_path):
    env = tmp_path / "odd.exr"
    write_env(env, np.ones((20, 30, 3)))
    out = tmp_path / "o.png"
    res = prt(*base_args(scene, out), "--env", env)
    assert_one_line_error(res, "odd.exr", "pass --layout")
    assert "--env-layout" not in res.stderr and not out.exists()


def test_env_layout_is_passed_to_the_loader(prt, scene, tmp_path):
    env = tmp_path / "square.exr"                      # 1:1 → auto = angular
    write_env(env, np.ones((16, 16, 3)))
    out = tmp_path / "o.exr"
    res = prt(*base_args(scene, out), "--env", env, "--env-layout", "latlong")
    assert_one_line_error(res, "square.exr")          # a 1:1 image is no lat-long map
    assert not out.exists()
    res = prt(*base_args(scene, out), "--env", env, "--env-layout", "angular")
    assert res.exit_code == 0, res.output


def test_env_gamma_decodes_an_8bit_background(prt, scene, tmp_path):
    env = tmp_path / "grey.png"
    Image.fromarray(np.full((16, 32, 3), 128, np.uint8)).save(env)
    corner = {}
    for gamma in (None, 1.0, 2.0):
        out = tmp_path / f"g{gamma}.exr"
        extra = [] if gamma is None else ["--env-gamma", gamma]
        res = prt(*base_args(scene, out), "--env", env, *extra)
        assert res.exit_code == 0, res.output
        corner[gamma] = read_image(out)[0, 0, :3]
    v = 128 / 255
    srgb = ((v + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(corner[None], srgb, rtol=1e-5)
    np.testing.assert_allclose(corner[1.0], v, rtol=1e-5)
    np.testing.assert_allclose(corner[2.0], v * v, rtol=1e-5)


def test_env_with_nan_pixels_is_shown_clamped_with_one_warning(prt, scene, tmp_path):
    img = np.full((16, 32, 3), 0.5)
    img[3, 4] = np.nan
    img[5, 6, 1] = -1.0
    env = tmp_path / "nan.exr"
    write_env(env, img)
    out = tmp_path / "o.exr"
    res = prt(*base_args(scene, out), "--env", env)
    assert res.exit_code == 0, res.output
    assert_one_warning(res, "nan.exr", "2 NaN/Inf or negative pixel(s)")
    assert "--sanitize" not in res.stderr
    assert np.all(np.isfinite(read_image(out)))


def test_env_without_env_background_is_ignored_with_a_warning(prt, scene, tmp_path):
    out = tmp_path / "o.png"
    res = prt(*base_args(scene, out), "--env", tmp_path / "never-read.exr",
              "--background", "sh")
    assert res.exit_code == 0, res.output
    assert_one_warning(res, "--env", "ignored")


def test_mesh_warnings_name_the_mesh_file(prt, scene, tmp_path):
    obj = tmp_path / "mat.obj"
    obj.write_text("mtllib missing.mtl\n" + (scene / "ball.obj").read_text())
    out = tmp_path / "o.png"
    res = prt(*base_args(tmp_path, out, mesh="mat.obj", light=scene / "white.npz",
                         transport=scene / "ball.prt.npz"))
    assert res.exit_code == 0, res.output
    assert_one_warning(res, f"{obj}: ", "missing.mtl")


def test_output_that_is_an_input_is_refused(prt, scene, tmp_path):
    tex = tmp_path / "tex.png"
    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(tex)
    before = tex.read_bytes()
    res = prt(*base_args(scene, tex), "--texture", tex)
    assert_one_line_error(res, "tex.png")
    assert tex.read_bytes() == before


def test_ctrl_c_during_a_turntable_leaves_no_frames_and_keeps_old_ones(scene, tmp_path):
    """A real SIGINT to a real process: exit 130, no frame of this run, no temporaries, and
    the frames of an earlier run untouched."""
    import os
    import signal
    import time

    old = {}
    for name in ("f_0000.png", "f_0001.png"):
        (tmp_path / name).write_bytes(b"earlier run")
        old[name] = b"earlier run"
    args = [str(a) for a in base_args(scene, tmp_path / "f.png", light="light.npz")]
    proc = subprocess.Popen([sys.executable, "-m", "prt_cli.cli", *args, "--frames", "5000",
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 60
        # Wait until several frames sit in the folder as temporaries, then interrupt.
        while len([p for p in tmp_path.iterdir() if p.name.startswith(".")]) < 5:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no frames were written within 60 s"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)
    assert {n: (tmp_path / n).read_bytes() for n in old} == old


def test_a_lighting_with_a_sun_renders_its_shadow_through_the_cli(prt, tmp_path):
    """A sphere over a plane under a sun light alone: the ground under the sphere is black
    (rays find the sphere), the sunlit ground is L·E(n)·ρ/π exactly, and the summary says so."""
    from prt_cli import scenes
    from prt_cli.lights import Lights, solid_angle
    from prt_cli.render import cap_irradiance

    v, f, n = scenes.merge(scenes.icosphere(2, 0.5, (0, 1.0, 0)), scenes.plane_part(8, 4.0, 0.0))
    write_obj(tmp_path / "s.obj", v, f, n)
    mesh = load_mesh(tmp_path / "s.obj")
    save_transport(tmp_path / "s.prt.npz", np.zeros((len(v), 1), np.float32),
                   dict(mode="shadowed", fingerprint=mesh.fingerprint, n_faces=mesh.n_faces))
    alpha = math.radians(0.27)
    save_lighting(tmp_path / "sun.npz", np.zeros((1, 3)), {},
                  Lights([[0.0, 1.0, 0.0]], [[10.0, 10.0, 10.0]], [solid_angle(alpha)]))
    out = tmp_path / "o.exr"
    res = prt("render", tmp_path / "s.obj", "-t", tmp_path / "s.prt.npz", "-l",
              tmp_path / "sun.npz", "-o", out, "--camera-origin", "0,6,0.001", "--camera-target",
              "0,0,0", "--fov", 30, "--width", 64, "--height", 64, "--albedo", "1,1,1",
              "--background", "color:0,0,0", "--light-samples", 8)
    assert res.exit_code == 0, res.output
    assert "+ 1 light (8 shadow rays each per sample)" in res.stdout
    img = read_image(out)[..., :3]
    lit = 10.0 * cap_irradiance(1.0, alpha) / math.pi
    corner = img[2, 2]                            # bare ground, far from the sphere
    np.testing.assert_allclose(corner, lit, rtol=1e-5)
    # looking straight down the sun's axis, the sphere hides its own shadow; its top is lit
    # (its interpolated normal a little off +y there: n·d ≈ 0.998)
    assert np.all(img[32, 32] >= 0.99 * lit) and np.all(img <= lit * (1 + 1e-5))
    # seen from aside, the shadow is black
    res = prt("render", tmp_path / "s.obj", "-t", tmp_path / "s.prt.npz", "-l",
              tmp_path / "sun.npz", "-o", out, "--camera-origin", "0,1.5,5", "--camera-target",
              "0,0,0", "--width", 64, "--height", 48, "--albedo", "1,1,1", "-q",
              "--background", "color:0,0,0")
    img = read_image(out)[..., :3]
    assert res.exit_code == 0 and img.max() == pytest.approx(lit, rel=1e-5)
    assert (img[..., 0] == 0).sum() > 50          # the shadow on the ground (and the underside)
