"""``prt view`` without a browser: the data file, the site folder, the server, bad input.

The pixels are tested in a real browser (tests/test_viewer_browser.py); here, that the data
the page reads is exactly prt's (round trips), that the folder is written all-or-nothing and
never over the user's files, that the server serves that folder only, and that every bad
input is one line on stderr, exit 2, nothing written.
"""

from __future__ import annotations

import http.client
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.formats import save_lighting, save_transport
from prt_cli.lights import Lights
from prt_cli.meshio import load_mesh
from prt_cli.transport import bake_unshadowed
from prt_cli.viewer import (DATA_NAME, SITE_FILES, STATIC_FILES, TextureLayout, ViewData,
                            check_limits, read_data, split_uv_seams, unpack_transport)
from prt_cli.viewer.data import TRANSPORT_TEXTURE_WIDTH, TransportArray, transport_stride

from test_render_cli import assert_one_line_error, write_obj


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewer_cli")
    v, f, n = scenes.icosphere(2)
    write_obj(d / "ball.obj", v, f, n)
    v2, f2, n2 = scenes.icosphere(1)
    write_obj(d / "other.obj", v2, f2, n2)
    mesh = load_mesh(d / "ball.obj")
    t = bake_unshadowed(mesh, 3)
    meta = dict(mode="unshadowed", fingerprint=mesh.fingerprint, n_faces=mesh.n_faces)
    save_transport(d / "ball.prt.npz", t, meta)
    save_transport(d / "rgb.prt.npz", np.stack([t, 0.5 * t, 0.25 * t], axis=2), meta)
    # interreflected transports (values made up: only how the viewer lays them out matters
    # here), with their direct part T⁰ and without it (a file baked before prt kept it)
    inter = dict(meta, mode="interreflected", bounces=1)
    rgb = np.stack([1.2 * t, 1.1 * t, 1.05 * t], axis=2)
    save_transport(d / "inter.prt.npz", rgb, inter, arrays={"direct": t})
    save_transport(d / "old.prt.npz", rgb, inter)
    save_transport(d / "shadowed.prt.npz", t, dict(meta, mode="shadowed"))
    c = np.zeros((16, 3))
    c[0] = math.sqrt(4 * math.pi)
    c[3] = [-1.0, 0.0, 1.0]
    save_lighting(d / "light.npz", c, {"source": "test"})
    sun = Lights([[0.0, 0.6, 0.8]], [[5e4, 5e4, 5e4]], [6.8e-5])
    save_lighting(d / "sun.npz", c, {"source": "test"}, sun)
    from click.testing import CliRunner
    from prt_cli.cli import cli

    for name, extra in (("glossy", ()), ("cpca", ("--compress", "4:2"))):
        res = CliRunner().invoke(cli, ["bake", str(d / "ball.obj"), "-o", str(d / f"{name}.prt.npz"),
                                       "--mode", "glossy", "--bands", "3", "--samples", "16", *extra])
        assert res.exit_code == 0, res.output
    return d


def view_args(scene, out, *extra, mesh="ball.obj", transports=("ball.prt.npz",),
              lights=("light.npz",)):
    args = ["view", scene / mesh]
    for t in transports:
        args += ["-t", scene / t]
    for lt in lights:
        args += ["-l", scene / lt]
    return args + ["-o", out, "--width", 64, "--height", 48, *extra]


# ------------------------------------------------------------------ the data file

