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

This module holds the container, its geometry, the sampling of a cap for shadow rays (a
sample / pdf / invert triple in pbrt's style [1], like :mod:`prt_cli.sampling`'s warps) and
the exact SH projection of the lights (what a target that holds only SH receives, and what an
interreflected transport carries to other surfaces):

- :func:`sample_uniform_cap`, :func:`uniform_cap_pdf`, :func:`invert_uniform_cap` — uniform
  directions on a cap of solid angle Ω about +z (pdf 1/Ω), written in terms of 1 − cos θ so
  that a sun-sized cap (1 − cos α ≈ 1e-5) keeps all its digits;
- :func:`cap_zonal_factors` — k_l(α) = 2π ∫_{cos α}^1 P_l(t) dt, the Funk–Hecke factors of
  the cap's indicator [2]: ∫_cap Y_lm(ω) dω = k_l(α) Y_lm(d); :meth:`Lights.sh` adds the
  lights up, l_lm = Σ_k L_k k_l(α_k) Y_lm(d_k).

References
[1] M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., §A.5.4
    (SampleUniformCone, 2023).
[2] R. Ramamoorthi, P. Hanrahan, "A Signal-Processing Framework for Inverse Rendering",
    SIGGRAPH 2001 (the Funk–Hecke theorem for zonal kernels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .conventions import MAX_RADIANCE
from .errors import ParameterError
from .sh import gauss_legendre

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

    def frames(self) -> np.ndarray:
        """(K, 3, 3) float64 rotations whose third column is each light's direction: a local
        cap direction w (about +z) is the world direction ``frames[k] @ w``."""
        return cap_frames(self.direction)

    def sample(self, u: np.ndarray) -> np.ndarray:
        """World directions uniform over each cap: u (K, M, 2) in [0, 1)² → (K, M, 3) float64
        unit (density 1/Ω_k on light k's cap, :func:`uniform_cap_pdf`)."""
        u = np.asarray(u, dtype=np.float64)
        if u.ndim != 3 or u.shape[0] != len(self) or u.shape[2] != 2:
            raise ValueError(f"u must be ({len(self)}, M, 2), got {u.shape}")
        local = sample_uniform_cap(u, self.solid_angle[:, None])              # (K, M, 3)
        return np.einsum("kij,kmj->kmi", self.frames(), local)

    def sh(self, n_bands: int) -> np.ndarray:
        """The lights' own SH projection, (n², 3) float64: l_lm = Σ_k L_k k_l(α_k) Y_lm(d_k)
        (:func:`cap_zonal_factors`), exact for uniform caps. Added to a split lighting's
        ``coeffs`` it gives back the SH of the whole map (conventions §7)."""
        from . import sh as _sh

        nb = _sh.check_bands(n_bands)
        if not len(self):
            return np.zeros((nb * nb, 3))
        zonal = cap_zonal_factors(self.solid_angle, nb)[:, _sh.degrees(nb)]   # (K, n²)
        return (_sh.eval_sh(self.direction, nb) * zonal).T @ self.radiance

    @property
    def energy(self) -> np.ndarray:
        """(K, 3) float64: L·Ω, the radiant power per unit area each light takes out of the map
        (∫_cap L dω, what its pixels carried above the background, conventions §7)."""
        return self.radiance * self.solid_angle[:, None]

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


# --------------------------------------------------------------------------- cap sampling

def _one_minus_cos_max(solid_angle) -> np.ndarray:
    """1 − cos α = Ω/2π for a cap of solid angle Ω (exact, no cancellation)."""
    return np.asarray(solid_angle, dtype=np.float64) / (2.0 * math.pi)


def sample_uniform_cap(u: np.ndarray, solid_angle) -> np.ndarray:
    """Uniform directions on the cap of solid angle Ω about +z (pbrt's SampleUniformCone [1]).

    u : (..., 2) in [0, 1)²; solid_angle : Ω in (0, 2π], broadcast against u[..., 0].
    Returns (..., 3) float64 unit: 1 − cos θ = u₀ · Ω/2π, φ = 2π u₁ (u₀ = 0 is the axis).
    sin θ = √(s (2 − s)) with s = 1 − cos θ, so tiny caps keep their digits.
    """
    u = np.asarray(u, dtype=np.float64)
    s = u[..., 0] * _one_minus_cos_max(solid_angle)
    sin_t = np.sqrt(np.maximum(s * (2.0 - s), 0.0))
    phi = 2.0 * math.pi * u[..., 1]
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), 1.0 - s], axis=-1)


