"""The mesh as the shaders see it: positions, faces, shading normals and the resolved albedo.

:func:`resolve_surface` turns a mesh and the user's albedo choice (``auto``, ``vertex``,
``texture`` or a constant colour, :func:`~prt_cli.render.settings.parse_albedo`) into one
:class:`Surface`, so that every shader finds the albedo in the same place and no shader has to
know where it came from. With a texture the albedo is looked up per pixel through the
interpolated UVs (bilinear, repeat-wrapped: :func:`prt_cli.texture.sample_uv`), so texture
detail finer than the mesh survives; otherwise it is one colour per vertex.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .settings import parse_albedo


@dataclass(frozen=True)
class Surface:
    """A triangle mesh with its shading attributes, in the dtypes the render loop uses.

    vertices : (V, 3) float64, world units. faces : (F, 3) int64. normals : (V, 3) float32,
    the mesh's (unit) shading normals. albedo_mode : ``"vertex"``, ``"constant"`` or
    ``"texture"``. vertex_albedo : (V, 3) float32 linear albedo in [0, 1] (``vertex`` and
    ``constant``; None with a texture). texture : (H, W, 3) float32 linear albedo, uv : (V, 2)
    float32 and corner_uv : (F, 3, 2) float32 or None (``texture`` only; per-corner UVs, when
    the mesh has them, keep texture seams sharp).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    albedo_mode: str
    vertex_albedo: np.ndarray | None = None
    texture: np.ndarray | None = None
    uv: np.ndarray | None = None
    corner_uv: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def textured(self) -> bool:
        return self.albedo_mode == "texture"

    @functools.cached_property
    def front_normals(self) -> np.ndarray:
        """(F, 3) float32: the triangles' flat normals, turned to their vertex normals' side
        (:func:`prt_cli.meshio.topology.front_normals`), which decide front and back; made
        once per surface, however many shaders (a glossy one's diffuse part, a two-sided
        bake's back) and the renderer ask."""
        from ..meshio.topology import front_normals

        return front_normals(self.vertices, self.faces, self.normals).astype(np.float32)


def resolve_surface(mesh, albedo="auto", texture=None) -> Surface:
    """The :class:`Surface` of ``mesh`` with its albedo resolved.

    mesh : a :class:`~prt_cli.meshio.Mesh` or any object with ``vertices`` (V, 3), ``faces``
    (F, 3), ``normals`` (V, 3) and optional ``vertex_albedo`` (V, 3), ``uv`` (V, 2),
    ``corner_uv`` (F, 3, 2), ``texture`` (H, W, 3) linear.
    albedo : ``"auto"`` (the texture if there is one with UVs, else per-vertex albedo),
    ``"vertex"``, ``"texture"``, or an (r, g, b) constant in [0, 1] (checked by
    :func:`~prt_cli.render.settings.parse_albedo`).
    texture : (H, W, 3) float linear albedo used instead of the mesh's own (e.g. a model whose
    .mtl does not name its texture), mapped through the mesh's UVs.
    """
    albedo = parse_albedo(albedo)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    normals = np.asarray(mesh.normals, dtype=np.float32)
    geometry = dict(vertices=vertices, faces=faces, normals=normals)
    tex = texture if texture is not None else getattr(mesh, "texture", None)
    uv = getattr(mesh, "uv", None)
    if texture is not None and uv is None:
        raise ParameterError("{texture}: the mesh has no UV coordinates to map it with")
    has_tex = tex is not None and uv is not None
    n_v = vertices.shape[0]
    if isinstance(albedo, tuple):
        return Surface(**geometry, albedo_mode="constant",
                       vertex_albedo=np.tile(np.asarray(albedo, np.float32), (n_v, 1)))
    if albedo == "texture" and not has_tex:
        raise ParameterError("{albedo} texture: the mesh has no texture with UV coordinates")
    if albedo == "texture" or (albedo == "auto" and has_tex):
        cuv = getattr(mesh, "corner_uv", None)
        return Surface(**geometry, albedo_mode="texture",
                       texture=np.ascontiguousarray(tex, dtype=np.float32)[:, :, :3],
                       uv=np.asarray(uv, dtype=np.float32),
                       corner_uv=(None if cuv is None
                                  else np.asarray(cuv, dtype=np.float32).reshape(-1, 3, 2)))
    va = getattr(mesh, "vertex_albedo", None)
    return Surface(**geometry, albedo_mode="vertex",
                   vertex_albedo=(np.full((n_v, 3), 0.8, np.float32) if va is None
                                  else np.asarray(va, dtype=np.float32)[:, :3]))


def front_normals_of(surface: Surface) -> np.ndarray:
    """(F, 3) float32: :attr:`Surface.front_normals` (kept for callers of the function)."""
    return surface.front_normals


