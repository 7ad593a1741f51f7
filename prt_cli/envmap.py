"""Environment maps in every layout of CONVENTIONS §3, and their exact projection onto SH.

Layouts (pixel (i, j) = column i, row j, row 0 at the top; pixel centres at (i+½, j+½)):

- ``latlong``  W:H = 2:1, θ = π v, φ = 2π u, ω = (sin φ sin θ, cos θ, −cos φ sin θ);
- ``angular``  Debevec light probe, square, θ = π r, ω = (−(a/r) sin θ, (b/r) sin θ, cos θ);
- ``vcross``   HDRShop vertical cross 3:4; ``hcross`` horizontal cross 4:3;
- ``faces``    a folder of six square images ``posx negx posy negy posz negz`` (or
  ``px nx py ny pz nz``), read as three.js reads a cube texture.

Every layout is the same world (+y up, front +z), so one probe stored in any layout gives the
same lighting (tested on Debevec's campus probe, angular vs. cross). An alpha channel is
ignored: the radiance is the colour as stored (for EXR, premultiplied: the map over black).

Projection (CONVENTIONS §5): l_i = ∫ L(ω) Y_i(ω) dω. Pixel values are radiance samples at the
pixel centres. prt first turns them into pixel averages — a deconvolution that is exact along
φ for the lat-long (per Fourier mode) and accurate to O(h⁴) elsewhere (the 5-point stencil
L − Δ_h L / 24 with zero-flux edges, h = pixel size; it leaves constants unchanged) — and then
integrates the resulting pixel-constant function exactly over each pixel's patch of the sphere:

    l_i = Σ_p L̄_p ∫_{patch p} Y_i(ω) dω.

Hence the weights of Y_00 are the exact per-pixel solid angles (sum 4π to rounding, every layout
and size), a constant map gives exactly √(4π)·value and zeros (white furnace, exact by
construction because the patches tile the sphere), and a band-limited map sampled at the pixel
centres comes back to ~1e-6 relative at the smallest sizes the tests use (a plain
"solid angle × Y at the centre" rule has O(h²) errors, ~1e-4 at 256 rows).

- Lat-long is separable [1]: the patch integral of Y_lm factors into a row integral of the
  normalised associated Legendre function (Gauss–Legendre, 8 nodes per row: exact to rounding)
  and a column sum of cos/sin mφ. The projection is a float32 matrix product of a
  (n(n+1)/2, H) Legendre table (the θ-deconvolution is folded into the table: the stencil is
  symmetric) with the image seen as (H, 3W) — no transpose or float64 copy of the image —
  followed by a small DFT over the W columns for m < n only. One pass of min/max validates the pixels; nothing evaluates n²
  functions per pixel. The result is in a frame whose
  polar axis is the lat-long's pole (+y); one exact SH rotation (Ivanic–Ruedenberg,
  :mod:`prt_cli.rotation`; this frame change is a reflection, det −1) takes it to prt's
  +z-polar basis, and any ``rotation`` is folded into that one step.
- Cube faces, crosses and the angular map are square grids whose pixel→direction maps commute
  with the eight symmetries of the square (each acting on ω as a fixed orthogonal 3×3 matrix
  G). The patch integrals are evaluated (tensor Gauss–Legendre inside each pixel, enough nodes
  for ~1e-9 relative accuracy) on one eighth of one grid only, and the other seven eighths —
  and, for cubes, the other five faces — are reached through exact SH rotations D(G):
  Σ_p W(gp) L(gp) = D(G) Σ_p W(p) L(gp). The work is a blocked float64 matrix product of the
  basis (n², pixels/8) with the gathered pixels (pixels/8, 3 × faces), eight times.
- Angular map: patches are pixel squares clipped to the disc r ≤ 1 (exact sub-quadrature along
  the circle). Pixels whose centre lies outside the disc are unused (CONVENTIONS §3); the small
  in-disc slivers of their squares are folded into the nearest used pixel inward, so the used
  pixels tile the whole sphere and the solid angles still sum to 4π.

References
[1] J. R. Driscoll, D. M. Healy, "Computing Fourier transforms and convolutions on the
    2-sphere", Adv. Appl. Math. 15, 1994 (separation of variables on equiangular grids).
[2] P. Debevec, "Light probe image gallery" (angular map format), and HDRShop's cross layout.
[3] R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment
    Maps", SIGGRAPH 2001.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import sh, texture
from .parallel import available_cores, blas_threads
from .errors import InputError, ParameterError
from .imageio import INPUT_EXTENSIONS, read_image_info
from .rotation import sh_rotation_blocks

#: Canonical layout names (``--layout``).
LAYOUTS = ("latlong", "angular", "vcross", "hcross", "faces")
#: Human-readable names, for messages and metadata.
LAYOUT_TITLES = {"latlong": "lat-long", "angular": "angular map", "vcross": "vertical cross",
                 "hcross": "horizontal cross", "faces": "cube-face folder"}
_ALIASES = {
    "latlong": "latlong", "lat-long": "latlong", "latlon": "latlong", "equirect": "latlong",
    "equirectangular": "latlong", "angular": "angular", "probe": "angular",
    "angular-map": "angular", "vcross": "vcross", "vertical-cross": "vcross",
    "hcross": "hcross", "horizontal-cross": "hcross", "faces": "faces", "cube": "faces",
    "cubemap": "faces", "cube-faces": "faces",
}

#: Face order used everywhere in prt, with the two accepted naming schemes.
FACE_NAMES = ("posx", "negx", "posy", "negy", "posz", "negz")
FACE_SHORT_NAMES = ("px", "nx", "py", "ny", "pz", "nz")

_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])

#: Cube-face folder (CONVENTIONS §3): face → (centre C, column direction S, row direction T).
FACE_TABLE = {
    "posx": (-_X, -_Z, -_Y),
    "negx": (_X, _Z, -_Y),
    "posy": (_Y, -_X, _Z),
    "negy": (-_Y, -_X, -_Z),
    "posz": (_Z, -_X, -_Y),
    "negz": (-_Z, _X, -_Y),
}
#: Vertical cross: face → (slot row, slot column, C, R, D).
VCROSS_SLOTS = {
    "posy": (0, 1, _Y, -_X, _Z),
    "negx": (1, 0, _X, _Z, -_Y),
    "posz": (1, 1, _Z, -_X, -_Y),
    "posx": (1, 2, -_X, -_Z, -_Y),
    "negy": (2, 1, -_Y, -_X, -_Z),
    "negz": (3, 1, -_Z, -_X, _Y),  # stored upside down
}
#: Horizontal cross: +x, +z, −x, −z upright in row 1; +y above and −y below the +z face.
HCROSS_SLOTS = {
    "posy": (0, 1, _Y, -_X, _Z),
    "negx": (1, 0, _X, _Z, -_Y),
    "posz": (1, 1, _Z, -_X, -_Y),
    "posx": (1, 2, -_X, -_Z, -_Y),
    "negz": (1, 3, -_Z, _X, -_Y),
    "negy": (2, 1, -_Y, -_X, -_Z),
}
# (the face *names* in the cross tables follow the folder naming: the folder's posx face is the
# world's −x side, so "posx" in both tables is the same picture.)

#: Lat-long frame change: local coordinates (x', y', z') = (−z, x, y) put the pole (+y) on z'
#: and make the local azimuth equal the lat-long φ. det = −1 (a reflection).
_LATLONG_FRAME = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
#: Gauss–Legendre nodes per lat-long row for the row integral of Λ_lm sin θ: the integrand is
#: analytic on a row of width π/H, so 8 nodes are exact to rounding for any H ≥ 16 bands.
_LATLONG_ROW_NODES = 8
#: Target relative accuracy of the per-pixel sub-quadrature of the square-grid layouts.
_SUBQUAD_TOL = 1e-9
#: Gauss–Legendre nodes per axis for angular-map pixels cut by the disc boundary.
_BOUNDARY_NODES = 8
#: Pixels per block in the blocked basis evaluation (keeps the (n², block) basis in cache).
_BLOCK = 4096


# --------------------------------------------------------------------------- data model

@dataclass
class Face:
    """One square face: ``pixels`` (N, N, 3) float32 (possibly a view into a cross image) and
    its frame: pixel (i, j) looks along normalize(C + (2s−1) S + (2t−1) T), s = (i+½)/N,
    t = (j+½)/N."""

    name: str
    pixels: np.ndarray
    C: np.ndarray
    S: np.ndarray
    T: np.ndarray
    source: str = ""

    @property
    def size(self) -> int:
        return self.pixels.shape[0]

    @property
    def frame(self) -> np.ndarray:
        """(3, 3) orthogonal matrix [S T C]: world direction = frame @ (a, b, 1)/‖·‖."""
        return np.stack([self.S, self.T, self.C], axis=1)


@dataclass
class EnvMap:
    """An environment map as read, validated and (optionally) sanitised.

    ``layout`` is one of :data:`LAYOUTS`. Single-image layouts keep ``image`` (H, W, 3) float32
    linear radiance; cube layouts (``faces``, ``vcross``, ``hcross``) also list their six
    :class:`Face` s (views into ``image`` for the crosses). ``sanitized`` counts the pixels
    that were NaN/Inf (``nan_inf``) or negative (``negative``) and were clamped to 0.
    """

    layout: str
    path: str
    image: np.ndarray | None = None
    faces: list = field(default_factory=list)
    encoding: str = "linear"
    sanitized: dict = field(default_factory=lambda: {"nan_inf": 0, "negative": 0})
    files: tuple = ()

    @property
    def width(self) -> int:
        return self.image.shape[1] if self.image is not None else self.faces[0].size

    @functools.cached_property
    def _face_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C, S, T) as (6, 3) arrays and the face pixels stacked (6, N, N, 3), built once:
        render looks the background up for every chunk of every frame."""
        return (np.stack([f.C for f in self.faces]), np.stack([f.S for f in self.faces]),
                np.stack([f.T for f in self.faces]), np.stack([f.pixels for f in self.faces]))

    @property
    def height(self) -> int:
        return self.image.shape[0] if self.image is not None else self.faces[0].size

    @property
    def n_pixels(self) -> int:
        """Pixels that carry radiance (used pixels of the layout)."""
        if self.layout == "latlong":
            return self.width * self.height
        if self.layout == "angular":
            return int(_angular_used_mask(self.width).sum())
        return 6 * self.faces[0].size ** 2

    def describe(self) -> str:
        if self.layout == "faces":
            n = self.faces[0].size
            return f"{LAYOUT_TITLES['faces']}, 6 faces of {n}x{n}"
        return f"{LAYOUT_TITLES[self.layout]} {self.width}x{self.height}"

    # ---------------------------------------------------------------- reference quadrature

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every used pixel as a quadrature point: the slow, obvious reference.

        Returns ``dirs`` (N, 3) float64 unit world directions of the pixel centres,
        ``solid_angle`` (N,) float64 steradians (exact per-pixel solid angles, sum 4π), and
        ``radiance`` (N, 3) float32. For the angular map, a pixel's solid angle includes the
        slivers folded into it (see the module docstring). See :meth:`iter_samples` for a
        region-by-region version that needs less memory.
        """
        parts = list(self.iter_samples())
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))

    def iter_samples(self):
        """Yield (dirs, solid_angle, radiance) like :meth:`samples`, one face or row block at
        a time (at most ~1 M pixels per part)."""
        if self.layout == "latlong":
            h, w = self.image.shape[:2]
            om_rows = latlong_row_solid_angles(w, h)
            step = max(1, (1 << 20) // w)
            for r0 in range(0, h, step):
                r1 = min(h, r0 + step)
                v = (np.arange(r0, r1) + 0.5) / h
                u = (np.arange(w) + 0.5) / w
                dirs = latlong_dir(u[None, :], v[:, None]).reshape(-1, 3)
                yield dirs, np.repeat(om_rows[r0:r1], w), self.image[r0:r1].reshape(-1, 3)
            return
        if self.layout == "angular":
            n = self.width
            quad = _angular_quadrature(n, _subquad_nodes(2.0 * np.pi / n, 4))
            om = quad.pixel_solid_angles()
            used = om > 0
            yield (angular_directions(n).reshape(-1, 3)[used], om[used],
                   self.image.reshape(-1, 3)[used])
            return
        for f in self.faces:
            n = f.size
            yield (face_directions(f, n).reshape(-1, 3), cube_texel_solid_angles(n).reshape(-1),
                   np.ascontiguousarray(f.pixels).reshape(-1, 3))

    # ---------------------------------------------------------------- lookup

    def lookup(self, dirs: np.ndarray, *, filter: str = "bilinear") -> np.ndarray:
        """Radiance seen along world directions ``dirs`` (N, 3) (unit) → (N, 3) float32.

        ``filter`` is ``"bilinear"`` (default) or ``"nearest"``. Works for every layout (render
        backgrounds, contact sheets). Cube faces are filtered within a face (edges clamp).
        """
        if filter not in ("bilinear", "nearest"):
            raise ParameterError(f"filter must be bilinear or nearest, got {filter!r}")
        sampler = texture.nearest if filter == "nearest" else texture.bilinear
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        nrm = np.linalg.norm(d, axis=1, keepdims=True)
        d = d / np.where(nrm > 0, nrm, 1.0)
        x, y, z = d[:, 0], d[:, 1], d[:, 2]
        if self.layout == "latlong":
            h, w = self.image.shape[:2]
            phi = np.mod(np.arctan2(x, -z), 2.0 * np.pi)
            theta = np.arccos(np.clip(y, -1.0, 1.0))
            px = phi / (2.0 * np.pi) * w - 0.5
            py = theta / np.pi * h - 0.5
            return sampler(self.image, px, py, wrap_x=True)
        if self.layout == "angular":
            n = self.width
            theta = np.arccos(np.clip(z, -1.0, 1.0))
            r = theta / np.pi
            st = np.hypot(x, y)
            safe = st > 1e-12
            a = np.where(safe, -r * x / np.where(safe, st, 1.0), 0.0)
            b = np.where(safe, r * y / np.where(safe, st, 1.0), np.where(z < 0, -1.0, 0.0))
            px = (a + 1.0) * n / 2.0 - 0.5
            py = (1.0 - b) * n / 2.0 - 0.5
            return sampler(self.image, px, py)
        cs, s_all, t_all, stack = self._face_table
        proj = d @ cs.T                                   # (N, 6)
        fi = np.argmax(proj, axis=1)
        ss = s_all[fi]
        ts = t_all[fi]
        dc = proj[np.arange(d.shape[0]), fi]
        a = np.einsum("ij,ij->i", d, ss) / dc
        b = np.einsum("ij,ij->i", d, ts) / dc
        n = self.faces[0].size
        px = (a + 1.0) * n / 2.0 - 0.5
        py = (b + 1.0) * n / 2.0 - 0.5
        return sampler(stack, px, py, layer=fi)


# --------------------------------------------------------------------------- geometry

def latlong_dir(u, v) -> np.ndarray:
    """Lat-long texture coordinates (u, v) ∈ [0, 1]² → unit directions (..., 3) float64:
    θ = πv, φ = 2πu, ω = (sin φ sin θ, cos θ, −cos φ sin θ) (CONVENTIONS §3)."""
    u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64))
    phi = 2.0 * np.pi * u
    theta = np.pi * v
    st = np.sin(theta)
    return np.stack([np.sin(phi) * st, np.cos(theta), -np.cos(phi) * st], axis=-1)


def angular_dir(a, b) -> np.ndarray:
    """Angular-map disc coordinates (a right, b up; r = √(a²+b²) ≤ 1) → unit directions
    (..., 3): θ = πr, ω = (−(a/r) sin θ, (b/r) sin θ, cos θ) (CONVENTIONS §3)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return _angular_dir(a, b)


