"""Print the CPCA table of docs/accuracy.md: compression ratio, reconstruction error and image
error against the uncompressed glossy render, for a few (K clusters, N components).

    .venv/bin/python docs/make_cpca_table.py [--samples 512] [--bands 6] [--exponent 11]

The scene is the demo's (the knot over its ground plane, :func:`prt_cli.scenes.knot_on_plane`,
``make demo``'s camera), glossy bake at ``--bands`` with ``--samples`` rays per vertex, lit by
the demo's sky (``prt sky --width 512 --sun-elevation 30 --sun-azimuth 150``) projected with
no light split off (everything goes through the transfer, which is what CPCA approximates).
Columns: the ratio of the raw float32 visibility to the CPCA members' bytes; the relative RMS
Frobenius error of the matrices M_p (the file's ``cpca_error``); the relative RMS error over
the covered pixels of the glossy term alone (kd = 0, ks = 1) and of the whole image (the
demo's albedo, ks 0.3), both against the uncompressed render of the same bake. Rows with
float16 storage of the raw visibility come first for scale.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import render as R  # noqa: E402
from prt_cli import scenes, transport  # noqa: E402
from prt_cli.formats import Transport, load_lighting  # noqa: E402
from prt_cli.transport import cpca  # noqa: E402

SETTINGS = [(16, 4), (32, 4), (32, 8), (64, 8), (128, 8), (64, 16), (256, 16)]
WIDTH, HEIGHT = 480, 300
CAMERA = ((0.0, 1.9, 6.8), (0.0, 0.45, 0.0), (0.0, 1.0, 0.0), 52.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--bands", type=int, default=6)
    ap.add_argument("--exponent", type=float, default=11.0)
    args = ap.parse_args()
    nb = args.bands
    with tempfile.TemporaryDirectory() as d:
        sky, light = Path(d) / "sky.exr", Path(d) / "sky.npz"
        prt = [sys.executable, "-m", "prt_cli.cli", "-q"]
        subprocess.run([*prt, "sky", "-o", sky, "--width", "512", "--sun-elevation", "30",
                        "--sun-azimuth", "150"], check=True)
        subprocess.run([*prt, "project", sky, "-o", light, "--bands", str(nb), "--lights",
                        "0"], check=True)
        lighting = load_lighting(light)
    v, f, n = scenes.knot_on_plane()
    mesh = scenes.to_mesh(v, f, n, albedo=0.8)
    baked = transport.bake(mesh, "glossy", nb, args.samples, seed=1)
    vis = baked.arrays["visibility"]
    cam = R.look_at(*CAMERA)

    def images(arrays, kind):
        t = Transport(baked.transport, {"kind": kind, "mode": "glossy"}, None, arrays)
        out = []
        for albedo, ks in (((0, 0, 0), (1, 1, 1)), ((0.8, 0.8, 0.8), (0.3, 0.3, 0.3))):
            with R.Renderer(mesh, t, albedo=albedo,
                            shading={"specular": ks, "exponent": args.exponent}) as r:
                out.append(r.render(lighting.coeffs, cam, WIDTH, HEIGHT,
                                    background="transparent").image)
        return out

    ref = images({"visibility": vis}, "glossy")
    covered = ref[0][..., 3] > 0.999

    def image_error(got, want):
        d = got[..., :3][covered] - want[..., :3][covered]
        return float(np.sqrt(np.mean(d ** 2)) / np.sqrt(np.mean(want[..., :3][covered] ** 2)))

    raw = vis.astype(np.float32).nbytes
    print(f"knot on a plane, {mesh.n_vertices} vertices, {nb} bands, {args.samples} samples, "
          f"s = {args.exponent:g}, {WIDTH}x{HEIGHT}; raw visibility {raw / 1e6:.2f} MB "
          f"(float32)\n")
    print("| K:N | size | ratio | matrix error | glossy term error | image error |")
    print("|---|---|---|---|---|---|")
    half = images({"visibility": vis.astype(np.float16)}, "glossy")
    print(f"| raw float16 | {raw / 2e6:.2f} MB | 2.0 | {relative_f16(vis, nb):.2e} | "
          f"{image_error(half[0], ref[0]):.2e} | {image_error(half[1], ref[1]):.2e} |")
    for k, n_comp in SETTINGS:
        c = cpca.compress(vis, nb, k, n_comp, seed=1)
        size = sum(a.nbytes for a in c.arrays.values())
        got = images(c.arrays, "glossy-cpca")
        print(f"| {k}:{n_comp} | {size / 1e6:.2f} MB | {raw / size:.1f} | {c.error:.4f} | "
              f"{image_error(got[0], ref[0]):.4f} | {image_error(got[1], ref[1]):.4f} |")


def relative_f16(vis, nb) -> float:
    """The relative RMS Frobenius error of the matrices stored through float16."""
    lower = cpca.frobenius_factor(nb)
    x = vis.astype(np.float64)
    e = (vis.astype(np.float16).astype(np.float64) - x) @ lower
    return float(np.sqrt(np.sum(e * e) / np.sum((x @ lower) ** 2)))


if __name__ == "__main__":
    main()
