"""The mesh type and its repairs: per-vertex normals and albedo from what a reader found.

A reader (:mod:`.obj`, :mod:`.trimesh_formats`) produces a :class:`_Raw` (positions, faces and
whatever normals, colours, UVs and textures the file had); :func:`_finish` validates it and
resolves normals and albedo into a :class:`Mesh` by these rules, the same for every format.

Normals
    The file's vertex normals when it has them (normalised). In OBJ a normal belongs to a face
    corner, so one vertex may carry different normals at different corners (hard edges). Rows
    must stay the file's vertices, so such a vertex gets the normalised mean of its corner
    normals; the count is reported (``n_split_normals``). Vertices without a file normal get
    area-weighted face normals (Σ over adjacent faces of the face normal × area). A normal
    given in the file that is zero-length or not finite (``vn 0 0 0``, ``vn nan 0 1``) says
    nothing about the direction: the vertex gets the area-weighted normal instead, and the
    vertices concerned are counted (``n_bad_file_normals``; in OBJ, a vertex with any such
    corner). A normal that is still zero or not finite (zero-area neighbourhood, unreferenced
    vertex) becomes +y and is counted (``n_zero_normals``, among the vertices faces use: an
    unreferenced vertex is counted once, in ``n_unreferenced``). ``flip_normals`` negates
    all of them. Without file normals the winding decides the normals, so faces wound against
    their neighbours (:mod:`.topology`) are a warning, and ``fix_winding`` computes the normals
    from a consistent re-winding instead (the faces themselves stay as in the file: rows and
    fingerprint are the file's). Open edges are counted (``n_boundary_edges``): an open mesh
    shows its backs (conventions §12).

Albedo (per vertex, linear, in [0, 1]), the first that applies:
    1. vertex colours in the file (8-bit or OBJ float colours are display-encoded and decoded
       from sRGB; glTF ``COLOR_0`` is linear by its specification);
    2. the face's material texture (``map_Kd`` / glTF base-colour texture, sRGB-decoded,
       bilinear, wrapping) sampled at the corner's UV — times the glTF base-colour factor;
       an OBJ ``Kd`` beside a ``map_Kd`` is ignored, as most exporters write a placeholder
       there;
    3. the material's base colour (``Kd`` / ``baseColorFactor``);
    4. the ``albedo`` argument (``--albedo``, default 0.8 grey).
    A vertex shared by faces with different materials (or UV seams) gets the mean over its
    face corners. A missing ``.mtl`` or texture file, or a ``usemtl`` naming an undefined
    material, is a warning (:attr:`Mesh.warnings`) and falls back to the next rule.

Problems that are repaired rather than refused, each counted: polygons triangulated,
degenerate (zero-area) triangles — kept so face indices match the file, but they cover no area,
so no ray hits them and they add nothing to normals — zero-length or NaN file normals, zero
normals, split normals, unreferenced vertices. NaN/Inf coordinates, coordinates beyond
±:data:`~prt_cli.conventions.MAX_COORDINATE` (Embree's float32 arithmetic overflows), no
vertices, no faces, an index outside the vertex list, an unsupported extension or a file the
format's reader rejects raise :class:`~prt_cli.errors.InputError` (for the trimesh formats
the message says which format and why, without the reader's internals).

The fingerprint (:func:`mesh_fingerprint`) is a hash of positions and faces that a transport
file records, so that it is refused for any other mesh (conventions §5).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..conventions import MAX_COORDINATE
from ..texture import sample_uv as sample_texture
from .topology import EdgeCounts, PositionGroups, consistent_faces, edge_counts, position_groups

#: A triangle is degenerate when its area is below this fraction of (bounding-box diagonal)².
#: 1e-14 is ~ float64 rounding of products of coordinates of that size: only truly flat
#: triangles (repeated or collinear vertices) are counted.
DEGENERATE_AREA = 1e-14

#: Two corner normals of one vertex are "different" when their unit vectors differ by more than
#: this (≈ 0.06°); files written with 6 decimals differ by ~1e-6 when they mean the same normal.
SPLIT_NORMAL_TOL = 1e-3

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)


@dataclass
class Mesh:
    """A triangle mesh with per-vertex normals and albedo, rows = the file's vertices.

    vertices : (V, 3) float64, world units.
    faces : (F, 3) int64, counter-clockwise seen from the front (the normal side).
    normals : (V, 3) float64, unit.
    vertex_albedo : (V, 3) float64 in [0, 1], linear.
    uv : (V, 2) float64 or None, texture coordinates (OBJ/glTF convention, v up), first corner's.
    corner_uv : (F, 3, 2) float64 or None, each face corner's own UV (exact across UV seams).
    texture : (H, W, 3) float32 linear or None, the (first) base-colour texture.
    winding_fixed, normals_flipped, normals_welded : how the normals were made (from a
    consistent re-winding, negated, averaged over each shared position by
    :func:`~.welding.welded_normals`), so that :func:`as_baked` makes each change once.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    vertex_albedo: np.ndarray
    uv: np.ndarray | None = None
    texture: np.ndarray | None = None
    path: str | None = None
    corner_uv: np.ndarray | None = None
    normals_source: str = "area-weighted"
    albedo_source: str = "--albedo"
    n_triangulated: int = 0
    n_degenerate_faces: int = 0
    n_zero_normals: int = 0
    n_split_normals: int = 0
    n_unreferenced: int = 0
    n_bad_file_normals: int = 0
    winding_fixed: bool = False
    normals_flipped: bool = False
    normals_welded: bool = False
    warnings: list[str] = field(default_factory=list)
    _fingerprint: str | None = field(default=None, repr=False)
    _groups: PositionGroups | None = field(default=None, repr=False)
    _edges: EdgeCounts | None = field(default=None, repr=False)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def fingerprint(self) -> str:
        """:func:`mesh_fingerprint` of positions and faces (16 hex digits)."""
        if self._fingerprint is None:
            self._fingerprint = mesh_fingerprint(self.vertices, self.faces)
        return self._fingerprint

    @property
    def position_groups(self) -> PositionGroups:
        """The vertices grouped by equal positions (:func:`~.topology.position_groups`),
        made once and kept: the edge counts, the weld and the advice about split meshes all
        read the same grouping."""
        if self._groups is None:
            self._groups = position_groups(self.vertices)
        return self._groups

    @property
    def edges(self) -> EdgeCounts:
        """The edges' :class:`~.topology.EdgeCounts` (positions welded), counted when first
        asked for and kept: an argsort over 3F edges (~1 s at 2 M triangles) that a load
        whose normals come from the file, and a render or an export, do not need."""
        if self._edges is None:
            self._edges = edge_counts(self.vertices, self.faces, self.position_groups)
        return self._edges

    @property
    def n_boundary_edges(self) -> int:
        """Edges used by one face (an open mesh)."""
        return self.edges.boundary

    @property
    def n_inconsistent_edges(self) -> int:
        """Edges whose two faces are wound against each other."""
        return self.edges.inconsistent

    @property
    def scale(self) -> float:
        """Bounding-box diagonal (world units)."""
        return float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))

    def repairs(self) -> list[str]:
        """Human-readable lines for every repaired problem (empty when there was none)."""
        out = []
        for n, what in ((self.n_triangulated, "polygons triangulated"),
                        (self.n_degenerate_faces, "degenerate (zero-area) triangles kept, ignored"),
                        (self.n_split_normals, "vertices with different normals per corner "
                                               "(averaged)"),
                        (self.n_bad_file_normals, "vertices with a zero-length or NaN normal in "
                                                  "the file (area-weighted normal used)"),
                        (self.n_zero_normals, "vertices without a usable normal (set to +y)"),
                        (self.n_inconsistent_edges if self.winding_fixed else 0,
                         "edges between faces wound against each other (normals computed "
                         "from a consistent winding, --fix-winding)"),
                        (self.n_unreferenced, "vertices used by no face")):
            if n:
                out.append(f"{n} {what}")
        return out



