"""Hostile input, tried as an adversarial user would (issue 14): every case of
tests/hostile_cases.py through the real CLI, held to the README's contract.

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
import subprocess
import sys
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