def latlong_directions(width: int, height: int) -> np.ndarray:
    """Pixel-centre directions of a lat-long map, (H, W, 3) float64 (CONVENTIONS §3)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    return latlong_dir(u[None, :], v[:, None])


def latlong_row_solid_angles(width: int, height: int) -> np.ndarray:
    """Exact solid angle of one pixel of each row, (H,) float64: (2π/W)(cos θ_j − cos θ_j+1)."""
    j = np.arange(height)
    return (2.0 * np.pi / width) * (np.cos(np.pi * j / height) - np.cos(np.pi * (j + 1) / height))


def angular_directions(n: int) -> np.ndarray:
    """Pixel-centre directions of an n×n angular map, (n, n, 3) float64 (also for r > 1)."""
    a = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    b = 1.0 - 2.0 * (np.arange(n) + 0.5) / n
    aa, bb = np.meshgrid(a, b)
    return _angular_dir(aa, bb)


def _angular_dir(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    r = np.hypot(a, b)
    theta = np.pi * r
    # sin(πr)/r → π at the centre
    k = np.where(r > 1e-12, np.sin(theta) / np.where(r > 1e-12, r, 1.0), np.pi)
    return np.stack([-a * k, b * k, np.cos(theta)], axis=-1)


def _angular_jacobian(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """dω / (da db) of the angular map: π sin(πr)/r (π² at the centre)."""
    r = np.hypot(a, b)
    return np.where(r > 1e-12, np.pi * np.sin(np.pi * r) / np.where(r > 1e-12, r, 1.0), np.pi ** 2)


def face_directions(face: Face, n: int | None = None) -> np.ndarray:
    """Pixel-centre directions of a face, (N, N, 3) float64."""
    n = face.size if n is None else n
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    aa, bb = np.meshgrid(c, c)  # aa along columns (S), bb along rows (T)
    d = face.C + aa[..., None] * face.S + bb[..., None] * face.T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def cube_texel_solid_angles(n: int) -> np.ndarray:
    """Exact solid angle of every texel of an n×n cube face, (n, n) float64.

    With f(x, y) = atan2(xy, √(x²+y²+1)) on the face's [−1, 1]² corner coordinates,
    Ω = f(x1, y1) − f(x0, y1) − f(x1, y0) + f(x0, y0). Six faces sum to 4π.
    """
    e = 2.0 * np.arange(n + 1) / n - 1.0
    ex, ey = np.meshgrid(e, e)
    f = np.arctan2(ex * ey, np.sqrt(ex * ex + ey * ey + 1.0))
    return f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]


@functools.lru_cache(maxsize=4)
def _angular_used_mask(n: int) -> np.ndarray:
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    aa, bb = np.meshgrid(c, c)
    return (aa * aa + bb * bb) <= 1.0


# --------------------------------------------------------------------------- loading

def canonical_layout(name: str | None) -> str | None:
    """``None``/"auto" → None; an alias → its canonical name; else ParameterError."""
    if name is None or str(name).lower() == "auto":
        return None
    key = str(name).lower()
    if key not in _ALIASES:
        raise ParameterError(f"--layout must be one of auto, {', '.join(LAYOUTS)}, got {name!r}")
    return _ALIASES[key]


def detect_layout(width: int, height: int) -> str | None:
    """Layout from the aspect ratio, or None if it fits none."""
    if width == 2 * height:
        return "latlong"
    if width == height:
        return "angular"
    if 4 * width == 3 * height and width % 3 == 0:
        return "vcross"
    if 3 * width == 4 * height and width % 4 == 0:
        return "hcross"
    return None


def _find_faces(folder: Path) -> dict[str, Path]:
    entries = {}
    try:
        for p in folder.iterdir():
            if p.is_file() and p.suffix.lower() in INPUT_EXTENSIONS:
                entries.setdefault(p.stem.lower(), []).append(p)
    except OSError as exc:  # an unreadable folder: one line, not a traceback
        raise InputError(f"cannot read the face folder ({exc.strerror or exc})", folder) from None
    found = {}
    missing = []
    for long, short in zip(FACE_NAMES, FACE_SHORT_NAMES):
        cands = entries.get(long, []) + entries.get(short, [])
        if not cands:
            missing.append(long)
        elif len(cands) > 1:
            names = " and ".join(sorted(c.name for c in cands))
            raise InputError(f"face folder has more than one {long} image ({names})", folder)
        else:
            found[long] = cands[0]
    if missing:
        raise InputError(f"face folder is missing {', '.join(missing)} (expected six images named "
                         "posx negx posy negy posz negz or px nx py ny pz nz)", folder)
    return found


def input_files(path) -> list[Path]:
    """The files ``prt project`` reads for ``path``: the path itself and, for a face folder,
    its six face images (none when the folder is not a complete face set; reading it then
    fails with the reason). For refusing outputs that would overwrite an input."""
    p = Path(path)
    files = [p]
    if p.is_dir():
        try:
            files += list(_find_faces(p).values())
        except InputError:
            pass
    return files


def _rgb(pixels: np.ndarray) -> np.ndarray:
    """(H, W, C) float32 → (H, W, 3) contiguous: grey is repeated, alpha and extras dropped."""
    c = pixels.shape[2]
    if c == 3:
        return np.ascontiguousarray(pixels)
    if c < 3:
        return np.ascontiguousarray(np.repeat(pixels[:, :, :1], 3, axis=2))
    return np.ascontiguousarray(pixels[:, :, :3])


def load_envmap(path, *, layout: str | None = None, gamma: float | None = None,
                sanitize: bool = False) -> EnvMap:
    """Read an environment map (image file or cube-face folder) and validate it.

    ``layout`` : one of :data:`LAYOUTS` (aliases accepted) or None/"auto" to detect it from the
    aspect ratio (2:1 lat-long, 1:1 angular, 3:4 vertical cross, 4:3 horizontal cross) or from
    a folder. ``gamma`` : decode 8-bit images with a power law instead of sRGB.
    ``sanitize`` : clamp NaN/Inf and negative pixels to 0 (counted in ``EnvMap.sanitized``)
    instead of refusing the map. Raises :class:`~prt_cli.errors.InputError` naming the file and
    the problem for a missing/unreadable file, a size that does not fit the layout, a face
    folder with a missing or differently-sized face, or invalid pixels.
    """
    lay = canonical_layout(layout)
    p = Path(path)
    if not p.exists():
        raise InputError("no such file or folder", path)
    if p.is_dir():
        if lay not in (None, "faces"):
            raise InputError(f"is a folder; --layout {lay} expects an image file "
                             "(folders are read as cube faces)", path)
        env = _load_faces(p, gamma)
    else:
        if lay == "faces":
            raise InputError("--layout faces expects a folder of six face images, got a file",
                             path)
        pixels, info = read_image_info(p, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if lay is None:
            lay = detect_layout(w, h)
            if lay is None:
                raise InputError(
                    f"cannot tell the layout of a {w}x{h} image (lat-long is 2:1, angular 1:1, "
                    "vertical cross 3:4, horizontal cross 4:3); pass --layout", path)
        _check_shape(lay, w, h, path)
        img = _rgb(pixels)
        env = EnvMap(layout=lay, path=str(p), image=img, encoding=info["encoding"],
                     files=(str(p),))
        if lay in ("vcross", "hcross"):
            env.faces = _cross_faces(img, lay, str(p))
    env.sanitized = _validate(env, sanitize)
    return env


def _check_shape(lay: str, w: int, h: int, path) -> None:
    if lay == "latlong" and w != 2 * h:
        raise InputError(f"lat-long map must be 2:1 (width = 2 x height), got {w}x{h}", path)
    if lay == "angular" and w != h:
        raise InputError(f"angular map must be square, got {w}x{h}", path)
    if lay == "vcross" and not (4 * w == 3 * h and w % 3 == 0):
        raise InputError(f"vertical cross must be 3:4 with a width divisible by 3, got {w}x{h}",
                         path)
    if lay == "hcross" and not (3 * w == 4 * h and w % 4 == 0):
        raise InputError(f"horizontal cross must be 4:3 with a width divisible by 4, got {w}x{h}",
                         path)


def _cross_faces(img: np.ndarray, lay: str, source: str) -> list[Face]:
    slots = VCROSS_SLOTS if lay == "vcross" else HCROSS_SLOTS
    n = img.shape[1] // (3 if lay == "vcross" else 4)
    faces = []
    for name in FACE_NAMES:
        row, col, c, r, d = slots[name]
        view = img[row * n:(row + 1) * n, col * n:(col + 1) * n]
        faces.append(Face(name, view, c, r, d, source))
    return faces


def _load_faces(folder: Path, gamma) -> EnvMap:
    found = _find_faces(folder)
    faces = []
    first = None
    encodings = set()
    for name in FACE_NAMES:
        fp = found[name]
        pixels, info = read_image_info(fp, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if h != w:
            raise InputError(f"cube face must be square, got {w}x{h}", fp)
        if first is None:
            first = (fp, w)
        elif w != first[1]:
            raise InputError(f"face is {w}x{h} but {first[0].name} is {first[1]}x{first[1]}; "
                             "all six faces must have the same size", fp)
        c, s, t = FACE_TABLE[name]
        faces.append(Face(name, _rgb(pixels), c, s, t, str(fp)))
        encodings.add(info["encoding"])
    return EnvMap(layout="faces", path=str(folder), faces=faces,
                  encoding=",".join(sorted(encodings)), files=tuple(str(found[n]) for n in FACE_NAMES))


def _regions(env: EnvMap) -> list[tuple[np.ndarray, str]]:
    """The arrays of used radiance, each with the file it came from."""
    if env.layout in ("faces", "vcross", "hcross"):
        return [(f.pixels, f.source) for f in env.faces]
    return [(env.image, env.path)]


#: Largest bit pattern of a finite float32 ≥ +0 (0x7F7FFFFF = FLT_MAX); +Inf, NaN and every
#: negative number (sign bit set) compare above it as unsigned integers.
_F32_MAX_BITS = np.uint32(0x7F7FFFFF)


def _all_valid(data: np.ndarray) -> bool:
    """True if every value is finite and ≥ 0, in one pass: the maximum of the float32 bit
    patterns read as unsigned integers (−0.0 = 0x80000000 falls to the slow path)."""
    if data.dtype != np.float32:
        data = data.astype(np.float32)
    return bool(data.view(np.uint32).max() <= _F32_MAX_BITS)


def _validate(env: EnvMap, sanitize: bool) -> dict:
    """One cheap pass per region; a second, counting pass only on failure."""
    counts = {"nan_inf": 0, "negative": 0}
    angular = env.layout == "angular"
    mask = _angular_used_mask(env.width) if angular else None
    for arr, source in _regions(env):
        data = arr[mask] if angular else arr
        if data.size == 0 or _all_valid(data):
            continue
        finite = np.isfinite(data)
        bad_px = ~finite.all(axis=-1)
        neg_px = ((data < 0) & finite).any(axis=-1) & ~bad_px
        n_bad, n_neg = int(bad_px.sum()), int(neg_px.sum())
        if n_bad == 0 and n_neg == 0:  # only −0.0 values: valid radiance
            continue
        if not sanitize:
            parts = []
            if n_bad:
                parts.append(f"{n_bad} NaN/Inf")
            if n_neg:
                parts.append(f"{n_neg} negative")
            raise InputError(f"{' and '.join(parts)} pixel(s) (radiance must be finite and "
                             ">= 0); use --sanitize to clamp them to 0", source)
        counts["nan_inf"] += n_bad
        counts["negative"] += n_neg
        fixed = np.where(np.isfinite(data), np.maximum(data, 0.0), 0.0).astype(np.float32)
        if angular:
            arr[mask] = fixed
        else:
            arr[...] = fixed
    return counts


# --------------------------------------------------------------------------- fast SH rows

def sh_rows(x: np.ndarray, y: np.ndarray, z: np.ndarray, n_bands: int) -> np.ndarray:
    """All real SH of ``n_bands`` bands at unit directions x, y, z (any shape S, e.g. (M,)),
    as rows: (n², *S) float64.

    Same functions as :func:`prt_cli.sh.eval_sh` (tested equal to 1e-14), laid out so that each
    basis function is one contiguous row: the projection needs (basis @ pixels) and the row
    layout avoids the strided column writes that dominate ``eval_sh``. Uses the same
    normalised Legendre recurrence on z and (Re, Im)(x + iy)^m for the azimuthal part.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    shape = x.shape
    n = int(n_bands)
    out = np.empty((n * n,) + shape)
    c = np.full(shape, math.sqrt(2.0))  # √2 Re (x+iy)^m
    s = np.zeros(shape)                 # √2 Im (x+iy)^m
    t = np.empty(shape)
    q0 = np.empty(shape)
    q1 = np.empty(shape)
    q2 = np.empty(shape)
    diag = 1.0 / math.sqrt(4.0 * math.pi)
    for m in range(n):
        if m > 0:
            diag *= -math.sqrt((2.0 * m + 1.0) / (2.0 * m))
            c, s = c * x - s * y, c * y + s * x
            np.multiply(c, diag, out=out[m * (m + 1) + m])
            np.multiply(s, diag, out=out[m * (m + 1) - m])
        else:
            out[0] = diag
        if m + 1 >= n:
            break
        q1.fill(diag)
        np.multiply(z, math.sqrt(2.0 * m + 3.0) * diag, out=q0)
        l = m + 1
        while True:
            i = l * (l + 1)
            if m == 0:
                out[i] = q0
            else:
                np.multiply(q0, c, out=out[i + m])
                np.multiply(q0, s, out=out[i - m])
            l += 1
            if l >= n:
                break
            a = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
            b = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
            np.multiply(q1, -a * b, out=q2)
            np.multiply(z, q0, out=t)
            t *= a
            q2 += t
            q1, q0, q2 = q0, q2, q1
    return out


