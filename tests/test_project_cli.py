"""``prt project`` through the CLI: outputs and metadata, options, and its bad inputs (unreadable,
foreign or damaged maps, bad options), each one line and exit 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from prt_cli import envmap as E
from prt_cli import formats, sh
from prt_cli.conventions import DEFAULT_BANDS
from prt_cli.envmap import FACE_NAMES
from prt_cli.imageio import read_image, write_image
from prt_cli.rotation import parse_rotation, rotate_coeffs

#: The CLI writes float32 coefficients; comparisons with the float64 API allow float32 rounding.
F32_RTOL = 1e-6


def _sky(h=32):
    """A smooth, positive, asymmetric lat-long map (H, 2H, 3)."""
    d = E.latlong_directions(2 * h, h)
    base = 1.0 + 0.5 * d[..., 1:2] + 0.3 * d[..., 0:1] * d[..., 2:3]
    return (base * np.array([1.0, 0.8, 0.6])).astype(np.float32)


@pytest.fixture
def sky(tmp_path):
    path = tmp_path / "sky.exr"
    write_image(path, _sky())
    return path


def _load(path):
    return formats.load_lighting(path)


# --------------------------------------------------------------------------- success paths

def test_default_writes_the_default_band_count_with_provenance(prt, sky, tmp_path):
    out = tmp_path / "out" / "light.npz"
    r = prt("project", sky, "-o", out)
    assert r.exit_code == 0, r.output
    light = _load(out)
    n = DEFAULT_BANDS
    assert light.coeffs.shape == (n * n, 3) and light.bands == n
    api = E.project_envmap(E.load_envmap(sky), n)
    np.testing.assert_allclose(light.coeffs, api, rtol=F32_RTOL, atol=1e-6)
    m = light.meta
    assert m["layout"] == "latlong" and m["window"] == "none" and m["source"].endswith("sky.exr")
    # the map is also recorded relative to the lighting file's folder (a moved project)
    assert (out.parent / m["source_relative"]).resolve() == Path(sky).resolve()
    assert m["rotation"].shape == (3, 3) and np.allclose(m["rotation"], np.eye(3))
    for key in ("exposure", "scale", "sanitized_nan_inf", "sanitized_negative", "min_radiance",
                "min_irradiance", "time_read_s", "time_project_s", "source_size", "encoding"):
        assert key in m, key
    assert "wrote" in r.stdout and "minimum over the sphere" in r.stdout


def test_json_and_games202_formats_hold_the_same_lighting(prt, sky, tmp_path):
    assert prt("project", sky, "-o", tmp_path / "l.npz", "--bands", "4").exit_code == 0
    ref = _load(tmp_path / "l.npz").coeffs
    assert prt("project", sky, "-o", tmp_path / "l.json", "--bands", "4").exit_code == 0
    doc = json.loads((tmp_path / "l.json").read_text())
    assert doc["bands"] == 4 and doc["layout"] == "latlong"
    np.testing.assert_allclose(np.array(doc["coeffs"]), ref, rtol=F32_RTOL, atol=1e-6)
    r = prt("project", sky, "-o", tmp_path / "light.txt", "--bands", "4")  # .txt → games202
    assert r.exit_code == 0
    assert "9 coefficients" in r.stderr  # warns: GAMES202 reads 3 bands
    g = np.loadtxt(tmp_path / "light.txt")
    assert g.shape == (16, 3)
    np.testing.assert_allclose(g * formats.mirror_x_signs(4)[:, None], ref, rtol=1e-6, atol=1e-6)


def test_exposure_is_in_stops_and_combines_with_scale(prt, sky, tmp_path):
    prt("project", sky, "-o", tmp_path / "a.npz")
    prt("project", sky, "-o", tmp_path / "b.npz", "--exposure", "1", "--scale", "0.25")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    np.testing.assert_allclose(b.coeffs, a.coeffs * 0.5, rtol=F32_RTOL)
    assert b.meta["exposure"] == 1.0 and b.meta["scale"] == 0.25


def test_rotate_option_rotates_the_lighting(prt, sky, tmp_path):
    prt("project", sky, "-o", tmp_path / "a.npz", "--bands", "5")
    prt("project", sky, "-o", tmp_path / "b.npz", "--bands", "5", "--rotate", "10,-70,35")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    R = parse_rotation("10,-70,35")
    np.testing.assert_allclose(b.coeffs, rotate_coeffs(a.coeffs, R), atol=1e-5)
    np.testing.assert_allclose(b.meta["rotation"], R)


def test_window_scales_each_band(prt, sky, tmp_path):
    prt("project", sky, "-o", tmp_path / "a.npz", "--bands", "6")
    prt("project", sky, "-o", tmp_path / "b.npz", "--bands", "6", "--window", "hann",
        "--window-strength", "1.5")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    np.testing.assert_allclose(b.coeffs, sh.apply_window(a.coeffs, "hann", 1.5), atol=1e-6)
    assert b.meta["window"] == "hann" and b.meta["window_strength"] == 1.5


def test_previews_are_reconstructions(prt, sky, tmp_path):
    r = prt("project", sky, "-o", tmp_path / "l.npz", "--bands", "4",
            "--preview", tmp_path / "p.exr", "--irradiance-preview", tmp_path / "e.exr",
            "--compare", tmp_path / "c.png", "--preview-width", "64")
    assert r.exit_code == 0, r.output
    c = _load(tmp_path / "l.npz").coeffs
    p = read_image(tmp_path / "p.exr")
    np.testing.assert_allclose(p, E.reconstruct_latlong(c, 64, 32), atol=1e-5)
    e = read_image(tmp_path / "e.exr")
    np.testing.assert_allclose(e, E.reconstruct_latlong(sh.irradiance_coeffs(c) / math.pi, 64, 32),
                               atol=1e-5)
    sheet = read_image(tmp_path / "c.png")
    tiles = 1 + len(E.compare_band_counts(4))        # original + 2, 3, 4 bands
    rows = (tiles + 1) // 2
    assert sheet.shape[:2] == (rows * (32 + 4) - 4, 2 * 64 + 4)


def test_white_map_gives_the_furnace_value(prt, tmp_path):
    write_image(tmp_path / "white.exr", np.ones((64, 128, 3), np.float32))
    prt("project", tmp_path / "white.exr", "-o", tmp_path / "l.npz", "--bands", "8")
    c = _load(tmp_path / "l.npz").coeffs
    np.testing.assert_allclose(c[0], math.sqrt(4 * math.pi), rtol=1e-6)
    assert np.abs(c[1:]).max() < 1e-6


def test_negative_reconstruction_is_reported_and_stored(prt, tmp_path):
    img = np.full((32, 64, 3), 0.01, np.float32)
    img[10:12, 20:22] = 500.0  # a small sun: low-band ringing goes negative
    write_image(tmp_path / "sun.exr", img)
    r = prt("project", tmp_path / "sun.exr", "-o", tmp_path / "l.npz", "--bands", "6",
            "--lights", "0")                                # all of it in SH
    assert r.exit_code == 0
    assert "negative" in r.stderr and "--window" in r.stderr
    m = _load(tmp_path / "l.npz").meta
    assert m["min_radiance"].min() < 0


def test_quiet_prints_nothing(prt, sky, tmp_path):
    r = prt("project", sky, "-o", tmp_path / "l.npz", "-q")
    assert r.exit_code == 0 and r.stdout == "" and r.stderr == ""
    r = prt("-q", "project", sky, "-o", tmp_path / "l2.npz")
    assert r.exit_code == 0 and r.stdout == ""


def test_sanitize_clamps_and_counts(prt, tmp_path):
    img = _sky()
    img[1, 2] = np.nan
    img[3, 4, 0] = -2.0
    write_image(tmp_path / "bad.exr", img)
    r = prt("project", tmp_path / "bad.exr", "-o", tmp_path / "l.npz", "--sanitize")
    assert r.exit_code == 0 and "clamped 1 NaN/Inf and 1 negative" in r.stderr
    m = _load(tmp_path / "l.npz").meta
    assert m["sanitized_nan_inf"] == 1 and m["sanitized_negative"] == 1


def test_face_folder_and_cross_agree_through_the_cli(prt, tmp_path):
    fn = lambda d: (1.5 + 0.4 * d[..., :1] - 0.3 * d[..., 1:2] * d[..., 2:3]) * np.ones(3)
    folder = tmp_path / "cube"
    folder.mkdir()
    img = np.zeros((4 * 16, 3 * 16, 3), np.float32)
    for name in FACE_NAMES:
        c, s, t = E.FACE_TABLE[name]
        f = E.Face(name, None, c, s, t)
        write_image(folder / f"{name}.pfm", fn(E.face_directions(f, 16)).astype(np.float32))
        row, col, vc, vr, vd = E.VCROSS_SLOTS[name]
        g = E.Face(name, None, vc, vr, vd)
        img[row * 16:(row + 1) * 16, col * 16:(col + 1) * 16] = fn(E.face_directions(g, 16))
    write_image(tmp_path / "cross.exr", img)
    assert prt("project", folder, "-o", tmp_path / "a.npz").exit_code == 0
    assert prt("project", tmp_path / "cross.exr", "-o", tmp_path / "b.npz").exit_code == 0
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    assert a.meta["layout"] == "faces" and b.meta["layout"] == "vcross"
    np.testing.assert_allclose(a.coeffs, b.coeffs, atol=1e-6)


def test_help_has_a_worked_example(prt):
    r = prt("project", "--help")
    assert r.exit_code == 0 and "prt project sky.hdr -o light.npz" in r.stdout


# --------------------------------------------------------------------------- bad input

def _bad_inputs(tmp_path):
    """name → (argv after 'project', file the message must name, text it must contain)."""
    cases = {}
    cases["missing"] = ([tmp_path / "nope.hdr"], "nope.hdr", "no such file")
    p = tmp_path / "garbage.exr"
    p.write_bytes(b"definitely not an OpenEXR file" * 4)
    cases["unreadable"] = ([p], "garbage.exr", "cannot read")
    p = tmp_path / "map.xyz"
    p.write_bytes(b"\0" * 64)
    cases["unknown extension"] = ([p], "map.xyz", "unknown image extension")
    p = tmp_path / "wide.exr"
    write_image(p, np.ones((20, 30, 3), np.float32))
    cases["not 2:1 lat-long"] = ([p, "--layout", "latlong"], "wide.exr", "must be 2:1")
    cases["unknown aspect"] = ([p], "wide.exr", "cannot tell the layout")
    p = tmp_path / "cross.exr"
    write_image(p, np.ones((40, 32, 3), np.float32))
    cases["cross of the wrong aspect"] = ([p, "--layout", "vcross"], "cross.exr", "3:4")
    cases["horizontal cross of the wrong aspect"] = ([p, "--layout", "hcross"], "cross.exr", "4:3")
    folder = tmp_path / "missing_face"
    folder.mkdir()
    for name in FACE_NAMES[:-1]:
        write_image(folder / f"{name}.exr", np.ones((8, 8, 3), np.float32))
    cases["missing face"] = ([folder], "missing_face", "missing negz")
    folder = tmp_path / "odd_face"
    folder.mkdir()
    for name in FACE_NAMES:
        n = 16 if name == "posy" else 8
        write_image(folder / f"{name}.exr", np.ones((n, n, 3), np.float32))
    cases["differently sized face"] = ([folder], "posy.exr", "same size")
    for label, value in (("nan", np.nan), ("inf", np.inf), ("negative", -1.0)):
        img = _sky()
        img[5, 5, 2] = value
        p = tmp_path / f"{label}.exr"
        write_image(p, img)
        cases[f"{label} pixels"] = ([p], f"{label}.exr",
                                    "negative" if label == "negative" else "NaN/Inf")
    good = tmp_path / "good.exr"
    write_image(good, _sky())
    cases["0 bands"] = ([good, "--bands", "0"], "good.exr", "--bands must be between 1 and 32")
    cases["too many bands"] = ([good, "--bands", "33"], "good.exr", "--bands must be between 1")
    return cases


BAD_CASES = ["missing", "unreadable", "unknown extension", "not 2:1 lat-long", "unknown aspect",
             "cross of the wrong aspect", "horizontal cross of the wrong aspect", "missing face",
             "differently sized face", "nan pixels", "inf pixels", "negative pixels", "0 bands",
             "too many bands"]


@pytest.mark.parametrize("existing", [False, True], ids=["no-output", "existing-output"])
@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_is_one_line_exit_2_and_no_output(prt, tmp_path, case, existing):
    argv, names, text = _bad_inputs(tmp_path)[case]
    out = tmp_path / "out" / "light.npz"
    out.parent.mkdir()
    if existing:
        out.write_bytes(b"the user's old file")
    r = prt("project", *argv, "-o", out, "--preview", tmp_path / "out" / "p.png")
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("prt: ") and names in lines[0] and text in lines[0], lines[0]
    assert "Traceback" not in r.output
    assert r.stdout == ""
    leftovers = sorted(p.name for p in out.parent.iterdir())
    assert leftovers == (["light.npz"] if existing else [])
    if existing:
        assert out.read_bytes() == b"the user's old file"


def test_bad_input_in_a_real_process(tmp_path):
    out = tmp_path / "light.npz"
    proc = subprocess.run([sys.executable, "-m", "prt_cli.cli", "project", str(tmp_path / "x.hdr"),
                           "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "x.hdr: no such file" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


@pytest.mark.parametrize("argv,text", [
    (["--layout", "diagonal"], "--layout must be one of"),
    (["--window", "box"], "--window must be one of"),
    (["--window", "hann", "--window-strength", "0"], "--window-strength must be > 0"),
    (["--scale", "0"], "--scale must be > 0"),
    (["--rotate", "nonsense"], "rotate"),
    (["--gamma", "-1"], "--gamma"),
    (["--format", "exr"], "--format must be one of"),
    (["--preview", "p.gif"], "--preview needs an image extension"),
])
def test_bad_options_are_one_line_errors(prt, sky, tmp_path, argv, text):
    out = tmp_path / "l.npz"
    r = prt("project", sky, "-o", out, *argv)
    assert r.exit_code == 2
    assert len(r.stderr.strip().splitlines()) == 1 and text in r.stderr, r.stderr
    assert not out.exists()


def test_png_is_decoded_from_srgb_or_with_gamma(prt, tmp_path):
    from PIL import Image

    Image.fromarray(np.full((16, 32, 3), 128, np.uint8)).save(tmp_path / "grey.png")
    prt("project", tmp_path / "grey.png", "-o", tmp_path / "a.npz")
    prt("project", tmp_path / "grey.png", "-o", tmp_path / "b.npz", "--gamma", "2.2")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    k = math.sqrt(4 * math.pi)
    np.testing.assert_allclose(a.coeffs[0], k * 0.2158605, rtol=1e-5)      # sRGB mid-grey
    np.testing.assert_allclose(b.coeffs[0], k * (128 / 255) ** 2.2, rtol=1e-5)
    assert a.meta["encoding"] == "srgb" and b.meta["encoding"] == "gamma 2.2"


def test_gamma_on_a_float_map_warns(prt, sky, tmp_path):
    r = prt("project", sky, "-o", tmp_path / "l.npz", "--gamma", "2.2")
    assert r.exit_code == 0 and "--gamma only applies" in r.stderr


# --------------------------------------------------------------------------- outputs (QA 1, 5)

def _assert_refused(r, text, names=()):
    """Exit 2, one 'prt: …' line on stderr containing ``text`` and every name, nothing on
    stdout, no traceback."""
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("prt: "), r.stderr
    assert text in lines[0], lines[0]
    for name in names:
        assert name in lines[0], lines[0]
    assert r.stdout == "" and "Traceback" not in r.output and "Warning" not in r.stderr


def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("name,fmt,text", [
    ("lg.npz", "games202", "--format games202 writes a text file; name the output .txt"),
    ("lg.json", "games202", "--format games202 writes a text file; name the output .txt"),
    ("l.txt", "npz", "--format npz writes a prt .npz file; name the output .npz"),
    ("l.npz", "json", "--format json writes a JSON file; name the output .json"),
    ("l.exr", None, "a lighting file is named .npz (prt), .json (JSON), .txt (GAMES202 light.txt) or .glb"),
    ("l.npy", "npz", "a lighting file is named .npz (prt), .json (JSON), .txt (GAMES202 light.txt) or .glb"),
    ("light", None, "no extension"),
])
@pytest.mark.parametrize("existing", [False, True], ids=["new", "existing"])
def test_output_extension_must_name_the_format(prt, sky, tmp_path, name, fmt, text, existing):
    out = tmp_path / "o" / name
    out.parent.mkdir()
    if existing:
        out.write_bytes(b"the user's old file")
    r = prt("project", sky, "-o", out, *([] if fmt is None else ["--format", fmt]))
    _assert_refused(r, text, [name])
    assert _files(out.parent) == ({name: b"the user's old file"} if existing else {})


@pytest.mark.parametrize("name,fmt", [("l.npz", "npz"), ("l.json", "json"), ("l.txt", "games202"),
                                      ("L.NPZ", None), ("light.txt", None)])
def test_format_that_agrees_with_the_extension_is_accepted(prt, sky, tmp_path, name, fmt):
    out = tmp_path / name
    r = prt("project", sky, "-o", out, "--bands", 3,
            *([] if fmt is None else ["--format", fmt]))
    assert r.exit_code == 0, r.output
    if out.suffix.lower() == ".npz":
        assert _load(out).bands == 3
    elif out.suffix == ".json":
        assert json.loads(out.read_text())["bands"] == 3
    else:
        assert np.loadtxt(out).shape == (9, 3)


@pytest.mark.parametrize("name", ["l.txt", "SH.TXT.txt", "lights.txt"])
def test_a_txt_named_neither_light_txt_nor_sh_txt_needs_format(prt, sky, tmp_path, name):
    """Two .txt targets hold the same numbers in different frames and scalings: only their
    clients' own file names decide, never silently the other one."""
    out = tmp_path / "o" / name
    out.parent.mkdir()
    r = prt("project", sky, "-o", out)
    _assert_refused(r, "is light.txt (GAMES202 light.txt) or sh.txt (Filament sh.txt): name "
                       "it so, or pass --format games202|filament", [name])
    assert _files(out.parent) == {}
    r = prt("project", sky, "-o", tmp_path / "sh.txt", "--bands", 3, "-q")
    assert r.exit_code == 0 and "Filament" in prt("info", tmp_path / "sh.txt").stdout


