"""``prt export``: a lighting, or a mesh with its transport, to other tools' formats (three.js,
glTF, Filament, Unity, Babylon, PLY, …) through the one exporter registry."""

from __future__ import annotations

import contextlib
from pathlib import Path

import click

from ..errors import ParameterError
from .options import (AliasedOption, gamma_opt, layout_opt, output_folder, output_opt,
                      progress_enabled, progress_opt, quiet_opt, rotate_opt, say, warn,
                      warn_map_read)


def _targets(takes: str) -> list:
    from ..formats import registry

    return list(registry.exporters(takes))


@click.command("export")
@click.argument("source", type=click.Path(dir_okay=False), metavar="LIGHT.npz|MESH")
@output_opt
@click.option("--format", "--to", "fmt", default=None, metavar="FMT", cls=AliasedOption,
              hidden_aliases=("--to",),
              help="Target: for a lighting threejs, gltf, filament, unity, babylon (or npz, "
                   "json, games202); for a mesh gltf, ply, games202. Default: from the -o "
                   "name (.glb gltf, .ply ply, .json prt JSON; of the .txt targets only "
                   "sh.txt (filament) and light.txt (games202) decide, any other .txt needs "
                   "--format).")
@click.option("--transport", "-t", "transport_path", type=click.Path(dir_okay=False),
              default=None, help="Transport of MESH from `prt bake` (makes this a mesh export).")
@click.option("--light", "-l", "light_path", type=click.Path(dir_okay=False), default=None,
              help="Mesh export: bake COLOR_0 / PLY colours with this lighting (and store it "
                   "in a .glb).")
@rotate_opt
@click.option("--bands", type=int, default=None,
              help="Keep the first N bands of the lighting (default: all that the target "
                   "holds — every engine target holds 3; the export says what is dropped).")
@click.option("--equirect", is_flag=True,
              help="three.js: line the probe up with a three.js scene that shows the same "
                   "equirect image as its background (three.js puts the image centre at +x, "
                   "prt at +z).")
@click.option("--env", "env_path", type=click.Path(), default=None,
              help="glTF: the environment map prefiltered into the specular cube that "
                   "EXT_lights_image_based requires (default: the map the lighting records, "
                   "when it can be read).")
@layout_opt("Layout of --env (as prt project --layout).")
@gamma_opt("Decode an 8-bit --env with this power law instead of sRGB.")
@click.option("--sanitize", is_flag=True,
              help="Clamp NaN/Inf and negative pixels of --env to 0 (and count them) instead "
                   "of failing.")
@click.option("--specular-size", type=int, default=128, show_default=True,
              help="glTF: face size of the specular cube's first mip (a power of two).")
@click.option("--specular-levels", type=int, default=None,
              help="glTF: number of specular mips (default: down to 8x8), roughness k/(N-1).")
@click.option("--exposure", default="auto", show_default=True, metavar="auto|EV",
              help="Mesh export: stops applied to the displayed colours (COLOR_0, PLY "
                   "red/green/blue), which are clipped to [0, 1]; the exact radiance is kept "
                   "beside them. auto: the surface's lit median at 18 % grey × 0.6, lowered "
                   "so that at most 1 % of it clips (printed).")