def test_texture_layout_puts_vertex_v_at_texel_v_times_stride():
    for n_vertices, stride in ((1, 1), (5000, 9), (2049, 1), (10 ** 6, 64), (3, 192)):
        lay = TextureLayout.for_vertices(n_vertices, stride)
        assert lay.width == lay.per_row * stride <= TRANSPORT_TEXTURE_WIDTH
        assert lay.height <= TRANSPORT_TEXTURE_WIDTH
        assert lay.layers * lay.height * lay.per_row >= n_vertices      # every vertex fits
        assert (lay.layers - 1) * lay.height * lay.per_row < n_vertices  # no empty layer
        assert lay.texels - n_vertices * stride < (lay.layers + 1) * lay.width  # < 1 row a layer
        v = n_vertices - 1
        row, col = divmod(v, lay.per_row)
        flat = (row // lay.height * lay.height + row % lay.height) * lay.width + col * stride
        assert flat == v * stride
    assert transport_stride(9, False) == 3 and transport_stride(9, True) == 9
    assert transport_stride(256, True) == 192


@pytest.mark.parametrize("per_channel", [False, True])
def test_the_data_file_round_trips_prts_arrays(scene, tmp_path, per_channel):
    from prt_cli.formats import load_lighting, load_transport
    from prt_cli.render import Renderer, look_at, parse_background
    from prt_cli.viewer import build_view_data, write_data

    mesh = load_mesh(scene / "ball.obj")
    t = load_transport(scene / ("rgb.prt.npz" if per_channel else "ball.prt.npz"))
    lt = load_lighting(scene / "sun.npz")
    surface = Renderer(mesh, t).surface
    cam = look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 40.0)
    data = build_view_data(surface, [(t, "t.npz")], [(lt, "l.npz")], camera=cam, width=32,
                           height=24, exposure=-1.5, tonemap="aces",
                           rotation=np.diag([1.0, -1.0, -1.0]),
                           background=parse_background("color:0.1,0.2,0.3"))
    size = write_data(tmp_path / DATA_NAME, data)
    assert size == (tmp_path / DATA_NAME).stat().st_size == data.nbytes
    header, arrays = read_data(tmp_path / DATA_NAME)
    assert header["format"] == "prt-view"
    np.testing.assert_array_equal(arrays["position"], mesh.vertices.astype(np.float32))
    np.testing.assert_array_equal(arrays["normal"], surface.normals)
    np.testing.assert_array_equal(arrays["index"], mesh.faces)
    np.testing.assert_array_equal(arrays["albedo"], surface.vertex_albedo)
    entry = header["transports"][0]
    assert entry["per_channel"] is per_channel and entry["bands"] == 3
    back = unpack_transport(arrays[entry["array"]], entry["layout"], mesh.n_vertices, 9,
                            per_channel)
    np.testing.assert_array_equal(back, t.transport)                  # float32, bit for bit
    light = header["lightings"][0]
    np.testing.assert_array_equal(np.array(light["coeffs"], np.float32),
                                  lt.coeffs.astype(np.float32))
    assert light["lights"][0]["solid_angle"] == float(np.float32(6.8e-5))
    view = header["view"]
    assert view["exposure"] == -1.5 and view["tonemap"] == "aces"
    assert view["background"] == {"kind": "color", "color": [0.1, 0.2, 0.3]}
    np.testing.assert_array_equal(view["rotation"], np.diag([1.0, -1.0, -1.0]))
    np.testing.assert_allclose(view["camera"]["origin"], [0, 0, 3])
    for name, spec in header["arrays"].items():
        assert (16 + len(data.encoded_header()) + spec["offset"]) % 16 == 0, name


