"""prt_cli.texture: bilinear/nearest lookups reproduce linear functions, wrap and clamp."""

from __future__ import annotations

import numpy as np

from prt_cli import texture


def ramp(h=5, w=7):
    """image[j, i] = (i, j, i + 10 j): bilinear interpolation of it is exact."""
    j, i = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.stack([i, j, i + 10 * j], axis=-1)


def test_bilinear_is_exact_on_a_linear_image_inside():
    img = ramp()
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 6, 200)
    y = rng.uniform(0, 4, 200)
    got = texture.bilinear(img, x, y)
    np.testing.assert_allclose(got, np.stack([x, y, x + 10 * y], 1), atol=1e-12)


def test_clamp_returns_the_edge_pixel_exactly_and_wrap_repeats():
    img = ramp().astype(np.float32)
    got = texture.bilinear(img, np.array([-3.0, 9.5]), np.array([-1.0, 40.0]))
    np.testing.assert_array_equal(got, img[[0, 4], [0, 6]])
    assert got.dtype == np.float32
    # wrapping: x = 6.5 lies half way between column 6 and column 0
    got = texture.bilinear(img, np.array([6.5]), np.array([2.0]), wrap_x=True)
    np.testing.assert_allclose(got[0], 0.5 * (img[2, 6] + img[2, 0]), rtol=1e-6)
    got = texture.bilinear(img, np.array([1.0]), np.array([-0.5]), wrap_y=True)
    np.testing.assert_allclose(got[0], 0.5 * (img[0, 1] + img[4, 1]), rtol=1e-6)


def test_layers_pick_their_own_image():
    stack = np.stack([ramp(), 100 + ramp()])
    got = texture.bilinear(stack, np.array([1.25, 1.25]), np.array([2.5, 2.5]),
                           layer=np.array([0, 1]))
    np.testing.assert_allclose(got[1] - got[0], 100.0)
    np.testing.assert_allclose(got[0], [1.25, 2.5, 26.25])


def test_nearest_rounds_to_the_closest_centre():
    img = ramp()
    got = texture.nearest(img, np.array([0.49, 0.51, -7.0, 6.6]), np.array([0.0, 3.6, 0.0, 0.0]),
                          wrap_x=False)
    np.testing.assert_array_equal(got, img[[0, 4, 0, 0], [0, 1, 0, 6]])
    got = texture.nearest(img, np.array([6.6]), np.array([0.0]), wrap_x=True)
    np.testing.assert_array_equal(got, img[[0], [0]])


def test_sample_uv_hits_texel_centres_with_v_up():
    img = ramp().astype(np.float32)
    h, w = img.shape[:2]
    i, j = 3, 1
    uv = np.array([[(i + 0.5) / w, 1.0 - (j + 0.5) / h], [(i + 0.5) / w + 1.0, 1.0 - (j + 0.5) / h - 2.0]])
    got = texture.sample_uv(img, uv)
    np.testing.assert_allclose(got, img[[j, j], [i, i]], rtol=1e-6)
    u8 = (ramp() * 3).astype(np.uint8)
    assert texture.sample_uv(u8, uv).dtype == np.float64
