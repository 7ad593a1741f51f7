"""The lighting as JSON in prt's own convention (a text export that holds SH only).

``{"format": "prt-lighting", "version", "bands", "convention", "coeffs": [[r, g, b], …], …}``
with ``coeffs`` exactly as in the ``.npz`` lighting file (conventions §5), the same
``convention`` wording (:data:`prt_cli.conventions.LIGHTING_CONVENTION`), and the provenance
fields beside them. JSON holds no lights: a lighting with lights reaches it through the
exporter registry, which gives it the SH of the whole map (conventions §7).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import sh
from ..conventions import LIGHTING_CONVENTION
from ..errors import FormatError
from ._text import json_numbers, load_json, plain, write_text
from .lighting import LIGHTING_FORMAT
from .npz import FORMAT_VERSION


def write_lighting_json(path, coeffs: np.ndarray, meta: dict | None = None) -> None:
    """Write the lighting as JSON in prt's own convention.

    coeffs : (n², 3) SH lighting. meta : provenance fields, written beside them (a field that
    would replace one of the format's own is left out).
    """
    c = np.asarray(coeffs, dtype=np.float64)
    doc = {
        "format": LIGHTING_FORMAT, "version": FORMAT_VERSION,
        "bands": sh.bands_from_coeffs(c.shape[0]),
        "convention": LIGHTING_CONVENTION,
        "coeffs": [[float(v) for v in row] for row in c],
    }
    for k, v in (meta or {}).items():
        if k in doc:
            continue
        doc[k] = plain(v)
    write_text(path, json.dumps(doc, indent=1) + "\n")


def read_lighting_json(path) -> tuple[np.ndarray, dict]:
    """Read a prt lighting JSON: (coeffs (n², 3) float64, the whole document).

    Raises InputError for a missing file and FormatError (naming the file) for anything that is
    not prt's lighting JSON: unreadable JSON, another format, coefficients that are not n² rows
    of three finite numbers.
    """
    p = Path(path)
    doc = load_json(p)
    if not isinstance(doc, dict) or doc.get("format") != LIGHTING_FORMAT or "coeffs" not in doc:
        raise FormatError("not a prt lighting JSON file (expected format {expected})", p,
                          expected=repr(LIGHTING_FORMAT))
    # NaN and Inf are refused below, after the shape's own checks.
    c = json_numbers(doc["coeffs"], (None, 3), p, member="coeffs",
                     what="a list of n² rows of 3 numbers", finite=False)
    try:
        bands = sh.bands_from_coeffs(c.shape[0])
    except ValueError:
        raise FormatError("'coeffs' has {n} rows, not a square number", p, n=c.shape[0]) from None
    if "bands" in doc and doc["bands"] != bands:
        raise FormatError("'bands' = {stored} disagrees with {n} coefficients", p,
                          stored=repr(doc["bands"]), n=c.shape[0])
    if not np.all(np.isfinite(c)):
        raise FormatError("'coeffs' contains NaN or Inf", p)
    return c, doc
