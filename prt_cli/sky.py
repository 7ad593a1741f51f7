"""A small analytic daylight environment: Preetham's clear sky plus a sun disc, as a lat-long map.

Sky (Preetham, Shirley, Smits [1]). The luminance Y and the CIE chromaticities x, y of a
direction at zenith angle θ and angle γ from the sun follow the Perez et al. [2] distribution

    F(θ, γ) = (1 + A·exp(B / cos θ)) · (1 + C·exp(D·γ) + E·cos² γ),
    Y(θ, γ) = Y_z · F(θ, γ) / F(0, θ_s)      (likewise x and y with their own A … E)

with θ_s the sun's zenith angle. A … E are linear in the turbidity T and Y_z, x_z, y_z (the
zenith values) are the paper's fits in T and θ_s (its appendix A.2); Y_z is in kcd/m². For
the clear-sky coefficients B < 0, so exp(B / cos θ) → 0 at the horizon and F stays finite
there: the gradation term 1 + A·exp(B/cos θ) (A < 0) grows from the zenith to the horizon,
the horizon-brightening of a clear sky. xyY is converted to XYZ and then to linear sRGB
(Rec. 709 primaries, D65 white [3]); negative components (out of the sRGB gamut, which the
model can give for a low sun) are clipped to 0.

Sun. A disc of angular radius :data:`SUN_RADIUS_DEG` (the mean apparent radius, 0.2667°), so
of solid angle Ω_sun = 2π(1 − cos r) ≈ 6.80·10⁻⁵ sr. Outside the atmosphere its luminance is
the solar luminous constant E₀ = 133.8 klx [4] divided by Ω_sun (≈ 1.97·10⁶ kcd/m², taken as
white, R = G = B). It reaches the ground through a transmittance per colour channel,
exp(−m · (τ_R(λ) + τ_A(λ))), with the relative optical air mass m of Kasten and Young [5],
Rayleigh optical depth τ_R(λ) = 0.008735 λ^−4.08 (λ in µm, Leckner [6]) and Ångström aerosol
depth τ_A(λ) = β λ^−1.3 with Preetham's β = 0.04608 T − 0.04586 [1], evaluated at
λ = 0.610, 0.550, 0.465 µm for R, G, B; ozone, water vapour and limb darkening are
neglected. The disc is splatted into the map with :data:`SUN_SAMPLES` directions spread
uniformly over its spherical cap, each carrying Ω_sun / N, so that Σ_pixels ΔL · Ω_pixel =
L_sun · Ω_sun exactly at any resolution: the pixel under the sun centre is the brightest
of the map, and the sun's irradiance is right even when the disc is smaller than a pixel.

Ground. Directions below the horizon see a flat Lambertian ground of albedo ρ
(``ground_albedo``, grey or RGB) lit by the same sky and sun: L = ρ · E_h / π, with the
horizontal illuminance E_h = ∫_sky L cos θ dω (summed over the map's upper half) + L_sun ·
Ω_sun · cos θ_s. ρ = 0 gives a black ground (a pure sky dome).

Units: linear sRGB whose luminance Y = 0.2126 R + 0.7152 G + 0.0722 B is in kcd/m² (times
``scale``). A clear midday sky is a few kcd/m² and the sun about 10⁶, so images of
diffuse objects lit by it have values around 10–30: render with ``--exposure -4`` or so.

Frame (conventions §1, §3): +y is the zenith (top row of the map), the sun azimuth is measured
from +z (the map's centre column) towards +x (a quarter of the width from the left edge):
sun direction = (sin a · cos e, sin e, cos a · cos e) for elevation e and azimuth a.

Validity: Preetham's fit is for clear to hazy skies with the sun above the horizon; prt accepts
1.7 ≤ T ≤ 10 and elevations 0° … 90°.

References
[1] A. J. Preetham, P. Shirley, B. Smits, "A Practical Analytic Model for Daylight",
    SIGGRAPH 1999.
[2] R. Perez, R. Seals, J. Michalsky, "All-Weather Model for Sky Luminance Distribution —
    Preliminary Configuration and Validation", Solar Energy 50(3), 1993.
[3] IEC 61966-2-1:1999, sRGB colour space (XYZ → linear sRGB matrix).
[4] S. Darula, R. Kittler, C. A. Gueymard, "Reference luminous solar constant and solar
    luminance for illuminance calculations", Solar Energy 79(5), 2005.
[5] F. Kasten, A. T. Young, "Revised optical air mass tables and approximation formula",
    Applied Optics 28(22), 1989.
[6] B. Leckner, "The spectral distribution of solar radiation at the earth's surface —
    elements of a model", Solar Energy 20(2), 1978.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .conventions import FLOAT32_MAX, MAX_MAP_WIDTH
from .errors import ParameterError
from .envmap import latlong_directions
from .envmap import latlong_row_solid_angles as latlong_solid_angles

#: Mean apparent angular radius of the sun, degrees.
SUN_RADIUS_DEG = 0.2667
#: Solar luminous constant (illuminance at normal incidence outside the atmosphere), lux.
SOLAR_LUMINOUS_CONSTANT = 133.8e3
#: Directions used to splat the sun disc into the map (energy is exact for any count; the
#: count only sets how finely the disc's shape is resolved at large map widths).
SUN_SAMPLES = 1 << 14
#: Representative wavelengths (µm) of the R, G, B channels for the sun's transmittance.
RGB_WAVELENGTHS_UM = (0.610, 0.550, 0.465)
#: Ångström exponent of the aerosol optical depth.
ANGSTROM_ALPHA = 1.3
TURBIDITY_RANGE = (1.7, 10.0)
MAX_WIDTH = MAX_MAP_WIDTH

# Perez coefficients A … E as (slope, intercept) in T, rows Y, x, y (Preetham [1], A.2).
_PEREZ = np.array([
    # A                 B                  C                  D                  E
    [[0.1787, -1.4630], [-0.3554, 0.4275], [-0.0227, 5.3251], [0.1206, -2.5771], [-0.0670, 0.3703]],
    [[-0.0193, -0.2592], [-0.0665, 0.0008], [-0.0004, 0.2125], [-0.0641, -0.8989], [-0.0033, 0.0452]],
    [[-0.0167, -0.2608], [-0.0950, 0.0092], [-0.0079, 0.2102], [-0.0441, -1.6537], [-0.0109, 0.0529]],
])
# Zenith chromaticity: x_z = [T², T, 1] · M · [θ_s³, θ_s², θ_s, 1]ᵀ (Preetham [1], A.2).
_ZENITH_X = np.array([[0.00166, -0.00375, 0.00209, 0.0],
                      [-0.02903, 0.06377, -0.03202, 0.00394],
                      [0.11693, -0.21196, 0.06052, 0.25886]])
_ZENITH_Y = np.array([[0.00275, -0.00610, 0.00317, 0.0],
                      [-0.04214, 0.08970, -0.04153, 0.00516],
                      [0.15346, -0.26756, 0.06670, 0.26688]])
# CIE XYZ → linear sRGB (D65), IEC 61966-2-1.
_XYZ_TO_RGB = np.array([[3.2406, -1.5372, -0.4986],
                        [-0.9689, 1.8758, 0.0415],
                        [0.0557, -0.2040, 1.0570]])
_LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class SkyParams:
    """Parameters of :func:`make_sky` (angles in degrees).

    sun_elevation : 0 … 90 above the horizon. sun_azimuth : from +z towards +x.
    turbidity : 1.7 … 10 (2 = very clear, 3 = clear, 6 = hazy). ground_albedo : (3,) in [0, 1].
    sun_scale : multiplier of the sun's radiance (0 = no sun disc). scale : multiplier of
    everything (1 → luminance in kcd/m²). The scaled map must fit float32 (every pixel
    finite and ≤ 3.4·10³⁸, the sun ≈ 10⁶ · sun_scale · scale): :func:`make_sky` refuses
    larger products with a ``ParameterError``.
    """

    sun_elevation: float = 35.0
    sun_azimuth: float = 40.0
    turbidity: float = 3.0
    ground_albedo: tuple = (0.2, 0.2, 0.2)
    sun_scale: float = 1.0
    scale: float = 1.0

    def checked(self) -> "SkyParams":
        e, a, t = float(self.sun_elevation), float(self.sun_azimuth), float(self.turbidity)
        if not (math.isfinite(e) and 0.0 <= e <= 90.0):
            raise ParameterError("{sun_elevation} must be between 0 and 90 degrees, got {e:g} "
                                 "(the model has no night sky)", e=e)
        if not math.isfinite(a):
            raise ParameterError("{sun_azimuth} must be finite, got {a:g}", a=a)
        lo, hi = TURBIDITY_RANGE
        if not (lo <= t <= hi):
            raise ParameterError("{turbidity} must be between {lo:g} and {hi:g} "
                                 "(Preetham's fitted range), got {t:g}", lo=lo, hi=hi, t=t)
        g = np.broadcast_to(np.asarray(self.ground_albedo, dtype=np.float64).reshape(-1), (3,))
        if not np.all((g >= 0) & (g <= 1)):
            raise ParameterError("{ground_albedo} must be in [0, 1], got {got}",
                                 got=self.ground_albedo)
        for name, v in (("sun_scale", self.sun_scale), ("scale", self.scale)):
            if not (math.isfinite(float(v)) and float(v) >= 0):
                raise ParameterError("{%s} must be a finite number ≥ 0, got {v}" % name, v=v)
        return SkyParams(e, a, t, tuple(float(x) for x in g), float(self.sun_scale),
                         float(self.scale))


@dataclass
class SkyInfo:
    """What :func:`make_sky` produced (photometric figures before ``scale``).

    sun_direction : (3,) unit. sun_radiance : (3,) RGB of the disc, kcd/m².
    sun_solid_angle : sr. sky_illuminance, sun_illuminance : horizontal illuminance (luminance
    weighted, klx) of the sky dome and of the sun. zenith_luminance : kcd/m².
    """

    sun_direction: np.ndarray
    sun_radiance: np.ndarray
    sun_solid_angle: float
    sky_illuminance: float
    sun_illuminance: float
    zenith_luminance: float


def sun_direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit direction (3,) towards the sun: (sin a cos e, sin e, cos a cos e)."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])


def latlong_pixel(dirs: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(column, row) int arrays of the lat-long pixels containing unit ``dirs`` (N, 3)."""
    theta = np.arccos(np.clip(dirs[:, 1], -1.0, 1.0))
    phi = np.arctan2(dirs[:, 0], -dirs[:, 2]) % (2.0 * np.pi)
    i = np.minimum((phi / (2.0 * np.pi) * width).astype(np.int64), width - 1)
    j = np.minimum((theta / np.pi * height).astype(np.int64), height - 1)
    return i, j


