"""What ``prt info`` shows: a description of any file prt writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import sh
from ..errors import FormatError, InputError
from .lighting import LIGHTING_FORMAT
from .npz import read_npz

# --------------------------------------------------------------------------- info

def describe(path) -> tuple[str, list[tuple[str, str]]]:
    """Describe any file prt writes, for ``prt info``: (kind, [(key, value text), …]).

    kind is the ``format`` entry of a prt ``.npz`` (``"prt-lighting"``, ``"prt-transport"``),
    ``"npz"`` for a foreign ``.npz`` (its arrays are still listed), ``"prt-lighting-json"``,
    ``"games202-light"`` or ``"games202-transport"``. Anything else raises FormatError.
    """
    p = Path(path)
    if p.suffix.lower() == ".json":
        return _describe_json(p)
    if p.suffix.lower() == ".txt":
        return _describe_games202(p)
    data = read_npz(path)
    rows = []
    for k in sorted(data, key=lambda k: (data[k].ndim == 0, k)):
        rows.append((k, _describe_array(data[k])))
    fmt = data.get("format")
    kind = str(fmt) if fmt is not None and fmt.ndim == 0 and fmt.dtype.kind == "U" else "npz"
    return kind, rows


def _describe_array(a: np.ndarray) -> str:
    if a.ndim == 0:
        v = a.item()
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    if a.size <= 9:
        return np.array2string(a, precision=6, separator=", ").replace("\n", "")
    text = f"{a.dtype} {tuple(a.shape)}"
    if a.dtype.kind in "fiu" and a.size:
        finite = np.isfinite(a) if a.dtype.kind == "f" else np.ones(a.shape, bool)
        if finite.any():
            text += f", range [{a[finite].min():.6g}, {a[finite].max():.6g}]"
        if not finite.all():
            text += f", {int((~finite).sum())} NaN/Inf values"
    return text


def _describe_json(p: Path) -> tuple[str, list[tuple[str, str]]]:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no such file", p) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"not a readable JSON file ({exc.__class__.__name__})", p) from None
    if not isinstance(doc, dict) or doc.get("format") != LIGHTING_FORMAT or "coeffs" not in doc:
        raise FormatError(f"not a prt lighting JSON file (expected format {LIGHTING_FORMAT!r})", p)
    rows = [("coeffs", _describe_array(np.asarray(doc["coeffs"], dtype=np.float64)))]
    rows += [(k, _describe_array(np.asarray(v))) for k, v in sorted(doc.items()) if k != "coeffs"]
    return "prt-lighting-json", rows


def _describe_games202(p: Path) -> tuple[str, list[tuple[str, str]]]:
    not_games202 = "not a GAMES202 light.txt or transport.txt"
    try:
        with open(p, encoding="utf-8") as fh:
            first = fh.readline().split()
    except FileNotFoundError:
        raise InputError("no such file", p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FormatError(f"not a readable text file ({exc.__class__.__name__})", p) from None
    is_transport = len(first) == 1  # transport.txt opens with its vertex count
    try:
        values = np.loadtxt(p, dtype=np.float64, ndmin=2, skiprows=1 if is_transport else 0)
    except (ValueError, UnicodeDecodeError):
        raise FormatError(f"{not_games202} (non-numeric or ragged rows)", p) from None
    try:
        bands = sh.bands_from_coeffs(values.shape[1] if is_transport else values.shape[0])
    except ValueError:
        raise FormatError(f"{not_games202} (coefficient count is not a square number)", p) from None
    if not is_transport and values.shape[1] == 3:
        return "games202-light", [("format", "GAMES202 light.txt (OpenGL cube-map frame)"),
                                  ("coeffs", _describe_array(values)), ("bands", str(bands))]
    if is_transport and values.shape[0] % 3 == 0 and values.size:
        return "games202-transport", [
            ("format", "GAMES202 transport.txt (x pi, per face corner)"),
            ("n_vertices", first[0]), ("n_faces", str(values.shape[0] // 3)),
            ("bands", str(bands)), ("transport", _describe_array(values))]
    raise FormatError(not_games202, p)

