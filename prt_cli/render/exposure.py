"""Automatic exposure of display-referred outputs: the stops chosen from an image's own light.

A PNG, JPG or GIF, a contact sheet, a preview, the viewer's first view and an export's 8-bit
or clipped colours show radiance through ``2^EV ×``, a tone curve and the sRGB encoding
(:func:`prt_cli.imageio.encode_display`). Radiance in prt's files is whatever the map held —
an indoor HDR near 1, prt's own sky in kcd/m² (~20 on a sunlit white surface) — so no fixed
EV shows every scene. ``--exposure auto`` (the default of those outputs) picks the EV from the
picture about to be shown, by one rule, and the commands print it so that a second render
or a turntable can fix it with ``--exposure EV``.

The rule (:func:`auto_exposure`), over the pixels of the subject (the mesh's pixels in a
render; every texel of a map, weighted by its solid angle; every vertex of an export):

1. **Key.** The *lit* part of the subject is what lies at or above its 25th luminance
   percentile (Rec. 709 luminance Y = 0.2126 R + 0.7152 G + 0.0722 B; above it when that is
   black), so a shadowed quarter does not pull the exposure up. Its median luminance is placed at :data:`KEY` = 0.108: middle grey
   0.18 times the 0.6 pre-exposure for which Narkowicz fitted his ACES curve (the default
   tone map), which the curve and the sRGB encoding show at about 41 % of white.
2. **Highlights.** The EV is then lowered, if needed, until the 99th percentile of the
   subject's brightest channel stays below the value the tone curve encodes as 255
   (:func:`display_white`): at most 1 % of the subject saturates a channel, whatever the
   tone map (with ``clamp`` that is exposed radiance 1).
3. The EV is rounded *down* to 1/100 stop, so that the printed ``--exposure`` reproduces the
   image exactly and step 2 still holds; it stays within ±:data:`~prt_cli.conventions.MAX_EXPOSURE`.
   A subject that is black (or absent) gets EV 0.

Float outputs (EXR, HDR, PFM, TIFF) are radiance, not pictures: auto exposure never touches
them (only an explicit ``--exposure`` scales them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..conventions import MAX_EXPOSURE

#: Where the lit subject's median luminance is placed: middle grey (0.18) × 0.6, the
#: pre-exposure Narkowicz's ACES fit expects (K. Narkowicz, "ACES Filmic Tone Mapping Curve",
#: 2015). ACES then shows it at ~0.41 of white in sRGB.
KEY = 0.18 * 0.6
#: Luminance percentile of the subject below which it counts as unlit (shadow, back faces).
LIT_PERCENTILE = 25.0
#: Percentile of the subject's brightest channel kept below white.
HIGHLIGHT_PERCENTILE = 99.0
#: Rec. 709 luminance weights of linear RGB.
LUMINANCE = (0.2126, 0.7152, 0.0722)
#: The EV is rounded down to this step (stops), so that the printed value reproduces it.
EV_STEP = 0.01


#: The sentinel of ``--exposure auto`` in the APIs that take an exposure.
AUTO = "auto"


def is_auto(exposure) -> bool:
    """Whether ``exposure`` asks for :func:`auto_exposure` (``"auto"`` or None)."""
    return exposure is None or (isinstance(exposure, str) and exposure.strip().lower() == AUTO)


def display_white(tonemap: str = "aces") -> float:
    """The largest exposed linear value that ``tonemap`` and the sRGB encoding still show
    below 255 in 8 bits (an encoded 254.5/255 and up rounds to 255), less 1 % for rounding.

    The inverse of each curve at y = sRGB⁻¹(254.5/255): clamp y; Reinhard y/(1 − y); ACES
    (Narkowicz: y = x(2.51x + 0.03)/(x(2.43x + 0.59) + 0.14)) the positive root of
    (2.51 − 2.43y)x² + (0.03 − 0.59y)x − 0.14y = 0.
    """
    from ..imageio import TONEMAPS, srgb_to_linear

    if tonemap not in TONEMAPS:
        raise ValueError(f"tonemap must be one of {', '.join(TONEMAPS)}, got {tonemap!r}")
    y = float(srgb_to_linear(np.float64(254.5 / 255.0), dtype=np.float64))
    if tonemap == "clamp":
        x = y
    elif tonemap == "reinhard":
        x = y / (1.0 - y)
    else:
        a, b, c = 2.51 - 2.43 * y, 0.03 - 0.59 * y, -0.14 * y
        x = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return 0.99 * x


@dataclass(frozen=True)
class Exposure:
    """An exposure chosen by :func:`auto_exposure`.

    ev : stops (×2^ev). lit_median : the lit subject's median luminance before exposure
    (0 when there was no subject). capped : whether the highlight rule lowered the EV below
    the key's. pixels : how many samples (pixels, texels, vertices) were metered.
    """

    ev: float
    lit_median: float
    capped: bool
    pixels: int

    def describe(self, subject: str = "the lit surface", flag: str = "--exposure",
                 what: str = "exposure") -> str:
        """One line for the user: the EV and why, with the flag that fixes it."""
        if self.pixels == 0 or self.lit_median <= 0:
            return f"{what} auto: {self.ev:+.2f} EV (nothing lit to meter)"
        why = (f"{subject}'s median luminance {self.lit_median:.3g} placed at {KEY:g}"
               + (", lowered so that highlights stay below white" if self.capped else ""))
        return f"{what} auto: {self.ev:+.2f} EV ({why}; {flag} {self.ev:.2f} repeats it)"


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of linear RGB (..., ≥3) → (...) float64."""
    a = np.asarray(rgb, dtype=np.float64)
    return a[..., 0] * LUMINANCE[0] + a[..., 1] * LUMINANCE[1] + a[..., 2] * LUMINANCE[2]


