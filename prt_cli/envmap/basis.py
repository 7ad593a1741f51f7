"""The SH basis laid out for projection: every function as one contiguous row of values, and
block-diagonal (per-band) products of SH matrices with coefficients.
"""

from __future__ import annotations

import math

import numpy as np

def sh_rows(x: np.ndarray, y: np.ndarray, z: np.ndarray, n_bands: int) -> np.ndarray:
    """All real SH of ``n_bands`` bands at unit directions x, y, z (any shape S, e.g. (M,)),
    as rows: (n², *S) float64.

    Same functions as :func:`prt_cli.sh.eval_sh` (tested equal to 1e-14), laid out so that each
    basis function is one contiguous row: the projection needs (basis @ pixels) and the row
    layout avoids the strided column writes that dominate ``eval_sh``. Uses the same
    normalised Legendre recurrence on z and (Re, Im)(x + iy)^m for the azimuthal part.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    shape = x.shape
    n = int(n_bands)
    out = np.empty((n * n,) + shape)
    c = np.full(shape, math.sqrt(2.0))  # √2 Re (x+iy)^m
    s = np.zeros(shape)                 # √2 Im (x+iy)^m
    t = np.empty(shape)
    q0 = np.empty(shape)
    q1 = np.empty(shape)
    q2 = np.empty(shape)
    diag = 1.0 / math.sqrt(4.0 * math.pi)
    for m in range(n):
        if m > 0:
            diag *= -math.sqrt((2.0 * m + 1.0) / (2.0 * m))
            c, s = c * x - s * y, c * y + s * x
            np.multiply(c, diag, out=out[m * (m + 1) + m])
            np.multiply(s, diag, out=out[m * (m + 1) - m])
        else:
            out[0] = diag
        if m + 1 >= n:
            break
        q1.fill(diag)
        np.multiply(z, math.sqrt(2.0 * m + 3.0) * diag, out=q0)
        l = m + 1
        while True:
            i = l * (l + 1)
            if m == 0:
                out[i] = q0
            else:
                np.multiply(q0, c, out=out[i + m])
                np.multiply(q0, s, out=out[i - m])
            l += 1
            if l >= n:
                break
            a = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
            b = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
            np.multiply(q1, -a * b, out=q2)
            np.multiply(z, q0, out=t)
            t *= a
            q2 += t
            q1, q0, q2 = q0, q2, q1
    return out


def _apply_blocks(blocks: list[np.ndarray], c: np.ndarray) -> np.ndarray:
    """Block-diagonal SH matrix (list of (2l+1)² blocks) times coefficients (n², k)."""
    out = np.empty_like(c)
    for l, blk in enumerate(blocks):
        s = l * l
        out[s:s + 2 * l + 1] = blk @ c[s:s + 2 * l + 1]
    return out
