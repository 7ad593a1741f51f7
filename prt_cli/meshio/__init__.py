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

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..texture import sample_uv as sample_texture
from .mesh import (DEFAULT_ALBEDO, DEGENERATE_AREA, SPLIT_NORMAL_TOL, Mesh, _finish,
                   apply_texture, srgb_to_linear)
from .obj import OBJ_EXTENSIONS, _read_obj
from .trimesh_formats import TRIMESH_FORMATS, _read_trimesh

__all__ = ["load_mesh", "apply_texture", "sample_texture", "srgb_to_linear", "Mesh",
           "OBJ_EXTENSIONS", "TRIMESH_FORMATS", "DEFAULT_ALBEDO", "DEGENERATE_AREA",
           "SPLIT_NORMAL_TOL"]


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
