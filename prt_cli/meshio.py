"""Mesh loading for baking and rendering: the file's own vertices, normals and albedo.

:func:`load_mesh` returns a :class:`Mesh` whose rows are **the file's vertices, in file order**
— no merging, no reordering, no splitting — so a transport file's row v is vertex v of the mesh
file, whichever prt command reads it.

Formats
    - **OBJ** is read by prt's own vectorised reader. trimesh 5.2.5's OBJ loader cannot keep
      that promise: it splits vertices per material and per (v, vt, vn) corner combination
      (the textured Mary mesh becomes 14,564 rows for its 7,419 vertices), and it resolves
      negative (relative) indices against the end of the file instead of the current position
      (the Cornell box loads 32 of its 72 vertices). The reader here supports ``v`` (with
      optional ``w`` or ``r g b`` vertex colours), ``vt``, ``vn``, ``f`` with any of
      ``i``, ``i/t``, ``i//n``, ``i/t/n``, positive or negative indices, polygons (fan
      triangulated), ``usemtl``/``mtllib`` with ``Kd`` and ``map_Kd``. Lines, points, curves,
      and everything else are ignored.
    - **PLY, STL, OFF, GLB/glTF** (and anything else trimesh reads) go through trimesh with
      ``process=False, maintain_order=True``; a scene's geometries are transformed to world
      space and concatenated, each keeping its own vertex rows.

Normals
    The file's vertex normals when it has them (normalised). In OBJ a normal belongs to a face
    corner, so one vertex may carry different normals at different corners (hard edges). Rows
    must stay the file's vertices, so such a vertex gets the normalised mean of its corner
    normals; the count is reported (``n_split_normals``). Vertices without a file normal get
    area-weighted face normals (Σ over adjacent faces of the face normal × area). A normal
    given in the file that is zero-length or not finite (``vn 0 0 0``, ``vn nan 0 1``) says
    nothing about the direction: the vertex gets the area-weighted normal instead, and the
    vertices concerned are counted (``n_bad_file_normals``; in OBJ, a vertex with any such
    corner). A normal that is still zero or not finite (unreferenced vertex, zero-area
    neighbourhood) becomes +y and is counted (``n_zero_normals``). ``flip_normals`` negates
    all of them.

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
±:data:`~prt_cli.raycast.MAX_COORDINATE` (Embree's float32 arithmetic overflows), no
vertices, no faces, an index outside the vertex list, an unsupported extension or a file the
format's reader rejects raise :class:`~prt_cli.errors.InputError` (for the trimesh formats
the message says which format and why, without the reader's internals).
"""

from __future__ import annotations

import logging
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError
from .formats import mesh_fingerprint
from .raycast import MAX_COORDINATE
from .texture import sample_uv as sample_texture

#: Extensions routed to prt's own OBJ reader.
OBJ_EXTENSIONS = (".obj",)

#: Extensions read through trimesh, with the format name used in messages. Anything else is
#: refused up front (trimesh also reads point clouds, DXF drawings and archives, none of which
#: is a triangle mesh to bake).
TRIMESH_FORMATS = {".ply": "PLY", ".stl": "STL", ".off": "OFF", ".glb": "GLB", ".gltf": "glTF"}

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
    warnings: list[str] = field(default_factory=list)
    _fingerprint: str | None = field(default=None, repr=False)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def fingerprint(self) -> str:
        """:func:`formats.mesh_fingerprint` of positions and faces (16 hex digits)."""
        if self._fingerprint is None:
            self._fingerprint = mesh_fingerprint(self.vertices, self.faces)
        return self._fingerprint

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
                        (self.n_unreferenced, "vertices used by no face")):
            if n:
                out.append(f"{n} {what}")
        return out


# --------------------------------------------------------------------------- public API