@click.option("--texture", "texture_path", default=None, type=click.Path(dir_okay=False),
              help="Mesh export: albedo texture through the mesh's UVs for the baked colours "
                   "(default: the mesh's own, else the one its bake was given).")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, source, output, fmt, transport_path, light_path, rotate, bands, equirect,
            env_path, layout, gamma, sanitize, specular_size, specular_levels, exposure,
            texture_path, progress) -> None:
    """Export a lighting, or a mesh with its transport, to another tool's format.

    \b
    Lighting (LIGHT.npz from prt project):
      threejs   LightProbe JSON for THREE.ObjectLoader (--equirect for equirect backgrounds)
      gltf      .glb with EXT_lights_image_based (from --env, or the map the lighting
                records) and KHR_lights_punctual lights
      filament  sh.txt as cmgen writes it (pre-scaled irradiance)
      unity     SphericalHarmonicsL2 (27 floats) and the unity_SHA/B/C constants, JSON
      babylon   SphericalHarmonics and SphericalPolynomial, JSON
    Mesh (MESH with -t T.npz from prt bake, optional -l LIGHT.npz):
      gltf      .glb: mesh, transport as _PRT_T* VEC4 attributes, COLOR_0 baked with -l
      ply       .ply: vertex colours baked with -l, the transport as float properties

    What a target holds in a reduced form is written so, with one warning saying what
    (a 6-band lighting to a 3-band target: its first 3 bands); what it cannot hold at
    all is refused. docs/interop.md says what each target stores and how it was checked.

    \b
    Examples:
      prt export light.npz --format threejs -o probe.json
      prt export light.npz -o sh.txt                     # Filament
      prt export light.npz -o env.glb                    # its map, prefiltered
      prt export bunny.obj -t bunny.prt.npz -l light.npz --rotate y:90 -o bunny.glb
      prt export bunny.obj -t bunny.prt.npz -l light.npz -o bunny.ply --exposure -1
      prt export light.npz --format games202 -o sky_light.txt
    """
    import math

    from .. import envmap
    from ..atomic import check_distinct, check_writable
    from ..export import export_lighting, export_mesh, prefiltered_specular
    from ..formats import load_lighting, load_transport
    from ..meshio import apply_texture, load_mesh
    from ..rotation import parse_rotation
    from ..texture import read_texture

    from ..progress import Progress
    from ..render.settings import parse_exposure

    rot = parse_rotation(rotate)
    ev = parse_exposure(exposure)
    output_folder(ctx, output)
    check_writable(output)
    check_distinct([output], [source, transport_path, light_path, env_path, texture_path])
    mesh_export = transport_path is not None
    takes = "mesh+transport" if mesh_export else "lighting"
    if fmt is not None and fmt not in _targets(takes):
        what = "a mesh export (with --transport)" if mesh_export else "a lighting"
        raise ParameterError(f"--format must be one of {', '.join(_targets(takes))} for {what}, "
                             f"got {fmt!r}")
    if not mesh_export:
        if light_path is not None:
            raise ParameterError("--light is for a mesh export (with --transport); the lighting "
                                 "to export is SOURCE")
        if Path(source).suffix.lower() != ".npz":
            raise ParameterError(f"{source}: a lighting export reads a lighting .npz from prt "
                                 "project (a mesh needs --transport T.npz)")
    from ..formats import registry

    # The transport's kind picks among the targets of one extension (a per-texel .glb is
    # another exporter than a per-vertex one), so it is read before the options are judged;
    # the mesh, the maps and the lighting only after.
    transport = load_transport(transport_path) if mesh_export else None
    exporter = registry.pick(takes, output, fmt,
                             kind=None if transport is None else transport.kind)
    _check_options_apply(ctx, exporter, mesh_export)
    bar = Progress(3, desc="export", enabled=progress_enabled(ctx, progress))
    with bar:
        em = split = None
        without_lights = False
        lighting = None
        if light_path is not None or not mesh_export:
            lighting = load_lighting(light_path if mesh_export else source)
        if env_path is not None:
            em = envmap.load_envmap(env_path, layout=envmap.canonical_layout(layout),
                                    gamma=gamma, sanitize=sanitize)
            warn_map_read(ctx, env_path, em, gamma)
        elif "specular" in exporter.options and lighting is not None:
            # the map the lighting was projected from, as the lighting saw it
            from ..render.background import recorded_map

            recorded = lighting
            em, why = recorded_map(recorded)
            if em is not None:
                if len(recorded.lights):
                    # The lights go to KHR_lights_punctual: take them out of the map as the
                    # projection did, so that no viewer counts them twice in its specular.
                    from ..envmap.split import split_lights

                    split = split_lights(em, len(recorded.lights))
                    without_lights = True
                say(ctx, f"specular cube: prefiltered from {why}, the map the lighting records"
                         + (" (less its lights)" if len(recorded.lights) else "")
                         + " (--env overrides it)")
            elif why:
                warn(ctx, why.replace("; showing the SH background", ""))
        specular = None
        if em is not None:
            from ..prefilter import check_levels

            n = specular_levels
            if n is None:
                n = (max(1, int(math.log2(max(specular_size, 1))) - 2) if specular_size >= 8
                     else 1)
            check_levels(specular_size, n)
            # the map read above is this command's own: lower its lights in place, no copy
            with (contextlib.nullcontext(em) if split is None else split.applied()) as lowered:
                specular = prefiltered_specular(lowered, specular_size, n)
        bar.update(1)

        if mesh_export:
            from .render import as_baked

            mesh = load_mesh(source)
            texture = None if texture_path is None else read_texture(texture_path)
            mesh, texture, notes, cautions = as_baked(mesh, transport, texture, "auto")
            if texture is not None:
                apply_texture(mesh, texture, source="--texture")
            for note in notes:
                say(ctx, note)
            for note in cautions:
                warn(ctx, note)
            bar.update(1)
            report = export_mesh(mesh, transport, output, fmt, lighting=lighting,
                                 rotation=rot if rotate else None, exposure=ev,
                                 specular=specular)
        else:
            bar.update(1)
            report = export_lighting(lighting, output, fmt, bands=bands,
                                     rotation=rot if rotate else None, equirect=equirect,
                                     specular=specular)
        bar.update(1)
    for note in report.notes:
        if without_lights and "prefiltered from the map as given" in note:
            continue                     # it is not: the lights were taken out above
        warn(ctx, f"{output}: {note}")
    if report.exposure is not None:
        say(ctx, report.exposure.describe("the surface", what="colours' exposure"))
    say(ctx, f"wrote {output}: {report.summary}")