def baked_weld(meta: dict | None) -> int:
    """How many shared positions a transport's bake welded (``prt bake --weld``), from its
    metadata ``meta``: its ``welded`` count, 0 when it did not weld (or the field is not a
    whole number: a boolean or a string from a hostile file weld nothing)."""
    welded = (meta or {}).get("welded")
    if isinstance(welded, (int, np.integer)) and not isinstance(welded, bool) and welded > 0:
        return int(welded)
    return 0


def as_baked(mesh, meta: dict | None):
    """``mesh`` with its normals made the way the bake that wrote ``meta`` (a transport's
    metadata) made them: computed from a consistent winding if it was baked with
    ``fix_winding`` and the winding needs it, negated if it was baked with ``flip_normals``
    and this mesh was not loaded so, averaged over each shared position if it was baked with
    ``--weld`` (``welded`` > 0). The fingerprint (positions and faces) does not see normals, so
    a transport says how its normals were made and every consumer — the renderer, the
    exports — follows it; which side is a surface's front depends on them (conventions §12).

    ``mesh`` is the file's (or one already made as baked for the same transport): each change
    is recorded on the mesh (``winding_fixed``, ``normals_flipped``, ``normals_welded``) and
    made once, so the layers that each call this (a command, then the renderer or the
    exporter) do the work once. A weld is not undone: give every transport the file's mesh.
    Returns ``mesh`` itself when nothing changes (and any object that is not a :class:`Mesh`).
    """
    import dataclasses

    meta = meta or {}
    if not isinstance(mesh, Mesh):
        return mesh
    normals = mesh.normals
    fixed, welded_now = mesh.winding_fixed, mesh.normals_welded
    if (bool(meta.get("fix_winding", False)) and not fixed
            and mesh.normals_source == "area-weighted" and mesh.n_inconsistent_edges):
        normals = _unit(_area_weighted(mesh.vertices,
                                       consistent_faces(mesh.vertices, mesh.faces,
                                                        mesh.position_groups)))
        normals[~_usable(normals)] = (0.0, 1.0, 0.0)
        normals = -normals if mesh.normals_flipped else normals
        fixed, welded_now = True, False          # new normals: a weld is made again below
    flipped = mesh.normals_flipped
    if bool(meta.get("flip_normals", False)) != flipped:
        normals, flipped = -normals, not flipped  # (negating commutes with the weld's mean)
    if normals is not mesh.normals:
        warnings = ([w for w in mesh.warnings if "--fix-winding" not in w] if fixed
                    else mesh.warnings)
        mesh = dataclasses.replace(mesh, normals=normals, winding_fixed=fixed,
                                   normals_flipped=flipped, normals_welded=welded_now,
                                   warnings=warnings)
    if baked_weld(meta) and not mesh.normals_welded:
        # a --weld bake: the normals averaged over each shared position (.welding)
        from .welding import welded_normals

        mesh = welded_normals(mesh)
    return mesh