def _apply_blocks(blocks: list[np.ndarray], c: np.ndarray) -> np.ndarray:
    """Block-diagonal SH matrix (list of (2l+1)² blocks) times coefficients (n², k)."""
    out = np.empty_like(c)
    for l, blk in enumerate(blocks):
        s = l * l
        out[s:s + 2 * l + 1] = blk @ c[s:s + 2 * l + 1]
    return out


# --------------------------------------------------------------------------- lat-long

@functools.lru_cache(maxsize=8)
def _latlong_tables(width: int, height: int, n_bands: int):
    """(P, ls, ms, trig): P (K, H) float32 row integrals of Λ_lm sin θ (deconvolved along θ)
    for the K = n(n+1)/2 pairs 0 ≤ m ≤ l < n (grouped by m), and the column factors
    trig (n, 2, W) float64: Δφ·√2 cos mφ_i, Δφ·√2 sin mφ_i (m > 0) or Δφ (m = 0)."""
    n = n_bands
    xg, wg = np.polynomial.legendre.leggauss(_LATLONG_ROW_NODES)
    j = np.arange(height)[:, None]
    half = 0.5 * np.pi / height
    theta = (np.pi * (j + 0.5) / height + half * xg[None, :]).reshape(-1)
    wt = np.broadcast_to(half * wg[None, :], (height, xg.size)).reshape(-1)
    lam = sh.legendre_table(np.cos(theta), np.sin(theta), n)           # (n, n, H·q)
    lam = (lam * (wt * np.sin(theta))).reshape(n, n, height, xg.size).sum(axis=3)
    ls, ms = [], []
    for m in range(n):
        for l in range(m, n):
            ls.append(l)
            ms.append(m)
    ls = np.array(ls)
    ms = np.array(ms)
    p = lam[ls, ms]                                                    # (K, H) float64
    # Deconvolve along θ with the symmetric zero-flux stencil, applied to the table instead of
    # the image (Σ_j P_j (S L)_j = Σ_j (S P)_j L_j): P ← P − Δ_j P / 24. Row sums are kept.
    d = np.diff(p, axis=1)
    lap = np.zeros_like(p)
    lap[:, :-1] += d
    lap[:, 1:] -= d
    p = np.ascontiguousarray(p - lap / 24.0, dtype=np.float32)
    phi = 2.0 * np.pi * (np.arange(width) + 0.5) / width
    delta = 2.0 * np.pi / width
    trig = np.zeros((n, 2, width))
    # Along φ the pixel-average of a mode is sinc(m/W) × its centre value, and the exact column
    # integral of the average carries the same sinc back: the two cancel, leaving the periodic
    # rectangle rule on the centres, exact for every m < W/2.
    for m in range(n):
        if m == 0:
            trig[0, 0] = delta
        else:
            # (modes at or above the Nyquist limit m ≥ W/2 cannot be deconvolved: keep the
            # plain column integral there, which still integrates a constant row to zero)
            f = math.sqrt(2.0) * delta * (1.0 if 2 * m < width else np.sinc(m / width))
            trig[m, 0] = f * np.cos(m * phi)
            trig[m, 1] = f * np.sin(m * phi)
    return p, ls, ms, trig


