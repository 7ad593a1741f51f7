"""Environment-map layouts of CONVENTIONS §3: their names, aliases and detection by size.

Layouts (pixel (i, j) = column i, row j, row 0 at the top; pixel centres at (i+½, j+½)):

- ``latlong``  W:H = 2:1, θ = π v, φ = 2π u, ω = (sin φ sin θ, cos θ, −cos φ sin θ);
- ``angular``  Debevec light probe, square, θ = π r, ω = (−(a/r) sin θ, (b/r) sin θ, cos θ);
- ``vcross``   HDRShop vertical cross 3:4; ``hcross`` horizontal cross 4:3;
- ``faces``    a folder of six square images ``posx negx posy negy posz negz`` (or
  ``px nx py ny pz nz``), read as three.js reads a cube texture.

Every layout is the same world (+y up, front +z), so one probe stored in any layout gives the
same lighting (tested on Debevec's campus probe, angular vs. cross).
"""

from __future__ import annotations

from ..errors import ParameterError

#: Canonical layout names (``--layout``).
LAYOUTS = ("latlong", "angular", "vcross", "hcross", "faces")
#: Human-readable names, for messages and metadata.
LAYOUT_TITLES = {"latlong": "lat-long", "angular": "angular map", "vcross": "vertical cross",
                 "hcross": "horizontal cross", "faces": "cube-face folder"}
_ALIASES = {
    "latlong": "latlong", "lat-long": "latlong", "latlon": "latlong", "equirect": "latlong",
    "equirectangular": "latlong", "angular": "angular", "probe": "angular",
    "angular-map": "angular", "vcross": "vcross", "vertical-cross": "vcross",
    "hcross": "hcross", "horizontal-cross": "hcross", "faces": "faces", "cube": "faces",
    "cubemap": "faces", "cube-faces": "faces",
}


def canonical_layout(name: str | None) -> str | None:
    """``None``/"auto" → None; an alias → its canonical name; else ParameterError."""
    if name is None or str(name).lower() == "auto":
        return None
    key = str(name).lower()
    if key not in _ALIASES:
        raise ParameterError(f"--layout must be one of auto, {', '.join(LAYOUTS)}, got {name!r}")
    return _ALIASES[key]


def detect_layout(width: int, height: int) -> str | None:
    """Layout from the aspect ratio, or None if it fits none."""
    if width == 2 * height:
        return "latlong"
    if width == height:
        return "angular"
    if 4 * width == 3 * height and width % 3 == 0:
        return "vcross"
    if 3 * width == 4 * height and width % 4 == 0:
        return "hcross"
    return None
