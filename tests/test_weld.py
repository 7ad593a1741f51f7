"""--weld as an API: ``prt_cli.bake(weld=True)`` and ``bake_texels(weld=True)`` are what ``prt
bake --weld`` writes; the rows stay the file's vertices (conventions §9); each command welds
the normals once; one grouping of equal positions; what prt says about welding and
--fix-winding; the memory a welded glossy bake holds; and the API's defaults equal the command
line's."""

from __future__ import annotations

import inspect
import pkgutil
import sys
import types

import click
import numpy as np
import pytest

import prt_cli
from prt_cli import meshio, scenes
from prt_cli.formats import load_transport
from prt_cli.meshio import load_mesh


def write_obj(path, v, f, uv=None, n=None):
    """An OBJ of vertices v (V, 3) and faces f (F, 3); uv (V, 2) and normals n (V, 3) per
    vertex when given."""
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in (uv if uv is not None else [])]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in (n if n is not None else [])]
    for tri in np.asarray(f) + 1:
        if uv is not None:
            lines.append("f " + " ".join(f"{i}/{i}" for i in tri))
        elif n is not None:
            lines.append("f " + " ".join(f"{i}//{i}" for i in tri))
        else:
            lines.append("f " + " ".join(str(i) for i in tri))
    path.write_text("\n".join(lines) + "\n")
    return path


def split_cube(path):
    """A cube whose triangles share no vertices (36 rows, 8 positions), as STL and many
    exporters write hard edges."""
    import trimesh

    c = trimesh.creation.box()
    v = c.vertices[c.faces].reshape(-1, 3)
    return write_obj(path, v, np.arange(len(v)).reshape(-1, 3))


def split_roof(path):
    """Two quads meeting at a ridge, each with its own copy of the ridge's two vertices and
    its own half of the UV square (a usable lightmap atlas): 8 rows, 6 positions."""
    v = np.array([[0, -1, 0], [1, -1, 0], [1, 0, 1], [0, 0, 1],       # one slope
                  [0, 0, 1], [1, 0, 1], [1, 1, 0], [0, 1, 0.0]])      # the other
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    uv = np.array([[0.05, 0.05], [0.45, 0.05], [0.45, 0.95], [0.05, 0.95],
                   [0.55, 0.05], [0.95, 0.05], [0.95, 0.95], [0.55, 0.95]])
    return write_obj(path, v, f, uv=uv)


@pytest.fixture
def welds(monkeypatch):
    """The meshes welded while the test runs (every weld goes through meshio's ``weld``)."""
    module = sys.modules[meshio.welded_normals.__module__]
    original = module.weld
    calls = []

    def counted(mesh):
        calls.append(mesh.n_vertices)
        return original(mesh)

    monkeypatch.setattr(module, "weld", counted)
    monkeypatch.setattr(meshio, "weld", counted)
    return calls


@pytest.fixture
def sky(prt, tmp_path):
    """A 3-band sky lighting (and its map)."""
    out = tmp_path / "sky.light.npz"
    r = prt("sky", "-o", tmp_path / "sky.exr", "--width", 32, "--lighting", out, "--bands", 3)
    assert r.exit_code == 0, r.output
    return out


def ok(r):
    assert r.exit_code == 0, r.output
    return r


# --------------------------------------------------------------------------- the grouping

def test_position_groups_are_the_equal_positions_numbered_as_they_first_appear():
    from prt_cli.meshio.topology import position_groups, welded

    rng = np.random.default_rng(3)
    points = rng.integers(0, 4, size=(200, 3)).astype(np.float64)   # many repeats
    points[rng.random(200) < 0.1] *= -1.0                            # and −0.0 = 0.0
    g = position_groups(points)
    # the reference: a dictionary of positions, in file order
    seen: dict = {}
    expect = np.array([seen.setdefault(tuple(p + 0.0), len(seen)) for p in points])
    np.testing.assert_array_equal(g.inverse, expect)
    assert g.count == len(seen)
    np.testing.assert_array_equal(g.first, [int(np.argmax(expect == k)) for k in range(g.count)])
    faces = rng.integers(0, 200, size=(50, 3))
    np.testing.assert_array_equal(welded(points, faces), g.first[expect][faces])


