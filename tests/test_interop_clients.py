"""prt's exports read by the real clients, run here: three.js and Babylon.js under node,
Khronos glTF-Validator, and Blender's glTF importer (tests/interop_clients.py; `make test`
installs them). An export is only done when the client shows the same numbers as prt.

The lighting is a `prt sky` map projected by `prt project` (procedural, so these tests need no
shared asset); the meshes are prt's procedural scenes and the tiny v1 test mesh.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from interop_clients import blender_import, node_json, validate_glb
from prt_cli import sh
from prt_cli.envmap import latlong_dir
from prt_cli.formats import Lighting, gltf, load_lighting, load_transport, threejs
from prt_cli.lights import Lights
from prt_cli.meshio import load_mesh

V1 = Path(__file__).parent / "data" / "v1"

#: three.js's SphericalHarmonics3 constants are printed to 6 significant digits (0.886227 for
#: π·Y00 = 0.88622693), ≤ 6e-7 relative each; getIrradianceAt's sums of 9 such terms, where
#: E can be small beside them, reach 3.0e-6 (docs/accuracy.md), so 1e-5.
THREEJS_REL_TOL = 1e-5
#: Babylon's FromPolynomial constants (0.376127, 0.376126, 1.34567, 0.977204 …) have 6 digits;
#: relative to E/π they reach 2.2e-5 on the test sky, where E/π is small beside its terms.
BABYLON_REL_TOL = 5e-5
#: Babylon's own cube-map projection (CubeMapToSphericalPolynomialTools) uses texel centres
#: (midpoint rule, O(h²): ~1e-4 on 32² faces of a smooth map) and has 0.886277 for π·Y00 =
#: 0.886227 (+5.6e-5 in the DC term); prt integrates each texel exactly.
BABYLON_CUBE_TOL = 2e-3
#: Babylon's glTF loader makes its SphericalPolynomial with FromHarmonics, which keeps the
#: harmonics it was given: preScaledHarmonics are then H itself, exact to rounding (measured
#: 1.3e-15), not a round trip through the 6-digit polynomial constants.
BABYLON_GLTF_TOL = 1e-12
#: Blender keeps COLOR_0 as an 8-bit sRGB colour attribute, converted by its own sRGB code:
#: measured within 0.504 of a step of exact rounding, so one step is the bound.
BLENDER_COLOR_STEP = 1.0 / 255 + 1e-6


def _cli(*args):
    from prt_cli.cli import cli

    r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r


def _irradiance_over_pi(coeffs, normals):
    """prt's E(n)/π of a lighting on its first 3 bands, (N, 3)."""
    return sh.reconstruct(sh.irradiance_coeffs(np.asarray(coeffs)[:9]), normals) / np.pi


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A sky, its 3-band lighting, a procedural mesh and its transport."""
    from prt_cli import scenes

    d = tmp_path_factory.mktemp("interop")
    _cli("sky", "-o", d / "sky.exr", "--width", 128, "--sun-elevation", 40, "--sun-azimuth", 30,
         "--scale", 0.05)
    _cli("-q", "project", d / "sky.exr", "-o", d / "light.npz", "--bands", 3)
    v, f, n = scenes.sphere_on_plane(subdivisions=2, plane_n=8)
    _write_obj(d / "mesh.obj", v, f, n)
    _cli("-q", "bake", d / "mesh.obj", "-o", d / "mesh.prt.npz", "--mode", "shadowed",
         "--samples", 32, "--bands", 4, "--albedo", "0.8,0.6,0.4")
    return d


def _write_obj(path, v, f, n):
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
    lines += [f"vn {x:.9g} {y:.9g} {z:.9g}" for x, y, z in n]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f]
    Path(path).write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- three.js

def test_threejs_objectloader_and_get_irradiance_at_match_prt(scene, tmp_path):
    _cli("-q", "export", scene / "light.npz", "--to", "threejs", "-o", tmp_path / "probe.json")
    normals = sh.fibonacci_sphere(200)
    (tmp_path / "q.json").write_text(json.dumps({"normals": normals.tolist()}))
    r = node_json("threejs_probe.mjs", tmp_path / "probe.json", tmp_path / "q.json",
                  out=tmp_path / "r.json")
    assert r["revision"] == "187" and r["type"] == "LightProbe"
    theirs = np.array(r["irradiance"])
    # three.js holds SH only: it receives the whole map, the sun of the sky folded in (§7)
    ours = np.pi * _irradiance_over_pi(load_lighting(scene / "light.npz").whole(), normals)
    assert ours.min() > 0
    rel = np.abs(theirs - ours) / np.abs(ours)
    assert rel.max() <= THREEJS_REL_TOL, rel.max()


def test_threejs_equirect_option_lines_up_with_threejs_equirect_uv(scene, tmp_path):
    """three.js samples an equirect background at equirectUv(d); prt's lat-long shows the same
    pixel along R⁻¹d. The --equirect probe must then give E_prt(R⁻¹d) at d."""
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    _cli("-q", "export", scene / "light.npz", "--to", "threejs", "--equirect", "-o",
         tmp_path / "probe.json")
    (tmp_path / "q.json").write_text(json.dumps({"normals": dirs.tolist(),
                                                 "directions": dirs.tolist()}))
    r = node_json("threejs_probe.mjs", tmp_path / "probe.json", tmp_path / "q.json",
                  out=tmp_path / "r.json")
    assert "atan2( dir.z, dir.x )" in r["equirectUvSource"]          # three's own text ran
    uv = np.array(r["equirectUv"])
    # three.js's v runs up (top of the image = 1), prt's row index down (conventions §3)
    seen_by_prt = latlong_dir(uv[:, 0], 1.0 - uv[:, 1])
    back = dirs @ threejs.EQUIRECT_ROTATION                            # rows: R⁻¹ d
    np.testing.assert_allclose(seen_by_prt, back, atol=1e-9)
    assert np.abs(seen_by_prt - dirs).max() > 0.5                      # the rotation matters
    coeffs = load_lighting(scene / "light.npz").whole()                 # SH only: folded
    ours = np.pi * _irradiance_over_pi(coeffs, back)
    rel = np.abs(np.array(r["irradiance"]) - ours) / np.abs(ours)
    assert rel.max() <= THREEJS_REL_TOL, rel.max()


# --------------------------------------------------------------------------- glTF-Validator

def _clean(report) -> None:
    issues = report["issues"]
    bad = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, bad


def test_gltf_validator_environment_glb(scene, tmp_path):
    out = tmp_path / "env.glb"
    _cli("-q", "export", scene / "light.npz", "--to", "gltf", "--env", scene / "sky.exr",
         "--specular-size", 32, "-o", out)
    report = validate_glb(out)
    _clean(report)
    doc, _ = gltf.read_glb(out)
    ibl = doc["extensions"]["EXT_lights_image_based"]["lights"][0]
    assert len(ibl["specularImages"]) == 3 and ibl["specularImageSize"] == 32
    assert all(len(m) == 6 for m in ibl["specularImages"])


def test_babylons_gltf_loader_reads_the_image_based_light(scene, tmp_path):
    """Babylon's own EXT_lights_image_based loader (@babylonjs/loaders) on prt's GLB."""
    out = tmp_path / "env.glb"
    _cli("-q", "export", scene / "light.npz", "--to", "gltf", "--env", scene / "sky.exr",
         "--specular-size", 32, "-o", out)
    normals = np.concatenate([np.eye(3), -np.eye(3), sh.fibonacci_sphere(200)])
    (tmp_path / "q.json").write_text(json.dumps(
        {"normals": (normals * np.array([-1.0, 1.0, 1.0])).tolist()}))      # Babylon's frame
    r = node_json("babylon_gltf.mjs", out, tmp_path / "q.json", out=tmp_path / "r.json")
    assert r["name"] == "prt environment" and r["level"] == 1
    assert r["mips"] == 3 and r["faces"] == [6, 6, 6]
    assert r["lodScale"] == pytest.approx((3 - 1) / 5)                     # log2(32) = 5
    ours = _irradiance_over_pi(load_lighting(scene / "light.npz").coeffs, normals)
    rel = np.abs(np.array(r["irradiance"]) - ours) / np.abs(ours)
    assert rel.max() <= BABYLON_GLTF_TOL, rel.max()


def test_gltf_validator_mesh_glb_with_transport_colours_lights_and_ibl(scene, tmp_path):
    out = tmp_path / "mesh.glb"
    _cli("-q", "export", scene / "mesh.obj", "-t", scene / "mesh.prt.npz", "-l",
         scene / "light.npz", "--env", scene / "sky.exr", "--specular-size", 16,
         "--rotate", "y:45", "-o", out)
    _clean(validate_glb(out))
    # lights reach KHR_lights_punctual (the API: lighting files from the light split)
    mesh = load_mesh(scene / "mesh.obj")
    t = load_transport(scene / "mesh.prt.npz")
    lit = Lighting(load_lighting(scene / "light.npz").coeffs, {}, None,
                   Lights([[0.0, 0.8, 0.6], [0.0, -1.0, 0.0]], [[50.0, 40, 30], [1.0, 1, 1]],
                          [6.8e-5, 0.01]))
    gltf.write_glb(tmp_path / "lights.glb", mesh=mesh, transport=t, lighting=lit)
    _clean(validate_glb(tmp_path / "lights.glb"))


def test_a_glossy_bake_exports_its_diffuse_part_and_lights_to_a_valid_glb(scene, tmp_path):
    """A glossy bake (raw, and CPCA) to GLB: glTF-Validator finds no problem; the transport
    attributes are the bake's diffuse part bit for bit, COLOR_0 and _PRT_RADIANCE the colours
    of that diffuse part with the sun's diffuse light (the same file saved as a shadowed
    diffuse transport exports the same numbers), the sun a KHR_lights_punctual light; the
    export and the file say that the glossy part is not in it."""
    from prt_cli.formats import save_transport

    _cli("-q", "project", scene / "sky.exr", "-o", scene / "sun.npz", "--bands", 4)
    assert len(load_lighting(scene / "sun.npz").lights) == 1
    for extra in ((), ("--compress", "8:2")):
        name = "cpca" if extra else "glossy"
        _cli("-q", "bake", scene / "mesh.obj", "-o", scene / f"{name}.prt.npz", "--mode",
             "glossy", "--samples", 32, "--bands", 4, *extra)
        g = load_transport(scene / f"{name}.prt.npz")
        save_transport(tmp_path / "diffuse.prt.npz", g.transport, dict(g.meta, mode="shadowed"),
                       kind="diffuse")
        outs, said = {}, {}
        for what, t in (("glossy", scene / f"{name}.prt.npz"),
                        ("diffuse", tmp_path / "diffuse.prt.npz")):
            outs[what] = tmp_path / f"{name}-as-{what}.glb"
            said[what] = _cli("export", scene / "mesh.obj", "-t", t, "-l", scene / "sun.npz",
                              "-o", outs[what]).output
        r = said["glossy"]
        assert f"a {g.kind} transport: the GLB holds its diffuse part" in r, r
        assert "its glossy part, view-dependent, is not in glTF" in r
        assert "GLB holds its diffuse part" not in said["diffuse"]
        _clean(validate_glb(outs["glossy"]))
        docs = {w: gltf.read_glb(p) for w, p in outs.items()}
        doc, binary = docs["glossy"]
        prim = doc["meshes"][0]["primitives"][0]["attributes"]
        meta = doc["meshes"][0]["extras"]["prt"]["transport"]
        assert meta["kind"] == g.kind and "diffuse part only" in meta["holds"]
        back = gltf.attributes_to_transport(
            {a: gltf.accessor_array(doc, binary, i) for a, i in prim.items()
             if a.startswith("_PRT_T")}, 16, False)
        np.testing.assert_array_equal(back, g.transport)
        d_doc, d_bin = docs["diffuse"]
        d_prim = d_doc["meshes"][0]["primitives"][0]["attributes"]
        for a in ("COLOR_0", "_PRT_RADIANCE"):
            np.testing.assert_array_equal(gltf.accessor_array(doc, binary, prim[a]),
                                          gltf.accessor_array(d_doc, d_bin, d_prim[a]))
        assert len(doc["extensions"]["KHR_lights_punctual"]["lights"]) == 1


def test_gltf_validator_per_channel_transport(tmp_path):
    out = tmp_path / "rgb.glb"
    _cli("-q", "export", V1 / "tiny.obj", "-t", V1 / "tiny.interreflected.prt.npz", "-o", out)
    _clean(validate_glb(out))
    doc, binary = gltf.read_glb(out)
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    t = load_transport(V1 / "tiny.interreflected.prt.npz")
    last = -(-t.bands ** 2 // 4) - 1
    assert {f"_PRT_T{c}{k}" for c in "RGB" for k in range(last + 1)} == {
        a for a in attrs if a.startswith("_PRT_T")}
    back = gltf.attributes_to_transport(
        {a: gltf.accessor_array(doc, binary, i) for a, i in attrs.items()}, t.bands ** 2, True)
    np.testing.assert_array_equal(back, t.transport)


# --------------------------------------------------------------------------- Blender

def test_blender_imports_the_same_positions_colours_and_transport(scene, tmp_path):
    out = tmp_path / "mesh.glb"
    _cli("-q", "export", scene / "mesh.obj", "-t", scene / "mesh.prt.npz", "-l",
         scene / "light.npz", "-o", out, "--exposure", "-1")
    doc, binary = gltf.read_glb(out)
    prim = doc["meshes"][0]["primitives"][0]["attributes"]
    ours_pos = gltf.accessor_array(doc, binary, prim["POSITION"])
    ours_col = gltf.accessor_array(doc, binary, prim["COLOR_0"])
    mesh = load_mesh(scene / "mesh.obj")
    np.testing.assert_array_equal(ours_pos, mesh.vertices.astype(np.float32))
    b = blender_import(out, tmp_path / "blender.json")
    (m,) = b["meshes"]
    pos = np.array(m["positions"])
    np.testing.assert_allclose(pos, ours_pos, atol=1e-6 * float(np.abs(ours_pos).max()))
    # COLOR_0: Blender's "Color" attribute, 8-bit sRGB per face corner
    from prt_cli.imageio import linear_to_srgb

    want = linear_to_srgb(ours_col.astype(np.float64))
    for v, corners in enumerate(m["colors"]):
        assert corners, f"vertex {v} has no corner colour"
        np.testing.assert_allclose(np.array(corners), np.broadcast_to(want[v], (len(corners), 3)),
                                   atol=BLENDER_COLOR_STEP)
    # the custom attributes: kept as point-domain float colour attributes, values exact
    names = [n for n in prim if n.startswith("_PRT")]
    assert set(m["custom"]) == set(names)
    for n in names:
        assert m["attributes"][n] == {"domain": "POINT", "data_type": "FLOAT_COLOR"}
        np.testing.assert_array_equal(np.array(m["custom"][n], np.float32),
                                      gltf.accessor_array(doc, binary, prim[n]))


def test_blender_imports_split_off_lights_as_suns(scene, tmp_path):
    mesh = load_mesh(scene / "mesh.obj")
    t = load_transport(scene / "mesh.prt.npz")
    d = np.array([0.3, 0.8, -0.52])
    d /= np.linalg.norm(d)
    lit = Lighting(load_lighting(scene / "light.npz").coeffs, {}, None,
                   Lights([d], [[50.0, 40, 30]], [6.8e-5]))
    gltf.write_glb(tmp_path / "lights.glb", mesh=mesh, transport=t, lighting=lit)
    b = blender_import(tmp_path / "lights.glb", tmp_path / "blender.json")
    (light,) = b["lights"]
    assert light["type"] == "SUN"
    np.testing.assert_allclose(light["direction"], -d, atol=1e-6)   # it shines along −d
    np.testing.assert_allclose(light["color"], [1.0, 0.8, 0.6], atol=1e-6)


# --------------------------------------------------------------------------- Babylon

def test_babylon_reads_the_sky_export_as_prts_irradiance(scene, tmp_path):
    _cli("-q", "export", scene / "light.npz", "--to", "babylon", "-o", tmp_path / "b.json")
    normals = np.concatenate([np.eye(3), -np.eye(3), sh.fibonacci_sphere(200)])
    (tmp_path / "q.json").write_text(json.dumps(
        {"normals": (normals * np.array([-1.0, 1.0, 1.0])).tolist()}))
    r = node_json("babylon_sh.mjs", tmp_path / "b.json", tmp_path / "q.json",
                  out=tmp_path / "r.json")
    # Babylon's .json holds SH only: the sky's sun is folded in (conventions §7)
    ours = _irradiance_over_pi(load_lighting(scene / "light.npz").whole(), normals)
    rel = np.abs(np.array(r["irradiance"]) - ours) / np.abs(ours)
    assert rel.max() <= BABYLON_REL_TOL, rel.max()


def test_babylon_spherical_polynomial_evaluates_to_prt_irradiance(tmp_path):
    """prt's Babylon export read by Babylon's own .env reader, evaluated as its PBR shader
    does; and Babylon's own projection of the same cube faces agrees."""
    from prt_cli.envmap import EnvMap, project_envmap
    from prt_cli.envmap.cube import FACE_NAMES, FACE_TABLE, Face
    from prt_cli.prefilter import cube_directions

    n = 32
    d = cube_directions(n)
    # a smooth, positive, asymmetric radiance (every band and sign matters)
    rad = (1.5 + 0.9 * d[..., 0] + 0.4 * d[..., 1] - 0.3 * d[..., 2] + 0.5 * d[..., 0] * d[..., 2]
           + 0.3 * (d[..., 0] ** 2 - d[..., 1] ** 2))
    faces_rgb = np.stack([rad, 0.8 * rad + 0.1, 1.2 * rad], axis=-1).astype(np.float32)
    faces = [Face(name, faces_rgb[k], *FACE_TABLE[name]) for k, name in enumerate(FACE_NAMES)]
    env = EnvMap("faces", "x", faces=faces)
    coeffs = project_envmap(env, 3)
    from prt_cli.formats import save_lighting

    save_lighting(tmp_path / "l.npz", coeffs)
    _cli("-q", "export", tmp_path / "l.npz", "--to", "babylon", "-o", tmp_path / "b.json")
    faces_rgb.astype("<f4").tofile(tmp_path / "faces.f32")
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    normals = np.concatenate([axes, sh.fibonacci_sphere(200)])
    babylon_n = normals * np.array([-1.0, 1.0, 1.0])                  # Babylon's frame
    (tmp_path / "q.json").write_text(json.dumps({"normals": babylon_n.tolist()}))
    r = node_json("babylon_sh.mjs", tmp_path / "b.json", tmp_path / "q.json",
                  tmp_path / "faces.f32", n, out=tmp_path / "r.json")
    assert "vSphericalL1_1*(normal.y)" in r["shaderExpression"]
    ours = _irradiance_over_pi(coeffs, normals)
    theirs = np.array(r["irradiance"])
    rel = np.abs(theirs - ours) / np.abs(ours)
    assert rel[:6].max() <= BABYLON_REL_TOL and rel.max() <= BABYLON_REL_TOL, rel.max()
    cube = np.array(r["cubeIrradiance"])
    assert (np.abs(cube - ours) / np.abs(ours)).max() <= BABYLON_CUBE_TOL
    # the polynomial prt writes is what Babylon's FromHarmonics makes of prt's harmonics
    doc = json.loads((tmp_path / "b.json").read_text())
    for k, v in r["fromHarmonics"].items():
        scale = max(np.abs(v).max(), 1e-3)
        # Babylon's 0.886277 (for π·Y00 = 0.886227) enters xx, yy, zz: 5.6e-5 relative
        assert np.abs(np.array(doc["irradiance"][k]) - v).max() <= 1e-4 * scale, k
    # Babylon's polynomial branch is not E/π: FromHarmonics convolves again (docs/interop.md)
    assert np.abs(np.array(r["polynomial"]) - ours).max() > 0.05


