"""The demo pipeline at a tiny size, through the real command line (subprocesses).

sky → project → bake (unshadowed, shadowed, interreflected) → render → turntable, as
``make demo`` does, on a sphere resting on a plane of a few hundred vertices.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from prt_cli.imageio import read_image

REPO = Path(__file__).resolve().parents[1]


def prt_command() -> list[str]:
    exe = Path(sys.executable).with_name("prt")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "prt_cli.cli"]


def run(*args) -> subprocess.CompletedProcess:
    res = subprocess.run(prt_command() + [str(a) for a in args], capture_output=True, text=True)
    assert res.returncode == 0, f"prt {' '.join(map(str, args))} failed:\n{res.stderr}"
    assert "Traceback" not in res.stderr
    return res


def load_make_scenes():
    spec = importlib.util.spec_from_file_location("make_scenes", REPO / "scenes" / "make_scenes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    d = tmp_path_factory.mktemp("demo")
    scenes = load_make_scenes()
    mesh = d / "sphere_on_plane.obj"
    scenes.write_obj(mesh, *scenes.sphere_on_plane(subdivisions=2, plane_n=20), "tiny test scene")
    run("sky", "-o", d / "sky.exr", "--width", 64, "--sun-elevation", 40)
    run("project", d / "sky.exr", "-o", d / "light.npz", "--bands", 4)
    camera = ["--camera-origin", "0,3,5", "--camera-target", "0,0.5,0", "--fov", 55,
              "--width", 64, "--height", 48, "--spp", 2, "--background", "color:0,0,0"]
    for mode in ("unshadowed", "shadowed", "interreflected"):
        run("bake", mesh, "-o", d / f"{mode}.prt.npz", "--mode", mode, "--bands", 4,
            "--samples", 128, "--bounces", 1, "--seed", 3)
        run("render", mesh, "--transport", d / f"{mode}.prt.npz", "--light", d / "light.npz",
            "-o", d / f"{mode}.exr", *camera)
    turntable = d / "turntable"
    turntable.mkdir()
    run("render", mesh, "--transport", d / "shadowed.prt.npz", "--light", d / "light.npz",
        "-o", turntable / "frame.png", "--frames", 4, "--spin-axis", "y", "--exposure", -5,
        *camera)
    return d


def test_every_step_wrote_its_file(pipeline):
    for name in ("sky.exr", "light.npz", "unshadowed.prt.npz", "shadowed.prt.npz",
                 "interreflected.prt.npz", "unshadowed.exr", "shadowed.exr", "interreflected.exr"):
        assert (pipeline / name).stat().st_size > 0, name
    frames = sorted((pipeline / "turntable").glob("frame_*.png"))
    assert [f.name for f in frames] == [f"frame_{i:04d}.png" for i in range(4)]


def test_shadowed_is_darker_where_geometry_occludes(pipeline):
    un = read_image(pipeline / "unshadowed.exr")[..., :3].mean(axis=2)
    sh = read_image(pipeline / "shadowed.exr")[..., :3].mean(axis=2)
    covered = un > 1e-6
    ratio = sh[covered] / un[covered]
    # Visibility only removes light: no pixel brighter beyond sampling noise (128 samples).
    assert np.quantile(ratio, 0.99) <= 1.05
    # The contact region under the sphere and its self-occluded side lose much of their light.
    assert np.mean(ratio < 0.75) > 0.05
    # Interreflection adds light back on top of the shadowed result.
    ir = read_image(pipeline / "interreflected.exr")[..., :3].mean(axis=2)
    assert ir[covered].mean() > sh[covered].mean()


def test_rotating_light_changes_the_frames(pipeline):
    # (--exposure -5: a sunlit surface of `prt sky` is ~20, white in a PNG without it)
    frames = [read_image(p) for p in sorted((pipeline / "turntable").glob("frame_*.png"))]
    for a, b in zip(frames, frames[1:]):
        assert np.abs(a - b).mean() > 1e-3


def test_failed_step_leaves_no_target(pipeline, tmp_path):
    bad = tmp_path / "broken.obj"
    bad.write_text("this is not a mesh\n")
    out = tmp_path / "broken.prt.npz"
    res = subprocess.run(prt_command() + ["bake", str(bad), "-o", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "broken.obj" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make not installed")
def test_prt_mk_rules_from_a_users_makefile(tmp_path):
    # The README's snippet: including prt.mk keeps the user's `all` as the default goal, and
    # the pattern rules chain env map → light, mesh → transport, both → image.
    (tmp_path / "models").mkdir()
    (tmp_path / "hdri").mkdir()
    (tmp_path / "models" / "teapot.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "hdri" / "studio.hdr").write_bytes(b"")
    (tmp_path / "Makefile").write_text(
        "PRT := prt\nMESHDIR := models\nENVDIR := hdri\nLIGHT := out/studio.light.npz\n"
        f"include {REPO / 'prt.mk'}\n"
        "all: out/teapot.shadowed.png\n")
    res = subprocess.run(["make", "-n"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = [l for l in res.stdout.splitlines() if l.startswith("prt ")]
    assert any(l.startswith("prt project hdri/studio.hdr -o out/studio.light.npz") for l in lines)
    assert any(l.startswith("prt bake models/teapot.obj -o out/teapot.shadowed.prt.npz "
                            "--mode shadowed") for l in lines)
    assert any(l.startswith("prt render models/teapot.obj --transport "
                            "out/teapot.shadowed.prt.npz --light out/studio.light.npz "
                            "-o out/teapot.shadowed.png") for l in lines)


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make not installed")
def test_prt_mk_takes_every_mesh_and_map_format_prt_reads(tmp_path):
    # A .ply mesh and a .png map find their rules too; an .obj beside a .ply of the same name
    # wins (the documented search order), and a missing source is make's own "no rule" error.
    (tmp_path / "models").mkdir()
    (tmp_path / "hdri").mkdir()
    (tmp_path / "models" / "bunny.ply").write_text("ply\n")
    (tmp_path / "models" / "cube.ply").write_text("ply\n")
    (tmp_path / "models" / "cube.obj").write_text("v 0 0 0\n")
    (tmp_path / "hdri" / "room.png").write_bytes(b"")
    (tmp_path / "Makefile").write_text(
        "PRT := prt\nMESHDIR := models\nENVDIR := hdri\nLIGHT := out/room.light.npz\n"
        f"include {REPO / 'prt.mk'}\n"
        "all: out/bunny.interreflected.exr out/cube.unshadowed.png\n"
        "missing: out/nothing.shadowed.png\n")
    res = subprocess.run(["make", "-n"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = [l for l in res.stdout.splitlines() if l.startswith("prt ")]
    assert any(l.startswith("prt project hdri/room.png -o out/room.light.npz") for l in lines)
    assert any(l.startswith("prt bake models/bunny.ply -o out/bunny.interreflected.prt.npz "
                            "--mode interreflected") for l in lines)
    assert any(l.startswith("prt render models/bunny.ply --transport "
                            "out/bunny.interreflected.prt.npz --light out/room.light.npz "
                            "-o out/bunny.interreflected.exr") for l in lines)
    assert any(l.startswith("prt bake models/cube.obj ") for l in lines)
    res = subprocess.run(["make", "-n", "missing"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode != 0 and "nothing" in res.stderr


FAKE_PRT = """#!/bin/sh
# Stands in for prt: logs its arguments and creates the -o target.
echo "$*" >> "$(dirname "$0")/calls.log"
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then mkdir -p "$(dirname "$2")"; : > "$2"; fi
  shift
