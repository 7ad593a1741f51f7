"""The lighting file (``format = "prt-lighting"``): :class:`Lighting`, save and load.

Members (conventions §5, §7):

- ``coeffs`` (n², 3) float32: l_i = ∫ L(ω) Y_i(ω) dω per colour channel (W·sr⁻¹·m⁻² · sr, i.e.
  radiance integrated against a unit-norm basis function); when lights have been split off
  the map, the SH of the rest of the map only.
- ``lights_direction`` (K, 3), ``lights_radiance`` (K, 3), ``lights_solid_angle`` (K,) float32
  (version 2; K ≥ 0): the lights split off the map (:class:`~prt_cli.lights.Lights`). A
  version-1 file has none and reads with K = 0.
- ``format``, ``version``, ``bands``, ``convention`` (the wording of
  :data:`prt_cli.conventions.LIGHTING_CONVENTION`) and provenance (source, layout, timings …).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import sh
from ..conventions import LIGHTING_CONVENTION
from ..errors import FormatError, ParameterError
from ..lights import MEMBERS as LIGHT_MEMBERS
from ..lights import Lights
from .npz import (COMMON_FIELDS, FORMAT_VERSION, _check_storable, _from_array, check_fields,
                  check_format, read_npz, save_npz, typed)

LIGHTING_FORMAT = "prt-lighting"

#: The metadata fields prt reads from a lighting file, with their types: ``split`` is what
#: ``prt project --lights`` asked for (auto, N or 0), ``split_found`` how many compact bright
#: sources the map had, ``folded_lights`` how many lights a target holding only SH received
#: folded into its coefficients.
LIGHTING_FIELDS = {**COMMON_FIELDS, "split": "text", "split_found": "int",
                   "folded_lights": "int", "window": "text", "window_strength": "float"}


@dataclass
class Lighting:
    """SH lighting: ``coeffs`` (n², 3) float64 (stored as float32), provenance ``meta``, and
    the ``lights`` split off the map (:class:`~prt_cli.lights.Lights`, K ≥ 0)."""

    coeffs: np.ndarray
    meta: dict = field(default_factory=dict)
    path: str | None = None
    lights: Lights = field(default_factory=Lights.none)

    @property
    def bands(self) -> int:
        return sh.bands_from_coeffs(self.coeffs.shape[0])

    def whole(self) -> np.ndarray:
        """The SH of the whole map, (n², 3) float64: ``coeffs`` plus the lights' own SH
        projection (:meth:`~prt_cli.lights.Lights.sh`, conventions §7), windowed like
        ``coeffs`` were (the ``window`` and ``window_strength`` of ``meta``, if any)."""
        if not len(self.lights):
            return self.coeffs
        extra = self.lights.sh(self.bands)
        window = str(self.meta.get("window") or "none")
        if window != "none":
            extra = sh.apply_window(extra, window, float(self.meta.get("window_strength", 1.0)))
        return self.coeffs + extra


def fold_lights(lighting: Lighting) -> Lighting:
    """What a target that holds only SH receives (conventions §7): a lighting without lights
    whose coefficients are the whole map's, :meth:`Lighting.whole`; ``meta`` records how many
    lights were folded (``folded_lights``). A lighting without lights is returned as it is."""
    if not len(lighting.lights):
        return lighting
    meta = {**lighting.meta, "folded_lights": len(lighting.lights)}
    return Lighting(lighting.whole(), meta, lighting.path, Lights.none())


def save_lighting(path, coeffs: np.ndarray, meta: dict | None = None,
                  lights: Lights | None = None) -> None:
    """Write a lighting file (sidecar version 2).

    coeffs : (n², 3) (a (n²,) grey vector is broadcast to RGB). meta : provenance fields.
    lights : the lights split off the map (default: none); stored as float32 members.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    if c.ndim == 1:
        c = np.repeat(c[:, None], 3, axis=1)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"coeffs must be (n², 3), got {c.shape}")
    bands = sh.bands_from_coeffs(c.shape[0])
    _check_storable(c, "coeffs", path)
    lights = Lights.none() if lights is None else lights
    m = {k: v for k, v in (meta or {}).items() if k not in LIGHT_MEMBERS}
    m.update(format=LIGHTING_FORMAT, version=FORMAT_VERSION, bands=bands,
             convention=LIGHTING_CONVENTION)
    save_npz(path, {"coeffs": c.astype(np.float32), **lights.to_arrays()}, m)


