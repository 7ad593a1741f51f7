"""A headless Chromium for the viewer's tests and benchmarks (driven by playwright).

WebGL2 without a GPU runs on SwiftShader through ANGLE. The machine has no network, so
Chromium's own background connections are switched off. ``--disable-gpu`` is deliberately
absent: with it Chromium composites in software and reads every WebGL frame back, which ANGLE
reports on the console as a "GPU stall due to ReadPixels" warning on any WebGL page; without
it the GPU process composites on SwiftShader too and the console stays clean.
"""

from __future__ import annotations

import os
import shutil

#: The flags the tests and benchmarks launch Chromium with.
CHROMIUM_FLAGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                  "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")

#: What to do when there is none.
INSTALL_HINT = ("install Debian's Chromium (as root: apt-get install -y --no-install-recommends "
                "chromium; `make test` does this) or set PRT_CHROMIUM=/path/to/chromium")


def chromium_executable() -> str | None:
    """$PRT_CHROMIUM if set, else the first of chromium, chromium-browser, google-chrome on
    the PATH, else None."""
    env = os.environ.get("PRT_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def launch(playwright, profile_dir, viewport=(1280, 900)):
    """A persistent headless Chromium context on a fresh ``profile_dir`` (RuntimeError saying
    what to install when there is no Chromium)."""
    exe = chromium_executable()
    if exe is None:
        raise RuntimeError(f"no Chromium found: {INSTALL_HINT}")
    if not os.access(exe, os.X_OK):
        raise RuntimeError(f"{exe} is not an executable file: {INSTALL_HINT}")
    return playwright.chromium.launch_persistent_context(
        str(profile_dir), executable_path=exe, headless=True, args=list(CHROMIUM_FLAGS),
        viewport={"width": viewport[0], "height": viewport[1]})