def test_the_weld_and_the_edges_read_one_grouping_made_at_load(tmp_path, monkeypatch):
    mesh = load_mesh(split_cube(tmp_path / "cube.obj"))
    from prt_cli.meshio import topology

    def fail(vertices):
        raise AssertionError("the positions were grouped again")

    monkeypatch.setattr(topology, "position_groups", fail)
    monkeypatch.setattr(sys.modules[meshio.weld.__module__], "position_groups", fail)
    monkeypatch.setattr(sys.modules[meshio.Mesh.__module__], "position_groups", fail)
    w, inverse = meshio.weld(mesh)
    assert meshio.duplicated_vertices(mesh) == 28 and w.n_vertices == 8
    np.testing.assert_array_equal(inverse, mesh.position_groups.inverse)


def test_no_public_name_of_meshio_hides_one_of_its_modules():
    names = {m.name for m in pkgutil.iter_modules(meshio.__path__)}
    assert not names & set(meshio.__all__)
    assert callable(meshio.weld) and not isinstance(meshio.weld, types.ModuleType)
    import prt_cli.meshio.welding as welding

    assert isinstance(welding, types.ModuleType) and welding.weld is meshio.weld


# --------------------------------------------------------------------------- the API is the CLI

@pytest.mark.parametrize("extra,api", [
    (("--mode", "shadowed"), dict(mode="shadowed")),
    (("--mode", "interreflected", "--two-sided", "--light-bands", "4"),
     dict(mode="interreflected", two_sided=True, light_bands=4)),
])
def test_the_api_bakes_what_prt_bake_weld_writes(prt, tmp_path, extra, api):
    path = split_cube(tmp_path / "cube.obj")
    out = tmp_path / "w.prt.npz"
    ok(prt("bake", path, "-o", out, "--bands", 3, "--samples", 16, "--seed", 5, "--weld",
           *extra, "-q"))
    file = load_transport(out)
    mesh = load_mesh(path)
    res = prt_cli.bake(mesh, n_bands=3, samples=16, seed=5, weld=True, **api)
    assert res.meta["welded"] == file.meta["welded"] == 28
    assert res.meta["fingerprint"] == file.fingerprint == mesh.fingerprint
    assert set(res.arrays) == set(file.arrays)
    groups = mesh.position_groups
    for name, rows in {"transport": res.transport, **res.arrays}.items():
        np.testing.assert_array_equal(rows, file.arrays.get(name, file.transport), err_msg=name)
        assert rows.shape[0] == 36, name                  # the file's rows …
        np.testing.assert_array_equal(rows, rows[groups.first][groups.inverse], err_msg=name)
    # … each holding its position's values: those of a bake of the welded mesh itself
    w, inverse = meshio.weld(mesh)
    alone = prt_cli.bake(w, n_bands=3, samples=16, seed=5, **api)
    for name, rows in {"transport": alone.transport, **alone.arrays}.items():
        np.testing.assert_array_equal(res.arrays.get(name, res.transport), rows[inverse],
                                      err_msg=name)


def test_a_glossy_weld_bake_streams_the_files_rows_from_the_welded_ones(prt, tmp_path):
    path = split_cube(tmp_path / "cube.obj")
    out = tmp_path / "g.prt.npz"
    r = ok(prt("bake", path, "-o", out, "--mode", "glossy", "--bands", 3, "--samples", 16,
               "--weld"))
    assert "visibility 36x25 float32" in r.output          # the file's rows
    file = load_transport(out)
    mesh = load_mesh(path)

    class Rows:
        """A stream's rows: blocks a:b, in order, each once."""

        def __init__(self, shape, dtype):
            self.dtype, self.data, self.next = np.dtype(dtype), np.empty(shape, dtype), 0

        def __setitem__(self, index, block):
            a, b, _ = index.indices(len(self.data))
            assert a == self.next
            self.data[a:b] = block
            self.next = b

    rows = Rows((36, 25), "float32")
    res = prt_cli.bake(mesh, "glossy", n_bands=3, samples=16, weld=True, visibility_out=rows)
    assert rows.next == 36 and res.arrays["visibility"] is rows and res.meta["storage"] == "float32"
    np.testing.assert_array_equal(rows.data, file.arrays["visibility"])
    np.testing.assert_array_equal(res.transport, file.transport)


def test_a_weld_of_sample_points_is_refused_naming_the_parameters(tmp_path):
    from prt_cli.errors import ParameterError
    from prt_cli.transport.points import vertex_points

    mesh = load_mesh(split_cube(tmp_path / "cube.obj"))
    points = vertex_points(mesh.vertices, mesh.faces, mesh.normals, 1e-4)
    with pytest.raises(ParameterError) as e:
        prt_cli.bake(mesh, "unshadowed", n_bands=2, points=points, weld=True)
    assert {"weld", "points"} <= set(e.value.params)


