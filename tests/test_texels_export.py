"""`prt export MESH -t TEXELS.npz -l LIGHT -o scene.glb|.obj|.ply`: the atlas as a UV set, the
baked lighting as a texture through it, the lightmap and the transport as EXR beside it —
checked against the per-texel shader's own rows, and the GLB by Khronos glTF-Validator."""

from __future__ import annotations

import numpy as np
import pytest

from interop_clients import validate_glb
from prt_cli import atlas, scenes
from prt_cli.export import baked_texels
from prt_cli.formats import Lighting, load_transport
from prt_cli.formats.gltf import accessor_array, read_glb
from prt_cli.imageio import read_image
from prt_cli.meshio import load_mesh
from test_texels_cli import write_obj


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """A sphere on a 2-triangle ground, with UVs of its own that overlap (so xatlas makes the
    atlas and the mesh's UVs stay TEXCOORD_0), baked per texel; a lighting with a sun."""
    from click.testing import CliRunner

    from prt_cli.cli import cli

    tmp = tmp_path_factory.mktemp("texel-export")
    v, f, n = scenes.sphere_on_plane(1, 2)
    uv = np.c_[0.5 + 0.4 * v[:, 0] / 3.0, 0.5 + 0.4 * v[:, 2] / 3.0]
    mesh_path = write_obj(tmp / "scene.obj", v, f, n, uv)
    run = lambda *a: CliRunner().invoke(cli, [str(x) for x in a], catch_exceptions=False)
    t_path = tmp / "scene.texels.prt.npz"
    assert run("bake", mesh_path, "-o", t_path, "--texels", 32, "--samples", 32, "--bands", 3,
               "--mode", "interreflected", "-q").exit_code == 0
    assert run("sky", "-o", tmp / "sky.exr", "--width", 64, "-q").exit_code == 0
    light = tmp / "sky.light.npz"
    assert run("project", tmp / "sky.exr", "-o", light, "--bands", 3, "-q").exit_code == 0
    return tmp, mesh_path, t_path, light, run


def test_the_glb_carries_the_atlas_and_its_baked_texture_and_validates(baked):
    tmp, mesh_path, t_path, light, run = baked
    out = tmp / "scene.glb"
    r = run("export", mesh_path, "-t", t_path, "-l", light, "-o", out, "--exposure", "-4")
    assert r.exit_code == 0, r.output
    assert (tmp / "scene.lightmap.exr").exists() and (tmp / "scene.transport.exr").exists()
    report = validate_glb(out)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    doc, binary = read_glb(out)
    prim = doc["meshes"][0]["primitives"][0]
    mesh = load_mesh(mesh_path)
    t = load_transport(t_path)
    assert set(prim["attributes"]) == {"POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1"}
    base = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
    assert base["texCoord"] == 1 and "KHR_materials_unlit" in doc["extensionsUsed"]
    # TEXCOORD_0 the mesh's own UVs, TEXCOORD_1 the atlas's, per corner, glTF's t = 1 − v
    own = accessor_array(doc, binary, prim["attributes"]["TEXCOORD_0"])
    np.testing.assert_allclose(own, mesh.corner_uv.reshape(-1, 2) * [1, -1] + [0, 1], atol=1e-6)
    at = accessor_array(doc, binary, prim["attributes"]["TEXCOORD_1"])
    np.testing.assert_allclose(at, t.arrays["atlas_uv"].reshape(-1, 2) * [1, -1] + [0, 1],
                               atol=1e-6)
    # The float lightmap is the shader's rows (plus the sun's direct light) in the atlas.
    from prt_cli.formats import load_lighting

    lm = baked_texels(mesh, t, load_lighting(light))
    exr = read_image(tmp / "scene.lightmap.exr")[..., :3]
    np.testing.assert_allclose(exr, lm.light, rtol=1e-6, atol=1e-7)
    tr = read_image(tmp / "scene.transport.exr")
    assert tr.shape == (32, 32, 9)
    rows = t.arrays["texel_rows"]
    np.testing.assert_array_equal(tr[rows >= 0], t.transport[rows[rows >= 0]])
    assert np.all(tr[rows < 0] == 0)


