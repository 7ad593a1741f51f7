"""What an earlier step knew, the later steps know: the map a lighting was projected from (the
background of render and view, the specular cube of a glTF export), the texture a bake was
given, a --weld bake's welded normals; and what prt says about a mesh before it bakes it.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from prt_cli import render as R
from prt_cli import scenes
from prt_cli.formats import load_lighting, load_transport, save_lighting
from prt_cli.imageio import read_image, write_image
from prt_cli.meshio import load_mesh


def run(*args, code=0):
    from prt_cli.cli import cli

    r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert r.exit_code == code, r.output
    return r


def write_obj(path, v, f, uv=None):
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    if uv is not None:
        lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
        lines += [f"f {i}/{i} {j}/{j} {k}/{k}" for i, j, k in f + 1]
    else:
        lines += [f"f {i} {j} {k}" for i, j, k in f + 1]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture
def project(tmp_path):
    """A project folder: maps/sky.exr (a lat-long with a sun), models/ball.obj (a sphere on a
    plane), its lighting and transport under out/."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "models").mkdir()
    run("sky", "-o", tmp_path / "maps" / "sky.exr", "--width", 64)
    v, f, _ = scenes.sphere_on_plane(subdivisions=1, plane_n=6)
    write_obj(tmp_path / "models" / "ball.obj", v, f)
    run("project", tmp_path / "maps" / "sky.exr", "-o", tmp_path / "out" / "sky.npz",
        "--bands", 3, "-q")
    run("bake", tmp_path / "models" / "ball.obj", "-o", tmp_path / "out" / "ball.prt.npz",
        "--mode", "unshadowed", "--bands", 3, "-q")
    return tmp_path


def render_args(d, out, light="sky.npz", *extra):
    return ["render", d / "models" / "ball.obj", "-t", d / "out" / "ball.prt.npz", "-l",
            d / "out" / light, "-o", out, "--width", 40, "--height", 30, "--exposure", -6,
            *extra]


# --------------------------------------------------------------------------- the recorded map

def test_the_background_is_the_map_the_lighting_came_from(project):
    d = project
    r = run(*render_args(d, d / "auto.exr"))
    assert "background env (sky.exr)" in r.output
    run(*render_args(d, d / "given.exr", "sky.npz", "--background", "env", "--env",
                     d / "maps" / "sky.exr"))
    np.testing.assert_array_equal(read_image(d / "auto.exr"), read_image(d / "given.exr"))


def test_a_face_folders_recorded_map_is_its_background_as_faces(project):
    # prt project records the identity rotation when none is given: the folder must then be
    # shown as its faces, not as a lat-long it does not have (which once failed in render).
    from prt_cli.envmap import load_envmap

    d = project
    sky = load_envmap(d / "maps" / "sky.exr")
    faces = d / "maps" / "cube"
    faces.mkdir()
    size = 16
    u = (np.arange(size) + 0.5) / size * 2 - 1
    a, b = np.meshgrid(u, -u)
    one = np.ones_like(a)
    # posx … negz as conventions §3 orders them (a direction per texel of each face)
    frames = {"posx": (one, b, -a), "negx": (-one, b, a), "posy": (a, one, -b),
              "negy": (a, -one, b), "posz": (a, b, one), "negz": (-a, b, -one)}
    for name, (x, y, z) in frames.items():
        dirs = np.stack([x, y, z], -1).reshape(-1, 3)
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        write_image(faces / f"{name}.exr", sky.lookup(dirs).reshape(size, size, 3))
    run("project", faces, "-o", d / "out" / "cube.npz", "--bands", 3, "-q")
    r = run(*render_args(d, d / "auto.exr", "cube.npz"))
    assert "background env (cube)" in r.output
    run(*render_args(d, d / "given.exr", "cube.npz", "--background", "env", "--env", faces))
    np.testing.assert_array_equal(read_image(d / "auto.exr"), read_image(d / "given.exr"))


def test_a_moved_project_still_finds_its_map_through_the_relative_record(project, tmp_path_factory):
    moved = tmp_path_factory.mktemp("moved") / "p"
    shutil.copytree(project, moved)
    shutil.rmtree(project / "maps")                    # the absolute record is gone
    lit = load_lighting(moved / "out" / "sky.npz")
    assert os.path.isabs(lit.meta["source"]) and lit.meta["source_relative"] == "../maps/sky.exr"
    r = run(*render_args(moved, moved / "a.exr"))
    assert "background env (sky.exr)" in r.output and r.stderr == ""


