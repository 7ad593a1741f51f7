"""The exporter registry: lookup by name and extension, what each target holds, refusals and
notes, and a new target reaching the commands without touching them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prt_cli import formats
from prt_cli.errors import MismatchError, OutputError, ParameterError
from prt_cli.conventions import DEFAULT_BANDS
from prt_cli.formats import registry
from prt_cli.formats.registry import Exporter, Holds
from prt_cli.lights import Lights
from prt_cli.meshio import load_mesh

V1 = Path(__file__).parent / "data" / "v1"


def lighting(bands=3, lights=None):
    c = np.random.default_rng(0).normal(size=(bands * bands, 3))
    return formats.Lighting(c, {"source": "x.hdr"}, None, lights or Lights.none())


def test_todays_targets():
    assert list(registry.exporters("lighting")) == ["npz", "json", "games202", "threejs", "gltf",
                                                    "filament", "unity", "babylon"]
    assert list(registry.exporters("transport")) == ["npz"]
    assert list(registry.exporters("mesh+transport")) == ["games202", "gltf", "ply",
                                                          "gltf-lightmap", "obj", "ply-lightmap"]
    # One extension, two exporters: the transport's kind picks (per vertex or per texel).
    assert registry.pick("mesh+transport", "a.glb").name == "gltf"
    assert registry.pick("mesh+transport", "a.glb", kind="diffuse").name == "gltf"
    assert registry.pick("mesh+transport", "a.glb", kind="diffuse-texel").name == "gltf-lightmap"
    assert registry.pick("mesh+transport", "a.ply", kind="diffuse-texel-rgb").name == "ply-lightmap"
    g = registry.get("mesh+transport", "games202")
    assert g.file_name == "transport.txt" and not g.holds.per_channel
    assert registry.get("lighting", "npz").holds.lights
    assert not registry.get("lighting", "json").holds.lights


@pytest.mark.parametrize("name, fmt, expected", [
    ("l.npz", None, "npz"), ("L.NPZ", None, "npz"), ("l.json", None, "json"),
    ("light.txt", None, "games202"), ("l.txt", "games202", "games202"), ("l.npz", "npz", "npz")])
def test_pick_follows_the_extension(name, fmt, expected):
    assert registry.pick("lighting", name, fmt).name == expected


@pytest.mark.parametrize("name, fmt, error, text", [
    ("l.npz", "exr", ParameterError, "fmt must be one of npz, json, games202, threejs, gltf, "
                                     "filament, unity, babylon, got 'exr'"),
    ("l.npz", "json", ParameterError, "l.npz: fmt json writes a JSON file; name the output .json"),
    ("l.exr", None, OutputError, "l.exr: a lighting file is named .npz (prt), .json (JSON), "
                                 ".txt (GAMES202 light.txt) or .glb (glTF binary), got '.exr'"),
    ("light", "npz", OutputError, "got 'no extension'"),
])
def test_pick_refusals_name_the_parameter(name, fmt, error, text):
    with pytest.raises(error) as info:
        registry.pick("lighting", name, fmt)
    assert text in str(info.value)
    if error is ParameterError:
        assert info.value.render({"fmt": "--format"}).startswith(
            "--format must" if fmt == "exr" else "--format json writes")


def test_sh_only_targets_get_the_lights_folded_in_that_npz_keeps(tmp_path):
    """conventions §7: JSON and GAMES202 light.txt hold SH only, so they receive coeffs + the
    lights' own SH projection (the whole map); the .npz keeps the lights as lights."""
    lights = Lights([[0.0, 1, 0]], [[5.0, 4, 3]], [0.01])
    lit = lighting(lights=lights)
    whole = lit.coeffs + lights.sh(3)
    for name in ("json", "games202"):
        report = registry.export(registry.get("lighting", name), tmp_path / f"l.{name}",
                                 lighting=lit)
        assert len(report.notes) == 1 and "folded into its 3-band SH" in report.notes[0]
        # byte for byte what the same target writes for a lighting that is the whole map
        registry.export(registry.get("lighting", name), tmp_path / f"w.{name}",
                        lighting=formats.Lighting(whole, {**lit.meta, "folded_lights": 1}))
        assert (tmp_path / f"l.{name}").read_bytes() == (tmp_path / f"w.{name}").read_bytes()
    coeffs, doc = formats.read_lighting_json(tmp_path / "l.json")
    np.testing.assert_allclose(coeffs, whole, rtol=1e-12)
    assert doc["folded_lights"] == 1
    assert np.abs(whole - lit.coeffs).max() > 0.01            # the fold changed something
    report = registry.export(registry.get("lighting", "npz"), tmp_path / "l.npz", lighting=lit)
    assert report.notes == [] and len(formats.load_lighting(tmp_path / "l.npz").lights) == 1


def test_the_fold_applies_the_lightings_own_window(tmp_path):
    from prt_cli import sh

    lights = Lights([[0.6, 0, 0.8]], [[50.0, 50, 50]], [0.002])
    lit = formats.Lighting(np.zeros((16, 3)), {"window": "hann", "window_strength": 1.5}, None,
                           lights)
    folded = formats.fold_lights(lit)
    np.testing.assert_allclose(folded.coeffs, sh.apply_window(lights.sh(4), "hann", 1.5),
                               rtol=1e-12)
    assert len(folded.lights) == 0 and folded.meta["folded_lights"] == 1
    assert formats.fold_lights(folded) is folded