def mesh_fingerprint(vertices: np.ndarray, faces: np.ndarray) -> str:
    """A short hash of positions (as float32) and faces (as int64): refuses mismatched meshes.

    ``vertices`` (V, 3), ``faces`` (F, 3). Returns 16 hex digits.
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f4").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()[:16]


def apply_texture(mesh: Mesh, texture: np.ndarray, source: str = "--texture") -> Mesh:
    """Use ``texture`` (H, W, ≥3) linear as every face's albedo map, through the mesh's UVs.

    For models whose material does not name their texture (e.g. GAMES202's Mary). Sets
    ``mesh.texture`` and ``mesh.vertex_albedo`` (mean over each vertex's corners of the
    bilinear texture value) in place and returns the mesh. Raises InputError without UVs.
    """
    if mesh.corner_uv is None:
        raise InputError("has no texture coordinates (vt) to map a texture with", mesh.path)
    tex = np.clip(np.asarray(texture, dtype=np.float32)[:, :, :3], 0.0, 1.0)
    vals = sample_texture(tex, mesh.corner_uv.reshape(-1, 2))
    idx = mesh.faces.reshape(-1)
    count = np.bincount(idx, minlength=mesh.n_vertices)
    got = count > 0
    for k in range(3):
        s = np.bincount(idx, weights=vals[:, k], minlength=mesh.n_vertices)
        mesh.vertex_albedo[got, k] = s[got] / count[got]
    mesh.texture = tex
    mesh.albedo_source = source
    return mesh


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decoding of display values in [0, 1], in float64 (albedos)."""
    from ..imageio import srgb_to_linear as decode

    return decode(v, dtype=np.float64)


# --------------------------------------------------------------------------- raw geometry

@dataclass
class _Raw:
    """What a reader produces before normals/albedo are resolved."""

    vertices: np.ndarray                      # (V, 3) float64
    faces: np.ndarray                         # (F, 3) int64
    corner_normals: np.ndarray | None = None  # (F, 3, 3) float64, NaN where absent
    corner_normal_given: np.ndarray | None = None  # (F, 3) bool, the corner names a normal
    vertex_normals: np.ndarray | None = None  # (V, 3) float64 (per-vertex formats)
    corner_albedo: np.ndarray | None = None   # (F, 3, 3) float64, NaN where not given
    vertex_albedo: np.ndarray | None = None   # (V, 3) float64 (vertex colours)
    uv: np.ndarray | None = None              # (V, 2)
    corner_uv: np.ndarray | None = None       # (F, 3, 2)
    texture: np.ndarray | None = None
    albedo_source: str = "--albedo"
    default_albedo: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_ALBEDO))
    n_triangulated: int = 0
    warnings: list[str] = field(default_factory=list)