def test_a_recorded_map_that_is_gone_is_one_line_and_the_lighting_is_drawn_instead(project):
    d = project
    os.remove(d / "maps" / "sky.exr")
    r = run(*render_args(d, d / "a.exr"))
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "sky.exr" in lines[0] and "cannot be read" in lines[0]
    assert "background sh" in r.output
    # --background env without a map of either kind is refused, saying why
    r = run(*render_args(d, d / "b.exr", "sky.npz", "--background", "env"), code=2)
    assert "--background env needs --env FILE" in r.stderr and "sky.exr" in r.stderr


@pytest.mark.parametrize("what", ["replaced", "fifo", "not-text", "device"])
def test_a_changed_or_hostile_record_is_one_line_naming_it(project, what):
    d = project
    lit = load_lighting(d / "out" / "sky.npz")
    meta = dict(lit.meta)
    if what == "replaced":                      # same size, other light: not this map
        write_image(d / "maps" / "sky.exr", read_image(d / "maps" / "sky.exr") * 3.0)
        needle = "has changed"
    elif what == "fifo":
        os.remove(d / "maps" / "sky.exr")
        os.mkfifo(d / "maps" / "sky.exr")
        needle = "sky.exr"
    elif what == "not-text":
        meta["source_relative"] = np.arange(3)
        needle = "'source_relative' is not text"
    else:
        meta.pop("source_relative")
        meta["source"] = "/dev/zero"
        needle = "/dev/zero"
    save_lighting(d / "out" / "rec.npz", lit.coeffs, meta, lit.lights)
    r = run(*render_args(d, d / "a.png", "rec.npz"))
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "background sh" in r.output


def test_the_recorded_exposure_scale_and_rotation_are_the_backgrounds_too(project):
    """`prt project --rotate y:90 --exposure 1 --scale 0.5` lit the lighting with the map turned
    and scaled: its background is that map, not the file as stored."""
    d = project
    run("project", d / "maps" / "sky.exr", "-o", d / "out" / "turned.npz", "--bands", 3,
        "--rotate", "y:90", "--exposure", 1, "--scale", 0.5, "-q")
    shown, why = R.recorded_map(load_lighting(d / "out" / "turned.npz"))
    assert shown is not None, why
    from prt_cli.envmap import latlong_directions, load_envmap
    from prt_cli.rotation import parse_rotation

    env = load_envmap(d / "maps" / "sky.exr")
    rot = parse_rotation("y:90")
    dirs = latlong_directions(32, 16).reshape(-1, 3)
    np.testing.assert_allclose(shown.lookup(dirs), env.lookup(dirs @ rot) * 1.0, rtol=0.08,
                               atol=0.05 * float(env.image.mean()))


def test_the_sh_background_of_a_lighting_without_a_record_draws_its_sun_as_a_disc(project):
    d = project
    lit = load_lighting(d / "out" / "sky.npz")
    assert len(lit.lights) == 1
    save_lighting(d / "out" / "bare.npz", lit.coeffs, {}, lit.lights)
    r = run(*render_args(d, d / "a.exr", "bare.npz"))
    assert "background sh" in r.output and r.stderr == ""


# --------------------------------------------------------------------------- the bake's texture

@pytest.fixture
def textured(tmp_path):
    """A UV-mapped plane whose material names no texture, a texture beside it, and a lighting."""
    v, f = scenes.grid(6, 2.0, 0.0)
    uv = (v[:, [0, 2]] + 1.0) / 2.0
    write_obj(tmp_path / "plane.obj", v, f, uv)
    tex = np.zeros((16, 16, 3), np.float32)
    tex[:, :8] = (0.9, 0.2, 0.1)
    tex[:, 8:] = (0.1, 0.3, 0.9)
    write_image(tmp_path / "albedo.exr", tex)
    run("sky", "-o", tmp_path / "sky.exr", "--width", 32, "--lighting", tmp_path / "sky.npz",
        "--bands", 3)
    return tmp_path


