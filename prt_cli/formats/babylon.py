"""Babylon.js ``SphericalHarmonics`` and ``SphericalPolynomial`` (checked against
``@babylonjs/core`` 9.37 under node).

Babylon's lighting pipeline (``CubeMapToSphericalPolynomialTools``, the glTF
``EXT_lights_image_based`` loader) keeps the SH of the *Lambertian radiance* E/π,
H = Â·c/π in its own frame, and stores them as a ``SphericalPolynomial`` made by
``SphericalPolynomial.FromHarmonics(H)``; its PBR material (``useSphericalHarmonics``, the
default) evaluates ``polynomial.preScaledHarmonics`` — ``FromPolynomial`` undoes
``FromHarmonics`` — as E/π on Babylon's basis (the same constants and signs as prt's).
Babylon's world is left-handed and reads cube faces the OpenGL way (its face table: posx is
+x), which is prt's world with x negated: H = Â·mirror_x(c)/π.

The polynomial is written as ``FromHarmonics`` makes it, with exact constants (Babylon's own
``FromHarmonics`` has 0.886277 for π·Y00 = 0.886227: its DC is 5.6e-5 high). Evaluating the
polynomial directly (Babylon's shader path with ``useSphericalHarmonics = false``) is **not**
E/π: ``FromHarmonics`` convolves with the cosine lobe again, so bands 1 and 2 come out ×2/3
and ×1/4 — a Babylon property, shown in docs/interop.md.

The file (``.json``)::

    {"format": "prt-babylon-sh", "version": 1,
     "harmonics": [[r, g, b] × 9],        # SphericalHarmonics.FromArray: l00, l1_1, … l22
     "irradiance": {"x": [r, g, b], "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"}, …}

``irradiance`` is the ``irradiance`` member of a Babylon ``.env`` manifest (what
``UploadEnvSpherical`` turns into ``texture.sphericalPolynomial``).
"""

from __future__ import annotations

import json
import math

import numpy as np

from .. import sh
from ..errors import FormatError
from ._text import json_numbers, load_json, plain, write_text
from .exporter import Exporter, Holds
from .sh9 import BASIS_CONSTANTS, irradiance, mirror_x, three_bands

BABYLON_FORMAT = "prt-babylon-sh"
#: Babylon's names of the nine harmonics, in prt's order.
HARMONICS = ("l00", "l1_1", "l10", "l11", "l2_2", "l2_1", "l20", "l21", "l22")
#: The SphericalPolynomial members, in the order of ``SphericalPolynomial.FromArray``.
POLYNOMIAL = ("x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy")


def lighting_to_babylon(coeffs) -> np.ndarray:
    """prt lighting (9, 3) → Babylon ``SphericalHarmonics`` (9, 3) float64: the SH of E/π in
    Babylon's frame, H = Â·mirror_x(c)/π."""
    return irradiance(mirror_x(three_bands(coeffs))) / math.pi


def babylon_to_lighting(h) -> np.ndarray:
    """The inverse of :func:`lighting_to_babylon`: (9, 3) → prt's radiance coefficients."""
    a = sh.per_coeff(sh.clamped_cosine_factors(3))
    return mirror_x(three_bands(h) * math.pi / a[:, None])


def _factors() -> np.ndarray:
    """Â_l K_i / π per coefficient: what ``FromHarmonics`` multiplies each harmonic by."""
    return sh.per_coeff(sh.clamped_cosine_factors(3)) * BASIS_CONSTANTS / math.pi


def harmonics_to_polynomial(h) -> dict:
    """``SphericalPolynomial.FromHarmonics(h)`` with exact constants: {member: (3,) float64}."""
    f = _factors()[:, None] * three_bands(h)
    dc = f[0]
    return {"x": f[3], "y": f[1], "z": f[2],
            "xx": dc - f[6] + f[8], "yy": dc - f[6] - f[8], "zz": dc + 2.0 * f[6],
            "yz": f[5], "zx": f[7], "xy": f[4]}


def polynomial_to_harmonics(p: dict) -> np.ndarray:
    """The inverse of :func:`harmonics_to_polynomial` (``FromPolynomial`` without its ×π
    pre-scale), (9, 3) float64."""
    g = {k: np.asarray(p[k], dtype=np.float64) for k in POLYNOMIAL}
    mean = (g["xx"] + g["yy"] + g["zz"]) / 3.0
    f = np.stack([mean, g["y"], g["z"], g["x"], g["xy"], g["yz"], (g["zz"] - mean) / 2.0,
                  g["zx"], (g["xx"] - g["yy"]) / 2.0])
    return f / _factors()[:, None]


def write_babylon_sh(path, coeffs, meta: dict | None = None) -> None:
    """Write the Babylon JSON of the lighting ``coeffs`` (9, 3)."""
    h = lighting_to_babylon(coeffs)
    poly = harmonics_to_polynomial(h)
    doc = {"format": BABYLON_FORMAT, "version": 1,
           "frame": "Babylon (left-handed: prt's x negated; cube faces read the OpenGL way)",
           "harmonics": [[float(v) for v in row] for row in h],
           "irradiance": {k: [float(v) for v in poly[k]] for k in POLYNOMIAL}}
    for key in ("source", "layout", "window"):
        if meta and key in meta:
            doc[key] = plain(meta[key])
    write_text(path, json.dumps(doc, indent=1) + "\n")


def read_babylon_sh(path) -> tuple[np.ndarray, dict]:
    """Read prt's Babylon JSON: (prt radiance coefficients (9, 3), the document)."""
    doc = load_json(path)
    if not isinstance(doc, dict) or doc.get("format") != BABYLON_FORMAT:
        raise FormatError("not a prt Babylon SH file (expected format {f})", path,
                          f=repr(BABYLON_FORMAT))
    h = json_numbers(doc.get("harmonics"), (9, 3), path, member="harmonics",
                     what="9 rows of 3 numbers")
    return babylon_to_lighting(h), doc


# --------------------------------------------------------------------------- the exporter

def _write(path, *, lighting):
    write_babylon_sh(path, lighting.coeffs, lighting.meta)


def _exporter():
    return Exporter("babylon", "lighting", (".json",), _write, Holds(max_bands=3),
                    label="Babylon SphericalHarmonics JSON", writes="a JSON file")
