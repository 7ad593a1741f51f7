"""Offline PRT images: a mesh, its baked transport and SH lighting, seen through a pinhole camera.

The run-time stage of Precomputed Radiance Transfer (Sloan, Kautz & Snyder 2002). Primary rays
(one closest-hit query per sample through :class:`~prt_cli.raycast.RayCaster`, on every core)
give a triangle and barycentrics per sample; a *shader* chosen by the transport's kind turns
those hits, the transport and the (rotated) lighting into radiance — for the diffuse kinds the
per-vertex exit radiance albedo · Σ_i l_i T_v,i, interpolated across each triangle (Gouraud),
with textures applied per pixel.

The package, one concept per module:

- :mod:`~prt_cli.render.camera` — the pinhole camera (conventions §6), automatic framing.
- :mod:`~prt_cli.render.exposure` — ``--exposure auto``: the stops chosen from the picture.
- :mod:`~prt_cli.render.settings` — the checked settings: image size and sample limits,
  exposure, seed, albedo, turntable extras, spin axis.
- :mod:`~prt_cli.render.pixels` — chunks of a frame, stratified samples, a chunk's primary
  rays and hits, samples → pixels (straight alpha).
- :mod:`~prt_cli.render.surface` — the mesh as shaders see it, with its albedo resolved.
- :mod:`~prt_cli.render.shading` — the shading seam (``Shader``, ``FrameShader``,
  :class:`Hits`, the :data:`SHADERS` registry keyed by transport kind, :class:`SumFrame`) and
  the diffuse shader.
- :mod:`~prt_cli.render.lights` — the direct light of lights split off the map, shadowed with
  rays per pixel (what a shader sums with its SH frame when the lighting has lights).
- :mod:`~prt_cli.render.background` — env / sh / colour / transparent backgrounds.
- :mod:`~prt_cli.render.frames` — turntables: the light's spin, frame names, contact sheets,
  GIF timing, all-or-nothing writing.
- :mod:`~prt_cli.render.renderer` — :class:`Renderer` (owns the caster and the worker pool,
  runs trace → shadow pass → shade) and the one-call :func:`render`.

Every public name of the modules is importable from here (``prt_cli.render.Renderer``). The
tunable constants (``CHUNK_SAMPLES``, ``CACHE_SAMPLES``) are read from their own module at run
time: change them there (``prt_cli.render.pixels.CHUNK_SAMPLES``), not on this package.
"""

from ..conventions import MAX_EXPOSURE, MAX_RADIANCE
from .background import (BACKGROUND_KINDS, SH_BLOCK, Background, ResolvedBackground,
                         background_radiance, parse_background, recorded_map,
                         resolve_background)
from .camera import (AUTO_AZIMUTH, AUTO_ELEVATION, AUTO_FOV, AUTO_MARGIN, AUTO_VIEW, Camera,
                     bounding_sphere, format_vec, frame_bounding_sphere, frame_vertices,
                     frame_orbit, look_at, parse_camera, resolve_camera, view_direction)
from .exposure import (Exposure, auto_exposure, display_white, image_exposure, is_auto,
                       latlong_exposure)
from .frames import (NO_ALPHA_EXTENSIONS, WrittenFrames, contact_sheet, frame_paths,
                     gif_frame_ms, orbit_cameras, turntable_rotations, write_frames)
from .pixels import (BACKFACE_PROBE, CHUNK_SAMPLES, ChunkRays, pixel_chunks, sample_offsets,
                     stratification)
from .renderer import BACKFACE_WARN, CACHE_SAMPLES, Renderer, RenderResult, render
from .settings import (ALBEDO_MODES, MAX_GIF_FRAMES, MAX_GIF_PIXELS, MAX_PIXELS, MAX_SAMPLES,
                       MAX_SIDE, MAX_SPP, check_exposure, check_image_size, check_seed,
                       parse_exposure,
                       check_turntable_extras, parse_albedo, parse_spin_axis)
from .lights import (LIGHT_SAMPLES, MAX_LIGHT_SAMPLES, DirectLights, LightsFrame,
                     cap_irradiance, check_light_samples)
from .shading import (SHADERS, DiffuseShader, FrameShader, Hits, Shader, SumFrame, make_shader,
                      transport_kind)
from .surface import Surface, resolve_surface

__all__ = [
    # camera
    "AUTO_AZIMUTH", "AUTO_ELEVATION", "AUTO_FOV", "AUTO_MARGIN", "AUTO_VIEW", "Camera",
    "bounding_sphere", "format_vec", "frame_bounding_sphere", "frame_orbit", "frame_vertices",
    "look_at",
    "parse_camera", "resolve_camera", "view_direction",
    # exposure
    "Exposure", "auto_exposure", "display_white", "image_exposure", "is_auto",
    "latlong_exposure",
    # settings and limits
    "ALBEDO_MODES", "MAX_EXPOSURE", "MAX_GIF_FRAMES", "MAX_GIF_PIXELS", "MAX_PIXELS",
    "MAX_RADIANCE", "MAX_SAMPLES", "MAX_SIDE", "MAX_SPP", "check_exposure", "check_image_size",
    "parse_exposure",
    "check_seed", "check_turntable_extras", "parse_albedo", "parse_spin_axis",
    # pixels
    "BACKFACE_PROBE", "CHUNK_SAMPLES", "ChunkRays", "pixel_chunks", "sample_offsets",
    "stratification",
    # surface and shading
    "Surface", "resolve_surface", "SHADERS", "DiffuseShader", "FrameShader", "Hits", "Shader",
    "SumFrame", "make_shader", "transport_kind",
    # split-off lights
    "LIGHT_SAMPLES", "MAX_LIGHT_SAMPLES", "DirectLights", "LightsFrame", "cap_irradiance",
    "check_light_samples",
    # background
    "BACKGROUND_KINDS", "SH_BLOCK", "Background", "ResolvedBackground", "background_radiance",
    "parse_background", "recorded_map", "resolve_background",
    # frames
    "NO_ALPHA_EXTENSIONS", "WrittenFrames", "contact_sheet", "orbit_cameras", "frame_paths", "gif_frame_ms", "turntable_rotations",
    "write_frames",
    # renderer
    "BACKFACE_WARN", "CACHE_SAMPLES", "Renderer", "RenderResult", "render",
]
