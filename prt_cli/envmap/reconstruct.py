"""SH back to images: lat-long reconstructions, minima over the sphere, the contact sheet."""

from __future__ import annotations

import math

import numpy as np

from .. import sh
from ..conventions import FLOAT32_MAX
from .basis import _apply_blocks
from .latlong import _latlong_frame_blocks_inverse, latlong_directions
from .load import EnvMap

def reconstruct_latlong(coeffs: np.ndarray, width: int, height: int, *,
                        as_float32: bool = True) -> np.ndarray:
    """Evaluate an SH expansion (n², C) at the pixel centres of a W×H lat-long: (H, W, C) float32
    (values beyond float32's range clipped to ±FLOAT32_MAX), or float64 if not ``as_float32``.

    Separable (the transpose of the projection): a Legendre sum per row gives the row's
    Fourier coefficients A (H, 2n−1, C), then one batched product with the (W, 2n−1) table of
    cos/sin mφ synthesises every row.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    squeeze = c.ndim == 1
    if squeeze:
        c = c[:, None]
    nb = sh.bands_from_coeffs(c.shape[0])
    local = _apply_blocks(_latlong_frame_blocks_inverse(nb), c)        # c' = D(M) c
    theta = np.pi * (np.arange(height) + 0.5) / height
    lam = sh.legendre_table(np.cos(theta), np.sin(theta), nb)        # (n, n, H)
    phi = 2.0 * np.pi * (np.arange(width) + 0.5) / width
    coef = np.zeros((height, 2 * nb - 1, c.shape[1]))
    table = np.empty((width, 2 * nb - 1))
    for m in range(nb):
        ls = np.arange(m, nb)
        if m == 0:
            coef[:, 0] = lam[ls, 0].T @ local[ls * (ls + 1)]
            table[:, 0] = 1.0
        else:
            k = math.sqrt(2.0)
            coef[:, 2 * m - 1] = k * lam[ls, m].T @ local[ls * (ls + 1) + m]
            coef[:, 2 * m] = k * lam[ls, m].T @ local[ls * (ls + 1) - m]
            table[:, 2 * m - 1] = np.cos(m * phi)
            table[:, 2 * m] = np.sin(m * phi)
    out = np.matmul(table[None], coef)                               # (H, W, C) float64
    if not as_float32:
        return out[:, :, 0] if squeeze else out
    # clipped: coefficients inside float32's range can still sum past it at a few points
    out = np.clip(out, -FLOAT32_MAX, FLOAT32_MAX).astype(np.float32)
    return out[:, :, 0] if squeeze else out


def sphere_minimum_latlong(coeffs: np.ndarray, width: int = 256) -> np.ndarray:
    """Minimum over the sphere of an SH expansion (n², C), per channel, (C,) float64.

    A dense search on a width × width/2 lat-long grid (separable: a few milliseconds at 16
    bands, against ~0.2 s for a 20 000-point ``eval_sh`` search). The default spacing, 1.4°,
    is a small fraction of the narrowest lobe of a 16-band expansion (~11°), so the grid
    minimum is within a few per cent of the dip's depth.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    img = reconstruct_latlong(c if c.ndim == 2 else c[:, None], width, width // 2,
                              as_float32=False)
    return img.reshape(-1, img.shape[-1]).min(axis=0)


def envmap_to_latlong(env: EnvMap, width: int, height: int) -> np.ndarray:
    """The map resampled to a W×H lat-long, (H, W, 3) float32 (box filter when a lat-long
    source is an integer multiple of the target; bilinear lookup otherwise)."""
    if env.layout == "latlong":
        h, w = env.image.shape[:2]
        if w % width == 0 and h % height == 0:
            fy, fx = h // height, w // width
            return env.image.reshape(height, fy, width, fx, 3).mean(axis=(1, 3)).astype(np.float32)
    dirs = latlong_directions(width, height).reshape(-1, 3)
    return env.lookup(dirs).reshape(height, width, 3)


#: The band counts the ``--compare`` sheet shows below the map's own: 2, 3 and 5 bands, the
#: N = 4, 9 and 25 coefficients of the classic figure (Ramamoorthi's, shown in the GAMES202
#: lecture on PRT beside N = 26²) — the first with no detail, the last with ringing.
COMPARE_BANDS = (2, 3, 5)


