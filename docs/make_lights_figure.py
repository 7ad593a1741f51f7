"""Make docs/lights_before_after.png and the accuracy table of docs/accuracy.md (split lights).

    .venv/bin/python docs/make_lights_figure.py [--table] [--samples 256]

The picture: the demo scene (the knot over its ground plane, ``make demo``'s camera) under the
demo's sky (``prt sky --width 512 --sun-elevation 30 --sun-azimuth 150``), 6 bands, shadowed
transport of 512 samples: pure SH | the sun split off and shadowed with rays | an independent
brute-force Monte Carlo rendering of the whole map (tests/mc_reference.py: Embree and numpy
only), each labelled with its 4×4-block relative RMSE against the reference.

``--table``: the same measurement on the real maps of ../shared/assets/envmaps (the accuracy
scene of tests/test_lights_accuracy.py, a blob over a plane, 160×120) at 3 and 6 bands, with
and without the split, printed as a Markdown table.

``--interreflection``: the same scene at 128×96, interreflected bake (6 bands, 512 samples, 2
bounces) against the reference as a path tracer with 2 bounces, SH only / split with the
transport's direct part kept / split without it (the lights' bounce light lost).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from mc_reference import blob_on_plane, block_relative_rmse, reference_image  # noqa: E402
from prt_cli import formats, scenes, transport  # noqa: E402
from prt_cli import render as R  # noqa: E402
from prt_cli.envmap import load_envmap, project_file  # noqa: E402
from prt_cli.imageio import write_image  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
EXPOSURE = -5.5          # the demo's


def render_pair(mesh, t, path, bands, camera, w, h):
    """{lights: image} for pure SH (0) and the split (auto)."""
    out = {}
    for lights in (0, "auto"):
        p = project_file(path, bands, lights=lights)
        lit = formats.Lighting(p.coeffs, p.meta, None, p.lights)
        out[lights] = R.render(mesh, t, lit, camera, w, h, spp=1).image[..., :3]
    return out


def figure(samples: int, out: Path) -> None:
    from prt_cli.sky import SkyParams, make_sky

    sys.path.insert(0, str(REPO / "scenes"))
    from montage import montage

    w, h = 480, 300
    mesh = scenes.to_mesh(*scenes.knot_on_plane())
    camera = R.look_at((0, 1.9, 6.8), (0, 0.45, 0), fov=52)
    t = transport.bake(mesh, "shadowed", 6, 512, seed=1).transport
    with tempfile.TemporaryDirectory() as d:
        sky = Path(d) / "sky.exr"
        write_image(sky, make_sky(512, SkyParams(30, 150))[0])
        ref, cover = reference_image(mesh, load_envmap(sky).image, camera, w, h, samples)
        images = render_pair(mesh, t, sky, 6, camera, w, h)
        err = {k: block_relative_rmse(v, ref, cover) for k, v in images.items()}
        paths = []
        for name, img in (("sh", images[0]), ("split", images["auto"]), ("ref", ref)):
            p = Path(d) / f"{name}.png"
            write_image(p, np.where(cover[..., None], img, 0.0).astype(np.float32),
                        exposure=EXPOSURE, tonemap="aces")
            paths.append(p)
        labels = [f"SH only, 6 bands: {err[0]:.1%} error",
                  f"sun split off + 6-band SH: {err['auto']:.1%} error",
                  f"Monte Carlo reference ({samples} samples/pixel)"]
        montage(paths, labels, out)
    print(f"wrote {out}: 4x4-block relative RMSE, pure SH {err[0]:.2%}, split {err['auto']:.2%}")


def table(samples: int) -> None:
    w, h = 160, 120
    mesh, camera = blob_on_plane()
    t = transport.bake(mesh, "shadowed", 6, 512, seed=1).transport
    print("| map | lights (auto) | SH only, 3 bands | split, 3 bands | SH only, 6 bands | "
          "split, 6 bands | reference noise |")
    print("|---|---|---|---|---|---|---|")
    for name in ("sky.hdr", "winter_sky_1k.hdr", "studio.hdr", "apartment.hdr"):
        path = ASSETS / "envmaps" / name
        if not path.exists():
            print(f"| {name} | (not found) |")
            continue
        env = load_envmap(path)
        ref, cover = reference_image(mesh, env.image, camera, w, h, samples, seed=0)
        ref2, _ = reference_image(mesh, env.image, camera, w, h, samples, seed=1)
        noise = block_relative_rmse(ref2, ref, cover) / np.sqrt(2)
        row = []
        for bands in (3, 6):
            images = render_pair(mesh, t, path, bands, camera, w, h)
            row += [block_relative_rmse(images[k], ref, cover) for k in (0, "auto")]
        k = len(project_file(path, 1).lights)
        print(f"| {name} | {k} | " + " | ".join(f"{e:.2%}" for e in row)
              + f" | {noise:.2%} |")


def interreflection(samples: int) -> None:
    w, h = 128, 96
    mesh, camera = blob_on_plane()
    baked = transport.bake(mesh, "interreflected", 6, 512, bounces=2, seed=1)
    meta = {"mode": "interreflected", "bounces": 2}
    kept = formats.Transport(baked.transport, meta, None, baked.arrays)
    lost = formats.Transport(baked.transport, meta, "old.prt.npz")
    print("| map | SH only | split, direct part kept | split, without it (lights' bounce "
          "lost) | reference noise |")
    print("|---|---|---|---|---|")
    for name in ("sky.hdr", "winter_sky_1k.hdr", "studio.hdr", "apartment.hdr"):
        path = ASSETS / "envmaps" / name
        if not path.exists():
            print(f"| {name} | (not found) |")
            continue
        img = load_envmap(path).image
        ref, cover = reference_image(mesh, img, camera, w, h, samples, 0, bounces=2, paths=64)
        ref2, _ = reference_image(mesh, img, camera, w, h, samples, 1, bounces=2, paths=64)
        noise = block_relative_rmse(ref2, ref, cover) / np.sqrt(2)
        errors = []
        for lights, t in ((0, kept), ("auto", kept), ("auto", lost)):
            p = project_file(path, 6, lights=lights)
            lit = formats.Lighting(p.coeffs, p.meta, None, p.lights)
            errors.append(block_relative_rmse(R.render(mesh, t, lit, camera, w, h)
                                              .image[..., :3], ref, cover))
        print(f"| {name} | " + " | ".join(f"{e:.2%}" for e in errors) + f" | {noise:.2%} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--interreflection", action="store_true")
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("-o", "--output", default=str(REPO / "docs" / "lights_before_after.png"))
    args = ap.parse_args()
    if args.table:
        table(args.samples)
    elif args.interreflection:
        interreflection(args.samples)
    else:
        figure(args.samples, Path(args.output))


if __name__ == "__main__":
    main()
