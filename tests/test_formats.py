"""Sidecar files: round trips, refusal of foreign/pickled/newer files, exports, prt info."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from prt_cli import formats, sh
from prt_cli.errors import FormatError, InputError


def random_coeffs(bands=3, seed=0):
    return np.random.default_rng(seed).normal(size=(bands * bands, 3))


def test_lighting_round_trip_keeps_float32_values_and_meta(tmp_path):
    c = random_coeffs(4)
    p = tmp_path / "light.npz"
    formats.save_lighting(p, c, {"source": "sky.exr", "layout": "latlong", "rotation": np.eye(3)})
    lit = formats.load_lighting(p)
    np.testing.assert_array_equal(lit.coeffs, c.astype(np.float32).astype(np.float64))
    assert lit.bands == 4 and lit.meta["source"] == "sky.exr" and lit.meta["version"] == formats.FORMAT_VERSION == 2
    np.testing.assert_array_equal(lit.meta["rotation"], np.eye(3))
    # Plain numpy can read it without pickle.
    with np.load(p, allow_pickle=False) as raw:
        assert raw["coeffs"].dtype == np.float32 and str(raw["format"]) == "prt-lighting"


def test_transport_round_trip(tmp_path):
    t = np.random.default_rng(1).random((5, 16)).astype(np.float32)
    p = tmp_path / "m.prt.npz"
    formats.save_transport(p, t, {"mode": "unshadowed", "fingerprint": "abc", "seed": 3})
    tr = formats.load_transport(p)
    np.testing.assert_array_equal(tr.transport, t)
    assert (tr.bands, tr.n_vertices, tr.per_channel, tr.fingerprint) == (4, 5, False, "abc")


def test_pickled_npz_is_refused(tmp_path):
    p = tmp_path / "evil.npz"
    np.savez(p, coeffs=np.array([{"a": 1}], dtype=object), format="prt-lighting", version=1)
    with pytest.raises(FormatError, match="pickled"):
        formats.load_lighting(p)


def test_foreign_and_wrong_kind_files_are_refused(tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, data=np.zeros(3))
    with pytest.raises(FormatError, match="not a prt file"):
        formats.load_lighting(foreign)
    t = tmp_path / "t.npz"
    formats.save_transport(t, np.zeros((2, 4), np.float32), {"fingerprint": "x"})
    with pytest.raises(FormatError, match="expected 'prt-lighting'"):
        formats.load_lighting(t)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip")
    with pytest.raises(FormatError, match="not a readable"):
        formats.load_transport(garbage)
    with pytest.raises(InputError, match="no such file"):
        formats.load_lighting(tmp_path / "missing.npz")


def test_newer_version_and_inconsistent_bands_are_refused(tmp_path):
    p = tmp_path / "l.npz"
    np.savez(p, coeffs=np.zeros((9, 3), np.float32), format="prt-lighting", version=99, bands=3)
    with pytest.raises(FormatError, match="newer"):
        formats.load_lighting(p)
    np.savez(p, coeffs=np.zeros((9, 3), np.float32), format="prt-lighting", version=1, bands=4)
    with pytest.raises(FormatError, match="disagrees"):
        formats.load_lighting(p)
    np.savez(p, coeffs=np.zeros((8, 3), np.float32), format="prt-lighting", version=1)
    with pytest.raises(FormatError, match="square"):
        formats.load_lighting(p)


def test_failed_write_keeps_existing_file(tmp_path):
    p = tmp_path / "light.npz"
    p.write_bytes(b"precious")
    with pytest.raises(TypeError):
        formats.save_lighting(p, random_coeffs(), {"bad": object()})
    assert p.read_bytes() == b"precious"
    assert list(tmp_path.iterdir()) == [p]  # no temp file left behind


def test_fingerprint_changes_with_geometry():
    v = np.random.default_rng(2).random((10, 3))
    f = np.array([[0, 1, 2], [2, 3, 4]])
    a = formats.mesh_fingerprint(v, f)
    assert a == formats.mesh_fingerprint(v.copy(), f.copy())
    v2 = v.copy()
    v2[3, 1] += 1e-3
    assert a != formats.mesh_fingerprint(v2, f)
    assert a != formats.mesh_fingerprint(v, f[:, ::-1])


def test_mirror_signs_match_evaluation_of_mirrored_directions():
    d = np.random.default_rng(3).normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mirrored = d * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(sh.eval_sh(mirrored, 8),
                               sh.eval_sh(d, 8) * formats.mirror_x_signs(8), atol=1e-12)


def test_games202_light_round_trip_and_frame(tmp_path):
    c = random_coeffs(3)
    p = tmp_path / "light.txt"
    formats.write_games202_light(p, c)
    lines = p.read_text().strip().splitlines()
    assert len(lines) == 9 and all(len(l.split()) == 3 for l in lines)
    np.testing.assert_allclose(formats.read_games202_light(p), c, rtol=1e-8)
    # In the GAMES202 frame d = (−x, y, z), the light of prt direction ω is found at d.
    d = np.array([[0.6, 0.0, 0.8]])
    g = np.loadtxt(p)
    assert np.allclose(sh.eval_sh(d * [-1, 1, 1], 3) @ g, sh.eval_sh(d, 3) @ c)


def test_games202_transport_layout(tmp_path):
    t = np.arange(4 * 9, dtype=np.float32).reshape(4, 9) / 100
    faces = np.array([[0, 1, 2], [2, 1, 3]])
    p = tmp_path / "transport.txt"
    formats.write_games202_transport(p, t, faces)
    lines = p.read_text().strip().splitlines()
    assert lines[0] == "4" and len(lines) == 1 + 6
    np.testing.assert_allclose([float(v) for v in lines[4].split()], t[2] * math.pi, rtol=1e-6)


def test_json_export(tmp_path):
    c = random_coeffs(2)
    p = tmp_path / "light.json"
    formats.write_lighting_json(p, c, {"source": "x.hdr", "min_radiance": np.array([1.0, 2, 3])})
    doc = json.loads(p.read_text())
    assert doc["bands"] == 2 and doc["source"] == "x.hdr"
    np.testing.assert_allclose(doc["coeffs"], c)


def test_info_command_describes_file(tmp_path, prt):
    p = tmp_path / "light.npz"
    formats.save_lighting(p, random_coeffs(3), {"source": "sky.exr"})
    res = prt("info", p)
    assert res.exit_code == 0
    assert "prt-lighting" in res.output and "(9, 3)" in res.output and "sky.exr" in res.output
    res = prt("info", tmp_path / "nope.npz")
    assert res.exit_code == 2 and "nope.npz: no such file" in res.stderr


def test_same_arrays_give_identical_bytes_and_umask_permissions(tmp_path):
    import os
    import time

    c = random_coeffs(3)
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    formats.save_lighting(a, c, {"source": "x"})
    time.sleep(2.1)  # zip timestamps have 2-second resolution
    formats.save_lighting(b, c, {"source": "x"})
    assert a.read_bytes() == b.read_bytes()
    umask = os.umask(0)
    os.umask(umask)
    assert (a.stat().st_mode & 0o777) == (0o666 & ~umask)


def test_transport_without_fingerprint_is_refused(tmp_path):
    p = tmp_path / "nofp.npz"
    np.savez(p, transport=np.zeros((3, 4), np.float32), format="prt-transport", version=1,
             bands=2, n_vertices=3)
    with pytest.raises(FormatError, match="fingerprint"):
        formats.load_transport(p)


@pytest.mark.parametrize("bad", [np.inf, np.nan, 1e39])
def test_non_finite_or_float32_overflowing_values_are_not_written(tmp_path, bad):
    from prt_cli.errors import OutputError

    c = random_coeffs(2)
    c[1, 2] = bad
    p = tmp_path / "l.npz"
    with pytest.raises(OutputError, match="refusing to write"):
        formats.save_lighting(p, c)
    assert not p.exists()


def test_info_reads_json_and_games202_exports(tmp_path, prt):
    c = random_coeffs(3)
    formats.write_lighting_json(tmp_path / "l.json", c)
    formats.write_games202_light(tmp_path / "light.txt", c)
    formats.write_games202_transport(tmp_path / "transport.txt",
                                     np.ones((4, 9), np.float32), np.array([[0, 1, 2], [1, 2, 3]]))
    assert "(9, 3)" in prt("info", tmp_path / "l.json").output
    res = prt("info", tmp_path / "light.txt")
    assert res.exit_code == 0 and "GAMES202 light.txt" in res.output and "bands" in res.output
    res = prt("info", tmp_path / "transport.txt")
    assert res.exit_code == 0 and "n_faces" in res.output and "2" in res.output
    (tmp_path / "junk.txt").write_text("hello world\n")
    res = prt("info", tmp_path / "junk.txt")
    assert res.exit_code == 2 and "not a GAMES202" in res.stderr


def test_info_flags_foreign_npz_and_quiet_only_checks(tmp_path, prt):
    foreign = tmp_path / "f.npz"
    np.savez(foreign, a=np.zeros(3))
    res = prt("info", foreign)
    # Its arrays are listed, but it is not a prt file: exit 2 with or without -q, so that
    # `prt -q info FILE` succeeds only for a file prt would read.
    assert res.exit_code == 2 and "not a prt file" in res.stderr and "a" in res.output
    assert len(res.stderr.splitlines()) == 1
    good = tmp_path / "l.npz"
    formats.save_lighting(good, random_coeffs())
    for args in (("-q", "info", good), ("info", good, "-q")):
        res = prt(*args)
        assert res.exit_code == 0 and res.output == ""
    res = prt("-q", "info", tmp_path / "missing.npz")
    assert res.exit_code == 2 and "no such file" in res.stderr


def test_usage_errors_are_one_line(prt):
    res = prt("info")
    assert res.exit_code == 2
    assert res.stderr.strip().count("\n") == 0 and "Missing argument" in res.stderr
    res = prt("bake", "x.obj", "-o", "x.npz", "--mode", "bogus")
    assert res.exit_code == 2 and res.stderr.strip().count("\n") == 0
    assert "--mode" in res.stderr and "prt bake --help" in res.stderr


@pytest.mark.parametrize("text, kw, expected", [
    ("1,2,3", {}, (1.0, 2.0, 3.0)),
    (" 0.5 , 0.25,1 ", {"lo": 0, "hi": 1}, (0.5, 0.25, 1.0)),
    ("0.3", {"grey": True}, (0.3, 0.3, 0.3)),
    ("0.3", {}, None),
    ("1,2", {}, None),
    ("1,2,x", {}, None),
    ("1,nan,3", {}, None),
    ("0,0,2", {"hi": 1}, None),
    ((1, 2, 3), {}, (1.0, 2.0, 3.0)),
])
def test_parse_triple(text, kw, expected):
    from prt_cli.values import parse_triple

    assert parse_triple(text, **kw) == expected
