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


def test_the_render_package_gives_every_public_name_from_the_module_that_holds_it():
    # prt_cli.render imports its modules when a name is first asked for; each name of its
    # __all__ must still come, as before, from the module it was defined in.
    import prt_cli.render as render

    for name in render.__all__:
        value = getattr(render, name)
        home = importlib.import_module(render._HOME[name])
        assert value is getattr(home, name), name
    assert render.pixels is importlib.import_module("prt_cli.render.pixels")
    try:
        render.no_such_name
    except AttributeError:
        pass
    else:
        raise AssertionError("an unknown name resolved")


def test_prt_project_imports_neither_the_renderer_nor_embree(tmp_path):
    # prt project needs the render package's exposure and background helpers only; the
    # renderer and its ray caster were 7.5 ms (python -X importtime) of a command whose whole
    # work on a 2048×1024 map is ~0.1 s beyond reading it (docs/benchmarks.md).
    import numpy as np

    from conftest import modules_imported_by
    from prt_cli.imageio import write_image

    write_image(tmp_path / "m.exr", np.full((32, 64, 3), 0.5, np.float32))
    args = ["project", tmp_path / "m.exr", "-o", tmp_path / "l.npz", "-q"]
    assert modules_imported_by(args, "embreex", "prt_cli.raycast", "prt_cli.render.renderer",
                               "trimesh") == []
