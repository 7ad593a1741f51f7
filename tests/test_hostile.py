"""Hostile input, tried as an adversarial user would: every case of tests/hostile_cases.py
through the real CLI, held to the README's contract, and multi-file outputs meeting planted
folders (the viewer's server and a fake Dask scheduler: tests/test_hostile_sockets.py).

For a bad input: exit code 2, exactly one line on stderr — counting what C libraries write
on file descriptor 2 behind Python's back (libpng, libjpeg) — that starts ``prt: `` and names
the file or the option at fault, no traceback, and the folder exactly as it was (no new,
changed or temporary file). A good input must succeed (exit 0) and create just its outputs.

Cases run in-process through click's CliRunner (fast; pytest-xdist spreads them); inputs that
would block or stream forever (FIFOs, /dev/zero) and signals run in a real process.
Counts per class: docs/hostile.md (``test_counts_in_docs`` keeps them true).
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from click.testing import CliRunner

from hostile_cases import CASES, make_world

REPO = Path(__file__).resolve().parents[1]
#: A real process must answer a FIFO or /dev/zero within this many seconds (it should refuse
#: at once; the limit only keeps a regression from hanging the suite).
SUBPROCESS_TIMEOUT_S = 60


@pytest.fixture(scope="session")
def world(tmp_path_factory):
    return make_world(tmp_path_factory.mktemp("hostile-world"))


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` (hidden ones and dangling symlinks too): type, size, hash."""
    out = {}
    for root, dirs, files in os.walk(os.fsencode(folder)):
        for name in dirs + files:
            p = os.path.join(root, name)
            st = os.lstat(p)
            rel = os.path.relpath(p, os.fsencode(folder))
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif os.path.isdir(p):
                out[rel] = ("dir",)
            elif os.path.isfile(p):
                with open(p, "rb") as fh:
                    out[rel] = ("file", st.st_size, hashlib.sha1(fh.read()).hexdigest())
            else:
                out[rel] = ("special",)
    return out


def run_in_process(args, capfd):
    from prt_cli.cli import cli

    capfd.readouterr()
    res = CliRunner().invoke(cli, [str(a) if not isinstance(a, str) else a for a in args],
                             prog_name="prt")
    fd = capfd.readouterr()
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.stderr + fd.err, res.stdout + fd.out


