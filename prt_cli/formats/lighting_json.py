"""The lighting as JSON in prt's own convention (a text export)."""

from __future__ import annotations

import json

import numpy as np

from .. import sh
from ._text import _write_text
from .lighting import LIGHTING_FORMAT
from .npz import FORMAT_VERSION


def write_lighting_json(path, coeffs: np.ndarray, meta: dict | None = None) -> None:
    """Write the lighting as JSON in prt's own convention."""
    c = np.asarray(coeffs, dtype=np.float64)
    doc = {
        "format": LIGHTING_FORMAT, "version": FORMAT_VERSION,
        "bands": sh.bands_from_coeffs(c.shape[0]),
        "convention": "real orthonormal SH with Condon-Shortley phase, index l(l+1)+m; "
                      "world +y up, front +z; coeffs[i] = integral of L * Y_i over the sphere",
        "coeffs": [[float(v) for v in row] for row in c],
    }
    for k, v in (meta or {}).items():
        if k in doc:
            continue
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        doc[k] = v
    _write_text(path, json.dumps(doc, indent=1) + "\n")
