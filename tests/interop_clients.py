"""Running the real clients of the interop tests: node scripts in tests/clients (three.js,
glTF-Validator, Babylon) and Blender's importer in the test-only .venv-blender.

`make test` installs them (Makefile: the ``clients`` target). They are real clients, so a test
that needs one does not skip when it is missing: it fails and says how to install it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CLIENTS = REPO / "tests" / "clients"
BLENDER_PYTHON = REPO / ".venv-blender" / "bin" / "python"
#: A client run longer than this is a hang (Blender's import of a test mesh takes ~2 s).
TIMEOUT_S = 300


def _missing(what: str) -> None:
    pytest.fail(f"{what} is not installed: run `make clients` (part of `make test`)",
                pytrace=False)


def node(script: str, *args) -> subprocess.CompletedProcess:
    """Run ``node tests/clients/SCRIPT ARGS…``; fails the test when node or the packages are
    missing, or when the script fails (with its stderr)."""
    exe = shutil.which("node")
    if exe is None:
        _missing("node")
    if not (CLIENTS / "node_modules" / ".installed-stamp").exists():
        _missing("tests/clients/node_modules (three, gltf-validator, @babylonjs/core)")
    r = subprocess.run([exe, str(CLIENTS / script), *map(str, args)], capture_output=True,
                       text=True, timeout=TIMEOUT_S, cwd=CLIENTS)
    if r.returncode != 0:
        pytest.fail(f"node {script} failed:\n{r.stderr[-4000:]}", pytrace=False)
    return r


def node_json(script: str, *args, out: Path) -> dict:
    """:func:`node` a script that writes its result to ``out`` (its last argument); the JSON."""
    node(script, *args, out)
    return json.loads(Path(out).read_text())


def validate_glb(path) -> dict:
    """Khronos glTF-Validator's report of ``path``."""
    return json.loads(node("validate.mjs", path).stdout)


def blender_import(glb, out: Path) -> dict:
    """What Blender's glTF importer makes of ``glb`` (tests/clients/blender_import.py)."""
    if not BLENDER_PYTHON.exists() or not (BLENDER_PYTHON.parents[1] / ".installed-stamp").exists():
        _missing(".venv-blender (Blender's bpy)")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    r = subprocess.run([str(BLENDER_PYTHON), str(CLIENTS / "blender_import.py"), str(glb),
                        str(out)], capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
    if r.returncode != 0 or not Path(out).exists():
        pytest.fail(f"Blender's import of {glb} failed:\n{(r.stderr or r.stdout)[-4000:]}",
                    pytrace=False)
    return json.loads(Path(out).read_text())
