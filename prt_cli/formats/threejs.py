"""three.js ``LightProbe`` JSON: what ``THREE.ObjectLoader`` reads (checked against three r187).

three.js's ``SphericalHarmonics3`` holds the *radiance* SH of the probe, 9 RGB coefficients, on
the basis **without** the Condon–Shortley phase (its ``getAt`` is 0.282095, 0.488603·y, …,
all positive); its ``getIrradianceAt(n)`` applies Â itself and returns the irradiance E(n), and
a ``MeshStandardMaterial`` shades the probe as albedo·E/π. three.js's world is right-handed with
+y up, and a cube texture made of prt's face folder (conventions §3) shows exactly the world prt
projected, so the conversion is one sign per coefficient: k_i = (−1)^m c_i.

A three.js scene that shows an **equirect** image as its background (``equirectUv``: the image
centre at +x) sees the same picture turned a quarter turn compared with prt's lat-long (centre
at +z, conventions §3). ``equirect=True`` rotates the lighting by +90° about +y first (L' (ω) =
L(R⁻¹ω), conventions §4: prt's +z goes to three.js's +x), so the probe lines up with the
background three.js draws from the same image.

The file (``.json``)::

    {"metadata": {"version": 4.7, "type": "Object", "generator": "prt"},
     "object": {"type": "LightProbe", "name": …, "intensity": 1,
                "sh": [27 floats: coefficient-major, r g b interleaved],
                "userData": {"prt": {"format": "prt-threejs-probe", "equirect": …, …}}}}

``userData.prt`` lets :func:`read_threejs_probe` (and ``prt info``) give prt's coefficients back.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import FormatError
from ._text import json_numbers, load_json, plain, write_text
from .exporter import Exporter, Holds
from .sh9 import condon_shortley_signs, three_bands

#: ``userData.prt.format`` of the files prt writes.
THREEJS_FORMAT = "prt-threejs-probe"
#: The Object JSON version three.js r187's ``toJSON`` writes.
OBJECT_JSON_VERSION = 4.7
#: prt lighting → a three.js scene with the same equirect image as background: +90° about +y
#: (prt's lat-long centre +z → three.js's equirectUv centre +x; conventions §4), exactly.
EQUIRECT_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def lighting_to_threejs(coeffs, *, equirect: bool = False) -> np.ndarray:
    """prt lighting (9, 3) → three.js ``SphericalHarmonics3`` coefficients (9, 3) float64.

    k_i = (−1)^m c_i (three.js drops the Condon–Shortley phase); with ``equirect`` the lighting
    is first rotated by :data:`EQUIRECT_ROTATION` (see the module docstring).
    """
    from ..rotation import rotate_coeffs

    c = three_bands(coeffs)
    if equirect:
        c = rotate_coeffs(c, EQUIRECT_ROTATION)
    return c * condon_shortley_signs(3)[:, None]


def threejs_to_lighting(k, *, equirect: bool = False) -> np.ndarray:
    """The inverse of :func:`lighting_to_threejs`: three.js coefficients (9, 3) → prt's."""
    from ..rotation import rotate_coeffs

    c = three_bands(k) * condon_shortley_signs(3)[:, None]
    if equirect:
        c = rotate_coeffs(c, EQUIRECT_ROTATION.T)
    return c


def write_threejs_probe(path, coeffs, meta: dict | None = None, *, equirect: bool = False) -> None:
    """Write the three.js ``LightProbe`` JSON of the lighting ``coeffs`` (9, 3)."""
    k = lighting_to_threejs(coeffs, equirect=equirect)
    m = meta or {}
    prt = {"format": THREEJS_FORMAT, "version": 1, "equirect": bool(equirect),
           "frame": ("three.js scene with the same equirect image as its background (prt's "
                     "lighting turned +90 degrees about +y)" if equirect else
                     "three.js world = prt's (right-handed, +y up; cube textures of prt's "
                     "face folder)"),
           "sh": "radiance SH without the Condon-Shortley phase (three.js SphericalHarmonics3)"}
    for key in ("source", "layout", "window"):
        if key in m:
            prt[key] = plain(m[key])
    doc = {"metadata": {"version": OBJECT_JSON_VERSION, "type": "Object", "generator": "prt"},
           "object": {"type": "LightProbe", "name": "prt light probe", "intensity": 1,
                      "sh": [float(v) for v in k.reshape(-1)], "userData": {"prt": prt}}}
    write_text(path, json.dumps(doc, indent=1) + "\n")


def read_threejs_probe(path) -> tuple[np.ndarray, dict]:
    """Read a three.js LightProbe JSON: (prt coefficients (9, 3) float64, the document).

    Any LightProbe Object JSON reads (three.js's own ``toJSON`` too); without prt's
    ``userData`` its frame is taken as three.js's cube-texture frame. FormatError otherwise.
    """
    doc = load_json(path)
    obj = doc.get("object") if isinstance(doc, dict) else None
    if not isinstance(obj, dict) or obj.get("type") != "LightProbe":
        raise FormatError("not a three.js LightProbe JSON (no object of type LightProbe)", path)
    k = json_numbers(obj.get("sh"), (27,), path, member="sh",
                     what="27 numbers (9 RGB coefficients)").reshape(9, 3)
    prt = ((obj.get("userData") or {}).get("prt") or {}) if isinstance(obj.get("userData"), dict) else {}
    intensity = obj.get("intensity", 1)
    if not isinstance(intensity, (int, float)) or not math.isfinite(intensity):
        raise FormatError("'intensity' must be a number", path)
    return threejs_to_lighting(k * intensity, equirect=bool(prt.get("equirect"))), doc


def _write(path, *, lighting, equirect: bool = False):
    write_threejs_probe(path, lighting.coeffs, lighting.meta, equirect=equirect)


def _summary(*, lighting, equirect: bool = False):
    return ("three.js LightProbe (lined up with a three.js equirect background)" if equirect
            else "three.js LightProbe")


def _exporter():
    return Exporter("threejs", "lighting", (".json",), _write, Holds(max_bands=3),
                    label="three.js LightProbe JSON", writes="a JSON file",
                    summary=_summary, options=("equirect",))
