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

#: Where each public name lives: the package imports a module when one of its names is first
#: asked for (PEP 562), so that ``prt project``, which needs only the exposure and background
#: helpers, does not import the renderer and its ray caster (7.5 ms by `python -X importtime`).
_MODULE_NAMES = {
    "prt_cli.conventions": (
        "MAX_EXPOSURE", "MAX_RADIANCE"
    ),
    "prt_cli.render.background": (
        "BACKGROUND_KINDS", "SH_BLOCK", "Background", "ResolvedBackground",
        "background_radiance", "parse_background", "recorded_map", "resolve_background"
    ),
    "prt_cli.render.camera": (
        "AUTO_AZIMUTH", "AUTO_ELEVATION", "AUTO_FOV", "AUTO_MARGIN", "AUTO_VIEW", "Camera",
        "bounding_sphere", "format_vec", "frame_bounding_sphere", "frame_vertices",
        "frame_orbit", "look_at", "parse_camera", "resolve_camera", "view_direction"
    ),
    "prt_cli.render.exposure": (
        "Exposure", "auto_exposure", "display_white", "image_exposure", "is_auto",
        "latlong_exposure"
    ),
    "prt_cli.render.frames": (
        "NO_ALPHA_EXTENSIONS", "WrittenFrames", "contact_sheet", "frame_paths",
        "gif_frame_ms", "orbit_cameras", "turntable_rotations", "write_frames"
    ),
    "prt_cli.render.pixels": (
        "BACKFACE_PROBE", "CHUNK_SAMPLES", "ChunkRays", "pixel_chunks", "sample_offsets",
        "stratification"
    ),
    "prt_cli.render.renderer": (
        "BACKFACE_WARN", "CACHE_SAMPLES", "Renderer", "RenderResult", "render"
    ),
    "prt_cli.render.settings": (
        "ALBEDO_MODES", "MAX_GIF_FRAMES", "MAX_GIF_PIXELS", "MAX_PIXELS", "MAX_SAMPLES",
        "MAX_SIDE", "MAX_SPP", "check_exposure", "check_image_size", "check_seed",
        "parse_exposure", "check_turntable_extras", "parse_albedo", "parse_spin_axis"
    ),
    "prt_cli.render.lights": (
        "LIGHT_SAMPLES", "MAX_LIGHT_SAMPLES", "DirectLights", "LightsFrame", "cap_irradiance",
        "check_light_samples"
    ),
    "prt_cli.render.shading": (
        "SHADERS", "DiffuseShader", "FrameShader", "Hits", "Shader", "SumFrame",
        "make_shader", "transport_kind"
    ),
    "prt_cli.render.surface": (
        "Surface", "resolve_surface"
    ),
}
_HOME = {name: module for module, names in _MODULE_NAMES.items() for name in names}


def __getattr__(name: str):
    import importlib

    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_HOME) | set(_SUBMODULES))


_SUBMODULES = ("background", "camera", "compose", "diffuse", "exposure", "frames", "hits",
               "lights", "pixels", "renderer", "settings", "shading", "surface", "texel",
               "glossy")


__all__ = list(_HOME)
