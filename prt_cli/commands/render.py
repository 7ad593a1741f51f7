"""``prt render``: mesh + transport + lighting → image (or a turntable of a rotating light)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from ..errors import OutputError, ParameterError
from ..values import parse_triple
from .options import (LazyChoice, gamma_opt, layout_opt, output_folder, output_opt,
                      progress_enabled, progress_opt, quiet_opt, rotate_opt, say, seed_opt,
                      threads_opt, warn)


def _vec3(text: str | None, name: str):
    if text is None:
        return None
    vals = parse_triple(text)
    if vals is None:
        raise ParameterError(f"{name} must be X,Y,Z (three finite numbers), got {text!r}")
    return list(vals)


def _glossy_options(specular, exponent) -> dict:
    """The glossy shader's render-time options from --specular and --exponent (only those
    given), checked."""
    opts = {}
    if specular is not None or exponent is not None:
        from ..render.glossy import parse_exponent, parse_specular

        if specular is not None:
            opts["specular"] = parse_specular(specular)
        if exponent is not None:
            opts["exponent"] = parse_exponent(exponent)
    return opts


def _check_env_gamma(gamma: float | None) -> None:
    if gamma is not None and not (math.isfinite(gamma) and gamma > 0):
        raise ParameterError(f"--gamma must be a positive number, got {gamma:g}")


def _background(ctx, background: str, env_path):
    """The --background option parsed, for prt render and prt view (a render.Background;
    ``auto`` and ``env`` are resolved against the lighting once it is read), with a warning
    when --env is given to a background that does not show it."""
    from .. import render as R

    bg = R.parse_background(background)
    if env_path and bg.kind not in ("env", "auto"):
        warn(ctx, f"--env is only shown with --background env (not {bg.kind}); ignored")
    if not env_path:
        from click.core import ParameterSource

        for name in ("layout", "gamma"):
            if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE:
                warn(ctx, f"--{name} applies to --env; ignored")
    return bg


def _load_env(path, layout: str, gamma: float | None):
    """The --env map for display, NaN/Inf and negative pixels clamped to 0 (they only show in
    the background; the lighting comes from the .npz). Returns (EnvMap, clamped pixel count).
    Errors name the loader's ``layout``/``gamma`` parameters (--layout/--gamma)."""
    from ..envmap import load_envmap

    env = load_envmap(path, layout=layout, gamma=gamma, sanitize=True)
    fixed = getattr(env, "sanitized", {}) or {}
    return env, int(fixed.get("nan_inf", 0)) + int(fixed.get("negative", 0))


@click.command("render")
@click.argument("mesh", type=click.Path(dir_okay=False))
@click.option("--transport", "-t", "transport_path", required=True, type=click.Path(dir_okay=False),
              help="Transport file from `prt bake` for this mesh (.prt.npz).")
@click.option("--light", "-l", "light_path", required=True, type=click.Path(dir_okay=False),
              help="Lighting file from `prt project` (.npz).")
@output_opt
@click.option("--width", type=int, default=640, show_default=True, help="Image width, pixels.")
@click.option("--height", type=int, default=480, show_default=True, help="Image height, pixels.")
@click.option("--spp", type=int, default=1, show_default=True,
              help="Samples per pixel (1 = pixel centre; more = stratified jitter, antialiased).")
@click.option("--light-samples", type=int, default=16, show_default=True, metavar="K",
              help="Shadow rays per light per sample for the lights split off the map "
                   "(`prt project --lights`): K stratified points of each light's cap; more "
                   "gives smoother penumbrae (1 … 1024).")
@click.option("--camera", "camera_dir", default="auto", show_default=True, metavar="auto|AZ,EL",
              help="The automatic camera: it frames the mesh from azimuth AZ (degrees round "
                   "+y from the front +z towards +x) and elevation EL; auto = -30,20, a "
                   "three-quarter view from above. --camera-origin places it yourself.")
@click.option("--camera-origin", metavar="X,Y,Z", default=None,
              help="Camera position (default: --camera's automatic framing).")
@click.option("--camera-target", metavar="X,Y,Z", default=None,
              help="Point the camera looks at (default: the middle of the framed mesh).")
@click.option("--camera-up", metavar="X,Y,Z", default="0,1,0", show_default=True,
              help="Up direction of the image.")
@click.option("--fov", type=float, default=40.0, show_default=True,
              help="Horizontal field of view, degrees.")