def _check_options_apply(ctx, exporter, mesh_export: bool) -> None:
    """Refuse an option the user gave that does nothing for this export (ParameterError
    naming it): each option below applies to some targets only, and one given elsewhere
    would be dropped in silence. Checked before anything but the transport is read."""
    from click.core import ParameterSource

    given = {p.name for p in ctx.command.params
             if ctx.get_parameter_source(p.name) not in (None, ParameterSource.DEFAULT)}
    e = exporter
    has_env = "env_path" in given
    colours = mesh_export and "light_path" in given
    env_target = "specular" in e.options
    # a glTF target prefilters --env, or else the map its lighting records
    prefilters = env_target and (has_env or not mesh_export or "light_path" in given)
    # option: (applies here, where it applies, why not here)
    rules = {
        "bands": (not mesh_export, "a lighting export",
                  " (a mesh export writes its transport's bands as baked)"),
        "equirect": ("equirect" in e.options, "three.js", f" (the target is {e.name})"),
        "env_path": (env_target, "glTF", f" (the target is {e.name}, which holds no "
                                         "environment map)"),
        "layout": (has_env, "--env", ""),
        "gamma": (has_env, "--env", ""),
        "sanitize": (has_env, "--env", ""),
        "specular_size": (prefilters, "a glTF export's specular cube", ""),
        "specular_levels": (prefilters, "a glTF export's specular cube", ""),
        "light_path": (not mesh_export or "lighting" in e.optional,
                       "a mesh export that holds colours", f" (the target is {e.name})"),
        "exposure": (colours, "the colours a mesh export bakes with --light", ""),
        "texture_path": (mesh_export, "a mesh export", ""),
    }
    for name, (applies, where, why) in rules.items():
        if name in given and not applies:
            raise ParameterError(f"{_flag(ctx, name)} applies to {where} only{why}")


def _flag(ctx, name: str) -> str:
    """The long flag of option ``name`` as this command spells it (``--specular-levels``),
    not an old spelling it also answers to."""
    for p in ctx.command.params:
        if p.name == name:
            hidden = getattr(p, "hidden_aliases", ())
            longs = [o for o in p.opts if o.startswith("--") and o not in hidden]
            return longs[0] if longs else max(p.opts, key=len)
    return name
