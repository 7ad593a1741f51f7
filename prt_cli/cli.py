"""The ``prt`` command group: parses, calls the Python API, prints. Nothing else lives here.

Every subcommand lives in ``prt_cli/commands/<name>.py`` and is registered below. Failures
become **one line** on stderr and a non-zero exit code, never a traceback:

- a :class:`~prt_cli.errors.PrtError` (bad input, bad option value, unwritable output) and a
  click usage error (unknown option, a value click cannot parse) → ``prt: <file>: <problem>``,
  exit 2;
- an OSError that escaped the checks (a full disk, an I/O error) → ``prt: <file>: <reason>``,
  exit 2: the environment, not prt, is at fault;
- Ctrl-C → exit 130, SIGTERM and SIGHUP → 128 + the signal, with the same clean-up (outputs
  are atomic, so nothing partial is left; a second signal cannot interrupt the clean-up:
  :func:`prt_cli.atomic.install_signal_handlers`);
- anything else is a bug in prt → ``prt: internal error: …``, exit 1.

Every line is passed through :func:`prt_cli.errors.printable`, so a newline or a control
character in a file name is shown escaped and the error stays one line.

``--verbose`` re-raises instead, with the traceback, for bug reports.
"""

from __future__ import annotations

import os
import sys
import warnings

import click

from . import __version__
from .errors import PrtError, printable

#: Exit codes: bad input / usage, an internal error, interrupted (128 + SIGINT).
EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 2, 1, 130


def _error(text: str) -> None:
    """One line on stderr, escaped (:func:`~prt_cli.errors.printable`)."""
    click.echo(printable(text), err=True)


def _interrupted(exc: BaseException) -> int:
    """Say that prt stopped on a signal; the exit code, 128 + the signal."""
    from .atomic import stop_signal

    import signal

    signum = stop_signal(exc)
    what = "" if signum == signal.SIGINT else f" ({signal.Signals(signum).name})"
    _error(f"prt: interrupted{what}; no output was written")
    return 128 + signum


def _verbose(ctx: click.Context | None) -> bool:
    root = ctx.find_root() if ctx is not None else None
    return bool(root and root.obj and root.obj.get("verbose"))


