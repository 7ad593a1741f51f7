"""Sidecar version 2 (conventions §5, §7): version-1 files still read, the transport kind is
stored and checked against the arrays, lights round-trip, and hostile metadata or array headers
are refused with one line naming the file and the field."""

from __future__ import annotations

import io
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from prt_cli import formats
from prt_cli.conventions import LIGHTING_CONVENTION, TRANSPORT_CONVENTION
from prt_cli.errors import FormatError, ParameterError
from prt_cli.formats import transport as transport_format
from prt_cli.lights import Lights
from prt_cli.meshio import load_mesh

V1 = Path(__file__).parent / "data" / "v1"


def raw(path) -> dict:
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


# --------------------------------------------------------------------------- version 1 reads

def test_version_1_lighting_reads_with_no_lights_and_its_values():
    lit = formats.load_lighting(V1 / "light.npz")
    assert lit.meta["version"] == 1 and lit.bands == 2 and len(lit.lights) == 0
    np.testing.assert_array_equal(lit.coeffs, raw(V1 / "light.npz")["coeffs"].astype(np.float64))


@pytest.mark.parametrize("name, kind, shape", [
    ("tiny.unshadowed.prt.npz", "diffuse", (6, 4)),
    ("tiny.interreflected.prt.npz", "diffuse-rgb", (6, 4, 3)),
])
def test_version_1_transports_read_with_the_kind_of_their_shape_and_values_unchanged(name, kind,
                                                                                     shape):
    t = formats.load_transport(V1 / name)
    assert t.meta["version"] == 1 and t.kind == kind and t.transport.shape == shape
    np.testing.assert_array_equal(t.transport, raw(V1 / name)["transport"])
    assert t.arrays == {} and t.per_channel == (kind == "diffuse-rgb")
    # The fixture mesh still has the fingerprint the version-1 bake recorded.
    assert t.fingerprint == load_mesh(V1 / "tiny.obj").fingerprint


def test_version_1_files_render_and_rewrite_as_version_2_with_the_same_values(prt, tmp_path):
    for name in ("tiny.unshadowed.prt.npz", "tiny.interreflected.prt.npz"):
        r = prt("render", V1 / "tiny.obj", "-t", V1 / name, "-l", V1 / "light.npz",
                "-o", tmp_path / "r.png", "--width", 16, "--height", 16)
        assert r.exit_code == 0, r.output
        old = formats.load_transport(V1 / name)
        formats.save_transport(tmp_path / name, old.transport, old.meta)
        new = formats.load_transport(tmp_path / name)
        assert new.meta["version"] == 2 and new.kind == old.kind
        np.testing.assert_array_equal(new.transport, old.transport)
    old = formats.load_lighting(V1 / "light.npz")
    formats.save_lighting(tmp_path / "light.npz", old.coeffs, old.meta, old.lights)
    new = formats.load_lighting(tmp_path / "light.npz")
    assert new.meta["version"] == 2 and len(new.lights) == 0
    np.testing.assert_array_equal(new.coeffs, old.coeffs)


def test_the_fixtures_are_still_version_1_files():
    # They prove the reading of old files only as long as nobody regenerates them.
    for name in ("light.npz", "tiny.unshadowed.prt.npz", "tiny.interreflected.prt.npz"):
        d = raw(V1 / name)
        assert int(d["version"]) == 1 and "kind" not in d and "lights_direction" not in d


# --------------------------------------------------------------------------- version 2 writes

def test_version_2_transport_stores_kind_and_convention(tmp_path):
    p = tmp_path / "t.npz"
    t = np.random.default_rng(0).random((5, 9, 3)).astype(np.float32)
    formats.save_transport(p, t, {"fingerprint": "abc"})
    d = raw(p)
    assert str(d["kind"]) == "diffuse-rgb" and int(d["version"]) == 2
    assert str(d["convention"]) == TRANSPORT_CONVENTION and bool(d["per_channel"])
    back = formats.load_transport(p)
    assert back.kind == "diffuse-rgb" and back.bands == 3
    np.testing.assert_array_equal(back.transport, t)


