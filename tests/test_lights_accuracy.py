"""Accuracy under a sunny real map: prt's image with the sun split off (6-band SH of the rest
and the sun shadowed with rays) against an independent brute-force Monte Carlo rendering of the
whole map (tests/mc_reference.py: Embree and numpy only), 4×4-block relative RMSE.

Measured here (128×96, blob on a plane, sky.hdr, shadowed bake of 512 samples): pure SH 12.7 %
at 3 bands and 6.3 % at 6; with the split 0.97 % and 0.56 %; the reference's own noise is
~0.4 % (0.6 % between two seeds). docs/accuracy.md has the other maps.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import asset
from mc_reference import blob_on_plane, block_relative_rmse, reference_image
from prt_cli import formats
from prt_cli import render as R
from prt_cli import transport
from prt_cli.envmap import load_envmap, project_file

#: A user-visible target: with the sun split off, the image at the default 6 bands within 2 %
#: (4×4-block relative RMSE) of a path tracer of the whole map — where SH alone is several
#: times that (docs/accuracy.md). Measured 0.56 %, the reference's noise ~0.4 %.
SPLIT_TARGET = 0.02
#: Pure SH must be far from it on this map (measured 6.3 %): the test can tell them apart.
PURE_SH_AT_LEAST = 0.04
WIDTH, HEIGHT = 128, 96


@pytest.fixture(scope="module")
def sunny():
    path = asset("envmaps/sky.hdr")
    mesh, camera = blob_on_plane()
    ref, cover = reference_image(mesh, load_envmap(path).image, camera, WIDTH, HEIGHT,
                                 samples=256, seed=0)
    t = transport.bake(mesh, "shadowed", 6, 512, seed=1).transport
    return path, mesh, camera, t, ref, cover


def render_error(sunny, bands, lights):
    path, mesh, camera, t, ref, cover = sunny
    p = project_file(path, bands, lights=lights)
    lighting = formats.Lighting(p.coeffs, p.meta, None, p.lights)
    img = R.render(mesh, t, lighting, camera, WIDTH, HEIGHT).image[..., :3]
    return block_relative_rmse(img, ref, cover)


def test_the_split_sun_is_within_two_percent_where_pure_sh_is_not(sunny):
    split = render_error(sunny, 6, "auto")
    pure = render_error(sunny, 6, 0)
    assert split <= SPLIT_TARGET
    assert pure >= PURE_SH_AT_LEAST
    # and the split at 3 bands already beats pure SH at 6
    assert render_error(sunny, 3, "auto") < pure / 2


def test_a_projection_renders_with_its_lights(sunny):
    """The front door's example: render(mesh, transport, project_file(...)) renders the SH part
    and the split-off lights (a Projection is a lighting: coeffs and lights)."""
    path, mesh, camera, t, ref, cover = sunny
    p = project_file(path, 6)
    as_projection = R.render(mesh, t, p, camera, 32, 24).image
    as_lighting = R.render(mesh, t, formats.Lighting(p.coeffs, p.meta, None, p.lights), camera,
                           32, 24).image
    np.testing.assert_array_equal(as_projection, as_lighting)
    assert np.abs(R.render(mesh, t, p.coeffs, camera, 32, 24).image - as_lighting).max() > 0.1
