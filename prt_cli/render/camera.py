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
    target : (3,) the point it was aimed at (what an orbit turns about), or None.
    Build one with :func:`look_at` or :func:`frame_vertices`.
    """

    origin: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    fov: float
    target: np.ndarray | None = None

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
    return Camera(o, f, r, np.cross(r, f), fov, t)


def bounding_sphere(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere enclosing all ``vertices`` (V, 3): centre of the bounding box, farthest vertex.

    Always enclosing, and at most √3 times the radius of the minimal sphere (a cube's
    corners). Returns ((3,) float64 centre, radius).
    """
    v = np.asarray(vertices, dtype=np.float64)
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    r = float(np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))))
    return c, r


#: The automatic camera's direction (from the mesh towards the camera), as azimuth and
#: elevation in degrees: a three-quarter view, 30° round from the front (+z, the
#: environment's front, conventions §1) towards −x and 20° above the horizon — the view a
#: product shot or a turntable's first frame takes, which shows two sides and the top.
AUTO_AZIMUTH, AUTO_ELEVATION = -30.0, 20.0
AUTO_FOV = 40.0
#: How much larger than the mesh's projection the frame is (each side): 5 %.
AUTO_MARGIN = 1.05


def view_direction(azimuth: float, elevation: float) -> np.ndarray:
    """Unit (3,) direction at ``azimuth`` degrees round +y from +z towards +x and
    ``elevation`` degrees above the horizon (the azimuth and elevation of conventions §7's
    lights: ``prt info`` prints them the same way)."""
    from ..lights import direction_from_azimuth_elevation

    return direction_from_azimuth_elevation(float(azimuth), float(elevation))[0]


AUTO_VIEW = tuple(view_direction(AUTO_AZIMUTH, AUTO_ELEVATION))


def parse_camera(text) -> tuple[float, float] | None:
    """``--camera``: ``auto`` (None: :data:`AUTO_AZIMUTH`, :data:`AUTO_ELEVATION`) or
    ``AZIMUTH,ELEVATION`` in degrees (elevation within ±90) → (azimuth, elevation)."""
    s = str(text).strip().lower()
    if s == "auto":
        return None
    parts = s.split(",")
    try:
        az, el = (float(v) for v in parts)
    except ValueError:
        raise ParameterError("{camera} must be auto or AZIMUTH,ELEVATION in degrees (e.g. "
                             "-30,20), got {got!r}", got=text) from None
    if not (math.isfinite(az) and math.isfinite(el) and abs(el) < 90.0):
        raise ParameterError("{camera} AZIMUTH,ELEVATION must be finite degrees with the "
                             "elevation between -90 and 90 (exclusive), got {got!r}", got=text)
    return az, el


def frame_bounding_sphere(vertices, width: int, height: int, *, fov: float = AUTO_FOV,
                          view=AUTO_VIEW, up=(0.0, 1.0, 0.0)) -> Camera:
    """Camera that fits the bounding sphere of ``vertices`` into a ``width``×``height`` image.

    The camera sits on the ray ``centre + s·view`` (``view`` from the mesh towards the camera)
    at the distance where the sphere fills the narrower of the horizontal and vertical fields
    of view (with a 5 % margin), looking at the centre: the mesh stays in the frame seen from
    any direction (a camera orbit). ``fov`` : horizontal, degrees.
    """
    c, r = bounding_sphere(vertices)
    r = max(r, 1e-6)
    half_h = math.radians(fov) / 2.0
    half_v = math.atan(math.tan(half_h) * height / width)
    dist = AUTO_MARGIN * r / math.sin(min(half_h, half_v))
    w = _vec3(view, "view")
    w /= np.linalg.norm(w)
    return look_at(c + dist * w, c, up, fov)


