"""What ``prt info`` shows: a description of any file prt writes, validated as it is read.

A prt ``.npz`` is read through its own loader (:mod:`.lighting`, :mod:`.transport`), so
``prt -q info FILE`` succeeds only for a file prt would accept; the description then lists every
member, the transport's kind (also for a version-1 file, where it follows from the shape) and the
lights of a lighting file, each with its direction as azimuth/elevation in prt's frame, its
radiance, solid angle and angular radius (conventions §7). A foreign ``.npz`` is listed as it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import sh
from .games202 import read_games202
from .lighting import LIGHTING_FORMAT, lighting_from_arrays
from .lighting_json import read_lighting_json
from .npz import read_npz
from .transport import TRANSPORT_FORMAT, transport_from_arrays

Rows = list[tuple[str, str]]


def describe(path) -> tuple[str, Rows]:
    """Describe any file prt writes, for ``prt info``: (kind, [(key, value text), …]).

    kind is the ``format`` entry of a prt ``.npz`` (``"prt-lighting"``, ``"prt-transport"``),
    ``"npz"`` for a foreign ``.npz`` (its arrays are still listed), ``"prt-lighting-json"``,
    ``"games202-light"`` or ``"games202-transport"``. A prt file that its loader refuses, and
    anything else, raises FormatError (InputError for a missing file).
    """
    p = Path(path)
    if p.suffix.lower() == ".json":
        return _describe_json(p)
    if p.suffix.lower() == ".txt":
        return _describe_games202(p)
    data = read_npz(path)
    fmt = data.get("format")
    kind = str(fmt) if fmt is not None and fmt.ndim == 0 and fmt.dtype.kind == "U" else "npz"
    if kind == LIGHTING_FORMAT:
        lighting = lighting_from_arrays(data, path)
        shown = {k: v for k, v in data.items() if not k.startswith("lights_")}
        return kind, _describe_members(shown) + _describe_lights(lighting.lights,
                                                                 lighting.coeffs)
    if kind == TRANSPORT_FORMAT:
        transport = transport_from_arrays(data, path)
        shown = dict(data)
        if "kind" not in shown:
            shown["kind"] = np.array(f"{transport.kind} (version 1: from the array's shape)")
        return kind, _describe_members(shown)
    return kind, _describe_members(data)


def _describe_members(data: dict) -> Rows:
    """Arrays first, then the 0-d metadata, each alphabetically."""
    return [(k, _describe_array(data[k])) for k in sorted(data, key=lambda k: (data[k].ndim == 0, k))]


#: Rec. 709 luminance weights: a light's share of the map's energy is that of ∫ Y dω.
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def _describe_lights(lights, coeffs: np.ndarray) -> Rows:
    """One block of rows per light. Its share of the map's energy (luminance) follows from the
    file alone: the rest of the map holds ∫ L dω = √(4π) coeffs[0] (conventions §5; no window
    changes band 0) and light k holds L_k Ω_k (conventions §7)."""
    rows = [("lights", str(len(lights)))]
    azel = lights.azimuth_elevation()
    radius = np.degrees(lights.half_angle)
    carried = lights.energy @ _LUMA
    total = float(np.sqrt(4.0 * np.pi) * coeffs[0] @ _LUMA + carried.sum())
    for k in range(len(lights)):
        d, rad = lights.direction[k], lights.radiance[k]
        name = f"light {k + 1}"
        rows += [
            (f"{name} direction", f"({d[0]:.6g}, {d[1]:.6g}, {d[2]:.6g}): azimuth "
                                  f"{azel[k, 0]:.4g}°, elevation {azel[k, 1]:.4g}°"),
            (f"{name} radiance", f"({rad[0]:.6g}, {rad[1]:.6g}, {rad[2]:.6g})"),
            (f"{name} solid angle", f"{lights.solid_angle[k]:.6g} sr, angular radius "
                                    f"{radius[k]:.4g}° ({2 * radius[k]:.4g}° across)"),
            (f"{name} energy", f"{carried[k]:.6g} (luminance x sr): "
                               + (f"{carried[k] / total:.1%} of the map's" if total > 0
                                  else "the map's only")),
        ]
    return rows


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


def _describe_value(v) -> str:
    """A JSON value: as an array when it is numbers or text, else as compact JSON."""
    try:
        a = np.asarray(v)
    except (ValueError, OverflowError):
        a = None
    if a is None or a.dtype == object:
        text = json.dumps(v, separators=(",", ":"))
        return text if len(text) <= 80 else text[:77] + "..."
    return _describe_array(a)


def _describe_json(p: Path) -> tuple[str, Rows]:
    coeffs, doc = read_lighting_json(p)
    rows = [("coeffs", _describe_array(coeffs))]
    rows += [(k, _describe_value(v)) for k, v in sorted(doc.items()) if k != "coeffs"]
    return "prt-lighting-json", rows


def _describe_games202(p: Path) -> tuple[str, Rows]:
    kind, values, n_vertices = read_games202(p)
    if kind == "light":
        bands = sh.bands_from_coeffs(values.shape[0])
        return "games202-light", [("format", "GAMES202 light.txt (OpenGL cube-map frame)"),
                                  ("coeffs", _describe_array(values)), ("bands", str(bands))]
    bands = sh.bands_from_coeffs(values.shape[1])
    return "games202-transport", [
        ("format", "GAMES202 transport.txt (x pi, per face corner)"),
        ("n_vertices", str(n_vertices)), ("n_faces", str(values.shape[0] // 3)),
        ("bands", str(bands)), ("transport", _describe_array(values))]
