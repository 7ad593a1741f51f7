"""The pinhole camera of prt render: its frame, its rays, and automatic framing of a mesh.

Camera (conventions §6): ``look_at(origin, target, up)``, f = normalize(target − origin),
right = normalize(f × up), image up = right × f; ``fov`` is horizontal, in degrees; square
pixels; column i grows to the right, row 0 is the top. A ray through image point (x_px, y_px)
(pixels, x right, y down) looks along d ∝ f + x·tan(fov/2)·right + y·tan(fov/2)·(H/W)·up with
x = 2·x_px/W − 1, y = 1 − 2·y_px/H.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..conventions import MAX_CAMERA_COORDINATE
from ..errors import ParameterError


def format_vec(v) -> str:
    """``0,1,0``: a vector as the user would type it on the command line."""
    return ",".join(f"{float(c):.6g}" for c in np.asarray(v, dtype=np.float64).reshape(-1))


def _vec3(value, param: str) -> np.ndarray:
    """``value`` as a (3,) float64 vector; errors name the parameter ``param``."""
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError("{" + param + "} must be three finite numbers, got {got!r}",
                             got=value) from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError("{" + param + "} must be three finite numbers, got {got}",
                             got=format_vec(v))
    return v


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: position, orthonormal frame and horizontal field of view.

    origin : (3,) float64 world position. forward, right, up : (3,) float64 unit vectors,
    right-handed (right = forward × up). fov : horizontal field of view, degrees, in (0, 180).
    Build one with :func:`look_at` or :func:`frame_bounding_sphere`.
    """

    origin: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    fov: float

    def ray_dirs(self, width: int, height: int, px: np.ndarray, py: np.ndarray, *,
                 normalize: bool = True) -> np.ndarray:
        """Directions through image points (``px``, ``py``) in pixel units.

        ``px`` ∈ [0, W) grows right, ``py`` ∈ [0, H) grows down; (N,) float. Returns (N, 3)
        float32, unit when ``normalize`` (else f + x·right + y·up, which Embree accepts).
        """
        t = math.tan(math.radians(self.fov) / 2.0)
        x = ((px * (2.0 / width) - 1.0) * t).astype(np.float32)
        y = ((1.0 - py * (2.0 / height)) * (t * height / width)).astype(np.float32)
        f, r, u = (a.astype(np.float32) for a in (self.forward, self.right, self.up))
        d = x[:, None] * r
        d += y[:, None] * u
        d += f
        if normalize:
            d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d

    def row_dirs(self, width: int, height: int, row0: int, rows: int) -> np.ndarray:
        """Un-normalised directions through the pixel centres of rows [row0, row0 + rows).

        The same rays as :meth:`ray_dirs` at (i + ½, j + ½), built as (f + y_j·up) + x_i·right
        from one row and one column table. Returns (rows·W, 3) float32, row-major.
        """
        t = math.tan(math.radians(self.fov) / 2.0)
        x = (((np.arange(width) + 0.5) * (2.0 / width) - 1.0) * t).astype(np.float32)
        y = ((1.0 - (row0 + np.arange(rows) + 0.5) * (2.0 / height))
             * (t * height / width)).astype(np.float32)
        f, r, u = (a.astype(np.float32) for a in (self.forward, self.right, self.up))
        # Copy the column table into every row, then add the row term one component at a time:
        # long inner loops (W·3 and W) instead of numpy's slow length-3 broadcasts.
        d = np.empty((rows, width * 3), dtype=np.float32)
        d[:] = (x[:, None] * r).reshape(1, -1)
        d3 = d.reshape(rows, width, 3)
        row_term = y[:, None] * u + f
        for k in range(3):
            d3[:, :, k] += row_term[:, k, None]
        return d.reshape(-1, 3)

    def describe(self) -> str:
        o = ",".join(f"{c:.4g}" for c in self.origin)
        f = ",".join(f"{c:.3f}" for c in self.forward)
        return f"origin {o} looking along {f}, fov {self.fov:.4g}°"


