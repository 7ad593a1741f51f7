"""`prt info`: the transport kind and the lights are shown; files prt would refuse are refused
(one line, exit 2), also with -q."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from prt_cli import formats
from prt_cli.lights import Lights, direction_from_azimuth_elevation, solid_angle

V1 = Path(__file__).parent / "data" / "v1"


def rows(output: str) -> dict:
    out = {}
    for line in output.splitlines():
        key, _, value = line.partition("  ")
        out[key.strip()] = value.strip()
    return out


def test_info_shows_the_lights_with_azimuth_elevation_and_angular_radius(prt, tmp_path):
    sun = direction_from_azimuth_elevation(150, 30)
    lights = Lights(np.vstack([sun, [[0.0, -1.0, 0.0]]]), [[2e4, 1.9e4, 1.8e4], [1.0, 1.0, 1.0]],
                    [solid_angle(math.radians(0.265)), 2 * math.pi])
    p = tmp_path / "l.npz"
    formats.save_lighting(p, np.ones((9, 3)), {"source": "sky.exr"}, lights)
    r = prt("info", p)
    assert r.exit_code == 0, r.output
    got = rows(r.output)
    assert got["lights"] == "2"
    assert got["light 1 direction"] == "(0.433013, 0.5, -0.75): azimuth 150°, elevation 30°"
    assert got["light 1 radiance"] == "(20000, 19000, 18000)"
    assert got["light 1 solid angle"] == "6.72041e-05 sr, angular radius 0.265° (0.53° across)"
    assert "elevation -90°" in got["light 2 direction"]
    assert got["light 2 solid angle"] == "6.28319 sr, angular radius 90° (180° across)"
    # shares of ∫ Y dω: the rest of the map is √(4π)·coeffs[0] (Y of (1, 1, 1) is 1), each light
    # L Ω; by hand: Y(light 1) = 0.2126·2e4 + 0.7152·1.9e4 + 0.0722·1.8e4 = 19140.4
    e1, e2 = 19140.4 * solid_angle(math.radians(0.265)), 2 * math.pi
    total = math.sqrt(4 * math.pi) + e1 + e2
    assert got["light 1 energy"] == f"{e1:.6g} (luminance x sr): {e1 / total:.1%} of the map's"
    assert got["light 2 energy"].endswith(f"{e2 / total:.1%} of the map's")
    assert "lights_direction" not in got          # shown as lights, not as raw members


def test_info_shows_the_kind_of_every_transport(prt, tmp_path):
    got = rows(prt("info", V1 / "tiny.interreflected.prt.npz").output)
    assert got["kind"] == "diffuse-rgb (version 1: from the array's shape)"
    assert got["version"] == "1"
    assert rows(prt("info", V1 / "light.npz").output)["lights"] == "0"
    p = tmp_path / "t.npz"
    formats.save_transport(p, np.zeros((3, 4), np.float32), {"fingerprint": "abc"})
    got = rows(prt("info", p).output)
    assert got["kind"] == "diffuse" and got["version"] == "2"


@pytest.mark.parametrize("name, text, error", [
    ("ragged.json", '{"format": "prt-lighting", "coeffs": [[1, 2, 3], [1, 2]]}',
     "'coeffs' must be a list of n² rows of 3 numbers"),
    ("words.json", '{"format": "prt-lighting", "coeffs": [["a", "b", "c"]]}',
     "'coeffs' must be a list of n² rows of 3 numbers"),
    ("nan.json", '{"format": "prt-lighting", "coeffs": [[NaN, 1, 2]]}',
     "'coeffs' contains NaN or Inf"),
    ("huge.json", '{"format": "prt-lighting", "coeffs": [[1' + "0" * 400 + ', 1, 2]]}',
     "'coeffs' contains NaN or Inf"),
    ("bands.json", '{"format": "prt-lighting", "bands": 2, "coeffs": [[1, 2, 3]]}',
     "'bands' = 2 disagrees with 1 coefficients"),
    ("light.txt", "nan nan nan\n", "contains NaN or Inf"),
    ("empty.txt", "", "no numbers in it"),
    ("count.txt", "x\n1 2 3 4\n1 2 3 4\n1 2 3 4\n", "not a GAMES202 light.txt or transport.txt"),
])
def test_info_refuses_damaged_exports_in_one_line(prt, tmp_path, name, text, error):
    p = tmp_path / name
    p.write_text(text)
    for args in (("info", p), ("-q", "info", p)):
        r = prt(*args)
        assert r.exit_code == 2 and r.stdout == ""
        line = r.stderr.strip()
        assert line.startswith(f"prt: {p}: ") and error in line and "\n" not in line, line


def test_info_lists_json_provenance_of_any_shape(prt, tmp_path):
    p = tmp_path / "l.json"
    formats.write_lighting_json(p, np.ones((4, 3)), {"nested": {"a": [1, [2, 3]]}})
    r = prt("info", p)
    assert r.exit_code == 0 and rows(r.output)["nested"] == '{"a":[1,[2,3]]}'
    assert json.loads(p.read_text())["nested"] == {"a": [1, [2, 3]]}


def test_meshio_imports_neither_the_sidecars_nor_the_ray_caster():
    code = ("import sys, prt_cli.meshio; "
            "print(sorted(m for m in sys.modules if m in ('prt_cli.formats', 'prt_cli.raycast', "
            "'embreex', 'trimesh')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