def _perez(coef: np.ndarray, cos_theta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    a, b, c, d, e = coef
    # cos θ ≥ 1e-4 keeps B / cos θ finite at the horizon; with B < 0 the term is 0 there.
    return ((1.0 + a * np.exp(b / np.maximum(cos_theta, 1e-4)))
            * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2))


def zenith_values(turbidity: float, sun_zenith: float) -> tuple[float, float, float]:
    """(Y_z kcd/m², x_z, y_z) of Preetham [1] for turbidity T and sun zenith angle θ_s (rad)."""
    t = turbidity
    chi = (4.0 / 9.0 - t / 120.0) * (math.pi - 2.0 * sun_zenith)
    y_z = (4.0453 * t - 4.9710) * math.tan(chi) - 0.2155 * t + 2.4192
    tv = np.array([t * t, t, 1.0])
    sv = np.array([sun_zenith ** 3, sun_zenith ** 2, sun_zenith, 1.0])
    return y_z, float(tv @ _ZENITH_X @ sv), float(tv @ _ZENITH_Y @ sv)


def sky_radiance(dirs: np.ndarray, params: SkyParams) -> np.ndarray:
    """Preetham sky (no sun disc, no ground) along unit ``dirs`` (N, 3): (N, 3) linear sRGB, kcd/m².

    Valid for directions above the horizon (dirs[:, 1] ≥ 0); below it the value is that of the
    horizon and :func:`make_sky` replaces it by the ground.
    """
    p = params.checked()
    s = sun_direction(p.sun_elevation, p.sun_azimuth)
    theta_s = math.radians(90.0 - p.sun_elevation)
    coef = _PEREZ[:, :, 0] * p.turbidity + _PEREZ[:, :, 1]       # (3 quantities, 5)
    cos_t = np.clip(dirs[:, 1], 0.0, 1.0)
    gamma = np.arccos(np.clip(dirs @ s, -1.0, 1.0))
    zen = zenith_values(p.turbidity, theta_s)
    out = []
    for q in range(3):
        f0 = _perez(coef[q], np.array([1.0]), np.array([theta_s]))[0]
        out.append(zen[q] * _perez(coef[q], cos_t, gamma) / f0)
    big_y, x, y = out
    big_x = x / y * big_y
    big_z = (1.0 - x - y) / y * big_y
    rgb = np.stack([big_x, big_y, big_z], axis=1) @ _XYZ_TO_RGB.T
    return np.maximum(rgb, 0.0)


