"""Cube maps (conventions §3): the face folder and the two crosses — face tables, face
directions, exact texel solid angles, lookup and projection.

The three layouts are one cube stored three ways: six images named ``posx negx posy negy posz
negz`` (or ``px nx py ny pz nz``) in a folder, read as three.js reads a cube texture, or six
slots of one image (HDRShop's vertical cross, 3:4, and the horizontal cross, 4:3). Every face
is a :class:`Face` with its own frame, so after reading nothing depends on how it was stored.

References
[2] P. Debevec, "Light probe image gallery" (angular map format), and HDRShop's cross layout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .base import Layout, Region
from .grid import (_GROUP, _GridQuadrature, _combine, _flat, _fundamental_cells, _group,
                   _group_apply, _project_grid, _subquad_nodes, _tensor_points, deconvolve)

#: Face order used everywhere in prt, with the two accepted naming schemes.
FACE_NAMES = ("posx", "negx", "posy", "negy", "posz", "negz")
FACE_SHORT_NAMES = ("px", "nx", "py", "ny", "pz", "nz")

_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])

#: Cube-face folder (conventions §3): face → (centre C, column direction S, row direction T).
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


def face_directions(face: Face, n: int | None = None, rows: slice = slice(None),
                    cols: slice = slice(None)) -> np.ndarray:
    """Pixel-centre directions of a face of n×n pixels (default: its size), (N, N, 3) float64
    unit; only the rows ``rows`` and columns ``cols`` when given, (k, j, 3)."""
    n = face.size if n is None else n
    c = 2.0 * (np.arange(n) + 0.5) / n - 1.0
    aa, bb = np.meshgrid(c[cols], c[rows])  # aa along columns (S), bb along rows (T)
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


class _Cube(Layout):
    """What the three cube layouts share: six faces, each sampled and projected alike."""

    def regions(self, env) -> list[Region]:
        return [Region(f.pixels, f.source, self, face=f) for f in env.faces]

    def directions(self, region: Region, rows: slice, cols: slice = slice(None)) -> np.ndarray:
        return face_directions(region.face, rows=rows, cols=cols)

    def solid_angles(self, region: Region, rows: slice) -> np.ndarray:
        return cube_texel_solid_angles(region.face.size)[rows]

    def lookup(self, env, dirs: np.ndarray, sampler) -> np.ndarray:
        faces = env.faces
        proj = dirs @ np.stack([f.C for f in faces]).T                # (N, 6)
        fi = np.argmax(proj, axis=1)
        ss = np.stack([f.S for f in faces])[fi]
        ts = np.stack([f.T for f in faces])[fi]
        dc = proj[np.arange(dirs.shape[0]), fi]
        a = np.einsum("ij,ij->i", dirs, ss) / dc
        b = np.einsum("ij,ij->i", dirs, ts) / dc
        n = faces[0].size
        px = (a + 1.0) * n / 2.0 - 0.5
        py = (b + 1.0) * n / 2.0 - 0.5
        # Each face is filtered within itself (edges clamp) and read from its own pixels — a
        # view into a cross stays a view — so a lookup always sees the map's current pixels.
        out = None
        for k, face in enumerate(faces):
            sel = np.flatnonzero(fi == k)
            if sel.size:
                vals = sampler(face.pixels, px[sel], py[sel])
                if out is None:
                    out = np.empty((dirs.shape[0], vals.shape[1]), dtype=vals.dtype)
                out[sel] = vals
        if out is None:
            return np.zeros((0, faces[0].pixels.shape[-1]), dtype=np.float32)
        return out

    def project(self, env, n_bands: int, rotation: np.ndarray | None) -> np.ndarray:
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        n = env.faces[0].size
        quad = _cube_quadrature(n, _subquad_nodes(2.0 / n, n_bands))
        stack = np.concatenate([deconvolve(f.pixels).reshape(n * n, 3)
                                for f in env.faces], axis=1)            # (N², 18)
        x = _project_grid(quad, stack, n_bands)
        return _combine(quad, x, [rot @ f.frame for f in env.faces], n_bands)


class FaceFolder(_Cube):
    """A folder of six square face images of one size."""

    name = "faces"
    title = "cube-face folder"

    def describe(self, env) -> str:
        n = env.faces[0].size
        return f"{self.title}, 6 faces of {n}x{n}"


class Cross(_Cube):
    """Six face slots of one image, ``slots[face] = (row, column, C, R, D)`` in units of the
    face size F = width / columns."""

    def __init__(self, name: str, title: str, slots: dict, columns: int, rows: int):
        self.name, self.title, self.slots = name, title, slots
        self.columns, self.rows = columns, rows
        self.size_rule = (f"{title} must be {columns}:{rows} with a width divisible by "
                          f"{columns}, got {{w}}x{{h}}")

    def fits(self, width: int, height: int) -> bool:
        return self.rows * width == self.columns * height and width % self.columns == 0

    def faces_in(self, image: np.ndarray, source: str) -> list[Face]:
        n = image.shape[1] // self.columns
        faces = []
        for name in FACE_NAMES:
            row, col, c, r, d = self.slots[name]
            view = image[row * n:(row + 1) * n, col * n:(col + 1) * n]
            faces.append(Face(name, view, c, r, d, source))
        return faces


#: The cube layout objects.
FACES = FaceFolder()
VCROSS = Cross("vcross", "vertical cross", VCROSS_SLOTS, columns=3, rows=4)
HCROSS = Cross("hcross", "horizontal cross", HCROSS_SLOTS, columns=4, rows=3)


def _cross_faces(img: np.ndarray, lay: str, source: str) -> list[Face]:
    """The six faces of a ``vcross`` or ``hcross`` image ``img``, views into it."""
    return (VCROSS if lay == "vcross" else HCROSS).faces_in(img, source)
