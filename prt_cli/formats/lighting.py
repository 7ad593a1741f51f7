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


def load_lighting(path) -> Lighting:
    """Read and validate a lighting file of version 1 or 2."""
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
