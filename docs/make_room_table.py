"""The sunlit-room table of docs/accuracy.md: how the bounce light of a sun split off the map
reaches the image, against an independent path tracer (tests/mc_reference.py).

    .venv/bin/python docs/make_room_table.py [--bands 6,8] [--samples 1024]
                                             [--light-bands 8,12,16] [--width 128]

The room is tests/mc_reference.py's ``sunlit_room`` under ../shared/assets/envmaps/sky.hdr
(its sun split off by prt project's rule); the reference renders, with two seeds each, the
whole map, the sun alone (the map minus the residual) and the residual sky, 2 bounces (the
window sampled besides the map: ``Portal``). For each band count: the sun's light and the
whole image with the lights' bounce light through nothing, through T − T⁰ at the transport's
bands, through ``--light-bands b``, and through a render-time gather of the lights' direct
light at the vertices with the bake's gather matrix (the alternative measured). Takes a few
minutes (the references).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import mc_reference as M  # noqa: E402
from prt_cli import formats, transport  # noqa: E402
from prt_cli import render as R  # noqa: E402
from prt_cli.envmap import load_envmap, project_file  # noqa: E402
from prt_cli.render.lights import direct_light_at_vertices  # noqa: E402
from prt_cli.transport.local import trace_direct  # noqa: E402

SKY = REPO.parent / "shared" / "assets" / "envmaps" / "sky.hdr"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bands", default="6,8")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--light-bands", default="8,12,16")
    ap.add_argument("--width", type=int, default=128)
    args = ap.parse_args()
    if not SKY.exists():
        print(f"skip: {SKY} not found")
        return
    w = args.width
    h = w * 3 // 4
    mesh, camera, portal = M.sunlit_room()
    split = project_file(SKY, 6, lights="auto")
    full = load_envmap(SKY).image
    maps = {"whole": full, "sun": full - split.split.env.image, "sky": split.split.env.image}
    cover = np.ones((h, w), bool)
    refs, noise = {}, {}
    for name, m in maps.items():
        t0 = time.perf_counter()
        sun = name == "sun"
        pair = [M.reference_image(mesh, m, camera, w, h, samples=64 if sun else 256, seed=s,
                                  bounces=2, paths=64, bounce_samples=2 if sun else 4,
                                  portal=None if sun else portal)[0] for s in (0, 1)]
        refs[name] = (pair[0] + pair[1]) / 2
        noise[name] = M.block_relative_rmse(pair[0], pair[1], cover) / 2
        print(f"reference {name}: noise {100 * noise[name]:.2f} %, "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)

    def err(img, name):
        return M.block_relative_rmse(img, refs[name], cover)

    meta = {"mode": "interreflected", "bounces": 2}
    _, gather, _ = trace_direct(mesh, 1, args.samples, seed=1, gather=True)
    rows = {}
    for nb in (int(b) for b in args.bands.split(",")):
        p = project_file(SKY, nb, lights="auto")
        zero = np.zeros((nb * nb, 3))
        sun_only = formats.Lighting(zero, p.meta, None, p.lights)
        whole = formats.Lighting(p.coeffs, p.meta, None, p.lights)
        base = transport.bake(mesh, "interreflected", nb, args.samples, bounces=2, seed=1)

        def image(arrays, lighting, t=base):
            return R.render(mesh, formats.Transport(t.transport, meta, None, arrays), lighting,
                            camera, w, h).image[..., :3]

        sky_part = image({}, formats.Lighting(p.coeffs, p.meta))
        direct = image({}, sun_only)
        rows.setdefault("nothing (direct light only)", {})[nb] = (err(direct, "sun"), None)
        rows.setdefault("the transport's own bands, T − T⁰", {})[nb] = (
            err(image({"direct": base.direct}, sun_only), "sun"),
            err(image({"direct": base.direct}, whole), "whole"))
        for lb in (int(b) for b in args.light_bands.split(",")):
            t = transport.bake(mesh, "interreflected", nb, args.samples, bounces=2, seed=1,
                               light_bands=lb)
            rows.setdefault(f"--light-bands {lb}", {})[nb] = (
                err(image(t.arrays, sun_only, t), "sun"), err(image(t.arrays, whole, t), "whole"))
        e = direct_light_at_vertices(mesh, p.lights, samples=64)
        x1 = gather @ e
        bounce = x1 + gather @ (mesh.vertex_albedo * x1)
        gathered = R.render(mesh, bounce[:, None, :].astype(np.float32), np.ones((1, 3)),
                            camera, w, h).image[..., :3]
        rows.setdefault("a render-time gather of the lights' direct light", {})[nb] = (
            err(direct + gathered, "sun"), err(sky_part + direct + gathered, "whole"))
        rows.setdefault("(the sky's part alone, against the sky's reference)", {})[nb] = (
            None, err(sky_part, "sky"))
    bands = [int(b) for b in args.bands.split(",")]
    print(f"| the lights' bounce light through | the sun's light, {bands[0]} bands (noise "
          f"{100 * noise['sun']:.2f} %) | " + " | ".join(
              f"whole image, {b} bands (noise {100 * noise['whole']:.2f} %)" for b in bands)
          + " |")
    print("|---|---|" + "---|" * len(bands))
    for name, by in rows.items():
        sun = by[bands[0]][0]
        cells = ["" if by[b][1] is None else f"{100 * by[b][1]:.2f} %" for b in bands]
        print(f"| {name} | " + ("" if sun is None else f"{100 * sun:.2f} %") + " | "
              + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
