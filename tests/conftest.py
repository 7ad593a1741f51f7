"""Shared fixtures and helpers: the public test assets (skipped cleanly when absent), a CLI
runner, a small shadowing scene, what a command imports, a real browser and a site server."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

# A run started in the background by a non-interactive shell (`make test &`) or under nohup
# inherits SIGINT or SIGHUP ignored, and so would every prt process the signal tests
# interrupt (prt keeps a signal ignored at start-up, as nohup asks): give them back their
# default actions, so the tests see what a user's Ctrl-C does.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
for _sig in (signal.SIGTERM, signal.SIGHUP):
    if signal.getsignal(_sig) is signal.SIG_IGN:
        signal.signal(_sig, signal.SIG_DFL)

REPO = Path(__file__).resolve().parents[1]
#: ../shared/assets beside the checkout; override with PRT_ASSETS.
ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))


def asset(relpath: str) -> Path:
    """Path of a file under ../shared/assets, or skip the test when it is not there."""
    p = ASSETS / relpath
    if not p.exists():
        pytest.skip(f"test asset {relpath} not available (looked in {ASSETS})")
    return p


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


@pytest.fixture
def prt(runner):
    """Invoke the CLI in-process: ``prt("project", "x.hdr", "-o", "l.npz")`` → click Result."""
    from prt_cli.cli import cli

    def run(*args, **kw):
        kw.setdefault("prog_name", "prt")
        return runner.invoke(cli, [str(a) for a in args], catch_exceptions=False, **kw)

    return run


# ------------------------------------------------------------------ small scenes and probes

def sphere_over_box(path: Path) -> Path:
    """Write a small scene to ``path`` (an OBJ) and return it: an icosphere of radius 0.5
    (162 vertices) whose centre is 1 above a 3 × 0.1 × 3 box — the sphere shadows the box
    and the box reflects onto the sphere, so shadowed, interreflected and glossy bakes all
    differ from the closed form."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    sphere.apply_translation((0, 1.0, 0))
    ground = trimesh.creation.box((3, 0.1, 3))
    trimesh.util.concatenate([sphere, ground]).export(path)
    return path


def modules_imported_by(args, *packages: str) -> list:
    """Run ``prt ARGS`` in a fresh Python process and return, sorted, the modules it had
    imported when it finished that are one of ``packages`` or inside one (``"scipy"`` counts
    ``scipy.sparse``, ``"numpy.ma"`` only numpy's masked arrays). The command must succeed.

    A fresh process, because this one has imported everything the other tests used: what a
    command imports is what every user of it pays at start-up."""
    code = ("import sys\n"
            "from prt_cli.cli import main\n"
            f"sys.argv = ['prt', *{[str(a) for a in args]!r}]\n"
            "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
            f"wanted = {list(packages)!r}\n"
            "print('\\nimported:', *sorted(m for m in list(sys.modules)\n"
            "                              if any(m == p or m.startswith(p + '.') for p in wanted)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.rpartition("\nimported:")[2].split()     # after what the command printed


# ------------------------------------------------------------------ a real browser (prt view)

@pytest.fixture(scope="session")
def browser(tmp_path_factory):
    """One headless Chromium for the whole session (prt_cli.viewer.headless: SwiftShader, no
    network). Fails — never skips — when there is no browser, saying what to install."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("the viewer's browser tests need playwright (pip install -e '.[test]')")
    from prt_cli.viewer.headless import launch

    pw = sync_playwright().start()
    try:
        context = launch(pw, tmp_path_factory.mktemp("chromium-profile"))
    except Exception as exc:
        pw.stop()
        pytest.fail(f"the viewer's browser tests cannot start Chromium: {exc}")
    yield context
    context.close()
    pw.stop()


@pytest.fixture(scope="session")
def site_server(tmp_path_factory):
    """One loopback server (prt view's own) for the session, serving a root of site folders:
    a test writes its site into ``site_server.root / NAME`` and opens ``site_server.url_of(NAME)``."""
    from prt_cli.viewer.serve import ViewerServer

    class Sites(ViewerServer):
        def url_of(self, name: str) -> str:
            return f"{self.url}{name}/index.html"

    server = Sites(tmp_path_factory.mktemp("sites"), 0)
    server.start_thread()
    yield server
    server.shutdown()
    server.server_close()
