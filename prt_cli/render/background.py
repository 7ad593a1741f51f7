"""What a sample that misses the mesh sees: the background kinds and their parsing."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from ..values import parse_triple
from .settings import MAX_RADIANCE

#: The SH background evaluates n² basis functions per miss: in blocks of this many directions
#: (256 coefficients × 65 536 × 8 bytes = 134 MB at 16 bands).
SH_BLOCK = 1 << 16

BACKGROUND_KINDS = ("env", "sh", "color", "transparent")


@dataclass(frozen=True)
class Background:
    """What a sample that misses the mesh sees: ``kind`` in :data:`BACKGROUND_KINDS`.

    color : (3,) linear radiance for ``kind == "color"``.
    """

    kind: str
    color: tuple = (0.0, 0.0, 0.0)

    @property
    def transparent(self) -> bool:
        return self.kind == "transparent"


def parse_background(text: str) -> Background:
    """``env``, ``sh``, ``transparent`` or ``color:R,G,B`` (linear, ≥ 0; one value = grey)."""
    s = str(text).strip().lower()
    if s in ("env", "sh", "transparent"):
        return Background(s)
    if s.startswith("color:") or s.startswith("colour:"):
        vals = parse_triple(s.split(":", 1)[1], lo=0.0, hi=MAX_RADIANCE, grey=True)
        if vals is None:
            raise ParameterError(f"--background {text!r}: expected color:R,G,B with three "
                                 f"values from 0 to {MAX_RADIANCE:.0e} (linear radiance)")
        return Background("color", vals)
    raise ParameterError(f"--background must be env, sh, color:R,G,B or transparent, got {text!r}")
