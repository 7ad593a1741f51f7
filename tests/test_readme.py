"""The README's examples work as written (with small inputs in place of the user's files)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def test_readme_python_snippet_runs_and_renders_the_sun(tmp_path, prt, monkeypatch):
    text = (REPO / "README.md").read_text(encoding="utf-8")
    snippet = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    from prt_cli import scenes

    # A small sphere on a plane and a sunny sky stand in for bunny.obj and sky.hdr.
    v, f, n = scenes.sphere_on_plane(subdivisions=2, plane_n=12)
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in n]
    lines += [f"f {i}//{i} {j}//{j} {k}//{k}" for i, j, k in f + 1]
    (tmp_path / "bunny.obj").write_text("\n".join(lines) + "\n")
    assert prt("sky", "-o", tmp_path / "sky.exr", "--width", 128).exit_code == 0
    (tmp_path / "sky.hdr").unlink(missing_ok=True)
    snippet = snippet.replace('"sky.hdr"', repr(str(tmp_path / "sky.exr")))
    snippet = snippet.replace('"bunny.obj"', repr(str(tmp_path / "bunny.obj")))
    snippet = snippet.replace("samples=512", "samples=32").replace("640, 480", "64, 48")
    scope: dict = {}
    exec(compile(snippet, "README.md", "exec"), scope)
    image = scope["image"]
    assert image.shape == (48, 64, 4) and np.all(np.isfinite(image))
    assert len(scope["light"].lights) == 1          # the sun was split off by default


def test_readme_command_block_runs_as_written(tmp_path):
    """The Subcommands block, line by line in a shell with the installed prt on PATH, on the
    real sky.hdr and a small torus knot standing in for knot.obj: every line exits 0 and
    writes what it says."""
    import os
    import subprocess
    import sys

    from conftest import asset
    from prt_cli import scenes

    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```sh\n(prt project sky\.hdr.*?)```", text, re.S).group(1)
    os.symlink(asset("envmaps/sky.hdr"), tmp_path / "sky.hdr")
    v, f, n = scenes.torus_knot(n_along=96, n_around=8)
    lines = [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in v]
    lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in n]
    lines += [f"f {i}//{i} {j}//{j} {k}//{k}" for i, j, k in f + 1]
    (tmp_path / "knot.obj").write_text("\n".join(lines) + "\n")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    for line in block.strip().splitlines():
        r = subprocess.run(["sh", "-c", line], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"{line}\n{r.stderr}"
        assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    for name in ("light.npz", "knot.prt.npz", "knot.glossy.prt.npz", "knot.png", "shiny.png",
                 "orbit/f_0000.png", "orbit/f_0011.png", "orbit/f.gif", "site/index.html",
                 "probe.json", "knot.glb", "sky_ibl/prefilter.json", "sky.exr"):
        assert (tmp_path / name).stat().st_size > 0, name
