"""Benchmark of ``prt view``: frames in headless Chromium (WebGL2 on SwiftShader, the CPU) beside
``prt render``'s CPU time for the same image, measured in the same run.

    .venv/bin/python bench/bench_viewer.py [--sizes 100000,1000000] [--bands 6]
                                           [--width 800] [--height 600] [--frames 15]
                                           [--glossy-sizes 10000,100000] [--clusters 64,256]
                                           [--glossy-frames 7] [--bands32-size 10000]
                                           [--skip-diffuse]

For each mesh size (a wavy height field of about that many vertices, closed-form unshadowed
transport — the frame cost depends on the band count, not on how the transport was made):

1. the site: data-file size, bytes per vertex, and the time to lay it out and write it;
2. the page: load time (fetch + parse of the data file, per vertex) and the first frame
   (shaders, uploads, draw) as the page reports them;
3. frame time at W×H, median of ``--frames`` frames, each forced to completion with a
   1-pixel readPixels (SwiftShader does not wait in gl.finish): the camera orbiting (the
   vertex shader's Σ l·T for every vertex, raster, background), and the lighting turning
   (plus the exact SH rotation in JavaScript);
4. ``prt render`` of the same image on the same machine (all cores; medians of 3), i.e.
   what the viewer replaces for interactive use;
5. the same two frame times with a split-off sun on a shadowed transport (one shadow map,
   PCSS), and the light turning with the sun on an interreflected transport that keeps its
   direct part (the sun's bounce light: the radiance pass reads T⁰ too) — the same values
   labelled with each mode, since the cost depends on the path, not the values;
6. the exact SH rotation of a 16-band lighting in JavaScript, median of 200 (must be ≪ a
   frame).

Glossy transports (``--glossy-sizes``, default 10 k and 100 k vertices; ``--glossy-bands``, 6):
the same height field with a glossy transport — raw (each vertex's visibility at 2n − 1
bands, the closed form of an unoccluded surface) and CPCA (``--clusters`` 64,256 × 8
components; clusters and weights synthetic: a frame's cost depends on the vertices, bands,
clusters and components, not on the values) — camera orbit and light turning, the frame
split into its parts (each waited for): the radiance pass with the CPU's share of a lighting
change (the SH rotation and the glossy table G·l in JavaScript, issuing the passes), the
surface pass; the GPU textures each takes; beside the diffuse frames of the same mesh.

32 bands (``--bands32-size``, default 10 k vertices): the frame with a 32-band transport
(1,024 coefficients a vertex, random values) under a 32-band lighting, orbit and light turning,
and the exact 32-band SH rotation in JavaScript.

Per texel (``--texel-sizes``, default 512,2048; ``--texel-mesh`` vertices, default 10 k): the
height field with UVs over ``--texel-coverage`` (0.5) of an N×N atlas (one chart; the rows are
its covered texels, about coverage × N²), a ``diffuse-texel`` transport of random values (the
cost depends on the rows, the atlas and the bands), camera orbit and light turning, each frame
split into its parts — the radiance pass over the rows (per light change), the surface pass
(per fragment: 4 reads of the texel → row map, 4 of the rows' radiance) — and the GPU textures;
beside the per-vertex diffuse frames of the same mesh.

The README's screenshot (docs/viewer.png) is taken by the tests, which also check it equals
``prt render``: ``PRT_VIEWER_SCREENSHOT=docs/viewer.png .venv/bin/python -m pytest
tests/test_viewer_lights.py -k readme``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from prt_cli import render as R  # noqa: E402
from prt_cli import scenes  # noqa: E402
from prt_cli.formats import Lighting, Transport  # noqa: E402
from prt_cli.lights import Lights, direction_from_azimuth_elevation  # noqa: E402
from prt_cli.transport import bake_unshadowed  # noqa: E402
from prt_cli.viewer import build_view_data, check_limits, write_site  # noqa: E402
from prt_cli.viewer.headless import launch  # noqa: E402
from prt_cli.viewer.serve import ViewerServer  # noqa: E402


def height_field(n_vertices: int):
    """A wavy square of about ``n_vertices`` vertices: (Mesh)."""
    n = int(round(math.sqrt(n_vertices)))
    v, f = scenes.grid(n, 4.0)
    v[:, 1] = 0.15 * np.sin(3.0 * v[:, 0]) * np.cos(2.0 * v[:, 2])
    return scenes.to_mesh(v, f)


def lighting(n_bands: int, seed: int = 0) -> Lighting:
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(n_bands * n_bands, 3)) * 0.3
    c[0] += math.sqrt(4 * math.pi)
    return Lighting(c)


def open_page(context, url, timeout_ms=600000):
    page = context.new_page()
    page.goto(url)
    page.wait_for_function("window.prtReady || window.prtError", timeout=timeout_ms)
    err = page.evaluate("window.prtError")
    if err:
        raise RuntimeError(f"the page failed: {err}")
    return page


#: The direction the benchmarks' camera looks at the mesh from.
VIEW = (0.3, 0.8, 0.6)


def bench_camera(renderer, args):
    """The camera of every benchmark page: the mesh's bounding sphere framed from VIEW."""
    return R.frame_bounding_sphere(renderer.vertices, args.width, args.height, view=VIEW)