def compare_band_counts(n_bands: int) -> list[int]:
    """Band counts shown on the ``--compare`` sheet: :data:`COMPARE_BANDS` below n_bands, then
    n_bands itself (``--bands 26``: 2, 3, 5, 26 — N = 4, 9, 25, 26²)."""
    return [b for b in COMPARE_BANDS if b < n_bands] + [n_bands]


def coefficient_label(n_bands: int) -> str:
    """A tile's label: the coefficient count N as the lecture writes it — ``N = 25``, and
    ``N = 26²`` once the count has three digits."""
    return f"N = {n_bands * n_bands}" if n_bands < 10 else f"N = {n_bands}²"


def contact_sheet(original: np.ndarray, coeffs: np.ndarray, band_counts: list[int], *,
                  window: str = "none", strength: float = 1.0, labels: bool = True,
                  gap: int = 4, extra: np.ndarray | None = None) -> np.ndarray:
    """The original lat-long beside SH reconstructions at several band counts.

    ``original`` (H, W, 3) lat-long; ``coeffs`` (n², 3) (truncated to each band count, with
    the per-band ``window`` recomputed for that count); ``extra`` (H, W, 3) or None, added to
    every reconstruction (the lights split off the map, drawn as their discs). Tiles are laid
    out two per row, left to right, top to bottom: original, then the band counts in order;
    each is labelled ("original", "N = 9", "N = 26²": :func:`coefficient_label`) in white when
    ``labels``. Returns (rows·(H+gap)−gap, 2W+gap, 3) float32.
    """
    h, w = original.shape[:2]
    tiles = [(original, "original")]
    for b in band_counts:
        c = sh.apply_window(np.asarray(coeffs)[: b * b], window, strength)
        tile = reconstruct_latlong(c, w, h)
        if extra is not None:
            tile = tile + extra
        tiles.append((tile, coefficient_label(b)))
    rows = (len(tiles) + 1) // 2
    sheet = np.zeros((rows * (h + gap) - gap, 2 * w + gap, 3), dtype=np.float32)
    bright = max(1.0, float(np.percentile(original, 99)))
    for k, (tile, label) in enumerate(tiles):
        r, col = divmod(k, 2)
        y0, x0 = r * (h + gap), col * (w + gap)
        sheet[y0:y0 + h, x0:x0 + w] = tile
        if labels:
            masks = _text_masks(label, w, h)
            if masks is not None:
                region = sheet[y0:y0 + h, x0:x0 + w]
                region[masks[1]] = 0.0            # a dark outline: readable on white too
                region[masks[0]] = bright
    return sheet


def _text_masks(text: str, w: int, h: int):
    """(fill, outline): two (h, w) bool masks of ``text`` drawn at the top left, its height
    about a tenth of the tile's, a trailing "²" drawn as a raised small 2 (Pillow's built-in
    font has no such glyph). Pillow's font is scalable since Pillow 10.1; its fixed bitmap
    font before."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:  # pragma: no cover - Pillow is a dependency, labels are optional
        return None
    size = max(10, h // 10)

    def font(px):
        try:
            return ImageFont.load_default(size=px)
        except TypeError:  # pragma: no cover - Pillow < 10.1
            return ImageFont.load_default()

    base, square = (text[:-1], True) if text.endswith("²") else (text, False)
    x, y = max(2, size // 3), max(1, size // 5)
    masks = []
    for stroke in (0, max(1, size // 12)):
        im = Image.new("L", (w, h), 0)
        draw = ImageDraw.Draw(im)
        draw.text((x, y), base, fill=255, font=font(size), stroke_width=stroke, stroke_fill=255)
        if square:
            sup = font(max(6, size * 3 // 5))
            draw.text((x + draw.textlength(base, font=font(size)) + 1, y - size // 8), "2",
                      fill=255, font=sup, stroke_width=stroke, stroke_fill=255)
        masks.append(np.asarray(im) > 127)
    return masks[0], masks[1] & ~masks[0]
