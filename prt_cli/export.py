"""Exporting to other tools: the Python API behind ``prt export`` (and ``prt project``'s
engine targets), one exporter registry behind both (:mod:`prt_cli.formats.registry`).

- :func:`export_lighting` — a lighting to three.js, glTF, Filament, Unity, Babylon (or prt's
  own npz/json/GAMES202 files);
- :func:`export_mesh` — a mesh with its transport (and colours baked with a lighting) to
  ``.glb``, ``.ply`` or GAMES202's ``transport.txt``;
- :func:`baked_colors` — the per-vertex exit radiance, with prt's own diffuse PRT shader.

What a target cannot hold is refused before anything is written (a transport kind, a
transport of another mesh) or written in a reduced form that the report says
(:attr:`~prt_cli.formats.ExportReport.notes`). Nothing is truncated in silence: a lighting
with more bands than the target holds is written with the first ones it holds (or the first
``bands``), and the report says what was dropped and how much it changes the irradiance.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import sh
from .errors import MismatchError, ParameterError
from .formats import Lighting, gltf, registry


def rotated_lighting(lighting: Lighting, rotation) -> Lighting:
    """The lighting under a rotation R (3, 3) (conventions §4): coefficients and lights."""
    from .rotation import rotate_coeffs

    if rotation is None:
        return lighting
    r = np.asarray(rotation, dtype=np.float64)
    meta = dict(lighting.meta)
    before = np.asarray(meta.get("rotation", np.eye(3)), dtype=np.float64)
    total = r @ before if before.shape == (3, 3) else r      # rotations compose: R_new·R_old
    meta["rotation"] = np.round(total, 12)
    return dataclasses.replace(lighting, coeffs=rotate_coeffs(lighting.coeffs, r), meta=meta,
                               lights=lighting.lights.rotated(r))


def fit_bands(lighting: Lighting, exporter, bands: int | None) -> tuple[Lighting, list]:
    """The lighting with its first ``bands`` bands when asked (with the note saying what that
    drops and how much it changes the irradiance); unchanged otherwise — a target that holds
    fewer bands than the lighting has gets its first ones from the registry
    (:func:`~prt_cli.formats.registry.truncated`), with one note. ``bands`` beyond the
    lighting's or the target's is a ParameterError naming ``bands``."""
    most = exporter.holds.max_bands
    have = lighting.bands
    if bands is None:
        return lighting, []        # the registry keeps the first ones the target holds
    nb = sh.check_bands(bands, what="bands")
    if nb > have:
        raise ParameterError("{bands} {nb} is more than the lighting's {have} bands", nb=nb,
                             have=have)
    if nb > most:
        raise ParameterError("{bands} must be at most {most} for {name}, got {nb}",
                             most=most, name=exporter.name, nb=nb)
    if nb == have:
        return lighting, []
    return registry.truncated(lighting, nb), [registry.kept_bands_note(lighting, nb)]


def prefiltered_specular(env, size: int = 256, levels: int | None = None):
    """The prefiltered cube of an environment map for ``EXT_lights_image_based``: a list of
    mips, each six (s, s, 3) float32 faces in prt's face order (:mod:`prt_cli.prefilter`)."""
    from .prefilter import prefilter_cube

    result = prefilter_cube(env, size=size, levels=levels)
    return [lvl.faces for lvl in result.levels]


def export_lighting(lighting: Lighting, path, fmt: str | None = None, *, bands: int | None = None,
                    rotation=None, equirect: bool = False, specular=None):
    """Write ``lighting`` to ``path`` with the exporter of its extension (or ``fmt``, which
    must agree with it).

    bands : keep the first ``bands`` bands (for a target that holds fewer than the lighting
    has). rotation : (3, 3) applied first (conventions §4). equirect : three.js only — line the
    probe up with a three.js equirect background. specular : glTF only — the prefiltered cube
    (:func:`prefiltered_specular`). Returns the :class:`~prt_cli.formats.ExportReport`.
    """
    exporter = registry.pick("lighting", path, fmt)
    options = {}
    if equirect:
        if "equirect" not in exporter.options:
            raise ParameterError("{equirect} applies to three.js only (the target is {name})",
                                 name=exporter.name)
        options["equirect"] = True
    if specular is not None:
        if "specular" not in exporter.options:
            raise ParameterError("{env} is for a glTF environment only (the target is {name})",
                                 name=exporter.name)
    if "specular" in exporter.options:
        options["specular"] = specular
    lit, notes = fit_bands(rotated_lighting(lighting, rotation), exporter, bands)
    report = registry.export(exporter, path, lighting=lit, **options)
    return dataclasses.replace(report, notes=notes + report.notes)