def test_output_named_like_the_input_map_leaves_it_intact(prt, tmp_path):
    """QA 1: `project same.exr -o same.exr` used to replace the map by a zip."""
    src = tmp_path / "same.exr"
    write_image(src, _sky())
    before = src.read_bytes()
    _assert_refused(prt("project", src, "-o", src), "a lighting file is named", ["same.exr"])
    assert src.read_bytes() == before and _files(tmp_path) == {"same.exr": before}


@pytest.mark.parametrize("which", ["--preview", "--irradiance-preview", "--compare"])
def test_an_image_output_on_the_input_map_is_refused(prt, tmp_path, which):
    src = tmp_path / "same.exr"
    write_image(src, _sky())
    before = src.read_bytes()
    r = prt("project", src, "-o", tmp_path / "l.npz", which, tmp_path / "." / "same.exr")
    _assert_refused(r, "is also the input", ["same.exr"])
    assert _files(tmp_path) == {"same.exr": before}


def test_a_preview_on_a_face_of_the_folder_is_refused(prt, tmp_path):
    folder = tmp_path / "cube"
    folder.mkdir()
    for name in FACE_NAMES:
        write_image(folder / f"{name}.exr", np.full((8, 8, 3), 0.5, np.float32))
    before = _files(folder)
    r = prt("project", folder, "-o", tmp_path / "l.npz", "--compare", folder / "negz.exr")
    _assert_refused(r, "is also the input", ["negz.exr"])
    assert _files(folder) == before and not (tmp_path / "l.npz").exists()


