"""Procedural scenes: the bundled demo meshes and the small test scenes, one copy for all.

``scenes/make_scenes.py`` writes the demo's OBJ files from these functions, and the tests and
benchmarks build their meshes with them, so every figure quoted for "the knot" or "the sphere on
a plane" is about the same geometry. Every builder returns plain arrays — vertices (V, 3)
float64, faces (F, 3) int64, counter-clockwise seen from the normal side, and unit normals
(V, 3) float64 — and :func:`to_mesh` turns them into a :class:`~prt_cli.meshio.Mesh`.
Units are arbitrary (the demo scene is about 6 units across); +y is up (conventions §1).
"""

from __future__ import annotations

import numpy as np


def grid(n: int, size: float, y: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """An n×n-vertex square of side ``size`` in the plane y = const, facing +y: (vertices, faces)."""
    t = np.linspace(-size / 2, size / 2, n)
    x, z = np.meshgrid(t, t, indexing="xy")
    v = np.stack([x.ravel(), np.full(x.size, y), z.ravel()], axis=1)
    i = np.arange(n - 1)
    a = (i[None, :] + n * i[:, None]).ravel()
    # Counter-clockwise seen from +y: (a, a+n, a+1) and (a+1, a+n, a+n+1).
    f = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    return v, f


def torus_knot(p: int = 2, q: int = 3, n_along: int = 320, n_around: int = 14,
               radius: float = 0.28) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tube around the (p, q) torus knot; returns (vertices, faces, normals)."""
    t = np.linspace(0, 2 * np.pi, n_along, endpoint=False)

    def curve(t):
        r = 2 + np.cos(q * t)
        return np.stack([r * np.cos(p * t), -np.sin(q * t), r * np.sin(p * t)], axis=1) * 0.45

    c = curve(t)
    tangent = curve(t + 1e-4) - curve(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    ref = np.cross(tangent, c)  # a smooth frame: the curve never passes through the origin
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    bi = np.cross(tangent, ref)
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    normals = (np.cos(a)[None, :, None] * ref[:, None, :] + np.sin(a)[None, :, None] * bi[:, None, :])
    verts = c[:, None, :] + radius * normals
    i, j = np.meshgrid(np.arange(n_along), np.arange(n_around), indexing="ij")
    i2, j2 = (i + 1) % n_along, (j + 1) % n_around
    idx = lambda a, b: (a * n_around + b).ravel()
    faces = np.concatenate([np.stack([idx(i, j), idx(i2, j), idx(i, j2)], 1),
                            np.stack([idx(i2, j), idx(i2, j2), idx(i, j2)], 1)])
    verts, normals = verts.reshape(-1, 3), normals.reshape(-1, 3)
    # Orient faces to agree with the outward normals.
    tri = verts[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.sum(fn * normals[faces].mean(axis=1), axis=1) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces, normals


def merge(*parts):
    """Concatenate (vertices, faces, normals) parts into one, re-indexing the faces."""
    vs, fs, ns, off = [], [], [], 0
    for v, f, n in parts:
        vs.append(v), fs.append(f + off), ns.append(n)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs), np.concatenate(ns)


def plane_part(n: int, size: float, y: float):
    """:func:`grid` with its +y normals: a (vertices, faces, normals) part."""
    v, f = grid(n, size, y)
    return v, f, np.tile([0.0, 1.0, 0.0], (len(v), 1))


def knot_on_plane(n_along: int = 320, n_around: int = 14, plane_n: int = 72):
    """The demo scene: :func:`torus_knot` hovering 0.05 above a 6×6 ground plane."""
    kv, kf, kn = torus_knot(n_along=n_along, n_around=n_around)
    ground = kv[:, 1].min() - 0.05
    return merge((kv, kf, kn), plane_part(plane_n, 6.0, ground))


def lowpoly_knot(n_along: int = 96, n_around: int = 8):
    """The per-texel demo: a low-poly :func:`torus_knot` (1,536 triangles) hovering 0.05 above
    a 6×6 ground of two triangles — the game-asset case, where a per-vertex transport has no
    vertex on the ground to hold the knot's shadow."""
    kv, kf, kn = torus_knot(n_along=n_along, n_around=n_around)
    ground = kv[:, 1].min() - 0.05
    return merge((kv, kf, kn), plane_part(2, 6.0, ground))


def sphere_on_plane(subdivisions: int = 4, plane_n: int = 64):
    """A unit icosphere resting (touching at one point) on a 6×6 plane at y = 0."""
    v, f, n = icosphere(subdivisions)
    return merge((v + [0, 1.0, 0], f, n), plane_part(plane_n, 6.0, 0.0))


#: For each side of a box, (outward axis, proper rotation taking +y to the *inward* normal).
_BOX_SIDES = {
    "-y": ((0, -1, 0), np.eye(3)),                                        # floor, normal +y
    "+y": ((0, 1, 0), np.diag([1.0, -1.0, -1.0])),                        # ceiling, normal −y
    "+x": ((1, 0, 0), np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])),    # normal −x
    "-x": ((-1, 0, 0), np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])),   # normal +x
    "-z": ((0, 0, -1), np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])),   # back, normal +z
    "+z": ((0, 0, 1), np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])),    # front, normal −z
}


