"""Distant lights split off an environment: uniform spherical caps (conventions §7).

A bright, compact source (the sun, a studio softbox) taken out of a map is kept as a light: a
``direction`` d (unit, world frame, pointing from the scene towards the light), a
``radiance`` L (linear RGB, the mean over the cap) and a ``solid_angle`` Ω (sr). Its half-angle
is α = acos(1 − Ω/2π), and a surface facing it receives E = L·π sin²α (≈ L·Ω for a small cap).
A lighting file stores K ≥ 0 of them beside its SH coefficients (``lights_direction`` (K, 3),
``lights_radiance`` (K, 3), ``lights_solid_angle`` (K,), float32; :mod:`prt_cli.formats`).

Directions are also given as azimuth and elevation in prt's frame (conventions §1): the
azimuth is measured from +z towards +x, the elevation above the horizon (+y up), so
d = (sin a · cos e, sin e, cos a · cos e) — the same angles as ``prt sky``'s sun.

This module holds the container and its geometry; sampling a cap for shadow rays and the SH
projection of the lights (what a target that holds only SH receives) belong here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .conventions import MAX_RADIANCE
from .errors import ParameterError

#: Largest |‖d‖ − 1| accepted for a direction. A unit vector rounded to float32 (as the files
#: store it) is off by ~1e-7; 1e-5 refuses only directions that were never normalised.
UNIT_TOLERANCE = 1e-5

#: The file members of the lights, in the order (direction, radiance, solid angle).
MEMBERS = ("lights_direction", "lights_radiance", "lights_solid_angle")


@dataclass(frozen=True, eq=False)
class Lights:
    """K ≥ 0 distant lights, each a uniform spherical cap (conventions §7); validated on creation.

    direction : (K, 3) float64, unit, world frame, from the scene towards the light.
    radiance : (K, 3) float64 ≥ 0 (≤ MAX_RADIANCE), linear RGB, the mean over the cap.
    solid_angle : (K,) float64 sr, 0 < Ω ≤ 2π (a cap is at most a hemisphere).

    The arrays are copied, directions renormalised to float64 unit length, and made read-only.
    Raises ParameterError naming ``direction``, ``radiance`` or ``solid_angle``.
    """

    direction: np.ndarray
    radiance: np.ndarray
    solid_angle: np.ndarray

    def __post_init__(self) -> None:
        d, L, omega = _checked(self.direction, self.radiance, self.solid_angle)
        for name, a in (("direction", d), ("radiance", L), ("solid_angle", omega)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def none(cls) -> "Lights":
        """No lights (what a version-1 lighting file and an unsplit map have)."""
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    def __len__(self) -> int:
        return int(self.solid_angle.shape[0])

    @property
    def half_angle(self) -> np.ndarray:
        """(K,) float64 radians: α = acos(1 − Ω/2π), the cap's angular radius."""
        return half_angle(self.solid_angle)

    @property
    def irradiance(self) -> np.ndarray:
        """(K, 3) float64: E = L·π sin²α, the irradiance of a surface facing each light."""
        return self.radiance * (math.pi * np.sin(self.half_angle) ** 2)[:, None]

    def azimuth_elevation(self) -> np.ndarray:
        """(K, 2) float64 degrees: each direction's azimuth (from +z towards +x, in
        (−180, 180]) and elevation (above the horizon, in [−90, 90])."""
        return azimuth_elevation(self.direction)

    def rotated(self, rotation: np.ndarray) -> "Lights":
        """The lights under a rotation R (3, 3) of the lighting (conventions §4): d → R d."""
        r = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        return Lights(self.direction @ r.T, self.radiance, self.solid_angle)

    def to_arrays(self) -> dict:
        """The file members (:data:`MEMBERS`), float32."""
        return {MEMBERS[0]: self.direction.astype(np.float32),
                MEMBERS[1]: self.radiance.astype(np.float32),
                MEMBERS[2]: self.solid_angle.astype(np.float32)}


