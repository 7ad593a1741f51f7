"""Benchmark of the lights' indirect part (``prt bake --light-bands``): what carrying the
bounce light of split-off lights at more bands costs, against the same bake without it, and
what the alternative measured beside it — a render-time gather of the lights' direct light
through the bake's gather matrix — would cost.

    .venv/bin/python bench/bench_light_bands.py [--mesh MESH] [--bands 6] [--samples 512]
                                               [--light-bands 12,16] [--repeats 3]

For each --light-bands b (0 = none): the bake's wall time (interreflected, 2 bounces; median
of --repeats, alternated so that all see the same load), the file's size, and one frame's
shading setup (the per-vertex products a frame with a light does: ``DiffuseShader.frame``).
Then the gather alternative: its matrix's stored entries (what a file would have to keep) and
the closest-hit rays a frame would have to trace instead (one per vertex and sample).

The mesh defaults to the sunlit room of the accuracy test (tests/mc_reference.py: 4,247
vertices); ``--mesh`` takes any mesh file (the dragon of ../shared/assets, say).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from prt_cli import formats, transport  # noqa: E402
from prt_cli.lights import Lights  # noqa: E402
from prt_cli.render.shading import DiffuseShader  # noqa: E402
from prt_cli.render.surface import resolve_surface  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=None)
    ap.add_argument("--bands", type=int, default=6)
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--light-bands", default="12,16")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.mesh:
        from prt_cli.meshio import load_mesh

        mesh, name = load_mesh(args.mesh), Path(args.mesh).name
    else:
        from mc_reference import sunlit_room

        mesh, name = sunlit_room()[0], "the sunlit room"
    choices = [0] + [int(b) for b in args.light_bands.split(",")]
    sun = Lights(np.array([[-0.378, 0.743, 0.552]]) / np.linalg.norm([-0.378, 0.743, 0.552]),
                 np.array([[3e4, 2.8e4, 2.5e4]]), np.array([6.8e-5]))
    coeffs = np.zeros((args.bands ** 2, 3))
    coeffs[0] = 1.0
    times = {b: [] for b in choices}
    frames = {b: [] for b in choices}
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for b in choices:
                t0 = time.perf_counter()
                res = transport.bake(mesh, "interreflected", args.bands, args.samples,
                                     bounces=2, seed=0, light_bands=b)
                times[b].append(time.perf_counter() - t0)
                path = Path(tmp) / f"t{b}.npz"
                formats.save_transport(path, res.transport, res.meta, arrays=res.arrays)
                sizes[b] = path.stat().st_size
                t = formats.Transport(res.transport, res.meta, None, res.arrays)
                shader = DiffuseShader(resolve_surface(mesh), t)
                t0 = time.perf_counter()
                shader.frame(coeffs, None, sun)
                frames[b].append(time.perf_counter() - t0)
    print(f"{name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces; {args.bands} bands, "
          f"{args.samples} samples, 2 bounces; medians of {args.repeats}")
    base = statistics.median(times[0])
    for b in choices:
        tb, tf = statistics.median(times[b]), statistics.median(frames[b])
        label = "none" if b == 0 else f"{b:2d} bands"
        print(f"  --light-bands {label:9s}: bake {tb:6.2f} s ({tb / base:4.2f}x), file "
              f"{sizes[b] / 1e6:7.2f} MB ({sizes[b] / sizes[0]:5.1f}x), frame setup "
              f"{1e3 * tf:6.2f} ms")
    from prt_cli.transport.local import trace_direct

    _, g, rays = trace_direct(mesh, 1, args.samples, seed=0, gather=True)
    print(f"  render-time gather instead: a gather matrix of {g.nnz:,} entries "
          f"({g.nnz * 8 / 1e6:.0f} MB as float32 + int32) in the file, or {rays:,} closest-hit "
          f"rays per frame to trace it again")


if __name__ == "__main__":
    main()