@click.option("--background", default="auto", show_default=True, metavar="KIND",
              help="env (an environment map, rotated with the light: --env, else the map the "
                   "lighting was projected from) | sh (the lighting's SH, its split-off lights "
                   "drawn as discs) | color:R,G,B (linear) | transparent (alpha; PNG RGBA / "
                   "EXR A). auto = env when there is a map to show, else sh.")
@click.option("--env", "env_path", default=None, type=click.Path(),
              help="Environment map to show instead of the one the lighting records (any "
                   "layout `prt project` reads; NaN/Inf or negative pixels are shown as 0, with "
                   "a warning).")
@layout_opt("Layout of --env: auto = from the aspect ratio (2:1 lat-long, 1:1 angular, "
            "3:4 vcross, 4:3 hcross) or a folder of six faces.")
@gamma_opt("Decode an 8-bit --env with this power law instead of sRGB.")
@click.option("--exposure", default="auto", show_default=True, metavar="auto|EV",
              help="Stops (×2^EV, -64 … 64) before tone mapping. auto (PNG, JPG, GIF, sheets): "
                   "the lit surface's median luminance at 18 % grey × 0.6, lowered if needed so "
                   "that ≤ 1 % of the mesh clips; the EV chosen is printed, and one EV serves a "
                   "whole turntable. EXR/HDR/PFM/TIFF hold the radiance, scaled only by an "
                   "explicit EV.")
@click.option("--tonemap", type=LazyChoice("prt_cli.imageio:TONEMAPS"), default="aces",
              show_default=True,
              help="Display mapping for PNG/JPG/GIF: aces = Narkowicz's ACES filmic fit; "
                   "reinhard = x/(1+x); clamp = clip to [0,1]. Float outputs stay linear.")
@click.option("--albedo", default="auto", show_default=True, metavar="MODE|R,G,B",
              help="auto (texture if the mesh has one, else per-vertex) | vertex | texture | "
                   "R,G,B linear albedo for vertices the file gives no colour (default 0.8).")
@click.option("--texture", "texture_path", default=None, type=click.Path(dir_okay=False),
              help="Albedo texture (sRGB PNG/JPG or linear float) mapped through the mesh's UVs, "
                   "for meshes whose material does not name one (default: the texture the "
                   "transport's bake was given, if any).")
@click.option("--specular", default=None, metavar="R,G,B",
              help="Glossy transport: the lobe's colour ks (linear, each in [0, 1]; default "
                   "0.2 grey, stated when used).")
@click.option("--exponent", default=None, metavar="S|NAME",
              help="Glossy transport: the normalised Phong lobe's exponent s, or rough (2), "
                   "satin (5), semigloss (10), glossy (20), polished (40). n bands hold well "
                   "(<= 5 % of the lobe's energy beyond them): 3 bands s <= 2, 4: 4, 5: 7, "
                   "6: 11, 7: 15, 8: 20; sharper lobes are blurred (prt warns, with the "
                   "energy lost). Default: the sharpest the transport's bands hold well.")
@rotate_opt
@click.option("--frames", type=int, default=1, show_default=True,
              help="Turntable: render N frames of the light turning 360° (out_0000.png …), or "
                   "of the camera with --orbit.")
@click.option("--orbit", is_flag=True,
              help="Turntable: the camera circles the mesh about --spin-axis (through the "
                   "point it looks at) and the light stays, as artists show an asset.")
@click.option("--spin-axis", default="y", show_default=True, metavar="AXIS",
              help="Turntable axis: x, y, z, -y … or X,Y,Z.")
@click.option("--gif", is_flag=True, help="Turntable: also write an animated GIF (out.gif).")
@click.option("--sheet", is_flag=True,
              help="Turntable: also write a contact sheet of all frames (out_sheet.png).")
