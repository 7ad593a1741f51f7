"""The viewer site: a folder of static files (the page, its scripts and shaders) and the data file.

The page's files are package data (``prt_cli/viewer/static/``) copied as they are; nothing is
fetched from elsewhere when the page runs. Writing is all-or-nothing:

- a folder that does not exist yet is built as a hidden temporary folder beside it and renamed
  into place at the end;
- an existing folder (empty, holding only an earlier viewer's files, or anything with
  ``force``) receives every file as a temporary beside its target, and all are renamed into
  place together (:class:`~prt_cli.atomic.StagedFiles`); files that are not the viewer's are
  left as they were.

An interrupted or failed write leaves the folder as it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from importlib import resources
from pathlib import Path

from ..atomic import StagedFiles, check_targets
from ..errors import OutputError
from .data import DATA_NAME, ViewData, write_data

#: The page's static files, in the package's ``static`` folder and in every site.
STATIC_FILES = (
    "index.html", "viewer.css",
    "main.js", "data.js", "shrotation.js", "shgrid.js", "camera.js", "renderer.js", "ui.js",
    "glutil.js", "glossy.js", "timing.js", "shadows.js", "geometry.js", "atlas.glsl",
    "common.glsl", "radiance.vert", "radiance.frag", "surface.vert", "surface.frag",
    "background.vert", "background.frag", "shadow.vert", "shadow.frag", "planar.glsl",
    "pass.vert", "transfer.frag", "sh.glsl", "transfer_vertex.glsl",
)
#: Every file a site holds.
SITE_FILES = STATIC_FILES + (DATA_NAME,)


def static_text(name: str) -> bytes:
    """The bytes of one of the page's static files (package data)."""
    return resources.files(__package__).joinpath("static", name).read_bytes()


def check_output_folder(folder, force: bool = False) -> Path:
    """Refuse an output folder that cannot receive a site (OutputError naming it).

    Allowed: a folder that does not exist yet (its parent must), an empty folder, one holding
    only the files a site has (an earlier ``prt view``), or — with ``force`` — any folder.
    """
    p = Path(folder)
    if str(folder).strip() == "":
        raise OutputError("the output folder is empty")
    if p.exists() and not p.is_dir():
        raise OutputError("exists and is not a folder; the viewer is written as a folder", folder)
    if not p.exists():
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"cannot create the folder: {str(parent)!r} does not exist", folder)
        if not os.access(parent, os.W_OK):
            raise OutputError("cannot create the folder: permission denied", folder)
        return p
    if not os.access(p, os.W_OK):
        raise OutputError("cannot write into the folder: permission denied", folder)
    foreign = sorted(e.name for e in os.scandir(p) if e.name not in SITE_FILES)
    if foreign and not force:
        shown = ", ".join(foreign[:3]) + (", …" if len(foreign) > 3 else "")
        raise OutputError(f"folder holds {len(foreign)} file(s) that are not the viewer's "
                          f"({shown}); choose an empty or new folder, or pass --force to write "
                          "the viewer into it anyway", folder)
    # every file of the site, before any work: a folder where one goes is refused now, not
    # after the first renames (the write checks them again before renaming)
    check_targets([p / name for name in SITE_FILES])
    return p


def _write_files(folder: Path, data: ViewData, name_of) -> int:
    """Write the site's files; ``name_of(target)`` gives the path to write each one to."""
    for name in STATIC_FILES:
        Path(name_of(folder / name)).write_bytes(static_text(name))
    return write_data(name_of(folder / DATA_NAME), data)


def write_site(folder, data: ViewData, force: bool = False) -> int:
    """Write the viewer site into ``folder`` (see the module docstring). Returns the size of
    the data file in bytes. OutputError when the folder is refused or a write fails."""
    p = check_output_folder(folder, force)
    try:
        if p.exists():
            with StagedFiles() as staged:
                return _write_files(p, data, staged.temp)
        parent = p.parent if str(p.parent) else Path(".")
        tmp = parent / f".{p.name}.{os.urandom(4).hex()}.tmp"
        try:
            tmp.mkdir()
            size = _write_files(tmp, data, lambda target: target)
            os.rename(tmp, p)
            return size
        except BaseException:
            with contextlib.suppress(OSError):
                shutil.rmtree(tmp)
            raise
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", folder) from None