def test_version_2_lighting_stores_lights_and_convention(tmp_path):
    p = tmp_path / "l.npz"
    lights = Lights([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]], [[1e5, 9e4, 8e4], [2.0, 2.0, 2.0]],
                    [6.8e-5, 0.1])
    formats.save_lighting(p, np.ones((4, 3)), {"source": "x"}, lights)
    d = raw(p)
    assert str(d["convention"]) == LIGHTING_CONVENTION
    for name, shape in (("lights_direction", (2, 3)), ("lights_radiance", (2, 3)),
                        ("lights_solid_angle", (2,))):
        assert d[name].dtype == np.float32 and d[name].shape == shape
    back = formats.load_lighting(p)
    assert len(back.lights) == 2 and not any(k.startswith("lights_") for k in back.meta)
    np.testing.assert_allclose(back.lights.direction, lights.direction, atol=1e-7)
    np.testing.assert_allclose(back.lights.radiance, lights.radiance, rtol=1e-7)
    np.testing.assert_allclose(back.lights.solid_angle, lights.solid_angle, rtol=1e-7)
    # No lights are stored as three empty members, so every version-2 file has them.
    formats.save_lighting(tmp_path / "none.npz", np.ones((4, 3)))
    assert raw(tmp_path / "none.npz")["lights_direction"].shape == (0, 3)


def test_json_export_uses_the_lighting_files_convention_wording(tmp_path):
    import json

    formats.write_lighting_json(tmp_path / "l.json", np.ones((4, 3)))
    doc = json.loads((tmp_path / "l.json").read_text())
    assert doc["convention"] == LIGHTING_CONVENTION and doc["version"] == formats.FORMAT_VERSION


def _v2_transport(tmp_path, **fields):
    """A version-2 transport as prt writes it, with ``fields`` replaced (None: removed)."""
    p = tmp_path / "t.npz"
    formats.save_transport(p, np.zeros((3, 4), np.float32), {"fingerprint": "abc"})
    d = raw(p)
    for k, v in fields.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = np.asarray(v)
    np.savez(p, **d)
    return p


def test_stored_kind_is_checked_against_the_arrays(tmp_path):
    p = _v2_transport(tmp_path, kind="diffuse-rgb")
    with pytest.raises(FormatError, match=r"diffuse-rgb transport must be a float \(V, n², 3\) "
                                          r"array, got float32 \(3, 4\)"):
        formats.load_transport(p)


def test_unknown_or_missing_kind_is_refused(tmp_path):
    with pytest.raises(FormatError, match="kind 'anisotropic', which this prt does not know"):
        formats.load_transport(_v2_transport(tmp_path, kind="anisotropic"))
    with pytest.raises(FormatError, match="has no transport 'kind'"):
        formats.load_transport(_v2_transport(tmp_path, kind=None))
    with pytest.raises(ParameterError, match="kind must be one of diffuse, diffuse-rgb, glossy"):
        formats.save_transport(tmp_path / "x.npz", np.zeros((3, 4)), {}, kind="anisotropic")


def test_newer_versions_are_refused(tmp_path):
    with pytest.raises(FormatError, match=r"format version 3 is newer than this prt understands "
                                          r"\(2\)"):
        formats.load_transport(_v2_transport(tmp_path, version=3))