@threads_opt
@seed_opt("Seed of the pixel jitter (--spp > 1).")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, mesh, transport_path, light_path, output, width, height, spp, light_samples,
            camera_dir, camera_origin, camera_target, camera_up, fov, background, env_path,
            layout, gamma, exposure, tonemap, albedo, texture_path, specular, exponent, rotate,
            frames, orbit, spin_axis, gif, sheet, threads, seed, progress) -> None:
    """Render a mesh lit by SH lighting through its baked transport (PRT).

    Exit radiance per vertex = albedo · (lighting · transport), interpolated across
    triangles (Gouraud); textures are applied per pixel. Rotating the light needs no re-bake.
    A glossy transport (prt bake --mode glossy) adds ks times the Phong lobe about the
    per-pixel mirror direction, seen through each vertex's transfer matrix.
    Lights split off the map (the sun, studio lights) are added per pixel, shadowed with
    --light-samples rays each towards its disc (crisp shadows, real penumbrae); they turn
    with --rotate and in turntables like the SH part.

    With no options the picture is framed (--camera auto), exposed (--exposure auto, the EV
    printed), tone-mapped (ACES) and backed by the map the lighting was projected from
    (--background auto).

    \b
    Examples:
      prt render bunny.obj -t bunny.prt.npz -l light.npz -o bunny.png
      prt render bunny.obj -t bunny.prt.npz -l light.npz -o bunny.exr \\
          --width 1280 --height 720 --spp 4 --camera 40,15 --fov 35 --rotate y:90
      prt render bunny.obj -t bunny.prt.npz -l light.npz -o turn/frame.png \\
          --frames 36 --spin-axis y --gif
      prt render bunny.obj -t bunny.prt.npz -l light.npz -o orbit/frame.png \\
          --frames 36 --orbit --gif --exposure -1.5

    \b
    Output by extension: .exr/.tif/.hdr/.pfm linear float (RGBA with
    --background transparent; .hdr/.pfm/.jpg have no alpha and drop it, with a
    warning); .png/.jpg 8-bit sRGB after --exposure and --tonemap. With --frames
    N > 1, -o out.png writes out_0000.png …: all frames (and the GIF / sheet) are
    renamed into place together once the last one is done, so an interrupted or
    failed turntable leaves the folder as it was.

    \b
    Limits: width and height ≤ 16384, width·height ≤ 67 Mpx (~5 GB), and
    width·height·spp ≤ 2^30 samples per frame.
    """
    from .. import render as R
    from ..atomic import check_distinct, check_targets
    from ..formats import load_lighting, load_transport
    from ..imageio import OUTPUT_EXTENSIONS
    from ..texture import read_texture
    from ..meshio import load_mesh
    from ..progress import Progress
    from ..rotation import parse_rotation

    # ---- cheap checks first: nothing is loaded or written when an option is wrong
    out = Path(output)
    if out.suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"unknown image extension {out.suffix or '(none)'!r}; expected one "
                          f"of {' '.join(OUTPUT_EXTENSIONS)}", output)
    R.check_image_size(width, height, spp)
    R.check_light_samples(light_samples)
    if frames < 1 or frames > 100000:
        raise ParameterError(f"--frames must be from 1 to 100000, got {frames}")
    ev = R.parse_exposure(exposure)
    _check_env_gamma(gamma)
    if (gif or sheet) and frames == 1:
        warn(ctx, "--gif/--sheet only apply to a turntable (--frames N > 1); ignored")
    if (frames == 1 and ctx.get_parameter_source("spin_axis")
            == click.core.ParameterSource.COMMANDLINE):
        warn(ctx, "--spin-axis only applies to a turntable (--frames N > 1); ignored")
    if orbit and frames == 1:
        warn(ctx, "--orbit only applies to a turntable (--frames N > 1); ignored")
    R.check_turntable_extras(width, height, frames, gif=gif, sheet=sheet)
    spin = R.parse_spin_axis(spin_axis)
    rot = parse_rotation(rotate)
    bg = _background(ctx, background, env_path)
    alb = R.parse_albedo(albedo)
    glossy_opts = _glossy_options(specular, exponent)
    direction = R.parse_camera(camera_dir)
    origin = _vec3(camera_origin, "--camera-origin")
    target = _vec3(camera_target, "--camera-target")
    up = _vec3(camera_up, "--camera-up")
    if origin is not None and direction is not None:
        warn(ctx, "--camera places the automatic camera; --camera-origin places it "
                  "yourself: --camera ignored")
    if not (0.0 < fov < 180.0):
        raise ParameterError(f"--fov must be between 0 and 180 degrees (horizontal), got {fov:g}")
    paths = R.frame_paths(out, frames)
    gif_path = out.with_suffix(".gif") if gif and frames > 1 else None
    sheet_path = out.with_name(f"{out.stem}_sheet.png") if sheet and frames > 1 else None
    output_folder(ctx, out)
    # Every target, before any work (the one check of a multi-file output's targets): a
    # turntable's frames are staged temporaries written by the atomic image writer (two
    # temporary names deep); the GIF and the sheet one.
    check_targets(paths, temporaries=2 if frames > 1 else 1)
    check_targets([p for p in (gif_path, sheet_path) if p is not None])
    check_distinct([*paths, gif_path, sheet_path],
                   [mesh, transport_path, light_path, texture_path,
                    env_path if bg.kind in ("env", "auto") else None])
    if bg.transparent and out.suffix.lower() in R.NO_ALPHA_EXTENSIONS:
        warn(ctx, f"{out.suffix} cannot store alpha: --background transparent is written "
                  "without it (use .png, .exr or .tif to keep it)")
    if bg.transparent and gif_path:
        warn(ctx, "GIF frames are written without alpha (--background transparent)")

    # ---- load
    t0 = time.perf_counter()
    mesh_obj = load_mesh(mesh, albedo=alb if isinstance(alb, tuple) else (0.8, 0.8, 0.8))
    _check_render_fits(transport_path, width, height, spp)
    transport = load_transport(transport_path)
    if glossy_opts and not transport.kind.startswith("glossy"):
        raise ParameterError(f"--specular and --exponent apply to a glossy transport; "
                             f"{transport_path} is {transport.kind} (bake it with --mode "
                             f"glossy)")
    lighting = load_lighting(light_path)
    texture = None if texture_path is None else read_texture(texture_path)
    env = None
    if env_path is not None and bg.kind in ("env", "auto"):
        env, clamped = _load_env(env_path, layout, gamma)
        if clamped:
            warn(ctx, f"{env_path}: {clamped} NaN/Inf or negative pixel(s) shown as 0 in the "
                      "background")
    resolved = R.resolve_background(bg, lighting, env)
    bg, env = resolved.background, resolved.env
    # Everything the run needs is there: from here on its notes are worth reading.
    mesh_obj, texture, notes, cautions = as_baked(mesh_obj, transport, texture, alb)
    for note in notes:
        say(ctx, note)
    for note in cautions:
        warn(ctx, note)
    for note in resolved.notes:
        warn(ctx, note)
    renderer = R.Renderer(mesh_obj, transport, albedo="auto" if isinstance(alb, tuple) else alb,
                          texture=texture, threads=threads, mesh_path=mesh,
                          transport_path=transport_path,
                          shading={"light_samples": light_samples, **glossy_opts})
    for note in getattr(renderer.shader, "notes", ()):
        warn(ctx, note)
    orbiting = orbit and frames > 1
    if orbiting and origin is None:
        camera = R.frame_orbit(renderer.vertices, width, height, frames, spin, fov=fov,
                               direction=direction, up=up, target=target)
    else:
        camera = R.resolve_camera(renderer.vertices, width, height, origin=origin,
                                  target=target, up=up, fov=fov, direction=direction)
    t_load = time.perf_counter() - t0

    bands = renderer.bands_for(lighting.bands)
    if lighting.bands != renderer.transport_bands:
        say(ctx, f"lighting has {lighting.bands} bands, transport {renderer.transport_bands}: "
                 f"rendering with the first {bands} ({bands * bands} coefficients)")

    # One frame counts rays; a turntable counts frames (its later frames re-use the first
    # frame's hits, so a ray count would stand still at 100 % while they are shaded).
    if frames == 1:
        bar = Progress(width * height * spp, desc="render", unit="rays",
                       enabled=progress_enabled(ctx, progress))
    else:
        bar = Progress(frames, desc="render", unit="frames",
                       enabled=progress_enabled(ctx, progress))
    stats = {"rays": 0.0, "shade": 0.0, "total": 0.0, "coverage": 0.0}

    def on_result(k, res):
        if k == 0:
            for msg in res.warnings:
                warn(ctx, msg)
        for key in ("rays", "shade", "total"):
            stats[key] += res.timings[key]
        stats["coverage"] = res.coverage
        if frames > 1 and k > 0:
            bar.update(1)                 # frame k-1 is written when frame k arrives

    with renderer, bar:
        if frames == 1:
            results = iter([renderer.render(lighting, camera, width, height, spp=spp,
                                            background=bg, env=env, rotation=rot, seed=seed,
                                            progress=bar)])
        elif orbiting:
            results = renderer.orbit(lighting, camera, width, height, frames, spin_axis=spin,
                                     spp=spp, background=bg, env=env, rotation=rot, seed=seed)
        else:
            results = renderer.turntable(lighting, camera, width, height, frames,
                                         spin_axis=spin, spp=spp, background=bg, env=env,
                                         rotation=rot, seed=seed)
        written = R.write_frames(results, paths, alpha=bg.transparent, exposure=ev,
                                 tonemap=tonemap, gif_path=gif_path, sheet_path=sheet_path,
                                 on_result=on_result)
        if frames > 1:
            bar.update(1)

    what = f"{frames} frames" if frames > 1 else "image"
    n_lights = len(lighting.lights)
    with_lights = (f" + {n_lights} light{'s' if n_lights > 1 else ''} ({light_samples} shadow "
                   "rays each per sample)" if n_lights else "")
    shown_bg = bg.kind + (f" ({Path(str(resolved.source)).name})"
                          if bg.kind == "env" and resolved.source else "")
    say(ctx, f"rendered {what} {width}x{height}, {spp} spp, {bands} bands{with_lights}, "
             f"{renderer.albedo_mode} albedo, background {shown_bg}; mesh covers "
             f"{stats['coverage']:.1%} of the samples")
    if written.auto is not None and any(p.suffix.lower() in DISPLAY_SUFFIXES
                                        for p in [*paths, gif_path, sheet_path] if p):
        say(ctx, written.auto.describe()
            + (" (one EV for every frame)" if frames > 1 else ""))
    say(ctx, f"time: load {t_load:.2f} s, render {stats['total']:.2f} s (rays "
             f"{stats['rays']:.2f} s, shade {stats['shade']:.2f} s, summed over threads), "
             f"write {written.seconds:.2f} s")
    if frames > 1:
        say(ctx, f"wrote {paths[0]} … {paths[-1].name} ({stats['total'] / frames:.3f} s per "
                 "frame)")
    else:
        say(ctx, f"wrote {paths[0]}")
    for extra in (gif_path, sheet_path):
        if extra:
            say(ctx, f"wrote {extra}")


