"""Input paths, checked once before any reader opens them (outputs: :mod:`prt_cli.atomic`).

Every reader of prt (images, meshes, sidecars, text exports) starts with :func:`check_input`,
so a path that is not a readable regular file is one :class:`~prt_cli.errors.InputError`
naming it — never an internal error, never a hang:

- a missing file, or a symlink that points nowhere (named as such);
- a symlink loop (``ELOOP``), a name longer than the file system allows (``ENAMETOOLONG``),
  a path through something that is not a folder (``ENOTDIR``), no permission;
- a FIFO, a socket or a device (``/dev/zero``): opening a FIFO blocks until a writer comes,
  and a device can stream forever, so neither is read;
- a folder where a file is expected (or a file where a folder is).

A name that is not valid UTF-8 (Linux allows any bytes but NUL and ``/``) is fine here: Python
carries its bytes as surrogate escapes; :func:`native_name` gives libraries that accept only
UTF-8 text (OpenImageIO's Python binding) a name they can open.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from .errors import InputError

#: What ``os.stat`` errors mean for the user, by errno.
_REASONS = {
    errno.ELOOP: "symlink loop (the link points back to itself)",
    errno.ENAMETOOLONG: "file name too long",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EACCES: "permission denied",
}


def check_input(path, what: str = "file") -> Path:
    """``path`` as a Path after checking that it can be read as ``what``.

    what : ``"file"`` (a regular file, also through symlinks), ``"folder"``, or ``"any"``
    (either). Raises :class:`~prt_cli.errors.InputError` naming the path otherwise.
    """
    if path is None or str(path) == "":
        raise InputError("the input path is empty")
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            raise InputError("broken symlink (it points to {target}, which does not exist)",
                             path, target=os.readlink(p)) from None
        raise InputError("no such file" if what == "file" else "no such file or folder",
                         path) from None
    except OSError as exc:
        reason = _REASONS.get(exc.errno, exc.strerror or str(exc))
        raise InputError("cannot read: {reason}", path, reason=reason) from None
    if stat.S_ISDIR(st.st_mode):
        if what == "file":
            raise InputError("is a folder, expected a file", path)
    elif not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                "a socket" if stat.S_ISSOCK(st.st_mode) else "a device")
        raise InputError("is {kind}, not a regular file; prt reads only files", path, kind=kind)
    elif what == "folder":
        raise InputError("is a file, expected a folder", path)
    if not os.access(p, os.R_OK):
        raise InputError("cannot read: permission denied", path)
    return p


def native_name(path) -> str:
    """A name for ``path`` that any library can open: the path itself when it is valid UTF-8,
    else ``/proc/self/fd/N`` of an open descriptor (call :func:`close_native` after use), or
    an InputError on a system without /proc."""
    text = str(path)
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        pass
    if not os.path.isdir("/proc/self/fd"):
        raise InputError("file name is not valid UTF-8; rename it", path)
    fd = os.open(os.fsencode(text), os.O_RDONLY)
    return f"/proc/self/fd/{fd}"


def close_native(name: str) -> None:
    """Close the descriptor :func:`native_name` opened (no-op for a plain name)."""
    if name.startswith("/proc/self/fd/"):
        try:
            os.close(int(name.rsplit("/", 1)[1]))
        except (OSError, ValueError):
            pass