def refuse_map(path) -> None:
    """Refuse an environment map given where a lighting file belongs (FormatError naming it),
    with the command that makes the lighting: a newcomer's first ``prt render -l sky.hdr``."""
    import os
    from pathlib import Path

    from ..imageio import INPUT_EXTENSIONS   # (OpenImageIO itself loads only when used)

    p = Path(path)
    if not os.path.exists(p):
        return                        # the reader says "no such file"
    if p.suffix.lower() in INPUT_EXTENSIONS or p.is_dir():
        stem = p.stem if p.suffix else (p.name or "map")
        raise FormatError("is an environment map, not a lighting file: project it first, "
                          "e.g. prt project {map} -o {stem}.light.npz", path, map=str(path),
                          stem=stem)


def load_lighting(path) -> Lighting:
    """Read and validate a lighting file of version 1 or 2 (an environment map given instead
    is refused with the ``prt project`` command that makes one: :func:`refuse_map`)."""
    refuse_map(path)
    return lighting_from_arrays(read_npz(path), path)


def lighting_from_arrays(data: dict, path) -> Lighting:
    """Validate the members of a lighting file already read by :func:`~.npz.read_npz`."""
    data = dict(data)
    version = check_format(data, LIGHTING_FORMAT, path)
    check_fields(data, LIGHTING_FIELDS, path)
    if "coeffs" not in data:
        raise FormatError("has no 'coeffs' array", path)
    c = data.pop("coeffs")
    if c.ndim != 2 or c.shape[1] != 3 or c.dtype.kind != "f":
        raise FormatError("'coeffs' must be a float (n², 3) array, got {dtype} {shape}", path,
                          dtype=str(c.dtype), shape=str(c.shape))
    try:
        bands = sh.bands_from_coeffs(c.shape[0])
    except ValueError:
        raise FormatError("'coeffs' has {n} rows, not a square number", path,
                          n=c.shape[0]) from None
    stored = typed(data, "bands", "int", path)
    if stored is not None and stored != bands:
        raise FormatError("'bands' = {stored} disagrees with {n} coefficients", path,
                          stored=stored, n=c.shape[0])
    if not np.all(np.isfinite(c)):
        raise FormatError("'coeffs' contains NaN or Inf", path)
    lights = _read_lights(data, version, path)
    meta = {k: _from_array(v) for k, v in data.items()}
    return Lighting(c.astype(np.float64), meta, str(path), lights)


def _read_lights(data: dict, version: int, path) -> Lights:
    """The lights of a version-2 file (all three members or none); a version-1 file has none.

    Pops the members from ``data``. A member of the wrong type or shape, or a light that is not
    a valid cap (conventions §7), raises FormatError naming the member.
    """
    if version < 2:
        return Lights.none()
    present = [m for m in LIGHT_MEMBERS if m in data]
    if not present:
        return Lights.none()
    if len(present) < len(LIGHT_MEMBERS):
        missing = [m for m in LIGHT_MEMBERS if m not in data]
        raise FormatError("has {have} but not {missing}: the lights need all three", path,
                          have=", ".join(f"'{m}'" for m in present),
                          missing=", ".join(f"'{m}'" for m in missing))
    arrays = [data.pop(m) for m in LIGHT_MEMBERS]
    for name, a in zip(LIGHT_MEMBERS, arrays):
        if a.dtype.kind != "f":
            raise FormatError("'{name}' must be a float array, got {dtype}", path, name=name,
                              dtype=str(a.dtype))
    try:
        return Lights(*arrays)
    except ParameterError as exc:
        # The container names its parameters; the file's reader names the members.
        names = {p: f"'{m}'" for p, m in zip(("direction", "radiance", "solid_angle"),
                                             LIGHT_MEMBERS)}
        raise FormatError("{problem}", path, problem=exc.render(names)) from None


