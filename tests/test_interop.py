"""The exports to other tools, without their clients: each conversion against the worked example
(built here from first principles), Filament's and Unity's published shader formulas written out
independently, the glTF and PLY writers read back, what each target refuses or reduces, and
`prt info` reading every export back. The real clients are in test_interop_clients.py."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from prt_cli import sh
from prt_cli.errors import MismatchError, OutputError, ParameterError
from prt_cli.export import baked_colors, export_lighting, export_mesh
from prt_cli.formats import (Lighting, babylon, filament, gltf, load_lighting, load_transport,
                             registry, save_lighting, sh9, threejs, unity)
from prt_cli.lights import Lights
from prt_cli.meshio import load_mesh

V1 = Path(__file__).parent / "data" / "v1"
#: Filament's sh.txt prints 15 decimals: 5e-16 absolute on values of order 1.
FILAMENT_TOL = 1e-12
#: Every other conversion is a few float64 products: rounding only.
EXACT = 1e-12
AXES = np.concatenate([np.eye(3), -np.eye(3)])


def worked_example() -> np.ndarray:
    """Radiance 1 everywhere plus a delta light from +x of unit normal irradiance: (9, 3).

    c_i = ∫ 1·Y_i + Y_i(+x) = √(4π) δ_i0 + Y_i(+x) (built from prt's own basis)."""
    c = sh.eval_sh(np.array([[1.0, 0.0, 0.0]]), 3)[0]
    c[0] += math.sqrt(4.0 * math.pi)
    return np.repeat(c[:, None], 3, axis=1)


def e_over_pi(coeffs, normals):
    return sh.reconstruct(sh.irradiance_coeffs(np.asarray(coeffs)[:9]), normals) / np.pi


def random_lighting(seed=0, bands=3):
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(bands * bands, 3)) * 0.3
    c[0] += 3.0
    return c


# --------------------------------------------------------------------------- the worked example

def test_worked_example_of_interop_notes():
    """../shared/INTEROP.md's numbers, to the 6 decimals it prints."""
    c = worked_example()
    np.testing.assert_allclose(c[:, 0], [3.827003, 0, 0, -0.488603, 0, 0, -0.315392, 0, 0.546274],
                               atol=5e-7)
    e = e_over_pi(c, AXES)[:, 0]
    # the notes computed these from their 6-digit c: exactly they are 1.338204, 1.029842,
    # 1.019894 (1.4e-6 below the printed values)
    np.testing.assert_allclose(e, [1.338205, 1.029843, 1.029843, 1.019895, 1.029843, 1.029843],
                               atol=2e-6)
    np.testing.assert_allclose(threejs.lighting_to_threejs(c)[:, 0],
                               [3.827003, 0, 0, 0.488603, 0, 0, -0.315392, 0, 0.546274], atol=5e-7)
    np.testing.assert_allclose(gltf.lighting_to_gltf_irradiance(c)[:, 0],
                               [12.022884, 0, 0, 1.023328, 0, 0, -0.247708, 0, 0.429043],
                               atol=5e-6)
    np.testing.assert_allclose(filament.lighting_to_filament(c)[:, 0],
                               [1.079578, 0, 0, 0.159155, 0, 0, -0.024868, 0, 0.074604], atol=5e-7)
    np.testing.assert_allclose(unity.lighting_to_unity(c)[0],
                               [1.079578, 0, 0, -0.159155, 0, 0, -0.024868, 0, 0.074604], atol=5e-7)
    # three.js's getIrradianceAt(+x) with its own constants (0.886227, 2·0.511664, …)
    k = threejs.lighting_to_threejs(c)[:, 0]
    three_at_x = 0.886227 * k[0] + 2 * 0.511664 * k[3] - 0.247708 * k[6] + 0.429043 * k[8]
    assert abs(three_at_x - 4.20409) < 5e-6


def test_equirect_rotation_is_plus_90_about_y():
    from prt_cli.rotation import parse_rotation

    np.testing.assert_allclose(threejs.EQUIRECT_ROTATION, parse_rotation("y:90"), atol=1e-15)
    np.testing.assert_allclose(threejs.EQUIRECT_ROTATION @ [0, 0, 1.0], [1.0, 0, 0], atol=1e-15)


