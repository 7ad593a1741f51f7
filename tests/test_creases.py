"""No light through concave corners: a bake's sample points start where their surface sees.

A vertex (or a texel's sample) on an edge where another surface meets it — a floor's rim under
a wall, a wall's foot on the floor — lies on that surface's plane, and half of its rays would
start on it and pass through: every inner corner of a room baked as a bright line. The open
box here (floor and four walls, each its own grid, light through the opening) is checked
against the stratified Monte Carlo reference of tests/mc_reference.py under a band-limited
map (the SH of a smooth lobe, which 4 bands hold exactly). Measured (64×48, 4×4-block
relative RMSE, the reference's own noise 0.46 % between two seeds): per vertex (5 walls of 33²
vertices, 256 rays) 0.53 % with the vertices on the walls' rims moved into their own wall,
20.7 % without; per texel (tests/test_texels.py, the box's 10 triangles in a 64² atlas) 0.70 %
and 7.4 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mc_reference import block_relative_rmse, stratified_direct_image
from prt_cli import render as R
from prt_cli import scenes, sh, transport
from prt_cli.envmap.latlong import latlong_directions

#: The open box per vertex and per texel: measured 0.53 % and 0.70 %, where the reference's
#: own noise is 0.33 % (two seeds differ by 0.46 %) and the leak along the creases gave
#: 7–21 %. 1.2 % leaves the noise room twice over and fails a leak a sixth the size of the
#: smallest one measured.
BOX_TARGET = 0.012


def lobe_light(direction, n_bands, sharpness, floor):
    """A band-limited map: the n-band SH of exp(sharpness (d·ω − 1)), raised to ≥ ``floor``.
    Returns (coeffs (n², 3), its 256×128 lat-long image)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    dirs = sh.fibonacci_sphere(20000)
    c = (sh.eval_sh(dirs, n_bands) * np.exp(sharpness * (dirs @ d - 1.0))[:, None]).sum(0) \
        * (4 * math.pi / len(dirs))
    vals = sh.eval_sh(latlong_directions(256, 128).reshape(-1, 3), n_bands) @ c
    lift = floor - min(vals.min(), 0.0)
    c[0] += lift * math.sqrt(4 * math.pi)
    image = np.repeat((vals + lift).reshape(128, 256, 1), 3, axis=2)
    return np.repeat(c[:, None], 3, axis=1), image


@pytest.fixture(scope="module")
def box_reference():
    # Off-centre, so that no pixel centre falls exactly on an edge of the box (where the
    # reference's own points would lie on two planes at once).
    camera = R.look_at((0.0123, 0.0371, 3.4), (0.0, 0.0, 0.0), fov=50.0)
    coeffs, image = lobe_light((0.3, 0.5, 1.0), 4, 4.0, 0.15)
    dense = scenes.to_mesh(*scenes.open_box(33), albedo=0.8)
    ref, cover = stratified_direct_image(dense, image, camera, 64, 48, 32, seed=0)
    return camera, coeffs, dense, ref, cover


def test_the_open_box_corners_do_not_leak_per_vertex(box_reference):
    camera, coeffs, dense, ref, cover = box_reference
    t = transport.bake(dense, "shadowed", 4, 256, seed=1).transport
    got = R.render(dense, t, coeffs, camera, 64, 48).image[..., :3]
    assert block_relative_rmse(got, ref, cover) <= BOX_TARGET


def test_only_vertices_on_open_or_shared_edges_move():
    from prt_cli.transport.points import vertex_points

    v, f, n = scenes.open_box(5)
    p = vertex_points(v, f, n, 1e-3)
    moved = np.linalg.norm(p.positions - v, axis=1)
    grid = np.arange(25).reshape(5, 5)
    rim = np.ones((5, 5), bool)
    rim[1:-1, 1:-1] = False
    rim_of_each = np.concatenate([grid[rim] + 25 * k for k in range(5)])
    assert np.allclose(moved[rim_of_each], 1e-3) and np.all(np.delete(moved, rim_of_each) == 0)
    # into their own wall: the tangent plane, away from its edge
    assert np.allclose(np.einsum("ik,ik->i", p.positions - v, n), 0.0, atol=1e-15)
    closed = scenes.icosphere(1)
    assert np.array_equal(vertex_points(*closed, 1e-3).positions, closed[0])