def test_a_new_kind_is_one_table_entry(tmp_path, monkeypatch):
    """A kind of matrices beside the diffuse part, float16 allowed, and a free length shared by
    two members: one table entry, nothing else."""
    K = transport_format
    glossy = K.TransportKind(
        "test-matrix", (K.Member("transport", ("V", "C")),
                   K.Member("transfer", ("V", "C", "C"), also=("float16",)),
                   K.Member("weights", ("V", "N")), K.Member("basis", ("N", "C"))),
        per_channel=False, summary="test kind")
    monkeypatch.setitem(K.KINDS, "test-matrix", glossy)
    rng = np.random.default_rng(1)
    arrays = {"transfer": rng.random((3, 4, 4)).astype(np.float16),
              "weights": rng.random((3, 2)), "basis": rng.random((2, 4))}
    p = tmp_path / "g.npz"
    formats.save_transport(p, rng.random((3, 4)), {"fingerprint": "f"}, kind="test-matrix",
                           arrays=arrays)
    t = formats.load_transport(p)
    assert t.kind == "test-matrix" and t.arrays["transfer"].dtype == np.float16
    assert t.arrays["weights"].dtype == np.float32 and t.transport.shape == (3, 4)
    np.testing.assert_array_equal(t.arrays["transfer"], arrays["transfer"])
    with pytest.raises(ValueError, match=r"'basis' must be \(N, n²\) with N = 2 as in "
                                         r"'weights', got \(3, 4\)"):
        formats.save_transport(p, rng.random((3, 4)), {}, kind="test-matrix",
                               arrays={**arrays, "basis": rng.random((3, 4))})
    with pytest.raises(ValueError, match="has no 'transfer' array"):
        formats.save_transport(p, rng.random((3, 4)), {}, kind="test-matrix",
                               arrays={"weights": arrays["weights"], "basis": arrays["basis"]})
    d = raw(p)
    d["transfer"] = d["transfer"][:, :, :3]
    np.savez(p, **d)
    with pytest.raises(FormatError, match=r"'transfer' must be \(V, n², n²\) with n² = 4 as in "
                                          r"'transport', got \(3, 4, 3\)"):
        formats.load_transport(p)


def test_kind_table_shapes_are_documented_as_the_conventions_say():
    assert {k: [m.shape_text() for m in spec.members] for k, spec in formats.KINDS.items()} == {
        "diffuse": ["(V, n²)", "(V, n²)", "(V, b²)", "(V, n²)", "(V, n²)", "(V, b²)"],
        "diffuse-rgb": ["(V, n², 3)", "(V, n²)", "(V, b², 3)", "(V, n², 3)", "(V, n²)",
                        "(V, b², 3)"],
        "glossy": ["(V, n²)", "(V, W)"],
        "glossy-cpca": ["(V, n²)", "(K, W)", "(K, N, W)", "(V, N)", "(V)"],
        "glossy-texel": ["(P, n²)", "(P, W)", "(N, N)", "(N, N)", "(F, 3, 2)"],
        "diffuse-texel": ["(P, n²)", "(P, n²)", "(P, b²)", "(P, n²)", "(P, n²)", "(P, b²)",
                          "(N, N)", "(N, N)", "(F, 3, 2)"],
        "diffuse-texel-rgb": ["(P, n², 3)", "(P, n²)", "(P, b², 3)", "(P, n², 3)", "(P, n²)",
                              "(P, b², 3)", "(N, N)", "(N, N)", "(F, 3, 2)"]}
    assert all(spec.members[0].name == "transport" for spec in formats.KINDS.values())
    # the direct part of an interreflected transport (conventions §5): optional, so that files
    # written before it existed still read. The diffuse kinds carry it; the glossy kinds do not
    # (the glossy bake has no bounces: its diffuse part is its direct part, conventions §8).
    carriers = {k for k, spec in formats.KINDS.items()
                if any(m.name == "direct" for m in spec.members)}
    assert carriers == {"diffuse", "diffuse-rgb", "diffuse-texel", "diffuse-texel-rgb"}
    assert all(formats.KINDS[k].members[1].name == "direct" and formats.KINDS[k].members[1].optional
               for k in carriers)
    assert not any(spec.members[0].optional for spec in formats.KINDS.values())
    # the lights' indirect part at more bands (conventions §5) and the backs of a two-sided
    # bake (§12): optional, diffuse kinds only
    assert all([m.name for m in formats.KINDS[k].members[2:6]]
               == ["lights_indirect", "back", "back_direct", "back_lights_indirect"]
               and all(m.optional for m in formats.KINDS[k].members[2:6]) for k in carriers)
    # the per-texel kinds' atlas after them (conventions §11): required
    assert all([m.name for m in formats.KINDS[k].members[6:]]
               == (["texel_rows", "coverage", "atlas_uv"] if formats.KINDS[k].per_texel else [])
               and not any(m.optional for m in formats.KINDS[k].members[6:]) for k in carriers)