def test_a_texture_given_to_the_bake_is_used_by_render_view_and_export(textured):
    d = textured
    run("bake", d / "plane.obj", "-o", d / "out" / "plane.prt.npz", "--mode", "unshadowed",
        "--bands", 3, "--texture", d / "albedo.exr")
    meta = load_transport(d / "out" / "plane.prt.npz").meta
    assert meta["texture_relative"] == "../albedo.exr"
    base = ["render", d / "plane.obj", "-t", d / "out" / "plane.prt.npz", "-l", d / "sky.npz",
            "--width", 32, "--height", 24, "--exposure", -6, "--camera", "0,60"]
    r = run(*base, "-o", d / "recorded.exr")
    assert "texture" in r.output and "albedo.exr" in r.output and "as given to the bake" in r.output
    assert "texture albedo" in r.output
    run(*base, "-o", d / "given.exr", "--texture", d / "albedo.exr")
    np.testing.assert_array_equal(read_image(d / "recorded.exr"), read_image(d / "given.exr"))
    r = run("view", d / "plane.obj", "-t", d / "out" / "plane.prt.npz", "-l", d / "sky.npz",
            "-o", d / "site", "--width", 32, "--height", 24)
    assert "as given to the bake" in r.output
    from prt_cli.viewer import read_data

    header, _ = read_data(d / "site" / "scene.prtv")
    assert header["texture"] is not None
    r = run("export", d / "plane.obj", "-t", d / "out" / "plane.prt.npz", "-l", d / "sky.npz",
            "-o", d / "plane.glb")
    assert "as given to the bake" in r.output and "base-colour texture" in r.output


def test_a_recorded_texture_that_is_gone_is_one_warning_and_the_render_goes_on(textured):
    d = textured
    run("bake", d / "plane.obj", "-o", d / "t.prt.npz", "--mode", "unshadowed", "--bands", 3,
        "--texture", d / "albedo.exr", "--reproducible")
    assert "texture" not in load_transport(d / "t.prt.npz").meta   # no absolute path
    os.remove(d / "albedo.exr")
    r = run("render", d / "plane.obj", "-t", d / "t.prt.npz", "-l", d / "sky.npz", "-o",
            d / "a.png", "--width", 16, "--height", 12)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "albedo.exr" in lines[0] and "pass --texture" in lines[0]


def test_the_glb_keeps_uvs_and_the_texture_and_names_each_vertexs_row(textured):
    from prt_cli.formats import gltf

    d = textured
    run("bake", d / "plane.obj", "-o", d / "t.prt.npz", "--mode", "unshadowed", "--bands", 3,
        "--texture", d / "albedo.exr", "-q")
    run("export", d / "plane.obj", "-t", d / "t.prt.npz", "-l", d / "sky.npz", "-o",
        d / "p.glb", "-q")
    doc, binary = gltf.read_glb(d / "p.glb")
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    rows = gltf.accessor_array(doc, binary, attrs["_PRT_VERTEX"])[:, 0].astype(int)
    mesh = load_mesh(d / "plane.obj")
    np.testing.assert_array_equal(gltf.accessor_array(doc, binary, attrs["POSITION"]),
                                  mesh.vertices[rows].astype(np.float32))
    uv = gltf.accessor_array(doc, binary, attrs["TEXCOORD_0"])
    np.testing.assert_allclose(uv[:, 1], 1.0 - mesh.uv[rows, 1], atol=1e-6)   # glTF: v down
    material = doc["materials"][0]["pbrMetallicRoughness"]
    texture = doc["textures"][material["baseColorTexture"]["index"]]
    assert doc["images"][texture["source"]]["name"] == "albedo"


# --------------------------------------------------------------------------- weld and advice

def _split_cube(path):
    """A cube whose faces do not share vertices (24 rows, 8 positions), as STL and many
    exporters write hard edges."""
    import trimesh

    c = trimesh.creation.box()
    v = c.vertices[c.faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    write_obj(path, v, f)
    return v, f


def test_duplicated_positions_get_one_line_and_weld_shares_their_rows(tmp_path):
    v, f = _split_cube(tmp_path / "cube.obj")
    r = run("bake", tmp_path / "cube.obj", "-o", tmp_path / "a.prt.npz", "--samples", 16,
            "--bands", 3)
    advice = [ln for ln in r.stderr.splitlines() if "repeat another's position" in ln]
    assert len(advice) == 1 and "--weld" in advice[0]
    r = run("bake", tmp_path / "cube.obj", "-o", tmp_path / "w.prt.npz", "--samples", 16,
            "--bands", 3, "--weld")
    assert "repeat another's position" not in r.stderr and "welded 28 of 36" in r.output
    t = load_transport(tmp_path / "w.prt.npz")
    mesh = load_mesh(tmp_path / "cube.obj")
    assert t.n_vertices == 36 and t.fingerprint == mesh.fingerprint and t.meta["welded"] == 28
    for p in np.unique(v, axis=0):
        same = np.flatnonzero((v == p).all(axis=1))
        assert len(same) > 1
        for k in same[1:]:
            np.testing.assert_array_equal(t.transport[k], t.transport[same[0]])
    # render says it shades with the welded normals, as the bake saw them
    run("sky", "-o", tmp_path / "sky.exr", "--width", 32, "--lighting", tmp_path / "s.npz",
        "--bands", 3)
    r = run("render", tmp_path / "cube.obj", "-t", tmp_path / "w.prt.npz", "-l",
            tmp_path / "s.npz", "-o", tmp_path / "c.png", "--width", 16, "--height", 12)
    assert "normals welded at the 28 shared positions" in r.output


def test_a_coarse_mesh_gets_one_line_and_a_lone_flat_patch_none(tmp_path):
    _split_cube(tmp_path / "cube.obj")
    r = run("bake", tmp_path / "cube.obj", "-o", tmp_path / "c.prt.npz", "--samples", 16,
            "--weld")
    coarse = [ln for ln in r.stderr.splitlines() if "coarse for 6 bands" in ln]
    assert len(coarse) == 1 and "--texels" in coarse[0]
    write_obj(tmp_path / "tri.obj", np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]),
              np.array([[0, 1, 2]]))
    r = run("bake", tmp_path / "tri.obj", "-o", tmp_path / "t.prt.npz", "--samples", 16)
    assert "coarse" not in r.stderr