def open_box(n: int = 24, size: float = 2.0, centre=(0.0, 0.0, 0.0), open_side: str = "+z"):
    """A box of side ``size`` at ``centre`` without its ``open_side`` wall (``"+z"``, ``"-y"``,
    …): five n×n-vertex walls whose normals face inwards, a small room lit only through its
    opening. The default is the demo's cube [−1, 1]³ open towards +z."""
    if open_side not in _BOX_SIDES:
        raise ValueError(f"open_side must be one of {', '.join(_BOX_SIDES)}, got {open_side!r}")
    v, f = grid(n, size, 0.0)  # facing +y, centred on the origin
    c = np.asarray(centre, dtype=np.float64)
    parts = []
    for side, (axis, rot) in _BOX_SIDES.items():
        if side != open_side:
            offset = c + 0.5 * size * np.asarray(axis, dtype=np.float64)
            parts.append((v @ rot.T + offset, f.copy(), np.tile(rot @ [0, 1.0, 0], (len(v), 1))))
    return merge(*parts)


def icosphere(subdivisions: int = 3, radius: float = 1.0, centre=(0.0, 0.0, 0.0)):
    """trimesh's icosphere of ``radius`` at ``centre`` with its exact (radial) normals."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = np.asarray(s.vertices, dtype=np.float64)
    n = v / np.linalg.norm(v, axis=1, keepdims=True)
    return v * radius + np.asarray(centre, dtype=np.float64), np.asarray(s.faces, np.int64), n


def blob(subdivisions: int = 3, amplitude: float = 0.3, kx: float = 4.0, ky: float = 3.0):
    """A bumpy, closed, non-convex surface: an icosphere with radius
    1 + amplitude·sin(kx·x)·cos(ky·y). Returns (vertices, faces, area-weighted normals)."""
    v, f, _ = icosphere(subdivisions)
    r = 1.0 + amplitude * np.sin(kx * v[:, 0]) * np.cos(ky * v[:, 1])
    v = v * r[:, None]
    return v, f, area_weighted_normals(v, f)


def area_weighted_normals(vertices, faces) -> np.ndarray:
    """Σ over adjacent faces of the face normal × area, normalised: (V, 3) float64."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], cross)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def to_mesh(vertices, faces, normals=None, albedo=0.8, **extra):
    """A :class:`~prt_cli.meshio.Mesh` of arrays: area-weighted normals unless given, a
    uniform albedo (one grey value or R, G, B), ``extra`` passed on (``uv``, ``texture`` …)."""
    from .meshio import Mesh

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = area_weighted_normals(v, f) if normals is None else np.asarray(normals, np.float64)
    alb = np.broadcast_to(np.asarray(albedo, dtype=np.float64), v.shape).copy()
    return Mesh(v, f, n, alb, **extra)