@pytest.mark.parametrize("argv,text", [
    (["-o", "pp.png", "--preview", "pp.png"], "a lighting file is named"),       # QA 5
    (["-o", "l.npz", "--preview", "pp.png", "--compare", "pp.png"], "refusing to overwrite"),
    (["-o", "l.npz", "--preview", "pp.exr", "--irradiance-preview", "pp.exr"],
     "refusing to overwrite"),
    (["-o", "l.npz", "--irradiance-preview", "e.png", "--compare", "./e.png"],
     "refusing to overwrite"),
])
def test_two_outputs_on_one_path_are_refused(prt, sky, tmp_path, monkeypatch, argv, text):
    work = tmp_path / "w"
    work.mkdir()
    (work / "pp.png").write_bytes(b"old preview")
    monkeypatch.chdir(work)
    _assert_refused(prt("project", sky, *argv), text)
    assert _files(work) == {"pp.png": b"old preview"}


# --------------------------------------------------------------------------- overflow (QA 2, 4)

@pytest.mark.parametrize("argv,text", [
    (["--exposure", "2000"], "--exposure must be between -64 and 64 stops, got 2000"),
    (["--exposure", "-2000"], "--exposure must be between -64 and 64 stops, got -2000"),
    (["--exposure", "64.5"], "--exposure must be between -64 and 64"),
    (["--exposure", "inf"], "--exposure must be a finite number"),
    (["--scale", "nan"], "--scale must be a finite number"),
    (["--scale", "-1"], "--scale must be > 0"),
    (["--scale", "1e300", "--exposure", "64"], "--scale 1e+300 x 2^64 overflows"),
    (["--scale", "1e-310", "--exposure", "-64"], "--scale 1e-310 x 2^-64 underflows to 0"),
])
def test_exposure_and_scale_out_of_range_are_refused_before_reading(prt, sky, tmp_path, argv,
                                                                    text):
    out = tmp_path / "l.npz"
    _assert_refused(prt("project", sky, "-o", out, *argv), text, ["sky.exr"])
    assert not out.exists()


