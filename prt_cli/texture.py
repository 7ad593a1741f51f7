"""Texture lookups: bilinear and nearest sampling of images, one implementation for prt.

Used by environment-map lookups (render backgrounds, previews, resampling), by the mesh
albedo textures and by the per-pixel texture lookup of the renderer.

Coordinates are continuous *pixel* coordinates with the centre of pixel i at i (so pixel i
covers [i − ½, i + ½)); x runs along columns, y along rows, row 0 at the top of the image.
Each axis either wraps (repeat, a lat-long's azimuth or a tiled texture) or clamps to the
edge (the coordinate is clamped to [0, n − 1] first, so the edge pixel is returned exactly).
Interpolation runs in the image's float type (float32 images give float32 results) and in
float64 for integer images.
"""

from __future__ import annotations

import numpy as np


def _weight_dtype(image: np.ndarray):
    return image.dtype if image.dtype.kind == "f" else np.float64


def _taps(coord: np.ndarray, n: int, wrap: bool, dtype):
    """(i0, i1, f): the two neighbouring pixel indices of ``coord`` and the weight of i1."""
    c = np.asarray(coord, dtype=np.float64)
    if not wrap:
        c = np.clip(c, 0.0, n - 1.0)
    c0 = np.floor(c)
    frac = (c - c0)[:, None].astype(dtype)
    i0 = c0.astype(np.int64)
    if wrap:
        return np.mod(i0, n), np.mod(i0 + 1, n), frac
    return i0, np.minimum(i0 + 1, n - 1), frac


def bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray, *, wrap_x: bool = False,
             wrap_y: bool = False, layer: np.ndarray | None = None) -> np.ndarray:
    """Bilinear samples of ``image`` at pixel coordinates (x, y).

    image : (H, W, C) array, or (L, H, W, C) with ``layer`` (N,) int choosing the layer of each
    sample (cube faces). x, y : (N,) float pixel coordinates (centre of pixel i at i).
    wrap_x, wrap_y : repeat along that axis instead of clamping to the edge.
    Returns (N, C) in the image's float type (float64 for integer images).
    """
    h, w = image.shape[-3], image.shape[-2]
    dt = _weight_dtype(image)
    x0, x1, fx = _taps(x, w, wrap_x, dt)
    y0, y1, fy = _taps(y, h, wrap_y, dt)
    pre = () if layer is None else (np.asarray(layer),)
    top = image[pre + (y0, x0)] * (1 - fx) + image[pre + (y0, x1)] * fx
    bot = image[pre + (y1, x0)] * (1 - fx) + image[pre + (y1, x1)] * fx
    return (top * (1 - fy) + bot * fy).astype(dt, copy=False)


def nearest(image: np.ndarray, x: np.ndarray, y: np.ndarray, *, wrap_x: bool = False,
            wrap_y: bool = False, layer: np.ndarray | None = None) -> np.ndarray:
    """The pixel nearest to each (x, y); same arguments and result type as :func:`bilinear`."""
    h, w = image.shape[-3], image.shape[-2]
    ix = np.rint(np.asarray(x, dtype=np.float64)).astype(np.int64)
    iy = np.rint(np.asarray(y, dtype=np.float64)).astype(np.int64)
    ix = np.mod(ix, w) if wrap_x else np.clip(ix, 0, w - 1)
    iy = np.mod(iy, h) if wrap_y else np.clip(iy, 0, h - 1)
    pre = () if layer is None else (np.asarray(layer),)
    return image[pre + (iy, ix)].astype(_weight_dtype(image), copy=False)


def sample_uv(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """A mesh texture at texture coordinates: bilinear, repeat-wrapped in u and v.

    texture : (H, W, C), row 0 at the top of the image. uv : (N, 2), the OBJ/glTF convention
    with v = 0 at the *bottom* of the image, so texel (i, j) has its centre at
    ((i + ½)/W, 1 − (j + ½)/H). Returns (N, C) in the texture's float type.
    """
    h, w = texture.shape[:2]
    uv = np.asarray(uv, dtype=np.float64)
    return bilinear(texture, uv[:, 0] * w - 0.5, (1.0 - uv[:, 1]) * h - 0.5,
                    wrap_x=True, wrap_y=True)


# --------------------------------------------------------------------------- albedo texture files

def read_texture(path) -> np.ndarray:
    """An albedo texture file as (H, W, 3) float32 linear albedo.

    Read through :func:`prt_cli.imageio.read_image` (sRGB PNG/JPG decoded, float files as
    stored); grey is repeated into RGB, alpha dropped, values as stored (the bake clips them
    to [0, 1]: :func:`prt_cli.meshio.apply_texture`). A texel that is NaN or ±Inf has no
    albedo to clip to, and would spread NaN into every pixel that filters it: the file is
    refused (InputError naming it and the count), as prt refuses such pixels in an
    environment map.
    """
    from .errors import InputError
    from .imageio import read_image

    img = read_image(path)
    rgb = np.repeat(img[:, :, :1], 3, axis=2) if img.shape[2] < 3 else img[:, :, :3]
    bad = ~np.isfinite(rgb).all(axis=2)
    if bad.any():
        raise InputError("{count} NaN/Inf texel(s): an albedo texture must be finite", path,
                         count=int(bad.sum()))
    return np.ascontiguousarray(rgb, dtype=np.float32)


def split_uv_seams(faces: np.ndarray, corner_uv: np.ndarray):
    """Vertices split along UV seams, as a GPU draws per-corner UVs.

    faces : (F, 3) int, corner_uv : (F, 3, 2). Each distinct (vertex, UV) pair becomes one
    drawn vertex. Returns (vid (V',) uint32 — the original vertex of each drawn vertex,
    uv (V', 2) float32, index (F, 3) uint32 into the drawn vertices).
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1)
    uv = np.ascontiguousarray(np.asarray(corner_uv, dtype=np.float32).reshape(-1, 2))
    uv = uv + np.float32(0.0)                      # −0.0 → +0.0: one key per value
    key = np.empty(f.shape[0], dtype=[("v", "<i8"), ("u", "<u4"), ("w", "<u4")])
    key["v"] = f
    bits = uv.view(np.uint32)
    key["u"], key["w"] = bits[:, 0], bits[:, 1]
    uniq, inverse = np.unique(key, return_inverse=True)
    uv_out = np.stack([uniq["u"], uniq["w"]], axis=1).astype(np.uint32).view(np.float32)
    return (uniq["v"].astype(np.uint32), uv_out,
            inverse.reshape(-1, 3).astype(np.uint32))