def baked_colors(mesh, transport, lighting: Lighting) -> np.ndarray:
    """The exit radiance of every vertex, (V, 3) float64: albedo(v) · Σ_i l_i T_v,i per
    channel (conventions §5), computed by the renderer's diffuse shader
    (:class:`~prt_cli.render.shading.DiffuseShader`) on the first min(n_light, n_transport)²
    coefficients, plus the direct light of the lighting's split-off lights (conventions §7)
    at each vertex, shadowed with rays like ``prt render`` shades them
    (:func:`~prt_cli.render.lights.direct_light_at_vertices`; unshadowed for an unshadowed
    transport), and their bounce light through an interreflected transport's indirect part.
    Of a glossy transport, the colours of its diffuse part (the glossy lobe is view-dependent).
    ``lighting`` is used as given (rotate it first with :func:`rotated_lighting`)."""
    return baked_colors_and_light(mesh, transport, lighting)[0]


def baked_colors_and_light(mesh, transport, lighting: Lighting):
    """(:func:`baked_colors`, the same light on a white surface), both (V, 3) float64: what a
    textured export's vertex colours show, the texture then multiplying them. The light is
    computed once — the SH part and the lights' shadow rays do not depend on the albedo,
    which multiplies each part last, as the shaders do — so both equal what the shaders
    give a mesh of that albedo and of albedo 1."""
    from .render.lights import direct_light_at_vertices
    from .render.shading import SHADERS, make_shader
    from .render.surface import resolve_surface

    if transport.kind not in SHADERS:
        raise ParameterError("a {kind} transport has no shader to bake colours with",
                             kind=transport.kind)
    from .meshio import as_baked

    surface = resolve_surface(as_baked(mesh, transport.meta), "vertex")
    shader = make_shader(surface, transport)
    # A glossy exit radiance depends on the view: no colour per vertex holds it, so a glossy
    # transport's colours are its diffuse part's (the glossy shader's own diffuse shader).
    shader = getattr(shader, "diffuse", shader)
    if not hasattr(shader, "vertex_light"):
        raise ParameterError("a {kind} transport has view-dependent colours: bake per-vertex "
                             "colours from a diffuse transport", kind=transport.kind)
    lights = lighting.lights
    lights_sh = lights.sh(shader.lights_sh_bands) if len(lights) else None
    light = np.asarray(shader.vertex_light(np.asarray(lighting.coeffs, dtype=np.float64),
                                           lights_sh), dtype=np.float64)
    colours, white = light * surface.vertex_albedo, light.copy()
    if len(lights):
        white_mesh = dataclasses.replace(mesh, vertex_albedo=np.ones_like(mesh.vertex_albedo))
        direct = direct_light_at_vertices(white_mesh, lights,
                                          shadowed=shader.direct_lights.shadowed)
        # the lights' shading multiplies its float32 sum by the albedo last (LightsFrame)
        albedo = resolve_surface(mesh, "vertex").vertex_albedo.astype(np.float32)
        colours += (direct.astype(np.float32) * albedo).astype(np.float64)
        white += direct
    return colours, white


def colour_exposure(mesh, colors):
    """The automatic exposure of an export's display colours (``COLOR_0``, PLY red/green/blue,
    clipped at 1 with no tone map): :func:`~prt_cli.render.exposure.auto_exposure` of the
    vertices' exit radiance (V, 3), each weighted by a third of its faces' area (the median
    of the surface, not of its vertex count), keeping the brightest 1 % of it below 1."""
    from .atlas.uvs import face_areas
    from .render.exposure import auto_exposure

    f = np.asarray(mesh.faces, dtype=np.int64)
    area = face_areas(mesh.vertices, f)
    weights = np.bincount(f.reshape(-1), weights=np.repeat(area / 3.0, 3),
                          minlength=len(mesh.vertices))
    return auto_exposure(colors, weights, white=1.0)