def test_the_data_says_how_lights_combine_with_each_transport_as_prt_render(scene, tmp_path):
    """Per transport, what prt render's shader does with split-off lights (shadowed, bounce
    light through T − T⁰, the note when it is left out); T⁰ round-trips bit for bit; per
    lighting, the lights' exact SH (float64) at the bands the page needs."""
    from prt_cli.formats import load_lighting, load_transport
    from prt_cli.render import Renderer, look_at, parse_background
    from prt_cli.viewer import build_view_data, write_data

    mesh = load_mesh(scene / "ball.obj")
    names = ("ball.prt.npz", "shadowed.prt.npz", "inter.prt.npz", "old.prt.npz")
    ts = [(load_transport(scene / n), n) for n in names]
    lts = [(load_lighting(scene / n), n) for n in ("light.npz", "sun.npz")]
    surface = Renderer(mesh, ts[0][0]).surface
    data = build_view_data(surface, ts, lts, camera=look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 40.0),
                           width=32, height=24, background=parse_background("sh"))
    write_data(tmp_path / DATA_NAME, data)
    header, arrays = read_data(tmp_path / DATA_NAME)
    got = {e["name"]: e for e in header["transports"]}
    assert [got[n]["lights"]["shadowed"] for n in names] == [False, True, True, True]
    assert [got[n]["lights"]["bounce"] for n in names] == [False, False, True, False]
    assert [bool(got[n]["lights"]["note"]) for n in names] == [False, False, False, True]
    assert "keeps no direct part" in got["old.prt.npz"]["lights"]["warnings"][0]
    assert all(got[n]["shown"] == "all" for n in names)           # T⁰ is not a glossy lobe
    assert [got[n]["direct"] is None for n in names] == [True, True, False, True]
    d = got["inter.prt.npz"]["direct"]
    back = unpack_transport(arrays[d["array"]], d["layout"], mesh.n_vertices, 9, False)
    np.testing.assert_array_equal(back, ts[2][0].arrays["direct"])
    plain, sun = header["lightings"]
    assert plain["lights"] == [] and plain["lights_sh"] is None
    lights = lts[1][0].lights
    np.testing.assert_array_equal(np.array(sun["lights_sh"]), lights.sh(4))   # max(4, 3) bands
    # the CLI says what prt render says of the file without T⁰ — with lights only
    from click.testing import CliRunner
    from prt_cli.cli import cli

    for light, warned in (("sun.npz", True), ("light.npz", False)):
        res = CliRunner().invoke(cli, [str(a) for a in view_args(
            scene, tmp_path / f"site-{light}", transports=names, lights=(light,))])
        assert res.exit_code == 0, res.output
        assert ("old.prt.npz keeps no direct part" in res.stderr) is warned, res.stderr
        assert "diffuse part" not in res.stderr


def test_a_two_sided_bake_with_lights_bands_round_trips_every_part(scene, tmp_path):
    """A two-sided interreflected file whose sides keep T⁰ and the indirect part at 4 bands:
    every part round-trips bit for bit under its side's entry, the lights go through the
    indirect part (at its bands: the lights' SH in the header has them), and the page is told
    it draws all of the file — nothing is labelled "diffuse part"."""
    from prt_cli.formats import load_lighting, load_transport
    from prt_cli.render import Renderer, look_at, parse_background
    from prt_cli.viewer import build_view_data, write_data

    mesh = load_mesh(scene / "ball.obj")
    t = load_transport(scene / "ball.prt.npz").transport
    rng = np.random.default_rng(1)
    parts = {"direct": 0.5 * t, "lights_indirect": rng.normal(size=(len(t), 16)) * 0.1,
             "back": 0.3 * t, "back_direct": 0.2 * t,
             "back_lights_indirect": rng.normal(size=(len(t), 16)) * 0.05}
    meta = dict(mode="interreflected", bounces=1, fingerprint=mesh.fingerprint,
                n_faces=mesh.n_faces, two_sided=True)
    save_transport(tmp_path / "two.prt.npz", t, meta, arrays=parts)
    two = load_transport(tmp_path / "two.prt.npz")
    lt = load_lighting(scene / "sun.npz")
    surface = Renderer(mesh, two).surface
    data = build_view_data(surface, [(two, "two.prt.npz")], [(lt, "sun.npz")],
                           camera=look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 40.0), width=32,
                           height=24, background=parse_background("sh"))
    write_data(tmp_path / DATA_NAME, data)
    header, arrays = read_data(tmp_path / DATA_NAME)
    e = header["transports"][0]
    assert e["shown"] == "all" and e["lights"]["bounce"] and e["lights"]["bands"] == 4
    assert header["mesh"]["winding"] == "agrees"
    v = mesh.n_vertices
    for side, name in ((e, ""), (e["back"], "back_")):
        got = unpack_transport(arrays[side["array"]], side["layout"], v, 9, False)
        np.testing.assert_array_equal(got, two.arrays["back"] if name else two.transport)
        ind = side["lights_indirect"]
        assert ind["coeffs"] == 16 and side["direct"] is None     # I is what the lights take
        np.testing.assert_array_equal(
            unpack_transport(arrays[ind["array"]], ind["layout"], v, 16, False),
            two.arrays[name + "lights_indirect"])
    np.testing.assert_array_equal(np.array(header["lightings"][0]["lights_sh"]),
                                  lt.lights.sh(4))