def test_a_texel_weld_bake_is_the_apis_and_welds_once(prt, tmp_path, welds):
    from prt_cli.atlas import build_atlas
    from prt_cli.atlas.bake import bake_texels

    path = split_roof(tmp_path / "roof.obj")
    out = tmp_path / "t.prt.npz"
    r = ok(prt("bake", path, "-o", out, "--texels", 16, "--uv", "mesh", "--bands", 3,
               "--samples", 16, "--weld"))
    assert welds == [8]
    assert "texels interpolate one normal" in r.output and "baking" not in r.output
    assert "copy's row" not in r.output
    file = load_transport(out)
    assert file.meta["welded"] == 2 and file.fingerprint == load_mesh(path).fingerprint
    mesh = load_mesh(path)
    res = bake_texels(mesh, build_atlas(mesh, 16, "mesh"), "shadowed", 3, 16, weld=True)
    np.testing.assert_array_equal(res.transport, file.transport)
    assert res.meta["welded"] == 2
    plain = bake_texels(mesh, build_atlas(mesh, 16, "mesh"), "shadowed", 3, 16)
    assert "welded" not in plain.meta
    # the ridge's normal is the slopes' mean: its texels differ from an unwelded bake's
    assert not np.array_equal(plain.transport, res.transport)


def test_a_texel_bake_of_a_split_mesh_says_what_is_true_per_texel(prt, tmp_path):
    path = split_roof(tmp_path / "roof.obj")
    r = ok(prt("bake", path, "-o", tmp_path / "t.prt.npz", "--texels", 16, "--uv", "mesh",
               "--bands", 3, "--samples", 16))
    advice = [ln for ln in r.stderr.splitlines() if "repeat another's position" in ln]
    assert len(advice) == 1 and "texels interpolate" in advice[0] and "--weld" in advice[0]
    assert "rows stay the file's vertices" not in r.stderr


# --------------------------------------------------------------------------- welded once

@pytest.fixture
def welded_bake(prt, tmp_path):
    path = split_cube(tmp_path / "cube.obj")
    out = tmp_path / "w.prt.npz"
    ok(prt("bake", path, "-o", out, "--bands", 3, "--samples", 16, "--weld", "-q"))
    return path, out


@pytest.mark.parametrize("mode", ["shadowed", "glossy"])
def test_bake_welds_once(prt, tmp_path, welds, mode):
    path = split_cube(tmp_path / "cube.obj")
    ok(prt("bake", path, "-o", tmp_path / "w.prt.npz", "--mode", mode, "--bands", 3,
           "--samples", 8, "--weld", "-q"))
    assert welds == [36]


def test_render_welds_the_normals_once(prt, tmp_path, welded_bake, sky, welds):
    path, out = welded_bake
    r = ok(prt("render", path, "-t", out, "-l", sky, "-o", tmp_path / "c.png", "--width", 16,
               "--height", 12))
    assert "normals welded at the 28 shared positions" in r.output
    assert welds == [36]


def test_view_welds_the_normals_once(prt, tmp_path, welded_bake, sky, welds):
    path, out = welded_bake
    ok(prt("view", path, "-t", out, "-l", sky, "-o", tmp_path / "site", "--width", 16,
           "--height", 12))
    assert welds == [36]


def test_export_welds_the_normals_once(prt, tmp_path, welded_bake, sky, welds):
    path, out = welded_bake
    ok(prt("export", path, "-t", out, "-l", sky, "-o", tmp_path / "c.glb"))
    assert welds == [36]


def test_as_baked_is_idempotent(tmp_path):
    mesh = load_mesh(split_cube(tmp_path / "cube.obj"))
    meta = {"welded": 28, "flip_normals": True}
    once = meshio.as_baked(mesh, meta)
    assert once.normals_welded and once.normals_flipped and not mesh.normals_welded
    assert meshio.as_baked(once, meta) is once
    # welded, then flipped: the same normals as flipped, then welded
    flipped_first = meshio.welded_normals(meshio.as_baked(mesh, {"flip_normals": True}))
    np.testing.assert_array_equal(once.normals, flipped_first.normals)


# --------------------------------------------------------------------------- what prt says

