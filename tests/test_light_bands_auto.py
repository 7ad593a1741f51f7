"""``light_bands="auto"``, the default of ``prt_cli.transport.bake``, ``bake_texels`` and ``prt
bake --light-bands``: an interreflected bake below 12 bands carries the lights' bounce light at
12 (the sunlit room's measurements, docs/accuracy.md), decided in one place
(``transport.resolve_light_bands``) so the API, the command line and a cluster write the same
file; ``--light-bands 0`` turns it off; the bake and ``prt info`` say what was carried."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from prt_cli import scenes, transport
from prt_cli.errors import ParameterError
from prt_cli.formats import load_transport
from prt_cli.meshio import load_mesh


@pytest.fixture
def scene_ply(tmp_path):
    v, f, n = scenes.sphere_on_plane(1, 4)
    path = tmp_path / "scene.ply"
    trimesh.Trimesh(v, f, vertex_normals=n, process=False).export(path)
    return path


def ok(r):
    assert r.exit_code == 0, r.output
    return r


@pytest.mark.parametrize("mode,bands,bounces,expect", [
    ("interreflected", 6, 2, 12), ("interreflected", 11, 1, 12),
    ("interreflected", 12, 1, 0), ("interreflected", 16, 1, 0),   # its own bands are as sharp
    ("interreflected", 6, 0, 0),                                 # no bounce light to carry
    ("shadowed", 6, 1, 0), ("unshadowed", 6, 1, 0), ("glossy", 6, 1, 0),
])
def test_auto_is_12_for_a_bake_with_bounce_light_below_12_bands(mode, bands, bounces, expect):
    assert transport.resolve_light_bands("auto", mode, bands, bounces) == expect
    assert transport.resolve_light_bands(None, mode, bands, bounces) == expect
    assert transport.AUTO_LIGHT_BANDS == 12
    for given in (0, 8, 16):                                     # a number is the caller's
        assert transport.resolve_light_bands(given, mode, bands, bounces) == given


def test_a_light_bands_that_is_neither_auto_nor_a_number_is_refused_by_name():
    with pytest.raises(ParameterError) as e:
        transport.resolve_light_bands("sharp", "interreflected", 6, 1)
    assert "light_bands" in e.value.params and "auto" in str(e.value)


def test_the_api_default_carries_12_bands_and_0_turns_it_off(scene_ply):
    mesh = load_mesh(scene_ply)
    auto = transport.bake(mesh, "interreflected", 3, 8, seed=2)
    assert auto.meta["light_bands"] == 12
    assert auto.arrays["lights_indirect"].shape == (mesh.n_vertices, 144)
    explicit = transport.bake(mesh, "interreflected", 3, 8, seed=2, light_bands=12)
    np.testing.assert_array_equal(auto.arrays["lights_indirect"],
                                  explicit.arrays["lights_indirect"])
    off = transport.bake(mesh, "interreflected", 3, 8, seed=2, light_bands=0)
    assert "lights_indirect" not in off.arrays and off.meta["light_bands"] == 0
    # the transport itself is the same bytes either way
    np.testing.assert_array_equal(off.transport, auto.transport)
    # a shadowed bake records nothing about the lights' bands
    assert "light_bands" not in transport.bake(mesh, "shadowed", 3, 8).meta


def test_a_per_texel_bake_decides_auto_as_a_per_vertex_one(scene_ply):
    from prt_cli.atlas import build_atlas
    from prt_cli.atlas.bake import bake_needs, bake_texels

    mesh = load_mesh(scene_ply)
    res = bake_texels(mesh, build_atlas(mesh, 16, "xatlas"), "interreflected", 3, 8)
    assert res.meta["light_bands"] == 12
    assert res.arrays["lights_indirect"].shape == (res.transport.shape[0], 144)
    # and the memory check counts the lights' columns
    plain = bake_needs(512, mesh.n_faces, "interreflected", 3, 64, 1, False)
    wide = bake_needs(512, mesh.n_faces, "interreflected", 3, 64, 1, False, light_bands=12)
    assert wide - plain >= 512 ** 2 * (144 - 9) * 8 * 5


def test_prt_bake_writes_the_apis_default_and_says_what_it_carried(prt, tmp_path, scene_ply):
    out = tmp_path / "auto.prt.npz"
    r = ok(prt("bake", scene_ply, "-o", out, "--mode", "interreflected", "--bands", 3,
               "--samples", 8, "--seed", 2))
    said = [ln for ln in r.output.splitlines() if "lights' bounce light" in ln]
    assert len(said) == 1 and "12 bands" in said[0] and "--light-bands auto" in said[0]
    file = load_transport(out)
    api = transport.bake(load_mesh(scene_ply), "interreflected", 3, 8, seed=2)
    assert file.meta["light_bands"] == 12
    np.testing.assert_array_equal(file.arrays["lights_indirect"], api.arrays["lights_indirect"])
    info = ok(prt("info", out)).output
    assert any(ln.split() == ["light_bands", "12"] for ln in info.splitlines())

    off = tmp_path / "off.prt.npz"
    r = ok(prt("bake", scene_ply, "-o", off, "--mode", "interreflected", "--bands", 3,
               "--samples", 8, "--seed", 2, "--light-bands", 0))
    said = [ln for ln in r.output.splitlines() if "lights' bounce light" in ln]
    assert len(said) == 1 and "through the transport's 3 bands" in said[0]
    assert "lights_indirect" not in load_transport(off).arrays
    info = ok(prt("info", off)).output
    assert any(ln.split() == ["light_bands", "0"] for ln in info.splitlines())

    # a shadowed bake is not told about bounce light, and auto is no --light-bands given
    r = ok(prt("bake", scene_ply, "-o", tmp_path / "s.prt.npz", "--bands", 3, "--samples", 8))
    assert "lights' bounce light" not in r.output and "--light-bands" not in r.stderr
    r = prt("bake", scene_ply, "-o", tmp_path / "x.prt.npz", "--mode", "interreflected",
            "--light-bands", "sharp")
    assert r.exit_code == 2 and "--light-bands" in r.stderr and "auto" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_prt_bake_help_states_the_default():
    import click

    from prt_cli.commands import bake

    option = next(p for p in bake.command.params
                  if isinstance(p, click.Option) and p.name == "light_bands")
    assert option.default == "auto" and "auto: 12" in option.help and "0: none" in option.help