def _huge_map(tmp_path, value):
    p = tmp_path / f"huge_{value:g}.exr"
    write_image(p, np.full((16, 32, 3), value, np.float32))
    return p


@pytest.mark.parametrize("case", ["exposure 200 (QA 4)", "exposure 60", "scale 1e300",
                                  "pixels 3e38", "pixels 1e38 window"])
def test_lighting_beyond_float32_is_refused_without_warnings(prt, sky, tmp_path, case):
    """QA 4: these wrote ±inf coefficients with exit 0 and RuntimeWarnings on stderr.
    (--exposure 200 is now refused up front; 60 stops or a huge --scale reach the check.)"""
    argv = {"exposure 200 (QA 4)": [sky, "--exposure", "200"],
            "exposure 60": [sky, "--exposure", "60", "--scale", "1e30"],
            "scale 1e300": [sky, "--scale", "1e300"],
            "pixels 3e38": [_huge_map(tmp_path, 3e38)],
            "pixels 1e38 window": [_huge_map(tmp_path, 1e38), "--window", "hann"]}[case]
    out = tmp_path / "o" / "l.npz"
    out.parent.mkdir()
    out.write_bytes(b"old lighting")
    r = prt("project", *argv, "-o", out, "--preview", out.parent / "p.exr")
    text = ("--exposure must be between" if "200" in case
            else "the projected lighting overflows float32 (pixel values x scale too large")
    _assert_refused(r, text, [argv[0].name])
    assert _files(out.parent) == {"l.npz": b"old lighting"}


