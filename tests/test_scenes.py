"""prt_cli.scenes: the procedural scenes are what their docstrings say."""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes


@pytest.mark.parametrize("open_side", ["+z", "-y", "+y", "+x"])
def test_open_box_walls_face_inwards_and_wind_counter_clockwise(open_side):
    v, f, n = scenes.open_box(6, size=2.0, centre=(1.0, 2.0, 3.0), open_side=open_side)
    centre = np.array([1.0, 2.0, 3.0])
    # every normal points from its wall towards the box's centre
    assert np.all(np.sum(n * (centre - v), axis=1) > 0)
    # faces wind counter-clockwise seen from the normal side
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(np.sum(geo * n[f].mean(axis=1), axis=1) > 0)
    # one wall on each side of the cube but the open one
    centroids = v[f].mean(axis=1) - centre
    for side in ("+x", "-x", "+y", "-y", "+z", "-z"):
        axis, sign = "xyz".index(side[1]), (1.0 if side[0] == "+" else -1.0)
        on_side = np.isclose(centroids[:, axis], sign)
        assert on_side.any() == (side != open_side), side
    assert len(v) == 5 * 36


def test_sphere_on_plane_touches_at_one_point_and_knot_hovers():
    v, f, n = scenes.sphere_on_plane(subdivisions=2, plane_n=8)
    assert np.isclose(v[:, 1].min(), 0.0) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    kv, kf, kn = scenes.knot_on_plane(n_along=40, n_around=6, plane_n=5)
    knot, plane = kv[: 40 * 6], kv[40 * 6:]
    assert knot[:, 1].min() - plane[:, 1].max() == pytest.approx(0.05)
