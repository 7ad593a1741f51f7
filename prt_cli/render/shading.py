"""The shading seam: a shader turns a chunk's hits, the transport and the lighting into radiance.

The render loop (:class:`~prt_cli.render.renderer.Renderer`) runs, for every chunk of samples,

    trace the primary rays  →  Hits  →  (shadow pass)  →  shade

and knows nothing of what the surface is made of. What it asks of a shader:

``Shader`` — one per renderer, built from the transport by :func:`make_shader` through
:data:`SHADERS`, keyed by the transport's ``kind`` (conventions §5), never by array rank:

    kind : str                      the transport kind it renders
    bands : int                     SH bands of the transport
    frame(coeffs, rotation, lights) -> FrameShader
        coeffs : (n², 3) float64 lighting, already rotated (l' = rotation applied, §4);
        rotation : (3, 3) float64 or None, what rotated it (for directions the shader keeps
        itself, e.g. lights); lights : the lighting's split-off lights (§7) or None.
        Called once per frame on the calling thread: per-frame work goes here (the diffuse
        shader's corner table, a glossy shader's per-vertex M_p·l).

``FrameShader`` — one per frame:

    shadow_rays_per_hit : int       upper bound of shadow rays per hit (0: no shadow pass);
                                    the loop sizes its chunks so that memory stays bounded
    radiance_bound() -> float       a bound of |radiance| this frame can return (the loop
                                    refuses frames that would overflow float32)
    shadow_rays(hits) -> (origins (M, 3) float world points, dirs (M, 3) float32,
                          tfar float | (M,) float32) | None
                                    rays the loop traces any-hit, on the worker's own
                                    single-threaded caster, before shading (origins may be
                                    (M/k, 3), shared by k runs of rays: RayCaster.occluded)
    shade(hits, occluded) -> (3, K) float32
                                    linear RGB radiance of every hit, channels first;
                                    occluded : (M,) bool answers to shadow_rays (None if none)

Threads: ``shadow_rays`` and ``shade`` run on the renderer's worker threads, concurrently for
different chunks, with BLAS limited to one thread; they must not change shared state and must
not wait on :func:`prt_cli.parallel.shared_pool` work (the loop runs on that pool). Adding a
shader is one entry in :data:`SHADERS`; the loop does not change.

The pieces live beside this module: :mod:`.hits` (:class:`~.hits.Hits`: what the trace found
per hit — triangle and barycentrics, the camera origin — and everything a shader derives from
it on demand: directions, positions, shading normals, UVs, albedo), :mod:`.compose` (frames
made of frames: :class:`~.compose.SumFrame` adds the split-off lights' direct light to any SH
frame, :class:`~.compose.SidedFrame` gives fronts and backs their own frames, conventions
§12), :mod:`.diffuse` (the diffuse shader, PRT's run-time stage), :mod:`.glossy` and
:mod:`.texel` (the glossy and per-texel kinds), the registry :data:`SHADERS` here.
"""

from __future__ import annotations

import functools
from typing import Callable, Protocol

import numpy as np

from ..errors import FormatError
from .compose import SidedFrame, SumFrame, concat_rays
from .diffuse import DiffuseFrame, DiffuseShader
from .hits import Hits
from .surface import Surface, front_normals_of

#: The seam's names, importable from here whichever module of the render package holds them.
__all__ = ["DiffuseFrame", "DiffuseShader", "FrameShader", "Hits", "SHADERS", "Shader",
           "SidedFrame", "SumFrame", "concat_rays", "front_normals_of", "make_shader",
           "transport_kind"]


# --------------------------------------------------------------------------- interface

class FrameShader(Protocol):
    """A shader prepared for one frame (see the module docstring)."""

    shadow_rays_per_hit: int

    def radiance_bound(self) -> float: ...

    def shadow_rays(self, hits: Hits): ...

    def shade(self, hits: Hits, occluded: np.ndarray | None) -> np.ndarray: ...



class Shader(Protocol):
    """A transport kind's shader (see the module docstring)."""

    kind: str
    bands: int

    def frame(self, coeffs: np.ndarray, rotation: np.ndarray | None,
              lights=None) -> FrameShader: ...


# --------------------------------------------------------------------------- diffuse


# --------------------------------------------------------------------------- registry

def _glossy_shader(surface: Surface, transport, **options) -> Shader:
    """The glossy kinds' shader (:mod:`~prt_cli.render.glossy`, imported when first used)."""
    from .glossy import GlossyShader

    return GlossyShader(surface, transport, **options)


def _texel_shader(surface: Surface, transport, *, per_channel: bool, **options) -> Shader:
    """The per-texel kinds' shader (:mod:`~prt_cli.render.texel`, imported when first used)."""
    from .texel import TexelShader

    return TexelShader(surface, transport, per_channel=per_channel, **options)


def _glossy_texel_shader(surface: Surface, transport, **options) -> Shader:
    """The glossy per-texel kind's shader (:mod:`~prt_cli.render.texel`)."""
    from .texel import GlossyTexelShader

    return GlossyTexelShader(surface, transport, **options)


SHADERS: dict[str, Callable[..., Shader]] = {
    "diffuse": functools.partial(DiffuseShader, per_channel=False),
    "diffuse-rgb": functools.partial(DiffuseShader, per_channel=True),
    "glossy": _glossy_shader,
    "glossy-cpca": _glossy_shader,
    "glossy-texel": _glossy_texel_shader,
    "diffuse-texel": functools.partial(_texel_shader, per_channel=False),
    "diffuse-texel-rgb": functools.partial(_texel_shader, per_channel=True),
}


def transport_kind(transport) -> str:
    """The kind of ``transport``: its ``kind`` attribute (a :class:`~prt_cli.formats.Transport`
    records it, conventions §5). A bare array — or an object without a kind — can only be one of
    the diffuse kinds, and its shape says which: (V, n²) ``diffuse``, (V, n², 3) ``diffuse-rgb``.
    """
    kind = getattr(transport, "kind", None)
    if kind is not None:
        return str(kind)
    t = np.asarray(getattr(transport, "transport", transport))
    if t.ndim == 2:
        return "diffuse"
    if t.ndim == 3 and t.shape[2] == 3:
        return "diffuse-rgb"
    raise ValueError(f"transport must be (V, n²) or (V, n², 3), got {t.shape}")


def make_shader(surface: Surface, transport, options: dict | None = None,
                path=None) -> Shader:
    """The shader of ``transport``'s kind (:data:`SHADERS`) for ``surface``.

    options : render-time settings passed to the factory. path : the transport file, named
    when its kind has no shader (:class:`~prt_cli.errors.FormatError`).
    """
    kind = transport_kind(transport)
    factory = SHADERS.get(kind)
    if factory is None:
        raise FormatError("transport kind {kind!r} has no shader; prt renders {known}", path,
                          kind=kind, known=", ".join(SHADERS))
    return factory(surface, transport, **(options or {}))
