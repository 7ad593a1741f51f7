"""`prt bake` through click: outputs read back, phase times, and every bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from conftest import asset
from prt_cli.cli import cli
from prt_cli.conventions import DEFAULT_BANDS
from prt_cli.formats import load_transport
from prt_cli.meshio import load_mesh
from prt_cli.transport import bake_unshadowed


def run(*args):
    """Invoke in-process; ``output`` has both streams, ``stdout``/``stderr`` each one."""
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture
def box_obj(tmp_path):
    p = tmp_path / "box.obj"
    trimesh.creation.box().export(p)
    return p


@pytest.fixture
def sphere_obj(tmp_path):
    p = tmp_path / "sphere.obj"
    trimesh.creation.icosphere(subdivisions=2).export(p)
    return p


def only_files(folder):
    return sorted(p.name for p in folder.iterdir())


def test_unshadowed_bake_writes_the_closed_form(sphere_obj, tmp_path):
    out = tmp_path / "s.prt.npz"
    r = run("bake", sphere_obj, "-o", out, "--mode", "unshadowed", "--bands", 3)
    assert r.exit_code == 0, r.output
    t = load_transport(out)
    mesh = load_mesh(sphere_obj)
    assert t.transport.shape == (mesh.n_vertices, 9)
    assert np.allclose(t.transport, bake_unshadowed(mesh, 3))
    assert t.fingerprint == mesh.fingerprint and t.meta["mode"] == "unshadowed"
    assert "time: load" in r.output and "bake" in r.output and "write" in r.output


def test_shadowed_bake_metadata_and_reproducible_transport(box_obj, tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    for out, threads in ((a, 1), (b, 2)):
        r = run("bake", box_obj, "-o", out, "--samples", 16, "--seed", 3, "--threads", threads,
                "--no-progress")
        assert r.exit_code == 0, r.output
    ta, tb = load_transport(a), load_transport(b)
    assert ta.transport.tobytes() == tb.transport.tobytes()
    m = ta.meta
    for key in ("bands", "mode", "samples", "bounces", "seed", "epsilon", "n_vertices",
                "fingerprint", "albedo", "bake_seconds", "load_seconds", "source"):
        assert key in m, key
    assert (m["samples"], m["seed"], m["bands"]) == (16, 3, DEFAULT_BANDS)
    assert np.allclose(m["albedo"], 0.8)


def test_interreflected_coloured_albedo_is_per_channel(box_obj, tmp_path):
    out = tmp_path / "c.npz"
    r = run("bake", box_obj, "-o", out, "--mode", "interreflected", "--samples", 8,
            "--bounces", 2, "--albedo", "0.9,0.5,0.1", "--bands", 2)
    assert r.exit_code == 0, r.output
    t = load_transport(out)
    assert t.per_channel and t.transport.shape[1:] == (4, 3)
    assert np.allclose(t.meta["albedo"], [0.9, 0.5, 0.1])


def test_games202_format_writes_transport_txt_times_pi(sphere_obj, tmp_path):
    out = tmp_path / "s.npz"
    r = run("bake", sphere_obj, "-o", out, "--mode", "unshadowed", "--bands", 2,
            "--format", "games202")
    assert r.exit_code == 0, r.output
    lines = (tmp_path / "transport.txt").read_text().splitlines()
    mesh = load_mesh(sphere_obj)
    assert int(lines[0]) == mesh.n_vertices
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[1:] if ln.strip()])
    assert rows.shape == (3 * mesh.n_faces, 4)
    expected = bake_unshadowed(mesh, 2)[mesh.faces.reshape(-1)] * math.pi
    assert np.allclose(rows, expected, rtol=1e-5, atol=1e-7)


def test_quiet_prints_nothing(box_obj, tmp_path):
    r = run("bake", box_obj, "-o", tmp_path / "q.npz", "--samples", 4, "-q")
    assert r.exit_code == 0 and r.output == ""


def test_help_has_a_worked_example():
    r = run("bake", "--help")
    assert r.exit_code == 0 and "prt bake bunny.obj -o bunny.prt.npz" in r.output


def test_repairs_are_reported_and_polygons_triangulated(tmp_path):
    p = tmp_path / "quad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 1 2 5\n")
    out = tmp_path / "q.npz"
    r = run("bake", p, "-o", out, "--samples", 4)
    assert r.exit_code == 0
    assert "1 polygons triangulated" in r.stderr and "degenerate" in r.stderr
    assert "polygons" not in r.stdout
    t = load_transport(out)
    assert t.meta["n_triangulated"] == 1 and t.meta["n_degenerate_faces"] == 1


# --------------------------------------------------------------------------- bad input

BAD_MESHES = {
    "empty.obj": "",
    "nofaces.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "nan.obj": "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    "range.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    "junk.ply": "\x00\x01 this is not a ply",
    "far.obj": "v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",       # Inf in float32
    "noise.stl": np.random.default_rng(1).integers(0, 256, 300, dtype=np.uint8).tobytes(),
    "empty.glb": b"",
    "empty.stl": b"",
    "points.xyz": "0 0 0\n",
}


@pytest.mark.parametrize("name", sorted(BAD_MESHES))
def test_bad_mesh_is_one_line_exit_2_and_no_file(tmp_path, name):
    p = tmp_path / name
    data = BAD_MESHES[name]
    p.write_bytes(data if isinstance(data, bytes) else data.encode("latin-1"))
    out = tmp_path / "out.npz"
    r = run("bake", p, "-o", out, "--samples", 4)
    assert r.exit_code == 2
    msg = r.output.strip()
    assert msg.startswith(f"prt: {p}: ") and len(msg.splitlines()) == 1, msg
    for internal in ("Traceback", "Warning", "module", "out of bounds", "internal error"):
        assert internal not in r.output, msg
    assert only_files(tmp_path) == [name]


@pytest.mark.parametrize("args, needle", [
    (("--samples", 0), "--samples"),
    (("--bands", 0), "--bands"),
    (("--bands", 33), "--bands"),
    (("--albedo", "1,2"), "--albedo"),
    (("--albedo", "1.5,0,0"), "--albedo"),
    (("--threads", 0), "--threads"),
    (("--mode", "interreflected", "--bounces", -1), "--bounces"),
])
def test_bad_option_is_one_line_exit_2(box_obj, tmp_path, args, needle):
    out = tmp_path / "o.npz"
    r = run("bake", box_obj, "-o", out, *args)
    assert r.exit_code == 2
    assert needle in r.output and len(r.output.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_mesh_and_unwritable_output_fail_before_baking(box_obj, tmp_path):
    r = run("bake", tmp_path / "nope.obj", "-o", tmp_path / "o.npz")
    assert r.exit_code == 2 and "nope.obj: no such file" in r.output
    r = run("bake", box_obj, "-o", tmp_path)
    assert r.exit_code == 2


def test_the_output_folder_is_created_and_removed_again_when_the_bake_fails(box_obj, tmp_path):
    r = run("bake", box_obj, "-o", tmp_path / "out" / "deep" / "o.npz", "--samples", 4)
    assert r.exit_code == 0, r.output
    assert load_transport(tmp_path / "out" / "deep" / "o.npz").n_vertices == 8
    r = run("bake", tmp_path / "nope.obj", "-o", tmp_path / "new" / "deeper" / "o.npz")
    assert r.exit_code == 2 and "nope.obj: no such file" in r.output
    assert not (tmp_path / "new").exists()


def test_ctrl_c_during_bake_leaves_no_output(box_obj, tmp_path, monkeypatch):
    from prt_cli import progress

    def interrupt(self, n=1):
        raise KeyboardInterrupt

    monkeypatch.setattr(progress.Progress, "update", interrupt)
    out = tmp_path / "o.npz"
    r = run("bake", box_obj, "-o", out, "--samples", 4)
    assert r.exit_code == 130
    assert only_files(tmp_path) == ["box.obj"]


def test_texture_option_gives_mary_her_albedo(tmp_path):
    mary = asset("meshes/games202_mary/mary.obj")
    png = asset("meshes/games202_mary/MC003_Kozakura_Mari.png")
    out = tmp_path / "m.npz"
    r = run("bake", mary, "-o", out, "--mode", "unshadowed", "--texture", png, "--bands", 1)
    assert r.exit_code == 0, r.output
    assert "is not defined" not in r.stderr                  # superseded by --texture
    t = load_transport(out)
    assert "--texture" in t.meta["albedo_source"]
    assert not np.allclose(t.meta["albedo_mean"], 0.8)


def test_cornell_box_bakes_with_its_72_vertices(tmp_path):
    out = tmp_path / "c.npz"
    r = run("bake", asset("meshes/cornell_box/CornellBox-Original.obj"), "-o", out,
            "--mode", "interreflected", "--samples", 16, "--bands", 2)
    assert r.exit_code == 0, r.output
    t = load_transport(out)
    assert t.n_vertices == 72 and t.per_channel          # red and green walls


def test_reproducible_flag_gives_identical_file_bytes(box_obj, tmp_path):
    # Same inputs and seed → the same bytes, whatever the thread count (zip timestamps are
    # fixed by formats.save_npz; --reproducible drops the wall-clock fields).
    outs = []
    for i, threads in enumerate((1, 2, 2)):
        out = tmp_path / f"r{i}.npz"
        r = run("bake", box_obj, "-o", out, "--samples", 16, "--seed", 5, "--threads", threads,
                "--reproducible")
        assert r.exit_code == 0, r.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] == outs[2]
    assert "bake_seconds" not in load_transport(tmp_path / "r0.npz").meta
    other = tmp_path / "other.npz"
    run("bake", box_obj, "-o", other, "--samples", 16, "--seed", 6, "--reproducible")
    assert other.read_bytes() != outs[0]


# --------------------------------------------------------------------------- outputs (QA 1, 5)

@pytest.mark.parametrize("name", ["box.obj", "b.exr", "b.txt", "b", "b.json", "b.npz.tmp"])
def test_output_not_ending_in_npz_is_refused_and_files_stay(box_obj, tmp_path, name):
    # box.obj is the input itself: a zip used to replace the mesh.
    out = tmp_path / name
    if not out.exists():
        out.write_bytes(b"keep")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    r = run("bake", box_obj, "-o", out, "--mode", "unshadowed")
    assert r.exit_code == 2
    msg = r.output.strip()
    assert msg.startswith(f"prt: {out}: ") and ".npz" in msg and len(msg.splitlines()) == 1
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_games202_output_named_transport_txt_is_refused(box_obj, tmp_path):
    folder = tmp_path / "g2"
    folder.mkdir()
    txt = folder / "transport.txt"
    txt.write_text("keep")
    r = run("bake", box_obj, "-o", txt, "--format", "games202", "--mode", "unshadowed")
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1
    assert "transport.txt" in r.output and ".npz" in r.output
    assert txt.read_text() == "keep" and only_files(folder) == ["transport.txt"]


def test_output_that_resolves_to_an_input_is_refused(box_obj, tmp_path):
    # Names ending in .npz can still be an input: a symlink to the mesh, or the --texture.
    alias = tmp_path / "alias.npz"
    alias.symlink_to(box_obj)
    mesh_bytes = box_obj.read_bytes()
    r = run("bake", box_obj, "-o", alias, "--mode", "unshadowed")
    assert r.exit_code == 2 and "input" in r.output and len(r.output.strip().splitlines()) == 1
    assert box_obj.read_bytes() == mesh_bytes and alias.is_symlink()
    tex = tmp_path / "tex.npz"
    tex.write_bytes(b"keep")
    r = run("bake", box_obj, "-o", tex, "--texture", tex, "--mode", "unshadowed")
    assert r.exit_code == 2 and "input" in r.output and tex.read_bytes() == b"keep"


# --------------------------------------------------------------------------- seeds (QA 2)

@pytest.mark.parametrize("seed", ["-1", "99999999999999999999999", str(2**63), "x"])
def test_seed_out_of_range_is_one_line_exit_2(box_obj, tmp_path, seed):
    out = tmp_path / "o.npz"
    r = run("bake", box_obj, "-o", out, "--samples", 4, "--seed", seed)
    assert r.exit_code == 2
    assert "--seed" in r.output and len(r.output.strip().splitlines()) == 1
    assert "Traceback" not in r.output and not out.exists()


def test_largest_seed_bakes_and_is_stored(box_obj, tmp_path):
    out = tmp_path / "o.npz"
    r = run("bake", box_obj, "-o", out, "--samples", 4, "--seed", 2**63 - 1,
            "--mode", "interreflected")
    assert r.exit_code == 0, r.output
    assert int(load_transport(out).meta["seed"]) == 2**63 - 1


# --------------------------------------------------------------------------- normals (QA 6)

def test_zero_and_nan_file_normals_are_reported_and_stored(tmp_path):
    p = tmp_path / "vn.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn nan 0 1\nvn 0 0 1\n"
                 "f 1//1 2//2 3//3\n")
    out = tmp_path / "vn.npz"
    r = run("bake", p, "-o", out, "--samples", 4)
    assert r.exit_code == 0, r.output
    assert f"prt: warning: {p}: 2 vertices with a zero-length or NaN normal" in r.stderr
    t = load_transport(out)
    assert t.meta["n_bad_file_normals"] == 2 and t.meta["n_zero_normals"] == 0
