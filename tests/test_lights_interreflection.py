"""Split-off lights and interreflection: the bake keeps the direct part T⁰ beside the total, so
the light the sun puts on other surfaces reaches the image through the indirect part only
(conventions §5, §7) — measured against an independent path tracer with 2 bounces
(tests/mc_reference.py: Embree and numpy, next-event estimation of the whole map).

Measured here (128×96, blob over a plane, sky.hdr, 6 bands, 512 samples, 2 bounces; the
indirect light is ~8 % of the image): the split with the direct part kept 0.87 %; the same
without it (the lights' bounce light lost, as a file baked before prt kept T⁰) 7.6 %; pure
SH 5.9 %. docs/accuracy.md has the other maps.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import asset
from mc_reference import blob_on_plane, block_relative_rmse, reference_image
from prt_cli import formats, scenes, transport
from prt_cli import render as R
from prt_cli.envmap import load_envmap, project_file

#: With the direct part, the split stays near the direct-light test's target (≤ 2 %).
WITH_DIRECT_TARGET = 0.02
#: Without it, the lights' bounce light is missing: the error must be several times larger.
WITHOUT_DIRECT_AT_LEAST = 0.04
WIDTH, HEIGHT = 128, 96


def test_the_bake_keeps_the_direct_part_of_an_interreflected_transport(tmp_path, prt):
    mesh = scenes.to_mesh(*scenes.sphere_on_plane(subdivisions=2, plane_n=12), albedo=0.7)
    inter = transport.bake(mesh, "interreflected", 3, 64, bounces=2, seed=5)
    shadowed = transport.bake(mesh, "shadowed", 3, 64, seed=5)
    # T⁰ is the shadowed transport of the same rays, to the bit, and the bounces only add to it
    assert inter.direct is not None and inter.direct.dtype == np.float32
    np.testing.assert_array_equal(inter.direct, shadowed.transport)
    assert np.all(inter.transport[:, 0] >= inter.direct[:, 0] - 1e-7)
    assert np.any(inter.transport[:, 0] > inter.direct[:, 0] + 1e-3)
    assert shadowed.direct is None and shadowed.arrays == {}
    assert transport.bake(mesh, "interreflected", 3, 64, bounces=0, seed=5).direct is None
    assert transport.bake(mesh, "unshadowed", 3).direct is None
    # through the command line: the file holds it, prt info lists it
    scenes_obj = tmp_path / "s.obj"
    from prt_cli.meshio import load_mesh

    v, f, n = scenes.sphere_on_plane(subdivisions=2, plane_n=12)
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in n]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f]
    scenes_obj.write_text("\n".join(lines) + "\n")
    r = prt("bake", scenes_obj, "-o", tmp_path / "t.npz", "--mode", "interreflected",
            "--bands", 3, "--samples", 32, "--bounces", 1, "-q")
    assert r.exit_code == 0, r.output
    t = formats.load_transport(tmp_path / "t.npz")
    assert t.arrays["direct"].shape == (len(load_mesh(scenes_obj).vertices), 9)
    assert "direct" in prt("info", tmp_path / "t.npz").output


@pytest.fixture(scope="module")
def bounced():
    path = asset("envmaps/sky.hdr")
    mesh, camera = blob_on_plane()
    ref, cover = reference_image(mesh, load_envmap(path).image, camera, WIDTH, HEIGHT,
                                 samples=256, seed=0, bounces=2, paths=64)
    baked = transport.bake(mesh, "interreflected", 6, 512, bounces=2, seed=1)
    meta = {"mode": "interreflected", "bounces": 2}
    with_direct = formats.Transport(baked.transport, meta, None, baked.arrays)
    without = formats.Transport(baked.transport, meta, "old.prt.npz")
    return path, mesh, camera, ref, cover, with_direct, without


def test_the_suns_bounce_light_is_kept(bounced):
    path, mesh, camera, ref, cover, with_direct, without = bounced
    p = project_file(path, 6, lights="auto")
    lighting = formats.Lighting(p.coeffs, p.meta, None, p.lights)
    kept = R.render(mesh, with_direct, lighting, camera, WIDTH, HEIGHT)
    lost = R.render(mesh, without, lighting, camera, WIDTH, HEIGHT)
    assert any("keeps no direct part" in w for w in lost.warnings)
    e_kept = block_relative_rmse(kept.image[..., :3], ref, cover)
    e_lost = block_relative_rmse(lost.image[..., :3], ref, cover)
    assert e_kept <= WITH_DIRECT_TARGET
    assert e_lost >= WITHOUT_DIRECT_AT_LEAST
    # the lost light is light: the image without the direct part is darker, not just noisier
    assert lost.image[..., :3].mean() < kept.image[..., :3].mean()
