"""Environment-map layouts of conventions §3: the layout objects, their names and aliases, and
detection from an image's size.

Layouts (pixel (i, j) = column i, row j, row 0 at the top; pixel centres at (i+½, j+½)):

- ``latlong``  W:H = 2:1, θ = π v, φ = 2π u, ω = (sin φ sin θ, cos θ, −cos φ sin θ);
- ``angular``  Debevec light probe, square, θ = π r, ω = (−(a/r) sin θ, (b/r) sin θ, cos θ);
- ``vcross``   HDRShop vertical cross 3:4; ``hcross`` horizontal cross 4:3;
- ``faces``    a folder of six square images ``posx negx posy negy posz negz`` (or
  ``px nx py ny pz nz``), read as three.js reads a cube texture.

Every layout is the same world (+y up, front +z), so one probe stored in any layout gives the
same lighting (tested on Debevec's campus probe, angular vs. cross). Each is one
:class:`~.base.Layout` object (:data:`LAYOUT_TYPES`), defined with its geometry in
:mod:`.latlong`, :mod:`.angular` or :mod:`.cube`; a new layout is one more object there and
one more entry here.
"""

from __future__ import annotations

from ..errors import ParameterError
from .angular import ANGULAR
from .base import Layout
from .cube import FACES, HCROSS, VCROSS
from .latlong import LATLONG

#: Layout name → its object, in the order :func:`detect_layout` tries them.
LAYOUT_TYPES: dict[str, Layout] = {t.name: t for t in (LATLONG, ANGULAR, VCROSS, HCROSS, FACES)}
#: Canonical layout names (the ``layout`` parameter).
LAYOUTS = tuple(LAYOUT_TYPES)
#: Human-readable names, for messages and metadata.
LAYOUT_TITLES = {name: t.title for name, t in LAYOUT_TYPES.items()}
_ALIASES = {
    "latlong": "latlong", "lat-long": "latlong", "latlon": "latlong", "equirect": "latlong",
    "equirectangular": "latlong", "angular": "angular", "probe": "angular",
    "angular-map": "angular", "vcross": "vcross", "vertical-cross": "vcross",
    "hcross": "hcross", "horizontal-cross": "hcross", "faces": "faces", "cube": "faces",
    "cubemap": "faces", "cube-faces": "faces",
}


def layout_type(name: str) -> Layout:
    """The :class:`~.base.Layout` object of a canonical layout name (``ValueError`` if none)."""
    try:
        return LAYOUT_TYPES[name]
    except KeyError:
        raise ValueError(f"unknown layout {name!r}; expected one of {', '.join(LAYOUTS)}") from None


def canonical_layout(name: str | None) -> str | None:
    """``None``/"auto" → None; an alias → its canonical name; else ParameterError."""
    if name is None or str(name).lower() == "auto":
        return None
    key = str(name).lower()
    if key not in _ALIASES:
        raise ParameterError("{layout} must be one of auto, {names}, got {got!r}",
                             names=", ".join(LAYOUTS), got=name)
    return _ALIASES[key]


def detect_layout(width: int, height: int) -> str | None:
    """Layout from the aspect ratio, or None if it fits none."""
    for name, t in LAYOUT_TYPES.items():
        if t.fits(width, height):
            return name
    return None
