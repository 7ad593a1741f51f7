"""The sidecar container: reproducible, safely read ``.npz`` archives and their format checks."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import FormatError, InputError, OutputError

FORMAT_VERSION = 1


# --------------------------------------------------------------------------- low level

def _to_array(key: str, value) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, (bool, np.bool_)):
        return np.array(bool(value))
    if isinstance(value, (int, np.integer)):
        return np.array(int(value), dtype=np.int64)
    if isinstance(value, (float, np.floating)):
        return np.array(float(value), dtype=np.float64)
    if isinstance(value, str):
        return np.array(value)
    if value is None:
        return np.array("")
    if isinstance(value, (list, tuple)):
        return np.asarray(value)
    raise TypeError(f"metadata {key!r}: unsupported type {type(value).__name__}")


def _from_array(a: np.ndarray):
    if a.ndim == 0:
        return a.item()
    return a


def save_npz(path: str | os.PathLike, arrays: dict, meta: dict) -> None:
    """Write arrays + metadata atomically as an uncompressed ``.npz``."""
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in meta.items():
        if k in payload:
            raise ValueError(f"metadata key {k!r} collides with an array")
        payload[k] = _to_array(k, v)
    for k, v in payload.items():
        if v.dtype == object:
            raise TypeError(f"{k!r}: object arrays are not allowed")
    with atomic_path(path) as tmp:
        _write_npz_reproducibly(tmp, payload)


#: Zip entries carry this timestamp (the zip epoch) instead of the wall clock, so the same
#: arrays always give the same bytes (make-friendly, content-hashable).
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _write_npz_reproducibly(path: str, payload: dict) -> None:
    """Same layout as ``np.savez`` (uncompressed ``NAME.npy`` members), fixed timestamps."""
    import io

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, arr in payload.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arr), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())


def read_npz(path: str | os.PathLike) -> dict:
    """Load every array of an ``.npz`` with ``allow_pickle=False``; one-line errors."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", path)
    if p.is_dir():
        raise InputError("is a directory, expected a .npz file", path)
    if not zipfile.is_zipfile(p):
        # np.load would fall back to unpickling a non-zip file: refuse before that.
        raise FormatError("not a readable .npz file (not a zip archive)", path)
    try:
        with np.load(p, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise FormatError("contains pickled objects; prt never loads those", path) from None
        raise FormatError(f"not a readable .npz file ({exc})", path) from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise FormatError(f"not a readable .npz file ({exc.__class__.__name__})", path) from None


def _check_format(data: dict, expected: str, path) -> None:
    fmt = data.get("format")
    if fmt is None or fmt.ndim != 0 or fmt.dtype.kind != "U":
        raise FormatError(f"not a prt file (no 'format' entry); expected {expected}", path)
    if str(fmt) != expected:
        raise FormatError(f"is a {str(fmt)!r} file, expected {expected!r}", path)
    version = data.get("version")
    if version is None or int(version) < 1:
        raise FormatError("has no valid 'version' entry", path)
    if int(version) > FORMAT_VERSION:
        raise FormatError(
            f"format version {int(version)} is newer than this prt understands ({FORMAT_VERSION})",
            path)


#: Largest magnitude a float32 file can hold.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _check_storable(a: np.ndarray, name: str, path) -> None:
    """Refuse to write NaN/Inf or values that would overflow the file's float32."""
    a = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise OutputError(f"refusing to write: '{name}' contains NaN or Inf", path)
    if a.size and np.abs(a).max() > _FLOAT32_MAX:
        raise OutputError(f"refusing to write: '{name}' overflows float32 (|value| up to "
                          f"{np.abs(a).max():.3g})", path)