@functools.lru_cache(maxsize=16)
def _latlong_frame_blocks(n_bands: int) -> list:
    return sh_rotation_blocks(_LATLONG_FRAME.T, n_bands)


@functools.lru_cache(maxsize=16)
def _latlong_frame_blocks_inverse(n_bands: int) -> list:
    return sh_rotation_blocks(_LATLONG_FRAME, n_bands)


def _project_latlong(img: np.ndarray, n: int) -> np.ndarray:
    """Coefficients in the lat-long's own frame (pole on z'), (n², 3) float64."""
    h, w = img.shape[:2]
    p, ls, ms, trig = _latlong_tables(w, h, n)
    flat = img.reshape(h, w * 3)                           # a view: no copy of the image
    # float32 sgemm over all rows. Splitting the rows (e.g. to sum the zonal rows in float64)
    # would make OpenBLAS pack the image once more; splitting the columns does not, and each
    # column block runs on its own thread (single-threaded BLAS, see prt_cli.parallel) — same
    # sums in the same order, so the result does not depend on the thread count. float32
    # rounding leaves a white map's zero coefficients at ≤ ~6e-7 (measured to 2048 rows);
    # for m > 0 it is the same in every column and the exact DFT cancels it.
    g = np.empty((p.shape[0], w * 3))
    parts = _column_blocks(w, available_cores())
    if len(parts) == 1:
        g[:] = p @ flat
    else:
        futures = [(a, b, _pool().submit(np.matmul, p, flat[:, a:b])) for a, b in parts]
        for a, b, fut in futures:
            g[:, a:b] = fut.result()
    g = g.reshape(-1, w, 3)
    out = np.zeros((n * n, 3))
    k0 = 0
    for m in range(n):
        k1 = k0 + (n - m)
        lm = ls[k0:k1] * (ls[k0:k1] + 1)
        z = np.matmul(trig[m], g[k0:k1])                  # (n−m, 2, 3): Σ_i trig(φ_i) G[k, i]
        out[lm + m] = z[:, 0]
        if m > 0:
            out[lm - m] = z[:, 1]
        k0 = k1
    return out