def test_a_mesh_wound_against_its_normals_carries_each_triangles_side(tmp_path):
    """Every other triangle wound clockwise (its normals still up): each triangle's flag
    reaches its last corner — a copy of that vertex where the flag differs — and the copies
    read their original vertex's transport row."""
    from prt_cli.render import Renderer, look_at, parse_background
    from prt_cli.viewer import build_view_data, write_data

    v, f = scenes.grid(5, 1.0)
    f = f.copy()
    f[::2] = f[::2][:, [0, 2, 1]]
    n = np.tile([0.0, 1.0, 0.0], (len(v), 1))
    write_obj(tmp_path / "mixed.obj", v, f, n)
    mesh = load_mesh(tmp_path / "mixed.obj")
    t = bake_unshadowed(mesh, 2)
    surface = Renderer(mesh, t).surface
    data = build_view_data(surface, [(t, "t.npz")], [(np.eye(4, 3), "l.npz")],
                           camera=look_at((0, 3, 1), (0, 0, 0), (0, 1, 0), 40.0), width=32,
                           height=24, background=parse_background("sh"))
    write_data(tmp_path / DATA_NAME, data)
    header, arrays = read_data(tmp_path / DATA_NAME)
    assert header["mesh"]["winding"] == "mixed" and header["mesh"]["split"]
    index, agree, vid = arrays["index"], arrays["agree"], arrays["vid"]
    wound_up = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])[:, 1] > 0
    np.testing.assert_array_equal(agree[index[:, 2]] > 0.5, wound_up)
    np.testing.assert_array_equal(vid[index], f)                  # the same triangles
    np.testing.assert_array_equal(arrays["position"][index], v[f].astype(np.float32))


