"""Far from the origin: a scene moved to 1e4 (in Python) or 1e6 (read from an OBJ written to
full float64 precision) bakes and renders as it does centred — because Embree's float32
triangles and every ray origin are in a frame local to the scene (prt_cli/raycast.py), and the
shadow rays' offset is measured in that frame.

Before the local frame, the unit scene at (1e4, 0, 1e4) rendered 12.7 % off its centred self
(4×4-block relative RMSE), with its shadow rays offset by 0.14 — a seventh of the scene. The
scene traced in the world's float32 frame, its shadow rays' offset fixed, is still 0.24 % off
at 1e3, 2.0 % at 1e4 and 12 % at 1e5. In the local frame it is 0 at 1e4 (the same float32
triangles and rays) and 4e-9 at 1e6 through the OBJ (its decimal digits' rounding). The bound,
1e-6, is far above that rounding and thousands of times below the world frame's error at 1e3.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mc_reference import block_relative_rmse
from prt_cli import formats, scenes, transport
from prt_cli import render as R
from prt_cli.imageio import read_image
from prt_cli.lights import Lights
from prt_cli.raycast import RayCaster, local_frame

#: The moved scene's image against the centred one's, 4×4-block relative RMSE (module
#: docstring: float64 rounding leaves ≤ 4e-9; the world's float32 frame 2.4e-3 at 1e3).
MOVED_TARGET = 1e-6
WIDTH, HEIGHT = 96, 72


def unit_scene():
    """A bumpy blob over a ground plane, about one unit across: (vertices, faces)."""
    v, f, n = scenes.blob(3)
    v, f, _ = scenes.merge((v * 0.8 + [0.0, 1.3, 0.0], f, n), scenes.plane_part(24, 6.0, 0.0))
    return v / 6.0, f


def sunlit() -> formats.Lighting:
    """A sky brighter above than below and a sun (a 0.27° cap) high in the front."""
    coeffs = np.zeros((16, 3))
    coeffs[0] = 0.4 * math.sqrt(4 * math.pi)
    coeffs[1] = [-0.25, -0.3, -0.4]            # −0.4886 y: brighter towards +y
    d = np.array([[0.4, 0.8, 0.45]])
    sun = Lights(d / np.linalg.norm(d), np.array([[2.0e4, 1.8e4, 1.5e4]]),
                 np.array([6.8e-5]))
    return formats.Lighting(coeffs, {}, None, sun)


def test_the_local_frame_keeps_centred_scenes_and_follows_far_ones():
    v, _ = unit_scene()
    origin, extent = local_frame(v)
    assert np.array_equal(origin, np.zeros(3))            # traced as before, bit for bit
    assert extent == np.abs(v).max()
    far = v + [1e6, -3e5, 1e6]
    origin, extent = local_frame(far)
    diagonal = np.linalg.norm(v.max(0) - v.min(0))
    centre = 0.5 * (far.min(0) + far.max(0))
    assert np.all(np.abs(origin - centre) <= 2 * diagonal)
    assert extent <= 3 * diagonal
    step = 2.0 ** math.ceil(math.log2(diagonal))          # a multiple of the snap, exactly
    assert np.array_equal(np.trunc(origin / step), origin / step)


def test_rays_hit_a_far_sphere_where_they_hit_the_centred_one():
    v, f, _ = scenes.icosphere(3, 0.5)
    rng = np.random.default_rng(3)
    o = rng.normal(size=(4000, 3))
    o *= 2.0 / np.linalg.norm(o, axis=1, keepdims=True)
    d = rng.normal(size=(4000, 3)) * 0.2 - o
    offset = np.array([1e6, 2e5, -1e6])
    with RayCaster(v, f, threads=1) as near, RayCaster(v + offset, f, threads=1) as far:
        a, b = near.intersect(o, d), far.intersect(o + offset, d)
        assert np.array_equal(near.occluded(o, d), far.occluded(o + offset, d))
        # the same origins handed over in the local frame, as the bake does
        c = far.intersect(far.local(o + offset).astype(np.float32), d, local=True)
    assert (a.prim >= 0).mean() > 0.3
    assert np.array_equal(a.prim, b.prim) and np.array_equal(b.prim, c.prim)
    hit = a.prim >= 0
    # float32 at 1e6 would round positions by 0.06 (12 % of the radius): here ~1e-7
    np.testing.assert_allclose(b.t[hit], a.t[hit], rtol=1e-5)
    np.testing.assert_allclose(b.u[hit], a.u[hit], atol=1e-4)


#: Where the camera is and what it looks at, relative to the scene's own origin.
EYE, TARGET = np.array([0.0, 2.6, 6.0]) / 6.0, np.array([0.0, 0.9, 0.0]) / 6.0


def _render(v, f, lighting, offset):
    mesh = scenes.to_mesh(v + offset, f, None, albedo=0.8)
    baked = transport.bake(mesh, "interreflected", 4, 64, bounces=1, seed=2)
    t = formats.Transport(baked.transport, {"mode": "interreflected", "bounces": 1}, None,
                          baked.arrays)
    camera = R.look_at(EYE + offset, TARGET + offset)
    return baked, R.render(mesh, t, lighting, camera, WIDTH, HEIGHT,
                           background="transparent").image


def test_a_scene_moved_to_1e4_renders_as_it_does_centred():
    v, f = unit_scene()
    lighting = sunlit()
    near_bake, near = _render(v, f, lighting, np.zeros(3))
    far_bake, far = _render(v, f, lighting, np.array([1e4, 0.0, 1e4]))
    # measured 1.5e-8 (the world's float32 frame: 0.2)
    np.testing.assert_allclose(far_bake.transport, near_bake.transport, atol=1e-6)
    cover = near[..., 3] > 0
    assert cover.mean() > 0.5
    assert block_relative_rmse(far[..., :3], near[..., :3], cover) <= MOVED_TARGET


def _write_obj(path, v, f):
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]      # repr: all 17 digits
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f.tolist()]
    path.write_text("\n".join(lines) + "\n")


def test_a_scene_at_1e6_from_a_full_precision_obj_renders_as_it_does_centred(tmp_path, prt):
    v, f = unit_scene()
    lighting = sunlit()
    formats.save_lighting(tmp_path / "sun.npz", lighting.coeffs, {}, lighting.lights)
    images = []
    for name, offset in (("near", np.zeros(3)), ("far", np.array([1e6, 5e5, -1e6]))):
        obj = tmp_path / f"{name}.obj"
        _write_obj(obj, v + offset, f)
        r = prt("bake", obj, "-o", tmp_path / f"{name}.prt.npz", "--mode", "interreflected",
                "--bands", 4, "--samples", 64, "--seed", 2, "-q")
        assert r.exit_code == 0, r.output
        r = prt("render", obj, "-t", tmp_path / f"{name}.prt.npz", "-l", tmp_path / "sun.npz",
                "-o", tmp_path / f"{name}.exr", "--width", WIDTH, "--height", HEIGHT,
                "--camera-origin", ",".join(map(repr, (EYE + offset).tolist())),
                "--camera-target", ",".join(map(repr, (TARGET + offset).tolist())),
                "--background", "transparent", "-q")
        assert r.exit_code == 0, r.output
        images.append(read_image(tmp_path / f"{name}.exr"))
    near, far = images
    cover = near[..., 3] > 0
    assert cover.mean() > 0.5
    assert block_relative_rmse(far[..., :3], near[..., :3], cover) <= MOVED_TARGET


@pytest.mark.parametrize("offset", [1e4, 1e6])
def test_the_shadow_rays_offset_is_measured_in_the_local_frame(offset):
    v, f = unit_scene()
    near = R.lights.DirectLights(R.surface.resolve_surface(scenes.to_mesh(v, f, None)))
    far = R.lights.DirectLights(R.surface.resolve_surface(scenes.to_mesh(v + offset, f, None)))
    assert far.epsilon == pytest.approx(near.epsilon, rel=1.5)   # not 1e-5 of the offset
    assert far.epsilon < 1e-4
