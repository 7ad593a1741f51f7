"""Winding and open edges (prt_cli/meshio/topology.py): a mesh without normals whose faces
are wound against each other gets one line, and ``--fix-winding`` computes its normals from a
consistent winding; a transport records how its normals were made and the renderer follows it.
"""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.formats import load_transport
from prt_cli.meshio import as_baked, load_mesh
from prt_cli.meshio.topology import consistent_faces, edge_counts


def write_obj(path, v, f, n=None):
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]
    if n is None:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
    else:
        lines += [f"vn {a!r} {b!r} {c!r}" for a, b, c in n.tolist()]
        lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f.tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


def scrambled(f, fraction=0.3, seed=0):
    """Faces with a random ``fraction`` of them wound the other way."""
    g = f.copy()
    turn = np.random.default_rng(seed).random(len(f)) < fraction
    g[turn] = g[turn][:, [0, 2, 1]]
    return g, turn


def test_edges_are_counted_across_repeated_vertices():
    v, f, _ = scenes.icosphere(2)
    assert edge_counts(v, f) == (0, 0, 0)
    g, turn = scrambled(f)
    counts = edge_counts(v, g)
    assert counts.boundary == 0 and counts.non_manifold == 0
    # an edge disagrees where exactly one of its two faces was turned: 2·0.3·0.7 of 1.5 F
    assert 0.8 * 0.42 < counts.inconsistent / (1.5 * len(f)) < 1.2 * 0.42
    # a cube of 24 vertices (each face its own four) is closed, not open
    box, bf, _ = scenes.open_box(2, 2.0, open_side="+z")
    assert edge_counts(box, bf).boundary == 4          # the open side's rim only
    plane_v, plane_f = scenes.grid(5, 2.0)
    assert edge_counts(plane_v, plane_f) == (16, 0, 0)


def test_consistent_faces_rewind_every_piece_and_turn_closed_ones_outwards():
    v, f, _ = scenes.icosphere(2)
    g, _ = scrambled(f)
    np.testing.assert_array_equal(consistent_faces(v, g), f)
    np.testing.assert_array_equal(consistent_faces(v, f[:, [0, 2, 1]]), f)   # inside out
    # two spheres and an open plane, each scrambled: each piece agrees with itself
    w, h, _ = scenes.icosphere(1, 0.5, (3.0, 0.0, 0.0))
    pv, pf = scenes.grid(4, 2.0, -2.0)
    verts = np.concatenate([v, w, pv])
    faces = np.concatenate([f, h + len(v), pf + len(v) + len(w)])
    mixed, _ = scrambled(faces, 0.4, seed=3)
    fixed = consistent_faces(verts, mixed)
    assert edge_counts(verts, fixed).inconsistent == 0
    np.testing.assert_array_equal(fixed[:len(f) + len(h)], faces[:len(f) + len(h)])
    # every row is still the same triangle
    np.testing.assert_array_equal(np.sort(fixed, 1), np.sort(mixed, 1))


def test_a_mesh_without_normals_wound_both_ways_gets_one_line(tmp_path):
    v, f, radial = scenes.icosphere(2)
    g, _ = scrambled(f)
    path = write_obj(tmp_path / "s.obj", v, g)
    plain = load_mesh(path)
    lines = [w for w in plain.warnings if "wound in opposite directions" in w]
    assert len(lines) == 1 and "--fix-winding" in lines[0]
    assert plain.n_inconsistent_edges > 0
    # the normals computed from it point both ways: many far from the sphere's
    assert np.mean(np.sum(plain.normals * radial, 1) < 0.9) > 0.1
    fixed = load_mesh(path, fix_winding=True)
    assert not any("wound" in w for w in fixed.warnings)
    assert any("consistent winding" in r for r in fixed.repairs())
    assert np.all(np.sum(fixed.normals * radial, 1) > 0.98)
    np.testing.assert_array_equal(fixed.faces, g)        # the file's faces, its fingerprint
    assert fixed.fingerprint == plain.fingerprint
    # with the file's normals the winding decides nothing: no line
    with_normals = load_mesh(write_obj(tmp_path / "n.obj", v, g, radial))
    assert not any("wound" in w for w in with_normals.warnings)


def test_a_transport_says_how_its_normals_were_made_and_the_renderer_follows(tmp_path, prt):
    from prt_cli.render import Renderer

    v, f, radial = scenes.icosphere(2)
    g, _ = scrambled(f)
    path = write_obj(tmp_path / "s.obj", v, g)
    for flags, name in ((("--fix-winding",), "fixed"), (("--fix-winding", "--flip-normals"),
                                                         "inward")):
        r = prt("bake", path, "-o", tmp_path / f"{name}.npz", "--samples", 8, *flags)
        assert r.exit_code == 0, r.output
        assert "wound in opposite" not in r.output
    fixed, inward = (load_transport(tmp_path / f"{n}.npz") for n in ("fixed", "inward"))
    assert fixed.meta["fix_winding"] and not fixed.meta["flip_normals"]
    mesh = load_mesh(path)                                  # as prt render loads it
    np.testing.assert_allclose(Renderer(mesh, fixed).normals, load_mesh(
        path, fix_winding=True).normals, atol=1e-6)
    assert np.all(np.sum(Renderer(mesh, inward).normals * radial, 1) < -0.98)
    assert as_baked(mesh, {}) is mesh


@pytest.mark.parametrize("flip", [False, True])
def test_a_flipped_bake_renders_with_its_flipped_normals(tmp_path, prt, flip):
    from prt_cli.render import Renderer

    v, f, radial = scenes.icosphere(1)
    path = write_obj(tmp_path / "s.obj", v, f, radial)
    r = prt("bake", path, "-o", tmp_path / "t.npz", "--samples", 8,
            *(["--flip-normals"] if flip else []))
    assert r.exit_code == 0, r.output
    normals = Renderer(load_mesh(path), load_transport(tmp_path / "t.npz")).normals
    np.testing.assert_allclose(normals, -radial if flip else radial, atol=1e-6)