def test_the_glossy_part_round_trips_with_prt_renders_lobe(scene, tmp_path):
    """A raw and a CPCA glossy transport: the visibility, the CPCA means, bases, clusters and
    weights come back bit for bit from their planar layout, the Gaunt coefficients are
    prt's, and each transport's lobe is prt render's (the view's when given, else the
    defaults prt render would take, with its notes)."""
    from prt_cli.formats import load_lighting, load_transport
    from prt_cli.render import Renderer, look_at, parse_background
    from prt_cli.transport.glossy import gaunt
    from prt_cli.viewer import build_view_data, write_data
    from prt_cli.viewer.glossy import unpack_planar

    mesh = load_mesh(scene / "ball.obj")
    ts = [(load_transport(scene / n), n) for n in ("glossy.prt.npz", "cpca.prt.npz")]
    surface = Renderer(mesh, ts[0][0]).surface
    for shading in ({}, {"specular": (0.3, 0.2, 0.1), "exponent": 3.0}):
        data = build_view_data(surface, ts, [(load_lighting(scene / "light.npz"), "l.npz")],
                               camera=look_at((0, 0, 3), (0, 0, 0), (0, 1, 0), 40.0), width=32,
                               height=24, background=parse_background("sh"), shading=shading)
        write_data(tmp_path / DATA_NAME, data)
        header, arrays = read_data(tmp_path / DATA_NAME)
        raw, cpca = (e["glossy"] for e in header["transports"])
        for e in (raw, cpca):
            assert e["bands"] == 3 and e["vis_coeffs"] == 25 and e["lit"]["planes"] == 9
            assert e["lit"]["count"] == mesh.n_vertices
            assert e["specular"] == list(shading.get("specular", (0.2, 0.2, 0.2)))
            assert e["exponent"] == shading.get("exponent", 2.0)   # 3 bands hold s ≤ 2 well
            assert bool(e["notes"]) is not shading
        assert header["view"]["specular"] == (list(shading["specular"]) if shading else None)
        assert header["view"]["exponent"] == shading.get("exponent")
    assert raw["form"] == "raw" and cpca["form"] == "cpca"
    vis = ts[0][0].arrays["visibility"]
    np.testing.assert_array_equal(unpack_planar(arrays[raw["rows"]["array"]],
                                                raw["rows"]["layout"], 25), vis)
    a = ts[1][0].arrays
    k, n = a["cpca_basis"].shape[:2]
    assert (cpca["clusters"], cpca["components"]) == (k, n) == (4, 2)
    assert cpca["error"] == pytest.approx(float(ts[1][0].meta["cpca_error"]))
    rows = unpack_planar(arrays[cpca["rows"]["array"]], cpca["rows"]["layout"], 25)
    np.testing.assert_array_equal(rows.reshape(k, n + 1, 25)[:, 0], a["cpca_mean"])
    np.testing.assert_array_equal(rows.reshape(k, n + 1, 25)[:, 1:], a["cpca_basis"])
    w = unpack_planar(arrays[cpca["weights"]["array"]], cpca["weights"]["layout"], n + 1)
    np.testing.assert_array_equal(w[:, 0], a["cpca_cluster"])
    np.testing.assert_array_equal(w[:, 1:], a["cpca_weights"])
    g = np.zeros((9, 9, 25))
    idx = arrays[raw["gaunt"]["index"]]
    g[idx[:, 0], idx[:, 1], idx[:, 2]] = arrays[raw["gaunt"]["value"]]
    np.testing.assert_array_equal(g, gaunt(3))                                 # exact
    # planes of four, slices of 2048² rows: the layout for more rows than one slice holds
    from prt_cli.viewer.glossy import PlanarArray, PlanarLayout

    big = PlanarLayout(5_000_000, 3)
    assert (big.slices, big.height, big.layers) == (2, 2048, 6)
    values = np.random.default_rng(1).normal(size=(3000, 7)).astype(np.float32)
    import io

    buf = io.BytesIO()
    arr = PlanarArray.of(values)
    arr.write(buf)
    texels = np.frombuffer(buf.getvalue(), np.float32)
    assert texels.size == np.prod(arr.shape)
    np.testing.assert_array_equal(unpack_planar(texels, arr.layout.to_json(), 7), values)


def test_uv_seams_split_vertices_once_per_distinct_uv():
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    cuv = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
                    [[0.0, 0.0], [1.0, 1.0], [0.5, 1.0]]])
    cuv2 = cuv.copy()
    cuv2[1, 0] = [0.9, 0.9]                     # vertex 0 has two UVs: split in two
    for uvs, drawn in ((cuv, 4), (cuv2, 5)):
        vid, uv, index = split_uv_seams(faces, uvs)
        assert len(vid) == drawn
        np.testing.assert_array_equal(vid[index], faces)              # same original vertices
        np.testing.assert_array_equal(uv[index], uvs.astype(np.float32))
        pairs = {(int(a), float(b), float(c)) for a, (b, c) in zip(vid, uv)}
        assert len(pairs) == drawn


def test_limits_refuse_data_a_browser_cannot_load_before_anything_is_made():
    big = np.broadcast_to(np.float32(0), (3 * 10 ** 7, 256))        # no memory behind it
    data = ViewData({})
    data.add("transport0", TransportArray(big, TextureLayout.for_vertices(big.shape[0], 64)))
    with pytest.raises(Exception) as err:
        check_limits(data, "scene")
    assert "texture layers" in str(err.value) and "256" in str(err.value)
    small = np.broadcast_to(np.float32(0), (10 ** 7, 256))
    data = ViewData({})
    data.add("transport0", TransportArray(small, TextureLayout.for_vertices(small.shape[0], 64)))
    with pytest.raises(Exception) as err:
        check_limits(data, "scene")
    assert "GiB" in str(err.value) and "more than the 2 GiB" in str(err.value)


# ------------------------------------------------------------------ the command

