"""Fronts and backs (conventions §12): a surface seen, or reached by a bounce, from the side its
normals point away from is black — one-sided, as pbrt and Mitsuba shade it — unless it was
baked ``two_sided``, which bakes the back's own transport (the same points, normals negated)
and uses it wherever the back is seen or reflects. Against the independent Monte Carlo
renderer of tests/mc_reference.py (its own one- and two-sided rule), sky.hdr with its sun
split off, 4×4-block relative RMSE.

Measured here (128×96): a bent leaf seen from below, two-sided 1.26 % (the reference's noise
0.80 %), one-sided exactly black as the reference is; the Stanford bunny from below, whose
holes show the backs inside, 1.38 % (noise 1.08 %) where the front's light on its backs was
25 %; a thin wall lit on its back, two-sided and 2 bounces, 0.85 % (noise 0.78 %), the ground
within a metre of it 17.1 % brighter for the back's bounce light in prt (17.2 % in the
reference), where reading the front's rows for a back, as ``--two-sided`` did before, gave
3.4 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import asset
from mc_reference import block_relative_rmse, primary_hits, reference_image, thin_wall
from prt_cli import formats, scenes, transport
from prt_cli import render as R
from prt_cli.envmap import load_envmap, project_file
from prt_cli.raycast import RayCaster

#: Within the reference's noise and the bake's, where the reference's noise alone is
#: 0.8–1.1 % (the backs of the leaf and the bunny, the two-sided wall): measured 0.85–1.38 %.
TARGET = 0.015
#: The same where the reference is quiet (its noise 0.18 % for the leaf from above, 0.23 %
#: for the one-sided wall): measured 0.25 % and 0.33 %; 0.7 % is twice the larger.
QUIET_TARGET = 0.007
WIDTH, HEIGHT = 128, 96


@pytest.fixture(scope="module")
def sky():
    path = asset("envmaps/sky.hdr")
    p = project_file(path, 6, lights="auto")
    return formats.Lighting(p.coeffs, p.meta, None, p.lights), load_envmap(path).image


def leaf():
    """A bent leaf, one sheet of 33 × 33 vertices, its front facing up."""
    v, f = scenes.grid(33, 1.0)
    v = v * [1.0, 1.0, 1.4]
    v[:, 1] = 0.35 * v[:, 0] ** 2 - 0.1 * v[:, 2]
    return scenes.to_mesh(v, f, None, albedo=0.6)


BELOW = R.look_at((0.4, -1.0, 1.3), (0.0, 0.0, 0.0), fov=50.0)
ABOVE = R.look_at((0.4, 1.4, 1.2), (0.0, 0.0, 0.0), fov=50.0)


def render(mesh, baked, lighting, camera, mode="shadowed", **meta):
    t = formats.Transport(baked.transport, {"mode": mode, **meta}, None, baked.arrays)
    return R.render(mesh, t, lighting, camera, WIDTH, HEIGHT).image[..., :3]


def reference(mesh, image, camera, **kw):
    runs = [reference_image(mesh, image, camera, WIDTH, HEIGHT, seed=s, **kw) for s in (0, 1)]
    return (runs[0][0] + runs[1][0]) / 2, runs[0][1]


def test_a_leafs_back_is_black_one_sided_and_its_own_light_two_sided(sky):
    lighting, image = sky
    mesh = leaf()
    one = transport.bake(mesh, "shadowed", 6, 512, seed=1)
    two = transport.bake(mesh, "shadowed", 6, 512, seed=1, two_sided=True)
    np.testing.assert_array_equal(one.transport, two.transport)      # the fronts are the same
    # one-sided: the back is black, as in the reference — and not the front's light
    ref, cover = reference(mesh, image, BELOW, samples=16)
    assert cover.mean() > 0.3 and np.all(ref[cover] == 0)
    assert np.all(render(mesh, one, lighting, BELOW)[cover] == 0)
    # two-sided: the back's own light (the sky below, ~8× darker than the front)
    ref, cover = reference(mesh, image, BELOW, samples=256, two_sided=True)
    back = render(mesh, two, lighting, BELOW)
    assert block_relative_rmse(back, ref, cover) <= TARGET
    front_ref, front_cover = reference(mesh, image, ABOVE, samples=256)
    assert ref[cover].mean() < 0.2 * front_ref[front_cover].mean()
    # seen from above, both bakes are the front's light
    for baked in (one, two):
        assert block_relative_rmse(render(mesh, baked, lighting, ABOVE), front_ref,
                                   front_cover) <= QUIET_TARGET


def test_per_texel_backs_follow_the_same_rule(sky):
    """A per-texel bake of the leaf: its back black one-sided, its own light two-sided
    (the back's rows read through the same atlas as the front's)."""
    from prt_cli.atlas import build_atlas
    from prt_cli.atlas.bake import bake_texels

    lighting, image = sky
    mesh = leaf()
    atlas = build_atlas(mesh, 64)
    one = bake_texels(mesh, atlas, "shadowed", 6, 512, seed=1)
    two = bake_texels(mesh, atlas, "shadowed", 6, 512, seed=1, two_sided=True)
    assert two.kind == "diffuse-texel" and two.arrays["back"].shape == two.transport.shape
    np.testing.assert_array_equal(one.transport, two.transport)      # the fronts are the same
    ref, cover = reference(mesh, image, BELOW, samples=16)
    assert np.all(render(mesh, one, lighting, BELOW, kind=one.kind)[cover] == 0)
    ref, cover = reference(mesh, image, BELOW, samples=256, two_sided=True)
    assert block_relative_rmse(render(mesh, two, lighting, BELOW, kind=two.kind), ref,
                               cover) <= TARGET


def test_the_unshadowed_back_is_the_closed_form_of_the_negated_normals():
    mesh = leaf()
    two = transport.bake(mesh, "unshadowed", 4, two_sided=True)
    flipped = scenes.to_mesh(mesh.vertices, mesh.faces, -mesh.normals)
    np.testing.assert_array_equal(two.arrays["back"],
                                  transport.bake(flipped, "unshadowed", 4).transport)


def test_the_bunny_from_below_shows_its_backs_black_through_its_holes(sky, monkeypatch):
    lighting, image = sky
    from prt_cli.meshio import load_mesh

    mesh = load_mesh(asset("meshes/stanford-bunny.obj"))
    assert mesh.n_boundary_edges > 0                    # its scan has holes underneath
    centre, radius = R.camera.bounding_sphere(mesh.vertices)
    view = np.array([0.3, -1.0, 0.5]) / np.linalg.norm([0.3, -1.0, 0.5])
    camera = R.look_at(centre + 3.2 * radius * view, centre, fov=40.0)
    ref, cover = reference(mesh, image, camera, samples=256)
    baked = transport.bake(mesh, "shadowed", 6, 256, seed=1)
    result = R.render(mesh, baked, lighting, camera, WIDTH, HEIGHT)
    assert 0.02 < result.backfacing < 0.2                # backs are in view
    assert block_relative_rmse(result.image[..., :3], ref, cover) <= TARGET
    # the test can fail: the front's light on the backs (as prt shaded them before)
    monkeypatch.setattr(R.shading.Hits, "facing_away", lambda self, fn: np.zeros(len(self), bool))
    wrong = R.render(mesh, baked, lighting, camera, WIDTH, HEIGHT).image[..., :3]
    assert block_relative_rmse(wrong, ref, cover) > 0.1


def test_a_thin_walls_back_lights_the_ground_before_it_two_sided(sky):
    lighting, image = sky
    mesh, camera = thin_wall()
    images, refs = {}, {}
    for two in (False, True):
        refs[two], cover = reference(mesh, image, camera, samples=256, bounces=2, paths=64,
                                     two_sided=two)
        baked = transport.bake(mesh, "interreflected", 6, 512, bounces=2, seed=1,
                               two_sided=two, light_bands=16)
        images[two] = render(mesh, baked, lighting, camera, "interreflected", bounces=2)
        assert block_relative_rmse(images[two], refs[two], cover) <= (TARGET if two
                                                                      else QUIET_TARGET)
    # the ground within a metre of the wall: what the wall's back adds to it
    with RayCaster(mesh.vertices, mesh.faces) as caster:
        hit, p, _, _, _ = primary_hits(caster, mesh, camera, WIDTH, HEIGHT)
    near = np.zeros(WIDTH * HEIGHT, bool)
    near[hit[(np.abs(p[:, 1]) < 1e-9) & (p[:, 2] < 1.0)]] = True
    near = near.reshape(HEIGHT, WIDTH)
    gain = images[True][near].mean() / images[False][near].mean()
    ref_gain = refs[True][near].mean() / refs[False][near].mean()
    assert ref_gain > 1.1
    # within 6 % of the gain itself (measured 1.171 against 1.172); reading the front's rows
    # for the back, as two-sided bakes did before they had backs of their own, gave 1.034
    assert gain == pytest.approx(ref_gain, abs=0.01)


def test_a_transport_baked_two_sided_before_backs_had_their_own_says_so():
    mesh = leaf()
    baked = transport.bake(mesh, "shadowed", 3, 16, seed=1)
    old = formats.Transport(baked.transport, {"mode": "shadowed", "two_sided": True})
    r = R.render(mesh, old, np.eye(9, 3), BELOW, 32, 24, background="color:0,0,0")
    assert any("backs render black" in w for w in r.warnings)
    assert np.all(r.image[..., :3] == 0)


def test_glossy_backs_are_black():
    mesh = leaf()
    baked = transport.bake(mesh, "glossy", 3, 64, seed=1, two_sided=True)
    assert "back" not in baked.arrays
    t = formats.Transport(baked.transport, {"mode": "glossy", "kind": "glossy"}, None,
                          baked.arrays)
    light = np.zeros((9, 3))
    light[0] = 3.0
    below = R.render(mesh, t, light, BELOW, 32, 24, background="color:0,0,0")
    above = R.render(mesh, t, light, ABOVE, 32, 24, background="color:0,0,0")
    assert below.coverage > 0.3 and np.all(below.image[..., :3] == 0)
    assert above.image[..., :3].max() > 0.1