#: Outputs that auto exposure applies to (8-bit pictures).
DISPLAY_SUFFIXES = (".png", ".jpg", ".jpeg", ".gif")


def as_baked(mesh_obj, transport, texture, albedo):
    """The mesh and texture as the transport's bake saw them, and one line for each thing
    taken from its record: the normals welded at shared positions (``prt bake --weld``), and
    the texture it was given (:func:`recorded_texture`). Returns (mesh, texture, notes,
    warnings): the mesh file's own warnings (less the material colour a texture replaces) and
    a recorded texture that cannot be read."""
    from ..meshio import as_baked as baked_normals
    from ..meshio import baked_weld

    notes, warnings = [], []
    mesh_obj = baked_normals(mesh_obj, transport.meta)   # flipped, re-wound, welded
    welded = baked_weld(transport.meta)
    if welded:
        notes.append(f"normals welded at the {welded} shared positions, as the bake of "
                     f"{transport.path or 'the transport'} was (--weld)")
    found, note = recorded_texture(mesh_obj, transport, texture, albedo)
    if note:
        (notes if found is not None else warnings).append(note)
    texture = found if found is not None else texture
    path = getattr(mesh_obj, "path", None) or "the mesh"
    for w in getattr(mesh_obj, "warnings", []):
        if texture is not None and "material" in w and "--albedo" in w:
            continue            # the texture, given or recorded, is the albedo
        warnings.append(f"{path}: {w}")
    return mesh_obj, texture, notes, warnings