def test_the_lightmap_is_the_shaders_rows_and_the_sun_adds_its_direct_light(baked):
    tmp, mesh_path, t_path, light, run = baked
    from prt_cli.formats import load_lighting
    from prt_cli.render.surface import resolve_surface
    from prt_cli.render.texel import TexelShader

    mesh, t, lighting = load_mesh(mesh_path), load_transport(t_path), load_lighting(light)
    assert len(lighting.lights) == 1
    shader = TexelShader(resolve_surface(mesh, "vertex"), t)
    rows = t.arrays["texel_rows"]
    from prt_cli.lights import Lights

    sh_only = Lighting(lighting.coeffs, lighting.meta, None, Lights.none())
    lm = baked_texels(mesh, t, sh_only)
    np.testing.assert_allclose(lm.light[rows >= 0],
                               shader.row_light(lighting.coeffs)[rows[rows >= 0]], rtol=1e-6)
    albedo = atlas.texel_albedo(atlas.Atlas.of_transport(t, mesh), mesh)
    np.testing.assert_allclose(lm.color[rows >= 0], (lm.light[rows >= 0] *
                                                     albedo[rows[rows >= 0]]), rtol=1e-5)
    with_sun = baked_texels(mesh, t, lighting)
    gain = with_sun.light - lm.light
    cov = t.arrays["coverage"] > 0
    # the sun's direct light (≥ 0) and its bounce through T − T⁰ (3-band SH: may ring a little)
    assert gain[cov].min() > -0.05 * gain[cov].max() and gain[cov].max() > 2 * lm.light[cov].mean()


def test_obj_and_ply_carry_the_atlas_uvs_beside_their_lightmaps(baked):
    tmp, mesh_path, t_path, light, run = baked
    t = load_transport(t_path)
    for name in ("lit.obj", "lit.ply"):
        r = run("export", mesh_path, "-t", t_path, "-l", light, "-o", tmp / name)
        assert r.exit_code == 0, r.output
        stem = tmp / name.split(".")[0]
        for side in (".lightmap.exr", ".transport.exr", ".lightmap.png"):
            assert (tmp / f"{stem.name}{side}").exists(), side
    back = load_mesh(tmp / "lit.obj")
    np.testing.assert_allclose(back.corner_uv, t.arrays["atlas_uv"], atol=1e-6)
    assert back.texture is not None and back.texture.shape == (32, 32, 3)
    import trimesh

    ply = trimesh.load(tmp / "lit.ply", process=False)
    assert len(ply.faces) == len(t.arrays["atlas_uv"])


def test_a_texel_export_without_a_lighting_is_one_line(baked):
    tmp, mesh_path, t_path, light, run = baked
    r = run("export", mesh_path, "-t", t_path, "-o", tmp / "nolight.glb")
    assert r.exit_code == 2 and "bakes its lighting into textures" in r.output
    assert not (tmp / "nolight.glb").exists() and not (tmp / "nolight.lightmap.exr").exists()


