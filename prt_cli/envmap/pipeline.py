"""From a map file to lighting coefficients: the whole of ``prt project`` but the output
(the lights split off the map, exposure and scale, the float32 range of the lighting file,
minima, provenance)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from .. import sh
from ..conventions import DEFAULT_BANDS, FLOAT32_MAX, MAX_EXPOSURE, MAX_RADIANCE
from ..errors import InputError, ParameterError
from ..lights import Lights
from .load import EnvMap, load_envmap
from .projection import project_envmap
from .reconstruct import sphere_minimum_latlong

@dataclass
class Projection:
    """Result of :func:`project_file`: lighting ``coeffs`` (n², 3) float64 (scaled, rotated and
    windowed as asked; the SH of the map without its ``lights`` when lights were split off),
    ``unwindowed`` (the same before the window), the map it came from (``env``, as read),
    minima over the sphere of the SH part (per channel), provenance ``meta``, and the split:
    ``lights`` (:class:`~prt_cli.lights.Lights`, scaled and rotated like the coefficients) and
    ``split`` (:class:`~.split.Split`: the residual map and the accounting; None when no split
    was asked for)."""

    coeffs: np.ndarray
    unwindowed: np.ndarray
    env: EnvMap
    min_radiance: np.ndarray
    min_irradiance: np.ndarray
    meta: dict
    timings: dict
    lights: Lights = dataclasses.field(default_factory=Lights.none)
    split: object = None

    def whole(self, windowed: bool = True) -> np.ndarray:
        """The SH of the whole map, (n², 3): the coefficients plus the lights' own SH
        projection (conventions §7), the latter windowed like the coefficients when
        ``windowed`` — what previews and targets that hold only SH show."""
        base = self.coeffs if windowed else self.unwindowed
        if not len(self.lights):
            return base
        extra = self.lights.sh(sh.bands_from_coeffs(base.shape[0]))
        if windowed:
            extra = sh.apply_window(extra, self.meta.get("window", "none"),
                                    self.meta.get("window_strength", 1.0))
        return base + extra


def exposure_scale(exposure: float = 0.0, scale: float = 1.0) -> float:
    """The radiance multiplier scale · 2^exposure (exposure in photographic stops).

    ``exposure`` : finite, |exposure| ≤ :data:`~prt_cli.conventions.MAX_EXPOSURE` (conventions
    §10: 2⁶⁴ already spans any real radiance range; beyond it the stops are a typo).
    ``scale`` : finite and > 0 (0 would make black lighting and a negative scale negative
    radiance, neither of which is a light). Raises :class:`~prt_cli.errors.ParameterError` otherwise, or when the product
    leaves the float64 range (overflow to inf, underflow to 0).
    """
    for name, v in (("exposure", exposure), ("scale", scale)):
        if not math.isfinite(v):
            raise ParameterError("{%s} must be a finite number, got {got}" % name, got=v)
    if abs(exposure) > MAX_EXPOSURE:
        raise ParameterError("{exposure} must be between {lo:g} and {hi:g} stops, got {got:g}",
                             lo=-MAX_EXPOSURE, hi=MAX_EXPOSURE, got=exposure)
    if scale <= 0:
        raise ParameterError("{scale} must be > 0, got {got:g}", got=scale)
    factor = scale * 2.0 ** exposure   # |exposure| ≤ 64: the power itself cannot overflow
    if factor == math.inf:
        raise ParameterError("{scale} {s:g} x 2^{e:g} overflows", s=scale, e=exposure)
    if factor == 0.0:
        raise ParameterError("{scale} {s:g} x 2^{e:g} underflows to 0", s=scale, e=exposure)
    return factor


def check_float32_lighting(raw: np.ndarray, coeffs: np.ndarray, path) -> None:
    """Refuse lighting the float32 lighting file cannot hold.

    ``raw`` : (n², 3) float64 scaled coefficients; ``coeffs`` : the same after the window.
    Raises :class:`~prt_cli.errors.InputError` naming ``path`` if any is NaN/Inf or beyond
    ±:data:`~prt_cli.conventions.FLOAT32_MAX` (overflow), or if a non-black map's
    coefficients all round to 0 in float32 (underflow).
    """
    for c in (raw, coeffs):
        big = np.abs(c)
        if not np.all(np.isfinite(c)) or big.max() > FLOAT32_MAX:
            raise InputError("the projected lighting overflows float32 (pixel values x scale "
                             "too large; lower {scale} or {exposure})", path)
    if np.abs(coeffs).max() > 0 and np.abs(coeffs.astype(np.float32)).max() == 0:
        raise InputError("the projected lighting underflows float32 (pixel values x scale "
                         "too small; raise {scale} or {exposure})", path)


def project_file(path, n_bands: int = DEFAULT_BANDS, *, layout: str | None = None, gamma: float | None = None,
                 rotation: np.ndarray | None = None, exposure: float = 0.0, scale: float = 1.0,
                 window: str = "none", window_strength: float = 1.0,
                 sanitize: bool = False, lights="auto") -> Projection:
    """Read, validate and project an environment map: the whole of ``prt project`` but output.

    Parameters are validated before the file is read (bands 1 … 32, window name and strength,
    :func:`exposure_scale`, ``lights``). ``lights`` : ``"auto"``, N or 0 — the bright compact
    sources split off the map first (:func:`~.split.split_lights`, conventions §7), so that the
    coefficients are those of the rest of the map. Lighting outside the float32 range is
    refused (:func:`check_float32_lighting`). The coefficients are
    l_i = scale · 2^exposure · w_l · ∫ L'(R⁻¹ω) Y_i(ω) dω with w_l the per-band window and L'
    the map without its lights; each light's radiance is scaled by the same factor and its
    direction rotated by R. ``meta`` carries everything the lighting file records.
    """
    import time

    from .split import parse_light_count, split_lights

    nb = sh.check_bands(n_bands)
    sh.window_factors(nb, window, window_strength)          # validates name and strength
    factor = exposure_scale(exposure, scale)
    want = parse_light_count(lights)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    t0 = time.perf_counter()
    env = load_envmap(path, layout=layout, gamma=gamma, sanitize=sanitize)
    t1 = time.perf_counter()
    split = split_lights(env, want) if want != 0 else None
    found = Lights.none() if split is None else split.lights
    t_split = time.perf_counter()
    # Huge pixels (up to float32's 3.4e38) or factors overflow here: the inf/NaN is caught by
    # the check below, as one line, instead of RuntimeWarnings from deep inside numpy.
    # The residual is projected in the map itself, its lights taken out for the projection
    # only (no copy of the map).
    with np.errstate(over="ignore", invalid="ignore"), \
            (contextlib.nullcontext(env) if split is None else split.applied()) as residual:
        raw = project_envmap(residual, nb, rotation=rotation) * factor
        coeffs = sh.apply_window(raw, window, window_strength)
        radiance = found.radiance * factor
    check_float32_lighting(raw, coeffs, path)
    if len(found) and not np.all(np.isfinite(radiance) & (radiance <= MAX_RADIANCE)):
        raise InputError("the lights split off the map are too bright for the lighting file "
                         "(radiance x scale beyond {limit:g}; lower {scale} or {exposure})",
                         path, limit=MAX_RADIANCE)
    lights_out = Lights(found.direction @ rot.T, radiance, found.solid_angle)
    t2 = time.perf_counter()
    minima = sphere_minimum_latlong(np.concatenate([coeffs, sh.irradiance_coeffs(coeffs)], 1))
    min_rad, min_irr = minima[:3], minima[3:]
    t3 = time.perf_counter()
    meta = {
        "source": os.path.abspath(str(path)),
        "source_files": ";".join(os.path.basename(f) for f in env.files),
        "layout": env.layout,
        "source_size": f"{env.width}x{env.height}",
        "encoding": env.encoding,
        "gamma": float(gamma) if gamma is not None else 0.0,
        "window": window,
        "window_strength": float(window_strength),
        "rotation": rot,
        "exposure": float(exposure),
        "scale": float(scale),
        "sanitized_nan_inf": int(env.sanitized["nan_inf"]),
        "sanitized_negative": int(env.sanitized["negative"]),
        "min_radiance": min_rad,
        "min_irradiance": min_irr,
        "split": str(want),
        "split_found": 0 if split is None else int(split.found),
        "time_read_s": t1 - t0,
        "time_split_s": t_split - t1,
        "time_project_s": t2 - t_split,
    }
    return Projection(coeffs, raw, env, min_rad, min_irr, meta,
                      {"read": t1 - t0, "split": t_split - t1, "project": t2 - t_split,
                       "minimum": t3 - t2}, lights_out, split)
