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
import warnings

import numpy as np

from .. import sh
from ..atomic import atomic_path
from ..errors import FormatError, InputError
from ._text import write_text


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
    write_text(path, "".join(f"{r:.9g} {gr:.9g} {b:.9g}\n" for r, gr, b in g))


def read_games202_light(path) -> np.ndarray:
    """Read a GAMES202 ``light.txt`` back into prt's convention, (n², 3) float64."""
    kind, g, _ = read_games202(path)
    if kind != "light":
        raise FormatError("is a GAMES202 transport.txt, expected a light.txt", path)
    return g * mirror_x_signs(sh.bands_from_coeffs(g.shape[0]))[:, None]


def read_games202(path) -> tuple[str, np.ndarray, int | None]:
    """Read either GAMES202 text file as stored: (``"light"`` or ``"transport"``, values,
    vertex count or None).

    light.txt gives (n², 3) float64 in GAMES202's frame; transport.txt its (3F, n²) rows (×π,
    one per face corner) and the vertex count of its first line. Raises InputError for a
    missing file and FormatError for anything else that is not one of the two: unreadable,
    empty, non-numeric or ragged rows, a coefficient count that is not a square, NaN or Inf.
    """
    not_games202 = "not a GAMES202 light.txt or transport.txt"
    try:
        with open(path, encoding="utf-8") as fh:
            first = fh.readline().split()
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError("not a readable text file ({why})", path,
                          why=exc.__class__.__name__) from None
    is_transport = len(first) == 1  # transport.txt opens with its vertex count
    try:
        # An empty file makes numpy warn ("input contained no data"); it is refused below.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            values = np.loadtxt(path, dtype=np.float64, ndmin=2,
                                skiprows=1 if is_transport else 0)
    except (ValueError, UnicodeDecodeError):
        raise FormatError("{what} (non-numeric or ragged rows)", path, what=not_games202) from None
    if values.size == 0:
        raise FormatError("{what} (no numbers in it)", path, what=not_games202)
    try:
        sh.bands_from_coeffs(values.shape[1] if is_transport else values.shape[0])
    except ValueError:
        raise FormatError("{what} (coefficient count is not a square number)", path,
                          what=not_games202) from None
    if not np.all(np.isfinite(values)):
        raise FormatError("contains NaN or Inf", path)
    if not is_transport and values.shape[1] == 3:
        return "light", values, None
    if is_transport and values.shape[0] % 3 == 0 and first[0].isdigit():
        return "transport", values, int(first[0])
    raise FormatError("{what}", path, what=not_games202)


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