def test_a_refused_option_is_one_line_without_advice(tmp_path):
    _split_cube(tmp_path / "cube.obj")
    r = run("bake", tmp_path / "cube.obj", "-o", tmp_path / "c.prt.npz", "--bands", 40, code=2)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("prt: --bands must be") and "--weld" not in r.stderr


def test_unreferenced_vertices_are_reported_once(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n")
    m = load_mesh(p)
    assert m.n_unreferenced == 1 and m.n_zero_normals == 0
    assert [r for r in m.repairs() if "normal" in r] == []


# --------------------------------------------------------------------------- a newcomer's mistakes

@pytest.mark.parametrize("command", ["info", "render"])
def test_an_environment_map_where_a_lighting_belongs_says_to_project_it(tmp_path, command):
    write_image(tmp_path / "sky.hdr", np.ones((8, 16, 3), np.float32))
    if command == "info":
        r = run("info", tmp_path / "sky.hdr", code=2)
    else:
        v, f, _ = scenes.sphere_on_plane(subdivisions=1, plane_n=2)
        write_obj(tmp_path / "m.obj", v, f)
        run("bake", tmp_path / "m.obj", "-o", tmp_path / "m.prt.npz", "--mode", "unshadowed",
            "-q")
        r = run("render", tmp_path / "m.obj", "-t", tmp_path / "m.prt.npz", "-l",
                tmp_path / "sky.hdr", "-o", tmp_path / "o.png", code=2)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "is an environment map, not a lighting file" in lines[0]
    assert f"prt project {tmp_path / 'sky.hdr'} -o sky.light.npz" in lines[0]


def test_the_python_apis_defaults_are_the_command_lines():
    import inspect

    import click

    from prt_cli.cli import cli
    from prt_cli.conventions import DEFAULT_BANDS
    from prt_cli.envmap import project_file
    from prt_cli.export import export_mesh
    from prt_cli.transport import bake

    ctx = click.Context(cli)
    option = {name: {p.name: p.default for p in cli.get_command(ctx, name).params}
              for name in ("project", "bake", "sky", "render", "export")}
    assert option["project"]["bands"] == option["bake"]["bands"] == option["sky"]["bands"] \
        == DEFAULT_BANDS
    assert inspect.signature(project_file).parameters["n_bands"].default == DEFAULT_BANDS
    sig = inspect.signature(bake).parameters
    assert sig["n_bands"].default == DEFAULT_BANDS
    assert sig["samples"].default == option["bake"]["samples"]
    assert sig["bounces"].default == option["bake"]["bounces"]
    assert inspect.signature(R.render).parameters["background"].default \
        == option["render"]["background"] == "auto"
    assert option["render"]["exposure"] == "auto" and option["render"]["tonemap"] == "aces"
    assert inspect.signature(export_mesh).parameters["exposure"].default \
        == option["export"]["exposure"] == "auto"
    for name in ("project", "bake", "render", "view", "export", "prefilter"):
        assert "progress" in {p.name for p in cli.get_command(ctx, name).params}, name


def test_a_ply_of_colours_baked_with_lights_says_nothing_of_folding_them(project):
    """PLY keeps colours only; they hold the lights' direct light exactly, so no note may say
    the lights were folded into SH (they were not: PLY holds no SH)."""
    d = project
    assert len(load_lighting(d / "out" / "sky.npz").lights) == 1
    r = run("export", d / "models" / "ball.obj", "-t", d / "out" / "ball.prt.npz", "-l",
            d / "out" / "sky.npz", "-o", d / "ball.ply")
    assert "SH only" not in r.stderr and "folded" not in r.stderr
    assert "colours' exposure auto" in r.output