# --------------------------------------------------------------------------- square grids

def _subquad_nodes(pixel_angle: float, n_bands: int) -> int:
    """Gauss–Legendre nodes per axis so that the per-pixel integral of a band-(n−1) function
    is accurate to ~_SUBQUAD_TOL: the q-node error scales like (h·n/2)^(2q)/(2q)!."""
    x = max(pixel_angle * max(n_bands, 1) / 2.0, 1e-12)
    for q in range(1, 9):
        if x ** (2 * q) / math.factorial(2 * q) < _SUBQUAD_TOL:
            return q
    return 8


_GROUP = [(1, 1, False), (-1, 1, False), (1, -1, False), (-1, -1, False),
          (1, 1, True), (-1, 1, True), (1, -1, True), (-1, -1, True)]


def _group_apply(u, v, g):
    s1, s2, swap = g
    return (s1 * v, s2 * u) if swap else (s1 * u, s2 * v)


class _GridQuadrature:
    """Patch integrals on a square N×N grid with the eight symmetries of the square.

    ``cells`` lists the fundamental cells (centred coordinates u ≥ v ≥ 0, u = 2i+1−N), each
    with ``owner`` (flat pixel index receiving it), ``factor`` = |orbit|/8, and sub-quadrature
    points (``dirs`` (P, Q, 3), ``weights`` (P, Q) in steradians). ``gather[g]`` (P,) are the
    flat indices of g·owner and ``G[g]`` the (3, 3) orthogonal map with ω(g·p) = G ω(p).
    """

    def __init__(self, n: int, groups: list, dir_fn):
        self.n = n
        self.groups = groups  # list of dicts: owner, factor, dirs, weights, gather
        self.G = []
        pts = np.array([[0.31, 0.12], [-0.23, 0.27], [0.05, -0.41]]) * n
        base = dir_fn(pts[:, 0], pts[:, 1])
        for g in _GROUP:
            gu, gv = _group_apply(pts[:, 0], pts[:, 1], g)
            img = dir_fn(gu, gv)
            gm = img.T @ np.linalg.inv(base.T)
            if not np.allclose(gm @ gm.T, np.eye(3), atol=1e-9):
                raise AssertionError("grid symmetry is not orthogonal")
            self.G.append(gm)

    def pixel_solid_angles(self) -> np.ndarray:
        """Solid angle received by every pixel, (N·N,) float64 (sum 4π)."""
        out = np.zeros(self.n * self.n)
        for grp in self.groups:
            w = grp["weights"].sum(axis=1) * grp["factor"]
            for gi in range(8):
                np.add.at(out, grp["gather"][gi], w)
        return out


def _fundamental_cells(n: int):
    """Centred coordinates (u, v) of the fundamental cells and their orbit factors."""
    c = 2 * np.arange(n) + 1 - n
    uu, vv = np.meshgrid(c, c)            # uu along columns, vv along rows
    sel = (uu >= vv) & (vv >= 0)
    u = uu[sel]
    v = vv[sel]
    images = np.stack([np.stack(_group_apply(u, v, g)) for g in _GROUP])   # (8, 2, P)
    key = images[:, 0] * (2 * n + 1) + images[:, 1]                        # (8, P)
    key.sort(axis=0)
    orbit = 1 + (np.diff(key, axis=0) != 0).sum(axis=0)
    return u, v, orbit / 8.0