class PrtGroup(click.Group):
    """A group that turns every failure into one line on stderr, and loads each subcommand's
    module only when that subcommand is asked for (:data:`COMMANDS`)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS) + sorted(set(self.commands) - set(COMMANDS))

    def get_command(self, ctx: click.Context, name: str):
        if name not in self.commands and name in COMMANDS:
            import importlib

            self.add_command(importlib.import_module(COMMANDS[name][0]).command, name)
        return self.commands.get(name)

    def format_commands(self, ctx: click.Context, formatter) -> None:
        """The command list of `prt --help`, from :data:`COMMANDS`, laid out as click lays
        out its own (same truncation), without importing the command modules."""
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            # A bare Command with the summary as its help truncates it exactly as the real one.
            cmd = (click.Command(name, help=COMMANDS[name][1]) if name not in self.commands
                   else self.commands[name])
            rows.append((name, cmd.get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx: click.Context):
        try:
            with warnings.catch_warnings():
                # numpy's overflow/invalid warnings would print source lines on stderr; prt
                # checks its results for finiteness and says what went wrong instead.
                if not _verbose(ctx):
                    warnings.simplefilter("ignore", RuntimeWarning)
                return super().invoke(ctx)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise
        except PrtError as exc:
            if _verbose(ctx):
                raise
            from .commands.options import flag_names

            _error(f"prt: {exc.with_path(flag_names(ctx.invoked_subcommand))}")
            ctx.exit(EXIT_USAGE)
        except KeyboardInterrupt as exc:
            ctx.exit(_interrupted(exc))
        except BrokenPipeError:
            # `prt info x | head`: the reader left; stop quietly, as Unix tools do.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            ctx.exit(0)
        except MemoryError:
            _error("prt: out of memory; try fewer samples, bands or pixels")
            ctx.exit(EXIT_USAGE)
        except OSError as exc:   # the disk is full, a device failed: the environment's fault
            if _verbose(ctx):
                raise
            reason = exc.strerror or str(exc)
            _error(f"prt: {exc.filename}: {reason}" if exc.filename else f"prt: {reason}")
            ctx.exit(EXIT_USAGE)
        except Exception as exc:  # a bug: still one line, with a way to see the traceback
            if _verbose(ctx):
                raise
            _error(f"prt: internal error: {type(exc).__name__}: {exc} "
                   "(run with --verbose for the traceback and please report it)")
            ctx.exit(EXIT_INTERNAL)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.UsageError as exc:
            # One line instead of click's "Usage: … / Try … / Error: …" block.
            cmd = exc.ctx.command_path if exc.ctx is not None else "prt"
            _error(f"prt: {exc.format_message()} (see '{cmd} --help')")
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            _error(f"prt: {exc.format_message()}")
            sys.exit(exc.exit_code)
        except click.Abort as exc:
            # click turns a KeyboardInterrupt outside a command (while parsing) into Abort.
            cause = exc.__context__
            sys.exit(_interrupted(cause) if isinstance(cause, KeyboardInterrupt)
                     else EXIT_INTERRUPTED)
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=PrtGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="prt")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing but errors.")
@click.option("-v", "--verbose", is_flag=True, help="Show tracebacks on errors (for bug reports).")
@click.pass_context
def cli(ctx: click.Context, quiet: bool, verbose: bool) -> None:
    """Precomputed Radiance Transfer under environment lighting.

    \b
    prt project ENV -o light.npz        environment map -> SH lighting
    prt bake MESH -o mesh.prt.npz       mesh -> per-vertex SH transport
    prt render MESH --transport T --light L -o out.png
    prt view MESH -t T -l L -o site/    a real-time WebGL2 viewer (--serve to open it)
    prt sky -o sky.exr                  an analytic sky with a sun (for demos)
    prt info FILE                       describe any prt file
    prt export light.npz --to threejs -o probe.json     three.js, glTF, Filament, Unity, …
    prt prefilter sky.hdr -o ibl/       GGX mip levels + the split-sum BRDF table

    Errors are one line on stderr with exit code 2; see README.md for the conventions.
    """
    ctx.ensure_object(dict)
    ctx.obj["quiet"] = ctx.obj.get("quiet", False) or quiet
    ctx.obj["verbose"] = verbose


#: Subcommands, in the order `prt --help` lists them: the module that defines each and the
#: first line of its help (tests/test_cli_startup.py checks that the two agree). A module is
#: imported only when its command runs — and its heavy dependencies only inside the command —
#: so `prt --version` and `prt --help` load neither numpy nor Embree, nor the commands.
COMMANDS = {
    "project": ("prt_cli.commands.project",
                "Project an environment map onto spherical harmonics (lighting coefficients)."),
    "bake": ("prt_cli.commands.bake",
             "Bake SH transport of MESH (OBJ, PLY, GLB/glTF, STL, OFF) per vertex or per texel."),
    "render": ("prt_cli.commands.render",
               "Render a mesh lit by SH lighting through its baked transport (PRT)."),
    "view": ("prt_cli.commands.view",
             "Write a real-time WebGL2 viewer of a mesh's PRT: orbit, rotate the light, switch "
             "transports."),
    "info": ("prt_cli.commands.info",
             "Describe a prt file: metadata, array shapes, transport kind and lights."),
    "sky": ("prt_cli.commands.sky",
            "Write a physically based clear sky with a sun as a lat-long environment map."),
    "export": ("prt_cli.commands.export",
               "Export a lighting, or a mesh with its transport, to another tool's format."),
    "prefilter": ("prt_cli.commands.prefilter",
                  "Prefilter an environment map with GGX for glossy real-time shading (split "
                  "sum)."),
}


def main() -> None:
    """Console-script entry point: SIGTERM/SIGHUP handled like Ctrl-C, then the command."""
    from .atomic import install_signal_handlers

    install_signal_handlers()
    # Names that are not UTF-8 travel as surrogate escapes; print them back as their bytes
    # (stdout) instead of failing to encode them.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="surrogateescape")
        except (AttributeError, ValueError):
            pass
    cli(prog_name="prt")


if __name__ == "__main__":  # pragma: no cover
    main()
