"""Text and JSON helpers shared by the text exports: atomic writes, safe JSON reads, and
numpy values turned into plain JSON values."""

from __future__ import annotations

import json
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


def plain(value):
    """A numpy array or scalar as the list or Python number JSON can hold; others unchanged."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