def test_lighting_that_underflows_float32_is_refused(prt, sky, tmp_path):
    out = tmp_path / "l.npz"
    r = prt("project", sky, "-o", out, "--scale", "1e-300", "--exposure", "-64")
    _assert_refused(r, "the projected lighting underflows float32", ["sky.exr"])
    assert not out.exists()


def test_largest_representable_lighting_is_written_finite(prt, tmp_path):
    # 5e37 everywhere: coeffs[0] = √(4π)·5e37 ≈ 1.77e38 < FLT_MAX ≈ 3.40e38, so the check must
    # not be over-eager (and the float32 sums inside the projection must not overflow)
    src = _huge_map(tmp_path, 5e37)
    r = prt("project", src, "-o", tmp_path / "l.npz", "--preview", tmp_path / "p.exr",
            "--irradiance-preview", tmp_path / "e.exr")
    assert r.exit_code == 0, r.output
    c = _load(tmp_path / "l.npz").coeffs
    np.testing.assert_allclose(c[0], math.sqrt(4 * math.pi) * 5e37, rtol=1e-6)
    for name in ("p.exr", "e.exr"):
        assert np.isfinite(read_image(tmp_path / name)).all(), name


def test_compare_sheet_of_a_sun_brighter_than_float32_stays_finite(prt, tmp_path):
    # one pixel at 3e38 doubled by --exposure 1 exceeds FLT_MAX, but its integral (× its solid
    # angle ≈ 0.01 sr) is a valid lighting: the sheet's original tile is clipped, not inf
    img = np.full((32, 64, 3), 1.0, np.float32)
    img[24, 48] = 3e38                      # bottom right: clear of the tile's label
    write_image(tmp_path / "sun.exr", img)
    r = prt("project", tmp_path / "sun.exr", "-o", tmp_path / "l.npz", "--exposure", "1",
            "--compare", tmp_path / "c.exr", "--preview-width", "64")
    assert r.exit_code == 0, r.output
    assert np.isfinite(_load(tmp_path / "l.npz").coeffs).all()
    sheet = read_image(tmp_path / "c.exr")
    assert np.isfinite(sheet).all() and sheet.max() == np.finfo(np.float32).max


