"""Options shared by several subcommands (rasterio-style decorators) and small CLI helpers.

Used by: ``output_opt`` (project, bake, render, sky), ``bands_opt`` (project, bake),
``rotate_opt`` (project, render), ``progress_opt`` (bake, render), ``threads_opt``
(bake, render).
"""

from __future__ import annotations

import importlib

import click

from ..conventions import MAX_BANDS, MAX_SEED

#: API parameter → the flag that sets it. The Python API raises errors naming its parameters
#: (:mod:`prt_cli.errors`); the command layer shows the same errors with these flags, so an
#: error always names what the user can change where they are.
PARAM_FLAGS = {
    # SH and lighting
    "n_bands": "--bands", "layout": "--layout", "gamma": "--gamma", "sanitize": "--sanitize",
    "exposure": "--exposure", "scale": "--scale", "window": "--window",
    "window_strength": "--window-strength", "rotation": "--rotate", "tonemap": "--tonemap",
    "preview_width": "--preview-width", "lights": "--lights",
    "fmt": "--format",
    # bake
    "mode": "--mode", "samples": "--samples", "bounces": "--bounces", "seed": "--seed",
    "sampler": "--sampler", "threads": "--threads", "albedo": "--albedo",
    "texture": "--texture", "two_sided": "--two-sided", "storage": "--storage",
    "compress": "--compress", "texels": "--texels", "uv": "--uv",
    "light_bands": "--light-bands",
    "scheduler": "--scheduler", "workers": "--workers", "scheduler_timeout": "--scheduler-timeout",
    # render
    "origin": "--camera-origin", "target": "--camera-target", "up": "--camera-up",
    "fov": "--fov", "background": "--background", "env": "--env", "width": "--width",
    "height": "--height", "spp": "--spp", "frames": "--frames", "gif": "--gif",
    "sheet": "--sheet", "spin_axis": "--spin-axis", "light_samples": "--light-samples",
    "specular": "--specular", "exponent": "--exponent",
    # view
    "port": "--port",
    # sky
    "sun_elevation": "--sun-elevation", "sun_azimuth": "--sun-azimuth",
    "turbidity": "--turbidity", "ground_albedo": "--ground-albedo", "sun_scale": "--sun-scale",
}

#: Per-subcommand exceptions to :data:`PARAM_FLAGS`. Every subcommand spells the same thing
#: the same way (an input map's --layout and --gamma, a target's --format); these are the
#: parameters whose API name means something else there.
COMMAND_PARAM_FLAGS = {
    "prefilter": {"size": "--size", "levels": "--levels", "roughness": "--roughness"},
    "export": {"light": "--light", "bands": "--bands", "equirect": "--equirect",
               "size": "--specular-size", "levels": "--specular-levels"},
}


class AliasedOption(click.Option):
    """A click option that also answers to old spellings (``hidden_aliases``) without showing
    them in ``--help``: a renamed flag keeps working in scripts and Makefiles while the help
    teaches the one spelling every subcommand shares."""

    def __init__(self, *args, hidden_aliases=(), **kwargs):
        self.hidden_aliases = tuple(hidden_aliases)
        super().__init__(*args, **kwargs)

    def get_help_record(self, ctx):
        shown, self.opts = self.opts, [o for o in self.opts if o not in self.hidden_aliases]
        try:
            return super().get_help_record(ctx)
        finally:
            self.opts = shown


def layout_opt(help_text: str):
    """``--layout`` of an input map (old spellings --env-layout, --layout-in kept hidden)."""
    return click.option("--layout", "--env-layout", "--layout-in", "layout", default="auto",
                        show_default=True, metavar="LAYOUT", cls=AliasedOption,
                        hidden_aliases=("--env-layout", "--layout-in"), help=help_text)


def gamma_opt(help_text: str):
    """``--gamma`` of an 8-bit input map (old spelling --env-gamma kept hidden)."""
    return click.option("--gamma", "--env-gamma", "gamma", type=float, default=None,
                        cls=AliasedOption, hidden_aliases=("--env-gamma",), help=help_text)


def flag_names(command: str | None) -> dict:
    """The parameter → flag table of one subcommand (``None``: the shared table)."""
    return {**PARAM_FLAGS, **COMMAND_PARAM_FLAGS.get(command or "", {})}