def _checked(direction, radiance, solid_angle):
    d = np.array(direction, dtype=np.float64)
    L = np.array(radiance, dtype=np.float64)
    omega = np.array(solid_angle, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3:
        raise ParameterError("{direction} must be a (K, 3) array, got shape {shape}",
                             shape=str(d.shape))
    k = d.shape[0]
    if L.shape != (k, 3):
        raise ParameterError("{radiance} must be a ({k}, 3) array like {direction}, got shape "
                             "{shape}", k=k, shape=str(L.shape))
    if omega.shape != (k,):
        raise ParameterError("{solid_angle} must be a ({k},) array like {direction}, got shape "
                             "{shape}", k=k, shape=str(omega.shape))
    with np.errstate(invalid="ignore", over="ignore"):
        length = np.linalg.norm(d, axis=1)
        bad = ~(np.abs(length - 1.0) <= UNIT_TOLERANCE)
        if bad.any():
            i = int(np.argmax(bad))
            raise ParameterError("{direction} must be unit vectors (light {i}: length {got})",
                                 i=i + 1, got=f"{length[i]:.7g}")
        bad = ~((L >= 0.0) & (L <= MAX_RADIANCE)).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ParameterError("{radiance} must be finite, >= 0 and <= {hi} (light {i}: "
                                 "{got})", hi=f"{MAX_RADIANCE:g}", i=i + 1,
                                 got=", ".join(f"{v:.6g}" for v in L[i]))
        # 2π rounded to float32 (as a file stores a hemisphere) is 2π(1 + 2.8e-8).
        bad = ~((omega > 0.0) & (omega <= 2.0 * math.pi * (1.0 + 1e-6)))
        if bad.any():
            i = int(np.argmax(bad))
            raise ParameterError("{solid_angle} must be in (0, 2 pi] sr (light {i}: {got})",
                                 i=i + 1, got=f"{omega[i]:.6g}")
    return d / length[:, None], L, np.minimum(omega, 2.0 * math.pi)


# --------------------------------------------------------------------------- cap geometry

def half_angle(solid_angle) -> np.ndarray:
    """Angular radius α (radians) of a cap of solid angle Ω (sr): acos(1 − Ω/2π).

    Computed as 2 asin(√(Ω/4π)), the same angle without the cancellation in 1 − Ω/2π that
    costs a sun-sized cap (Ω ≈ 7e-5 sr) half its digits.
    """
    omega = np.asarray(solid_angle, dtype=np.float64)
    return 2.0 * np.arcsin(np.sqrt(np.clip(omega / (4.0 * math.pi), 0.0, 1.0)))


def solid_angle(half_angle_rad) -> np.ndarray:
    """Solid angle Ω (sr) of a cap of angular radius α (radians): 2π(1 − cos α).

    The inverse of :func:`half_angle`, computed as 4π sin²(α/2) for the same reason.
    """
    a = np.asarray(half_angle_rad, dtype=np.float64)
    return 4.0 * math.pi * np.sin(a / 2.0) ** 2


def azimuth_elevation(direction) -> np.ndarray:
    """(K, 2) degrees (azimuth from +z towards +x, elevation above the horizon) of unit
    directions (K, 3); the inverse of :func:`direction_from_azimuth_elevation`."""
    d = np.asarray(direction, dtype=np.float64).reshape(-1, 3)
    az = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    el = np.degrees(np.arcsin(np.clip(d[:, 1], -1.0, 1.0)))
    return np.stack([az, el], axis=1)


def direction_from_azimuth_elevation(azimuth_deg, elevation_deg) -> np.ndarray:
    """Unit directions (K, 3) float64 of azimuths / elevations in degrees (broadcast):
    (sin a · cos e, sin e, cos a · cos e), as ``prt sky`` places its sun."""
    a = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    e = np.radians(np.asarray(elevation_deg, dtype=np.float64))
    a, e = np.broadcast_arrays(a, e)
    return np.stack([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)], axis=-1).reshape(-1, 3)