def run_in_subprocess(args, cwd):
    proc = subprocess.run([sys.executable, "-m", "prt_cli.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, errors="replace",
                          timeout=SUBPROCESS_TIMEOUT_S, stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stderr, proc.stdout


def needs_process(case) -> bool:
    # (and names that are not UTF-8: CliRunner's streams cannot print them; prt's own, with
    # surrogateescape, can)
    return "fifo" in case.name or "dev-zero" in case.name or "not-utf8-names" in case.name


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_input(case, world, tmp_path, capfd):
    folder = tmp_path / "case"
    folder.mkdir()
    args = case.make(folder, world)
    before = snapshot(folder)
    if needs_process(case):
        code, err, out = run_in_subprocess(args, folder)
    else:
        code, err, out = run_in_process(args, capfd)
    after = snapshot(folder)
    lines = err.splitlines()
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert code == case.exit, f"exit {code}, expected {case.exit}:\n{err}{out}"
    if case.exit == 2:
        assert len(lines) == 1, f"{len(lines)} stderr lines:\n{err}"
        line = lines[0]
        assert line.startswith("prt: ") and "internal error" not in line, line
        needle = case.needle(folder) if callable(case.needle) else case.needle
        assert needle is None or str(needle) in line, f"{needle!r} not in {line!r}"
        assert after == before, f"the folder changed: {sorted(set(after) ^ set(before))}"
    else:
        assert not [ln for ln in lines if not ln.startswith("prt: warning: ")], err
        made = {os.fsdecode(k) for k in set(after) - set(before)}
        changed = {os.fsdecode(k) for k in before if after.get(k) != before[k]}
        assert made | changed == {o for o in case.outputs}, (made, changed)
        if case.warn:
            assert len(lines) == 1 and case.warn in lines[0], err


# --------------------------------------------------------------------------- signals

def _icosphere_obj(path, subdivisions):
    import trimesh

    from hostile_cases import write_obj

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    write_obj(path, s.vertices, s.faces)


def _wait_for(predicate, proc, deadline_s=60):
    deadline = time.monotonic() + deadline_s
    while not predicate():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the process never got to work"
        time.sleep(0.02)


def _interrupt(proc, signals, gap):
    """Send ``signals`` to ``proc`` ``gap`` seconds apart and wait for it to end: its stderr."""
    for k, sig in enumerate(signals):
        if k:
            time.sleep(gap)
        proc.send_signal(sig)
    return proc.communicate(timeout=60)[1]


def _hidden(folder):
    return [p for p in folder.iterdir() if p.name.startswith(".")]


#: (name, signals sent, seconds between them, expected exit code)
SIGNAL_CASES = [
    ("sigterm", [signal.SIGTERM], 0, 128 + signal.SIGTERM),
    ("sighup", [signal.SIGHUP], 0, 128 + signal.SIGHUP),
    ("sigint-twice-during-cleanup", [signal.SIGINT, signal.SIGINT], 0.002, 130),
    ("sigint-five-times", [signal.SIGINT] * 5, 0.001, 130),
    # Two signals that arrive while the main thread is inside C code are handled in signal
    # number order (SIGINT first): either code is right, the clean-up is what is tested.
    ("sigterm-then-sigint", [signal.SIGTERM, signal.SIGINT], 0.002,
     (128 + signal.SIGTERM, 130)),
]


@pytest.mark.parametrize("name,signals,gap,expected", SIGNAL_CASES,
                         ids=[f"signals-turntable-{c[0]}" for c in SIGNAL_CASES])
def test_signal_mid_turntable_leaves_the_folder_as_it_was(world, tmp_path, name, signals, gap,
                                                          expected):
    old = {"f_0000.png": b"earlier run", "f_0001.png": b"earlier run"}
    for k, v in old.items():
        (tmp_path / k).write_bytes(v)
    args = ["render", world.mesh, "-t", world.transport, "-l", world.light,
            "-o", tmp_path / "f.png", "--width", 24, "--height", 16, "--frames", 10000,
            "--gif", "--no-progress"]
    proc = subprocess.Popen([sys.executable, "-m", "prt_cli.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: len(_hidden(tmp_path)) >= 5, proc)
        err = _interrupt(proc, signals, gap)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode in (expected if isinstance(expected, tuple) else (expected,)), err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("prt: "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)
    assert {k: (tmp_path / k).read_bytes() for k in old} == old


BAKE_SIGNALS = [("sigterm", [signal.SIGTERM], 128 + signal.SIGTERM),
                ("sigint-twice", [signal.SIGINT, signal.SIGINT], 130),
                ("sighup", [signal.SIGHUP], 128 + signal.SIGHUP)]


@pytest.mark.parametrize("name,signals,expected", BAKE_SIGNALS,
                         ids=[f"signals-bake-{c[0]}" for c in BAKE_SIGNALS])
def test_signal_mid_bake_writes_nothing(tmp_path, name, signals, expected):
    _icosphere_obj(tmp_path / "ball.obj", 4)
    out = tmp_path / "ball.prt.npz"
    proc = subprocess.Popen([sys.executable, "-m", "prt_cli.cli", "bake", str(tmp_path / "ball.obj"),
                             "-o", str(out), "--mode", "interreflected", "--samples", "4096",
                             "--bounces", "3", "--progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # The progress bar's first line says the bake has started (past imports and loading).
        first = proc.stderr.read(1)
        assert first, proc.communicate()
        time.sleep(0.3)
        err = _interrupt(proc, signals, 0.002)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    last = [ln for ln in re.split(r"[\r\n]", err) if ln.strip()][-1:]
    assert proc.returncode == expected, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert last and last[0].startswith("prt: interrupted"), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.obj"]


# --------------------------------------------------------------------------- a full disk

class _FullDiskWriter:
    """An OpenImageIO ImageOutput on a full disk: open and write "succeed" (buffered), close
    fails and the file stays empty — what OIIO's PNG writer does when the disk fills up."""

    def __init__(self, real):
        self.real = real

    def open(self, name, spec):
        return True

    def write_image(self, data):
        return True

    def close(self):
        return False

    def geterror(self):
        return "No space left on device"


@pytest.fixture
def full_disk(monkeypatch):
    import prt_cli.imageio as imageio

    real = imageio._oiio()

    class FullDisk:
        def __getattr__(self, name):
            return getattr(real, name)

        class ImageOutput:
            @staticmethod
            def create(name):
                return _FullDiskWriter(real.ImageOutput.create(name))

    monkeypatch.setattr(imageio, "_oiio", lambda: FullDisk())


DISK_FULL_CASES = {
    "single-image": ([], "out.png"),
    "turntable": (["--frames", 3, "--gif"], "out_0000.png"),
}


@pytest.mark.parametrize("name", list(DISK_FULL_CASES), ids=[f"disk-full-{k}" for k in DISK_FULL_CASES])
def test_a_full_disk_is_one_line_and_leaves_nothing(world, tmp_path, capfd, full_disk, name):
    extra, needle = DISK_FULL_CASES[name]
    (tmp_path / "out_0000.png").write_bytes(b"earlier run")
    before = snapshot(tmp_path)
    code, err, _ = run_in_process(["render", world.mesh, "-t", world.transport, "-l",
                                   world.light, "-o", tmp_path / "out.png", "--width", 8,
                                   "--height", 8, *extra], capfd)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and needle in lines[0], err
    assert "No space left" in lines[0] and ".tmp" not in lines[0], err
    assert snapshot(tmp_path) == before


# --------------------------------------------------------------------------- multi-file outputs
# A folder planted where one of the files goes after the work began (another process, a user's
# mkdir): the renames must not start, or the output would be half new, half old.

def _planted_commit(monkeypatch, pick):
    """Make StagedFiles.commit first plant a folder at the target ``pick(targets)`` chooses."""
    from prt_cli.atomic import StagedFiles

    real = StagedFiles.commit

    def commit(self):
        targets = [t for _, t, _ in self._pairs]
        target = pick(targets)
        target.unlink()
        target.mkdir()
        return real(self)
    monkeypatch.setattr(StagedFiles, "commit", commit)


PLANTED_CASES = {
    # (the command, run twice: the second run meets the planted folder; the target planted)
    "prefilter": (lambda d, w: ["prefilter", w.env, "-o", d / "ibl", "--size", 4],
                  lambda targets: targets[-1]),
    "view": (lambda d, w: ["view", w.mesh, "-t", w.transport, "-l", w.light, "-o", d / "site",
                           "--width", 16, "--height", 12],
             lambda targets: targets[-1]),
    "turntable": (lambda d, w: ["render", w.mesh, "-t", w.transport, "-l", w.light, "-o",
                                d / "f.png", "--width", 8, "--height", 8, "--frames", 3, "--gif"],
                  lambda targets: targets[-1]),
}


@pytest.mark.parametrize("name", list(PLANTED_CASES), ids=[f"outputs-planted-while-writing-{k}"
                                                           for k in PLANTED_CASES])
def test_a_folder_planted_while_writing_stops_every_rename(world, tmp_path, capfd, monkeypatch,
                                                           name):
    args, pick = PLANTED_CASES[name]
    code, err, _ = run_in_process(["-q", *args(tmp_path, world)], capfd)
    assert code == 0, err
    for p in tmp_path.rglob("*"):         # the earlier output, told apart from the new one
        if p.is_file():
            p.write_bytes(b"earlier run " + p.name.encode())
    before = snapshot(tmp_path)
    planted = []
    _planted_commit(monkeypatch, lambda targets: planted.append(pick(targets)) or planted[-1])
    code, err, _ = run_in_process(args(tmp_path, world), capfd)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("prt: "), err
    assert planted[0].name in lines[0] and "directory" in lines[0], err
    after = snapshot(tmp_path)
    rel = os.fsencode(planted[0].relative_to(tmp_path))
    assert after.pop(rel) == ("dir",) and before.pop(rel)[0] == "file"
    assert after == before, sorted(set(after) ^ set(before))


def test_a_failed_output_removes_the_folders_it_made(tmp_path):
    """A new multi-folder output (prefilter's mipK/) that fails leaves no empty folder."""
    from prt_cli.atomic import StagedFiles

    with pytest.raises(RuntimeError):
        with StagedFiles() as staged:
            for k in range(3):
                open(staged.temp(tmp_path / "ibl" / f"mip{k}" / "posx.exr"), "wb").close()
            raise RuntimeError("a writer failed")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the docs

def case_counts() -> Counter:
    import test_hostile_sockets as net

    counts = Counter(c.klass for c in CASES)
    counts["signals"] += len(SIGNAL_CASES) + len(BAKE_SIGNALS)
    counts["disk-full"] += len(DISK_FULL_CASES)
    counts["outputs"] += len(PLANTED_CASES) + 1
    counts["server"] += len(net.GOOD_HOSTS) + len(net.BAD_HOSTS) + len(net.DISCONNECTS) + 3
    counts["dask"] += (len(net.FAKE_SCHEDULERS) + len(net.BAD_ADDRESSES)
                       + len(net.BAD_SCHEDULER_FILES) + 3)
    return counts


def test_counts_in_docs():
    """docs/hostile.md states the count of every class; keep it true."""
    text = (REPO / "docs" / "hostile.md").read_text()
    counts = case_counts()
    for klass, n in counts.items():
        assert re.search(rf"\|\s*{klass}\s*\|\s*{n}\s*\|", text), (klass, n)
    assert re.search(rf"\|\s*\*\*total\*\*\s*\|\s*\*\*{sum(counts.values())}\*\*\s*\|", text)