def test_the_suns_direct_light_on_open_texels_is_the_closed_form():
    """Texels of a sphere that face a small sun, with nothing between: their light is
    L·sin²α·(n·d) (the cap's irradiance over π) to float32 rounding — their shadow rays leave
    ε off the flat triangle along its unit normal, as prt render's do, and hit nothing."""
    from prt_cli.atlas.bake import bake_texels
    from prt_cli.lights import Lights
    from prt_cli.render.surface import resolve_surface
    from prt_cli.render.texel import TexelShader

    # a millimetre-sized scene: the offset must be ε along a unit normal whatever the
    # triangles' area (ε·2A would be far below float32's spacing here: acne)
    v, f, nv = scenes.sphere_on_plane(3, 2)
    mesh = scenes.to_mesh(v * 1e-3, f, nv)
    a = atlas.build_atlas(mesh, 128)
    t = bake_texels(mesh, a, "shadowed", 3, 16, seed=1)
    t = load_transport_of(t)
    d = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    omega = 1e-3
    sun = Lights(d[None], np.array([[100.0, 80.0, 60.0]]), np.array([omega]))
    lm = baked_texels(mesh, t, Lighting(np.zeros((9, 3)), {}, None, sun))
    points = atlas.texel_points(a, mesh, t.meta["epsilon"])
    n = points.normals / np.linalg.norm(points.normals, axis=1, keepdims=True)
    cos = n @ d
    # on the sphere (above the ground) and facing the sun, far from its terminator
    open_ = (points.positions[:, 1] > 0.05e-3) & (cos > 0.5)
    assert open_.sum() > 500
    sin2 = 1.0 - (1.0 - omega / (2 * np.pi)) ** 2
    want = sun.radiance[0] * sin2 * cos[open_, None]
    rows = t.arrays["texel_rows"]
    got = np.zeros((t.transport.shape[0], 3))
    cov = t.arrays["coverage"] > 0
    got[rows[cov]] = lm.light[cov]
    np.testing.assert_allclose(got[open_], want, rtol=2e-5)
    assert TexelShader(resolve_surface(mesh, "vertex"), t).bands == 3


def load_transport_of(res):
    from prt_cli.formats import Transport

    return Transport(res.transport, {**res.meta, "kind": res.kind}, None, res.arrays)


def test_a_texel_export_with_light_bands_and_of_a_glossy_texel_bake(baked, tmp_path):
    """The lights' bounce light at more bands goes through the lightmap as through prt
    render; a glossy-texel bake exports its diffuse part, and says so."""
    tmp, mesh_path, t_path, light, run = baked
    for extra, name in ((["--mode", "interreflected", "--light-bands", 6, "--two-sided"],
                         "lb"), (["--mode", "glossy"], "gl")):
        t = tmp_path / f"{name}.npz"
        r = run("bake", mesh_path, "-o", t, "--texels", 32, "--samples", 16, "--bands", 3,
                *extra, "-q")
        assert r.exit_code == 0, r.output
        r = run("export", mesh_path, "-t", t, "-l", light, "-o", tmp_path / f"{name}.glb")
        assert r.exit_code == 0, r.output
        assert validate_glb(tmp_path / f"{name}.glb")["issues"]["numErrors"] == 0
    assert "diffuse part of the glossy transport" in r.output


def test_texel_export_options_are_judged_against_the_texel_target(baked, tmp_path):
    """--env and --specular-size mean a glTF environment, which a per-texel GLB does not
    hold: refused before any map is read, in one line."""
    tmp, mesh_path, t_path, light, run = baked
    for extra in (["--env", tmp / "sky.exr"], ["--specular-size", 16]):
        r = run("export", mesh_path, "-t", t_path, "-l", light, "-o", tmp_path / "x.glb",
                *extra)
        assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output
        assert not (tmp_path / "x.glb").exists()


def test_prt_info_describes_a_texel_exports_files(baked):
    tmp, mesh_path, t_path, light, run = baked
    assert run("export", mesh_path, "-t", t_path, "-l", light, "-o", tmp / "info.obj",
               "-q").exit_code == 0
    r = run("info", tmp / "info.lightmap.exr")
    assert r.exit_code == 0 and "white surface" in r.output, r.output
    r = run("info", tmp / "info.transport.exr")
    assert r.exit_code == 0 and "3 bands" in r.output, r.output
    r = run("info", tmp / "info.obj")
    assert r.exit_code == 0 and "per face corner" in r.output, r.output
    # an environment map is still refused as one, with the command that projects it
    r = run("info", tmp / "sky.exr")
    assert r.exit_code == 2 and "prt project" in r.output
