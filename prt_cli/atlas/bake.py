"""The per-texel bake: an atlas's covered texels as the bake's sample points, the bilinear
gather basis, and the file members that let a renderer find them again.

:func:`bake_texels` is :func:`prt_cli.transport.bake` at the points of :func:`.texel_points`
with the basis :class:`.TexelGather` and the albedo :func:`.texel_albedo`: the same sampler,
seed rule, chunking and executors (threads or a Dask cluster) as per vertex, so the same seed
gives the same bytes for any thread count and any cluster. The result's kind is
``diffuse-texel`` or ``diffuse-texel-rgb`` (conventions §11).

:func:`bake_needs` estimates the memory of a bake before any work, from the atlas size alone
(every texel counted as covered: an upper bound), so ``prt bake --texels N`` refuses what this
machine cannot hold with the estimate in the message.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .texels import Atlas, TexelGather, texel_albedo, texel_points

#: Bake modes that have a per-texel kind: the diffuse ones (``diffuse-texel(-rgb)``) and the
#: glossy transfer (``glossy-texel``: its (2n − 1)² visibility per row, held in memory —
#: :func:`bake_needs` refuses atlases beyond it).
TEXEL_MODES = ("unshadowed", "shadowed", "interreflected", "glossy")


def bake_texels(mesh, atlas: Atlas, mode: str = "shadowed", n_bands: int = 4,
                samples: int = 256, bounces: int = 1, seed: int = 0, threads=None,
                progress=None, **options):
    """Bake transport at the covered texels of ``atlas`` (a :class:`.Atlas` of ``mesh``).

    Arguments as :func:`prt_cli.transport.bake` (``options`` passed on: two_sided, sampler,
    epsilon, executor, chunk_rays, …). Returns its :class:`~prt_cli.transport.BakeResult`
    with transport (P, n²) or (P, n², 3) float32 — one row per covered texel, in raster order
    — and the atlas members ``texel_rows``, ``coverage``, ``atlas_uv`` beside ``direct``.
    """
    from ..transport import EPSILON_REL, bake

    if mode not in TEXEL_MODES:
        raise ParameterError("{mode} {got} has no per-texel transport (per texel prt bakes "
                             "{names}); bake it per vertex", got=mode,
                             names=", ".join(TEXEL_MODES))
    eps = options.get("epsilon")
    eps = float(eps) if eps is not None else EPSILON_REL * max(mesh.scale, 1e-30)
    caster = options.get("caster")
    own = caster is None and options.get("executor") is None and not options.get("robust")
    if own:
        # One Embree scene for the points' tangent rays and the bake's (a BVH build saved:
        # 0.06 s of a 0.25 s bake of the bunny on its ground at 16 samples); the same
        # scene as the bake's own, so the same answers. (A robust bake's own scene is
        # watertight, which the tangent rays never were: those keep their own.)
        from ..raycast import RayCaster

        caster = options["caster"] = RayCaster(mesh.vertices, mesh.faces, threads=1)
    try:
        points = texel_points(atlas, mesh, eps, caster=caster, threads=threads)
        res = bake(mesh, mode, n_bands, samples, bounces, seed, threads, progress,
                   points=points, gather=TexelGather.of(atlas),
                   albedo=texel_albedo(atlas, mesh), **options)
    finally:
        if own:
            caster.close()
    res.members.update(texel_rows=atlas.texel_rows.astype(np.int32),
                       coverage=atlas.coverage.astype(np.uint8),
                       atlas_uv=atlas.corner_uv.astype(np.float32))
    res.meta.update(n_vertices=mesh.n_vertices, texels=atlas.size, n_texels=atlas.n_texels,
                    atlas_source=atlas.source, atlas_charts=int(atlas.charts),
                    texels_per_unit=atlas.texels_per_unit(mesh.vertices, mesh.faces))
    return res


def bake_needs(size: int, n_faces: int, mode: str, n_bands: int, samples: int,
               bounces: int, per_channel: bool) -> int:
    """Bytes a per-texel bake of an N×N atlas may need at its peak, every texel covered (an
    upper bound: the atlas's coverage is not known before it is rasterised).

    The terms: the rasteriser and the row map (~70 bytes a texel); the sample points and their
    tangent rays (~450 bytes a row); the direct part, the bounces' running sums and the float32
    output (float64, ×3 per channel); and, when the mode gathers, the gather matrix with one
    entry per tap of every ray that could hit (4 taps × S rays a row, 12 bytes each, held twice
    while the chunks' rows are stacked).
    """
    p = int(size) ** 2
    c = int(n_bands) ** 2
    k = 3 if per_channel else 1
    need = 70 * p + 450 * p + 40 * int(n_faces)
    need += p * c * 8                                   # direct, float64
    if mode == "interreflected" and bounces > 0:
        need += p * c * 8 * k * 4                      # T^k, Σ, ρ⊙T^k, the product
        need += 2 * p * int(samples) * 4 * 12          # the gather matrix, stacked once
    need += p * c * 4 * k * 2                           # the float32 transport and direct
    if mode == "glossy":
        w = (2 * int(n_bands) - 1) ** 2
        need += p * w * 4                               # the visibility, float32, in memory
    return int(need)