def test_a_back_comes_with_its_parts(tmp_path):
    rng = np.random.default_rng(5)
    p = tmp_path / "two.npz"
    meta = {"fingerprint": "f", "mode": "interreflected", "two_sided": True}
    t, d = rng.random((5, 4)), rng.random((5, 4))
    formats.save_transport(p, t, meta, arrays={"direct": d, "back": t, "back_direct": d})
    assert sorted(formats.load_transport(p).arrays) == ["back", "back_direct", "direct"]
    with pytest.raises(ValueError, match="needs 'back_direct' too"):
        formats.save_transport(p, t, meta, arrays={"direct": d, "back": t})
    with pytest.raises(ValueError, match="'back_direct' without 'back'"):
        formats.save_transport(p, t, meta, arrays={"direct": d, "back_direct": d})
    with pytest.raises(ValueError, match=r"'back' must be \(V, n²\) with n² = 4"):
        formats.save_transport(p, t, meta, arrays={"back": rng.random((5, 9))})


def test_the_lights_indirect_part_has_more_bands_than_the_transport(tmp_path):
    rng = np.random.default_rng(4)
    p = tmp_path / "ir.npz"
    meta = {"fingerprint": "f", "mode": "interreflected"}
    formats.save_transport(p, rng.random((5, 4, 3)), meta,
                           arrays={"direct": rng.random((5, 4)),
                                   "lights_indirect": rng.random((5, 16, 3))})
    t = formats.load_transport(p)
    assert t.kind == "diffuse-rgb" and t.arrays["lights_indirect"].shape == (5, 16, 3)
    for bad in ((5, 15, 3), (5, 4, 3), (5, 1, 3)):
        with pytest.raises(ValueError, match="'lights_indirect' has .* columns: it must be b²"):
            formats.save_transport(p, rng.random((5, 4, 3)), meta,
                                   arrays={"lights_indirect": rng.random(bad)})
    with pytest.raises(ValueError, match=r"'lights_indirect' .* must be a float \(V, b²\)"):
        formats.save_transport(p, rng.random((5, 4)), meta,
                               arrays={"lights_indirect": rng.random((5, 16, 3))})


def test_the_direct_part_is_optional_and_checked(tmp_path):
    rng = np.random.default_rng(3)
    total, direct = rng.random((5, 4, 3)), rng.random((5, 4))
    p = tmp_path / "ir.npz"
    formats.save_transport(p, total, {"fingerprint": "f", "mode": "interreflected"},
                           arrays={"direct": direct})
    t = formats.load_transport(p)
    assert t.kind == "diffuse-rgb" and t.arrays["direct"].dtype == np.float32
    np.testing.assert_allclose(t.arrays["direct"], direct, rtol=1e-7)
    formats.save_transport(tmp_path / "old.npz", total, {"fingerprint": "f"})
    assert "direct" not in formats.load_transport(tmp_path / "old.npz").arrays
    with pytest.raises(ValueError, match=r"'direct' must be \(V, n²\) with V = 5 as in "
                                         r"'transport', got \(4, 4\)"):
        formats.save_transport(p, total, {}, arrays={"direct": direct[:4]})
    d = raw(p)
    d["direct"] = d["direct"].astype(np.float64) * np.nan
    np.savez(p, **d)
    with pytest.raises(FormatError, match="'direct' contains NaN or Inf"):
        formats.load_transport(p)


# --------------------------------------------------------------------------- lights in files