def _weighted_percentile(values: np.ndarray, weights: np.ndarray | None, q: float) -> float:
    """The ``q``-th percentile (0 … 100) of ``values`` (N,) under ``weights`` (N,) ≥ 0 (None:
    equal), the smallest value whose cumulative weight reaches q % of the total."""
    if weights is None:
        return float(np.percentile(values, q, method="inverted_cdf"))
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    k = int(np.searchsorted(cum, cum[-1] * q / 100.0, side="left"))
    return float(values[order[min(k, len(order) - 1)]])


def auto_exposure(rgb: np.ndarray, weights: np.ndarray | None = None, *,
                  tonemap: str = "aces", white: float | None = None) -> Exposure:
    """The EV of the module's rule for the subject ``rgb`` (N, ≥3) linear radiance.

    weights : (N,) ≥ 0, how much each sample counts (a texel's solid angle; None: equally);
    samples of weight 0 are not the subject. tonemap : the tone map the output uses (sets
    the white of step 2, :func:`display_white`); white : that value instead (an export's
    colours clipped at 1 use 1; ``math.inf`` skips step 2, for an environment map whose sun
    is meant to be white). NaN and Inf samples are not metered. Returns :class:`Exposure`.
    """
    a = np.asarray(rgb, dtype=np.float64).reshape(-1, np.shape(rgb)[-1])[:, :3]
    keep = np.all(np.isfinite(a), axis=1)
    w = None
    if weights is not None:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        keep &= np.isfinite(w) & (w > 0)
    a = np.maximum(a[keep], 0.0)
    if w is not None:
        w = w[keep]
    if a.shape[0] == 0:
        return Exposure(0.0, 0.0, False, 0)
    y = luminance(a)
    floor = _weighted_percentile(y, w, LIT_PERCENTILE)
    # At and above the floor (ties belong to the lit part: a flat subject is all lit), but
    # never the black of a quarter or more of the subject in full shadow.
    lit = y > floor if floor <= 0 else y >= floor
    if not np.any(lit):            # black but for nothing
        lit = np.ones_like(y, dtype=bool)
    median = _weighted_percentile(y[lit], None if w is None else w[lit], 50.0)
    if not median > 0:
        return Exposure(0.0, 0.0, False, int(a.shape[0]))
    ev = math.log2(KEY / median)
    peak = _weighted_percentile(a.max(axis=1), w, HIGHLIGHT_PERCENTILE)
    top = display_white(tonemap) if white is None else float(white)
    capped = False
    if math.isfinite(top) and peak > 0 and peak * 2.0 ** ev > top:
        ev = math.log2(top / peak)
        capped = True
    ev = math.floor(ev / EV_STEP + 1e-9) * EV_STEP
    ev = float(min(MAX_EXPOSURE, max(-MAX_EXPOSURE, round(ev, 2))))
    return Exposure(ev, median, capped, int(a.shape[0]))


def latlong_exposure(image: np.ndarray, *, tonemap: str = "aces") -> Exposure:
    """:func:`auto_exposure` of a lat-long map (H, W, ≥3) (conventions §3), each pixel
    weighted by its solid angle, without the highlight step (a sun is white in any photograph
    of the sky): what ``prt project``'s previews and contact sheet are shown at."""
    img = np.asarray(image)
    h, w = img.shape[:2]
    rows = np.cos(np.pi * np.arange(h) / h) - np.cos(np.pi * (np.arange(h) + 1) / h)
    weights = np.repeat(rows[:, None], w, axis=1)
    return auto_exposure(img[:, :, :3].reshape(-1, 3), weights.reshape(-1), tonemap=tonemap,
                         white=math.inf)


def image_exposure(image: np.ndarray, subject: np.ndarray | None = None, *,
                   tonemap: str = "aces") -> Exposure:
    """:func:`auto_exposure` of a rendered image (H, W, ≥3) over its ``subject`` pixels.

    subject : (H, W) fraction of each pixel's samples that hit the mesh
    (:attr:`~prt_cli.render.RenderResult.hit_fraction`); pixels at least half covered are the
    subject. None, or no such pixel (the camera missed the mesh): the whole image.
    """
    img = np.asarray(image)
    rgb = img[:, :, :3].reshape(-1, 3)
    if subject is not None:
        mask = np.asarray(subject).reshape(-1) >= 0.5
        if np.any(mask):
            return auto_exposure(rgb[mask], tonemap=tonemap)
    return auto_exposure(rgb, tonemap=tonemap)