def load_mesh(path, *, flip_normals: bool = False, albedo=DEFAULT_ALBEDO) -> Mesh:
    """Load a mesh file as a :class:`Mesh` (see the module docstring for every rule).

    path : OBJ, PLY, STL, OFF, GLB/glTF, … ; flip_normals : negate the normals;
    albedo : (3,) linear RGB in [0, 1] for vertices the file gives no colour.
    Raises InputError (one line naming the file) for unreadable or invalid meshes.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", path)
    if p.is_dir():
        raise InputError("is a directory, expected a mesh file", path)
    default = np.clip(np.asarray(albedo, dtype=np.float64).reshape(3), 0.0, 1.0)
    ext = p.suffix.lower()
    if ext in OBJ_EXTENSIONS:
        raw = _read_obj(p, default)
    elif ext in TRIMESH_FORMATS:
        raw = _read_trimesh(p, default, TRIMESH_FORMATS[ext])
    else:
        raise InputError(f"unsupported mesh format {p.suffix or '(no extension)'!r} "
                         "(prt reads OBJ, PLY, STL, OFF, GLB and glTF)", path)
    return _finish(raw, p, flip_normals)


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
    from .imageio import srgb_to_linear as decode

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


def _finish(raw: _Raw, path: Path, flip_normals: bool) -> Mesh:
    v, f = raw.vertices, raw.faces
    nv = v.shape[0]
    if nv == 0:
        raise InputError("mesh has no vertices", path)
    if f.shape[0] == 0:
        raise InputError("mesh has no faces (a point cloud or lines only?)", path)
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        raise InputError(f"{int(bad.sum())} vertices have NaN or Inf coordinates "
                         f"(first: vertex {first + 1})", path)
    huge = (np.abs(v) > MAX_COORDINATE).any(axis=1)
    if huge.any():
        first = int(np.argmax(huge))
        raise InputError(f"{int(huge.sum())} vertices have coordinates beyond ±{MAX_COORDINATE:g}, "
                         f"too large for float32 ray casting (first: vertex {first + 1}, "
                         f"{np.abs(v[first]).max():.3g}); rescale the mesh", path)
    if f.min() < 0 or f.max() >= nv:
        raise InputError(f"a face refers to vertex {int(f.max()) + 1}, but there are only {nv}",
                         path)
    scale = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))

    # Area-weighted normals: the cross product's length is twice the area.
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    degenerate = area2 <= 2.0 * DEGENERATE_AREA * max(scale, 1e-300) ** 2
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

    zero = ~_usable(normals)
    normals[zero] = (0.0, 1.0, 0.0)
    if flip_normals:
        normals = -normals

    albedo = _resolve_albedo(raw, f, nv)

    return Mesh(
        vertices=v, faces=f, normals=normals, vertex_albedo=albedo, uv=raw.uv,
        texture=raw.texture, path=str(path), corner_uv=raw.corner_uv, normals_source=source,
        albedo_source=raw.albedo_source, n_triangulated=raw.n_triangulated,
        n_degenerate_faces=int(degenerate.sum()), n_zero_normals=int(zero.sum()),
        n_split_normals=n_split, n_unreferenced=int((~referenced).sum()),
        n_bad_file_normals=n_bad_file, warnings=list(raw.warnings))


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


# --------------------------------------------------------------------------- OBJ

_OBJ_LINE = re.compile(r"^[ \t]*(v|vt|vn|f|usemtl|mtllib)[ \t]+([^\n]*)", re.M)


def _read_obj(path: Path, default: np.ndarray) -> _Raw:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", path) from None
    text = data.decode("utf-8", errors="replace")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    text = text.replace("\\\n", " ")
    matches = _OBJ_LINE.findall(text)
    if not matches:
        raise InputError("no vertices or faces found (empty or not an OBJ file)", path)
    tags_l, rests_l = zip(*matches)
    tags = np.array(tags_l)
    rests = np.array(rests_l, dtype=object)
    if "#" in text:
        rests = np.array([r.split("#", 1)[0] for r in rests], dtype=object)

    is_v, is_vt, is_vn, is_f = (tags == t for t in ("v", "vt", "vn", "f"))
    vdata, counts = _floats(rests[is_v], path, "v")
    if vdata is None:
        raise InputError("mesh has no vertices", path)
    if counts.min() < 3:
        raise InputError("a 'v' line has fewer than 3 coordinates", path)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    vertices = vdata[starts[:, None] + np.arange(3)]
    colours = None
    if counts.min() >= 6:
        last = starts + counts
        colours = vdata[last[:, None] - 3 + np.arange(3)]

    uv_all = _leading_columns(rests[is_vt], path, "vt", 2) if is_vt.any() else None
    vn_all = _leading_columns(rests[is_vn], path, "vn", 3) if is_vn.any() else None

    raw = _Raw(vertices=vertices, faces=np.zeros((0, 3), np.int64), default_albedo=default)
    if not is_f.any():
        return raw

    # Per face line: how many v/vt/vn lines precede it (to resolve relative indices), and the
    # material in force (the last usemtl before it).
    line_no = np.arange(tags.shape[0])
    n_before = {k: np.cumsum(m)[is_f] for k, m in (("v", is_v), ("vt", is_vt), ("vn", is_vn))}
    last_mtl = np.maximum.accumulate(np.where(tags == "usemtl", line_no, -1))[is_f]

    face_rests = rests[is_f]
    tokens_per_face = [r.split() for r in face_rests]
    ncorner = np.fromiter((len(t) for t in tokens_per_face), dtype=np.int64,
                          count=len(tokens_per_face))
    tokens = np.array([tok for t in tokens_per_face for tok in t])
    fields = _face_fields(tokens, path)            # (C, 3) int64, 0 = absent
    face_of_corner = np.repeat(np.arange(len(ncorner)), ncorner)
    vi = _resolve(fields[:, 0], n_before["v"][face_of_corner], vertices.shape[0], path, "vertex")
    if (vi < 0).any():
        raise InputError("a face corner has no vertex index", path)
    ti = _resolve(fields[:, 1], n_before["vt"][face_of_corner],
                  0 if uv_all is None else uv_all.shape[0], path, "texture coordinate")
    ni = _resolve(fields[:, 2], n_before["vn"][face_of_corner],
                  0 if vn_all is None else vn_all.shape[0], path, "normal")

    # Fan-triangulate polygons; faces with < 3 corners (malformed) are dropped with a warning.
    corner_start = np.concatenate([[0], np.cumsum(ncorner)[:-1]])
    tri_corners, tri_face = [], []
    for k in np.unique(ncorner):
        if k < 3:
            continue
        sel = np.nonzero(ncorner == k)[0]
        s = corner_start[sel]
        j = np.arange(1, k - 1)
        c = np.stack([np.repeat(s, k - 2), (s[:, None] + j).ravel(), (s[:, None] + j + 1).ravel()],
                     axis=1)
        tri_corners.append(c)
        tri_face.append(np.stack([np.repeat(sel, k - 2), np.tile(j, len(sel))], axis=1))
    n_short = int((ncorner < 3).sum())
    if n_short:
        raw.warnings.append(f"{n_short} faces with fewer than 3 corners ignored")
    if not tri_corners:
        return raw
    key = np.concatenate(tri_face)
    order = np.lexsort((key[:, 1], key[:, 0]))
    tc = np.concatenate(tri_corners)[order]       # (F, 3) corner indices in file order
    raw.faces = vi[tc]
    raw.n_triangulated = int((ncorner > 3).sum())

    if vn_all is not None:
        have = ni[tc] >= 0
        cn = np.full(tc.shape + (3,), np.nan)
        cn[have] = vn_all[ni[tc][have]]
        raw.corner_normals = cn
        raw.corner_normal_given = have

    if uv_all is not None:
        # The per-vertex uv: the first corner that names one (vertices appear in many faces).
        cuv = ti[tc].reshape(-1)
        fv = raw.faces.reshape(-1)
        got = cuv >= 0
        if got.any():
            uv = np.full((vertices.shape[0], 2), np.nan)
            verts, pos = np.unique(fv[got], return_index=True)   # first corner of each vertex
            uv[verts] = uv_all[cuv[got][pos]]
            raw.uv = np.where(np.isfinite(uv), uv, 0.0)
            corner = raw.uv[raw.faces].copy()                   # corners without vt: vertex uv
            have = ti[tc] >= 0
            corner[have] = uv_all[ti[tc][have]]
            raw.corner_uv = corner

    if colours is not None:
        raw.vertex_albedo = srgb_to_linear(np.clip(colours, 0.0, 1.0))
        raw.albedo_source = "vertex colours"
        return raw

    # Materials.
    mtl_names = [r.strip() for r in rests[tags == "mtllib"]]
    materials = _read_mtls(path, mtl_names, raw.warnings)
    # Triangles are in file order, k − 2 per polygon line (short faces contribute none).
    face_mtl = last_mtl[np.repeat(np.arange(len(ncorner)), np.maximum(ncorner - 2, 0))]
    if not (face_mtl >= 0).any():
        return raw
    corner_alb = np.full(tc.shape + (3,), np.nan)
    corner_ti = ti[tc]
    sources = set()
    for line in np.unique(face_mtl[face_mtl >= 0]):
        name = str(rests[line]).strip()
        sel = face_mtl == line
        mat = materials.get(name)
        if mat is None:
            if materials or mtl_names:
                msg = f"material {name!r} is not defined in the .mtl; its faces use --albedo"
                if msg not in raw.warnings:
                    raw.warnings.append(msg)
            continue
        tex = mat.get("texture")
        if tex is not None and uv_all is not None:
            t_sel = corner_ti[sel]
            ok = t_sel >= 0
            vals = np.full(t_sel.shape + (3,), np.nan)
            vals[ok] = sample_texture(tex, uv_all[t_sel[ok]])[:, :3]
            if not ok.all() and mat.get("kd") is not None:
                vals[~ok] = mat["kd"]
            corner_alb[sel] = vals
            sources.add("texture")
            if raw.texture is None:
                raw.texture = tex
        elif mat.get("kd") is not None:
            corner_alb[sel] = mat["kd"]
            sources.add("material")
    if sources:
        raw.corner_albedo = corner_alb
        raw.albedo_source = "+".join(sorted(sources)) + (
            "+--albedo" if np.isnan(corner_alb).any() else "")
    return raw


def _leading_columns(rests, path, tag: str, width: int) -> np.ndarray:
    """The first ``width`` numbers of each ``tag`` line (extra ones, e.g. vt's w, ignored)."""
    data, counts = _floats(rests, path, tag)
    if counts.min() < width:
        raise InputError(f"a '{tag}' line has fewer than {width} coordinates", path)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return data[starts[:, None] + np.arange(width)]


def _floats(lines: np.ndarray, path: Path, what: str):
    """Parse whitespace-separated floats of many lines: (flat values, per-line counts)."""
    if lines.shape[0] == 0:
        return None, None
    split = [ln.split() for ln in lines]
    counts = np.fromiter((len(s) for s in split), dtype=np.int64, count=len(split))
    try:
        values = np.array([tok for s in split for tok in s], dtype=np.float64)
    except ValueError:
        raise InputError(f"malformed {what!r} line (not a number)", path) from None
    return values, counts


def _face_fields(tokens: np.ndarray, path: Path) -> np.ndarray:
    """Corner tokens 'v', 'v/t', 'v//n', 'v/t/n' → (C, 3) int64 with 0 where a field is absent."""
    slashes = np.char.count(tokens, "/")
    out = np.zeros((tokens.shape[0], 3), dtype=np.int64)
    try:
        for k in np.unique(slashes):
            sel = slashes == k
            if k > 2:
                raise ValueError
            joined = "/".join(tokens[sel]).replace("//", "/0/") if k else " ".join(tokens[sel])
            if k == 0:
                out[sel, 0] = np.array(joined.split(), dtype=np.int64)
            else:
                vals = np.array(joined.split("/"), dtype=np.int64).reshape(-1, k + 1)
                out[sel, : k + 1] = vals
    except ValueError:
        raise InputError("malformed 'f' line (indices must be integers like 3, 3/1, 3//2 "
                         "or 3/1/2)", path) from None
    return out


def _resolve(idx: np.ndarray, n_before: np.ndarray, n_total: int, path: Path, what: str):
    """OBJ 1-based (positive) or relative (negative) indices → 0-based, −1 where absent."""
    out = np.where(idx > 0, idx - 1, np.where(idx < 0, n_before + idx, -1))
    present = idx != 0
    if present.any():
        bad = present & ((out < 0) | (out >= n_total))
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"a face refers to {what} {int(idx[i])}, which does not exist "
                             f"({n_total} defined)", path)
    return out


