"""``prt project ENV -o light.npz``: an environment map (any layout) → SH lighting coefficients."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import click

from ..errors import OutputError, ParameterError
from ..conventions import DEFAULT_BANDS
from .options import (bands_opt, flag_names, gamma_opt, layout_opt, output_folder, output_opt,
                      progress_enabled, progress_opt, quiet_opt, rotate_opt, say, warn,
                      warn_map_read)

# numpy, OpenImageIO and the projection are imported when the command runs, so that
# `prt --help` and the other subcommands do not pay for them.

#: A .glb written by prt project prefilters the map into this specular cube (face size, mips:
#: 128² down to 8², roughness k/4), as prt export's defaults.
GLTF_SPECULAR_SIZE, GLTF_SPECULAR_LEVELS = 128, 5


def _infer_format(output: str, fmt: str | None):
    """The lighting exporter of ``output``, from its extension; ``fmt`` (--format) must agree."""
    from ..formats import registry

    try:
        return registry.pick("lighting", output, fmt)
    except ParameterError as exc:
        if exc.path is not None:
            raise
        # The caller re-raises an error without a file against the map, with its text as it
        # stands: spell the flag now.
        raise ParameterError("{text}", text=exc.render(flag_names("project"))) from None


def _check_image_output(path: str | None, option: str) -> None:
    from ..atomic import check_writable
    from ..imageio import OUTPUT_EXTENSIONS

    if path is None:
        return
    if Path(path).suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"{option} needs an image extension ({' '.join(OUTPUT_EXTENSIONS)})", path)
    check_writable(path)


@click.command("project")
@click.argument("env", type=click.Path(), metavar="ENV")
@output_opt
@bands_opt(DEFAULT_BANDS)
@layout_opt("auto, latlong, angular, vcross, hcross or faces (a folder of posx…negz / "
            "px…nz images). auto uses the aspect ratio: 2:1 lat-long, 1:1 angular, 3:4 "
            "vertical cross, 4:3 horizontal cross.")
@gamma_opt("Decode 8-bit PNG/JPG with a power law v**G instead of sRGB (GAMES202 faces fit "
           "2.2 best).")
@rotate_opt
@click.option("--exposure", type=float, default=0.0, show_default=True,
              help="Scale the radiance by 2**EXPOSURE (photographic stops, -64 to 64).")
@click.option("--scale", type=float, default=1.0, show_default=True,
              help="Scale the radiance by this factor, > 0 (combines with --exposure). "
                   "Lighting beyond float32's range (3.4e38) is refused.")
@click.option("--window", default="none", show_default=True, metavar="KIND",
              help="Per-band deringing window: none, hann, lanczos or sinc.")
@click.option("--window-strength", type=float, default=1.0, show_default=True,
              help="Window width = bands / strength; larger removes more ringing.")
@click.option("--lights", "lights", default="auto", show_default=True, metavar="auto|N|0",
              help="Split bright compact sources (the sun, studio lights) off the map as lights "
                   "(direction, radiance, solid angle; rendered with shadow rays) and project "
                   "the rest. A light is a group of pixels brighter than 20x the map's mean "
                   "luminance that carries >= 1% of its energy and fits a cap of <= 0.2 sr; "
                   "auto takes every such light (at most 8), N the N most energetic, 0 none. "
                   "Targets that hold only SH (.json, .txt, previews) get the whole map.")
@click.option("--reproducible", is_flag=True,
              help="Leave the timing fields out of the file, so the same map and options give "
                   "byte-identical output (as prt bake --reproducible).")
@click.option("--sanitize", is_flag=True,
              help="Clamp NaN/Inf and negative pixels to 0 (and count them) instead of failing.")
@click.option("--format", "fmt", default=None, metavar="FMT",
              help="npz, json, games202 (light.txt: n² lines 'r g b' in the OpenGL cube-map "
                   "frame), or another tool's: threejs, gltf, filament, unity, babylon (see "
                   "prt export). The -o name decides (.npz, .json, .glb; of the .txt targets "
                   "only light.txt (games202) and sh.txt (filament) decide, any other .txt "
                   "needs --format); --format, if given, must agree with it. A target that "
                   "holds fewer bands gets the first ones, with a warning.")
@click.option("--preview", type=click.Path(dir_okay=False), default=None,
              help="Write what the lighting holds as a lat-long image: the SH reconstruction "
                   "of the map without its lights, the lights drawn as their discs.")
@click.option("--irradiance-preview", type=click.Path(dir_okay=False), default=None,
              help="Write the cosine-convolved irradiance E(n)/π as a lat-long image "
                   "(the radiance of a white diffuse surface facing n).")
@click.option("--residual-preview", type=click.Path(dir_okay=False), default=None,
              help="Write the map with its lights taken out (what the SH part holds, no holes) "
                   "as a lat-long image.")
@click.option("--compare", type=click.Path(dir_okay=False), default=None,
              help="Write a contact sheet: the original beside reconstructions with N = 4, 9 "
                   "and 25 coefficients (2, 3, 5 bands) and --bands (N = 26² at --bands 26, "
                   "the GAMES202 lecture's figure), each labelled with N; the lights split off "
                   "the map drawn as their discs, as --preview.")
@click.option("--preview-width", type=int, default=512, show_default=True,
              help="Width of preview images (height = width/2).")
@click.option("--tonemap", default="aces", show_default=True, metavar="OP",
              help="Tone map for 8-bit previews: aces, reinhard or clamp.")
@click.option("--preview-exposure", default="auto", show_default=True, metavar="auto|EV",
              help="Stops the 8-bit previews and the --compare sheet are shown at (float "
                   "previews hold the radiance). auto: the map's lit part (solid-angle "
                   "weighted) at 18 % grey × 0.6, one EV for every preview of the run "
                   "(printed).")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, env, output, bands, layout, gamma, rotate, exposure, scale, window,
            window_strength, lights, sanitize, fmt, preview, irradiance_preview,
            residual_preview, compare, preview_width, tonemap, preview_exposure, progress,
            reproducible) -> None:
    """Project an environment map onto spherical harmonics (lighting coefficients).

    ENV is an image (.hdr .exr .pfm .tif linear; .png .jpg decoded from sRGB) in lat-long,
    angular-map or cross layout, or a folder of six cube faces. The result holds
    l_i = ∫ L(ω) Y_i(ω) dω (real orthonormal SH with Condon–Shortley phase, +y up, front +z);
    a constant map of radiance 1 gives coeffs[0] = 3.5449.

    With --lights auto (the default) the sun and other bright compact sources are kept as
    lights beside the coefficients, which then hold the rest of the map; the energy that
    leaves the map is exactly what the lights carry (docs/lights.md).

    \b
    Examples:
      prt project sky.hdr -o light.npz                  # 6 bands = 36 coefficients + the sun
      prt project campus_probe.hdr --bands 8 --window hann -o campus.npz
      prt project cubemap/ --gamma 2.2 --format games202 -o light.txt
      prt project sky.exr --rotate y:90 --exposure -2 -o l.npz --compare sheet.png
      prt project studio.hdr --lights 1 -o studio.npz   # only the brightest light
      prt project sky.hdr --lights 0 -o pure_sh.npz     # everything in SH
    """
    import numpy as np

    from .. import envmap, sh
    from ..atomic import check_distinct, check_writable
    from ..envmap.split import parse_light_count
    from ..imageio import DISPLAY_EXTENSIONS, TONEMAPS
    from ..progress import Progress
    from ..render.settings import parse_exposure
    from ..rotation import parse_rotation

    # Validate every parameter and every output path before the (possibly long) read; a bad
    # parameter is reported against the input it was meant for.
    try:
        nb = sh.check_bands(bands)
        lay = envmap.canonical_layout(layout)
        sh.window_factors(nb, window, window_strength)
        envmap.exposure_scale(exposure, scale)
        want = parse_light_count(lights)
        rot = parse_rotation(rotate)
        exporter = _infer_format(output, fmt)
        preview_ev = parse_exposure(preview_exposure)
        if tonemap not in TONEMAPS:
            raise ParameterError(f"--tonemap must be one of {', '.join(TONEMAPS)}, got {tonemap!r}")
        from ..conventions import MAX_MAP_WIDTH

        if preview_width < 8 or preview_width % 2 or preview_width > MAX_MAP_WIDTH:
            raise ParameterError("{preview_width} must be an even number from 8 to {hi}, got "
                                 "{got}", hi=MAX_MAP_WIDTH, got=preview_width)
    except ParameterError as exc:
        if exc.path is None:          # keep the template: the flags are named when it is shown
            exc.path = str(env)
            exc.args = (str(exc),)
        raise
    for path in (output, preview, irradiance_preview, residual_preview, compare):
        if path is not None:
            output_folder(ctx, path)
    check_writable(output)
    for path, opt in ((preview, "--preview"), (irradiance_preview, "--irradiance-preview"),
                      (residual_preview, "--residual-preview"), (compare, "--compare")):
        _check_image_output(path, opt)
    # No output may replace the map (or a face of it) or another output.
    check_distinct(outputs=[output, preview, irradiance_preview, residual_preview, compare],
                   inputs=envmap.input_files(env))

    images = [p for p in (preview, irradiance_preview, residual_preview, compare) if p]
    bar = Progress(2 + len(images), desc="project", enabled=progress_enabled(ctx, progress))
    with bar:
        result = envmap.project_file(env, nb, layout=lay, gamma=gamma, rotation=rot,
                                     exposure=exposure, scale=scale, window=window,
                                     window_strength=window_strength, sanitize=sanitize,
                                     lights=want)
        bar.update(1)
        report, shown_ev = _write_outputs(ctx, result, env, output, exporter, nb, preview,
                                          irradiance_preview, residual_preview, compare,
                                          preview_width, tonemap, preview_ev, exposure, scale,
                                          rot, rotate, window, window_strength, reproducible,
                                          bar)
    em = result.env
    whole = result.whole()
    name = os.path.basename(os.path.normpath(env))
    say(ctx, f"{name}: {em.describe()} -> {nb} bands ({nb * nb} coefficients), "
             f"window {window}, {exporter.name} in {result.timings['read'] + result.timings['project']:.2f} s")
    dc = whole[0] / np.sqrt(4.0 * np.pi)
    say(ctx, f"mean radiance (r g b): {dc[0]:.6g} {dc[1]:.6g} {dc[2]:.6g}")
    _report_lights(ctx, want, result)
    say(ctx, f"minimum over the sphere: radiance {result.min_radiance.min():.6g}, "
             f"irradiance {result.min_irradiance.min():.6g}")
    warn_map_read(ctx, env, em, gamma)
    advice = ("try --window hann" if window == "none"
              else "try a larger --window-strength")
    # A radiance that rings below zero somewhere is what SH do to any real map with an edge
    # (the minimum is printed above); only a negative irradiance shades a surface wrongly.
    if result.min_irradiance.min() < 0:
        warn(ctx, f"the irradiance is negative somewhere (min {result.min_irradiance.min():.4g});"
                  f" {advice}")
    for note in report.notes:
        warn(ctx, note)
    if shown_ev is not None and any(Path(p).suffix.lower() in DISPLAY_EXTENSIONS
                                    for p in images):
        say(ctx, shown_ev.describe("the map", "--preview-exposure", "previews' exposure"))
    outs = [output] + images
    say(ctx, "wrote " + ", ".join(outs))


def _write_outputs(ctx, result, env, output, exporter, nb, preview, irradiance_preview,
                   residual_preview, compare, preview_width, tonemap, preview_ev, exposure,
                   scale, rot, rotate, window, window_strength, reproducible, bar):
    """Write the previews, then the lighting file; returns (the export's report, the
    :class:`~prt_cli.render.exposure.Exposure` the 8-bit previews were shown at when it was
    chosen automatically, else None)."""
    import numpy as np

    from .. import envmap, sh
    from ..formats import Lighting, registry
    from ..imageio import DISPLAY_EXTENSIONS, write_image
    from ..render.background import discs_latlong
    from ..render.exposure import is_auto, latlong_exposure

    coeffs, meta, em = result.coeffs, dict(result.meta), result.env
    # Recorded relative to the lighting file's folder too, so that a moved project still finds
    # its map (the background prt render and prt view show).
    meta["source_relative"] = os.path.relpath(os.path.abspath(env),
                                              os.path.dirname(os.path.abspath(output)))
    # Previews and the contact sheet show the whole map: the SH part plus the lights' own SH.
    whole = result.whole()
    if reproducible:
        meta = {k: v for k, v in meta.items() if not k.startswith("time_")}

    # Images first (they are optional extras); the lighting file last, so a failure in
    # between never leaves a new lighting file beside missing previews.
    w, h = preview_width, preview_width // 2
    original = None
    chosen = None
    ev = 0.0
    images = [p for p in (preview, irradiance_preview, residual_preview, compare) if p]
    if images:
        original = _shown_latlong(em, w, h, exposure, scale, rot, rotate)
        if is_auto(preview_ev):
            chosen = latlong_exposure(original, tonemap=tonemap)
            ev = chosen.ev
        else:
            ev = preview_ev

    def show(path, img):
        shown = Path(path).suffix.lower() in DISPLAY_EXTENSIONS
        write_image(path, img, tonemap=tonemap, exposure=ev if shown else 0.0)
        bar.update(1)

    # The SH of the map without its lights, and the lights as their discs: what the lighting
    # holds, without the ringing a sun's own SH would spread over the whole sphere.
    discs = discs_latlong(result.lights, w, h) if images else None
    if preview:
        show(preview, envmap.reconstruct_latlong(coeffs, w, h) + discs)
    if irradiance_preview:
        show(irradiance_preview, envmap.reconstruct_latlong(sh.irradiance_coeffs(whole) / np.pi,
                                                            w, h))
    if residual_preview:
        # the map without its lights, lowered in place for the preview (no copy of the map)
        with (contextlib.nullcontext(em) if result.split is None
              else result.split.applied()) as rest:
            show(residual_preview, _shown_latlong(rest, w, h, exposure, scale, rot, rotate))
    if compare:
        # the window is recomputed for each band count shown
        show(compare, envmap.contact_sheet(original, result.unwindowed,
                                           envmap.compare_band_counts(nb),
                                           window=window, strength=window_strength,
                                           extra=discs))

    options = {}
    if "specular" in exporter.options:
        # a glTF environment: EXT_lights_image_based needs the map's prefiltered cube (of the
        # whole map, like the SH such a target receives: the lights are folded into both)
        from ..export import prefiltered_specular

        options["specular"] = prefiltered_specular(em, GLTF_SPECULAR_SIZE, GLTF_SPECULAR_LEVELS)
    report = registry.export(exporter, output,
                             lighting=Lighting(coeffs, meta, lights=result.lights), **options)
    bar.update(1)
    return report, chosen


def _report_lights(ctx, want, result) -> None:
    """One line per light split off the map, and a warning when fewer were found than asked."""
    import numpy as np

    if want == 0:
        return
    lights, split = result.lights, result.split
    k = len(lights)
    rule = "auto" if want == "auto" else f"up to {want}"
    taken = sum(s.share for s in split.sources)
    say(ctx, f"lights ({rule}): {k} split off the map, {taken:.1%} of its energy"
        if k else f"lights ({rule}): none (no compact bright source)")
    azel = lights.azimuth_elevation()
    radius = np.degrees(lights.half_angle)
    for i, src in enumerate(split.sources):
        size = f"radius {radius[i]:.3g}°" + ("" if src.resolved else " (unresolved: smaller "
                                                                       "than its pixels)")
        say(ctx, f"  light {i + 1}: azimuth {azel[i, 0]:.4g}°, elevation {azel[i, 1]:.4g}°, "
                 f"{size}, {src.share:.1%} of the energy")
    if want != "auto" and split.found < want:
        warn(ctx, f"--lights {want}: the map has only {split.found} compact bright "
                  f"source{'s' if split.found != 1 else ''}; split off {k}")


def _shown_latlong(em, w, h, exposure, scale, rot, rotate):
    """A map as the lat-long image the previews show: scaled and rotated like the lighting,
    in float64 and clipped (a bright pixel × the factor may pass float32's range even when
    the lighting, an integral, does not)."""
    import numpy as np

    from .. import envmap

    with np.errstate(over="ignore"):
        img = envmap.envmap_to_latlong(em, w, h) * envmap.exposure_scale(exposure, scale)
    img = np.clip(img, 0.0, envmap.FLOAT32_MAX).astype(np.float32)
    return _rotate_latlong(img, rot) if rotate else img


def _rotate_latlong(img, rot):
    """Resample a lat-long image (H, W, 3) so that it shows the lighting L'(ω) = L(R⁻¹ω)."""
    import numpy as np

    from .. import envmap

    h, w = img.shape[:2]
    dirs = envmap.latlong_directions(w, h).reshape(-1, 3) @ rot  # rows: (R⁻¹ω)ᵀ = ωᵀ R
    tmp = envmap.EnvMap("latlong", "", image=np.ascontiguousarray(img, dtype=np.float32))
    return tmp.lookup(dirs).reshape(h, w, 3)