done
"""


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make not installed")
def test_prt_mk_knobs_rebuild_what_they_change_and_nothing_else(tmp_path):
    """Each step's options are a prerequisite of its output: a knob rebuilds the steps that
    pass it (BANDS: all three; SPP: the render), an unchanged run rebuilds nothing, and
    --bounces reaches only an interreflected bake."""
    import os
    import time

    (tmp_path / "models").mkdir()
    (tmp_path / "hdri").mkdir()
    (tmp_path / "models" / "pot.obj").write_text("v 0 0 0\n")
    (tmp_path / "hdri" / "sky.hdr").write_bytes(b"")
    fake = tmp_path / "fakeprt"
    fake.write_text(FAKE_PRT)
    fake.chmod(0o755)
    (tmp_path / "Makefile").write_text(
        f"PRT := {fake}\nMESHDIR := models\nENVDIR := hdri\nLIGHT := out/sky.light.npz\n"
        f"include {REPO / 'prt.mk'}\n"
        "all: out/pot.shadowed.png out/pot.interreflected.png\n")
    log = tmp_path / "calls.log"

    def make(*knobs):
        log.write_text("")
        time.sleep(1.05)             # make compares whole-second times on some file systems
        res = subprocess.run(["make", *knobs], cwd=tmp_path, capture_output=True, text=True,
                             env={**os.environ, "MAKEFLAGS": ""})
        assert res.returncode == 0, res.stderr
        return [line.split()[0] for line in log.read_text().splitlines()], log.read_text()

    steps, text = make()
    assert sorted(steps) == ["bake", "bake", "project", "render", "render"]
    shadowed = [ln for ln in text.splitlines() if "--mode shadowed" in ln][0]
    inter = [ln for ln in text.splitlines() if "--mode interreflected" in ln][0]
    assert "--bounces" not in shadowed and "--bounces 2" in inter
    assert "--bands 6" in shadowed
    assert make()[0] == []
    assert sorted(make("SPP=8")[0]) == ["render", "render"]
    assert make("SPP=8")[0] == []
    assert sorted(make("SPP=8", "BOUNCES=3")[0]) == ["bake", "render"]
    assert sorted(make("SPP=8", "BOUNCES=3", "BANDS=8")[0]) == ["bake", "bake", "project",
                                                                 "render", "render"]
