"""Block-diagonal (per-band) products of SH rotation matrices with coefficients, and the SH
basis in rows (:func:`prt_cli.sh.sh_rows`, re-exported here for the projection).
"""

from __future__ import annotations

import numpy as np

from ..sh import sh_rows  # noqa: F401  (re-exported: the projection's basis)


def _apply_blocks(blocks: list[np.ndarray], c: np.ndarray) -> np.ndarray:
    """Block-diagonal SH matrix (list of (2l+1)² blocks) times coefficients (n², k)."""
    out = np.empty_like(c)
    for l, blk in enumerate(blocks):
        s = l * l
        out[s:s + 2 * l + 1] = blk @ c[s:s + 2 * l + 1]
    return out
