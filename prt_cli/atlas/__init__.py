"""UV atlases for per-texel bakes: the mesh's own UVs when usable, else a new one by xatlas;
conservative rasterisation into texels, gutters, and the texels as a bake's sample points.

- :mod:`.uvs` — whether a mesh's UVs can be its atlas (in [0, 1], not degenerate, not
  overlapping), and why not;
- :mod:`.unwrap` — a new atlas with xatlas, in a child process (a crash is one line);
- :mod:`.raster` — which triangle each texel belongs to, where its sample lies, the dilated
  texel → row map;
- :mod:`.texels` — :class:`Atlas`, the texels' sample points (into their triangle, out of
  nearby geometry), their albedo, the bilinear gather basis, the atlas image of row values.

:func:`build_atlas` is the front door (``prt bake --texels N --uv mesh|auto``).
"""

from __future__ import annotations

from ..errors import InputError, ParameterError
from .raster import GUTTER
from .texels import (Atlas, TexelGather, atlas_image, bilinear_taps, texel_albedo,
                     texel_points)
from .uvs import faces_with_area, uv_problem

#: ``--uv`` choices: ``auto`` (the mesh's UVs when usable, else xatlas), ``mesh`` (the mesh's
#: UVs or an error), ``xatlas`` (always a new atlas).
UV_SOURCES = ("auto", "mesh", "xatlas")

#: Atlas sizes prt bakes: at least 4 texels a side, at most 8192 (67 M texels: the row map
#: alone is 256 MB; the memory check refuses what the transport itself cannot hold).
MIN_TEXELS, MAX_TEXELS = 4, 8192


def check_texels(size) -> int:
    """N of an N×N atlas as int; ParameterError naming ``texels`` otherwise."""
    try:
        whole = not isinstance(size, bool) and int(size) == size
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole or not MIN_TEXELS <= size <= MAX_TEXELS:
        raise ParameterError("{texels} must be a whole number from {lo} to {hi}, got {got!r}",
                             lo=MIN_TEXELS, hi=MAX_TEXELS, got=size)
    return int(size)


def build_atlas(mesh, size: int, uv: str = "auto", *, path=None, progress=None) -> Atlas:
    """The N×N atlas of ``mesh`` (a :class:`~prt_cli.meshio.Mesh`): its own corner UVs when
    ``uv`` allows and they are usable (:func:`uv_problem`), else a new one by xatlas.

    The result's ``source`` says which and ``note`` why the mesh's UVs were replaced. Raises
    :class:`~prt_cli.errors.InputError` naming ``path`` (``uv="mesh"`` with unusable UVs, an
    xatlas failure) and ParameterError for a bad ``uv`` or ``size``. progress : an object with
    ``update(0)`` and ``stage(text)`` (:class:`prt_cli.progress.Ticker`), told what runs.
    """
    import numpy as np

    n = check_texels(size)
    if uv not in UV_SOURCES:
        raise ParameterError("{uv} must be one of {names}, got {got!r}",
                             names=", ".join(UV_SOURCES), got=uv)
    usable = faces_with_area(mesh.vertices, mesh.faces)
    stage = getattr(progress, "stage", lambda text: None)
    if uv != "xatlas" and getattr(mesh, "corner_uv", None) is not None:
        stage("checking the mesh UVs")
    problem = "a new atlas was asked for" if uv == "xatlas" else uv_problem(mesh, n)
    if problem is None:
        stage("rasterising")
        return Atlas.from_uvs(np.asarray(mesh.corner_uv, np.float64).reshape(-1, 3, 2), n,
                              usable, source="mesh", progress=progress)
    if uv == "mesh":
        raise InputError("its UVs cannot be a lightmap atlas: {problem}; use --uv auto for a "
                         "new one", path, problem=problem)
    from .unwrap import unwrap

    stage(f"xatlas on {len(mesh.faces):,} triangles")
    cuv, charts = unwrap(mesh.vertices, mesh.faces, n, path=path, progress=progress)
    note = None if uv == "xatlas" else problem
    stage("rasterising")
    return Atlas.from_uvs(cuv, n, usable, charts=charts, source="xatlas", note=note,
                          progress=progress)


__all__ = ["Atlas", "GUTTER", "MAX_TEXELS", "MIN_TEXELS", "TexelGather", "UV_SOURCES",
           "atlas_image", "bilinear_taps", "build_atlas", "check_texels", "texel_albedo",
           "texel_points", "uv_problem"]