def _v2_lighting(tmp_path, **members):
    p = tmp_path / "l.npz"
    formats.save_lighting(p, np.ones((4, 3)), {}, Lights([[0.0, 1.0, 0.0]], [[1.0, 1.0, 1.0]],
                                                         [0.01]))
    d = raw(p)
    for k, v in members.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = np.asarray(v)
    np.savez(p, **d)
    return p


@pytest.mark.parametrize("members, text", [
    ({"lights_radiance": np.float32([[-1, 0, 0]])}, "'lights_radiance' must be finite, >= 0"),
    ({"lights_direction": np.float32([[0, 2, 0]])}, "'lights_direction' must be unit vectors"),
    ({"lights_solid_angle": np.float32([0])}, r"'lights_solid_angle' must be in \(0, 2 pi\]"),
    ({"lights_solid_angle": np.float32([7])}, r"'lights_solid_angle' must be in \(0, 2 pi\]"),
    ({"lights_solid_angle": np.float32([0.1, 0.2])}, r"'lights_solid_angle' must be a \(1,\)"),
    ({"lights_radiance": np.array(["a", "b", "c"])}, "'lights_radiance' must be a float array"),
    ({"lights_radiance": np.float32([[np.nan, 0, 0]])}, "'lights_radiance' must be finite"),
    ({"lights_radiance": None}, "has 'lights_direction', 'lights_solid_angle' but not "
                                "'lights_radiance'"),
])
def test_invalid_lights_in_a_file_name_the_member(tmp_path, members, text):
    p = _v2_lighting(tmp_path, **members)
    with pytest.raises(FormatError, match=text) as info:
        formats.load_lighting(p)
    assert str(info.value).startswith(f"{p}: ") and "\n" not in str(info.value)


# --------------------------------------------------------------------------- metadata types

@pytest.mark.parametrize("field, value, text", [
    ("version", "abc", "'version' must be an integer, got 'abc'"),
    ("version", 1.0, "'version' must be an integer, got 1.0"),
    ("version", np.bytes_(b"2"), "'version' must be an integer, got bytes b'2'"),
    ("version", [2, 2], r"'version' must be an integer, got an array of shape \(2,\)"),
    ("bands", np.nan, "'bands' must be an integer, got nan"),
    ("n_vertices", "three", "'n_vertices' must be an integer, got 'three'"),
    ("n_faces", 1.5, "'n_faces' must be an integer"),
    ("format", np.bytes_(b"prt-transport"), "'format' must be text, got bytes"),
    ("fingerprint", np.bytes_(b"abc"), "'fingerprint' must be text, got bytes"),
    ("kind", 3, "'kind' must be text, got 3"),
    ("per_channel", 1, "'per_channel' must be true or false, got 1"),
    ("epsilon", "small", "'epsilon' must be a finite number, got 'small'"),
    ("epsilon", np.inf, "'epsilon' must be a finite number, got inf"),
    ("seed", 0.5, "'seed' must be an integer"),
    ("convention", 7, "'convention' must be text"),
])
def test_mistyped_metadata_is_one_line_naming_file_and_field(tmp_path, field, value, text):
    p = _v2_transport(tmp_path, **{field: value})
    with pytest.raises(FormatError, match=text) as info:
        formats.load_transport(p)
    assert str(info.value).startswith(f"{p}: ") and "\n" not in str(info.value)


@pytest.mark.parametrize("field, value", [("version", "abc"), ("bands", np.nan),
                                          ("convention", np.bytes_(b"x"))])
def test_mistyped_lighting_metadata_is_refused(tmp_path, field, value):
    p = _v2_lighting(tmp_path, **{field: value})
    with pytest.raises(FormatError, match=f"'{field}' must be"):
        formats.load_lighting(p)


def test_prt_info_and_render_refuse_mistyped_files_in_one_line(prt, tmp_path):
    p = _v2_transport(tmp_path, n_vertices="three")
    for args in (("info", p), ("-q", "info", p),
                 ("render", V1 / "tiny.obj", "-t", p, "-l", V1 / "light.npz", "-o",
                  tmp_path / "r.png")):
        r = prt(*args)
        assert r.exit_code == 2, r.output
        assert r.stderr.strip() == f"prt: {p}: 'n_vertices' must be an integer, got 'three'"
    assert not (tmp_path / "r.png").exists()