def baked_texels(mesh, transport, lighting: Lighting, exposure: float = 0.0,
                 light_samples: int | None = None):
    """The :class:`~prt_cli.formats.lightmap.Lightmap` of a per-texel transport under
    ``lighting`` (used as given: rotate it first with :func:`rotated_lighting`).

    Per row (covered texel): the white surface's exit radiance Σ_i l_i T_i by the per-texel
    shader (:class:`~prt_cli.render.texel.TexelShader`), plus the split-off lights' bounce
    light through T − T⁰ and their direct light at the texel's sample point, shadowed with
    rays as ``prt render`` shades them per pixel; times the albedo at the sample (texture or
    vertex albedo) for the baked colour. All three images are the rows scattered into the
    atlas, gutters included (:func:`prt_cli.atlas.atlas_image`). light_samples : shadow rays
    per light per texel (default :data:`prt_cli.render.lights.LIGHT_SAMPLES`, as ``prt
    render``).
    """
    from .atlas import Atlas, atlas_image, texel_albedo, texel_points
    from .raycast import RayCaster
    from .render.lights import LIGHT_SAMPLES, direct_light_at
    from .render.surface import resolve_surface
    from .render.texel import TexelShader
    from .transport import EPSILON_REL

    surface = resolve_surface(mesh, "vertex")
    shader = TexelShader(surface, transport, per_channel=transport.per_channel)
    try:
        atlas = Atlas.of_transport(transport, mesh)
    except ValueError as exc:
        raise MismatchError("{problem}: it was not baked for this mesh's faces",
                            transport.path, problem=str(exc)) from None
    lights = lighting.lights
    lights_sh = lights.sh(shader.lights_sh_bands) if len(lights) else None
    light = np.asarray(shader.row_light(np.asarray(lighting.coeffs, np.float64), lights_sh),
                       dtype=np.float64)
    if len(lights):
        # The texels' own sample points, as the bake placed them, and the lights' shadow rays
        # from there as prt render shades a pixel: offset along the flat triangle's unit normal.
        eps = float(transport.meta.get("epsilon", 0.0) or 0.0) or EPSILON_REL * mesh.scale
        with RayCaster(mesh.vertices, mesh.faces) as caster:
            points = texel_points(atlas, mesh, eps, caster=caster)
            geometric = shader.direct_lights.face_normals[atlas.face_of_row]
            light += direct_light_at(
                surface, lights, points.positions, points.normals, geometric,
                np.ones((len(points), 3)),
                samples=LIGHT_SAMPLES if light_samples is None else light_samples,
                shadowed=shader.direct_lights.shadowed, caster=caster)
    color = light * texel_albedo(atlas, mesh)
    t = np.asarray(transport.transport, np.float32)
    c = t.shape[1]
    names = ([f"T{i}" for i in range(c)] if t.ndim == 2 else
             [f"{ch}{i}" for i in range(c) for ch in "RGB"])
    rows = atlas.texel_rows
    from .formats.lightmap import Lightmap

    return Lightmap(atlas_image(color.astype(np.float32), rows),
                    atlas_image(light.astype(np.float32), rows),
                    atlas_image(t.reshape(t.shape[0], -1), rows), names, float(exposure))