def test_games202_light_notes_the_band_count_its_client_reads(tmp_path):
    e = registry.get("lighting", "games202")
    assert registry.export(e, tmp_path / "a.txt", lighting=lighting(3)).notes == []
    assert registry.export(e, tmp_path / "b.txt", lighting=lighting(4)).notes == [
        "GAMES202's WebGL framework reads 9 coefficients (3 bands); wrote 16"]


def test_transport_targets_check_kind_mesh_and_channels(tmp_path):
    mesh = load_mesh(V1 / "tiny.obj")
    e = registry.get("mesh+transport", "games202")
    rgb = formats.load_transport(V1 / "tiny.interreflected.prt.npz")
    report = registry.export(e, tmp_path / "transport.txt", transport=rgb, mesh=mesh)
    assert report.summary == "GAMES202 transport (4 faces x 3 corners)"
    assert report.notes == ["GAMES202 transport holds one transport vector per vertex: the "
                            "per-channel transport was written as the mean of its three channels"]
    glossy = formats.Transport(rgb.transport[:, :, 0], {"kind": "glossy", **rgb.meta})
    glossy.meta["kind"] = "glossy"
    with pytest.raises(OutputError, match="games202 cannot hold a glossy transport"):
        registry.check(e, tmp_path / "t.txt", transport=glossy, mesh=mesh)
    other = formats.Transport(rgb.transport, {**rgb.meta, "fingerprint": "0123456789abcdef"})
    with pytest.raises(MismatchError, match="belongs to another mesh"):
        registry.check(e, tmp_path / "t.txt", transport=other, mesh=mesh)
    with pytest.raises(ValueError, match="needs mesh"):
        registry.check(e, tmp_path / "t.txt", transport=rgb)


def test_transport_npz_target_round_trips_every_kind(tmp_path):
    e = registry.get("transport", "npz")
    for name in ("tiny.unshadowed.prt.npz", "tiny.interreflected.prt.npz"):
        t = formats.load_transport(V1 / name)
        registry.export(e, tmp_path / name, transport=t)
        back = formats.load_transport(tmp_path / name)
        assert back.kind == t.kind and back.meta["version"] == 2
        np.testing.assert_array_equal(back.transport, t.transport)


def test_band_limit_truncates_with_one_note_and_the_writer_gets_the_first_bands(tmp_path,
                                                                                   monkeypatch):
    written = []
    small = Exporter("nine", "lighting", (".sh9",),
                     lambda path, *, lighting: written.append(lighting.coeffs.copy()),
                     Holds(max_bands=3), label="nine coefficients", writes="a .sh9 file")
    monkeypatch.setitem(registry.EXPORTERS, "lighting",
                        {**registry.EXPORTERS["lighting"], "nine": small})
    four = lighting(4)
    report = registry.export(small, tmp_path / "l.sh9", lighting=four)
    assert len(report.notes) == 1
    assert report.notes[0].startswith("nine coefficients holds 3 bands: kept the first 9 of 16 "
                                      "coefficients (band 3 dropped)")
    np.testing.assert_array_equal(written[0], four.coeffs[:9])    # exactly the first bands
    assert registry.export(small, tmp_path / "l.sh9", lighting=lighting(3)).notes == []
    assert len(written) == 2 and written[1].shape == (9, 3)


def test_registering_twice_is_a_bug():
    with pytest.raises(ValueError, match="registered already"):
        registry.register(registry.get("lighting", "npz"))
    with pytest.raises(ValueError, match="takes one of"):
        registry.register(Exporter("x", "mesh", (".x",), print, Holds(), "x", "x"))


def test_a_new_lighting_target_reaches_prt_project_untouched(prt, tmp_path, monkeypatch):
    """What adding an engine target takes: one entry, and `prt project -o X.ext` writes it."""
    from prt_cli.imageio import write_image

    def write(path, *, lighting):
        Path(path).write_text(f"{lighting.bands} bands\n")

    probe = Exporter("probe", "lighting", (".probe",), write, Holds(), label="test probe",
                     writes="a probe file", notes=lambda *, lighting: ["probes are tests"])
    monkeypatch.setitem(registry.EXPORTERS, "lighting",
                        {**registry.EXPORTERS["lighting"], "probe": probe})
    sky = tmp_path / "sky.exr"
    write_image(sky, np.ones((8, 16, 3), np.float32))
    r = prt("project", sky, "-o", tmp_path / "l.probe")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "l.probe").read_text() == f"{DEFAULT_BANDS} bands\n"
    assert "prt: warning: probes are tests" in r.stderr and ", probe in " in r.stdout
    r = prt("project", sky, "-o", tmp_path / "l.exr")
    assert (".npz (prt), .json (JSON), .txt (GAMES202 light.txt), .glb (glTF binary) or .probe "
            "(test probe)") in r.stderr
    r = prt("project", sky, "-o", tmp_path / "l.npz", "--format", "probe")
    assert r.stderr.strip() == (f"prt: {tmp_path / 'l.npz'}: --format probe writes a probe "
                                "file; name the output .probe")


def test_bake_notes_what_games202_reduces(tmp_path, prt):
    r = prt("bake", V1 / "tiny.obj", "-o", tmp_path / "t.prt.npz", "--mode", "interreflected",
            "--samples", 4, "--albedo", "0.9,0.5,0.1", "--format", "games202")
    assert r.exit_code == 0, r.output
    assert ("transport.txt: GAMES202 transport holds one transport vector per vertex" in r.stderr)
    assert (tmp_path / "transport.txt").exists()
