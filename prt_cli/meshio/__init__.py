"""Mesh loading for baking and rendering: the file's own vertices, normals and albedo.

:func:`load_mesh` returns a :class:`Mesh` whose rows are **the file's vertices, in file order**
— no merging, no reordering, no splitting — so a transport file's row v is vertex v of the mesh
file, whichever prt command reads it (conventions §9).

Modules
    - :mod:`.mesh` — the :class:`Mesh` type; how normals and albedo are resolved, what is
      repaired and what is refused; the mesh fingerprint a transport file records (§5).
    - :mod:`.obj` — **OBJ** (``.obj``) through prt's own vectorised OBJ/MTL reader, because
      trimesh's splits and reorders vertices.
    - :mod:`.trimesh_formats` — **PLY, STL, OFF, GLB/glTF** through trimesh, each file sniffed
      first so that a damaged one is named in words.
    - :mod:`.welding` — duplicated positions and the weld (:func:`weld`, ``--weld``);
      whether a mesh is coarse for its bands.
    - :mod:`.topology` — how the triangles meet: open edges, winding, the one grouping of
      equal positions.
    - :mod:`.records` — the texture a bake was given, recorded in its transport file so that
      render, view and export use it without being told again.

A reader turns a file into raw geometry (positions, faces and whatever normals, colours, UVs and
textures the file has); :mod:`.mesh` validates it and resolves the rest the same way for every
format. A new format is one reader module and one entry in the extension tables here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..paths import check_input
from ..texture import sample_uv as sample_texture
from .mesh import (DEFAULT_ALBEDO, DEGENERATE_AREA, SPLIT_NORMAL_TOL, Mesh, _finish,
                   apply_texture, as_baked, baked_weld, mesh_fingerprint, srgb_to_linear)
from .obj import OBJ_EXTENSIONS, _read_obj
from .records import recorded_texture, texture_record
from .welding import coarseness, duplicated_vertices, weld, welded_normals
from .trimesh_formats import TRIMESH_FORMATS, _read_trimesh

__all__ = ["load_mesh", "apply_texture", "recorded_texture", "texture_record", "weld",
           "welded_normals",
           "coarseness", "duplicated_vertices", "sample_texture", "srgb_to_linear", "Mesh",
           "OBJ_EXTENSIONS", "TRIMESH_FORMATS", "DEFAULT_ALBEDO", "DEGENERATE_AREA",
           "SPLIT_NORMAL_TOL", "mesh_fingerprint", "as_baked", "baked_weld"]


def load_mesh(path, *, flip_normals: bool = False, albedo=DEFAULT_ALBEDO,
              fix_winding: bool = False) -> Mesh:
    """Load a mesh file as a :class:`Mesh` (every rule is in :mod:`prt_cli.meshio.mesh`).

    path : OBJ, PLY, STL, OFF, GLB/glTF, … ; flip_normals : negate the normals;
    fix_winding : a file without normals whose faces are wound against each other gets its
    normals from a consistent winding (:func:`prt_cli.meshio.topology.consistent_faces`);
    albedo : (3,) linear RGB in [0, 1] for vertices the file gives no colour.
    Raises InputError (one line naming the file) for unreadable or invalid meshes.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError("is a directory, expected a mesh file", path)
    check_input(p)
    default = np.clip(np.asarray(albedo, dtype=np.float64).reshape(3), 0.0, 1.0)
    ext = p.suffix.lower()
    if ext in OBJ_EXTENSIONS:
        raw = _read_obj(p, default)
    elif ext in TRIMESH_FORMATS:
        raw = _read_trimesh(p, default, TRIMESH_FORMATS[ext])
    else:
        raise InputError("unsupported mesh format {ext} (prt reads OBJ, PLY, STL, OFF, GLB and "
                         "glTF)", path, ext=repr(p.suffix or "(no extension)"))
    return _finish(raw, p, flip_normals, fix_winding)