def test_fix_winding_says_when_there_is_nothing_to_fix(prt, tmp_path):
    v, f, _ = scenes.sphere_on_plane(subdivisions=1, plane_n=2)
    agreeing = write_obj(tmp_path / "agree.obj", v, f)
    normals = write_obj(tmp_path / "normals.obj", v, f, n=np.tile([0.0, 1.0, 0.0], (len(v), 1)))
    turned = f.copy()
    turned[::3] = turned[::3, [0, 2, 1]]
    disagreeing = write_obj(tmp_path / "turned.obj", v, turned)
    args = ("--mode", "unshadowed", "--bands", 2, "--fix-winding")
    r = ok(prt("bake", agreeing, "-o", tmp_path / "a.prt.npz", *args))
    lines = [ln for ln in r.stderr.splitlines() if "--fix-winding" in ln]
    assert len(lines) == 1 and "nothing to fix" in lines[0] and "winding already" in lines[0]
    r = ok(prt("bake", normals, "-o", tmp_path / "n.prt.npz", *args))
    lines = [ln for ln in r.stderr.splitlines() if "--fix-winding" in ln]
    assert len(lines) == 1 and "nothing to fix" in lines[0] and "own normals" in lines[0]
    r = ok(prt("bake", disagreeing, "-o", tmp_path / "t.prt.npz", *args))
    assert "nothing to fix" not in r.stderr
    # a refused option is one line, without the advice
    r = prt("bake", agreeing, "-o", tmp_path / "b.prt.npz", *args[:-3], "--bands", 40,
            "--fix-winding")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1