def _finish(raw: _Raw, path: Path, flip_normals: bool, fix_winding: bool = False) -> Mesh:
    v, f = raw.vertices, raw.faces
    nv = v.shape[0]
    if nv == 0:
        raise InputError("mesh has no vertices", path)
    if f.shape[0] == 0:
        raise InputError("mesh has no faces (a point cloud or lines only?)", path)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        raise InputError("{n} vertices have NaN or Inf coordinates (first: vertex {first})",
                         path, n=int(bad.sum()), first=first + 1)
    huge = (np.abs(v) > MAX_COORDINATE).any(axis=1)
    if huge.any():
        first = int(np.argmax(huge))
        raise InputError("{n} vertices have coordinates beyond ±{limit}, too large for float32 "
                         "ray casting (first: vertex {first}, {value}); rescale the mesh", path,
                         n=int(huge.sum()), limit=f"{MAX_COORDINATE:g}", first=first + 1,
                         value=f"{np.abs(v[first]).max():.3g}")
    if f.min() < 0 or f.max() >= nv:
        raise InputError("a face refers to vertex {index}, but there are only {nv}", path,
                         index=int(f.max()) + 1, nv=nv)
    scale = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))

    # Area-weighted normals: the cross product's length is twice the area.
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    degenerate = area2 <= 2.0 * DEGENERATE_AREA * max(scale, 1e-300) ** 2
    if degenerate.all():
        # Nothing to cast rays at or shade: a bake would write transport of points.
        raise InputError("every one of its {n} triangles is degenerate (zero area)", path,
                         n=len(f))
    n_area = _scatter_sum(f, np.repeat(cross[:, None, :], 3, axis=1), nv)

    referenced = np.zeros(nv, dtype=bool)
    referenced[f.reshape(-1)] = True

    normals = _unit(n_area)
    source = "area-weighted"
    n_split = 0
    n_bad_file = 0
    if raw.vertex_normals is not None:
        fn = _unit(np.asarray(raw.vertex_normals, dtype=np.float64))
        ok = _usable(fn)
        n_bad_file = int((~ok).sum())
        normals = np.where(ok[:, None], fn, normals)
        source = "file" if ok[referenced].all() else "file+area-weighted"
    elif raw.corner_normals is not None:
        cn = _unit(raw.corner_normals.reshape(-1, 3))
        have = _usable(cn)
        given = (raw.corner_normal_given.reshape(-1) if raw.corner_normal_given is not None
                 else np.ones_like(have))
        # A vertex with a useless normal at any corner takes the area-weighted normal, so
        # what the report says ("area-weighted normal used") is what happened.
        bad_vertex = np.zeros(nv, dtype=bool)
        bad_vertex[f.reshape(-1)[given & ~have]] = True
        n_bad_file = int(bad_vertex.sum())
        have &= ~bad_vertex[f.reshape(-1)]
        idx = f.reshape(-1)[have]
        cn = cn[have]
        total = np.zeros((nv, 3))
        for k in range(3):
            total[:, k] = np.bincount(idx, weights=cn[:, k], minlength=nv)
        count = np.bincount(idx, minlength=nv)
        # A vertex's corner normals disagree if any differs from their mean direction.
        mean = _unit(total)
        dev = np.linalg.norm(cn - mean[idx], axis=1)
        split = np.zeros(nv, dtype=bool)
        split[idx[dev > SPLIT_NORMAL_TOL]] = True
        n_split = int(split.sum())
        ok = (count > 0) & np.isfinite(mean).all(axis=1) & (np.linalg.norm(total, axis=1) > 1e-12)
        normals = np.where(ok[:, None], mean, normals)
        source = "file" if ok[referenced].all() else "file+area-weighted"

    # The winding decides the normals only when the file gives none: only then are the edges
    # counted at load (the Mesh counts them when first asked for otherwise).
    groups = edges = None
    warnings = list(raw.warnings)
    fixed = False
    if source == "area-weighted":
        groups = position_groups(v)
        edges = edge_counts(v, f, groups)
    if edges is not None and edges.inconsistent:
        if fix_winding:
            normals = _unit(_area_weighted(v, consistent_faces(v, f, groups)))
            fixed = True
        else:
            warnings.append(
                f"{edges.inconsistent} edges join faces wound in opposite directions and the "
                "file has no normals: the normals computed from the winding point both ways "
                "(dark patches, backs taken for fronts); --fix-winding computes them from a "
                "consistent winding")

    zero = ~_usable(normals)
    normals[zero] = (0.0, 1.0, 0.0)
    if flip_normals:
        normals = -normals

    albedo = _resolve_albedo(raw, f, nv)

    return Mesh(
        vertices=v, faces=f, normals=normals, vertex_albedo=albedo, uv=raw.uv,
        texture=raw.texture, path=str(path), corner_uv=raw.corner_uv, normals_source=source,
        albedo_source=raw.albedo_source, n_triangulated=raw.n_triangulated,
        # an unreferenced vertex has no normal to lose: it is counted once, as unreferenced
        n_degenerate_faces=int(degenerate.sum()), n_zero_normals=int((zero & referenced).sum()),
        n_split_normals=n_split, n_unreferenced=int((~referenced).sum()),
        n_bad_file_normals=n_bad_file, winding_fixed=fixed,
        normals_flipped=bool(flip_normals), warnings=warnings, _groups=groups, _edges=edges)


