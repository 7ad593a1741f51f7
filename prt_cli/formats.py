"""The versioned ``.npz`` sidecar files (CONVENTIONS §5) and the text exports.

Lighting file (``format = "prt-lighting"``)
    ``coeffs`` (n², 3) float32: l_i = ∫ L(ω) Y_i(ω) dω per colour channel (W·sr⁻¹·m⁻² · sr,
    i.e. radiance integrated against a unit-norm basis function); ``bands`` int; provenance.

Transport file (``format = "prt-transport"``)
    ``transport`` (V, n²) or (V, n², 3) float32, dimensionless: exit radiance at vertex v is
    ``albedo(v) · Σ_i coeffs[i] · transport[v, i]``; ``bands``, ``mode``, ``samples``,
    ``bounces``, ``seed``, ``epsilon``, ``n_vertices``, ``n_faces``, ``fingerprint``, ``albedo``, …

Every metadata value is a top-level 0-d (or small 1-d) array, so the files are plain
``numpy.load(path, allow_pickle=False)`` data with no pickled objects; prt itself always loads
with ``allow_pickle=False`` and refuses foreign or newer files with a one-line error.

Exports (converted here only, by explicit tested functions — CONVENTIONS §2):

- ``json``: ``{"format", "version", "bands", "convention", "coeffs": [[r, g, b], …], …}``
  in prt's own convention.
- ``games202``: the GAMES202 homework-2 text files. GAMES202's nori code reads cube faces in the
  plain OpenGL cube-map frame d, which is prt's world mirrored in x (ω = (−d_x, d_y, d_z));
  ``light.txt`` therefore holds the lighting re-expressed in that frame (a per-coefficient sign,
  see :func:`mirror_x_signs`), n² lines of ``r g b``. ``transport.txt`` holds the vertex count,
  then three rows per triangle (one per corner) of n² numbers, **times π**: GAMES202 projects
  V·max(0, n·ω) without the 1/π of the diffuse BRDF. The mesh frame is the same in both, so
  transport needs no mirror.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import sh
from .atomic import atomic_path
from .errors import FormatError, InputError, OutputError

LIGHTING_FORMAT = "prt-lighting"
TRANSPORT_FORMAT = "prt-transport"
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


def mesh_fingerprint(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A short hash of positions (as float32) and faces (as int64): refuses mismatched meshes.

    ``vertices`` (V, 3), ``faces`` (F, 3). Returns 16 hex digits.
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f4").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()[:16]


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


# --------------------------------------------------------------------------- exports

def mirror_x_signs(n_bands: int) -> np.ndarray:
    """Per-coefficient signs s with Y_i(−x, y, z) = s_i Y_i(x, y, z), (n²,) float64.

    x → −x maps φ → π − φ: cos mφ gains (−1)^m, sin |m|φ gains (−1)^(|m|+1).
    """
    m = sh.orders(n_bands)
    return np.where(m >= 0, (-1.0) ** np.abs(m), (-1.0) ** (np.abs(m) + 1))


def lighting_to_games202(coeffs: np.ndarray) -> np.ndarray:
    """prt lighting (n², 3) → the GAMES202 (OpenGL cube-map) frame, same units."""
    c = np.asarray(coeffs, dtype=np.float64)
    return c * mirror_x_signs(sh.bands_from_coeffs(c.shape[0]))[:, None]


def transport_to_games202(transport: np.ndarray) -> np.ndarray:
    """prt transport (V, n²[, 3]) → GAMES202's: ×π (no 1/π of the BRDF), same frame."""
    return np.asarray(transport, dtype=np.float64) * math.pi


def _write_text(path, text: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)


def write_games202_light(path, coeffs: np.ndarray) -> None:
    """Write GAMES202 ``light.txt``: n² lines ``r g b`` (converted frame)."""
    g = lighting_to_games202(coeffs)
    _write_text(path, "".join(f"{r:.9g} {gr:.9g} {b:.9g}\n" for r, gr, b in g))


def read_games202_light(path) -> np.ndarray:
    """Read a GAMES202 ``light.txt`` back into prt's convention, (n², 3) float64."""
    try:
        g = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"not a GAMES202 light.txt ({exc})", path) from None
    if g.shape[1] != 3:
        raise InputError(f"expected 3 numbers per line, got {g.shape[1]}", path)
    return g * mirror_x_signs(sh.bands_from_coeffs(g.shape[0]))[:, None]


def write_games202_transport(path, transport: np.ndarray, faces: np.ndarray) -> None:
    """Write GAMES202 ``transport.txt``: vertex count, then 3 rows per face (its corners).

    Per-channel transport (V, n², 3) is reduced to its luminance-neutral mean, since the
    GAMES202 format has one transport vector per vertex.
    """
    t = transport_to_games202(transport)
    if t.ndim == 3:
        t = t.mean(axis=2)
    rows = t[np.asarray(faces).reshape(-1)]
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(f"{t.shape[0]}\n")
            np.savetxt(fh, rows, fmt="%.7g", delimiter=" ")


def write_lighting_json(path, coeffs: np.ndarray, meta: dict | None = None) -> None:
    """Write the lighting as JSON in prt's own convention."""
    c = np.asarray(coeffs, dtype=np.float64)
    doc = {
        "format": LIGHTING_FORMAT, "version": FORMAT_VERSION,
        "bands": sh.bands_from_coeffs(c.shape[0]),
        "convention": "real orthonormal SH with Condon-Shortley phase, index l(l+1)+m; "
                      "world +y up, front +z; coeffs[i] = integral of L * Y_i over the sphere",
        "coeffs": [[float(v) for v in row] for row in c],
    }
    for k, v in (meta or {}).items():
        if k in doc:
            continue
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        doc[k] = v
    _write_text(path, json.dumps(doc, indent=1) + "\n")