def _read_mtls(obj_path: Path, names: list[str], warnings: list[str]) -> dict:
    """Parse the .mtl files: {material name: {'kd': (3,), 'texture': (H, W, 3) | None}}."""
    materials: dict = {}
    for name in names:
        mp = obj_path.parent / name
        if not mp.is_file():
            warnings.append(f"material file {name!r} not found; using --albedo")
            continue
        try:
            text = mp.read_text(encoding="utf-8", errors="replace")
        except OSError:
            warnings.append(f"material file {name!r} cannot be read; using --albedo")
            continue
        current = None
        for line in text.splitlines():
            parts = line.split("#", 1)[0].split()
            if not parts:
                continue
            key = parts[0]
            if key == "newmtl":
                current = " ".join(parts[1:])
                # A repeated name (Blender exports do this) keeps the first definition.
                if current in materials:
                    current = None
                else:
                    materials[current] = {"kd": None, "texture": None}
            elif current is None:
                continue
            elif key == "Kd" and len(parts) >= 4:
                try:
                    materials[current]["kd"] = np.clip(np.array(parts[1:4], float), 0.0, 1.0)
                except ValueError:
                    warnings.append(f"{name}: material {current!r} has a malformed Kd; ignored")
            elif key == "map_Kd" and len(parts) >= 2:
                materials[current]["texture"] = _load_texture(mp.parent, line, parts, warnings)
    return materials