def _flat(u, v, n):
    return ((v + n - 1) // 2) * n + (u + n - 1) // 2


def _tensor_points(u, v, q, n):
    """Sub-points (P, q², 2) in centred coordinates and their GL weights in (u, v) units."""
    xg, wg = np.polynomial.legendre.leggauss(q)
    du, dv = np.meshgrid(xg, xg)
    wu, wv = np.meshgrid(wg, wg)
    pu = u[:, None] + du.reshape(1, -1)
    pv = v[:, None] + dv.reshape(1, -1)
    w = np.broadcast_to((wu * wv).reshape(1, -1), pu.shape)
    return pu, pv, w


def _group(owner, factor, dirs, weights, gather) -> dict:
    """Store a group of fundamental cells for the blocked projection: sub-point coordinates
    as three contiguous (Q, P) arrays and the weights × orbit factor as (Q, P), so a block of
    cells is a slice [:, s:e] and the per-cell sum runs over contiguous rows."""
    xyz = np.ascontiguousarray(dirs.transpose(2, 1, 0))                 # (3, Q, P)
    return {"owner": owner, "factor": factor, "weights": weights, "gather": gather,
            "xyz": xyz, "wq": np.ascontiguousarray((weights * factor[:, None]).T)}


@functools.lru_cache(maxsize=2)
def _cube_quadrature(n: int, q: int) -> _GridQuadrature:
    """Canonical face (C = +z, S = +x, T = +y): ω = (a, b, 1)/√(1+a²+b²), a = u/N, b = v/N."""
    u, v, factor = _fundamental_cells(n)
    pu, pv, w = _tensor_points(u, v, q, n)
    a, b = pu / n, pv / n
    r2 = 1.0 + a * a + b * b
    inv = 1.0 / np.sqrt(r2)
    dirs = np.stack([a * inv, b * inv, inv], axis=-1)
    weights = w / (n * n) * inv ** 3        # (da db = dudv / N²) · (1+a²+b²)^(-3/2)
    # Rescale each cell to its exact solid angle (atan formula), so Y_00 is exact.
    exact = cube_texel_solid_angles(n).reshape(-1)[_flat(u, v, n)]
    weights = weights * (exact / weights.sum(axis=1))[:, None]
    owner = _flat(u, v, n)
    gather = [_flat(*_group_apply(u, v, g), n) for g in _GROUP]

    def dir_fn(uu, vv):
        aa, bb = uu / n, vv / n
        d = np.stack([aa, bb, np.ones_like(aa)], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    grp = _group(owner, factor, dirs, weights, np.stack(gather))
    return _GridQuadrature(n, [grp], dir_fn)


@functools.lru_cache(maxsize=2)
def _angular_quadrature(n: int, q: int) -> _GridQuadrature:
    """Angular map: a = u/N (right), b = −v/N (up); patches = pixel squares ∩ disc, with the
    slivers of unused (centre outside) pixels folded into the nearest used pixel inward."""
    u, v, factor = _fundamental_cells(n)
    # corner radii of each cell (in units of the disc radius)
    ua, va = np.abs(u), np.abs(v)
    r_min = np.hypot(np.maximum(ua - 1, 0), np.maximum(va - 1, 0)) / n
    r_max = np.hypot(ua + 1, va + 1) / n
    r_c = np.hypot(u, v) / n
    inside = r_max <= 1.0
    boundary = (~inside) & (r_min < 1.0)
    groups = []

    def finish(sel, pu, pv, w, owner):
        a, b = pu / n, -pv / n
        dirs = _angular_dir(a, b)
        weights = w / (n * n) * _angular_jacobian(a, b)
        gu, gv = np.divmod(owner, n)[1], np.divmod(owner, n)[0]  # column, row of owner
        ou = 2 * gu + 1 - n
        ov = 2 * gv + 1 - n
        gather = np.stack([_flat(*_group_apply(ou, ov, g), n) for g in _GROUP])
        groups.append(_group(owner, factor[sel], dirs, weights, gather))

    # interior cells: plain tensor Gauss–Legendre
    sel = inside
    pu, pv, w = _tensor_points(u[sel], v[sel], q, n)
    finish(sel, pu, pv, w, _flat(u[sel], v[sel], n))

    # boundary cells: Gauss–Legendre in u, and in v over the part of the cell inside the disc
    sel = boundary
    ub, vb = u[sel].astype(np.float64), v[sel].astype(np.float64)
    nodes = _BOUNDARY_NODES if n >= 64 else 2 * _BOUNDARY_NODES  # small maps: big cells
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    pu = ub[:, None] + xg[None, :]                        # (P, k) nodes in u
    wu = np.broadcast_to(wg[None, :], pu.shape)
    beta = np.sqrt(np.maximum(0.0, n * n - pu * pu))     # disc half-height at u (in v units)
    lo = np.maximum(vb[:, None] - 1.0, -beta)
    hi = np.minimum(vb[:, None] + 1.0, beta)
    span = np.maximum(hi - lo, 0.0)
    mid = 0.5 * (lo + hi)
    pv = mid[:, :, None] + 0.5 * span[:, :, None] * xg[None, None, :]  # (P, k, k)
    wv = 0.5 * span[:, :, None] * wg[None, None, :]
    pu3 = np.broadcast_to(pu[:, :, None], pv.shape)
    w3 = wu[:, :, None] * wv
    k2 = nodes ** 2
    pu_f, pv_f, w_f = pu3.reshape(-1, k2), pv.reshape(-1, k2), w3.reshape(-1, k2)
    # owner: the cell itself if its centre is in the disc, else the used pixel met first when
    # walking from the centre towards the middle of the disc.
    own_u, own_v = u[sel].copy(), v[sel].copy()
    outside = r_c[sel] > 1.0
    if outside.any():
        cu = u[sel][outside].astype(np.float64)
        cv = v[sel][outside].astype(np.float64)
        rr = np.hypot(cu, cv)
        fu = np.empty_like(cu)
        fv = np.empty_like(cv)
        todo = np.ones(cu.shape, bool)
        step = 0.5
        while todo.any():
            scale = (n - step) / rr[todo]
            tu = cu[todo] * scale
            tv = cv[todo] * scale
            iu = np.clip(np.floor((tu + n) / 2.0), 0, n - 1)
            iv = np.clip(np.floor((tv + n) / 2.0), 0, n - 1)
            su = 2 * iu + 1 - n
            sv = 2 * iv + 1 - n
            ok = su * su + sv * sv <= n * n
            idx = np.flatnonzero(todo)
            fu[idx[ok]] = su[ok]
            fv[idx[ok]] = sv[ok]
            todo[idx[ok]] = False
            step += 0.5
        own_u[outside] = fu.astype(own_u.dtype)
        own_v[outside] = fv.astype(own_v.dtype)
    finish(sel, pu_f, pv_f, w_f, _flat(own_u, own_v, n))

    def dir_fn(uu, vv):
        return _angular_dir(uu / n, -vv / n)

    return _GridQuadrature(n, groups, dir_fn)


def deconvolve(pixels: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Pixel-centre samples → pixel averages, to O(h⁴): L − Δ_h L / 24 (5-point stencil).

    ``pixels`` (N, M, C); ``mask`` (N, M) bool of used pixels (neighbours outside it, and
    outside the grid, contribute no flux). Constants are unchanged, so the white furnace
    stays exact. Returns float32.
    """
    x = np.array(pixels, dtype=np.float32)
    lap = np.zeros_like(x)
    d = x[1:] - x[:-1]
    if mask is not None:
        d *= (mask[1:] & mask[:-1])[..., None]
    lap[:-1] += d
    lap[1:] -= d
    d = x[:, 1:] - x[:, :-1]
    if mask is not None:
        d *= (mask[:, 1:] & mask[:, :-1])[..., None]
    lap[:, :-1] += d
    lap[:, 1:] -= d
    lap *= np.float32(1.0 / 24.0)
    x -= lap
    return x


def _project_grid(quad: _GridQuadrature, pixels: np.ndarray, n_bands: int) -> np.ndarray:
    """X (8, n², k): for each symmetry g, Σ_{fundamental cells} W(cell) · pixels[g·owner].

    ``pixels`` : (N·N, k) float32/float64, columns = channels × faces. Blocks of cells are
    shared between the worker threads (numpy and BLAS release the GIL); each block costs
    one basis evaluation at its sub-points and one (n², B) × (B, 8k) product.
    """
    nb = n_bands
    k = pixels.shape[1]
    jobs = []
    # ~1 M basis values per block: big enough to amortise the Python work per block, small
    # enough to stay in cache
    points = max(_BLOCK, (1 << 20) // (nb * nb))
    for grp in quad.groups:
        p_count, qn = grp["weights"].shape
        step = max(1, points // qn)
        jobs += [(grp, s, min(p_count, s + step)) for s in range(0, p_count, step)]

    def run(batch):
        acc = np.zeros((nb * nb, 8 * k))
        for grp, s, e in batch:
            xyz = grp["xyz"]
            rows = sh_rows(xyz[0, :, s:e], xyz[1, :, s:e], xyz[2, :, s:e], nb)  # (n², Q, B)
            basis = np.einsum("fqb,qb->fb", rows, grp["wq"][:, s:e])            # (n², B)
            vals = pixels[grp["gather"][:, s:e].T].reshape(e - s, 8 * k)        # (B, 8k)
            acc += basis @ vals.astype(np.float64)
        return acc

    workers = min(available_cores(), len(jobs))
    if workers <= 1:
        total = run(jobs)
    else:
        total = sum(f.result() for f in [_pool().submit(run, jobs[i::workers])
                                         for i in range(workers)])
    return total.reshape(nb * nb, 8, k).transpose(1, 0, 2)


def _combine(quad: _GridQuadrature, x: np.ndarray, frames: list[np.ndarray], n_bands: int,
             n_channels: int = 3) -> np.ndarray:
    """Σ_f D(frame_f) Σ_g D(G_g) X_g[:, f-th channel group] → (n², 3)."""
    gblocks = [sh_rotation_blocks(gm, n_bands) for gm in quad.G]
    total = np.zeros((n_bands * n_bands, n_channels))
    for fi, frame in enumerate(frames):
        cols = slice(fi * n_channels, (fi + 1) * n_channels)
        canon = np.zeros((n_bands * n_bands, n_channels))
        for gi in range(8):
            canon += _apply_blocks(gblocks[gi], x[gi][:, cols])
        total += _apply_blocks(sh_rotation_blocks(frame, n_bands), canon)
    return total


# --------------------------------------------------------------------------- BLAS threads

#: BLAS threads used by the projection (see prt_cli.parallel): one, so that its busy-waiting
#: workers cannot stall the product on a shared machine (104 → 56 ms measured under load).
BLAS_THREADS = 1


@functools.lru_cache(maxsize=1)
def _pool():
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=available_cores(), thread_name_prefix="prt-project")


def _column_blocks(width: int, workers: int) -> list[tuple[int, int]]:
    """Split the 3W columns of a lat-long seen as (H, 3W) into ≤ workers pixel-aligned blocks
    of at least 256 pixels (smaller products are not worth a thread)."""
    k = max(1, min(workers, width // 256))
    edges = [(width * i // k) * 3 for i in range(k + 1)]
    return [(edges[i], edges[i + 1]) for i in range(k)]


# --------------------------------------------------------------------------- projection

def project_envmap(env: EnvMap, n_bands: int, *, rotation: np.ndarray | None = None) -> np.ndarray:
    """SH lighting coefficients of ``env``: l_i = ∫ L(ω) Y_i(ω) dω, (n², 3) float64.

    ``n_bands`` : 1 … :data:`prt_cli.sh.MAX_BANDS`. ``rotation`` : optional (3, 3) orthogonal
    matrix applied to the lighting (L'(ω) = L(R⁻¹ω), CONVENTIONS §4), folded into the exact
    frame change so it costs nothing extra. Exact projection of the pixel-constant image (see
    the module docstring); no Python loop over pixels.
    """
    nb = sh.check_bands(n_bands)
    with blas_threads(BLAS_THREADS):
        return _project(env, nb, rotation)


def _project(env: EnvMap, nb: int, rotation) -> np.ndarray:
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    if env.layout == "latlong":
        local = _project_latlong(env.image, nb)
        # local coefficients c' = D(M) c, M = _LATLONG_FRAME; world c = D(Mᵀ) c'; rotated: D(R Mᵀ)
        blocks = (_latlong_frame_blocks(nb) if rotation is None
                  else sh_rotation_blocks(rot @ _LATLONG_FRAME.T, nb))
        return _apply_blocks(blocks, local)
    if env.layout == "angular":
        n = env.width
        quad = _angular_quadrature(n, _subquad_nodes(2.0 * np.pi / n, nb))
        avg = deconvolve(env.image, _angular_used_mask(n))
        x = _project_grid(quad, avg.reshape(-1, 3), nb)
        return _combine(quad, x, [rot], nb)
    n = env.faces[0].size
    quad = _cube_quadrature(n, _subquad_nodes(2.0 / n, nb))
    stack = np.concatenate([deconvolve(f.pixels).reshape(n * n, 3)
                            for f in env.faces], axis=1)            # (N², 18)
    x = _project_grid(quad, stack, nb)
    return _combine(quad, x, [rot @ f.frame for f in env.faces], nb)


# --------------------------------------------------------------------------- reconstruction

def reconstruct_latlong(coeffs: np.ndarray, width: int, height: int, *,
                        as_float32: bool = True) -> np.ndarray:
    """Evaluate an SH expansion (n², C) at the pixel centres of a W×H lat-long: (H, W, C) float32
    (values beyond float32's range clipped to ±FLOAT32_MAX), or float64 if not ``as_float32``.

    Separable (the transpose of the projection): a Legendre sum per row gives the row's
    Fourier coefficients A (H, 2n−1, C), then one batched product with the (W, 2n−1) table of
    cos/sin mφ synthesises every row.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    squeeze = c.ndim == 1
    if squeeze:
        c = c[:, None]
    nb = sh.bands_from_coeffs(c.shape[0])
    local = _apply_blocks(_latlong_frame_blocks_inverse(nb), c)        # c' = D(M) c
    theta = np.pi * (np.arange(height) + 0.5) / height
    lam = sh.legendre_table(np.cos(theta), np.sin(theta), nb)        # (n, n, H)
    phi = 2.0 * np.pi * (np.arange(width) + 0.5) / width
    coef = np.zeros((height, 2 * nb - 1, c.shape[1]))
    table = np.empty((width, 2 * nb - 1))
    for m in range(nb):
        ls = np.arange(m, nb)
        if m == 0:
            coef[:, 0] = lam[ls, 0].T @ local[ls * (ls + 1)]
            table[:, 0] = 1.0
        else:
            k = math.sqrt(2.0)
            coef[:, 2 * m - 1] = k * lam[ls, m].T @ local[ls * (ls + 1) + m]
            coef[:, 2 * m] = k * lam[ls, m].T @ local[ls * (ls + 1) - m]
            table[:, 2 * m - 1] = np.cos(m * phi)
            table[:, 2 * m] = np.sin(m * phi)
    out = np.matmul(table[None], coef)                               # (H, W, C) float64
    if not as_float32:
        return out[:, :, 0] if squeeze else out
    # clipped: coefficients inside float32's range can still sum past it at a few points
    out = np.clip(out, -FLOAT32_MAX, FLOAT32_MAX).astype(np.float32)
    return out[:, :, 0] if squeeze else out


def sphere_minimum_latlong(coeffs: np.ndarray, width: int = 256) -> np.ndarray:
    """Minimum over the sphere of an SH expansion (n², C), per channel, (C,) float64.

    A dense search on a width × width/2 lat-long grid (separable: a few milliseconds at 16
    bands, against ~0.2 s for a 20 000-point ``eval_sh`` search). The default spacing, 1.4°,
    is a small fraction of the narrowest lobe of a 16-band expansion (~11°), so the grid
    minimum is within a few per cent of the dip's depth.
    """
    c = np.asarray(coeffs, dtype=np.float64)
    img = reconstruct_latlong(c if c.ndim == 2 else c[:, None], width, width // 2,
                              as_float32=False)
    return img.reshape(-1, img.shape[-1]).min(axis=0)


def envmap_to_latlong(env: EnvMap, width: int, height: int) -> np.ndarray:
    """The map resampled to a W×H lat-long, (H, W, 3) float32 (box filter when a lat-long
    source is an integer multiple of the target; bilinear lookup otherwise)."""
    if env.layout == "latlong":
        h, w = env.image.shape[:2]
        if w % width == 0 and h % height == 0:
            fy, fx = h // height, w // width
            return env.image.reshape(height, fy, width, fx, 3).mean(axis=(1, 3)).astype(np.float32)
    dirs = latlong_directions(width, height).reshape(-1, 3)
    return env.lookup(dirs).reshape(height, width, 3)


def compare_band_counts(n_bands: int) -> list[int]:
    """Band counts shown on the ``--compare`` sheet: 1, 2, 3, 4, 6, 8, 12, 16 up to n_bands."""
    return [b for b in (1, 2, 3, 4, 6, 8, 12, 16) if b < n_bands] + [n_bands]


def contact_sheet(original: np.ndarray, coeffs: np.ndarray, band_counts: list[int], *,
                  window: str = "none", strength: float = 1.0, labels: bool = True,
                  gap: int = 4) -> np.ndarray:
    """The original lat-long beside SH reconstructions at several band counts.

    ``original`` (H, W, 3) lat-long; ``coeffs`` (n², 3) (truncated to each band count, with
    the per-band ``window`` recomputed for that count). Tiles are laid out two per row, left to
    right, top to bottom: original, then the band counts in order; each is labelled ("original",
    "n=3 (9 coeffs)") in white when ``labels``. Returns (rows·(H+gap)−gap, 2W+gap, 3) float32.
    """
    h, w = original.shape[:2]
    tiles = [(original, "original")]
    for b in band_counts:
        c = sh.apply_window(np.asarray(coeffs)[: b * b], window, strength)
        tiles.append((reconstruct_latlong(c, w, h), f"n={b} ({b * b} coeffs)"))
    rows = (len(tiles) + 1) // 2
    sheet = np.zeros((rows * (h + gap) - gap, 2 * w + gap, 3), dtype=np.float32)
    for k, (tile, label) in enumerate(tiles):
        r, col = divmod(k, 2)
        y0, x0 = r * (h + gap), col * (w + gap)
        sheet[y0:y0 + h, x0:x0 + w] = tile
        if labels:
            mask = _text_mask(label, w, h)
            if mask is not None:
                region = sheet[y0:y0 + h, x0:x0 + w]
                bright = max(1.0, float(np.percentile(original, 99)))
                region[mask] = bright
    return sheet


def _text_mask(text: str, w: int, h: int):
    try:
        from PIL import Image, ImageDraw
    except ImportError:  # pragma: no cover - Pillow is a dependency, labels are optional
        return None
    im = Image.new("L", (w, h), 0)
    ImageDraw.Draw(im).text((4, 2), text, fill=255)
    return np.asarray(im) > 127


# --------------------------------------------------------------------------- high level

@dataclass
class Projection:
    """Result of :func:`project_file`: lighting ``coeffs`` (n², 3) float64 (scaled, rotated and
    windowed as asked), ``unwindowed`` (the same before the window), the map it came from,
    minima over the sphere (per channel) and provenance ``meta``."""

    coeffs: np.ndarray
    unwindowed: np.ndarray
    env: EnvMap
    min_radiance: np.ndarray
    min_irradiance: np.ndarray
    meta: dict
    timings: dict


#: Largest |--exposure| in stops. 2^64 ≈ 1.8e19 already spans far more than any real
#: radiance range (float32 itself spans 2^±128); beyond it the stops are a typo.
MAX_EXPOSURE = 64.0
#: Largest finite float32: the lighting file stores float32 coefficients.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def exposure_scale(exposure: float = 0.0, scale: float = 1.0) -> float:
    """The radiance multiplier scale · 2^exposure (exposure in photographic stops).

    ``exposure`` : finite, |exposure| ≤ :data:`MAX_EXPOSURE`. ``scale`` : finite and > 0 (0
    would make black lighting and a negative scale negative radiance, neither of which is a
    light). Raises :class:`~prt_cli.errors.ParameterError` otherwise, or when the product
    leaves the float64 range (overflow to inf, underflow to 0).
    """
    for name, v in (("--exposure", exposure), ("--scale", scale)):
        if not math.isfinite(v):
            raise ParameterError(f"{name} must be a finite number, got {v}")
    if abs(exposure) > MAX_EXPOSURE:
        raise ParameterError(f"--exposure must be between {-MAX_EXPOSURE:g} and "
                             f"{MAX_EXPOSURE:g} stops, got {exposure:g}")
    if scale <= 0:
        raise ParameterError(f"--scale must be > 0, got {scale:g}")
    factor = scale * 2.0 ** exposure   # |exposure| ≤ 64: the power itself cannot overflow
    if factor == math.inf:
        raise ParameterError(f"--scale {scale:g} x 2^{exposure:g} overflows")
    if factor == 0.0:
        raise ParameterError(f"--scale {scale:g} x 2^{exposure:g} underflows to 0")
    return factor


def check_float32_lighting(raw: np.ndarray, coeffs: np.ndarray, path) -> None:
    """Refuse lighting the float32 lighting file cannot hold.

    ``raw`` : (n², 3) float64 scaled coefficients; ``coeffs`` : the same after the window.
    Raises :class:`~prt_cli.errors.InputError` naming ``path`` if any is NaN/Inf or beyond
    ±:data:`FLOAT32_MAX` (overflow), or if a non-black map's coefficients all round to 0 in
    float32 (underflow).
    """
    for c in (raw, coeffs):
        big = np.abs(c)
        if not np.all(np.isfinite(c)) or big.max() > FLOAT32_MAX:
            raise InputError("the projected lighting overflows float32 (pixel values x scale "
                             "too large; lower --scale or --exposure)", path)
    if np.abs(coeffs).max() > 0 and np.abs(coeffs.astype(np.float32)).max() == 0:
        raise InputError("the projected lighting underflows float32 (pixel values x scale "
                         "too small; raise --scale or --exposure)", path)


def project_file(path, n_bands: int = 3, *, layout: str | None = None, gamma: float | None = None,
                 rotation: np.ndarray | None = None, exposure: float = 0.0, scale: float = 1.0,
                 window: str = "none", window_strength: float = 1.0,
                 sanitize: bool = False) -> Projection:
    """Read, validate and project an environment map: the whole of ``prt project`` but output.

    Parameters are validated before the file is read (bands 1 … 16, window name and strength,
    :func:`exposure_scale`). Lighting outside the float32 range is refused
    (:func:`check_float32_lighting`). The coefficients are l_i = scale · 2^exposure · w_l · ∫ L(R⁻¹ω) Y_i(ω) dω with
    w_l the per-band window. ``meta`` carries everything the lighting file records.
    """
    import time

    nb = sh.check_bands(n_bands)
    sh.window_factors(nb, window, window_strength)          # validates name and strength
    factor = exposure_scale(exposure, scale)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    t0 = time.perf_counter()
    env = load_envmap(path, layout=layout, gamma=gamma, sanitize=sanitize)
    t1 = time.perf_counter()
    # Huge pixels (up to float32's 3.4e38) or factors overflow here: the inf/NaN is caught by
    # the check below, as one line, instead of RuntimeWarnings from deep inside numpy.
    with np.errstate(over="ignore", invalid="ignore"):
        raw = project_envmap(env, nb, rotation=rotation) * factor
        coeffs = sh.apply_window(raw, window, window_strength)
    check_float32_lighting(raw, coeffs, path)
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
        "time_read_s": t1 - t0,
        "time_project_s": t2 - t1,
    }
    return Projection(coeffs, raw, env, min_rad, min_irr, meta,
                      {"read": t1 - t0, "project": t2 - t1, "minimum": t3 - t2})
