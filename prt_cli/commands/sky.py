"""``prt sky``: write an analytic daylight environment map (Preetham sky + sun disc + ground)."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import OutputError, ParameterError
from ..values import parse_triple
from ..conventions import DEFAULT_BANDS
from .options import bands_opt, output_folder, output_opt, quiet_opt, say, warn


def _albedo(text: str) -> tuple:
    vals = parse_triple(text, lo=0.0, hi=1.0, grey=True)
    if vals is None:
        raise ParameterError(f"--ground-albedo must be one value or R,G,B in [0, 1], got {text!r}")
    return vals


@click.command("sky")
@output_opt
@click.option("--width", type=int, default=512, show_default=True,
              help="Lat-long width in pixels (height = width/2), even.")
@click.option("--sun-elevation", type=float, default=35.0, show_default=True,
              help="Sun angle above the horizon, degrees (0 … 90).")
@click.option("--sun-azimuth", type=float, default=40.0, show_default=True,
              help="Sun direction around +y, degrees from +z (the map's centre) towards +x.")
@click.option("--turbidity", type=float, default=3.0, show_default=True,
              help="Haze: 2 very clear, 3 clear, 6 hazy (1.7 … 10).")
@click.option("--ground-albedo", default="0.2", show_default=True, metavar="A|R,G,B",
              help="Albedo of the Lambertian ground lit by this sky (0 = black ground).")
@click.option("--sun-scale", type=float, default=1.0, show_default=True,
              help="Multiply the sun disc's radiance (0 = sky only).")
@click.option("--scale", type=float, default=1.0, show_default=True,
              help="Multiply every pixel (1 = luminance in kcd/m²).")
@click.option("--lighting", "lighting_path", default=None, type=click.Path(dir_okay=False),
              help="Also write a lighting file: the SH of the sky without its sun disc, and the "
                   "sun as an exact light (its direction, radiance and solid angle), as "
                   "`prt project --lights` would estimate them. .npz keeps the light; .json and "
                   ".txt (SH only) get the whole sky.")
@bands_opt(DEFAULT_BANDS)
@click.option("--sun-disc/--no-sun-disc", default=True, show_default=True,
              help="Draw the sun disc into the -o map (--no-sun-disc: the sky and the sunlit "
                   "ground only, to pair with the light of --lighting).")
@quiet_opt
@click.pass_context
def command(ctx, output, width, sun_elevation, sun_azimuth, turbidity, ground_albedo,
            sun_scale, scale, lighting_path, bands, sun_disc) -> None:
    """Write a physically based clear sky with a sun as a lat-long environment map.

    Preetham et al. 1999 sky (Perez luminance distribution, turbidity-dependent colour),
    a sun disc of the true solid angle (6.8e-5 sr) and atmospheric transmittance, and a
    Lambertian ground below the horizon. Values are linear sRGB with luminance in kcd/m²
    (a sunlit white object is ~20: prt render's automatic exposure shows it, or use --scale).
    The map is in prt's frame: top row = +y (zenith), centre = +z. The --lighting file
    records the -o map, which prt render and prt view then show as its background.

    \b
    Examples:
      prt sky -o scenes/sky.exr
      prt sky -o sunset.hdr --width 1024 --sun-elevation 5 --sun-azimuth -60 --turbidity 4
      prt sky -o dome.exr --sun-scale 0 --ground-albedo 0
      prt sky -o sky.exr --lighting sky.light.npz --bands 6   # the sun as an exact light
    """
    from ..imageio import FLOAT_EXTENSIONS, write_image
    from ..sky import SkyParams, make_sky

    if Path(output).suffix.lower() not in FLOAT_EXTENSIONS:
        raise OutputError(f"a sky is high dynamic range: write {' or '.join(FLOAT_EXTENSIONS)}, "
                          f"not {Path(output).suffix or '(no extension)'!r}", output)
    params = SkyParams(sun_elevation, sun_azimuth, turbidity, _albedo(ground_albedo),
                       sun_scale, scale)
    for path in (output, lighting_path):
        if path is not None:
            output_folder(ctx, path)
    exporter = _lighting_target(lighting_path, bands, output)
    img, info = make_sky(width, params, sun_disc=sun_disc)
    lighting = None
    if exporter is not None:
        lighting = _sky_lighting(img if not sun_disc else None, width, params, info, bands,
                                 output, lighting_path)
    write_image(output, img)
    report = None
    if lighting is not None:
        from ..formats import registry

        report = registry.export(exporter, lighting_path, lighting=lighting)
    d = info.sun_direction
    say(ctx, f"sky {img.shape[1]}x{img.shape[0]}, turbidity {turbidity:g}: sun at elevation "
             f"{sun_elevation:g}°, azimuth {sun_azimuth:g}° (direction {d[0]:.3f},{d[1]:.3f},"
             f"{d[2]:.3f})")
    say(ctx, f"zenith {info.zenith_luminance:.3g} kcd/m², sun {info.sun_radiance.max():.3g} "
             f"kcd/m² over {info.sun_solid_angle:.3g} sr; horizontal illuminance: sky "
             f"{info.sky_illuminance:.3g} klx, sun {info.sun_illuminance:.3g} klx")
    if report is not None:
        k = len(lighting.lights)
        say(ctx, f"lighting: {bands} bands of the sky without its sun"
                 + (f" + the sun as a light ({info.sun_solid_angle:.3g} sr)" if k else ""))
        for note in report.notes:
            warn(ctx, note)
    say(ctx, f"wrote {output}" + (f", {lighting_path}" if report is not None else ""))


def _lighting_target(path, bands: int, output):
    """The lighting exporter of --lighting (checked before anything is computed), or None."""
    if path is None:
        return None
    from .. import sh
    from ..atomic import check_distinct, check_writable
    from ..formats import registry

    sh.check_bands(bands)
    exporter = registry.pick("lighting", path)
    check_writable(path)
    check_distinct([output, path], [])
    return exporter


def _sky_lighting(without_sun, width: int, params, info, bands: int, output, lighting_path):
    """The SH of the sky without its sun disc (the ground lit by it) plus the sun as a light.

    ``without_sun`` : the -o map when it was drawn without its disc (--no-sun-disc), else None.
    The lighting records the -o map as its source when that map holds the sun disc (the
    background prt render shows, as a photograph of the sky would); a map without its sun is
    not the whole of this lighting, so then the lighting's own SH and sun disc are shown. The
    map is recorded as it is (``sky_scale`` is already in its pixels: no ``scale`` to apply).
    """
    import os

    import numpy as np

    from ..envmap import EnvMap, project_envmap
    from ..formats import Lighting
    from ..sky import make_sky, sun_light

    record = {"source": "prt sky"}
    if without_sun is None:
        record = {"source": os.path.abspath(output),
                  "source_relative": os.path.relpath(
                      os.path.abspath(output), os.path.dirname(os.path.abspath(lighting_path)))}
        without_sun, _ = make_sky(width, params, sun_disc=False)
    env = EnvMap("latlong", "prt sky", image=without_sun)
    coeffs = project_envmap(env, bands)
    p = params.checked()
    meta = {**record, "generator": "prt sky", "layout": "latlong",
            "source_size": f"{width}x{width // 2}",
            "sky_model": "Preetham 1999 + sun disc", "sun_elevation": p.sun_elevation,
            "sun_azimuth": p.sun_azimuth, "turbidity": p.turbidity,
            "ground_albedo": np.asarray(p.ground_albedo), "sun_scale": p.sun_scale,
            "sky_scale": p.scale, "window": "none", "window_strength": 1.0, "split": "exact"}
    return Lighting(coeffs, meta, lights=sun_light(info, params))
