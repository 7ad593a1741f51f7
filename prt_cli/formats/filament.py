"""Filament's ``sh.txt``: the pre-scaled irradiance SH that ``cmgen --sh-shader`` (and
``cmgen --deploy``) writes and ``IndirectLight::Builder::irradiance(3, sh)`` takes.

Filament's shader (``Irradiance_SphericalHarmonics`` in its ``light_indirect.fs``) evaluates
``max(Σ_i sh_i · p_i(n), 0)`` on the sign-free polynomials p = (1, y, z, x, xy, yz, 3z²−1, xz,
x²−y²) and uses the result as E/π (the Lambertian 1/π is baked in: "pre-scaled base"). So
sh_i = Â_l K_i c_i / π (:func:`~.sh9.prescaled_irradiance`), with K prt's basis constants
(conventions §2). Filament's world is right-handed with +y up, and cmgen mirrors the cube maps
it makes so that they show that world (read from cmgen's source; Filament cannot run here): the
frame is prt's, no rotation or mirror.

The file: nine lines in cmgen's own layout, which Filament's samples read back with
``sscanf(line, "(%f,%f,%f)")``::

    (  1.079577979213000,   1.079577979213000,   1.079577979213000); // L00, irradiance, pre-scaled base
"""

from __future__ import annotations

import re

import numpy as np

from .. import sh
from ..errors import FormatError, InputError
from ._text import write_text
from .exporter import Exporter, Holds
from .sh9 import BASIS_CONSTANTS, prescaled_irradiance, three_bands

#: One line of a cmgen ``sh.txt``: three numbers in parentheses, then an optional comment.
_LINE = re.compile(r"^\s*\(\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\)\s*;?"
                   r"\s*(//.*)?$")


def lighting_to_filament(coeffs) -> np.ndarray:
    """prt lighting (9, 3) → Filament's pre-scaled irradiance SH (9, 3) float64: E/π on the
    sign-free polynomials, same frame."""
    return prescaled_irradiance(three_bands(coeffs))


def filament_to_lighting(p) -> np.ndarray:
    """The inverse of :func:`lighting_to_filament`, (9, 3) → prt's radiance coefficients."""
    p = three_bands(p)
    factor = BASIS_CONSTANTS * sh.per_coeff(sh.clamped_cosine_factors(3)) / np.pi
    return p / factor[:, None]


def write_filament_sh(path, coeffs) -> None:
    """Write ``sh.txt`` in cmgen's layout (see the module docstring)."""
    p = lighting_to_filament(coeffs)
    lines = []
    for i, (l, m) in enumerate(zip(sh.degrees(3), sh.orders(3))):
        r, g, b = p[i]
        lines.append(f"({r:18.15f}, {g:18.15f}, {b:18.15f}); // L{l}{m}, irradiance, "
                     "pre-scaled base\n")
    write_text(path, "".join(lines))


def is_filament_sh(path) -> bool:
    """Whether ``path``'s first line looks like a cmgen ``sh.txt`` line (``(r, g, b)…``)."""
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.readline().lstrip().startswith("(")
    except (OSError, UnicodeDecodeError):
        return False


def read_filament_sh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a cmgen ``sh.txt``: (prt radiance coefficients (9, 3), the stored values (9, 3)).

    Raises InputError for a missing file, FormatError for anything but nine ``(r, g, b)`` lines
    of finite numbers (cmgen's --sh=N with N ≠ 3 writes N² lines, which Filament's
    ``irradiance(3, …)`` does not take).
    """
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError("not a readable text file ({why})", path,
                          why=exc.__class__.__name__) from None
    rows = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        m = _LINE.match(line)
        if m is None:
            raise FormatError("line {n} is not '(r, g, b); // …' as cmgen writes sh.txt", path,
                              n=n)
        try:
            rows.append([float(m.group(k)) for k in (1, 2, 3)])
        except ValueError:
            raise FormatError("line {n} has a malformed number", path, n=n) from None
    if len(rows) != 9:
        raise FormatError("has {n} coefficient lines; Filament's irradiance SH has 9 (3 bands)",
                          path, n=len(rows))
    p = np.array(rows, dtype=np.float64)
    if not np.all(np.isfinite(p)):
        raise FormatError("contains NaN or Inf", path)
    return filament_to_lighting(p), p


# --------------------------------------------------------------------------- the exporter

def _write(path, *, lighting):
    write_filament_sh(path, lighting.coeffs)


def _exporter():
    return Exporter("filament", "lighting", (".txt",), _write, Holds(max_bands=3),
                    label="Filament sh.txt", writes="a text file", file_name="sh.txt")
