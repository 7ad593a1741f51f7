"""Atomic output: write to a temporary file beside the target, then rename over it.

A failed or interrupted run (exception, Ctrl-C) never leaves a partial file, and a file the
user already had is only replaced once the new one is complete. Make rules that fail leave
no target.
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path
from typing import Iterator

from .errors import OutputError


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before long work, if ``path`` cannot be created (missing folder, no access)."""
    if path is None or str(path).strip() == "":
        raise OutputError("the output path is empty")
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise OutputError("is a directory, not a file", path)
    if not parent.is_dir():
        raise OutputError(f"cannot write: folder {str(parent)!r} does not exist", path)
    if not os.access(parent, os.W_OK):
        raise OutputError("cannot write: permission denied", path)
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary file name in the target's folder (same suffix); rename on success.

    The temporary name keeps the target's extension so format-sniffing writers (OpenImageIO,
    numpy's ``.npz``) pick the right format.
    """
    import tempfile

    target = check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}",
                               dir=str(target.parent) or ".")
    try:
        os.close(fd)
        # mkstemp creates 0600; give the result the permissions a plain open() would (umask).
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def check_distinct(outputs, inputs=()) -> None:
    """Refuse an output that is also an input, or two outputs on one path (data loss).

    ``outputs``, ``inputs`` : iterables of paths (``None`` entries are ignored). Compared after
    resolving symlinks and ``..``, so ``./a.exr`` and ``a.exr`` are the same file.
    """
    seen: dict[Path, str] = {}
    for p in inputs:
        if p is not None:
            seen[Path(p).resolve()] = f"input {p}"
    for p in outputs:
        if p is None:
            continue
        key = Path(p).resolve()
        if key in seen:
            other = seen[key]
            what = f"is also the {other}"
            raise OutputError(f"output {what}; refusing to overwrite it", p)
        seen[key] = f"output {p}"


#: The random token in a staged temporary's name, ``.<target>.<8 hex>.tmp<ext>``.
_STAGE_TOKEN = re.compile(r"\.([0-9a-f]{8})\.tmp")


class StagedFiles:
    """Outputs written to temporaries beside their targets and renamed into place together.

    ``with StagedFiles() as staged: write(staged.temp(target)) …`` — on a normal exit every
    temporary is renamed over its target (:func:`os.replace`, atomic per file); on any
    exception or KeyboardInterrupt they are all deleted, so an interrupted turntable leaves
    neither some of its frames nor a damaged set of the user's older ones. Temporaries are
    hidden (``.name.XXXX.tmp.ext``) and keep the extension, for writers that pick the
    format by it.
    """

    def __init__(self) -> None:
        self._pairs: list[tuple[str, Path, str]] = []     # (temporary, target, token)

    def temp(self, target) -> str:
        """A new temporary file name for ``target`` (created empty, umask permissions)."""
        t = Path(target)
        folder = t.parent if str(t.parent) else Path(".")
        while True:
            token = os.urandom(4).hex()
            tmp = str(folder / f".{t.name}.{token}.tmp{t.suffix}")
            # Registered before it exists: a Ctrl-C at any point cannot leak it.
            self._pairs.append((tmp, t, token))
            try:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
                return tmp
            except FileExistsError:
                self._pairs.pop()          # someone else's: draw another name
            except OSError as exc:
                self._pairs.pop()
                raise OutputError(f"cannot write: {exc.strerror or exc}", t) from None

    def discard(self) -> None:
        """Delete every temporary not renamed yet, and the writers' own temporaries of them
        (``.<our temporary>.…``, e.g. :func:`prt_cli.atomic.atomic_path`'s) that an
        interrupt may have left half-way through their clean-up."""
        by_folder: dict[str, dict] = {}
        for tmp, _, token in self._pairs:
            by_folder.setdefault(os.path.dirname(tmp) or ".", {})[token] = os.path.basename(tmp)
        self._pairs = []
        for folder, ours in by_folder.items():
            names = set(ours.values())
            try:
                entries = [e.name for e in os.scandir(folder) if e.name.startswith(".")]
            except OSError:
                entries = []
            for entry in entries:
                mine = entry in names or entry.startswith("..") and any(
                    m.group(1) in ours and entry.startswith(f".{ours[m.group(1)]}.")
                    for m in _STAGE_TOKEN.finditer(entry))
                if mine:
                    with contextlib.suppress(OSError):
                        os.unlink(os.path.join(folder, entry))

    def commit(self) -> None:
        """Rename every temporary over its target, in the order they were made; on a failure
        the ones not renamed yet are deleted (discard finds only files still present)."""
        try:
            for tmp, target, _ in self._pairs:
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
        finally:
            self.discard()

    def __enter__(self) -> "StagedFiles":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C until the block is done (then raise KeyboardInterrupt).

    An image writer interrupted inside its C library complains on stderr ("libpng error: No
    IDATs written") before the clean-up; one frame's write takes milliseconds, so deferring
    costs no responsiveness. Only the main thread can own signal handlers, and a handler
    other than Python's default is left alone.
    """
    import signal
    import threading

    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    pending = []
    signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if pending:
        raise KeyboardInterrupt
