"""Cube maps (CONVENTIONS §3): the face folder and the two crosses — face tables, face
directions, exact texel solid angles and the cube's quadrature.

References
[2] P. Debevec, "Light probe image gallery" (angular map format), and HDRShop's cross layout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .grid import _GROUP, _GridQuadrature, _flat, _fundamental_cells, _group, _group_apply, _tensor_points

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


def _cross_faces(img: np.ndarray, lay: str, source: str) -> list[Face]:
    slots = VCROSS_SLOTS if lay == "vcross" else HCROSS_SLOTS
    n = img.shape[1] // (3 if lay == "vcross" else 4)
    faces = []
    for name in FACE_NAMES:
        row, col, c, r, d = slots[name]
        view = img[row * n:(row + 1) * n, col * n:(col + 1) * n]
        faces.append(Face(name, view, c, r, d, source))
    return faces
