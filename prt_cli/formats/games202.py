"""The GAMES202 homework-2 text files: ``light.txt`` and ``transport.txt``.

GAMES202's nori code reads cube faces in the plain OpenGL cube-map frame d, which is prt's world
mirrored in x (ω = (−d_x, d_y, d_z)); ``light.txt`` therefore holds the lighting re-expressed in
that frame (a per-coefficient sign, see :func:`mirror_x_signs`), n² lines of ``r g b``.
``transport.txt`` holds the vertex count, then three rows per triangle (one per corner) of n²
numbers, **times π**: GAMES202 projects V·max(0, n·ω) without the 1/π of the diffuse BRDF. The
mesh frame is the same in both, so transport needs no mirror.
"""

from __future__ import annotations

import math

import numpy as np

from .. import sh
from ..atomic import atomic_path
from ..errors import InputError
from ._text import _write_text

# --------------------------------------------------------------------------- exports

def mirror_x_signs(n_bands: int) -> np.ndarray:
    """Per-coefficient signs s with Y_i(−x, y, z) = s_i Y_i(x, y, z), (n²,) float64.

    x → −x maps φ → π − φ: cos mφ gains (−1)^m, sin |m|φ gains (−1)^(|m|+1).
    """
    m = sh.orders(n_bands)
    return np.where(m >= 0, (-1.0) ** np.abs(m), (-1.0) ** (np.abs(m) + 1))


def lighting_to_games202(coeffs: np.ndarray) -> np.ndarray:
    """prt lighting (n², 3) → the GAMES202 (OpenGL cube-map) frame, same units."""
    c = np.asarray(coeffs, dtype=np.float64)
    return c * mirror_x_signs(sh.bands_from_coeffs(c.shape[0]))[:, None]


def transport_to_games202(transport: np.ndarray) -> np.ndarray:
    """prt transport (V, n²[, 3]) → GAMES202's: ×π (no 1/π of the BRDF), same frame."""
    return np.asarray(transport, dtype=np.float64) * math.pi


def write_games202_light(path, coeffs: np.ndarray) -> None:
    """Write GAMES202 ``light.txt``: n² lines ``r g b`` (converted frame)."""
    g = lighting_to_games202(coeffs)
    _write_text(path, "".join(f"{r:.9g} {gr:.9g} {b:.9g}\n" for r, gr, b in g))


def read_games202_light(path) -> np.ndarray:
    """Read a GAMES202 ``light.txt`` back into prt's convention, (n², 3) float64."""
    try:
        g = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"not a GAMES202 light.txt ({exc})", path) from None
    if g.shape[1] != 3:
        raise InputError(f"expected 3 numbers per line, got {g.shape[1]}", path)
    return g * mirror_x_signs(sh.bands_from_coeffs(g.shape[0]))[:, None]


def write_games202_transport(path, transport: np.ndarray, faces: np.ndarray) -> None:
    """Write GAMES202 ``transport.txt``: vertex count, then 3 rows per face (its corners).

    Per-channel transport (V, n², 3) is reduced to its luminance-neutral mean, since the
    GAMES202 format has one transport vector per vertex.
    """
    t = transport_to_games202(transport)
    if t.ndim == 3:
        t = t.mean(axis=2)
    rows = t[np.asarray(faces).reshape(-1)]
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(f"{t.shape[0]}\n")
            np.savetxt(fh, rows, fmt="%.7g", delimiter=" ")

