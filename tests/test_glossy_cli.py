"""`prt bake --mode glossy` and `prt render` of glossy transports: files, messages, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from conftest import sphere_over_box
from prt_cli.cli import cli
from prt_cli.formats import load_transport, read_npz, save_lighting
from prt_cli.meshio import load_mesh
from prt_cli.transport import glossy

#: float16 storage of the visibility (|v| ≤ √(2π), rounding ≤ 1.2e-3) against float32, as
#: a relative RMS over the rendered pixels: measured 1.1e-4 here.
FLOAT16_IMAGE_TOL = 1e-3


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def only_files(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def scene(tmp_path):
    """A sphere over a box (something to shadow), a 4-band light, and a glossy bake."""
    mesh = sphere_over_box(tmp_path / "scene.obj")
    light = tmp_path / "light.npz"
    c = np.zeros((16, 3))
    c[0] = 3.5
    c[2] = 1.5
    c[3] = (0.6, 0.2, -0.4)
    save_lighting(light, c, {})
    out = tmp_path / "g.npz"
    r = run("bake", mesh, "-o", out, "--mode", "glossy", "--samples", 64, "--bands", 4,
            "--no-progress")
    assert r.exit_code == 0, r.output
    return dict(mesh=mesh, light=light, glossy=out, r=r, folder=tmp_path)


def test_glossy_bake_writes_the_diffuse_part_and_the_visibility(scene):
    t = load_transport(scene["glossy"])
    mesh = load_mesh(scene["mesh"])
    assert t.kind == "glossy" and t.meta["mode"] == "glossy" and t.bands == 4
    v = t.arrays["visibility"]
    assert v.shape == (mesh.n_vertices, glossy.visibility_size(4)) and v.dtype == np.float32
    np.testing.assert_allclose(t.transport, glossy.diffuse_from_visibility(v, mesh.normals),
                               atol=2e-6)
    out = scene["r"].output
    assert "glossy transport" in out and "visibility" in out and "16x16 transfer matrix" in out
    # the lobes the bands hold, and the energy a sharper one loses (render.glossy.energy_beyond)
    assert "lobes 4 bands hold well: exponent <= 4" in out and "s=40 " in out


def test_glossy_bake_bytes_do_not_depend_on_threads(scene, tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    for out, threads in ((a, 1), (b, 2)):
        r = run("bake", scene["mesh"], "-o", out, "--mode", "glossy", "--samples", 32,
                "--bands", 3, "--threads", threads, "--reproducible", "-q")
        assert r.exit_code == 0, r.output
    assert a.read_bytes() == b.read_bytes()


def test_float16_storage_halves_the_visibility_and_renders_the_same(scene, tmp_path):
    half = tmp_path / "h.npz"
    r = run("bake", scene["mesh"], "-o", half, "--mode", "glossy", "--samples", 64,
            "--bands", 4, "--storage", "float16", "-q")
    assert r.exit_code == 0, r.output
    assert read_npz(half)["visibility"].dtype == np.float16
    assert half.stat().st_size < 0.75 * scene["glossy"].stat().st_size
    images = []
    for t in (scene["glossy"], half):
        out = tmp_path / f"{t.stem}.exr"
        r = run("render", scene["mesh"], "-t", t, "-l", scene["light"], "-o", out, "--width",
                48, "--height", 32, "--specular", 0.5, "--exponent", 4, "--background",
                "transparent", "-q")
        assert r.exit_code == 0, r.output
        from prt_cli.imageio import read_image

        images.append(read_image(out))
    a, b = images
    covered = a[..., 3] > 0
    err = np.sqrt(np.mean((a[covered] - b[covered]) ** 2)) / np.mean(a[covered][:, :3])
    assert err < FLOAT16_IMAGE_TOL


def test_compressed_bake_stores_the_cpca_form_and_renders_it(scene, tmp_path):
    out = tmp_path / "c.npz"
    r = run("bake", scene["mesh"], "-o", out, "--mode", "glossy", "--samples", 64,
            "--bands", 4, "--compress", "8:4", "--no-progress")
    assert r.exit_code == 0, r.output
    assert "CPCA 8 clusters x 4 components" in r.output and "matrix error" in r.output
    t = load_transport(out)
    assert t.kind == "glossy-cpca"
    assert t.arrays["cpca_basis"].shape == (8, 4, 49)
    assert (t.meta["cpca_clusters"], t.meta["cpca_components"]) == (8, 4)
    assert 0 < t.meta["cpca_error"] < 1
    img = tmp_path / "c.png"
    r = run("render", scene["mesh"], "-t", out, "-l", scene["light"], "-o", img,
            "--width", 32, "--height", 24)
    assert r.exit_code == 0, r.output
    assert img.exists()


def test_render_states_the_default_lobe_and_warns_of_a_sharp_one(scene, tmp_path):
    out = tmp_path / "a.png"
    r = run("render", scene["mesh"], "-t", scene["glossy"], "-l", scene["light"], "-o", out,
            "--width", 32, "--height", 24)
    assert r.exit_code == 0, r.output
    assert "default specular 0.2" in r.stderr and "exponent 4" in r.stderr
    r = run("render", scene["mesh"], "-t", scene["glossy"], "-l", scene["light"], "-o", out,
            "--width", 32, "--height", 24, "--specular", "0.3,0.3,0.2", "--exponent", "polished")
    assert r.exit_code == 0, r.output
    assert "default" not in r.stderr
    assert "exponent 40 is too sharp for 4 bands" in r.stderr and "% of the lobe's energy" \
        in r.stderr
    r = run("-q", "render", scene["mesh"], "-t", scene["glossy"], "-l", scene["light"], "-o",
            out, "--width", 32, "--height", 24, "--exponent", "satin")
    assert r.exit_code == 0 and r.output == ""


def test_a_lighting_with_split_off_lights_renders_their_highlight(scene, tmp_path):
    from prt_cli.lights import Lights, solid_angle

    with_lights = tmp_path / "lit.npz"
    c = read_npz(scene["light"])["coeffs"]
    d = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    save_lighting(with_lights, c, {}, Lights([d], [[30.0, 30.0, 30.0]],
                                             [float(solid_angle(np.radians(4.0)))]))
    images = []
    for light in (scene["light"], with_lights):
        out = tmp_path / f"{light.stem}.exr"
        r = run("render", scene["mesh"], "-t", scene["glossy"], "-l", light, "-o", out,
                "--width", 48, "--height", 36, "--specular", 0.5, "--exponent", 4,
                "--light-samples", 8, "--background", "color:0,0,0", "--camera", "0,20", "-q")
        assert r.exit_code == 0 and r.output == "", r.output
        from prt_cli.imageio import read_image

        images.append(read_image(out)[..., :3])
    # the light's diffuse and glossy light, on the mesh (the background is black in both)
    assert images[1].max() > images[0].max() + 0.1


@pytest.mark.parametrize("args, needle", [
    (("--exponent", 0), "--exponent"), (("--exponent", -2), "--exponent"),
    (("--exponent", "nan"), "--exponent"), (("--exponent", "inf"), "--exponent"),
    (("--exponent", 1e9), "--exponent"), (("--exponent", "shiny"), "--exponent"),
    (("--specular", "2,0,0"), "--specular"), (("--specular", "a"), "--specular"),
    (("--specular", "0.1,0.2"), "--specular"),
])
def test_bad_lobe_is_one_line_exit_2_and_nothing_written(scene, tmp_path, args, needle):
    out = tmp_path / "x.png"
    r = run("render", scene["mesh"], "-t", scene["glossy"], "-l", scene["light"], "-o", out,
            *args)
    assert r.exit_code == 2, r.output
    msg = r.output.strip()
    assert needle in msg and len(msg.splitlines()) == 1 and "Traceback" not in msg
    assert not out.exists()


def test_lobe_options_on_a_diffuse_transport_are_refused(scene, tmp_path):
    diffuse = tmp_path / "d.npz"
    assert run("bake", scene["mesh"], "-o", diffuse, "--samples", 8, "-q").exit_code == 0
    r = run("render", scene["mesh"], "-t", diffuse, "-l", scene["light"], "-o",
            tmp_path / "x.png", "--specular", 0.5)
    assert r.exit_code == 2 and "apply to a glossy transport" in r.output
    assert not (tmp_path / "x.png").exists()


def test_a_glossy_file_for_another_mesh_is_refused(scene, tmp_path):
    other = tmp_path / "other.obj"
    trimesh.creation.icosphere(subdivisions=1).export(other)
    r = run("render", other, "-t", scene["glossy"], "-l", scene["light"], "-o",
            tmp_path / "x.png")
    assert r.exit_code == 2 and "baked for another mesh" in r.output
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("args, needle", [
    (("--bands", 1), "--bands"), (("--bands", 9), "--bands"),
    (("--compress", "8"), "--compress"), (("--compress", "a:b"), "--compress"),
    (("--compress", "0:2"), "--compress"), (("--compress", "100000:2"), "--compress"),
    (("--compress", "4:49"), "--compress"), (("--storage", "float64"), "--storage"),
    # K beyond the mesh's vertices is named as such, not as the memory such a K would take
    (("--compress", "100000:2"), "clusters must be between 1 and the mesh's"),
    (("--compress", "4:2", "--storage", "float16"), "--storage applies to an uncompressed"),
])
def test_bad_glossy_bake_is_one_line_exit_2_and_no_file(scene, tmp_path, args, needle):
    out = tmp_path / "x.npz"
    r = run("bake", scene["mesh"], "-o", out, "--mode", "glossy", "--bands", 4,
            "--samples", 8, *args)
    assert r.exit_code == 2, r.output
    msg = r.output.strip()
    assert needle in msg and len(msg.splitlines()) == 1 and "Traceback" not in msg, msg
    assert not out.exists()


def test_bounces_outside_interreflected_mode_are_a_warning(scene, tmp_path):
    r = run("bake", scene["mesh"], "-o", tmp_path / "x.npz", "--mode", "glossy", "--bands", 3,
            "--samples", 8, "--bounces", 2)
    assert r.exit_code == 0
    assert "warning: --bounces applies to --mode interreflected; a glossy bake" in r.output


def test_glossy_options_without_glossy_mode_are_refused(scene, tmp_path):
    for args in (("--compress", "4:2"), ("--storage", "float16")):
        r = run("bake", scene["mesh"], "-o", tmp_path / "x.npz", *args)
        assert r.exit_code == 2 and "apply to --mode glossy" in r.output


def test_a_bake_that_cannot_fit_is_refused_up_front_with_its_size(scene, tmp_path, monkeypatch):
    from prt_cli import resources

    before = only_files(scene["folder"])
    monkeypatch.setattr(resources, "available_memory", lambda: 10_000)
    out = scene["folder"] / "x.npz"
    r = run("bake", scene["mesh"], "-o", out, "--mode", "glossy", "--compress", "4:2")
    assert r.exit_code == 2 and "of memory" in r.output and "are available" in r.output
    assert "without --compress" in r.output and len(r.output.strip().splitlines()) == 1
    monkeypatch.setattr(resources, "available_memory", lambda: None)
    monkeypatch.setattr(resources, "free_disk", lambda path: 1000)
    r = run("bake", scene["mesh"], "-o", out, "--mode", "glossy", "--bands", 8)
    assert r.exit_code == 2 and "on disk" in r.output and "float16 halves it" in r.output
    assert only_files(scene["folder"]) == before


def test_a_render_that_cannot_fit_is_refused_before_reading(scene, tmp_path, monkeypatch):
    from prt_cli import resources

    monkeypatch.setattr(resources, "available_memory", lambda: 10_000)
    out = tmp_path / "x.png"
    r = run("render", scene["mesh"], "-t", scene["glossy"], "-l", scene["light"], "-o", out)
    assert r.exit_code == 2 and "needs" in r.output and "--compress" in r.output
    assert not out.exists()


def test_ctrl_c_during_a_glossy_bake_leaves_nothing(scene, tmp_path, monkeypatch):
    from prt_cli import progress

    def interrupt(self, n=1):
        raise KeyboardInterrupt

    monkeypatch.setattr(progress.Progress, "update", interrupt)
    folder = tmp_path / "o"
    folder.mkdir()
    r = run("bake", scene["mesh"], "-o", folder / "x.npz", "--mode", "glossy", "--samples", 8)
    assert r.exit_code == 130
    assert only_files(folder) == []


def test_info_describes_a_glossy_file(scene):
    r = run("info", scene["glossy"])
    assert r.exit_code == 0, r.output
    assert "glossy" in r.output and "visibility" in r.output and "float32 (" in r.output