def test_view_writes_a_static_site_and_rewrites_its_own_folder(prt, scene, tmp_path):
    out = tmp_path / "site"
    res = prt(*view_args(scene, out, transports=("ball.prt.npz", "rgb.prt.npz"),
                         lights=("light.npz", "sun.npz")))
    assert res.exit_code == 0, res.output
    assert sorted(os.listdir(out)) == sorted(SITE_FILES)
    assert "python3 -m http.server" in res.stdout
    from prt_cli.viewer.site import static_text

    for name in STATIC_FILES:
        assert (out / name).read_bytes() == static_text(name)
    header, _ = read_data(out / DATA_NAME)
    assert [t["name"] for t in header["transports"]] == ["ball.prt.npz", "rgb.prt.npz"]
    assert [len(lt["lights"]) for lt in header["lightings"]] == [0, 1]
    # the same command again replaces the site (its own files only), no --force needed
    res = prt(*view_args(scene, out, "--width", 80))
    assert res.exit_code == 0, res.output
    assert read_data(out / DATA_NAME)[0]["view"]["width"] == 80
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]   # no temporaries


def test_view_keeps_the_first_frame_options_of_prt_render(prt, scene, tmp_path):
    out = tmp_path / "site"
    res = prt(*view_args(scene, out, "--camera-origin", "0,1,4", "--fov", "30", "--exposure",
                         "2", "--tonemap", "reinhard", "--rotate", "y:90", "--background", "sh"))
    assert res.exit_code == 0, res.output
    v = read_data(out / DATA_NAME)[0]["view"]
    assert v["camera"]["origin"] == [0, 1, 4] and v["camera"]["fov"] == 30
    np.testing.assert_allclose(v["camera"]["target"], [0, 0, 0], atol=1e-12)  # the centre
    assert (v["exposure"], v["tonemap"], v["background"]["kind"]) == (2, "reinhard", "sh")
    np.testing.assert_allclose(v["rotation"], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)


def test_a_folder_with_other_files_is_refused_unless_force(prt, scene, tmp_path):
    out = tmp_path / "site"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    res = prt(*view_args(scene, out))
    assert_one_line_error(res, str(out), "notes.txt", "--force")
    assert os.listdir(out) == ["notes.txt"]
    res = prt(*view_args(scene, out, "--force"))
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "mine"                    # kept
    assert set(SITE_FILES) <= set(os.listdir(out))


@pytest.mark.parametrize("case", ["mismatch", "no-parent", "is-file", "bad-port", "bad-fov",
                                  "bad-exposure", "env-missing", "missing-transport", "big",
                                  "layers", "glossy-gpu", "specular-not-glossy",
                                  "bad-exponent"])
def test_bad_input_is_one_line_and_writes_nothing(prt, scene, tmp_path, case, monkeypatch):
    out = tmp_path / "site"
    extra, kw, needles = [], {}, []
    if case == "mismatch":
        kw["mesh"], needles = "other.obj", ["ball.prt.npz", "was baked for another mesh",
                                            "bake it again"]
    elif case == "no-parent":
        out, needles = tmp_path / "nope" / "site", ["does not exist"]
    elif case == "is-file":
        out.write_text("x")
        needles = ["is a file"]
    elif case == "bad-port":
        extra, needles = ["--serve", "--port", "70000"], ["--port", "65535"]
    elif case == "bad-fov":
        extra, needles = ["--fov", "180"], ["--fov"]
    elif case == "bad-exposure":
        extra, needles = ["--exposure", "100"], ["--exposure"]
    elif case == "env-missing":
        extra, needles = ["--background", "env"], ["--background env needs --env"]
    elif case == "missing-transport":
        kw["transports"], needles = ("nope.prt.npz",), ["nope.prt.npz"]
    elif case == "big":
        monkeypatch.setattr("prt_cli.viewer.data.MAX_DATA_BYTES", 5_000)
        needles = ["GiB", "a browser can load"]
    elif case == "layers":          # a transport texture deeper than WebGL2 guarantees
        monkeypatch.setattr("prt_cli.viewer.data.MAX_TEXTURE_LAYERS", 0)
        needles = ["ball.obj", "transport0", "texture layers", "WebGL2", "fewer bands"]
    elif case == "glossy-gpu":      # a glossy part beyond the GPU memory the viewer allows
        monkeypatch.setattr("prt_cli.viewer.glossy.MAX_GLOSSY_GPU_BYTES", 10_000)
        kw["transports"] = ("glossy.prt.npz",)
        needles = ["glossy.prt.npz", "GPU textures", "--compress"]
    elif case == "specular-not-glossy":
        extra, needles = ["--specular", "0.3"], ["--specular", "glossy transport"]
    elif case == "bad-exponent":
        extra, kw["transports"] = ["--exponent", "-2"], ("glossy.prt.npz",)
        needles = ["--exponent", "> 0"]
    before = sorted(os.listdir(tmp_path))
    res = prt(*view_args(scene, out, *extra, **kw))
    assert_one_line_error(res, *needles)
    assert sorted(os.listdir(tmp_path)) == before                        # nothing written


