"""Unity ``SphericalHarmonicsL2`` (e.g. ``RenderSettings.ambientProbe``, a light probe) and the
``unity_SHAr … unity_SHC`` shader constants of the built-in pipeline.

Unity's shader (``SHEvalLinearL0L1`` + ``SHEvalLinearL2`` in ``UnityCG.cginc``) evaluates

    x1 = unity_SHA · (n, 1),   x2 = unity_SHB · (n.xyzz * n.yzzx),   x3 = unity_SHC.rgb (x²−y²)

and uses x1 + x2 + x3 as E/π (the surface shader multiplies it by the albedo, nothing else).
A ``SphericalHarmonicsL2`` ``U`` (indexed ``sh[channel, i]``, i in prt's order L00 … L22) is
repacked into the constants without any scale:
``unity_SHA = (U3, U1, U2, U0 − U6)``, ``unity_SHB = (U4, U5, 3 U6, U7)``,
``unity_SHC = (U8 r, U8 g, U8 b, 1)`` — so U is E/π on the sign-free polynomials.

Unity's world is left-handed (+x right, +y up, +z forward); its importers bring a right-handed
+y-up asset in with x negated, so a prt direction (x, y, z) is (−x, y, z) in Unity:
U = prescaled_irradiance(mirror_x(c)) (:mod:`.sh9`).

The file (``.json``)::

    {"format": "prt-unity-sh", "version": 1,
     "coefficients": [27 floats: sh[c, i] at c*9 + i, Unity's storage order],
     "unity_SHAr": [4], "unity_SHAg", "unity_SHAb", "unity_SHBr", "unity_SHBg", "unity_SHBb",
     "unity_SHC": [4], …}

A script sets ``sh[c, i] = coefficients[c * 9 + i]`` on a ``SphericalHarmonicsL2`` (or the
seven vectors on a material). Unity cannot run here: the tests check the file against Unity's
shader formulas written out independently.
"""

from __future__ import annotations

import json

import numpy as np

from ..errors import FormatError
from ._text import json_numbers, load_json, plain, write_text
from .exporter import Exporter, Holds
from .sh9 import BASIS_CONSTANTS, mirror_x, prescaled_irradiance, three_bands

UNITY_FORMAT = "prt-unity-sh"
#: The shader constants, in the order :func:`unity_shader_constants` returns them.
SHADER_CONSTANTS = ("unity_SHAr", "unity_SHAg", "unity_SHAb", "unity_SHBr", "unity_SHBg",
                    "unity_SHBb", "unity_SHC")


def lighting_to_unity(coeffs) -> np.ndarray:
    """prt lighting (9, 3) → Unity ``SphericalHarmonicsL2`` as (3 channels, 9) float64:
    E/π on the sign-free polynomials, in Unity's x-mirrored frame."""
    return prescaled_irradiance(mirror_x(three_bands(coeffs))).T


def unity_to_lighting(u) -> np.ndarray:
    """The inverse of :func:`lighting_to_unity`: (3, 9) → prt's radiance coefficients (9, 3)."""
    from .. import sh

    p = np.asarray(u, dtype=np.float64).T
    factor = BASIS_CONSTANTS * sh.per_coeff(sh.clamped_cosine_factors(3)) / np.pi
    return mirror_x(three_bands(p) / factor[:, None])


def unity_shader_constants(u) -> dict:
    """The seven float4 shader constants of a ``SphericalHarmonicsL2`` ``u`` (3, 9), as
    Unity packs them (see the module docstring): {name: (4,) float64}."""
    u = np.asarray(u, dtype=np.float64)
    out = {}
    for c, ch in enumerate("rgb"):
        out[f"unity_SHA{ch}"] = np.array([u[c, 3], u[c, 1], u[c, 2], u[c, 0] - u[c, 6]])
    for c, ch in enumerate("rgb"):
        out[f"unity_SHB{ch}"] = np.array([u[c, 4], u[c, 5], 3.0 * u[c, 6], u[c, 7]])
    out["unity_SHC"] = np.array([u[0, 8], u[1, 8], u[2, 8], 1.0])
    return {k: out[k] for k in SHADER_CONSTANTS}


def write_unity_sh(path, coeffs, meta: dict | None = None) -> None:
    """Write the Unity JSON of the lighting ``coeffs`` (9, 3)."""
    u = lighting_to_unity(coeffs)
    doc = {"format": UNITY_FORMAT, "version": 1,
           "frame": "Unity (left-handed: prt's x negated, as Unity's importers do)",
           "storage": "SphericalHarmonicsL2 sh[c, i] = coefficients[c * 9 + i]: E/pi on "
                      "(1, y, z, x, xy, yz, 3z^2-1, xz, x^2-y^2)",
           "coefficients": [float(v) for v in u.reshape(-1)]}
    doc.update({k: [float(x) for x in v] for k, v in unity_shader_constants(u).items()})
    for key in ("source", "layout", "window"):
        if meta and key in meta:
            doc[key] = plain(meta[key])
    write_text(path, json.dumps(doc, indent=1) + "\n")


def read_unity_sh(path) -> tuple[np.ndarray, dict]:
    """Read prt's Unity JSON: (prt radiance coefficients (9, 3), the document)."""
    doc = load_json(path)
    if not isinstance(doc, dict) or doc.get("format") != UNITY_FORMAT:
        raise FormatError("not a prt Unity SH file (expected format {f})", path,
                          f=repr(UNITY_FORMAT))
    u = json_numbers(doc.get("coefficients"), (27,), path, member="coefficients",
                     what="27 numbers").reshape(3, 9)
    return unity_to_lighting(u), doc


# --------------------------------------------------------------------------- the exporter

def _write(path, *, lighting):
    write_unity_sh(path, lighting.coeffs, lighting.meta)


def _exporter():
    return Exporter("unity", "lighting", (".json",), _write, Holds(max_bands=3),
                    label="Unity SphericalHarmonicsL2 JSON", writes="a JSON file")
