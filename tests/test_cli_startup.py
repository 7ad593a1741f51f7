"""The command line starts quickly: --version and --help load no numpy and no subcommand, and
what they print is what click would print with every command loaded."""

from __future__ import annotations

import importlib
import subprocess
import sys

import click

from prt_cli.cli import COMMANDS, PrtGroup, cli


def test_each_command_summary_is_the_first_line_of_its_help():
    for name, (module, summary) in COMMANDS.items():
        command = importlib.import_module(module).command
        assert command.name == name
        assert command.help.splitlines()[0] == summary


def test_group_help_equals_clicks_own_rendering_with_every_command_loaded():
    fast = cli.get_help(click.Context(cli, info_name="prt"))
    for name in COMMANDS:
        cli.get_command(click.Context(cli), name)
    ctx = click.Context(cli, info_name="prt")
    formatter = ctx.make_formatter()
    click.Group.format_help(cli, ctx, formatter)       # click's format_commands, loaded commands
    assert isinstance(cli, PrtGroup) and fast == formatter.getvalue().rstrip("\n")


def test_version_and_help_import_neither_numpy_nor_a_command():
    code = ("import sys; from prt_cli.cli import main; sys.argv = ['prt', {arg!r}]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "bad = [m for m in sys.modules if m == 'numpy' or m.startswith('prt_cli.commands.')"
            " and m != 'prt_cli.commands.options']\n"
            "print(','.join(bad), file=sys.stderr)")
    for arg in ("--version", "--help"):
        res = subprocess.run([sys.executable, "-c", code.format(arg=arg)], capture_output=True,
                             text=True)
        assert res.returncode == 0 and res.stdout, res.stderr
        assert res.stderr.strip() == "", f"prt {arg} imported {res.stderr.strip()}"


def test_the_front_door_is_cheap_to_import_and_lists_what_users_call():
    code = ("import sys, prt_cli; assert 'numpy' not in sys.modules, 'numpy loaded'; "
            "import pydoc; text = pydoc.render_doc(prt_cli, renderer=pydoc.plaintext); "
            "print(text)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for name in ("load_envmap", "project_file", "load_mesh", "bake", "Renderer",
                 "render_image", "load_lighting", "save_transport", "export_mesh"):
        assert any(f"\n    {name}{sep}" in res.stdout for sep in ("(", " = ")) or \
            f"class {name}(" in res.stdout, name


def test_version_is_the_package_version():
    from importlib.metadata import version

    import prt_cli

    assert prt_cli.__version__ == version("prt-cli")