def look_at(origin, target, up=(0.0, 1.0, 0.0), fov: float = 45.0) -> Camera:
    """Camera at ``origin`` looking at ``target`` (conventions §6).

    origin, target, up : (3,) float, world units. fov : horizontal, degrees, 0 < fov < 180.
    Raises ``ParameterError`` when origin = target, when up is zero or parallel to the view
    direction, for a coordinate beyond ``MAX_CAMERA_COORDINATE`` or for a field of view out of range.
    """
    o = _vec3(origin, "origin")
    t = _vec3(target, "target")
    u = _vec3(up, "up")
    # Beyond the scene's coordinate limit the view direction itself overflows (1e300 − 0 is
    # fine, its square is not), and every later message would be about a symptom.
    for param, v in (("target", t), ("origin", o)):   # an automatic origin follows the target
        if np.abs(v).max() > MAX_CAMERA_COORDINATE:
            raise ParameterError("{" + param + "} {got} is out of range: coordinates must be "
                                 "within ±{limit:.3g} (float32 ray casting)",
                                 got=format_vec(v), limit=MAX_CAMERA_COORDINATE)
    fov = float(fov)
    if not (0.0 < fov < 180.0):
        raise ParameterError("{fov} must be between 0 and 180 degrees (horizontal), got {got:g}",
                             got=fov)
    f = t - o
    n = float(np.linalg.norm(f))
    if n == 0.0:
        raise ParameterError("{origin} and {target} are the same point {point}",
                             point=format_vec(o))
    f /= n
    r = np.cross(f, u)
    rn = float(np.linalg.norm(r))
    if rn < 1e-9 * max(1.0, float(np.linalg.norm(u))):
        raise ParameterError("{up} {got} is zero or parallel to the view direction "
                             "{forward}; pick another up vector", got=format_vec(u),
                             forward=format_vec(f))
    r /= rn
    return Camera(o, f, r, np.cross(r, f), fov)


def bounding_sphere(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere enclosing all ``vertices`` (V, 3): centre of the bounding box, farthest vertex.

    Always enclosing, and at most √3 times the radius of the minimal sphere (a cube's
    corners). Returns ((3,) float64 centre, radius).
    """
    v = np.asarray(vertices, dtype=np.float64)
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    r = float(np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))))
    return c, r


#: Default viewing direction of the automatic framing (from the mesh towards the camera):
#: from the front (+z, the environment's front, conventions §1), 20° above the horizon.
AUTO_VIEW = (0.0, math.sin(math.radians(20.0)), math.cos(math.radians(20.0)))
AUTO_FOV = 40.0
#: Fraction of the narrower half field of view the bounding sphere may fill.
AUTO_MARGIN = 1.05


def frame_bounding_sphere(vertices, width: int, height: int, *, fov: float = AUTO_FOV,
                          view=AUTO_VIEW, up=(0.0, 1.0, 0.0)) -> Camera:
    """Camera that fits the bounding sphere of ``vertices`` into a ``width``×``height`` image.

    The camera sits on the ray ``centre + s·view`` (``view`` from the mesh towards the camera,
    default: front, 20° above the horizon) at the distance where the sphere fills the narrower
    of the horizontal and vertical fields of view (with a 5 % margin), looking at the centre.
    ``fov`` : horizontal, degrees.
    """
    c, r = bounding_sphere(vertices)
    r = max(r, 1e-6)
    half_h = math.radians(fov) / 2.0
    half_v = math.atan(math.tan(half_h) * height / width)
    dist = AUTO_MARGIN * r / math.sin(min(half_h, half_v))
    w = _vec3(view, "view")
    w /= np.linalg.norm(w)
    return look_at(c + dist * w, c, up, fov)


def resolve_camera(vertices, width: int, height: int, *, origin=None, target=None,
                   up=(0.0, 1.0, 0.0), fov: float = AUTO_FOV) -> Camera:
    """The camera of ``prt render`` (and ``prt view``) from the user's optional choices.

    Neither ``origin`` nor ``target``: :func:`frame_bounding_sphere`. Only ``target``: the
    automatic camera moved so that it looks at ``target`` from the same offset. Only
    ``origin``: looking at the bounding sphere's centre. ``fov`` horizontal, degrees.
    """
    if origin is None:
        auto = frame_bounding_sphere(vertices, width, height, fov=fov, up=up)
        if target is None:
            return auto
        centre, _ = bounding_sphere(vertices)
        return look_at(auto.origin - centre + _vec3(target, "target"), target, up, fov)
    return look_at(origin, target if target is not None else bounding_sphere(vertices)[0],
                   up, fov)