def _resolve_albedo(raw: _Raw, f: np.ndarray, nv: int) -> np.ndarray:
    if raw.vertex_albedo is not None:
        return np.clip(raw.vertex_albedo, 0.0, 1.0)
    base = np.tile(raw.default_albedo, (nv, 1))
    if raw.corner_albedo is None:
        return base
    ca = raw.corner_albedo.reshape(-1, 3)
    have = np.isfinite(ca).all(axis=1)
    idx = f.reshape(-1)[have]
    count = np.bincount(idx, minlength=nv)
    out = base
    got = count > 0
    for k in range(3):
        s = np.bincount(idx, weights=ca[have, k], minlength=nv)
        out[got, k] = s[got] / count[got]
    return np.clip(out, 0.0, 1.0)


def _area_weighted(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Σ over each vertex's faces of the face normal × twice its area, (V, 3) (not unit)."""
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return _scatter_sum(f, np.repeat(cross[:, None, :], 3, axis=1), v.shape[0])


def _scatter_sum(f: np.ndarray, values: np.ndarray, nv: int) -> np.ndarray:
    """Σ over face corners of values (F, 3, 3) into their vertices → (V, 3)."""
    idx = f.reshape(-1)
    vals = values.reshape(-1, 3)
    out = np.empty((nv, 3))
    for k in range(3):
        out[:, k] = np.bincount(idx, weights=vals[:, k], minlength=nv)
    return out


def _unit(a: np.ndarray) -> np.ndarray:
    """Rows of ``a`` (..., 3) scaled to unit length; zero, NaN and Inf rows become zero.

    Divided by the largest component first so that lengths beyond float64's range
    (``vn 1e200 0 0``) still give their direction instead of overflowing.
    """
    a = np.asarray(a, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        big = np.abs(a).max(axis=-1, keepdims=True)
        b = np.where(big > 0, a / np.where(big > 0, big, 1.0), 0.0)
        n = np.linalg.norm(b, axis=-1, keepdims=True)
        return np.where(n > 0, b / np.where(n > 0, n, 1.0), 0.0)


def _usable(unit: np.ndarray) -> np.ndarray:
    """(N,) bool: the row of :func:`_unit`'s output is a direction (finite, not zero)."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(unit).all(axis=1) & (np.linalg.norm(unit, axis=1) > 0.5)

