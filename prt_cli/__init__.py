"""prt: Precomputed Radiance Transfer under environment lighting.

The Python API behind the ``prt`` command line. The front door — the handful of functions
most programs need — is importable from here; each is documented where it lives:

    import prt_cli as prt

    proj = prt.project_file("sky.hdr", n_bands=6)          # env map → SH lighting (+ lights)
    mesh = prt.load_mesh("bunny.obj")                      # the file's own vertex rows
    baked = prt.bake(mesh, "shadowed", n_bands=6, samples=512, seed=1)
    prt.save_transport("bunny.prt.npz", baked.transport, baked.meta, arrays=baked.arrays)
    image = prt.render_image(mesh, baked.transport, proj, None, 640, 480).image  # SH + sun

=================  ==========================================================================
load_envmap        read an environment map in any layout (``prt_cli.envmap``)
project_file       read, validate and project a map: the whole of ``prt project``
project_envmap     SH coefficients of a loaded map, l_i = ∫ L Y_i dω (n², 3)
load_mesh          a mesh whose rows are the file's vertices (``prt_cli.meshio``)
bake               per-vertex transport: unshadowed, shadowed, interreflected (``transport``)
Renderer, look_at  offline PRT images of a mesh under any number of lightings (``render``)
render_image       one image in one call (``prt_cli.render.render``)
load_lighting …    the versioned .npz sidecars: load/save lighting and transport (``formats``)
export_lighting    lighting to engine formats (three.js, glTF, Filament, Unity, …)
export_mesh        a mesh with its transport and baked colours (GLB, PLY)
parse_rotation …   rotations and the exact rotation of SH coefficients (``rotation``)
=================  ==========================================================================

Conventions (frames, SH basis, units, layouts) are in ``docs/conventions.md``. Importing
``prt_cli`` is cheap: each name loads its module (and numpy) on first use.
"""

from __future__ import annotations

import importlib

__version__ = "0.2.0"

#: Front-door name → the module that defines it (and the name there, when it differs).
_FRONT_DOOR = {
    "load_envmap": ("prt_cli.envmap", "load_envmap"),
    "project_file": ("prt_cli.envmap", "project_file"),
    "project_envmap": ("prt_cli.envmap", "project_envmap"),
    "load_mesh": ("prt_cli.meshio", "load_mesh"),
    "bake": ("prt_cli.transport", "bake"),
    "Renderer": ("prt_cli.render", "Renderer"),
    "look_at": ("prt_cli.render", "look_at"),
    "render_image": ("prt_cli.render", "render"),
    "load_lighting": ("prt_cli.formats", "load_lighting"),
    "save_lighting": ("prt_cli.formats", "save_lighting"),
    "load_transport": ("prt_cli.formats", "load_transport"),
    "save_transport": ("prt_cli.formats", "save_transport"),
    "export_lighting": ("prt_cli.export", "export_lighting"),
    "export_mesh": ("prt_cli.export", "export_mesh"),
    "parse_rotation": ("prt_cli.rotation", "parse_rotation"),
    "rotate_coeffs": ("prt_cli.rotation", "rotate_coeffs"),
}

__all__ = ["__version__", *_FRONT_DOOR]


def __getattr__(name: str):
    if name in _FRONT_DOOR:
        module, attr = _FRONT_DOOR[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value          # resolved once
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_FRONT_DOOR))