def test_a_port_in_use_is_one_line_and_writes_nothing(prt, scene, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        res = prt(*view_args(scene, tmp_path / "site", "--serve", "--port", port))
    assert_one_line_error(res, "--port", str(port), "in use")
    assert not (tmp_path / "site").exists()


def test_too_many_lights_are_refused(prt, scene, tmp_path):
    k = 9
    d = np.tile([[0.0, 1.0, 0.0]], (k, 1))
    save_lighting(tmp_path / "many.npz", np.zeros((4, 3)), {},
                  Lights(d, np.ones((k, 3)), np.full(k, 1e-3)))
    res = prt("view", scene / "ball.obj", "-t", scene / "ball.prt.npz", "-l",
              tmp_path / "many.npz", "-o", tmp_path / "site")
    assert_one_line_error(res, "many.npz", "9 lights", "at most 8")


# ------------------------------------------------------------------ the server

def _get(port, path, method="GET"):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request(method, path)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, r.getheader("Content-Type"), body


def test_the_server_serves_that_folder_only_read_only(tmp_path):
    from prt_cli.viewer import bind

    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text("<p>hi</p>")
    (site / "main.js").write_text("1")
    (site / ".hidden").write_text("secret")
    (site / "sub").mkdir()
    (site / "sub" / "x.js").write_text("2")
    (tmp_path / "outside.txt").write_text("secret")
    os.symlink(tmp_path / "outside.txt", site / "link.txt")
    server = bind(site)
    server.start_thread()
    try:
        assert server.server_address[0] == "127.0.0.1"
        port = server.port
        assert _get(port, "/")[::2] == (200, b"<p>hi</p>")
        status, ctype, body = _get(port, "/main.js")
        assert (status, body) == (200, b"1") and ctype.startswith("text/javascript")
        assert _get(port, "/main.js", "HEAD")[::2] == (200, b"")
        assert _get(port, "/sub/x.js")[0] == 200
        for path in ("/.hidden", "/../outside.txt", "/%2e%2e/outside.txt", "/link.txt",
                     "/sub", "/nothing.js", "/sub/../../outside.txt"):
            assert _get(port, path)[0] == 404, path
        for method in ("POST", "PUT", "DELETE"):
            assert _get(port, "/index.html", method)[0] == 501, method
    finally:
        server.shutdown()
        server.server_close()


def test_serve_prints_the_url_serves_and_stops_on_ctrl_c(scene, tmp_path):
    out = tmp_path / "site"
    cmd = [sys.executable, "-m", "prt_cli.cli", *map(str, view_args(scene, out, "--serve"))]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            if " at http://127.0.0.1:" in line:
                url = line.split(" at ", 1)[1].split()[0]
        assert url, proc.stderr.read()
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        status, ctype, body = _get(port, "/scene.prtv")
        assert status == 200 and body == (out / DATA_NAME).read_bytes()
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        assert "stopped serving" in rest and err == ""
    finally:
        if proc.poll() is None:
            proc.kill()