def export_mesh(mesh, transport, path, fmt: str | None = None, *, lighting: Lighting | None = None,
                rotation=None, exposure="auto", specular=None):
    """Write ``mesh`` with its ``transport`` to ``path`` (``.glb``, ``.ply``, GAMES202
    ``transport.txt``; ``fmt`` must agree with the extension).

    lighting : bake ``COLOR_0`` / PLY colours with it (rotated by ``rotation`` first) and, in a
    GLB, store it. exposure : stops applied to the display colours (the exact radiance is kept
    beside them), or ``"auto"`` (:func:`colour_exposure`; the report's ``exposure`` says what
    it chose). specular : the prefiltered cube for a GLB's ``EXT_lights_image_based``.
    A transport baked for another mesh is refused (MismatchError). Returns the report.
    """
    from .meshio import as_baked
    from .render.exposure import is_auto

    exporter = registry.pick("mesh+transport", path, fmt, kind=transport.kind)
    mesh = as_baked(mesh, transport.meta)     # the normals the transport was baked with
    fp = transport.fingerprint
    if fp and fp != mesh.fingerprint:
        raise MismatchError("the transport belongs to another mesh (fingerprint {theirs}, this "
                            "mesh {ours}); bake it for this mesh", transport.path or path,
                            theirs=fp, ours=mesh.fingerprint)
    if transport.per_texel:
        return _export_texels(mesh, transport, path, exporter, lighting, rotation, exposure,
                              specular)
    if transport.n_vertices != mesh.n_vertices:
        raise MismatchError("the transport has {t} vertices and the mesh {m}",
                            transport.path or path, t=transport.n_vertices, m=mesh.n_vertices)
    # What the target cannot hold (a glossy transport, more bands) is refused before any work.
    registry.check(exporter, path, mesh=mesh, transport=transport)
    options = {}
    lit = None
    chosen = None
    if lighting is not None:
        if "lighting" not in exporter.optional:
            raise ParameterError("{light} does not apply to {name}: it holds no lighting or "
                                 "colours", name=exporter.name)
        lit = rotated_lighting(lighting, rotation)
        colours, light = baked_colors_and_light(mesh, transport, lit)
        options["colors"] = shown = colours
        if "display" in exporter.options and gltf.textured(mesh):
            # The texture multiplies what COLOR_0 shows: the light alone, without the albedo.
            options["display"] = shown = light
        if is_auto(exposure):
            chosen = colour_exposure(mesh, shown)
            options["exposure"] = chosen.ev
        else:
            options["exposure"] = float(exposure)
    elif rotation is not None:
        raise ParameterError("{rotation} rotates the lighting: give one with {light}")
    if specular is not None:
        if "specular" not in exporter.options:
            raise ParameterError("{env} is for a glTF environment only (the target is {name})",
                                 name=exporter.name)
        options["specular"] = specular
    report = registry.export(exporter, path, mesh=mesh, transport=transport, lighting=lit,
                             **options)
    notes = report.notes
    if chosen is not None:
        # The automatic exposure lets the brightest 1 % of the surface reach white by design
        # (its own line says so); a note advising a lower --exposure would contradict it.
        notes = [n for n in notes if "clipped" not in n]
    return dataclasses.replace(report, exposure=chosen, notes=notes)


def _export_texels(mesh, transport, path, exporter, lighting, rotation, exposure, specular):
    """:func:`export_mesh` of a per-texel transport: the atlas UVs, the baked colour as an
    8-bit texture and the lightmap and transport as EXR beside it
    (:mod:`prt_cli.formats.lightmap`)."""
    from .formats.lightmap import side_files

    registry.check(exporter, path, mesh=mesh, transport=transport)
    if specular is not None:
        raise ParameterError("{env} is for a glTF environment of a per-vertex export; a "
                             "per-texel export bakes the lighting into its textures")
    if lighting is None:
        raise ParameterError("a per-texel export bakes its lighting into textures: give one "
                             "with {light}")
    from .atomic import check_distinct, check_writable

    for side in side_files(path).values():
        check_writable(side)
    check_distinct([path, *side_files(path).values()], [mesh.path, transport.path])
    from .render.exposure import auto_exposure, is_auto

    lit = rotated_lighting(lighting, rotation)
    chosen = None
    lightmap = baked_texels(mesh, transport, lit, 0.0 if is_auto(exposure) else exposure)
    if is_auto(exposure):
        # The baked colour of the covered texels (each about the same area of the surface in
        # an atlas of even texel density), clipped at 1 with no tone map as COLOR_0 is.
        covered = np.asarray(transport.arrays["coverage"]) > 0
        chosen = auto_exposure(lightmap.color[covered], white=1.0)
        lightmap = dataclasses.replace(lightmap, exposure=chosen.ev)
    report = registry.export(exporter, path, mesh=mesh, transport=transport, lighting=lit,
                             lightmap=lightmap)
    if chosen is None:
        return report
    return dataclasses.replace(report, exposure=chosen,
                               notes=[n for n in report.notes if "clipped" not in n])