def frame_vertices(vertices, width: int, height: int, *, fov: float = AUTO_FOV,
                   view=AUTO_VIEW, up=(0.0, 1.0, 0.0)) -> Camera:
    """Camera along ``view`` (from the mesh towards the camera) that fits the mesh itself,
    not its bounding sphere, into a ``width``×``height`` image: every vertex inside the
    frame with :data:`AUTO_MARGIN`, the projection centred, as close as that allows.

    With the camera at c + d·w looking at c, a vertex at x, y (along the image's right and
    up) and z (along w) from c is in the frame when d ≥ z + m|x|/tan(h) and
    d ≥ z + m|y|/tan(v) (h, v the half fields of view, m the margin): d is the largest of
    those bounds over the vertices. The target c starts at the bounding box's centre and is
    moved twice across the view to the middle of the vertices' projected extent. A mesh too
    flat to bound a distance (a single point) falls back to :func:`frame_bounding_sphere`.
    ``fov`` : horizontal, degrees.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    w = _vec3(view, "view")
    w /= np.linalg.norm(w)
    base = look_at(w, np.zeros(3), up, fov)         # the frame's axes only
    r_axis, u_axis = base.right, base.up
    t_h = math.tan(math.radians(fov) / 2.0)
    t_v = t_h * height / width
    centre, radius = bounding_sphere(v)
    if radius <= 0:
        return frame_bounding_sphere(v, width, height, fov=fov, view=w, up=up)
    c = centre.copy()
    dist = 0.0
    for _ in range(3):
        q = v - c
        x, y, z = q @ r_axis, q @ u_axis, q @ w
        dist = _fit_distance(q, r_axis, u_axis, w, t_h, t_v)
        depth = np.maximum(dist - z, 1e-9 * radius)
        sx, sy = x / depth, y / depth                   # tangents of the vertices' angles
        # Move the target to the middle of the projected extent, at the target's depth.
        c = c + r_axis * (0.5 * (sx.max() + sx.min()) * dist) \
              + u_axis * (0.5 * (sy.max() + sy.min()) * dist)
    dist = _fit_distance(v - c, r_axis, u_axis, w, t_h, t_v)
    if not (math.isfinite(dist) and dist > 0):
        return frame_bounding_sphere(v, width, height, fov=fov, view=w, up=up)
    return look_at(c + dist * w, c, up, fov)


def _fit_distance(q: np.ndarray, right, up, back, t_h: float, t_v: float) -> float:
    """How far back along ``back`` (unit) from the target a camera of half-angle tangents
    t_h, t_v must stand for points ``q`` (N, 3, relative to the target) to fit its frame with
    :data:`AUTO_MARGIN` to spare: the largest z + margin·|x|/t_h, z + margin·|y|/t_v."""
    x, y, z = q @ right, q @ up, q @ back
    return float(max(np.max(z + AUTO_MARGIN * np.abs(x) / t_h),
                     np.max(z + AUTO_MARGIN * np.abs(y) / t_v)))


def resolve_camera(vertices, width: int, height: int, *, origin=None, target=None,
                   up=(0.0, 1.0, 0.0), fov: float = AUTO_FOV, direction=None) -> Camera:
    """The camera of ``prt render`` (and ``prt view``) from the user's optional choices.

    direction : (azimuth, elevation) degrees of the automatic camera (``--camera``; None:
    :data:`AUTO_AZIMUTH`, :data:`AUTO_ELEVATION`). Neither ``origin`` nor ``target``:
    :func:`frame_vertices` from that direction. Only ``target``: the automatic camera moved
    so that it looks at ``target`` from the same offset. Only ``origin``: looking at the
    bounding sphere's centre. ``fov`` horizontal, degrees.
    """
    view = AUTO_VIEW if direction is None else view_direction(*direction)
    if origin is None:
        auto = frame_vertices(vertices, width, height, fov=fov, view=view, up=up)
        if target is None:
            return auto
        aim = auto.origin + auto.forward * float(np.dot(
            bounding_sphere(vertices)[0] - auto.origin, auto.forward))
        return look_at(auto.origin - aim + _vec3(target, "target"), target, up, fov)
    return look_at(origin, target if target is not None else bounding_sphere(vertices)[0],
                   up, fov)


def frame_orbit(vertices, width: int, height: int, frames: int, axis, *,
                fov: float = AUTO_FOV, direction=None, up=(0.0, 1.0, 0.0),
                target=None) -> Camera:
    """The first camera of an orbit turntable (``prt render --orbit``): every one of its
    ``frames`` views, the camera turned about ``axis`` (unit (3,)) through the target,
    holds the whole mesh.

    The target is ``target`` or the bounding box's centre; the camera starts in the
    automatic direction (``direction`` = (azimuth, elevation) degrees, None:
    :data:`AUTO_AZIMUTH`, :data:`AUTO_ELEVATION`) at the largest distance any frame's view
    needs by :func:`frame_vertices`'s bound (with the target held fixed, so the orbit turns
    about it).
    """
    from ..rotation import rotation_from_axis_angle

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    c = bounding_sphere(v)[0] if target is None else _vec3(target, "target")
    w0 = AUTO_VIEW if direction is None else view_direction(*direction)
    w0 = np.asarray(w0, dtype=np.float64)
    t_h = math.tan(math.radians(fov) / 2.0)
    t_v = t_h * height / width
    dist = 0.0
    q = v - c
    for k in range(int(frames)):
        spin = rotation_from_axis_angle(axis, 360.0 * k / frames)
        frame = look_at(spin @ w0, np.zeros(3), spin @ np.asarray(up, np.float64), fov)
        dist = max(dist, _fit_distance(q, frame.right, frame.up, -frame.forward, t_h, t_v))
    if not (math.isfinite(dist) and dist > 0):
        return frame_bounding_sphere(v, width, height, fov=fov, view=w0, up=up)
    return look_at(c + dist * w0, c, up, fov)