def test_basis_constants_are_prts_basis():
    n = sh.fibonacci_sphere(50)
    np.testing.assert_allclose(sh9.polynomials(n) * sh9.BASIS_CONSTANTS, sh.eval_sh(n, 3),
                               atol=1e-14)


@pytest.mark.parametrize("to, back", [
    (lambda c: threejs.lighting_to_threejs(c), threejs.threejs_to_lighting),
    (lambda c: threejs.lighting_to_threejs(c, equirect=True),
     lambda k: threejs.threejs_to_lighting(k, equirect=True)),
    (filament.lighting_to_filament, filament.filament_to_lighting),
    (unity.lighting_to_unity, unity.unity_to_lighting),
    (babylon.lighting_to_babylon, babylon.babylon_to_lighting),
    (gltf.lighting_to_gltf_irradiance, gltf.gltf_irradiance_to_lighting),
])
def test_each_conversion_has_an_exact_inverse(to, back):
    c = random_lighting(1)
    np.testing.assert_allclose(back(to(c)), c, atol=EXACT)


def test_conversions_take_at_most_three_bands_and_pad_fewer(tmp_path, prt):
    with pytest.raises(ValueError, match="at most 9 coefficients"):
        filament.lighting_to_filament(random_lighting(0, 4))
    two = random_lighting(0, 2)
    save_lighting(tmp_path / "l2.npz", two)
    r = prt("-q", "export", tmp_path / "l2.npz", "--to", "threejs", "-o", tmp_path / "p.json")
    assert r.exit_code == 0, r.output
    back = threejs.read_threejs_probe(tmp_path / "p.json")[0]
    np.testing.assert_allclose(back[:4], two, atol=EXACT)
    assert not back[4:].any()


# --------------------------------------------------------------------------- Filament

