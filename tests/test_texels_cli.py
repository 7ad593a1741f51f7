"""`prt bake --texels` through the command line: the file it writes, what `prt info`, `prt
render` and `prt view` do with it, what refuses it, and the atlas lines."""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes
from prt_cli.formats import load_transport
from prt_cli.imageio import read_image


def write_obj(path, v, f, n, uv=None, uv_index=None):
    """An OBJ of (v, f, n), with texture coordinates uv (T, 2) at corners uv_index (F, 3)
    (default: the vertex's own index)."""
    with open(path, "w") as fh:
        np.savetxt(fh, v, fmt="v %.6f %.6f %.6f")
        np.savetxt(fh, n, fmt="vn %.6f %.6f %.6f")
        if uv is None:
            np.savetxt(fh, np.repeat(f + 1, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
        else:
            np.savetxt(fh, uv, fmt="vt %.6f %.6f")
            t = f if uv_index is None else np.asarray(uv_index)
            corners = np.stack([f + 1, t + 1, f + 1], axis=2).reshape(len(f), 9)
            np.savetxt(fh, corners, fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    return path


@pytest.fixture
def scene_obj(tmp_path):
    """A sphere resting on a 2-triangle ground, no UVs."""
    return write_obj(tmp_path / "scene.obj", *scenes.sphere_on_plane(1, 2))


@pytest.fixture
def light(prt, tmp_path):
    out = tmp_path / "sky.light.npz"
    prt("sky", "-o", tmp_path / "sky.exr", "--width", 64)
    r = prt("project", tmp_path / "sky.exr", "-o", out, "--bands", 3, "-q")
    assert r.exit_code == 0, r.output
    return out


def test_a_texel_bake_writes_its_atlas_and_info_shows_it(prt, scene_obj, tmp_path):
    out = tmp_path / "t.prt.npz"
    r = prt("bake", scene_obj, "-o", out, "--texels", 32, "--samples", 16, "--bands", 3,
            "--mode", "interreflected")
    assert r.exit_code == 0, r.output
    assert "atlas: 32x32 from xatlas" in r.output and "texels covered" in r.output
    t = load_transport(out)
    assert t.kind == "diffuse-texel" and t.per_texel
    n = int(np.count_nonzero(t.arrays["coverage"]))
    assert t.transport.shape == (n, 9) and t.arrays["direct"].shape == (n, 9)
    assert t.arrays["texel_rows"].shape == (32, 32) and t.arrays["atlas_uv"].shape == (82, 3, 2)
    assert t.meta["n_texels"] == n and t.meta["texels"] == 32 and t.meta["n_vertices"] == 46
    info = prt("info", out)
    assert info.exit_code == 0
    assert "32x32 texels from xatlas" in info.output and "atlas coverage" in info.output
    assert "texels per unit length" in info.output


def test_a_texel_transport_renders_and_the_viewer_writes_it(prt, scene_obj, light, tmp_path):
    out = tmp_path / "t.prt.npz"
    assert prt("bake", scene_obj, "-o", out, "--texels", 32, "--samples", 16,
               "--bands", 3, "-q").exit_code == 0
    png = tmp_path / "t.png"
    r = prt("render", scene_obj, "-t", out, "-l", light, "-o", png, "--width", 64,
            "--height", 48)
    assert r.exit_code == 0, r.output
    img = read_image(png)
    assert img.shape[:2] == (48, 64) and np.ptp(img[..., :3]) > 0.05
    # (the page's pixels against prt render: tests/test_viewer_texels.py)
    v = prt("view", scene_obj, "-t", out, "-l", light, "-o", tmp_path / "site")
    assert v.exit_code == 0, v.output
    assert (tmp_path / "site" / "scene.prtv").exists()


def test_what_cannot_hold_a_texel_transport_refuses_it_in_one_line(prt, scene_obj, tmp_path):
    r = prt("bake", scene_obj, "-o", tmp_path / "t.prt.npz", "--texels", 16,
            "--format", "games202")
    assert r.exit_code == 2 and "per-vertex transport only" in r.output
    r = prt("bake", scene_obj, "-o", tmp_path / "g.prt.npz", "--texels", 16, "--mode", "glossy",
            "--compress", "4:2")
    assert r.exit_code == 2 and "apply to a per-vertex glossy bake" in r.output
    assert not list(tmp_path.glob("*.npz"))
    out = tmp_path / "t.prt.npz"
    assert prt("bake", scene_obj, "-o", out, "--texels", 16, "--samples", 4, "-q").exit_code == 0
    r = prt("export", scene_obj, "-t", out, "-o", tmp_path / "transport.txt")
    assert r.exit_code == 2 and "cannot hold a diffuse-texel transport" in r.output


def test_overlapping_uvs_are_replaced_and_said_so(prt, tmp_path):
    v, f, n = scenes.plane_part(3, 2.0, 0.0)
    uv = np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]])             # every triangle on one
    mesh = write_obj(tmp_path / "stacked.obj", v, f, n, uv, np.tile([0, 1, 2], (len(f), 1)))
    r = prt("bake", mesh, "-o", tmp_path / "s.prt.npz", "--texels", 16, "--samples", 4)
    assert r.exit_code == 0, r.output
    assert "UVs are not a usable lightmap atlas (its UV charts overlap" in r.output
    assert load_transport(tmp_path / "s.prt.npz").meta["atlas_source"] == "xatlas"
    r = prt("bake", mesh, "-o", tmp_path / "m.prt.npz", "--texels", 16, "--uv", "mesh")
    assert r.exit_code == 2 and "cannot be a lightmap atlas" in r.output
    good = np.array([[0, 0], [0.5, 0], [1, 0], [0, 0.5], [0.5, 0.5], [1, 0.5], [0, 1],
                     [0.5, 1], [1, 1]], float)
    good[:, 1] = 1 - good[:, 1]
    mesh = write_obj(tmp_path / "good.obj", v, f, n, good)
    r = prt("bake", mesh, "-o", tmp_path / "g.prt.npz", "--texels", 16, "--samples", 4)
    assert r.exit_code == 0 and "from the mesh UVs" in r.output and "warning" not in r.output


def test_an_atlas_beyond_memory_is_refused_before_any_work_with_the_estimate(prt, scene_obj,
                                                                           tmp_path):
    r = prt("bake", scene_obj, "-o", tmp_path / "big.prt.npz", "--texels", 8192,
            "--mode", "interreflected", "--samples", 4096)
    assert r.exit_code == 2
    assert "needs up to" in r.output and "of memory" in r.output and "--texels" in r.output
    assert not list(tmp_path.glob("*.npz"))
    r = prt("bake", scene_obj, "-o", tmp_path / "x.prt.npz", "--texels", 3)
    assert r.exit_code == 2 and "--texels must be" in r.output
