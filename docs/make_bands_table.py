"""The default band count, measured: accuracy against an independent reference, bake time and
file size per band count (the table of docs/accuracy.md, "One default band count").

    .venv/bin/python docs/make_bands_table.py [--samples 256] [--repeats 3]

The scene: the Stanford bunny (../shared/assets/meshes/stanford-bunny.obj, 35,947 vertices)
standing on a 64×64-quad ground plane twice its width, under apartment.hdr (a soft indoor map:
no light is split off it, so every band of the difference is the SH's own), seen at 160×120
from the front and above. For each band count n the map is projected with `prt project
--bands n` and the scene baked shadowed with `prt bake --bands n` (256 rays per vertex, the
default), rendered at 1 spp, and compared with a brute-force Monte Carlo rendering of the map
itself (tests/mc_reference.py: Embree and numpy, none of prt's projection, transport or
shading) by the 4×4-block relative RMSE over the pixels the mesh covers; "3 / 4" is the mixed
default before one band count was chosen (project 3, bake 4: rendered with 3). The reference's
own noise is the RMSE between two independent references / √2. Bake times are the medians of
``--repeats`` bakes, as CPU seconds summed over the bake's threads (what the bake costs, and
less disturbed than wall time by other work on the machine, whose load is printed) and as
wall seconds; the file size is that of the transport file prt writes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from mc_reference import block_relative_rmse, reference_image  # noqa: E402
from prt_cli import formats, scenes, transport  # noqa: E402
from prt_cli import render as R  # noqa: E402
from prt_cli.envmap import load_envmap, project_file  # noqa: E402
from prt_cli.meshio import load_mesh  # noqa: E402

ASSETS = Path(os.environ.get("PRT_ASSETS", REPO.parent / "shared" / "assets"))
BAND_COUNTS = ((3, 4), 3, 4, 6, 8, 10, 12)


def bunny_on_ground():
    """The bunny (its file's vertices, albedo 0.8) on a square ground plane under it, and the
    camera that sees both."""
    bunny = load_mesh(ASSETS / "meshes" / "stanford-bunny.obj")
    v = bunny.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    size = 2.0 * float(max(hi[0] - lo[0], hi[2] - lo[2]))
    pv, pf, pn = scenes.plane_part(64, size, 0.0)
    pv = pv + [centre[0], lo[1], centre[2]]
    mesh = scenes.to_mesh(*scenes.merge((v, bunny.faces, bunny.normals), (pv, pf, pn)),
                          albedo=0.8)
    camera = R.look_at(centre + [0.0, 0.45 * size, 1.1 * size], centre - [0, 0.1 * size, 0],
                       fov=45.0)
    return mesh, camera


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=256, help="reference samples per pixel")
    ap.add_argument("--repeats", type=int, default=3, help="bakes per band count (median)")
    args = ap.parse_args()
    path = ASSETS / "envmaps" / "apartment.hdr"
    w, h = 160, 120
    mesh, camera = bunny_on_ground()
    env = load_envmap(path)
    ref, cover = reference_image(mesh, env.image, camera, w, h, args.samples, seed=0)
    ref2, _ = reference_image(mesh, env.image, camera, w, h, args.samples, seed=1)
    noise = block_relative_rmse(ref2, ref, cover) / np.sqrt(2)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"{mesh.n_vertices} vertices; reference noise {noise:.2%}")
    print("| bands (project / bake) | error vs reference | bake CPU (s) | bake wall (s) | "
          "transport file |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for n in BAND_COUNTS:
            n_light, n_bake = n if isinstance(n, tuple) else (n, n)
            times, cpu = [], []
            for k in range(args.repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                baked = transport.bake(mesh, "shadowed", n_bake, 256, seed=1)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            out = Path(d) / f"t{n_bake}.prt.npz"
            formats.save_transport(out, baked.transport, baked.meta, arrays=baked.arrays)
            p = project_file(path, n_light)
            lit = formats.Lighting(p.coeffs, p.meta, None, p.lights)
            img = R.render(mesh, baked.transport, lit, camera, w, h,
                           background="color:0,0,0").image[..., :3]
            err = block_relative_rmse(img, ref, cover)
            label = f"{n_light} / {n_bake}" if n_light != n_bake else f"{n_bake}"
            print(f"| {label} | {err:.2%} | {statistics.median(cpu):.2f} | "
                  f"{statistics.median(times):.2f} | {out.stat().st_size / 2 ** 20:.1f} MiB |",
                  flush=True)


if __name__ == "__main__":
    main()