def _filament_shader(sh_values, n):
    """Filament's Irradiance_SphericalHarmonics (light_indirect.fs), written out."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    s = sh_values
    return np.maximum(
        s[0] + s[1] * y[:, None] + s[2] * z[:, None] + s[3] * x[:, None]
        + s[4] * (y * x)[:, None] + s[5] * (y * z)[:, None] + s[6] * (3 * z * z - 1)[:, None]
        + s[7] * (z * x)[:, None] + s[8] * (x * x - y * y)[:, None], 0.0)


def test_filament_sh_txt_is_cmgens_format_and_evaluates_to_e_over_pi(tmp_path):
    c = random_lighting(2)
    p = tmp_path / "sh.txt"
    filament.write_filament_sh(p, c)
    lines = p.read_text().splitlines()
    assert len(lines) == 9 and lines[1].endswith("// L1-1, irradiance, pre-scaled base")
    # Filament's samples read it with sscanf(line, "(%f,%f,%f)"): a number, then a comma
    rows = []
    for line in lines:
        m = re.match(r"\(\s*(\S+),\s*(\S+),\s*(\S+)\);", line)
        assert m, line
        rows.append([float(v) for v in m.groups()])
    n = sh.fibonacci_sphere(200)
    ours = e_over_pi(c, n)
    assert ours.min() > 0
    np.testing.assert_allclose(_filament_shader(np.array(rows), n), ours, atol=FILAMENT_TOL)
    back, stored = filament.read_filament_sh(p)
    np.testing.assert_allclose(back, c, atol=1e-13)


def test_filament_reader_refuses_other_files(tmp_path):
    p = tmp_path / "sh.txt"
    p.write_text("(1, 2, 3); // L00\n" * 4)
    with pytest.raises(Exception, match="has 4 coefficient lines"):
        filament.read_filament_sh(p)
    p.write_text("1 2 3\n")
    with pytest.raises(Exception, match="line 1 is not"):
        filament.read_filament_sh(p)


# --------------------------------------------------------------------------- Unity

def _unity_shade_sh9(k, n_unity):
    """UnityCG.cginc's ShadeSH9 = SHEvalLinearL0L1 + SHEvalLinearL2, written out, of the
    seven constants in ``k``."""
    n4 = np.concatenate([n_unity, np.ones((len(n_unity), 1))], axis=1)
    vb = n_unity[:, [0, 1, 2, 2]] * n_unity[:, [1, 2, 2, 0]]                 # n.xyzz * n.yzzx
    vc = n_unity[:, 0] ** 2 - n_unity[:, 1] ** 2
    out = []
    for c, ch in enumerate("rgb"):
        x1 = n4 @ np.array(k[f"unity_SHA{ch}"])
        x2 = vb @ np.array(k[f"unity_SHB{ch}"])
        out.append(x1 + x2 + k["unity_SHC"][c] * vc)
    return np.stack(out, axis=1)


def test_unity_constants_evaluate_to_e_over_pi_in_unitys_left_handed_frame(tmp_path):
    c = random_lighting(3)
    p = tmp_path / "u.json"
    unity.write_unity_sh(p, c)
    doc = json.loads(p.read_text())
    n = sh.fibonacci_sphere(200)
    n_unity = n * np.array([-1.0, 1.0, 1.0])           # Unity's importers negate x
    np.testing.assert_allclose(_unity_shade_sh9(doc, n_unity), e_over_pi(c, n), atol=1e-12)
    # the packing of sh[c, i] into the constants, written out (as Unity's SetSHCoefficients)
    u = np.array(doc["coefficients"]).reshape(3, 9)
    for ch, r in zip("rgb", u):
        assert doc[f"unity_SHA{ch}"] == pytest.approx([r[3], r[1], r[2], r[0] - r[6]])
        assert doc[f"unity_SHB{ch}"] == pytest.approx([r[4], r[5], 3 * r[6], r[7]])
    assert doc["unity_SHC"] == pytest.approx([u[0, 8], u[1, 8], u[2, 8], 1.0])
    np.testing.assert_allclose(unity.read_unity_sh(p)[0], c, atol=1e-12)


# --------------------------------------------------------------------------- Babylon

def test_babylon_polynomial_is_from_harmonics_with_exact_constants():
    c = worked_example()
    h = babylon.lighting_to_babylon(c)
    poly = babylon.harmonics_to_polynomial(h)
    # Babylon's updateFromHarmonics, its 6-digit constants (0.886277 is its typo of 0.886227)
    assert poly["x"][0] == pytest.approx(-1.02333 * h[3, 0] / math.pi, rel=1e-5)
    assert poly["zz"][0] == pytest.approx((0.886227 * h[0, 0] + 0.495417 * h[6, 0]) / math.pi,
                                          rel=1e-5)
    np.testing.assert_allclose(babylon.polynomial_to_harmonics(poly), h, atol=EXACT)


# --------------------------------------------------------------------------- glTF pieces

def test_transport_attributes_pack_four_coefficients_each():
    t = np.arange(2 * 16 * 3, dtype=np.float32).reshape(2, 16, 3)
    a = gltf.transport_attributes(t[:, :9, 0])
    assert list(a) == ["_PRT_T0", "_PRT_T1", "_PRT_T2"]
    np.testing.assert_array_equal(a["_PRT_T2"][0], [t[0, 8, 0], 0, 0, 0])
    b = gltf.transport_attributes(t)
    assert len(b) == 12 and b["_PRT_TG1"][1].tolist() == t[1, 4:8, 1].tolist()
    np.testing.assert_array_equal(gltf.attributes_to_transport(b, 16, True), t)


def _rotate(q, v):
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.mark.parametrize("d", [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, 0.8, -0.52], [0, -1, 0]])
def test_light_node_rotation_turns_z_onto_the_light_direction(d):
    d = np.asarray(d, float) / np.linalg.norm(d)
    q = gltf.light_node_rotation(d)
    assert abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(_rotate(q, np.array([0.0, 0, 1])), d, atol=1e-12)


def test_rgbd_round_trip_within_eight_bits():
    rng = np.random.default_rng(0)
    x = np.exp(rng.uniform(-6, 5, size=(64, 64, 3))).astype(np.float32)
    back = gltf.decode_rgbd(gltf.encode_rgbd(x))
    rel = np.abs(back - x) / x
    # RGBD is 8-bit: D = k/255 leaves rgb·D between 0.5 and 1 of full scale for the brightest
    # channel, and a gamma-2.2 step there is up to ~1.7 % in linear; measured ≤ 3.2 % of the
    # pixel's brightest channel, 0.5 % in the median
    m = x.max(axis=-1, keepdims=True)
    assert (np.abs(back - x) / m).max() < 0.04 and np.median(rel) < 0.01
    assert gltf.decode_rgbd(gltf.encode_rgbd(np.full((1, 1, 3), 1e4, np.float32))).max() == \
        pytest.approx(255.0, rel=1e-6)                    # RGBD's range ends at 255


def test_glb_holds_lights_as_khr_lights_punctual(tmp_path):
    d = np.array([0.3, 0.8, -0.52])
    d /= np.linalg.norm(d)
    lights = Lights([d, [0, 1, 0]], [[50.0, 40, 30], [2.0, 2, 2]], [6.8e-5, 0.02])
    lit = Lighting(random_lighting(4), {}, None, lights)
    p = tmp_path / "l.glb"
    gltf.write_glb(p, lighting=lit)
    doc, _ = gltf.read_glb(p)
    punctual = doc["extensions"]["KHR_lights_punctual"]["lights"]
    assert [lt["type"] for lt in punctual] == ["directional", "directional"]
    for k, lt in enumerate(punctual):
        node = next(n for n in doc["nodes"] if n.get("extensions", {}).get(
            "KHR_lights_punctual", {}).get("light") == k)
        shine = _rotate(node["rotation"], np.array([0.0, 0, -1]))   # glTF: along local −z
        np.testing.assert_allclose(shine, -lights.direction[k], atol=1e-12)
        np.testing.assert_allclose(np.array(lt["color"]) * lt["intensity"], lights.irradiance[k],
                                   rtol=1e-12)
    assert "KHR_lights_punctual" in doc["extensionsUsed"] and "extensionsRequired" not in doc
    faces = [np.ones((4, 4, 3), np.float32)] * 6
    report = registry.export(registry.get("lighting", "gltf"), tmp_path / "s.glb", lighting=lit,
                             specular=[faces])
    assert any("counts them twice" in n for n in report.notes)
    np.testing.assert_allclose(doc["scenes"][0]["extras"]["prt"]["lighting"]["coeffs"],
                               lit.coeffs, atol=EXACT)


def test_mesh_glb_reads_back_and_colours_are_prts_shader(tmp_path):
    mesh = load_mesh(V1 / "tiny.obj")
    t = load_transport(V1 / "tiny.unshadowed.prt.npz")
    c = random_lighting(5, t.bands)
    lit = Lighting(c, {})
    report = export_mesh(mesh, t, tmp_path / "m.glb", lighting=lit, exposure=-1.0)
    doc, binary = gltf.read_glb(tmp_path / "m.glb")
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    arr = {k: gltf.accessor_array(doc, binary, i) for k, i in attrs.items()}
    np.testing.assert_array_equal(arr["POSITION"], mesh.vertices.astype(np.float32))
    np.testing.assert_array_equal(gltf.accessor_array(
        doc, binary, doc["meshes"][0]["primitives"][0]["indices"]).reshape(-1, 3), mesh.faces)
    # exit radiance = albedo · Σ c T, computed here from the definition (conventions §5)
    want = mesh.vertex_albedo * (t.transport.astype(np.float64) @ c)
    np.testing.assert_allclose(arr["_PRT_RADIANCE"][:, :3], want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(arr["COLOR_0"], np.clip(want * 0.5, 0, 1), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(gltf.attributes_to_transport(arr, t.bands ** 2, False),
                                  t.transport)
    assert "COLOR_0" in report.summary and doc["materials"][0]["extensions"] == {
        "KHR_materials_unlit": {}}


def test_baked_colours_follow_the_rotation(tmp_path):
    """Rotating the lighting by R is the same as baking with rotate_coeffs(c, R)."""
    from prt_cli.export import rotated_lighting
    from prt_cli.rotation import parse_rotation, rotate_coeffs

    mesh = load_mesh(V1 / "tiny.obj")
    t = load_transport(V1 / "tiny.interreflected.prt.npz")
    c = random_lighting(6, 3)
    r = parse_rotation("y:90")
    got = baked_colors(mesh, t, rotated_lighting(Lighting(c, {}), r))
    cr = rotate_coeffs(c, r)
    k = min(t.bands, 3) ** 2
    want = mesh.vertex_albedo * np.einsum("vic,ic->vc", t.transport[:, :k], cr[:k])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert np.abs(got - baked_colors(mesh, t, Lighting(c, {}))).max() > 1e-3


def test_ply_reads_back_with_trimesh(tmp_path):
    import trimesh

    mesh = load_mesh(V1 / "tiny.obj")
    t = load_transport(V1 / "tiny.interreflected.prt.npz")
    from prt_cli.imageio import linear_to_srgb

    for exposure in (0.0, "auto"):
        report = export_mesh(mesh, t, tmp_path / "m.ply", lighting=Lighting(random_lighting(7), {}),
                             exposure=exposure)
        m = trimesh.load(tmp_path / "m.ply", process=False)
        np.testing.assert_allclose(m.vertices, mesh.vertices, atol=1e-6)
        raw = m.metadata["_ply_raw"]["vertex"]["data"]
        np.testing.assert_allclose(raw["t3_b"], t.transport[:, 3, 2], rtol=1e-6)
        rad = np.stack([raw["radiance_r"], raw["radiance_g"], raw["radiance_b"]], axis=1)
        ev = 0.0 if exposure == 0.0 else report.exposure.ev
        assert (report.exposure is None) == (exposure == 0.0)
        want = np.round(linear_to_srgb(np.clip(rad * 2.0 ** ev, 0, 1)) * 255)
        np.testing.assert_array_equal(m.visual.vertex_colors[:, :3], want)


# --------------------------------------------------------------------------- refusals

def test_sixteen_bands_to_a_nine_coefficient_format_are_truncated_with_one_warning(
        tmp_path, prt):
    save_lighting(tmp_path / "l.npz", random_lighting(8, 16))
    out = tmp_path / "probe.json"
    r = prt("export", tmp_path / "l.npz", "--format", "threejs", "-o", out)
    assert r.exit_code == 0, r.output
    warnings = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    assert len(warnings) == 1, r.stderr
    assert re.search(r"three\.js LightProbe JSON holds 3 bands: kept the first 9 of 256 "
                     r"coefficients \(bands 3-15 dropped\): the irradiance changes by up to "
                     r"[\d.]+% of its maximum", warnings[0]), r.stderr
    np.testing.assert_allclose(threejs.read_threejs_probe(out)[0],
                               load_lighting(tmp_path / "l.npz").coeffs[:9], atol=1e-6)
    out.unlink()
    # the old spelling of --format still works
    r = prt("export", tmp_path / "l.npz", "--to", "threejs", "--bands", 3, "-o", out)
    assert r.exit_code == 0, r.output
    assert "kept the first 9 of 256 coefficients (bands 3-15 dropped)" in r.stderr
    np.testing.assert_allclose(threejs.read_threejs_probe(out)[0],
                               load_lighting(tmp_path / "l.npz").coeffs[:9], atol=1e-6)
    r = prt("export", tmp_path / "l.npz", "--to", "unity", "--bands", 4, "-o", tmp_path / "u.json")
    assert r.exit_code == 2 and "--bands must be at most 3 for unity, got 4" in r.stderr


def test_dropped_irradiance_is_measured():
    c = np.zeros((16, 3))
    c[0] = 1.0
    assert sh9.dropped_irradiance(c, 3) == 0.0
    c[12] = 0.5                              # a band-3 term: odd bands above 1 have Â_l = 0
    assert sh9.dropped_irradiance(c, 3) < 1e-12
    c2 = np.zeros((25, 3))
    c2[0], c2[20] = 1.0, 0.5                 # band 4: Â_4 = π/24
    assert 0.01 < sh9.dropped_irradiance(c2, 3) < 0.5


def test_sh_only_targets_get_the_lights_folded_in(tmp_path, prt):
    """conventions §7: an engine target that holds SH only receives the whole map (the SH part
    plus the lights' own SH), exactly what it writes for a lighting that is the whole map."""
    lights = Lights([[0.0, 1, 0]], [[5.0, 5, 5]], [0.01])
    coeffs = random_lighting(9)
    save_lighting(tmp_path / "l.npz", coeffs, lights=lights)
    save_lighting(tmp_path / "whole.npz", coeffs + lights.sh(3), {"folded_lights": 1})
    for to, name in (("threejs", "p.json"), ("filament", "sh.txt"), ("unity", "u.json"),
                     ("babylon", "b.json")):
        r = prt("export", tmp_path / "l.npz", "--to", to, "-o", tmp_path / name)
        assert r.exit_code == 0 and "folded into its 3-band SH" in r.stderr, r.stderr
        r = prt("export", tmp_path / "whole.npz", "--to", to, "-o", tmp_path / f"w.{name}")
        assert r.exit_code == 0, r.stderr
        # the same file but for float32 rounding (whole.npz stores its sum as float32)
        number = r"-?\d+\.?\d*(?:[eE][-+]?\d+)?"
        a = [float(x) for x in re.findall(number, (tmp_path / name).read_text())]
        b = [float(x) for x in re.findall(number, (tmp_path / f"w.{name}").read_text())]
        assert len(a) == len(b) and np.allclose(a, b, rtol=1e-6, atol=1e-7), to
    assert registry.get("lighting", "gltf").holds.lights
    assert registry.get("mesh+transport", "gltf").holds.lights
    assert not any(registry.get("lighting", n).holds.lights
                   for n in ("threejs", "filament", "unity", "babylon"))


def test_mesh_export_refuses_a_transport_of_another_mesh(tmp_path, prt):
    other = tmp_path / "other.obj"
    other.write_text((V1 / "tiny.obj").read_text().replace("v 1 0 0", "v 1.5 0 0", 1))
    out = tmp_path / "m.glb"
    out.write_bytes(b"keep")
    r = prt("export", other, "-t", V1 / "tiny.unshadowed.prt.npz", "-o", out)
    assert r.exit_code == 2 and "belongs to another mesh" in r.stderr
    assert out.read_bytes() == b"keep"
    with pytest.raises(MismatchError):
        export_mesh(load_mesh(other), load_transport(V1 / "tiny.unshadowed.prt.npz"),
                    tmp_path / "x.glb")


def test_glossy_transports_are_refused_by_the_mesh_targets_that_cannot_hold_them(tmp_path):
    """PLY holds vertex colours and one transport vector: a glossy transport is refused there
    (the GLB holds its diffuse part: tests/test_interop_clients.py)."""
    t = load_transport(V1 / "tiny.unshadowed.prt.npz")
    glossy = type(t)(t.transport, {**t.meta, "kind": "glossy"})
    mesh = load_mesh(V1 / "tiny.obj")
    save_lighting(tmp_path / "l.npz", random_lighting(2))
    # with a lighting too: the refusal comes before the colours are baked
    for lighting in (None, load_lighting(tmp_path / "l.npz")):
        with pytest.raises(OutputError, match="cannot hold a glossy transport"):
            export_mesh(mesh, glossy, tmp_path / "m.ply", lighting=lighting)
        assert not (tmp_path / "m.ply").exists()


def test_options_that_do_not_apply_are_refused(tmp_path, prt):
    save_lighting(tmp_path / "l.npz", random_lighting(10))
    r = prt("export", tmp_path / "l.npz", "--to", "unity", "--equirect", "-o", tmp_path / "u.json")
    assert r.exit_code == 2 and "--equirect applies to three.js only" in r.stderr
    r = prt("export", tmp_path / "l.npz", "--to", "gltf", "-o", tmp_path / "e.glb")
    assert r.exit_code == 2 and "pass --env" in r.stderr and not (tmp_path / "e.glb").exists()
    r = prt("export", tmp_path / "l.npz", "--to", "ply", "-o", tmp_path / "x.ply")
    assert r.exit_code == 2 and "--format must be one of npz, json, games202, threejs" in r.stderr
    r = prt("export", V1 / "tiny.obj", "-o", tmp_path / "x.glb")
    assert r.exit_code == 2 and "needs --transport" in r.stderr
    lights = Lights([[0.0, 1, 0]], [[5.0, 5, 5]], [0.01])
    save_lighting(tmp_path / "lights.npz", random_lighting(10), lights=lights)
    # a lighting with split-off lights bakes them into the colours too (their direct light
    # per vertex, shadowed like prt render's; tests/test_render_lights.py checks the values)
    r = prt("export", V1 / "tiny.obj", "-t", V1 / "tiny.unshadowed.prt.npz", "-l",
            tmp_path / "lights.npz", "-o", tmp_path / "m.glb")
    assert r.exit_code == 0 and (tmp_path / "m.glb").exists(), r.output


def test_export_api_names_its_parameters_and_truncates_to_what_the_target_holds(tmp_path):
    lit = Lighting(random_lighting(11, 5), {})
    report = export_lighting(lit, tmp_path / "x.json", "threejs")
    assert [n for n in report.notes if "kept the first 9 of 25" in n]
    with pytest.raises(ParameterError, match="bands 6 is more than the lighting's 5 bands"):
        export_lighting(lit, "x.json", "threejs", bands=6)


# --------------------------------------------------------------------------- prt info, project

@pytest.mark.parametrize("to, name, kind", [
    ("threejs", "probe.json", "threejs-probe"), ("filament", "sh.txt", "filament-sh"),
    ("unity", "unity.json", "unity-sh"), ("babylon", "babylon.json", "babylon-sh")])
def test_prt_info_reads_every_lighting_export_back(tmp_path, prt, to, name, kind):
    from prt_cli.formats import describe

    c = random_lighting(12)
    save_lighting(tmp_path / "l.npz", c)
    assert prt("-q", "export", tmp_path / "l.npz", "--to", to, "-o", tmp_path / name).exit_code == 0
    got, rows = describe(tmp_path / name)
    assert got == kind and "coeffs (prt)" in dict(rows)
    r = prt("info", tmp_path / name)
    assert r.exit_code == 0 and "coeffs (prt)" in r.stdout
    reader = {"threejs": threejs.read_threejs_probe, "filament": filament.read_filament_sh,
              "unity": unity.read_unity_sh, "babylon": babylon.read_babylon_sh}[to]
    np.testing.assert_allclose(reader(tmp_path / name)[0], c, atol=1e-9)


@pytest.mark.parametrize("to, name, member", [
    ("threejs", "probe.json", "sh"), ("unity", "unity.json", "coefficients"),
    ("babylon", "babylon.json", "harmonics")])
def test_a_json_export_with_an_integer_beyond_float64_is_one_line(tmp_path, prt, to, name,
                                                                    member):
    """JSON integers have no range: 10⁴⁰⁰ in an export is refused as not finite, exit 2 (it
    was an OverflowError, an internal error)."""
    save_lighting(tmp_path / "l.npz", random_lighting(3))
    assert prt("-q", "export", tmp_path / "l.npz", "--to", to, "-o", tmp_path / name).exit_code == 0
    text = (tmp_path / name).read_text()
    doc = json.loads(text)
    holder = doc["object"] if to == "threejs" else doc
    first = holder[member][0]
    if isinstance(first, list):
        first[0] = 10 ** 400
    else:
        holder[member][0] = 10 ** 400
    (tmp_path / name).write_text(json.dumps(doc))
    r = prt("info", tmp_path / name)
    assert r.exit_code == 2, r.output
    assert f"'{member}' contains NaN or Inf" in r.stderr and len(r.stderr.splitlines()) == 1


def test_prt_info_describes_glb_and_ply(tmp_path, prt):
    for name in ("m.glb", "m.ply"):
        r = prt("-q", "export", V1 / "tiny.obj", "-t", V1 / "tiny.interreflected.prt.npz",
                "-o", tmp_path / name)
        assert r.exit_code == 0, r.output
    r = prt("info", tmp_path / "m.glb")
    assert r.exit_code == 0 and "diffuse-rgb, 2 bands" in r.stdout and "_PRT_TR0" in r.stdout
    r = prt("info", tmp_path / "m.ply")
    assert r.exit_code == 0 and "transport kind diffuse-rgb" in r.stdout


def test_prt_project_writes_engine_targets_through_the_registry(tmp_path, prt):
    from prt_cli.imageio import write_image

    sky = tmp_path / "sky.exr"
    rng = np.random.default_rng(0)
    write_image(sky, (1.0 + rng.random((16, 32, 3))).astype(np.float32))
    r = prt("-q", "project", sky, "-o", tmp_path / "sh.txt")
    assert r.exit_code == 0 and filament.is_filament_sh(tmp_path / "sh.txt")
    r = prt("-q", "project", sky, "-o", tmp_path / "p.json", "--format", "threejs")
    assert r.exit_code == 0 and threejs.read_threejs_probe(tmp_path / "p.json")[0].shape == (9, 3)
    r = prt("-q", "project", sky, "-o", tmp_path / "e.glb")
    assert r.exit_code == 0, r.output
    doc, _ = gltf.read_glb(tmp_path / "e.glb")
    assert len(doc["extensions"]["EXT_lights_image_based"]["lights"][0]["specularImages"]) == 5
