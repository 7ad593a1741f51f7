"""Two properties of a mesh that decide how well per-vertex transport can show it, and the weld.

**Split at duplicated positions.** Many files repeat a vertex where its normal or UV changes
(UV seams, the patches of the Newell teapot, GAMES202's Mary: 1,900 of 7,419). prt keeps the
file's rows (conventions §9), so each copy is baked on its own: the copies see the same light
but different sample rays and, at a hard edge, different normals, and the seam shows as a
line. :func:`weld` merges the vertices whose positions are equal — bit for bit, as a file's
copies are (:func:`~.topology.position_groups`, the one grouping of positions prt makes) —
into one vertex (normals averaged over the copies, albedo averaged), for the bake only: the
transport is baked on the welded mesh and its rows copied back to every copy
(:func:`prt_cli.transport.bake` with ``weld=True``, ``prt bake --weld``), so the file's rows
are still the mesh file's vertices, welded ones sharing one row's values. Per texel the rows
are texels, and a weld only averages the normals they interpolate (:func:`welded_normals`).

**Coarse for its bands.** n bands hold angular detail down to about π/n: the shadow or bounce
light that geometry at the mesh's own scale (its bounding radius r) casts varies across the
surface over about r·π/n, which vertices spaced more than half that apart cannot hold —
Gouraud interpolation blurs it into the triangles. :func:`coarseness` measures the
area-weighted median of the triangles' longest edges against r·π/(2n) (on the assets: the
Stanford bunny 0.017 r, the teapot and Mary 0.09 r, a Cornell box 1.6 r; 8 bands need
0.196 r), and a surface whose baked transport is the same everywhere is never coarse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .topology import position_groups


def duplicated_vertices(vertices) -> int:
    """How many vertices repeat the position of an earlier one (V − distinct positions) of
    ``vertices`` (V, 3), or of a :class:`~.mesh.Mesh` (whose grouping is made once and kept,
    :attr:`~.mesh.Mesh.position_groups`)."""
    groups = getattr(vertices, "position_groups", None)
    if groups is None:
        groups = position_groups(vertices)
    return int(groups.inverse.shape[0]) - groups.count


def weld(mesh):
    """(welded :class:`~.mesh.Mesh`, inverse (V,) int64): ``mesh`` with its equal positions
    merged (:attr:`~.mesh.Mesh.position_groups`), for a bake whose rows are then copied back
    with ``rows[inverse]``; ``mesh`` itself and ``arange(V)`` when no two vertices share a
    position.

    The welded mesh's faces index the merged vertices (a face whose corners merge keeps its
    place, degenerate); its normals are the normalised sum over each group's copies of their
    normals (so a hard edge bakes smooth — what welding is for), its albedo the group's mean,
    its per-corner UVs and texture unchanged. It has a fingerprint of its own (a cluster's
    cache of scenes must not take it for the file's mesh): the caller records the file's in
    the transport it bakes.
    """
    from .mesh import Mesh, _unit

    groups = mesh.position_groups
    inverse, first, n = groups.inverse, groups.first, groups.count
    if n == mesh.n_vertices:
        return mesh, np.arange(n, dtype=np.int64)
    count = np.bincount(inverse, minlength=n).astype(np.float64)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)[first]
    normals = np.empty((n, 3))
    albedo = np.empty((n, 3))
    for k in range(3):
        normals[:, k] = np.bincount(inverse, weights=mesh.normals[:, k], minlength=n)
        albedo[:, k] = np.bincount(inverse, weights=mesh.vertex_albedo[:, k], minlength=n) / count
    normals = _unit(normals)
    lost = ~(np.linalg.norm(normals, axis=1) > 0.5)       # copies facing opposite ways
    normals[lost] = np.asarray(mesh.normals, dtype=np.float64)[first[lost]]
    uv = None if mesh.uv is None else np.asarray(mesh.uv)[first]
    welded = Mesh(vertices=vertices, faces=inverse[np.asarray(mesh.faces)], normals=normals,
                  vertex_albedo=albedo, uv=uv, texture=mesh.texture, path=mesh.path,
                  corner_uv=mesh.corner_uv, normals_source=mesh.normals_source,
                  albedo_source=mesh.albedo_source, winding_fixed=mesh.winding_fixed,
                  normals_flipped=mesh.normals_flipped, normals_welded=True,
                  _edges=mesh._edges)             # its positions are the mesh's: the same edges
    return welded, inverse


@dataclass(frozen=True)
class Coarseness:
    """:func:`coarseness` of a mesh for a band count: ``edge`` (the area-weighted median of
    the triangles' longest edges, world units), ``detail`` (r·π/(2n): the spacing n bands
    need), and ``coarse``: edge > detail on a surface whose light does vary."""

    edge: float
    detail: float
    coarse: bool


def coarseness(vertices: np.ndarray, faces: np.ndarray, n_bands: int,
               transport: np.ndarray | None = None) -> Coarseness:
    """Whether per-vertex transport of ``n_bands`` bands is too coarse on this mesh (see the
    module): vertices (V, 3), faces (F, 3). ``transport`` (V, n², …), when given, is the
    baked one: a mesh whose every vertex has the same transport (a lone flat patch that
    nothing shadows) has no detail to lose and is never coarse."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                               np.linalg.norm(a - c, axis=1)]), axis=0)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))        # the camera's bounding sphere
    radius = float(np.sqrt(np.max(np.sum((v - centre) ** 2, axis=1))))
    detail = radius * math.pi / (2.0 * max(int(n_bands), 1))
    if not np.any(area > 0):
        return Coarseness(0.0, detail, False)
    order = np.argsort(longest, kind="stable")
    cum = np.cumsum(area[order])
    edge = float(longest[order][np.searchsorted(cum, 0.5 * cum[-1])])
    varies = True
    if transport is not None and edge > detail:
        # only a mesh coarse for its bands asks whether its light varies: the check reads
        # the whole transport (in float64), which a fine mesh need not pay for
        t = np.asarray(transport, dtype=np.float64).reshape(len(v), -1)
        used = np.unique(f)
        spread = np.ptp(t[used], axis=0).max()
        varies = bool(spread > 1e-6 * max(float(np.abs(t[used]).max()), 1e-300))
    return Coarseness(edge, detail, edge > detail and varies)


def welded_normals(mesh):
    """``mesh`` (a shallow copy) with the normals of :func:`weld` on every copy of a shared
    position, marked :attr:`~.mesh.Mesh.normals_welded`: the normals a ``--weld`` bake's
    texels interpolate, and what ``prt render``, ``prt view`` and ``prt export`` shade a
    ``--weld`` bake's mesh with, so that the lights' per-pixel light has no seam where the
    transport has none. The rows, positions, faces and UVs are the file's. A mesh already
    marked is returned as it is: welding is made once however many consumers ask."""
    import dataclasses

    if mesh.normals_welded:
        return mesh
    welded, inverse = weld(mesh)
    normals = mesh.normals if welded is mesh else np.asarray(welded.normals)[inverse]
    return dataclasses.replace(mesh, normals=normals, normals_welded=True)
