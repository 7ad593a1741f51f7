"""The checked settings of a render: image size and sample limits, exposure, seed, albedo,
turntable extras and the spin axis.

Every check raises :class:`~prt_cli.errors.ParameterError` before anything is traced or
written. The limits that other commands share (exposure, radiance, seed) live in
:mod:`prt_cli.conventions` (conventions §10); the image and turntable limits are render's own.
"""

from __future__ import annotations

import math

import numpy as np

from ..conventions import MAX_EXPOSURE
from ..errors import ParameterError
from ..values import parse_triple

#: Limits of one frame (``check_image_size``). Memory grows with the pixels only (the samples
#: are traced chunk by chunk and not kept): rendering peaks at ~19 B/pixel (the (H, W, 4)
#: float32 image and the chunks in flight) and writing a PNG at ~70 B/pixel (tone-mapping
#: temporaries; measured at 4096², 1 spp), so the 2²⁶-pixel cap (8192², 67 Mpx) needs about
#: 5 GB. The sample cap bounds the time instead: 2³⁰ samples took 130 s on two (shared) cores.
MAX_SIDE = 16384
MAX_PIXELS = 1 << 26
MAX_SAMPLES = 1 << 30
MAX_SPP = 4096
#: --gif and --sheet keep every frame as 8-bit RGBA in memory (4 B/pixel): at most 2²⁸ frame
#: pixels (1 GB), and a contact sheet of at most MAX_PIXELS.
MAX_GIF_PIXELS = 1 << 28
#: GIF frame delays are 16-bit centiseconds and Pillow merges identical frames (a light spun
#: about its own symmetry axis) by adding their delays: 10 000 frames of ≤ 100 ms stay below
#: 65 535 cs even when all are identical.
MAX_GIF_FRAMES = 10000

ALBEDO_MODES = ("auto", "vertex", "texture")


def parse_albedo(text) -> str | tuple:
    """``auto`` | ``vertex`` | ``texture`` | ``R,G,B`` | a single grey value, in [0, 1].

    Returns the mode string or an (r, g, b) tuple (a constant albedo overriding the mesh's).
    """
    if isinstance(text, np.ndarray):
        text = text.tolist()
    if not isinstance(text, (tuple, list)):
        s = str(text).strip().lower()
        if s in ALBEDO_MODES:
            return s
        if parse_triple(s, grey=True) is None:
            raise ParameterError("{albedo} must be auto, vertex, texture, R,G,B or one grey "
                                 "value, got {got!r}", got=text)
        text = s
    vals = parse_triple(text, lo=0.0, hi=1.0, grey=True)
    if vals is None:
        raise ParameterError("{albedo} values must be three numbers in [0, 1], got {got!r}",
                             got=text)
    return vals


def check_image_size(width: int, height: int, spp: int = 1) -> None:
    """Refuse a zero, negative or absurd image size / sample count (``ParameterError``).

    Limits: sides ≤ :data:`MAX_SIDE`, W·H ≤ :data:`MAX_PIXELS` (memory), spp ≤ :data:`MAX_SPP`
    and W·H·spp ≤ :data:`MAX_SAMPLES` (time).
    """
    for name, v in (("width", width), ("height", height)):
        if int(v) != v or v < 1 or v > MAX_SIDE:
            raise ParameterError("{" + name + "} must be a whole number from 1 to {hi}, got {got}",
                                 hi=MAX_SIDE, got=v)
    if int(spp) != spp or spp < 1 or spp > MAX_SPP:
        raise ParameterError("{spp} must be a whole number from 1 to {hi}, got {got}",
                             hi=MAX_SPP, got=spp)
    pixels = int(width) * int(height)
    if pixels > MAX_PIXELS:
        raise ParameterError("{w}x{h} is {mpx:.1f} Mpx, more than the limit of {limit:.1f} Mpx "
                             "(e.g. 8192x8192, ~5 GB of memory); lower {width}/{height}",
                             w=width, h=height, mpx=pixels / 1e6, limit=MAX_PIXELS / 1e6)
    total = pixels * int(spp)
    if total > MAX_SAMPLES:
        raise ParameterError("{w}x{h} at {n} spp is {total:.3g} samples, more than the limit "
                             "of {limit:.3g} per frame; lower the size or {spp}", w=width,
                             h=height, n=spp, total=total, limit=MAX_SAMPLES)