def orbit_and_turn(page, frames: int):
    """(camera-orbit timings, light-turning timings) of ``frames`` frames each on ``page``."""
    return (page.evaluate(f"prtView.benchmark({frames}, 'camera')"),
            page.evaluate(f"prtView.benchmark({frames}, 'light')"))


def site(context, server, root, name, renderer, transport, lightings, camera, args):
    """Write one site (``transport``, ``lightings`` [(Lighting, name)]) and open its page:
    (page, data-file bytes, seconds to lay out and write)."""
    t0 = time.perf_counter()
    data = build_view_data(renderer.surface, [(transport, f"{name}.prt.npz")], lightings,
                           camera=camera, width=args.width, height=args.height,
                           background=R.parse_background("sh"))
    check_limits(data)
    size = write_site(root / name, data, force=True)
    return open_page(context, f"{server.url}{name}/index.html"), size, time.perf_counter() - t0


def bench_size(context, server, root, n_vertices, args):
    mesh = height_field(n_vertices)
    values = bake_unshadowed(mesh, args.bands)
    # The frame cost depends on the bands and on which path the page takes, not on the
    # values: the same closed-form transport, labelled with the mode that selects each path
    # (prt render's shader decides it from the mode and the members, and so does the page).
    meta = {"fingerprint": mesh.fingerprint}
    t = Transport(values, {**meta, "mode": "unshadowed"})
    shadowed = Transport(values, {**meta, "mode": "shadowed"})
    bounce = Transport(values, {**meta, "mode": "interreflected", "bounces": 1},
                       arrays={"direct": 0.9 * values})
    sun = Lights(direction_from_azimuth_elevation(40.0, 50.0), [[2.0e4] * 3], [6.8e-5])  # 0.27°
    lights = [lighting(args.bands), lighting(16, 1)]
    with_sun = [(Lighting(lighting(args.bands).coeffs, lights=sun), "bench-sun.npz")]
    renderer = R.Renderer(mesh, t)
    camera = bench_camera(renderer, args)
    name = f"bench{n_vertices}"

    page, size, t_write = site(context, server, root, name, renderer, t,
                               [(lights[0], "bench.npz"), (lights[1], "bench16.npz")], camera,
                               args)
    timings = page.evaluate("prtView.timings")
    page.evaluate("prtView.benchmark(3, 'camera')")             # warm-up
    cam, light = orbit_and_turn(page, args.frames)
    page.evaluate("(s) => prtView.set(s)", {"lighting": 1})
    rot16 = page.evaluate("prtView.rotationCost(200, 1)")
    page.close()
    # a split-off sun on a shadowed transport: the shadow map and its filter
    page, _, _ = site(context, server, root, f"{name}-sun", renderer, shadowed, with_sun,
                      camera, args)
    sun_cam, sun_light = orbit_and_turn(page, args.frames)
    page.close()
    # the same on an interreflected transport with T⁰: the sun's bounce light, a second set
    # of texel reads in the radiance pass when the light turns
    page, bounce_size, _ = site(context, server, root, f"{name}-bounce", renderer, bounce,
                                with_sun, camera, args)
    bounce_light = page.evaluate(f"prtView.benchmark({args.frames}, 'light')")
    page.close()

    cpu = []
    with renderer:
        for _ in range(3):
            res = renderer.render(lights[0], camera, args.width, args.height, background="sh")
            cpu.append(res.timings["total"])
    v = mesh.n_vertices
    return {
        "vertices": v, "triangles": mesh.n_faces, "bytes": size, "write_s": t_write,
        "bounce_bytes": bounce_size,
        "load_ms": timings["loadMs"], "first_ms": timings["firstFrameMs"],
        "camera_ms": cam["frameMs"], "light_ms": light["frameMs"],
        "rotation_ms_frame": light["rotationMs"], "rot16_ms": rot16,
        "sun_camera_ms": sun_cam["frameMs"], "sun_light_ms": sun_light["frameMs"],
        "bounce_light_ms": bounce_light["frameMs"],
        "cpu_ms": 1000 * statistics.median(cpu),
    }


