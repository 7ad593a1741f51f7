"""The lighting file (``format = "prt-lighting"``): :class:`Lighting`, save and load."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import sh
from ..errors import FormatError
from .npz import FORMAT_VERSION, _check_format, _check_storable, _from_array, read_npz, save_npz

LIGHTING_FORMAT = "prt-lighting"


# --------------------------------------------------------------------------- lighting

@dataclass
class Lighting:
    """SH lighting: ``coeffs`` (n², 3) float64 (stored as float32) and provenance ``meta``."""

    coeffs: np.ndarray
    meta: dict = field(default_factory=dict)
    path: str | None = None

    @property
    def bands(self) -> int:
        return sh.bands_from_coeffs(self.coeffs.shape[0])


def save_lighting(path, coeffs: np.ndarray, meta: dict | None = None) -> None:
    """Write a lighting file. ``coeffs`` : (n², 3) (a (n²,) grey vector is broadcast to RGB)."""
    c = np.asarray(coeffs, dtype=np.float64)
    if c.ndim == 1:
        c = np.repeat(c[:, None], 3, axis=1)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"coeffs must be (n², 3), got {c.shape}")
    bands = sh.bands_from_coeffs(c.shape[0])
    _check_storable(c, "coeffs", path)
    m = dict(meta or {})
    m.update(format=LIGHTING_FORMAT, version=FORMAT_VERSION, bands=bands,
             convention="real orthonormal SH, Condon-Shortley phase, i=l(l+1)+m, +y up, front +z")
    save_npz(path, {"coeffs": c.astype(np.float32)}, m)


def load_lighting(path) -> Lighting:
    """Read and validate a lighting file."""
    data = read_npz(path)
    _check_format(data, LIGHTING_FORMAT, path)
    if "coeffs" not in data:
        raise FormatError("has no 'coeffs' array", path)
    c = data.pop("coeffs")
    if c.ndim != 2 or c.shape[1] != 3 or c.dtype.kind != "f":
        raise FormatError(f"'coeffs' must be a float (n², 3) array, got {c.dtype} {c.shape}", path)
    try:
        bands = sh.bands_from_coeffs(c.shape[0])
    except ValueError:
        raise FormatError(f"'coeffs' has {c.shape[0]} rows, not a square number", path) from None
    if "bands" in data and int(data["bands"]) != bands:
        raise FormatError(f"'bands' = {int(data['bands'])} disagrees with {c.shape[0]} coefficients",
                          path)
    if not np.all(np.isfinite(c)):
        raise FormatError("'coeffs' contains NaN or Inf", path)
    meta = {k: _from_array(v) for k, v in data.items()}
    return Lighting(c.astype(np.float64), meta, str(path))