def test_a_textured_glb_is_valid_and_blender_imports_its_uvs_and_texture(tmp_path):
    """A mesh with an albedo texture keeps it: TEXCOORD_0, the base-colour texture, vertices
    split at UV seams with _PRT_VERTEX naming their rows — glTF-Validator finds nothing to
    say and Blender imports the UV map, the image and the positions."""
    from PIL import Image

    from prt_cli import scenes

    v, f = scenes.grid(5, 2.0, 0.0)
    uv = (v[:, [0, 2]] + 1.0) / 2.0
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
    # a seam: the last column's corners on the right use u + 1 (another UV, the same vertex)
    lines += [f"vt {a + 1:.6f} {b:.6f}" for a, b in uv]
    faces = []
    for tri in f + 1:
        tex = [i + (len(v) if k == 2 and tri[0] % 5 == 0 else 0) for k, i in enumerate(tri)]
        faces.append("f " + " ".join(f"{i}/{t}" for i, t in zip(tri, tex)))
    (tmp_path / "p.obj").write_text("\n".join(lines + faces) + "\n")
    tex = np.zeros((8, 16, 3), np.uint8)
    tex[:, :8] = (230, 60, 30)
    tex[:, 8:] = (30, 80, 230)
    Image.fromarray(tex).save(tmp_path / "albedo.png")
    _cli("sky", "-o", tmp_path / "sky.exr", "--width", 32, "--lighting", tmp_path / "sky.npz",
         "--bands", 3)
    _cli("-q", "bake", tmp_path / "p.obj", "-o", tmp_path / "p.prt.npz", "--mode", "unshadowed",
         "--bands", 3, "--texture", tmp_path / "albedo.png")
    _cli("-q", "export", tmp_path / "p.obj", "-t", tmp_path / "p.prt.npz", "-l",
         tmp_path / "sky.npz", "-o", tmp_path / "p.glb", "--specular-size", 8)
    _clean(validate_glb(tmp_path / "p.glb"))
    doc, binary = gltf.read_glb(tmp_path / "p.glb")
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    rows = gltf.accessor_array(doc, binary, attrs["_PRT_VERTEX"])[:, 0].astype(int)
    assert len(rows) > len(v)                           # split at the seam
    b = blender_import(tmp_path / "p.glb", tmp_path / "blender.json")
    (m,) = b["meshes"]
    assert m["uv_layers"] and m["materials"]
    assert [img["size"] for img in b["images"] if img["size"] == [16, 8]]
    pos = np.array(m["positions"])
    np.testing.assert_allclose(pos, v[rows], atol=1e-6)