# --------------------------------------------------------------------------- the map it came from

@dataclass(frozen=True)
class SourceRecord:
    """What a lighting file records of the map it was projected from, as ``prt project``
    (and ``prt sky --lighting``) write it: enough to read the map again and show it as the
    background of the lighting it made (:func:`prt_cli.render.background.recorded_map`).

    candidates : the paths to try, in order — ``source_relative`` resolved against the
    lighting file's folder (so a project folder that moved, or was copied to another machine,
    still finds its maps), then ``source`` (absolute when it was recorded). layout, gamma :
    how it was read (gamma None: sRGB or linear). factor : scale · 2^exposure applied to
    its radiance. rotation : (3, 3) applied to the lighting (conventions §4). size :
    ``"WxH"`` as it was read. problem : why the record cannot be used (a field of the wrong
    type, no map at all), or None.
    """

    candidates: tuple = ()
    layout: str | None = None
    gamma: float | None = None
    factor: float = 1.0
    rotation: np.ndarray | None = None
    size: str = ""
    problem: str | None = None


def source_record(lighting) -> SourceRecord:
    """The :class:`SourceRecord` of ``lighting`` (its ``meta`` and ``path``: a
    :class:`Lighting`, or what :func:`prt_cli.envmap.project_file` returns).

    Read leniently: a field of the wrong type or value makes ``problem`` say which (the
    lighting itself is still used; only its background falls back). A lighting that records
    no file (made in memory, or from ``prt sky`` without an output map) has no candidates and
    no problem.
    """
    import math
    import os

    meta = lighting.meta or {}

    def text(key):
        v = meta.get(key)
        return v if isinstance(v, str) else None

    source, relative = text("source"), text("source_relative")
    for key in ("source", "source_relative"):
        if meta.get(key) is not None and text(key) is None:
            return SourceRecord(problem=f"its '{key}' is not text")
    paths = []
    if relative:
        where = getattr(lighting, "path", None)
        base = os.path.dirname(os.path.abspath(where)) if where else os.getcwd()
        paths.append(os.path.normpath(os.path.join(base, relative)))
    if source and os.path.isabs(source) and source not in paths:
        paths.append(source)
    if not paths:
        return SourceRecord()
    if any("\x00" in p for p in paths):
        return SourceRecord(problem="its recorded path holds a NUL byte")
    layout = text("layout")
    gamma = meta.get("gamma", 0.0)
    try:
        factor = float(meta.get("scale", 1.0)) * 2.0 ** float(meta.get("exposure", 0.0))
        gamma = float(gamma)
    except (TypeError, ValueError, OverflowError):
        return SourceRecord(problem="its 'scale', 'exposure' or 'gamma' is not a number")
    if not (math.isfinite(factor) and factor > 0 and math.isfinite(gamma) and gamma >= 0):
        return SourceRecord(problem="its 'scale', 'exposure' or 'gamma' is out of range")
    rotation = meta.get("rotation")
    if rotation is not None:
        r = np.asarray(rotation)
        if (r.shape != (3, 3) or r.dtype.kind not in "iuf" or not np.all(np.isfinite(r))
                or not np.allclose(r @ r.T, np.eye(3), atol=1e-5)):
            return SourceRecord(problem="its 'rotation' is not a rotation matrix")
        rotation = r.astype(np.float64)
    return SourceRecord(tuple(paths), layout, gamma if gamma > 0 else None, factor, rotation,
                        text("source_size") or "")
