"""The transport file (``format = "prt-transport"``): :class:`Transport`, save and load."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import sh
from ..errors import FormatError
from .npz import FORMAT_VERSION, _check_format, _check_storable, _from_array, read_npz, save_npz

TRANSPORT_FORMAT = "prt-transport"


# --------------------------------------------------------------------------- transport

@dataclass
class Transport:
    """Per-vertex transport: ``transport`` (V, n²) or (V, n², 3) float32, and ``meta``."""

    transport: np.ndarray
    meta: dict = field(default_factory=dict)
    path: str | None = None

    @property
    def bands(self) -> int:
        return sh.bands_from_coeffs(self.transport.shape[1])

    @property
    def n_vertices(self) -> int:
        return self.transport.shape[0]

    @property
    def per_channel(self) -> bool:
        return self.transport.ndim == 3

    @property
    def kind(self) -> str:
        """What the array is (conventions §5): ``diffuse`` (V, n²) or ``diffuse-rgb``
        (V, n², 3). Version-2 files store it; a version-1 file's kind follows from its shape,
        the only kinds version 1 could hold."""
        stored = self.meta.get("kind")
        if stored:
            return str(stored)
        return "diffuse-rgb" if self.transport.ndim == 3 else "diffuse"

    @property
    def fingerprint(self) -> str:
        return str(self.meta.get("fingerprint", ""))


def save_transport(path, transport: np.ndarray, meta: dict) -> None:
    """Write a transport file. ``meta`` should carry n_vertices, fingerprint, mode, …"""
    t = np.asarray(transport)
    if t.ndim not in (2, 3) or (t.ndim == 3 and t.shape[2] != 3):
        raise ValueError(f"transport must be (V, n²) or (V, n², 3), got {t.shape}")
    bands = sh.bands_from_coeffs(t.shape[1])
    _check_storable(t, "transport", path)
    m = dict(meta)
    m.update(format=TRANSPORT_FORMAT, version=FORMAT_VERSION, bands=bands,
             n_vertices=t.shape[0], per_channel=t.ndim == 3)
    save_npz(path, {"transport": t.astype(np.float32)}, m)


def load_transport(path) -> Transport:
    """Read and validate a transport file."""
    data = read_npz(path)
    _check_format(data, TRANSPORT_FORMAT, path)
    if "transport" not in data:
        raise FormatError("has no 'transport' array", path)
    t = data.pop("transport")
    if t.dtype.kind != "f" or t.ndim not in (2, 3) or (t.ndim == 3 and t.shape[2] != 3):
        raise FormatError(f"'transport' must be float (V, n²) or (V, n², 3), got {t.dtype} {t.shape}",
                          path)
    try:
        bands = sh.bands_from_coeffs(t.shape[1])
    except ValueError:
        raise FormatError(f"'transport' has {t.shape[1]} columns, not a square number", path) from None
    if "bands" in data and int(data["bands"]) != bands:
        raise FormatError(f"'bands' = {int(data['bands'])} disagrees with {t.shape[1]} columns", path)
    if "n_vertices" in data and int(data["n_vertices"]) != t.shape[0]:
        raise FormatError("'n_vertices' disagrees with the transport array", path)
    fp = data.get("fingerprint")
    if fp is None or fp.ndim != 0 or fp.dtype.kind != "U" or not str(fp):
        # Without it a transport could be applied to the wrong mesh in silence.
        raise FormatError("has no mesh 'fingerprint'; bake it again with prt bake", path)
    if not np.all(np.isfinite(t)):
        raise FormatError("'transport' contains NaN or Inf", path)
    meta = {k: _from_array(v) for k, v in data.items()}
    return Transport(t, meta, str(path))