def uniform_cap_pdf(w: np.ndarray, solid_angle) -> np.ndarray:
    """Density of :func:`sample_uniform_cap` per steradian: 1/Ω inside the cap, 0 outside.

    w : (..., 3) unit; inside means 1 − cos θ ≤ Ω/2π (computed as (x² + y²)/(1 + z) on the
    upper hemisphere, exact for tiny caps).
    """
    w = np.asarray(w, dtype=np.float64)
    omega = np.asarray(solid_angle, dtype=np.float64)
    inside = _one_minus_cos(w) <= _one_minus_cos_max(omega) * (1.0 + 1e-12)
    return np.where(inside, 1.0 / omega, 0.0)


def invert_uniform_cap(w: np.ndarray, solid_angle) -> np.ndarray:
    """Inverse of :func:`sample_uniform_cap`: (..., 3) unit directions in the cap → (..., 2)."""
    w = np.asarray(w, dtype=np.float64)
    u0 = _one_minus_cos(w) / _one_minus_cos_max(solid_angle)
    u1 = np.mod(np.arctan2(w[..., 1], w[..., 0]) / (2.0 * math.pi), 1.0)
    return np.stack([u0, u1], axis=-1)


def _one_minus_cos(w: np.ndarray) -> np.ndarray:
    """1 − z of unit vectors, as (x² + y²)/(1 + z) where z > 0 (no cancellation near +z)."""
    z = w[..., 2]
    r2 = w[..., 0] ** 2 + w[..., 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z > 0.0, r2 / (1.0 + z), 1.0 - z)


def cap_frames(direction) -> np.ndarray:
    """(K, 3, 3) float64 rotations with third column d_k (unit (K, 3)): columns (t, b, d),
    t ⟂ d built from the world axis least aligned with d (Frisvad-style, no singularity)."""
    d = np.asarray(direction, dtype=np.float64).reshape(-1, 3)
    helper = np.zeros_like(d)
    helper[np.arange(d.shape[0]), np.argmin(np.abs(d), axis=1)] = 1.0
    t = np.cross(helper, d)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(d, t)
    return np.stack([t, b, d], axis=2)


# --------------------------------------------------------------------------- SH projection

#: Gauss–Legendre nodes for ∫ P_l over [cos α, 1]: P_l has degree l ≤ 15 (16 bands), and 16
#: nodes integrate polynomials up to degree 31 exactly.
_ZONAL_NODES = 16


def cap_zonal_factors(solid_angle, n_bands: int) -> np.ndarray:
    """k_l(α) = 2π ∫_{cos α}^1 P_l(t) dt for l < n_bands, (K, n_bands) float64.

    The Funk–Hecke factors of a cap's indicator [2]: ∫_cap Y_lm(ω) dω = k_l Y_lm(d), with
    k_0 = Ω. Integrated exactly (Gauss–Legendre on t = 1 − s·Ω/2π, s ∈ [0, 1]: the integrand
    is a polynomial of degree l), which avoids the cancellation of the closed form
    (P_{l−1}(cos α) − P_{l+1}(cos α))/(2l + 1) for small caps.
    """
    omc = np.atleast_1d(_one_minus_cos_max(solid_angle))                 # (K,)
    x, w = gauss_legendre(_ZONAL_NODES)
    s = 0.5 * (x + 1.0)                                                   # nodes on [0, 1]
    t = 1.0 - omc[:, None] * s[None, :]                                   # (K, q)
    p = legendre_polynomials(t, n_bands)                                  # (n, K, q)
    integral = 0.5 * np.einsum("lkq,q->kl", p, w) * omc[:, None]          # ∫ P_l dt
    return 2.0 * math.pi * integral


def legendre_polynomials(t: np.ndarray, n_bands: int) -> np.ndarray:
    """P_l(t) for l < n_bands by Bonnet's recurrence, (n_bands, *t.shape) float64."""
    t = np.asarray(t, dtype=np.float64)
    out = np.empty((n_bands,) + t.shape)
    out[0] = 1.0
    if n_bands > 1:
        out[1] = t
    for l in range(1, n_bands - 1):
        out[l + 1] = ((2 * l + 1) * t * out[l] - l * out[l - 1]) / (l + 1)
    return out
