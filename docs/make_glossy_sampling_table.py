"""Print the glossy bake's sampling quality per ray for docs/accuracy.md: the RMSE of the
diffuse part a glossy bake holds, and of a shadowed bake, against a shadowed bake of many
rays per vertex.

    .venv/bin/python docs/make_glossy_sampling_table.py [--samples 64,256,1024]
                                                        [--reference 16384] [--bands 6]

The scene is a sphere resting on a plane (:func:`prt_cli.scenes.sphere_on_plane` (3, 24):
1,218 vertices, the sphere's contact shadow on the plane). The glossy bake traces a uniform
lattice over the hemisphere (the visibility it projects needs every direction), the shadowed
bake a cosine-weighted one; both start from the same vertices with the same seed. RMSE over
every vertex and coefficient, in units of T (T₀₀ of an unoccluded vertex is Y₀₀ = 0.282).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import scenes, transport  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", default="64,256,1024", help="rays per vertex of the bakes")
    ap.add_argument("--reference", type=int, default=16384, help="rays of the reference")
    ap.add_argument("--bands", type=int, default=6)
    args = ap.parse_args()
    mesh = scenes.to_mesh(*scenes.sphere_on_plane(3, 24), albedo=0.8)
    ref = transport.bake(mesh, "shadowed", args.bands, args.reference, seed=7).transport
    print(f"{mesh.n_vertices} vertices, {args.bands} bands, reference: shadowed, "
          f"{args.reference} rays per vertex")
    print(f"  {'rays':>5s} {'glossy (diffuse part)':>22s} {'shadowed':>10s}")
    for n in (int(x) for x in args.samples.split(",")):
        glossy = transport.bake(mesh, "glossy", args.bands, n, seed=1).transport
        shadowed = transport.bake(mesh, "shadowed", args.bands, n, seed=1).transport
        rmse = [float(np.sqrt(np.mean((t - ref) ** 2))) for t in (glossy, shadowed)]
        print(f"  {n:5d} {rmse[0]:22.3e} {rmse[1]:10.3e}", flush=True)


if __name__ == "__main__":
    main()
