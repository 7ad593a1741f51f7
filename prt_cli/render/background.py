"""What a sample that misses the mesh sees: the background kinds, their parsing and radiance.

Backgrounds (:func:`parse_background`): ``env`` (the environment map, rotated with the light),
``sh`` (the lighting's own SH reconstruction Σ l_i Y_i(d), all its bands; may ring below zero),
``color:R,G,B`` (linear radiance) and ``transparent`` (alpha 0 off the mesh).

A rotation R of the lighting (conventions §4, L'(ω) = L(R⁻¹ω)) rotates the ``sh`` background
with the coefficients, and the ``env`` background is looked up at R⁻¹d, so surface and
background stay consistent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import sh
from ..errors import ParameterError
from ..values import parse_triple
from ..conventions import MAX_RADIANCE

#: The SH background evaluates n² basis functions per miss, at most this many misses at once
#: (and :func:`prt_cli.sh.reconstruct` cuts them into blocks of at most 32 MB of basis values,
#: so 1,024 coefficients at 32 bands take no more memory than 9).
SH_BLOCK = 1 << 16

BACKGROUND_KINDS = ("env", "sh", "color", "transparent")


@dataclass(frozen=True)
class Background:
    """What a sample that misses the mesh sees: ``kind`` in :data:`BACKGROUND_KINDS`.

    color : (3,) linear radiance for ``kind == "color"``.
    """

    kind: str
    color: tuple = (0.0, 0.0, 0.0)

    @property
    def transparent(self) -> bool:
        return self.kind == "transparent"

    @property
    def needs_directions(self) -> bool:
        """Whether the background depends on the direction of a missing sample (env, sh)."""
        return self.kind in ("env", "sh")


def parse_background(text: str) -> Background:
    """``env``, ``sh``, ``transparent`` or ``color:R,G,B`` (linear, ≥ 0; one value = grey)."""
    s = str(text).strip().lower()
    if s in ("env", "sh", "transparent"):
        return Background(s)
    if s.startswith("color:") or s.startswith("colour:"):
        vals = parse_triple(s.split(":", 1)[1], lo=0.0, hi=MAX_RADIANCE, grey=True)
        if vals is None:
            raise ParameterError("{background} {got!r}: expected color:R,G,B with three "
                                 "values from 0 to {hi:.0e} (linear radiance)", got=text,
                                 hi=MAX_RADIANCE)
        return Background("color", vals)
    raise ParameterError("{background} must be env, sh, color:R,G,B or transparent, got {got!r}",
                         got=text)


def sh_background_bound(rotated: np.ndarray) -> float:
    """An upper bound of |Σ l_i Y_i(d)| over all directions, per channel's maximum.

    rotated : (n², 3) lighting. |Y_l^m| ≤ √((2l+1)/4π), so Σ_i |l_i| · √((2l_i+1)/4π) bounds
    the SH background. Returns a float (Inf or NaN when the sum overflows).
    """
    n = sh.bands_from_coeffs(rotated.shape[0])
    ymax = np.sqrt((2 * sh.degrees(n) + 1) / (4 * math.pi))
    return float(np.max(np.abs(rotated).T @ ymax))


def constant_rows(bg: Background, n: int) -> np.ndarray | None:
    """(n, 4) float32 rows of a direction-independent background (RGB and alpha: 0 when
    transparent, else 1), copied into a chunk with one memcpy; None for ``env`` and ``sh``."""
    if bg.needs_directions:
        return None
    rows = np.empty((n, 4), dtype=np.float32)
    rows[:] = (*bg.color, 0.0 if bg.transparent else 1.0)
    return rows


def background_radiance(bg: Background, dirs: np.ndarray, rotated: np.ndarray, env,
                        R) -> np.ndarray:
    """Radiance (M, 3) float32 seen along missing unit directions ``dirs`` (M, 3).

    rotated : (n², 3) lighting, already rotated (the ``sh`` background). env : the
    :class:`~prt_cli.envmap.EnvMap` (``env``). R : (3, 3) rotation of the lighting or None.
    """
    if bg.kind in ("color", "transparent"):
        return np.broadcast_to(np.asarray(bg.color, np.float32), dirs.shape)
    if bg.kind == "env":
        # L'(d) = L(R⁻¹d); for row vectors R⁻¹d = Rᵀd is d @ R.
        look = dirs if R is None else (dirs.astype(np.float64) @ R)
        return np.asarray(env.lookup(look), dtype=np.float32)[:, :3]
    out = np.empty(dirs.shape, dtype=np.float32)
    for a in range(0, dirs.shape[0], SH_BLOCK):
        out[a:a + SH_BLOCK] = sh.reconstruct(rotated, dirs[a:a + SH_BLOCK])
    return out


def fill_background(samples: np.ndarray, trace, bg: Background, rows: np.ndarray | None,
                    rotated: np.ndarray, env, R) -> None:
    """Write the background into a chunk's sample buffer ``samples`` (n, 4) float32.

    Constant backgrounds copy ``rows`` (:func:`constant_rows`) over every sample (the hits are
    overwritten by the shader afterwards); ``env`` and ``sh`` set alpha 1 and look up the
    misses of ``trace`` (:class:`~prt_cli.render.pixels.Trace`) only.
    """
    if rows is not None:
        np.copyto(samples, rows[:samples.shape[0]])      # memcpy, not a length-4 broadcast
        return
    samples[:, 3] = 1.0
    if trace.miss.size:
        samples[trace.miss, :3] = background_radiance(bg, trace.miss_dirs, rotated, env, R)
