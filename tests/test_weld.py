"""--weld: each command welds the normals once (as_baked records it on the mesh); one grouping
of equal positions, made once at load."""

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


# --------------------------------------------------------------------------- welded once

@pytest.fixture
def welded_bake(prt, tmp_path):
    path = split_cube(tmp_path / "cube.obj")
    out = tmp_path / "w.prt.npz"
    ok(prt("bake", path, "-o", out, "--bands", 3, "--samples", 16, "--weld", "-q"))
    return path, out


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
