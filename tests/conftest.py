"""Shared fixtures: the public test assets (skipped cleanly when absent) and a CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from click.testing import CliRunner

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


# ------------------------------------------------------------------ a real browser (prt view)

#: Chromium flags for headless WebGL2 on a machine without a GPU: SwiftShader through ANGLE,
#: and no network (the machine has none; without these Chromium's own connections are refused
#: and reported). No --disable-gpu: with it Chromium composites in software and reads every
#: WebGL frame back, which ANGLE reports as a console warning on any WebGL page.
CHROMIUM_FLAGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                  "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")


def chromium_executable() -> str:
    """The Chromium to drive: $PRT_CHROMIUM, else chromium on the PATH; fails (not skips) the
    test when there is none, saying what to install."""
    import shutil

    env = os.environ.get("PRT_CHROMIUM")
    if env:
        if not os.access(env, os.X_OK):
            pytest.fail(f"PRT_CHROMIUM={env} is not an executable file")
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    pytest.fail("the viewer's browser tests need Chromium: `make test` installs Debian's as "
                "root (apt-get install -y --no-install-recommends chromium); elsewhere install "
                "it or set PRT_CHROMIUM=/path/to/chromium")


@pytest.fixture(scope="session")
def browser(tmp_path_factory):
    """One headless Chromium for the whole session (a persistent context on a fresh profile)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("the viewer's browser tests need playwright (pip install -e '.[test]')")
    exe = chromium_executable()
    pw = sync_playwright().start()
    try:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=exe,
            headless=True, args=list(CHROMIUM_FLAGS), viewport={"width": 1280, "height": 900})
    except Exception as exc:
        pw.stop()
        pytest.fail(f"cannot start {exe}: {exc}")
    yield context
    context.close()
    pw.stop()


@pytest.fixture(scope="session")
def site_server(tmp_path_factory):
    """One loopback server (prt view's own) for the session, serving a root of site folders:
    a test writes its site into ``site_server.root / NAME`` and opens ``site_server.url(NAME)``."""
    from prt_cli.viewer.serve import ViewerServer

    root = tmp_path_factory.mktemp("sites")

    class Sites(ViewerServer):
        def url_of(self, name: str) -> str:
            return f"{self.url}{name}/index.html"

    server = Sites(root, 0)
    server.start_thread()
    yield server
    server.shutdown()
    server.server_close()