def _load_texture(folder: Path, line: str, parts: list[str], warnings: list[str]):
    # The file name is the rest of the line after the options; try it whole first (names with
    # spaces), then the last token.
    rest = line.split("map_Kd", 1)[1].strip()
    candidates = [rest, parts[-1]]
    for c in candidates:
        p = folder / c
        if p.is_file():
            try:
                from .imageio import read_image

                img = read_image(p)
            except Exception as exc:  # noqa: BLE001 - any decoder failure → warning
                warnings.append(f"texture {c!r} cannot be read ({exc}); using the material colour")
                return None
            if img.shape[2] == 1:
                img = np.repeat(img, 3, axis=2)
            return np.clip(img[:, :, :3], 0.0, 1.0).astype(np.float32)
    warnings.append(f"texture {parts[-1]!r} not found; using the material colour")
    return None


# --------------------------------------------------------------------------- trimesh formats

def _sniff(path: Path, fmt: str) -> str | None:
    """Why ``path`` cannot be a ``fmt`` file, from its first bytes and size; None if it may be.

    trimesh's own errors on such files are internals ("No module named 'charset_normalizer'"
    for random bytes in an .stl, an IndexError for an empty .glb), so the common cases are
    recognised here and named in words.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        return f"cannot open it ({exc.strerror or exc.__class__.__name__})"
    if size == 0:
        return "the file is empty"
    if fmt == "STL":
        if head.removeprefix(b"\xef\xbb\xbf").lstrip()[:5].lower() == b"solid":
            return None  # ASCII (or a binary one whose header starts with 'solid')
        if size < 84:
            return "too short for a binary STL and not an ASCII STL"
        n = int.from_bytes(head[80:84], "little")
        if size != 84 + 50 * n:
            return (f"neither an ASCII STL ('solid' header) nor a binary STL: {size} bytes, "
                    f"but the binary header announces {n} triangles")
    elif fmt == "PLY" and not head.startswith(b"ply"):
        return "no 'ply' header line"
    elif fmt == "GLB" and not head.startswith(b"glTF"):
        return "no binary glTF header: the file must start with 'glTF'"
    elif fmt == "OFF":
        lines = [ln.strip() for ln in head.splitlines()]
        first = next((ln for ln in lines if ln and not ln.startswith(b"#")), b"")
        if not first.upper().startswith((b"OFF", b"COFF")):
            return "no 'OFF' header line"
    elif fmt == "glTF":
        import json

        try:
            with open(path, "rb") as fh:
                json.load(fh)
        except (ValueError, OSError) as exc:
            where = f" at line {exc.lineno}, column {exc.colno}" if hasattr(exc, "lineno") else ""
            return f"not valid JSON{where}"
    return None


def _read_trimesh(path: Path, default: np.ndarray, fmt: str) -> _Raw:
    import trimesh

    why = _sniff(path, fmt)
    if why is not None:
        raise InputError(f"cannot read {fmt} mesh ({why})", path)
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        # A malformed file can make trimesh's numpy code warn (overflow, invalid casts) before
        # it fails or yields NaNs that are refused below: those warnings are not the user's.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), process=False, maintain_order=True)
    except OSError as exc:
        # trimesh's resolver raises FileNotFoundError(name) for a missing .bin or texture.
        name = exc.filename or next((a for a in exc.args if isinstance(a, str)), None)
        what = f"{Path(str(name)).name!r}" if name else exc.__class__.__name__
        raise InputError(f"cannot read {fmt} mesh (a file it refers to cannot be read: "
                         f"{what})", path) from None
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        # Only the class name: trimesh's messages are about its own code, not the file.
        raise InputError(f"cannot read {fmt} mesh (invalid or truncated file: "
                         f"{exc.__class__.__name__})", path) from None
    try:
        # trimesh decodes some parts lazily (embedded textures, cached normals), so a broken
        # file can still fail while its geometry is gathered.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return _trimesh_raw(loaded, path, default)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise InputError(f"cannot read {fmt} mesh (invalid content: "
                         f"{exc.__class__.__name__})", path) from None


def _trimesh_raw(loaded, path: Path, default: np.ndarray) -> _Raw:
    """Geometry, normals, albedo and UVs of what trimesh loaded (a Trimesh or a Scene)."""
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            geom = loaded.geometry[name]
            if isinstance(geom, trimesh.Trimesh):
                parts.append((geom, transform))
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [(loaded, None)]
    else:
        parts = []
    if not parts:
        raise InputError("contains no triangle mesh (empty, or points/lines only)", path)

    verts, faces, vnorm, valb, uvs = [], [], [], [], []
    texture = None
    sources = set()
    have_normals = all("vertex_normals" in g._cache for g, _ in parts)
    offset = 0
    for geom, transform in parts:
        v = np.asarray(geom.vertices, dtype=np.float64)
        n = np.asarray(geom.vertex_normals, dtype=np.float64) if have_normals else None
        if transform is not None and not np.allclose(transform, np.eye(4)):
            v = v @ transform[:3, :3].T + transform[:3, 3]
            if n is not None:
                # Normals transform by the inverse transpose.
                n = n @ np.linalg.inv(transform[:3, :3])
        verts.append(v)
        faces.append(np.asarray(geom.faces, dtype=np.int64) + offset)
        if n is not None:
            vnorm.append(n)
        alb, uv, tex, src = _trimesh_albedo(geom, default, path)
        valb.append(alb)
        uvs.append(uv)
        sources.add(src)
        if texture is None and tex is not None:
            texture = tex
        offset += v.shape[0]
    raw = _Raw(vertices=np.concatenate(verts), faces=np.concatenate(faces))
    if have_normals and vnorm:
        raw.vertex_normals = np.concatenate(vnorm)
    raw.vertex_albedo = np.concatenate(valb)
    raw.albedo_source = "+".join(sorted(sources))
    if any(u is not None for u in uvs):
        raw.uv = np.concatenate([u if u is not None else np.zeros((v.shape[0], 2))
                                 for u, v in zip(uvs, verts)])
        raw.corner_uv = raw.uv[raw.faces]
    raw.texture = texture
    return raw


def _trimesh_albedo(geom, default: np.ndarray, path: Path):
    """(V, 3) linear albedo, uv or None, texture or None, source name for one trimesh geometry."""
    nv = len(geom.vertices)
    visual = geom.visual
    is_gltf = path.suffix.lower() in (".glb", ".gltf")
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        c = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        return (c if is_gltf else srgb_to_linear(c)), None, None, "vertex colours"
    if kind == "face":
        fc = np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
        fc = fc if is_gltf else srgb_to_linear(fc)
        f = np.asarray(geom.faces).reshape(-1)
        count = np.bincount(f, minlength=nv)
        out = np.tile(default, (nv, 1))
        got = count > 0
        for k in range(3):
            out[got, k] = np.bincount(f, weights=np.repeat(fc[:, k], 3), minlength=nv)[got] / count[got]
        return out, None, None, "face colours"
    material = getattr(visual, "material", None)
    uv = getattr(visual, "uv", None)
    uv = None if uv is None or len(uv) != nv else np.asarray(uv, dtype=np.float64)
    if material is None:
        return np.tile(default, (nv, 1)), uv, None, "--albedo"
    factor = None
    image = None
    if hasattr(material, "baseColorFactor"):
        bcf = material.baseColorFactor
        if bcf is not None:
            factor = np.asarray(bcf, dtype=np.float64)[:3] / 255.0
        image = material.baseColorTexture
    else:
        image = getattr(material, "image", None)
        diffuse = getattr(material, "diffuse", None)
        if diffuse is not None:
            factor = np.asarray(diffuse, dtype=np.float64)[:3] / 255.0
    if image is not None and uv is not None:
        tex = srgb_to_linear(np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0)
        tex = tex.astype(np.float32)
        alb = sample_texture(tex, uv)
        if factor is not None and is_gltf:
            alb = alb * factor
        return np.clip(alb, 0, 1), uv, tex, "texture"
    if factor is not None:
        return np.tile(np.clip(factor, 0, 1), (nv, 1)), uv, None, "material"
    return np.tile(default, (nv, 1)), uv, None, "--albedo"