class LazyChoice(click.Choice):
    """``click.Choice`` whose choices are a tuple in another module (``"prt_cli.imageio:TONEMAPS"``)
    or what a function returns, fetched only when an option is parsed or its help shown, so that
    defining a command loads neither numpy nor the module that owns the names (``prt --version``
    stays fast)."""

    def __init__(self, source, case_sensitive: bool = True):
        self._source = source
        self._choices = None
        self.case_sensitive = case_sensitive

    @property
    def choices(self):
        if self._choices is None:
            if callable(self._source):
                self._choices = tuple(self._source())
            else:
                module, name = self._source.split(":")
                self._choices = tuple(getattr(importlib.import_module(module), name))
        return self._choices

    @choices.setter
    def choices(self, value):
        self._choices = tuple(value)


def _non_empty_path(ctx, param, value):
    """An empty ``-o ''`` (an unset Make variable) names no file: refuse it while parsing."""
    if value is not None and str(value).strip() == "":
        raise click.BadParameter("the output path is empty")
    return value


def output_folder(ctx: click.Context, path) -> None:
    """Create the folder(s) an output file goes into (``-o out/renders/a.png``), as ``mkdir -p``
    would, once the options are known to be good; a run that then fails removes the folders
    it created again when they are still empty, so nothing is left behind."""
    import os
    from pathlib import Path

    from ..errors import OutputError

    folder = Path(path).parent
    missing = []
    probe = folder
    while str(probe) not in ("", ".") and not os.path.lexists(probe):
        missing.append(probe)
        probe = probe.parent
    if not missing:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError("cannot create its folder {folder}: {why}", str(path),
                          folder=repr(str(folder)), why=exc.strerror or str(exc)) from None

    def tidy() -> None:
        for made in missing:                 # deepest first
            try:
                made.rmdir()
            except OSError:
                return                       # it holds the output (or something else)

    ctx.call_on_close(tidy)


output_opt = click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                          callback=_non_empty_path,
                          help="Output file (written atomically: temp file + rename).")


def bands_opt(default: int):
    return click.option("--bands", type=int, default=default, show_default=True,
                        help=f"SH bands n (n² coefficients), 1 to {MAX_BANDS}.")


rotate_opt = click.option(
    "--rotate", default=None, metavar="ROT",
    help="Rotate the lighting: 'RX,RY,RZ' Euler degrees (x, then y, then z), 'y:90', "
         "'axis:X,Y,Z,DEG' or 'quat:W,X,Y,Z'. +90 about +y carries light from +z to +x.")

progress_opt = click.option("--progress/--no-progress", default=None,
                            help="Force the progress bar on or off (default: only on a TTY).")



def seed_opt(help_text: str, default: int = 0):
    return click.option("--seed", type=click.IntRange(0, MAX_SEED), default=default,
                        show_default=True, help=help_text)


threads_opt = click.option("--threads", type=int, default=None,
                           help="Worker threads for ray casting (default: all cores).")


def is_quiet(ctx: click.Context) -> bool:
    return bool(ctx.find_root().obj and ctx.find_root().obj.get("quiet"))


def say(ctx: click.Context, message: str) -> None:
    """Print a result line on stdout unless ``-q``."""
    if not is_quiet(ctx):
        click.echo(message)


def warn(ctx: click.Context, message: str) -> None:
    """Print a warning on stderr unless ``-q``."""
    if not is_quiet(ctx):
        from ..errors import printable

        click.echo(printable(f"prt: warning: {message}"), err=True)


def warn_map_read(ctx: click.Context, path, env_map, gamma) -> None:
    """The warnings of reading an input map ``env_map`` (an EnvMap) from ``path``, the same
    in every subcommand that reads one: the pixels ``--sanitize`` clamped, and a ``--gamma``
    that a linear float map does not use."""
    fixed = env_map.sanitized
    if fixed["nan_inf"] or fixed["negative"]:
        warn(ctx, f"{path}: clamped {fixed['nan_inf']} NaN/Inf and {fixed['negative']} "
                  "negative pixel(s) to 0")
    if gamma is not None and "gamma" not in env_map.encoding:
        warn(ctx, "--gamma only applies to 8/16-bit images; this map is linear float, "
                  "read as stored")


def progress_enabled(ctx: click.Context, flag: bool | None) -> bool | None:
    """None → auto (TTY); -q always silences the bar."""
    if is_quiet(ctx):
        return False
    return flag


def _set_quiet(ctx: click.Context, _param, value: bool) -> bool:
    if value:
        root = ctx.find_root()
        root.ensure_object(dict)
        root.obj["quiet"] = True
    return value


#: ``-q/--quiet`` accepted after the subcommand name too (``prt bake -q …``).
quiet_opt = click.option("-q", "--quiet", is_flag=True, expose_value=False, is_eager=True,
                         callback=_set_quiet, help="Print nothing but errors.")
