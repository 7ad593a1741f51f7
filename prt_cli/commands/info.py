"""``prt info FILE``: print any prt file's metadata, array shapes, transport kind and lights."""

from __future__ import annotations

import click

from .options import is_quiet, quiet_opt


@click.command("info")
@click.argument("file", type=click.Path(dir_okay=False))
@quiet_opt
@click.pass_context
def command(ctx: click.Context, file: str) -> None:
    """Describe a prt file: metadata, array shapes, transport kind and lights.

    Reads lighting and transport .npz files (sidecar versions 1 and 2), prt's JSON
    lighting and the GAMES202 light.txt / transport.txt exports, and checks them as
    prt reads them. A lighting file's lights are listed with their direction (also as
    azimuth from +z towards +x and elevation above the horizon), radiance, solid angle
    and angular radius; a lighting's recorded map (source, source_relative) and a
    transport's recorded texture are listed with the rest. An environment map given
    instead is not a prt file: prt info says so, with the prt project command that makes
    its lighting. With -q it prints nothing and only checks the file (exit 0 = a valid
    prt file, 2 = not one), e.g. in a Makefile.

    \b
    Examples:
      prt info light.npz
      prt info bunny.prt.npz
      prt -q info light.npz && echo valid
    """
    from ..errors import FormatError
    from ..formats import describe

    kind, rows = describe(file)
    if not is_quiet(ctx):
        width = max((len(k) for k, _ in rows), default=0)
        for key, value in rows:
            click.echo(f"{key:<{width}}  {value}")
    if kind == "npz":
        # Listed (that helps), but `prt -q info F && …` must not call it valid.
        raise FormatError("not a prt file (no prt 'format' entry)"
                          + ("" if is_quiet(ctx) or not rows else "; its arrays are listed above")
                          + ("" if rows else "; the archive holds no arrays"), file)