def parse_exposure(text) -> float | str:
    """``--exposure``: ``auto`` (returned as ``"auto"``, :mod:`~prt_cli.render.exposure`) or
    stops checked by :func:`check_exposure`."""
    if isinstance(text, str):
        s = text.strip().lower()
        if s == "auto":
            return "auto"
        try:
            value = float(s)
        except ValueError:
            raise ParameterError("{exposure} must be auto or a number of stops, got {got!r}",
                                 got=text) from None
        return check_exposure(value)
    return check_exposure(text)


def check_exposure(exposure: float) -> float:
    """``--exposure`` in stops, finite and within ±:data:`MAX_EXPOSURE` (``ParameterError``)."""
    ev = float(exposure)
    if not (math.isfinite(ev) and abs(ev) <= MAX_EXPOSURE):
        raise ParameterError("{exposure} must be between -{hi:g} and {hi:g} stops, got {got:g}",
                             hi=MAX_EXPOSURE, got=exposure)
    return ev


def check_seed(seed) -> int:
    """A jitter seed: a whole number ≥ 0 (numpy's SeedSequence takes any size)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError("{seed} must be a whole number ≥ 0, got {got!r}", got=seed)
    return int(seed)


def check_turntable_extras(width: int, height: int, frames: int, *, gif: bool = False,
                           sheet: bool = False) -> None:
    """Refuse a GIF or contact sheet that would not fit in memory (``ParameterError``).

    Both keep every frame as 8-bit RGBA: frames·W·H ≤ :data:`MAX_GIF_PIXELS`; the sheet
    itself (√frames columns) ≤ :data:`MAX_PIXELS`; a GIF has ≤ :data:`MAX_GIF_FRAMES` frames.
    """
    if not (gif or sheet) or frames < 2:
        return
    if gif and frames > MAX_GIF_FRAMES:
        raise ParameterError("{gif} takes at most {hi} frames, got {frames} {got}",
                             hi=MAX_GIF_FRAMES, got=frames)
    total = int(frames) * int(width) * int(height)
    if total > MAX_GIF_PIXELS:
        what = "{gif}/{sheet}" if gif and sheet else "{gif}" if gif else "{sheet}"
        raise ParameterError(what + " keeps all {n} frames of {w}x{h} in memory ({mpx:.0f} "
                             "Mpx), more than the limit of {limit:.0f} Mpx; use fewer {frames} "
                             "or a smaller image", n=frames, w=width, h=height,
                             mpx=total / 1e6, limit=MAX_GIF_PIXELS / 1e6)
    if sheet:
        cols = int(math.ceil(math.sqrt(frames)))
        rows = int(math.ceil(frames / cols))
        px = rows * height * cols * width
        if px > MAX_PIXELS:
            raise ParameterError("{sheet} of {n} frames of {w}x{h} would be {sw}x{sh} "
                                 "({mpx:.0f} Mpx), more than the limit of {limit:.1f} Mpx; use "
                                 "fewer {frames} or a smaller image", n=frames, w=width,
                                 h=height, sw=cols * width, sh=rows * height, mpx=px / 1e6,
                                 limit=MAX_PIXELS / 1e6)


def parse_spin_axis(axis) -> np.ndarray:
    """``"x"``, ``"y"``, ``"z"`` (optionally signed, ``"-y"``) or ``"X,Y,Z"`` / (3,) → unit (3,)."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        name = s.lstrip("+-")
        if name in ("x", "y", "z"):
            v = np.zeros(3)
            v["xyz".index(name)] = sign
            return v
        try:
            axis = [float(x) for x in s.split(",")]
        except ValueError:
            raise ParameterError("{spin_axis} must be x, y, z or X,Y,Z, got {got!r}",
                                 got=axis) from None
    v = np.asarray(axis, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise ParameterError("{spin_axis} must be x, y, z or a non-zero X,Y,Z, got {got!r}",
                             got=axis)
    return v / np.linalg.norm(v)
