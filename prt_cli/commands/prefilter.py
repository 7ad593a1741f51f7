"""``prt prefilter ENV -o DIR``: GGX-prefiltered mip levels of an environment map and the
split-sum BRDF table (Karis 2013), in the layouts prt reads."""

from __future__ import annotations

import os
from pathlib import Path

import click

from ..errors import OutputError, ParameterError
from .options import (_non_empty_path, gamma_opt, layout_opt, progress_enabled, progress_opt,
                      quiet_opt, rotate_opt, say, warn, warn_map_read)


@click.command("prefilter")
@click.argument("env", type=click.Path(), metavar="ENV")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              callback=_non_empty_path,
              help="Output folder (created if missing; its files are renamed into place "
                   "together once all are written; -o . for the current folder).")
@click.option("--size", type=int, default=256, show_default=True,
              help="Face size of level 0 (lat-long: its height), a power of two.")
@click.option("--levels", type=int, default=None,
              help="Number of levels, each half the size of the one before (default: down "
                   "to 1x1). Level k of N has roughness k/(N-1).")
@click.option("--roughness", default=None, metavar="R0,R1,…",
              help="Roughness of each level instead (0 … 1; GGX alpha = roughness²).")
@click.option("--output-layout", "out_layout", default="faces", show_default=True,
              metavar="LAYOUT",
              help="Layout of the levels: faces (each level a folder mipK/ of posx … negz, the "
                   "OpenGL faces of three.js, Babylon and glTF) or latlong (mipK.exr, 2:1).")
@click.option("--format", "ext", default="exr", show_default=True, metavar="EXT",
              help="exr or hdr.")
@layout_opt("Layout of ENV (as prt project --layout; --layout-in is its old name).")
@gamma_opt("Decode an 8-bit ENV with this power law instead of sRGB.")
@click.option("--sanitize", is_flag=True,
              help="Clamp NaN/Inf and negative pixels of ENV to 0 (and count them) instead of "
                   "failing.")
@rotate_opt
@click.option("--lut/--no-lut", default=True, show_default=True,
              help="Also write the split-sum BRDF table brdf_lut.EXT (R = scale, G = bias).")
@click.option("--lut-size", type=int, default=128, show_default=True,
              help="Side of the BRDF table.")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, env, output, size, levels, roughness, out_layout, ext, layout, gamma, sanitize,
            rotate, lut, lut_size, progress) -> None:
    """Prefilter an environment map with GGX for glossy real-time shading (split sum).

    Level k holds the map convolved with the GGX lobe of roughness r_k (n = v = r, Karis
    2013), summed exactly over the map's pixels near the lobe and over a mip for its tail
    (within 1 % relative RMSE of brute force at every level; docs/accuracy.md). The
    levels are written in prt's layouts, so `prt project` reads any of them back, with
    prefilter.json describing them.

    \b
    Examples:
      prt prefilter sky.hdr -o sky_ibl/                 # 256² cube, 9 levels + brdf_lut.exr
      prt prefilter sky.hdr -o ibl/ --size 128 --levels 6 --format hdr
      prt prefilter sky.hdr -o ibl/ --output-layout latlong --no-lut
    """
    from .. import envmap, prefilter
    from ..atomic import check_targets
    from ..progress import Progress
    from ..rotation import parse_rotation

    rough = None
    if roughness is not None:
        try:
            rough = [float(v) for v in roughness.split(",")]
        except ValueError:
            raise ParameterError(f"--roughness must be numbers separated by commas, got "
                                 f"{roughness!r}") from None
        if levels is not None and levels != len(rough):
            raise ParameterError(f"--levels {levels} disagrees with the {len(rough)} "
                                 "--roughness values")
    # names size/levels/roughness (the flags); one roughness per level
    level_roughness = prefilter.check_levels(size, levels, rough)
    from click.core import ParameterSource

    if (layout in prefilter.LAYOUTS and ctx.get_parameter_source("layout")
            == ParameterSource.COMMANDLINE and ctx.get_parameter_source("out_layout")
            != ParameterSource.COMMANDLINE):
        # Before every subcommand spelled an input map's layout --layout, this one named the
        # levels' layout so: an old script's --layout latlong would now be read as ENV's.
        warn(ctx, f"--layout {layout} is the layout of ENV (as in every subcommand); the "
                  f"levels' layout is --output-layout ({out_layout})")
    if out_layout not in prefilter.LAYOUTS:
        raise ParameterError(f"--output-layout must be one of {', '.join(prefilter.LAYOUTS)}, "
                             f"got {out_layout!r}")
    if ext.lower().lstrip(".") not in ("exr", "hdr"):
        raise ParameterError(f"--format must be exr or hdr, got {ext!r}")
    suffix = "." + ext.lower().lstrip(".")
    if not (isinstance(lut_size, int) and 2 <= lut_size <= 1024):
        raise ParameterError(f"--lut-size must be from 2 to 1024, got {lut_size}")
    rot = parse_rotation(rotate)
    out = Path(output)
    # Every file of the output, checked once before any work: a file where a level's folder
    # goes, a folder where a file goes, a name too long, a missing parent folder.
    check_targets(prefilter.output_paths(out, len(level_roughness), out_layout, suffix, lut=lut),
                  root=out)
    # realpath, not resolve(): it never raises, also on a symlink loop among the inputs
    if Path(os.path.realpath(out)) in [Path(os.path.realpath(p)) for p in envmap.input_files(env)]:
        raise OutputError("is the input map; choose another folder", output)

    em = envmap.load_envmap(env, layout=envmap.canonical_layout(layout), gamma=gamma,
                            sanitize=sanitize)
    warn_map_read(ctx, env, em, gamma)
    if rotate:
        em = _rotated(em, rot)
    with Progress(len(level_roughness), desc="prefilter", enabled=progress_enabled(ctx, progress)) as bar:
        fn = prefilter.prefilter_cube if out_layout == "faces" else prefilter.prefilter_latlong
        result = fn(em, size=size, levels=levels, roughness=rough,
                    progress=lambda done, _n: bar.update(1))
    table = prefilter.brdf_lut(lut_size) if lut else None
    written = prefilter.write_prefiltered(out, result, ext=suffix, lut=table, source=str(env))
    say(ctx, f"{Path(env).name}: {em.describe()} -> {len(result.levels)} levels "
             f"({', '.join(f'{lv.size}:{lv.roughness:.3g}' for lv in result.levels)} "
             f"size:roughness), {out_layout}")
    say(ctx, f"wrote {len(written)} files into {output}")


def _rotated(em, rot):
    """The map resampled so that it shows L'(ω) = L(R⁻¹ω) (conventions §4), as a lat-long of
    the same pixel count."""
    import math

    import numpy as np

    from .. import envmap

    h = max(2, int(2 ** round(math.log2(math.sqrt(em.n_pixels / 2.0)))))
    dirs = envmap.latlong_directions(2 * h, h).reshape(-1, 3) @ rot     # rows: (R⁻¹ω)ᵀ
    img = em.lookup(dirs).reshape(h, 2 * h, 3)
    return envmap.EnvMap("latlong", em.path, image=np.ascontiguousarray(img, np.float32))