def test_overflow_in_a_real_process_is_one_line_without_warnings(tmp_path):
    src = _huge_map(tmp_path, 3e38)
    out = tmp_path / "l.npz"
    proc = subprocess.run([sys.executable, "-W", "default", "-m", "prt_cli.cli", "project",
                           str(src), "-o", str(out), "--bands", "4"],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert f"{src.name}: the projected lighting overflows float32" in proc.stderr, proc.stderr
    assert "Warning" not in proc.stderr and not out.exists()


def test_reproducible_lighting_files_are_byte_identical(prt, sky, tmp_path):
    outs = []
    for name in ("a.npz", "b.npz"):
        r = prt("project", sky, "-o", tmp_path / name, "--bands", 4, "--reproducible")
        assert r.exit_code == 0, r.output
        outs.append((tmp_path / name).read_bytes())
    assert outs[0] == outs[1]
    assert "time_read_s" not in formats.load_lighting(tmp_path / "a.npz").meta
    r = prt("project", sky, "-o", tmp_path / "c.npz", "--bands", 4)
    assert "time_read_s" in formats.load_lighting(tmp_path / "c.npz").meta


def test_ringing_advice_does_not_repeat_the_window_in_use(prt, tmp_path):
    # A narrow bright spot rings at 8 bands with or without a (weak) window.
    d = E.latlong_directions(128, 64)
    img = (1.0 + 1e4 * (d[..., 2:3] > 0.995)).astype(np.float32) * np.ones(3, np.float32)
    spot = tmp_path / "spot.exr"
    write_image(spot, img)
    r = prt("project", spot, "-o", tmp_path / "n.npz", "--bands", 8, "--lights", 0)
    assert "try --window hann" in r.stderr
    r = prt("project", spot, "-o", tmp_path / "w.npz", "--bands", 8, "--window", "hann",
            "--window-strength", 0.3, "--lights", 0)
    assert "negative somewhere" in r.stderr and "try --window hann" not in r.stderr
    assert "--window-strength" in r.stderr


# --------------------------------------------------------------------------- --lights

def _sunny(tmp_path, suns=((0.3, 0.6, 0.74),)):
    """_sky() at 128×256 with small bright discs (each ~10 % of the energy) at ``suns``."""
    img = _sky(128)
    d = E.latlong_directions(256, 128)
    for s in suns:
        s = np.asarray(s) / np.linalg.norm(s)
        img[d @ s > np.cos(np.radians(1.5))] += 150.0
    path = tmp_path / "sunny.exr"
    write_image(path, img)
    return path


def test_lights_auto_is_the_default_and_is_reported(prt, tmp_path):
    src = _sunny(tmp_path)
    r = prt("project", src, "-o", tmp_path / "l.npz", "--bands", 4)
    assert r.exit_code == 0, r.output
    assert "lights (auto): 1 split off the map" in r.stdout
    assert "light 1: azimuth" in r.stdout and "of the energy" in r.stdout
    lit = _load(tmp_path / "l.npz")
    assert len(lit.lights) == 1 and lit.meta["split"] == "auto" and lit.meta["split_found"] == 1
    # the preview shows what the lighting holds: the residual's SH and the light as its disc,
    # not the light's own SH (whose ringing would cover the sphere)
    r = prt("project", src, "-o", tmp_path / "p.npz", "--preview", tmp_path / "p.exr",
            "--preview-width", 256, "--bands", 4, "-q")
    shown = read_image(tmp_path / "p.exr")
    lit = _load(tmp_path / "p.npz")
    residual = E.reconstruct_latlong(lit.coeffs, 256, 128)
    disc = np.abs(shown - residual).max(axis=2) > 1e-4
    d = E.latlong_directions(256, 128)
    np.testing.assert_array_equal(disc, d @ lit.lights.direction[0]
                                  >= np.cos(lit.lights.half_angle[0]))
    assert disc.sum() >= 3
    np.testing.assert_allclose(shown[disc] - residual[disc],
                               np.broadcast_to(lit.lights.radiance[0], (disc.sum(), 3)),
                               rtol=1e-5)


def test_the_residual_preview_has_no_hole_and_no_sun(prt, tmp_path):
    src = _sunny(tmp_path)
    r = prt("project", src, "-o", tmp_path / "l.npz", "--residual-preview", tmp_path / "r.exr",
            "--preview-width", 256, "-q")
    assert r.exit_code == 0, r.output
    rest, original = read_image(tmp_path / "r.exr"), read_image(src)
    assert original.max() > 100 and rest.max() < 3           # the sun is out, the sky stays
    assert rest.min() > 0.1                                   # and nowhere a hole
    # without lights it is the map itself
    prt("project", src, "-o", tmp_path / "z.npz", "--lights", 0, "-q", "--residual-preview",
        tmp_path / "z.exr", "--preview-width", 256)
    np.testing.assert_allclose(read_image(tmp_path / "z.exr"), original, rtol=1e-6)


def test_lights_zero_keeps_everything_in_sh(prt, tmp_path):
    src = _sunny(tmp_path)
    prt("project", src, "-o", tmp_path / "a.npz", "--lights", 0, "-q")
    prt("project", src, "-o", tmp_path / "b.npz", "-q")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    assert len(a.lights) == 0 and a.meta["split"] == "0"
    # the split loses nothing: whole-map SH of b = a's (a cap is a disc to its shape)
    np.testing.assert_allclose(b.whole(), a.coeffs, rtol=2e-3, atol=2e-3 * a.coeffs[0].max())


def test_more_lights_asked_than_found_is_said_not_refused(prt, tmp_path):
    src = _sunny(tmp_path, suns=((0.3, 0.6, 0.74), (-0.8, 0.2, -0.5)))
    r = prt("project", src, "-o", tmp_path / "l.npz", "--lights", 5)
    assert r.exit_code == 0, r.output
    assert "lights (up to 5): 2 split off" in r.stdout
    assert "--lights 5: the map has only 2 compact bright sources; split off 2" in r.stderr
    r = prt("project", src, "-o", tmp_path / "one.npz", "--lights", 1, "-q")
    assert r.exit_code == 0 and len(_load(tmp_path / "one.npz").lights) == 1


def test_rotation_and_exposure_move_and_scale_the_lights(prt, tmp_path):
    src = _sunny(tmp_path)
    prt("project", src, "-o", tmp_path / "a.npz", "-q")
    prt("project", src, "-o", tmp_path / "b.npz", "--rotate", "y:90", "--exposure", 1, "-q")
    a, b = _load(tmp_path / "a.npz"), _load(tmp_path / "b.npz")
    from prt_cli.rotation import parse_rotation, rotate_coeffs

    r = parse_rotation("y:90")
    np.testing.assert_allclose(b.lights.direction, a.lights.direction @ r.T, atol=1e-6)
    np.testing.assert_allclose(b.lights.radiance, 2 * a.lights.radiance, rtol=1e-6)
    np.testing.assert_allclose(b.coeffs, 2 * rotate_coeffs(a.coeffs, r), rtol=1e-4, atol=1e-4)


def test_sh_only_outputs_get_the_whole_map(prt, tmp_path):
    src = _sunny(tmp_path)
    prt("project", src, "-o", tmp_path / "l.npz", "--bands", 4, "-q")
    r = prt("project", src, "-o", tmp_path / "l.json", "--bands", 4)
    assert r.exit_code == 0 and "folded into its 4-band SH" in r.stderr
    coeffs, doc = formats.read_lighting_json(tmp_path / "l.json")
    np.testing.assert_allclose(coeffs, _load(tmp_path / "l.npz").whole(), rtol=1e-6)
    assert doc["folded_lights"] == 1


@pytest.mark.parametrize("value", ["-1", "two", "1.5", "65"])
def test_bad_light_counts_are_one_line_and_write_nothing(prt, sky, tmp_path, value):
    r = prt("project", sky, "-o", tmp_path / "l.npz", "--lights", value)
    assert r.exit_code == 2 and len(r.stderr.splitlines()) == 1
    assert "--lights must be auto or a whole number from 0 to 64" in r.stderr
    assert str(sky) in r.stderr and not (tmp_path / "l.npz").exists()