def test_a_welded_glossy_bake_is_refused_for_the_memory_it_holds(prt, tmp_path, monkeypatch):
    from prt_cli import resources
    from prt_cli.transport.glossy import bake_needs, visibility_size

    path = split_cube(tmp_path / "cube.obj")
    streamed = bake_needs(36, 12, 4, threads=1)["memory"]
    held = bake_needs(36, 12, 4, threads=1, welded_vertices=8)["memory"]
    # the welded visibility is held whole, and the diffuse part copied to the file's rows
    assert held >= streamed + 8 * visibility_size(4) * 4 + 36 * 16 * 4
    monkeypatch.setattr(resources, "available_memory", lambda: (streamed + held) // 2)
    ok(prt("bake", path, "-o", tmp_path / "s.prt.npz", "--mode", "glossy", "--bands", 4,
           "--samples", 4, "--threads", 1, "-q"))
    r = prt("bake", path, "-o", tmp_path / "w.prt.npz", "--mode", "glossy", "--bands", 4,
            "--samples", 4, "--threads", 1, "--weld")
    assert r.exit_code == 2 and "memory" in r.stderr and "--weld" in r.stderr
    assert not (tmp_path / "w.prt.npz").exists()


def test_a_welded_diffuse_bake_counts_its_copied_rows():
    from prt_cli.transport.diffuse import bake_needs

    alone = bake_needs(36, 12, 8, "interreflected", 16, two_sided=True, light_bands=10)
    welded = bake_needs(36, 12, 8, "interreflected", 16, two_sided=True, light_bands=10,
                        welded_vertices=8)
    assert welded["memory"] >= alone["memory"] + alone["disk"]
    assert welded["disk"] == alone["disk"]


# --------------------------------------------------------------------------- help and defaults

def _cli_defaults(name):
    from prt_cli.cli import cli

    cmd = cli.get_command(click.Context(cli), name)
    return {p.name: p.default for p in cmd.params if isinstance(p, click.Option)}


def _api_defaults(function):
    return {k: p.default for k, p in inspect.signature(function).parameters.items()
            if p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize("command,function,names", [
    ("bake", "prt_cli.transport:bake", {"n_bands": "bands", "mode": "mode",
                                        "samples": "samples", "bounces": "bounces",
                                        "seed": "seed", "sampler": "sampler",
                                        "storage": "storage", "light_bands": "light_bands"}),
    ("bake", "prt_cli.atlas.bake:bake_texels", {"n_bands": "bands", "mode": "mode",
                                                "samples": "samples", "bounces": "bounces",
                                                "seed": "seed"}),
    ("project", "prt_cli.envmap:project_file", {"n_bands": "bands", "exposure": "exposure",
                                                "scale": "scale", "window": "window",
                                                "window_strength": "window_strength",
                                                "lights": "lights"}),
    ("sky", "prt_cli.sky:make_sky", {"width": "width", "sun_disc": "sun_disc"}),
])
def test_the_apis_defaults_are_the_command_lines(command, function, names):
    import importlib

    module, name = function.split(":")
    api = _api_defaults(getattr(importlib.import_module(module), name))
    cli = _cli_defaults(command)
    for a, c in names.items():
        assert api[a] == cli[c], f"{function}({a}={api[a]!r}) but prt {command} --{c} {cli[c]!r}"


def test_bake_help_describes_per_texel_bakes_too():
    from prt_cli.commands import bake

    helps = {p.name: p.help for p in bake.command.params if isinstance(p, click.Option)}
    assert "glossy" in helps["texels"] and "memory" in helps["texels"]
    assert "per vertex" not in helps["samples"] and "sample point" in helps["samples"]
    assert "texel" in bake.command.help.split("\n\n")[0]
    assert "texels" in bake.command.help.split("\n\n")[1]


def test_a_per_texel_glossy_bake_and_the_dask_report_name_their_rows(prt, tmp_path):
    from prt_cli.transport.dask.executor import ClusterReport

    path = split_roof(tmp_path / "roof.obj")
    r = ok(prt("bake", path, "-o", tmp_path / "g.prt.npz", "--texels", 16, "--uv", "mesh",
               "--mode", "glossy", "--bands", 3, "--samples", 4))
    line = [ln for ln in r.output.splitlines() if "visibility" in ln and "transfer" in ln]
    assert len(line) == 1 and "each texel's" in line[0] and "vertex" not in line[0]
    report = ClusterReport(address="tcp://here", chunks=2, chunk_vertices=512)
    assert "512 points" in report.lines()[0]
    assert "512 texels" in report.lines(rows="texels")[0]


# --------------------------------------------------------------------------- prt view -t A -t B

def test_view_of_two_transports_draws_each_with_its_own_bakes_normals(prt, tmp_path, sky, welds):
    from prt_cli.viewer import DATA_NAME
    from prt_cli.viewer.data import read_data

    path = split_cube(tmp_path / "cube.obj")
    bakes = {}
    for name, flags in (("weld", ("--weld",)), ("weld2", ("--weld", "--mode", "unshadowed")),
                        ("plain", ()), ("flip", ("--flip-normals",))):
        bakes[name] = tmp_path / f"{name}.prt.npz"
        ok(prt("bake", path, "-o", bakes[name], "--bands", 3, "--samples", 8, *flags, "-q"))
    welds.clear()
    size = ("--width", 16, "--height", 12)
    # two bakes that made the normals alike: one weld for both, and the page's normals are it
    site = tmp_path / "site"
    ok(prt("view", path, "-t", bakes["weld"], "-t", bakes["weld2"], "-l", sky, "-o", site,
           *size))
    assert welds == [36]
    header, arrays = read_data(site / DATA_NAME)
    welded = np.asarray(meshio.welded_normals(load_mesh(path)).normals)
    drawn = arrays["normal"].reshape(-1, 3)
    rows = arrays["vid"] if "vid" in arrays else np.arange(len(drawn))
    np.testing.assert_allclose(drawn, welded[rows], atol=1e-6)
    assert np.abs(welded - load_mesh(path).normals).max() > 0.1      # (a weld changes them)
    # bakes that made them differently: refused in one line naming both, nothing written
    for a, b, flag in (("weld", "plain", "--weld"), ("plain", "flip", "--flip-normals"),
                       ("plain", "weld", "--weld")):
        out = tmp_path / f"site-{a}-{b}"
        r = prt("view", path, "-t", bakes[a], "-t", bakes[b], "-l", sky, "-o", out, *size)
        assert r.exit_code == 2, r.output
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and flag in lines[0] and str(bakes[b]) in lines[0]
        assert "own normals" in lines[0] and not out.exists()


def test_view_of_a_weld_that_leaves_the_normals_as_they_were_is_not_refused(prt, tmp_path,
                                                                             sky):
    """Copies at a seam that share one normal (a UV seam of a smooth surface): the weld
    changes the rows' values, not the normals, so both bakes are drawn with the same ones."""
    import trimesh

    from prt_cli.viewer import DATA_NAME
    from prt_cli.viewer.data import read_data

    c = trimesh.creation.box()
    v = c.vertices[c.faces].reshape(-1, 3)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)            # one normal per position
    path = write_obj(tmp_path / "smooth.obj", v, np.arange(len(v)).reshape(-1, 3), n=n)
    a, b = tmp_path / "w.prt.npz", tmp_path / "p.prt.npz"
    ok(prt("bake", path, "-o", a, "--bands", 3, "--samples", 8, "--weld", "-q"))
    ok(prt("bake", path, "-o", b, "--bands", 3, "--samples", 8, "-q"))
    assert load_transport(a).meta["welded"] == 28
    site = tmp_path / "site"
    ok(prt("view", path, "-t", a, "-t", b, "-l", sky, "-o", site, "--width", 16,
           "--height", 12))
    header, arrays = read_data(site / DATA_NAME)
    drawn = arrays["normal"].reshape(-1, 3)
    rows = arrays["vid"] if "vid" in arrays else np.arange(len(drawn))
    np.testing.assert_allclose(drawn, n[rows], atol=1e-6)
