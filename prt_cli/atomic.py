"""Atomic output: write to a temporary file beside the target, then rename over it.

A failed or interrupted run (exception, Ctrl-C) never leaves a partial file, and a file the
user already had is only replaced once the new one is complete. Make rules that fail leave
no target.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
from pathlib import Path
from typing import Iterator

from .errors import OutputError


def temporary_overhead(suffix: str) -> int:
    """Bytes a temporary's name adds to its target's: ``.`` + name + ``.XXXXXXXX.tmp`` + suffix
    (:func:`atomic_path` and :class:`StagedFiles` name theirs alike)."""
    return 1 + len(".XXXXXXXX.tmp") + len(os.fsencode(suffix))


def check_writable(path: str | os.PathLike, temporaries: int = 1) -> Path:
    """Fail early, before long work, if ``path`` cannot be created: a missing folder, no
    access, a folder in the way, a symlink loop, or a name that is too long for the file
    system *with the temporary name prt writes it through* (``temporaries`` levels of them: 2
    for a staged file written by an atomic writer, e.g. a turntable's frames)."""
    if path is None or str(path).strip() == "":
        raise OutputError("the output path is empty")
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
        if os.path.islink(p):      # a dangling symlink: the write would create its target
            target = Path(os.path.realpath(p))
            if not target.parent.is_dir():
                raise OutputError("cannot write: it is a symlink to {target}, whose folder does "
                                  "not exist", path, target=str(target)) from None
    except OSError as exc:
        raise OutputError("cannot write: {reason}", path,
                          reason=_path_reason(exc)) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise OutputError("is a directory, not a file", path)
    try:
        parent_ok = stat.S_ISDIR(os.stat(parent).st_mode)
    except OSError as exc:
        if exc.errno not in (errno.ENOENT, errno.ENOTDIR):
            raise OutputError("cannot write: {reason}", path,
                              reason=_path_reason(exc)) from None
        parent_ok = False
    if not parent_ok:
        raise OutputError("cannot write: folder {folder} does not exist", path,
                          folder=repr(str(parent)))
    if not os.access(parent, os.W_OK):
        raise OutputError("cannot write: permission denied", path)
    _check_lengths(p, parent, temporaries, path)
    return p


def _check_lengths(p: Path, folder: Path, temporaries: int, named=None) -> None:
    """The length checks of :func:`check_writable` for ``p`` inside ``folder`` (its parent,
    or the nearest existing folder above it when the folders between are not made yet: each
    of their names must fit too), measured on ``folder``'s file system. ``named``: the path
    the error names (default ``p``)."""
    named = p if named is None else named
    name_max = _pathconf(folder, "PC_NAME_MAX", 255)
    for part in p.relative_to(folder).parts[:-1]:
        if len(os.fsencode(part)) > name_max:
            raise OutputError("file name too long (this folder allows {name_max} bytes)",
                              named, name_max=name_max)
    longest = len(os.fsencode(p.name)) + temporaries * temporary_overhead(p.suffix)
    if longest > name_max:
        fits = name_max - temporaries * temporary_overhead(p.suffix)
        raise OutputError("file name too long: prt writes it through a temporary name "
                          "{extra} bytes longer and this folder allows {name_max}; shorten "
                          "the name to at most {fits} bytes", named,
                          extra=longest - len(os.fsencode(p.name)), name_max=name_max,
                          fits=max(fits, 1))
    path_max = _pathconf(folder, "PC_PATH_MAX", 4096)
    if len(os.fsencode(os.path.abspath(p))) + temporaries * temporary_overhead(p.suffix) >= path_max:
        raise OutputError("path too long (the file system allows {path_max} bytes)", named,
                          path_max=path_max)


def _pathconf(folder, name: str, default: int) -> int:
    try:
        return int(os.pathconf(folder, name))
    except (OSError, ValueError):
        return default


def _path_reason(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "symlink loop (the link points back to itself)"
    if exc.errno == errno.ENAMETOOLONG:
        return "file name too long"
    if exc.errno == errno.ENOTDIR:
        return "a part of the path is not a folder"
    return exc.strerror or str(exc)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary file name in the target's folder (same suffix); rename on success.

    The temporary name keeps the target's extension so format-sniffing writers (OpenImageIO,
    numpy's ``.npz``) pick the right format.
    """
    import tempfile

    target = check_writable(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}",
                                   dir=str(target.parent) or ".")
    except OSError as exc:
        raise OutputError("cannot write: {reason}", path, reason=_path_reason(exc)) from None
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
    # realpath, not Path.resolve: it never raises (a symlink loop stays a loop, refused by
    # the reader or check_writable with its own message).
    for p in inputs:
        if p is not None:
            seen[Path(os.path.realpath(p))] = f"input {p}"
    for p in outputs:
        if p is None:
            continue
        key = Path(os.path.realpath(p))
        if key in seen:
            other = seen[key]
            what = f"is also the {other}"
            raise OutputError(f"output {what}; refusing to overwrite it", p)
        seen[key] = f"output {p}"


def check_targets(targets, *, root=None, temporaries: int = 1) -> list[Path]:
    """One check of every target of a multi-file output (a turntable, a viewer site, a
    prefiltered mip chain), before any work and before any rename, so that the output is
    written whole or not at all: each target must be writable as a file (:func:`check_writable`:
    no folder in its way, a name that fits with ``temporaries`` levels of temporary names), and
    every folder it needs must be a folder or not exist yet — then it may only be created
    under ``root`` (the output's own folder, itself created if missing), never a file or a
    dangling symlink where a folder goes. Returns the targets as Paths.

    ``targets`` : paths; ``root`` : the folder a multi-folder output lives in (None: every
    target's folder must exist already).
    """
    paths = [Path(t) for t in targets]
    top = None if root is None else Path(root)
    for p in paths:
        folder = p.parent if str(p.parent) else Path(".")
        missing = []
        while not os.path.isdir(folder):
            if os.path.lexists(folder):
                what = ("a symlink to nowhere (broken, or a loop)" if os.path.islink(folder)
                        and not os.path.exists(folder) else "a file")
                raise OutputError(f"is {what} where prt puts a folder of its output", folder)
            missing.append(folder)
            if folder == folder.parent:
                break
            folder = folder.parent if str(folder.parent) else Path(".")
        if missing:
            outermost = missing[-1]
            inside = top is not None and (outermost == top or top in outermost.parents)
            if not inside:
                raise OutputError("cannot write: folder {folder} does not exist",
                                  p if top is None else top, folder=repr(str(outermost)))
            if not os.access(folder, os.W_OK):
                raise OutputError("cannot create the folder: permission denied", outermost)
            _check_lengths(p, folder, temporaries)
            continue
        check_writable(p, temporaries=temporaries)
    return paths


#: The random token in a staged temporary's name, ``.<target>.<8 hex>.tmp<ext>``.
_STAGE_TOKEN = r"\.([0-9a-f]{8})\.tmp"


class StagedFiles:
    """Outputs written to temporaries beside their targets and renamed into place together.

    ``with StagedFiles() as staged: write(staged.temp(target)) …`` — on a normal exit every
    target is checked once more (a folder where a file goes, :meth:`commit`) and only then is
    every temporary renamed over its target (:func:`os.replace`, atomic per file); on any
    exception or KeyboardInterrupt they are all deleted, so an interrupted turntable leaves
    neither some of its frames nor a damaged set of the user's older ones. Temporaries are
    hidden (``.name.XXXX.tmp.ext``) and keep the extension, for writers that pick the
    format by it. A target whose folder does not exist yet gets it created (a prefiltered
    level's ``mipK/``), and a failed or interrupted output removes the folders it created.
    """

    def __init__(self) -> None:
        self._pairs: list[tuple[str, Path, str]] = []     # (temporary, target, token)
        self._made: list[str] = []                        # folders created, outermost first

    def temp(self, target) -> str:
        """A new temporary file name for ``target`` (created empty, umask permissions; its
        folder created if missing)."""
        t = Path(target)
        folder = t.parent if str(t.parent) else Path(".")
        self._make_folders(folder, t)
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

    def _make_folders(self, folder: Path, target: Path) -> None:
        missing = []
        while not os.path.isdir(folder) and folder != folder.parent:
            missing.append(folder)
            folder = folder.parent if str(folder.parent) else Path(".")
        for f in reversed(missing):
            # Registered before it exists, as the temporaries are.
            self._made.append(str(f))
            try:
                os.mkdir(f)
            except OSError as exc:
                self._made.pop()
                raise OutputError(f"cannot create its folder {str(f)!r}: "
                                  f"{_path_reason(exc)}", target) from None

    def discard(self) -> None:
        """Delete every temporary not renamed yet, and the writers' own temporaries of them
        (``.<our temporary>.…``, e.g. :func:`prt_cli.atomic.atomic_path`'s) that an
        interrupt may have left half-way through their clean-up; then the folders made for
        the targets, if they hold nothing else."""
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
                    for m in re.finditer(_STAGE_TOKEN, entry))
                if mine:
                    with contextlib.suppress(OSError):
                        os.unlink(os.path.join(folder, entry))
        made, self._made = self._made, []
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                os.rmdir(folder)

    def check(self) -> None:
        """Every target can still take its file: not a folder, in a folder (OutputError naming
        it otherwise). :meth:`commit` runs it before the first rename, so that a folder left
        where a file goes (or planted since the work began) cannot stop the renames half-way."""
        for _, target, _ in self._pairs:
            try:
                st = os.stat(target)
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise OutputError("cannot write: {reason}", target,
                                  reason=_path_reason(exc)) from None
            if stat.S_ISDIR(st.st_mode):
                raise OutputError("is a directory, not a file", target)

    def commit(self) -> None:
        """:meth:`check` every target, then rename every temporary over its target, in the
        order they were made; on a failure the ones not renamed yet are deleted (discard finds
        only files still present)."""
        try:
            self.check()
            for tmp, target, _ in self._pairs:
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
            self._made = []                 # they hold the output now
        finally:
            self.discard()

    def __enter__(self) -> "StagedFiles":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


# --------------------------------------------------------------------------- signals

class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (what ``timeout``, a killed ``make -j``, a cancelled CI job or a closed
    terminal send), raised like Ctrl-C's KeyboardInterrupt so that the same clean-up runs:
    every ``except BaseException`` / ``finally`` that deletes temporaries. ``signum``."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signals prt stops on, each cleaning up like Ctrl-C.
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")

#: Process-wide signal state of :func:`on_stop_signal` (signals reach only the main thread).
_signals = {"installed": False, "stopping": False, "deferring": 0, "pending": None}


def _stop_exception(signum: int) -> KeyboardInterrupt:
    import signal

    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def on_stop_signal(signum, frame) -> None:
    """prt's handler of :data:`STOP_SIGNALS` (:func:`install_signal_handlers`).

    The first signal raises KeyboardInterrupt (:class:`Terminated` for SIGTERM/SIGHUP), so the
    clean-up of every output runs; inside :func:`sigint_deferred` it is held until the block
    ends. Every later signal is ignored: the clean-up itself cannot be interrupted (a second
    Ctrl-C would otherwise abort the deletion of temporaries with a traceback, or surface as
    "Exception ignored in …__del__")."""
    if _signals["stopping"]:
        return
    _quiet_later_signals()
    if _signals["deferring"]:
        _signals["pending"] = _signals["pending"] or signum
        return
    _signals["stopping"] = True
    raise _stop_exception(signum)


def _quiet_later_signals() -> None:
    """Every later stop signal does nothing: from now on through a Python handler that
    returns, and at exit through the OS itself.

    Not SIG_IGN at once: two signals that arrive together (SIGTERM and SIGINT while the main
    thread is in C code) are both received before Python runs the first handler, and the
    second, handled next, would find no Python handler left (CPython then prints "Signal 15
    ignored due to race condition" with a traceback). But SIG_IGN at exit: Python puts the
    handlers of Python functions back to the default action while the interpreter shuts down,
    and a signal landing in those last milliseconds (a burst of Ctrl-Cs) would otherwise kill
    the finished process (exit -2); atexit runs before that."""
    import atexit
    import signal

    for name in STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None:
            signal.signal(sig, _after_stop)
    if not _signals.get("at_exit"):
        _signals["at_exit"] = True
        atexit.register(_ignore_stop_signals)


def _after_stop(signum, frame) -> None:
    """The handler of stop signals once prt is stopping: nothing to do."""


def _ignore_stop_signals() -> None:
    import signal
    import sys

    # A signal received (in C) just before this runs at exit is handled by CPython after it,
    # finds SIG_IGN and is reported as an unraisable "OSError: Signal N ignored due to race
    # condition" with a traceback on stderr (the race _quiet_later_signals avoids while prt
    # runs). It is exactly the signal we mean to ignore: drop that report.
    if sys.unraisablehook is not _quiet_ignored_signal:
        _quiet_ignored_signal.previous = sys.unraisablehook
        sys.unraisablehook = _quiet_ignored_signal
    for name in STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None:
            signal.signal(sig, signal.SIG_IGN)


def _quiet_ignored_signal(unraisable) -> None:
    """``sys.unraisablehook`` while prt stops: silent for the signals it ignores on purpose
    (:func:`_ignore_stop_signals`), the previous hook for anything else."""
    exc = unraisable.exc_value
    if isinstance(exc, OSError) and "ignored due to race condition" in str(exc):
        return
    _quiet_ignored_signal.previous(unraisable)


def install_signal_handlers() -> None:
    """Make SIGTERM and SIGHUP stop prt as Ctrl-C does and make clean-up uninterruptible
    (:func:`on_stop_signal`). For the command line (``prt_cli.cli.main``): a library caller
    keeps its own handlers. Signals that were ignored at start-up (``nohup``) stay ignored."""
    import signal

    for name in STOP_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue
        signal.signal(sig, on_stop_signal)
    _signals["installed"] = True


def stop_signal(exc: BaseException) -> int:
    """The signal number behind an interrupt exception (SIGINT for a plain KeyboardInterrupt)."""
    import signal

    return exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT)


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold a Ctrl-C (or SIGTERM, SIGHUP) until the block is done, then raise it.

    An image writer interrupted inside its C library complains on stderr ("libpng error: No
    IDATs written") before the clean-up; one frame's write takes milliseconds, so deferring
    costs no responsiveness. With prt's handlers installed (the command line) the handler
    holds the signal itself; otherwise only the main thread can own signal handlers, and a
    SIGINT handler other than Python's default is left alone.
    """
    import signal
    import threading

    if _signals["installed"]:
        _signals["deferring"] += 1
        try:
            yield
        finally:
            _signals["deferring"] -= 1
            pending = _signals["pending"] if _signals["deferring"] == 0 else None
            if pending is not None:
                _signals["pending"] = None
                if not _signals["stopping"]:
                    _signals["stopping"] = True
                    raise _stop_exception(pending)
        return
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
