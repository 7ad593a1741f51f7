"""The sun's bounce light in a sunlit room: a closed room lit through a window (the sun falls
on its floor; tests/mc_reference.py's sunlit_room), 2 bounces, against the independent path
tracer of tests/mc_reference.py lit by the sun alone (a 0.27° cap sampled directly; next-event
estimation at every bounce), 4×4-block relative RMSE of the sun's light — direct and bounce.

The sun's direct light is traced per pixel either way; what differs is how its bounce light
reaches the image. Through the transport's own 6 bands (T − T⁰: the bounce light of a sun
blurred to 6 bands, which lands where the blur puts it) the sun's light is 2.0 % off here;
through the indirect part baked at 16 bands (``light_bands``, the ``lights_indirect`` member)
1.00 %, of which the reference's own noise is 0.76 %; without any bounce light 8.2 %.
docs/accuracy.md has the whole sunlit image (sky and sun) and the choice of how to carry it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mc_reference import CapLight, block_relative_rmse, reference_image, sunlit_room
from prt_cli import formats, transport
from prt_cli import render as R
from prt_cli.lights import Lights

#: The sun's light with its bounce light at 16 bands: within the reference's noise and the
#: mesh's per-vertex resolution (measured 1.00 %, the reference's noise 0.76 %).
SHARP_TARGET = 0.015
#: Through the transport's 6 bands it must be measurably worse (measured 2.0 %).
BLURRED_AT_LEAST = 0.017
#: Without bounce light (measured 8.2 %): the bounce light is a large part of the image.
NO_BOUNCE_AT_LEAST = 0.05
WIDTH, HEIGHT = 128, 96

#: sky.hdr's sun: elevation 48°, azimuth −34° (from +z towards +x), 0.27° in radius.
_EL, _AZ = math.radians(48.0), math.radians(-34.0)
SUN_DIRECTION = np.array([math.sin(_AZ) * math.cos(_EL), math.sin(_EL),
                          math.cos(_AZ) * math.cos(_EL)])
SUN_RADIANCE = np.array([3.0e4, 2.8e4, 2.5e4])
SUN_SOLID_ANGLE = 6.8e-5


@pytest.fixture(scope="module")
def room():
    mesh, camera, _ = sunlit_room()
    ref, cover = reference_image(mesh, CapLight(SUN_DIRECTION, SUN_RADIANCE, SUN_SOLID_ANGLE),
                                 camera, WIDTH, HEIGHT, samples=16, seed=0, bounces=2,
                                 paths=160, bounce_samples=1)
    baked = transport.bake(mesh, "interreflected", 6, 512, bounces=2, seed=1, light_bands=16)
    sun = formats.Lighting(np.zeros((36, 3)), {}, None,
                           Lights(SUN_DIRECTION[None], SUN_RADIANCE[None], [SUN_SOLID_ANGLE]))
    return mesh, camera, ref, cover, baked, sun


def sun_error(room, arrays) -> float:
    mesh, camera, ref, cover, baked, sun = room
    t = formats.Transport(baked.transport, {"mode": "interreflected", "bounces": 2}, None,
                          arrays)
    image = R.render(mesh, t, sun, camera, WIDTH, HEIGHT).image[..., :3]
    return block_relative_rmse(image, ref, cover)


def test_the_suns_bounce_light_lands_where_the_sun_puts_it(room):
    baked = room[4]
    assert baked.arrays["lights_indirect"].shape == (room[0].n_vertices, 256)
    sharp = sun_error(room, baked.arrays)
    blurred = sun_error(room, {"direct": baked.direct})
    assert sharp <= SHARP_TARGET
    assert blurred >= BLURRED_AT_LEAST
    assert sun_error(room, {}) >= NO_BOUNCE_AT_LEAST


def test_the_lights_bands_leave_the_transport_as_it_was(room):
    """The lights' indirect part is extra columns: the transport and its direct part keep
    their bytes, and its first n² columns are the transport's own T − T⁰."""
    mesh, baked = room[0], room[4]
    plain = transport.bake(mesh, "interreflected", 6, 512, bounces=2, seed=1, light_bands=0)
    np.testing.assert_array_equal(plain.transport, baked.transport)
    np.testing.assert_array_equal(plain.direct, baked.direct)
    assert "lights_indirect" not in plain.arrays and baked.meta["light_bands"] == 16
    assert plain.meta["light_bands"] == 0                  # what was carried: none
    ind = baked.arrays["lights_indirect"]
    np.testing.assert_allclose(ind[:, :36], plain.transport - plain.direct, atol=2e-7)