# --------------------------------------------------------------------------- array headers

def _zip(path, members: dict, compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy_header(shape, descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue()


@pytest.mark.parametrize("compression", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_a_header_announcing_an_absurd_array_is_refused_before_allocating(tmp_path, compression):
    p = _zip(tmp_path / "huge.npz", {"coeffs.npy": _npy_header((10**12,)) + b"\0" * 8},
             compression)
    t0 = time.perf_counter()
    with pytest.raises(FormatError, match=r"member 'coeffs.npy' announces a float64 array of "
                                          r"shape \(1000000000000,\) \(8 TB\) but holds 8 bytes"):
        formats.read_npz(p)
    assert time.perf_counter() - t0 < 1.0


def test_a_plain_zip_or_a_damaged_header_is_a_format_error(tmp_path, prt):
    plain = _zip(tmp_path / "plain.npz", {"notes.txt": b"hello"})
    with pytest.raises(FormatError, match="member 'notes.txt' is not a .npy array"):
        formats.read_npz(plain)
    damaged = _zip(tmp_path / "damaged.npz", {"coeffs.npy": b"\x93NUMPY\x01\x00\x10\x00{garbage"})
    with pytest.raises(FormatError, match="'coeffs.npy' is not a readable .npy array"):
        formats.load_lighting(damaged)
    pickled = _zip(tmp_path / "obj.npz", {"coeffs.npy": _npy_header((2,), "|O") + b"\0" * 16})
    with pytest.raises(FormatError, match="pickled"):
        formats.read_npz(pickled)
    for p in (plain, damaged):
        r = prt("info", p)
        assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.output


def test_npz_reader_gives_what_numpy_gives(tmp_path):
    """The safe reader returns numpy's arrays: dtypes, shapes, Fortran order, 0-d, empty,
    compressed members."""
    arrays = {"a": np.arange(12, dtype="<f4").reshape(3, 4), "b": np.asfortranarray(
        np.arange(6.0).reshape(2, 3)), "c": np.array("text"), "d": np.zeros((0, 3)),
        "e": np.array(7, dtype=">i8"), "f": np.array(True)}
    for saver in (np.savez, np.savez_compressed):
        p = tmp_path / "x.npz"
        saver(p, **arrays)
        got = formats.read_npz(p)
        assert set(got) == set(arrays)
        for k, v in arrays.items():
            assert got[k].dtype == v.dtype and got[k].shape == v.shape
            np.testing.assert_array_equal(got[k], v)
    got["a"][0, 0] = 5.0                        # writable, like numpy's


def test_the_fixture_copy_reads_the_same(tmp_path):
    # read_npz on prt's own reproducible writer's output and on a plain copy of a fixture.
    shutil.copy(V1 / "light.npz", tmp_path / "l.npz")
    a, b = formats.read_npz(tmp_path / "l.npz"), raw(V1 / "light.npz")
    assert set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)


def test_the_kind_of_a_set_of_members_is_the_tables():
    """A bake's kind follows from its members through the table of kinds alone."""
    t, t3 = np.zeros((4, 9)), np.zeros((4, 9, 3))
    atlas = ("texel_rows", "coverage", "atlas_uv")
    assert formats.transport.kind_of(t, ()) == "diffuse"
    assert formats.transport.kind_of(t3, ("direct", "back")) == "diffuse-rgb"
    assert formats.transport.kind_of(t, ("visibility",)) == "glossy"
    assert formats.transport.kind_of(t, ("visibility", *atlas)) == "glossy-texel"
    assert formats.transport.kind_of(t3, ("direct", *atlas)) == "diffuse-texel-rgb"
    with pytest.raises(ValueError):
        formats.transport.kind_of(t, ("visibility", "back"))
