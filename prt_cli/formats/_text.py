"""Text and JSON helpers shared by the text exports: atomic writes, safe JSON reads, checked
JSON number arrays, and numpy values turned into plain JSON values."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import FormatError, InputError


def write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)


def load_json(path):
    """The JSON document in ``path``; a missing file is an InputError, anything unreadable
    (not UTF-8, not JSON, nested too deep) a one-line FormatError naming the file."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("no such file", p) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise FormatError("not a readable JSON file ({why})", p,
                          why=exc.__class__.__name__) from None


def json_numbers(value, shape: tuple, path, *, member: str, what: str,
                 finite: bool = True) -> np.ndarray:
    """The numbers a JSON document holds in ``member`` as a float64 array, or a FormatError
    naming the file and saying what ``member`` must be (``what``).

    value : the member's JSON value; shape : its nesting, one length per level (None: any
    non-zero length), e.g. (27,) or (9, 3). Booleans are not numbers. An integer beyond
    float64's range becomes ±inf. finite : refuse NaN and ±Inf here (a reader that checks
    other things first passes False and checks them itself).
    """
    def fits(v, dims) -> bool:
        if not dims:
            return isinstance(v, (int, float)) and not isinstance(v, bool)
        return (isinstance(v, list) and (len(v) > 0 if dims[0] is None else len(v) == dims[0])
                and all(fits(x, dims[1:]) for x in v))

    if not fits(value, tuple(shape)):
        raise FormatError("'{member}' must be {what}", path, member=member, what=what)
    a = np.array(_floats(value), dtype=np.float64)
    if finite and not np.all(np.isfinite(a)):
        raise FormatError("'{member}' contains NaN or Inf", path, member=member)
    return a


def _floats(v):
    """Nested lists of JSON numbers as floats; an integer beyond float64's range (JSON sets
    no limit) as ±inf, where numpy would raise OverflowError."""
    if isinstance(v, list):
        return [_floats(x) for x in v]
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


def plain(value):
    """A numpy array or scalar as the list or Python number JSON can hold; others unchanged."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