def recorded_texture(mesh_obj, transport, texture, albedo):
    """The albedo texture to render with, and the line that says where it came from.

    ``texture`` given (``--texture``) wins; a mesh with its own (its material's) needs none;
    otherwise the texture the transport's bake was given, as the transport records it
    (:func:`prt_cli.meshio.recorded_texture`), when it can be read — else a note naming it
    and why. Returns (texture (H, W, 3) or None, note or None).
    """
    if texture is not None or getattr(mesh_obj, "texture", None) is not None:
        return texture, None
    if albedo not in ("auto", "texture") or getattr(mesh_obj, "corner_uv", None) is None:
        return None, None
    from ..meshio import recorded_texture as read_recorded

    return read_recorded(transport.meta, getattr(transport, "path", None))


def _check_render_fits(transport_path, width: int, height: int, spp: int) -> None:
    """Refuse, before reading it, a glossy transport this machine's memory cannot render."""
    from ..errors import InputError
    from ..formats.npz import member_shapes
    from ..render.glossy import render_needs
    from ..resources import available_memory, size_text

    try:
        shapes = member_shapes(transport_path)
    except Exception:
        return                      # load_transport reports what is wrong with the file
    need = render_needs(shapes, width * height * spp)
    mem = available_memory()
    if need and mem is not None and need > mem:
        raise InputError(f"rendering this glossy transport needs {size_text(need)} of memory "
                         f"(its transfer and each frame's lit copy), {size_text(mem)} are "
                         f"available; bake it with --compress K:N to shrink it",
                         transport_path)
