"""``prt export``: a lighting, or a mesh with its transport, to other tools' formats (three.js,
glTF, Filament, Unity, Babylon, PLY, …) through the one exporter registry."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import ParameterError
from .options import output_opt, quiet_opt, rotate_opt, say, warn


def _targets(takes: str) -> list:
    from ..formats import registry

    return list(registry.exporters(takes))


@click.command("export")
@click.argument("source", type=click.Path(dir_okay=False), metavar="LIGHT.npz|MESH")
@output_opt
@click.option("--to", "fmt", default=None, metavar="FMT",
              help="Target: for a lighting threejs, gltf, filament, unity, babylon (or npz, "
                   "json, games202); for a mesh gltf, ply, games202. Default: from the -o "
                   "extension (.glb gltf, .ply ply, sh.txt filament, .json prt JSON).")
@click.option("--transport", "-t", "transport_path", type=click.Path(dir_okay=False),
              default=None, help="Transport of MESH from `prt bake` (makes this a mesh export).")
@click.option("--light", "-l", "light_path", type=click.Path(dir_okay=False), default=None,
              help="Mesh export: bake COLOR_0 / PLY colours with this lighting (and store it "
                   "in a .glb).")
@rotate_opt
@click.option("--bands", type=int, default=None,
              help="Keep the first N bands of the lighting (targets that hold fewer bands "
                   "than it has refuse it otherwise; the export says what is dropped).")
@click.option("--equirect", is_flag=True,
              help="three.js: line the probe up with a three.js scene that shows the same "
                   "equirect image as its background (three.js puts the image centre at +x, "
                   "prt at +z).")
@click.option("--env", "env_path", type=click.Path(), default=None,
              help="glTF: the environment map the lighting came from, prefiltered into the "
                   "specular cube that EXT_lights_image_based requires.")
@click.option("--env-layout", default="auto", show_default=True, metavar="LAYOUT",
              help="Layout of --env (as prt project --layout).")
@click.option("--env-gamma", type=float, default=None,
              help="Decode an 8-bit --env with this power law instead of sRGB.")
@click.option("--sanitize", is_flag=True,
              help="Clamp NaN/Inf and negative pixels of --env to 0 (and count them) instead "
                   "of failing.")
@click.option("--specular-size", type=int, default=128, show_default=True,
              help="glTF: face size of the specular cube's first mip (a power of two).")
@click.option("--specular-levels", type=int, default=None,
              help="glTF: number of specular mips (default: down to 8x8), roughness k/(N-1).")
@click.option("--exposure", type=float, default=0.0, show_default=True,
              help="Mesh export: stops applied to the displayed colours (COLOR_0, PLY "
                   "red/green/blue), which are clipped to [0, 1]; the exact radiance is kept "
                   "beside them.")
@quiet_opt
@click.pass_context
def command(ctx, source, output, fmt, transport_path, light_path, rotate, bands, equirect,
            env_path, env_layout, env_gamma, sanitize, specular_size, specular_levels,
            exposure) -> None:
    """Export a lighting, or a mesh with its transport, to another tool's format.

    \b
    Lighting (LIGHT.npz from prt project):
      threejs   LightProbe JSON for THREE.ObjectLoader (--equirect for equirect backgrounds)
      gltf      .glb with EXT_lights_image_based (needs --env) and KHR_lights_punctual lights
      filament  sh.txt as cmgen writes it (pre-scaled irradiance)
      unity     SphericalHarmonicsL2 (27 floats) and the unity_SHA/B/C constants, JSON
      babylon   SphericalHarmonics and SphericalPolynomial, JSON
    Mesh (MESH with -t T.npz from prt bake, optional -l LIGHT.npz):
      gltf      .glb: mesh, transport as _PRT_T* VEC4 attributes, COLOR_0 baked with -l
      ply       .ply: vertex colours baked with -l, the transport as float properties

    What a target cannot hold is refused (or written reduced, with a warning saying so);
    docs/interop.md says what each target stores and how it was checked.

    \b
    Examples:
      prt export light.npz --to threejs -o probe.json
      prt export light.npz -o sh.txt                     # Filament
      prt export light.npz --to gltf --env sky.hdr -o env.glb
      prt export bunny.obj -t bunny.prt.npz -l light.npz --rotate y:90 -o bunny.glb
      prt export bunny.obj -t bunny.prt.npz -l light.npz -o bunny.ply --exposure -1
    """
    import math

    from .. import envmap
    from ..atomic import check_distinct, check_writable
    from ..export import export_lighting, export_mesh, prefiltered_specular
    from ..formats import load_lighting, load_transport
    from ..meshio import load_mesh
    from ..rotation import parse_rotation

    rot = parse_rotation(rotate)
    if not math.isfinite(exposure) or abs(exposure) > 64:
        raise ParameterError(f"--exposure must be within ±64 stops, got {exposure:g}")
    check_writable(output)
    check_distinct([output], [source, transport_path, light_path, env_path])
    mesh_export = transport_path is not None
    takes = "mesh+transport" if mesh_export else "lighting"
    if fmt is not None and fmt not in _targets(takes):
        what = "a mesh export (with --transport)" if mesh_export else "a lighting"
        raise ParameterError(f"--to must be one of {', '.join(_targets(takes))} for {what}, "
                             f"got {fmt!r}")
    if not mesh_export:
        if light_path is not None:
            raise ParameterError("--light is for a mesh export (with --transport); the lighting "
                                 "to export is SOURCE")
        if Path(source).suffix.lower() != ".npz":
            raise ParameterError(f"{source}: a lighting export reads a lighting .npz from prt "
                                 "project (a mesh needs --transport T.npz)")
    from ..formats import registry

    _check_options_apply(ctx, registry.pick(takes, output, fmt), mesh_export)
    specular = None
    if env_path is not None:
        em = envmap.load_envmap(env_path, layout=envmap.canonical_layout(env_layout),
                                gamma=env_gamma, sanitize=sanitize)
        fixed = em.sanitized
        if fixed["nan_inf"] or fixed["negative"]:
            warn(ctx, f"{env_path}: clamped {fixed['nan_inf']} NaN/Inf and "
                      f"{fixed['negative']} negative pixel(s) to 0")
        from ..prefilter import check_levels

        n = specular_levels
        if n is None:
            n = max(1, int(math.log2(max(specular_size, 1))) - 2) if specular_size >= 8 else 1
        check_levels(specular_size, n)
        specular = prefiltered_specular(em, specular_size, n)

    if mesh_export:
        mesh = load_mesh(source)
        for w in mesh.warnings:
            warn(ctx, f"{source}: {w}")
        transport = load_transport(transport_path)
        lighting = load_lighting(light_path) if light_path is not None else None
        report = export_mesh(mesh, transport, output, fmt, lighting=lighting,
                             rotation=rot if rotate else None, exposure=exposure,
                             specular=specular)
    else:
        lighting = load_lighting(source)
        report = export_lighting(lighting, output, fmt, bands=bands,
                                 rotation=rot if rotate else None, equirect=equirect,
                                 specular=specular)
    for note in report.notes:
        warn(ctx, f"{output}: {note}")
    say(ctx, f"wrote {output}: {report.summary}")


def _check_options_apply(ctx, exporter, mesh_export: bool) -> None:
    """Refuse an option the user gave that does nothing for this export (ParameterError
    naming it): each option below applies to some targets only, and one given elsewhere
    would be dropped in silence. Checked before anything is loaded."""
    from click.core import ParameterSource

    given = {p.name for p in ctx.command.params
             if ctx.get_parameter_source(p.name) not in (None, ParameterSource.DEFAULT)}
    e = exporter
    has_env = "env_path" in given
    colours = mesh_export and "light_path" in given
    env_target = "specular" in e.options
    # option: (applies here, where it applies, why not here)
    rules = {
        "bands": (not mesh_export, "a lighting export",
                  " (a mesh export writes its transport's bands as baked)"),
        "equirect": ("equirect" in e.options, "three.js", f" (the target is {e.name})"),
        "env_path": (env_target, "glTF", f" (the target is {e.name}, which holds no "
                                         "environment map)"),
        "env_layout": (has_env, "--env", ""),
        "env_gamma": (has_env, "--env", ""),
        "sanitize": (has_env, "--env", ""),
        "specular_size": (has_env, "--env", " (the specular cube it is prefiltered into)"),
        "specular_levels": (has_env, "--env", " (the specular cube it is prefiltered into)"),
        "exposure": (colours, "the colours a mesh export bakes with --light", ""),
    }
    for name, (applies, where, why) in rules.items():
        if name in given and not applies:
            raise ParameterError(f"{_flag(ctx, name)} applies to {where} only{why}")


def _flag(ctx, name: str) -> str:
    """The long flag of option ``name`` as this command spells it (``--specular-levels``)."""
    for p in ctx.command.params:
        if p.name == name:
            return max(p.opts, key=len)
    return name