def glossy_transports(mesh, n_bands: int, clusters, components: int):
    """[(label, Transport)]: the raw glossy transport of an unoccluded ``mesh`` (closed form)
    and CPCA ones of ``clusters`` × ``components`` (synthetic: see the module docstring)."""
    from prt_cli.transport.glossy import diffuse_from_visibility, unshadowed_visibility

    normals = np.asarray(mesh.normals, dtype=np.float64)
    vis = unshadowed_visibility(normals, n_bands)
    diffuse = diffuse_from_visibility(vis, normals, n_bands).astype(np.float32)
    meta = {"fingerprint": mesh.fingerprint, "mode": "glossy"}
    out = [("raw", Transport(diffuse, {**meta, "kind": "glossy"},
                             arrays={"visibility": vis.astype(np.float32)}))]
    rng = np.random.default_rng(0)
    v, w = vis.shape
    for k in clusters:
        cluster = (np.arange(v) * k // v).astype(np.int32)
        mean = np.stack([vis[cluster == c].mean(axis=0) for c in range(k)]).astype(np.float32)
        basis = (rng.normal(size=(k, components, w)) * 0.05).astype(np.float32)
        weights = rng.normal(size=(v, components)).astype(np.float32)
        out.append((f"CPCA {k}x{components}", Transport(
            diffuse, {**meta, "kind": "glossy-cpca", "cpca_error": 0.0},
            arrays={"cpca_mean": mean, "cpca_basis": basis, "cpca_weights": weights,
                    "cpca_cluster": cluster})))
    return out


def bench_glossy(context, server, root, n_vertices, args):
    """Rows of the glossy table for one mesh size: diffuse, then each glossy transport."""
    mesh = height_field(n_vertices)
    light = [(lighting(args.glossy_bands), "bench.npz")]
    rows = []
    for label, t in [("diffuse", None)] + glossy_transports(
            mesh, args.glossy_bands, [int(k) for k in args.clusters.split(",")], 8):
        if t is None:
            t = Transport(bake_unshadowed(mesh, args.glossy_bands),
                          {"fingerprint": mesh.fingerprint, "mode": "unshadowed"})
        renderer = R.Renderer(mesh, t)
        camera = bench_camera(renderer, args)
        name = f"glossy{n_vertices}-{label.replace(' ', '')}"
        page, size, _ = site(context, server, root, name, renderer, t, light, camera, args)
        page.evaluate("prtView.benchmark(2, 'light')")              # warm-up: compile, upload
        cam, turn = orbit_and_turn(page, args.glossy_frames)
        cpu_clusters = (page.evaluate("prtView.cpcaCpuCost(5)") if label.startswith("CPCA")
                        else None)
        page.close()
        rows.append({"label": label, "vertices": mesh.n_vertices, "bytes": size,
                     "gpu": turn["textureBytes"], "camera": cam, "light": turn,
                     "cpu_clusters": cpu_clusters})
    return rows


def bench_bands32(context, server, root, n_vertices, args):
    """The frame at 32 bands: random 1,024-coefficient transport and lighting."""
    mesh = height_field(n_vertices)
    rng = np.random.default_rng(2)
    values = (rng.normal(size=(mesh.n_vertices, 1024)) * 0.01).astype(np.float32)
    values[:, 0] += 0.25
    t = Transport(values, {"fingerprint": mesh.fingerprint, "mode": "unshadowed"})
    c = rng.normal(size=(1024, 3)) * 0.05
    c[0] += math.sqrt(4 * math.pi)
    renderer = R.Renderer(mesh, t)
    camera = bench_camera(renderer, args)
    page, size, _ = site(context, server, root, "bands32", renderer, t,
                         [(Lighting(c), "bench32.npz")], camera, args)
    page.evaluate("prtView.benchmark(3, 'light')")
    cam, turn = orbit_and_turn(page, args.frames)
    rot = page.evaluate("prtView.rotationCost(50, 0)")
    page.close()
    return {"vertices": mesh.n_vertices, "bytes": size, "camera": cam, "light": turn,
            "rotation_ms": rot}


def bench_texels(context, server, root, n_vertices, size, args):
    """One per-texel row: the height field's UVs over ``args.texel_coverage`` of a size² atlas,
    a diffuse-texel transport of random values; (per-vertex row, per-texel row) of frames."""
    from prt_cli.atlas import Atlas

    mesh = height_field(n_vertices)
    v = np.asarray(mesh.vertices)
    side = math.sqrt(args.texel_coverage)
    uv = np.stack([(v[:, 0] + 2.0) / 4.0, (v[:, 2] + 2.0) / 4.0], axis=1) * side
    corner_uv = uv[np.asarray(mesh.faces)]
    t0 = time.perf_counter()
    atlas = Atlas.from_uvs(corner_uv, size)
    raster_s = time.perf_counter() - t0
    rng = np.random.default_rng(3)
    n2 = args.bands * args.bands
    values = (rng.random((atlas.n_texels, n2), dtype=np.float32) * 0.05)
    values[:, 0] += 0.3
    meta = {"fingerprint": mesh.fingerprint, "mode": "shadowed", "kind": "diffuse-texel"}
    arrays = {"texel_rows": atlas.texel_rows, "coverage": atlas.coverage.astype(np.uint8),
              "atlas_uv": atlas.corner_uv.astype(np.float32)}
    texel = Transport(values, meta, None, arrays)
    light = [(lighting(args.bands), "bench.npz")]
    out = []
    for label, t in (("per vertex", Transport(bake_unshadowed(mesh, args.bands),
                                               {"fingerprint": mesh.fingerprint,
                                                "mode": "shadowed"})),
                     (f"texel {size}²", texel)):
        renderer = R.Renderer(mesh, t)
        camera = bench_camera(renderer, args)
        name = f"texel{size}-{'v' if label == 'per vertex' else 't'}"
        page, nbytes, _ = site(context, server, root, name, renderer, t, light, camera, args)
        page.evaluate("prtView.benchmark(2, 'light')")              # warm-up: upload, compile
        cam, turn = orbit_and_turn(page, args.frames)
        page.close()
        out.append({"label": label, "rows": atlas.n_texels if t is texel else mesh.n_vertices,
                    "bytes": nbytes, "camera": cam, "light": turn, "raster_s": raster_s})
    return out


def print_glossy(rows) -> None:
    for r in rows:
        c, t = r["camera"], r["light"]
        print(f"{r['vertices']:>10,} {r['label']:>14} {r['bytes'] / 1e6:>8.1f} "
              f"{r['gpu'] / 2 ** 20:>8.1f} {c['frameMs']:>9.1f} {t['frameMs']:>9.1f} "
              f"{t['radianceMs']:>10.1f} {t['cpuMs']:>8.2f} {t['tableMs']:>8.2f} "
              f"{t['surfaceMs']:>9.1f} "
              + (f"{r['cpu_clusters']:>12.1f}" if r["cpu_clusters"] is not None else f"{'':>12}"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="100000,1000000")
    ap.add_argument("--bands", type=int, default=6)
    ap.add_argument("--width", type=int, default=800)
    ap.add_argument("--height", type=int, default=600)
    ap.add_argument("--frames", type=int, default=15)
    ap.add_argument("--glossy-sizes", default="10000,100000")
    ap.add_argument("--glossy-bands", type=int, default=6)
    ap.add_argument("--glossy-frames", type=int, default=7)
    ap.add_argument("--clusters", default="64,256")
    ap.add_argument("--bands32-size", type=int, default=10000)
    ap.add_argument("--texel-sizes", default="512,2048")
    ap.add_argument("--texel-mesh", type=int, default=10000)
    ap.add_argument("--texel-coverage", type=float, default=0.5)
    ap.add_argument("--skip-diffuse", action="store_true",
                    help="only the glossy, per-texel and 32-band tables")
    ap.add_argument("--only-texels", action="store_true", help="only the per-texel table")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        root = Path(tmp) / "sites"
        root.mkdir()
        context = launch(pw, Path(tmp) / "profile")
        server = ViewerServer(root, 0)
        server.start_thread()
        try:
            print(f"prt view, {args.width}x{args.height}, {args.bands} bands, headless Chromium "
                  "(WebGL2 on SwiftShader) vs prt render on the CPU, same machine, same run")
            print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} "
                  f"({os.cpu_count()} cores; other work on the machine slows both sides)")
            print(f"\nper texel, {args.bands} bands, {args.width}x{args.height}, a "
                  f"{args.texel_mesh:,}-vertex mesh over {args.texel_coverage:.0%} of the "
                  "atlas: median ms (radiance: the pass over the rows or vertices, per light "
                  "change; surface: per frame)")
            print(f"{'transport':>14} {'rows':>10} {'file MB':>8} {'GPU MB':>8} {'orbit':>8} "
                  f"{'light':>8} {'radiance':>9} {'surface':>8}")
            for size in (int(x) for x in args.texel_sizes.split(",")):
                for r in bench_texels(context, server, root, args.texel_mesh, size, args):
                    c, t = r["camera"], r["light"]
                    print(f"{r['label']:>14} {r['rows']:>10,} {r['bytes'] / 1e6:>8.1f} "
                          f"{t['textureBytes'] / 2 ** 20:>8.1f} {c['frameMs']:>8.1f} "
                          f"{t['frameMs']:>8.1f} {t['radianceMs']:>9.1f} {t['surfaceMs']:>8.1f}")
            if args.only_texels:
                return
            print(f"\n{'vertices':>10} {'file MB':>8} {'B/vert':>7} {'load ms':>8} "
                  f"{'ns/vert':>8} {'1st ms':>7} {'orbit ms':>9} {'light ms':>9} "
                  f"{'sun orbit':>9} {'sun light':>9} {'bounce':>9} {'render ms':>10} "
                  f"{'SH16 ms':>8}")
            for n in ([] if args.skip_diffuse else (int(x) for x in args.sizes.split(","))):
                r = bench_size(context, server, root, n, args)
                print(f"{r['vertices']:>10,} {r['bytes'] / 1e6:>8.1f} "
                      f"{r['bytes'] / r['vertices']:>7.0f} {r['load_ms']:>8.0f} "
                      f"{1e6 * r['load_ms'] / r['vertices']:>8.0f} {r['first_ms']:>7.0f} "
                      f"{r['camera_ms']:>9.1f} {r['light_ms']:>9.1f} "
                      f"{r['sun_camera_ms']:>9.1f} {r['sun_light_ms']:>9.1f} "
                      f"{r['bounce_light_ms']:>9.1f} {r['cpu_ms']:>10.1f} {r['rot16_ms']:>8.3f}")
            print(f"\nglossy, {args.glossy_bands} bands, {args.width}x{args.height}: median ms "
                  "(radiance pass: with the CPU's share; CPU: SH rotation + glossy table + "
                  "issuing; table: G·l in JavaScript; clusters JS: the CPCA clusters' K(N+1) "
                  "vectors lit in JavaScript instead of the GPU pass, for comparison)")
            print(f"{'vertices':>10} {'transport':>14} {'file MB':>8} {'GPU MB':>8} "
                  f"{'orbit':>9} {'light':>9} {'radiance':>10} {'CPU':>8} {'table':>8} "
                  f"{'surface':>9} {'clusters JS':>12}")
            for n in (int(x) for x in args.glossy_sizes.split(",")):
                print_glossy(bench_glossy(context, server, root, n, args))
            b = bench_bands32(context, server, root, args.bands32_size, args)
            print(f"\n32 bands (1,024 coefficients), {b['vertices']:,} vertices, file "
                  f"{b['bytes'] / 1e6:.1f} MB: orbit {b['camera']['frameMs']:.1f} ms, light "
                  f"turning {b['light']['frameMs']:.1f} ms (radiance pass "
                  f"{b['light']['radianceMs']:.1f} ms), SH rotation in JavaScript "
                  f"{b['rotation_ms']:.2f} ms")
            print(f"load average after: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
            print("orbit/light: median frame time (camera moving / lighting turning), each "
                  "forced to completion by a 1-pixel readPixels; sun: the same with a split-off "
                  "0.27° sun on a shadowed transport (shadow map re-rendered when the light "
                  "turns); bounce: the light turning with the sun on an interreflected "
                  "transport that keeps T⁰ (the sun's bounce light: T⁰ read too); render: prt "
                  "render of the same SH image, all cores; SH16: one exact 16-band rotation "
                  "in JavaScript")
        finally:
            server.shutdown()
            server.server_close()
            context.close()


if __name__ == "__main__":
    main()