def sun_transmittance(elevation_deg: float, turbidity: float) -> np.ndarray:
    """Direct-beam transmittance of the atmosphere, (3,) for R, G, B (see module docstring)."""
    z = 90.0 - elevation_deg
    air_mass = 1.0 / (math.cos(math.radians(z)) + 0.50572 * (96.07995 - z) ** -1.6364)
    lam = np.asarray(RGB_WAVELENGTHS_UM)
    beta = 0.04608 * turbidity - 0.04586
    tau = 0.008735 * lam ** -4.08 + beta * lam ** -ANGSTROM_ALPHA
    return np.exp(-air_mass * tau)


def sun_solid_angle() -> float:
    """Ω_sun = 2π(1 − cos r), sr."""
    return 2.0 * math.pi * (1.0 - math.cos(math.radians(SUN_RADIUS_DEG)))


def _sun_cap_directions(s: np.ndarray, n: int) -> np.ndarray:
    """``n`` directions uniform over the sun's spherical cap around unit ``s`` (Vogel spiral)."""
    k = np.arange(n) + 0.5
    cos_a = 1.0 - (k / n) * (1.0 - math.cos(math.radians(SUN_RADIUS_DEG)))
    sin_a = np.sqrt(np.maximum(0.0, 1.0 - cos_a * cos_a))
    psi = k * math.pi * (3.0 - math.sqrt(5.0))
    helper = np.array([1.0, 0.0, 0.0]) if abs(s[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(s, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(s, e1)
    return (cos_a[:, None] * s + (sin_a * np.cos(psi))[:, None] * e1
            + (sin_a * np.sin(psi))[:, None] * e2)


def make_sky(width: int = 512, params: SkyParams | None = None, *,
             sun_disc: bool = True) -> tuple[np.ndarray, SkyInfo]:
    """Render the sky + sun + ground as a lat-long map, width × width/2.

    width : even, 8 … :data:`MAX_WIDTH`. sun_disc : splat the sun disc into the map (False:
    the sky and the ground without it — the ground still lit by it — for a lighting that keeps
    the sun as a light, :func:`sun_light`). Returns ((H, W, 3) float32 linear sRGB, luminance
    in kcd/m² × ``scale``; :class:`SkyInfo`).
    """
    p = (params or SkyParams()).checked()
    if int(width) != width or width < 8 or width > MAX_WIDTH or width % 2:
        raise ParameterError("{width} must be an even whole number from 8 to {hi}, "
                             "got {got}", hi=MAX_WIDTH, got=width)
    # Huge --scale/--sun-scale overflow float64 on the way (Inf, or Inf·0 = NaN for a black
    # ground): compute quietly and refuse the result in _check_float32.
    with np.errstate(over="ignore", invalid="ignore"):
        return _make_sky(int(width), p, sun_disc)


def sun_light(info: SkyInfo, params: SkyParams | None = None):
    """The sun of :func:`make_sky` as a light (conventions §7): its direction, its radiance ×
    ``scale`` and its solid angle Ω_sun, exactly what the disc splatted into the map carries
    (Σ ΔL Ω_pixel = L_sun Ω_sun). Returns :class:`~prt_cli.lights.Lights` (none when the sun
    has no radiance, ``sun_scale`` 0). Raises ParameterError when the scaled radiance is beyond
    what a lighting file holds (:data:`~prt_cli.conventions.MAX_RADIANCE`)."""
    from .conventions import MAX_RADIANCE
    from .lights import Lights

    p = (params or SkyParams()).checked()
    radiance = np.asarray(info.sun_radiance, dtype=np.float64) * p.scale
    if not np.any(radiance > 0):
        return Lights.none()
    if not np.all(radiance <= MAX_RADIANCE):
        raise ParameterError("{scale} {s:g} with {sun_scale} {ss:g} makes the sun's radiance "
                             "{peak:.3g}, beyond a lighting file's {hi:g}; lower them",
                             s=p.scale, ss=p.sun_scale, peak=float(radiance.max()),
                             hi=MAX_RADIANCE)
    return Lights(info.sun_direction[None], radiance[None], [info.sun_solid_angle])


def _check_float32(img: np.ndarray, p: SkyParams) -> None:
    """Refuse a map that is not finite or does not fit float32 (the EXR/HDR pixel type)."""
    finite = np.isfinite(img)
    peak = float(np.max(np.where(finite, img, 0.0))) if img.size else 0.0
    if not finite.all() or peak > FLOAT32_MAX:
        what = ("pixels non-finite (Inf/NaN)" if not finite.all()
                else f"the brightest pixel {peak:.3g}")
        raise ParameterError("{scale} {s:g} with {sun_scale} {ss:g} makes {what}, beyond "
                             "float32 ({hi:.3g}); lower them", s=p.scale, ss=p.sun_scale,
                             what=what, hi=FLOAT32_MAX)


def _make_sky(width: int, p: SkyParams, sun_disc: bool = True) -> tuple[np.ndarray, SkyInfo]:
    w, h = width, width // 2
    dirs = latlong_directions(w, h)
    omega_row = latlong_solid_angles(w, h)
    img = sky_radiance(dirs.reshape(-1, 3), p).reshape(h, w, 3)
    upper = dirs[:, :, 1] > 0.0
    s = sun_direction(p.sun_elevation, p.sun_azimuth)

    # Horizontal illuminance of the dome, from the map itself (what a renderer would see).
    cos_t = np.maximum(dirs[:, :, 1], 0.0) * upper
    e_sky = np.einsum("hwc,hw,h->c", img, cos_t, omega_row)
    omega_sun = sun_solid_angle()
    l_sun = (SOLAR_LUMINOUS_CONSTANT * 1e-3 / omega_sun) * sun_transmittance(
        p.sun_elevation, p.turbidity) * p.sun_scale
    e_sun = l_sun * omega_sun * max(s[1], 0.0)

    ground = np.asarray(p.ground_albedo) * (e_sky + e_sun) / math.pi
    img[~upper] = ground

    if p.sun_scale > 0 and sun_disc:
        cap = _sun_cap_directions(s, SUN_SAMPLES)
        i, j = latlong_pixel(cap, w, h)
        counts = np.bincount(j * w + i, minlength=w * h).reshape(h, w)
        share = counts * (omega_sun / SUN_SAMPLES) / omega_row[:, None]   # coverage × Ω_sun/Ω_px
        img += share[:, :, None] * l_sun
    img *= p.scale
    _check_float32(img, p)
    info = SkyInfo(s, l_sun, omega_sun, float(e_sky @ _LUMA), float(e_sun @ _LUMA),
                   zenith_values(p.turbidity, math.radians(90.0 - p.sun_elevation))[0])
    return img.astype(np.float32), info
