"""``prt bake MESH -o mesh.prt.npz``: SH transport (unshadowed/shadowed/interreflected/glossy),
per vertex, or per texel of a UV atlas with ``--texels N`` (:mod:`prt_cli.atlas`).

Thin: parse options, check the output can be written (and, for a glossy bake, that memory and
disk can hold it), call :func:`prt_cli.meshio.load_mesh` and :func:`prt_cli.transport.bake`
(on a Dask cluster with --scheduler/--workers, through :mod:`prt_cli.transport.dask`),
write with :func:`prt_cli.formats.save_transport` (a glossy bake streams its visibility into
the file as it is baked, :class:`prt_cli.formats.TransportStream`; ``--compress`` runs
:func:`prt_cli.transport.cpca.compress` first), print the phase times and where the work ran.
"""

from __future__ import annotations

import contextlib
import time

import click

from ..errors import OutputError, ParameterError
from ..values import parse_triple
from ..conventions import DEFAULT_BANDS
from .bake_fits import check_diffuse_fits, check_glossy_fits
from .options import LazyChoice, bands_opt, output_folder, output_opt, progress_enabled, \
    progress_opt, quiet_opt, say, seed_opt, threads_opt, warn


def beside_exporters() -> dict:
    """``--format`` names besides npz: mesh+transport exporters with a fixed file name, written
    beside the transport file under the name their own client looks for (GAMES202's
    transport.txt)."""
    from ..formats import registry

    return {name: e for name, e in registry.exporters("mesh+transport").items() if e.file_name}


def formats() -> tuple:
    """Every ``--format`` value: npz (the transport file alone) and :func:`beside_exporters`."""
    return ("npz",) + tuple(beside_exporters())


def parse_albedo(text: str) -> tuple[float, float, float]:
    """'R,G,B' (or one grey value) in [0, 1], linear → (r, g, b)."""
    vals = parse_triple(text, lo=0.0, hi=1.0, grey=True)
    if vals is None:
        raise ParameterError(f"--albedo must be R,G,B numbers in [0, 1], got {text!r}")
    return vals


def check_cluster_options(scheduler, workers, threads, scheduler_timeout) -> bool:
    """Whether the bake goes to a Dask cluster; refuses option combinations that cannot work
    and, before any work, a missing dask.distributed."""
    if scheduler is not None and workers is not None:
        raise ParameterError("--scheduler and --workers exclude each other: send the bake to "
                             "a running cluster, or start one here")
    if scheduler is not None and threads is not None:
        raise ParameterError("--threads does not apply with --scheduler: each Dask worker's "
                             "own --nthreads sets its threads")
    from ..conventions import MAX_LOCAL_WORKERS, MAX_SCHEDULER_TIMEOUT

    if workers is not None and not 1 <= workers <= MAX_LOCAL_WORKERS:
        raise ParameterError(f"--workers must be from 1 to {MAX_LOCAL_WORKERS}, got {workers}")
    if not 0 < scheduler_timeout <= MAX_SCHEDULER_TIMEOUT:
        raise ParameterError(f"--scheduler-timeout must be a positive number of seconds up to "
                             f"{MAX_SCHEDULER_TIMEOUT:g}, got {scheduler_timeout:g}")
    if scheduler is None and workers is None:
        return False
    from ..transport.dask import require_distributed

    require_distributed()
    return True


@click.command("bake")
@click.argument("mesh", metavar="MESH")
@output_opt
@click.option("--mode", type=LazyChoice("prt_cli.transport:MODES"), default="shadowed", show_default=True,
              help="unshadowed: closed form, no rays; shadowed: visibility rays; "
                   "interreflected: shadowed plus --bounces of diffuse interreflection; "
                   "glossy: shadowed transfer matrices for a view-dependent lobe chosen at "
                   "render time (2-8 bands; no bounces), with the diffuse part beside them; "
                   "3-8 bands hold Phong exponents up to 2, 4, 7, 11, 15, 20 well (the bake "
                   "prints the lobe's energy beyond its bands).")
@bands_opt(DEFAULT_BANDS)
@click.option("--samples", type=int, default=256, show_default=True,
              help="Rays per sample point, each vertex or texel (shadowed, interreflected, "
                   "glossy).")
@click.option("--bounces", type=int, default=1, show_default=True,
              help="Interreflection bounces (interreflected mode).")
@click.option("--storage", type=click.Choice(["float32", "float16"]), default="float32",
              show_default=True,
              help="Glossy: how the per-vertex visibility is stored (float16 halves the file; "
                   "its rounding is measured in docs/accuracy.md).")
@click.option("--compress", default=None, metavar="K:N",
              help="Glossy: compress the transfer by CPCA into K clusters of N principal "
                   "components each (e.g. 64:8); the renderer uses the compressed form "
                   "directly. The bake prints the error and the ratio.")
@seed_opt("Random seed (0 to 2**63-1); the same seed gives identical transport values (and, "
          "with --reproducible, identical file bytes).")
@click.option("--reproducible", is_flag=True,
              help="Leave the timing and thread-count fields out of the file, so the same inputs and seed give "
                   "byte-identical output (for caches and make).")
@threads_opt
@click.option("--albedo", default="0.8,0.8,0.8", show_default=True, metavar="R,G,B",
              help="Linear albedo for vertices whose file gives no colour, material or texture.")
@click.option("--texture", "texture_path", default=None, type=click.Path(dir_okay=False),
              help="Albedo texture (sRGB PNG/JPG or linear float) through the mesh's UVs, for "
                   "models whose material names none (as in prt render).")
@click.option("--texels", type=int, default=None, metavar="N",
              help="Bake per texel of an N x N UV atlas instead of per vertex, so shadows are "
                   "as sharp as the atlas, not the mesh (docs/texels.md); every mode: "
                   "unshadowed, shadowed, interreflected and glossy (a per-texel glossy "
                   "bake holds its visibility in memory, (2n-1)^2 float32 a texel: 0.5 GB "
                   "at 1024 and 6 bands; an atlas memory cannot hold is refused).")
@click.option("--uv", "uv_source", type=click.Choice(["auto", "mesh", "xatlas"]),
              default="auto", show_default=True,
              help="With --texels: the atlas is the mesh's own UVs when usable (in [0, 1], "
                   "not overlapping, not degenerate) and a new xatlas unwrap otherwise (auto), "
                   "the mesh's or an error (mesh), or always a new one (xatlas).")
@click.option("--flip-normals", is_flag=True, help="Negate the mesh's normals.")
@click.option("--weld", is_flag=True,
              help="Bake vertices at the same position as one (normals averaged over the "
                   "copies): a mesh split at UV seams or hard edges shows no seam in its "
                   "transport. The file's rows stay the mesh file's vertices; welded ones "
                   "share one row's values. With --texels the rows are texels: the normals "
                   "they interpolate are averaged so.")
@click.option("--fix-winding", is_flag=True,
              help="A mesh without normals whose faces are wound against each other: compute "
                   "its normals from a consistent winding (each closed piece facing out). "
                   "The transport records it, and prt render follows it.")
@click.option("--two-sided", is_flag=True,
              help="Bake the backs of surfaces too (leaves, cards, thin walls, open scans): "
                   "their own transport, used wherever a back is seen or, in interreflection, "
                   "reflects. Without it backs are black (one-sided). Twice the rays.")
@click.option("--light-bands", default="auto", show_default=True, metavar="N|auto",
              help="Interreflected: also keep the indirect part at N bands (above --bands) for "
                   "the lights split off a map (prt project --lights): a sun's bounce light "
                   "then lands where the sun puts it, not where its --bands blur would. "
                   "auto: 12 when --bands is below 12, else none (a sunlit room at 6 bands: "
                   "the sun's light 1.99 % off with none, 1.17 % at 12 for 1.4x the bake "
                   "time, 1.00 % at 16 for 2.6x; docs/accuracy.md). Costs N² more numbers "
                   "per row (vertex or texel: 3x the file at 12 over 6 bands); 0: none. "
                   "The bake says which.")
@click.option("--format", "fmt", type=LazyChoice(formats), default="npz", show_default=True,
              help="games202: also write transport.txt (GAMES202 layout) beside the output.")
@click.option("--sampler", type=LazyChoice("prt_cli.transport:SAMPLERS"), default="lattice", show_default=True,
              help="Hemisphere sampling (lattice: cosine-weighted Fibonacci lattice, randomly "
                   "rotated per sample point; the others are for comparisons).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Bake on the Dask cluster of this scheduler (tcp://HOST:8786, or its "
                   "scheduler file): the same bytes as a bake here (docs/cluster.md).")
@click.option("--workers", type=int, default=None, metavar="N",
              help="Bake on a Dask cluster of N worker processes started on this machine "
                   "(each with --threads threads; default: the cores shared out).")
@click.option("--scheduler-timeout", type=float, default=10.0, show_default=True,
              metavar="SECONDS", help="How long the Dask scheduler may take to answer.")
@progress_opt
@quiet_opt
@click.pass_context
def command(ctx, mesh, output, mode, bands, samples, bounces, seed, threads, albedo,
            texture_path, flip_normals, weld, fix_winding, two_sided, light_bands, fmt,
            sampler, progress, reproducible, storage, compress, scheduler, workers,
            scheduler_timeout, texels, uv_source):
    """Bake SH transport of MESH (OBJ, PLY, GLB/glTF, STL, OFF) per vertex or per texel.

    Rows of the output are the file's vertices, in file order, or with --texels N the
    covered texels of an N x N UV atlas, in raster order. Exit radiance at row v is
    albedo(v) * sum_i light[i] * transport[v, i]. The output is a
    .npz file; --format games202 also writes transport.txt in its folder. A --texture is
    recorded in it, so that prt render, view and export use it without being told again.

    \b
    Examples:
      prt bake bunny.obj -o bunny.prt.npz
      prt bake bunny.obj -o bunny.prt.npz --mode unshadowed --bands 3
      prt bake teapot.obj -o teapot.prt.npz --weld        # its patches share seams
      prt bake mary.obj -o mary.prt.npz --samples 1024 --format games202
      prt bake mary.obj -o mary.prt.npz --mode interreflected --texture mary.png
      prt bake room.ply -o room.prt.npz --mode interreflected --bounces 3 --albedo 0.7,0.6,0.5
      prt bake knot.obj -o knot.glossy.prt.npz --mode glossy --bands 6 --samples 512
      prt bake knot.obj -o knot.cpca.prt.npz --mode glossy --bands 6 --compress 64:8
      prt bake scan.ply -o scan.prt.npz --samples 1024 --scheduler tcp://head:8786
      prt bake room.obj -o room.texel.prt.npz --texels 512 --mode interreflected

    \b
    Glossy: rows of 'visibility' ((2n-1)^2 numbers per vertex or texel) hold each
    row's n^2 x n^2 transfer matrix exactly (docs/glossy.md); the file's 'transport' is
    the diffuse part, so every diffuse consumer reads it as before.
    """
    import numpy as np

    from ..atomic import check_distinct, check_writable
    from ..formats import Transport, registry, save_transport
    from ..meshio import apply_texture, duplicated_vertices, load_mesh, texture_record
    from ..progress import Progress
    from ..transport import bake

    beside = beside_exporters()
    t_start = time.perf_counter()
    rgb = parse_albedo(albedo)
    if threads is not None and threads < 1:
        raise ParameterError(f"--threads must be at least 1, got {threads}")
    if mode != "unshadowed" and samples < 1:
        raise ParameterError(f"--samples must be at least 1, got {samples}")
    glossy = mode == "glossy"
    if not glossy and (compress is not None or storage != "float32"):
        raise ParameterError(f"--compress and --storage apply to --mode glossy, not {mode}")
    if glossy:
        from ..transport import cpca as cpca_mod
        from ..transport.glossy import check_glossy_bands

        check_glossy_bands(bands)
        kn = None if compress is None else cpca_mod.parse_compress(compress)
        if kn is not None and storage != "float32":
            raise ParameterError("--storage applies to an uncompressed glossy bake: --compress "
                                 "stores its CPCA form in float32")
    from ..transport import BakeSettings

    # Every setting checked before the mesh is read, and before any warning: a refused option
    # is one line, never after advice about a bake that will not run.
    reflected = mode == "interreflected"
    from ..transport import resolve_light_bands

    # "auto" decided where the API decides it, so the file is the API's
    light_bands = resolve_light_bands(light_bands, mode, bands, bounces)
    # what the bake carries: a --light-bands given to another mode is warned about below
    lights = light_bands if reflected else 0
    BakeSettings(mode, bands, samples, bounces, seed, sampler, two_sided=two_sided,
                 light_bands=lights)
    if texels is not None:
        from ..atlas import check_texels
        from ..atlas.bake import TEXEL_MODES

        check_texels(texels)
        if mode not in TEXEL_MODES:
            raise ParameterError(f"--texels bakes {', '.join(TEXEL_MODES)}; --mode {mode} has "
                                 "no per-texel transport (bake it per vertex)")
        if fmt in beside:
            raise ParameterError(f"--format {fmt} holds per-vertex transport only: a per-texel "
                                 "bake is written as .npz (prt export turns it into textures)")
        if compress is not None or storage != "float32":
            raise ParameterError("--compress and --storage apply to a per-vertex glossy bake: "
                                 "a per-texel one holds its visibility in float32")
    given = {name for name in ("bounces", "light_bands", "samples", "sampler", "seed",
                               "uv_source")
             if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE}
    for flag, name in (("--bounces", "bounces"), ("--light-bands", "light_bands")):
        if not reflected and name in given:
            warn(ctx, f"{flag} applies to --mode interreflected; a {mode} bake has no bounces")
    if reflected and 0 < light_bands <= bands:
        warn(ctx, f"--light-bands {light_bands} is not above --bands {bands}: the lights' "
                  "bounce light goes through the transport's own bands")
    rayed = [f"--{n}" for n in ("samples", "sampler", "seed") if n in given]
    if mode == "unshadowed" and rayed:
        warn(ctx, f"{'/'.join(rayed)} apply to the bakes that cast rays; an unshadowed bake is "
                  "a closed form")
    if texels is None and "uv_source" in given:
        warn(ctx, "--uv applies to a per-texel bake (--texels N); this bake is per vertex")
    on_cluster = check_cluster_options(scheduler, workers, threads, scheduler_timeout)
    output_folder(ctx, output)
    out = check_writable(output)
    if out.suffix.lower() != ".npz":
        # save_transport writes a zip whatever the name: 'b.exr', 'b.json' or the mesh itself
        # would be silently replaced by one.
        hint = (f" (--format {fmt} writes {beside[fmt].file_name} beside it)" if fmt in beside
                else "")
        got = repr(out.suffix) if out.suffix else "no extension"
        raise OutputError(f"a transport file is .npz, got {got}: name it e.g. "
                          f"{out.stem or 'mesh'}.prt.npz{hint}", out)
    txt = out.parent / beside[fmt].file_name if fmt in beside else None
    if txt is not None:
        check_writable(txt)
    check_distinct(outputs=[out, txt], inputs=[mesh, texture_path])

    t0 = time.perf_counter()
    m = load_mesh(mesh, flip_normals=flip_normals, albedo=rgb, fix_winding=fix_winding)
    if texture_path is not None:
        from ..texture import read_texture

        apply_texture(m, read_texture(texture_path), source=f"--texture {texture_path}")
    t_load = time.perf_counter() - t0
    n_copies = duplicated_vertices(m)
    # the rows a per-vertex bake computes (a weld bakes each shared position once)
    n_baked = m.n_vertices - n_copies if weld else m.n_vertices
    welded_vertices = n_baked if n_baked < m.n_vertices else None
    if glossy:
        if kn is not None:
            from ..transport.glossy import visibility_size

            # K and N against this mesh first: a K beyond the vertex count is the problem to
            # name, not the memory such a K would take.
            cpca_mod.check_sizes(kn[0], kn[1], m.n_vertices, visibility_size(bands))
        if texels is None:
            check_glossy_fits(m, bands, storage, kn, threads, out, welded_vertices)
    elif texels is None:
        check_diffuse_fits(m, mode, bands, samples, bounces, sampler, threads, out,
                            lights, two_sided,
                            welded_vertices)
    # The bake goes on: what the mesh file repaired, and advice, are worth reading now.
    for w in m.warnings:
        if texture_path is not None and "material" in w and "--albedo" in w:
            continue  # superseded by --texture
        warn(ctx, f"{mesh}: {w}")
    for r in m.repairs():
        warn(ctx, f"{mesh}: {r}")
    if fix_winding and not m.winding_fixed:
        why = (f"{mesh} gives its own normals, which the winding does not make"
               if m.normals_source != "area-weighted" else
               f"the faces of {mesh} agree in their winding already")
        warn(ctx, f"--fix-winding: {why}; nothing to fix")
    _say_sides(ctx, mesh, m, mode, two_sided)
    _say_weld(ctx, m, mesh, weld, n_copies, per_texel=texels is not None)

    atlas = None
    if texels is not None:
        atlas = _texel_atlas(ctx, m, mesh, texels, uv_source, mode, bands, samples, bounces,
                             two_sided, progress, lights)
    s_eff = samples if mode != "unshadowed" else 1
    n_rows = n_baked if atlas is None else atlas.n_texels
    bar = Progress(n_rows, desc=f"bake {mode}", unit="rays" if mode != "unshadowed" else "",
                   scale=s_eff, enabled=progress_enabled(ctx, progress))
    if on_cluster and mode == "unshadowed":
        warn(ctx, "unshadowed transport is a closed form without rays: it is computed here, "
                  "not on the Dask cluster")
        on_cluster = False
    t_cluster = None
    stream = None
    if glossy and kn is None and texels is None:
        from ..formats import TransportStream
        from ..transport.glossy import visibility_size

        # The visibility goes into the file as its chunks land (never held whole; a --weld
        # bake holds its distinct positions' and copies them in, bake_fits).
        stream = TransportStream(out, "glossy", "visibility",
                                 (m.n_vertices, visibility_size(bands)), storage)
    try:
        with contextlib.ExitStack() as stack:
            executor = None
            if on_cluster:
                from ..transport import dask

                t0 = time.perf_counter()
                client = stack.enter_context(dask.connect(
                    scheduler, workers, threads, scheduler_timeout=scheduler_timeout))
                executor = dask.DaskExecutor(client, scheduler_timeout=scheduler_timeout)
                t_cluster = time.perf_counter() - t0
            with bar:
                if atlas is not None:
                    from ..atlas.bake import bake_texels

                    res = bake_texels(m, atlas, mode, bands, samples, bounces, seed, threads,
                                      bar, two_sided=two_sided, sampler=sampler,
                                      executor=executor, light_bands=lights, weld=weld)
                else:
                    res = bake(m, mode, bands, samples, bounces, seed, threads, bar,
                               two_sided=two_sided, sampler=sampler, storage=storage,
                               visibility_out=None if stream is None else stream.rows,
                               executor=executor, light_bands=lights, weld=weld)
    except BaseException:
        if stream is not None:
            stream.abort()
        raise
    if atlas is None:
        _advise_coarse(ctx, m, mesh, res.meta["bands"], res.transport)
    t_bake = res.stats["bake_seconds"]
    t_compress = None
    if glossy and kn is not None:
        t0 = time.perf_counter()
        cbar = Progress(cpca_mod.ITERATIONS, desc="compress", unit="rounds",
                        enabled=progress_enabled(ctx, progress))
        with cbar:
            packed = cpca_mod.compress(res.arrays["visibility"], bands, *kn, seed=seed,
                                       progress=cbar)
        t_compress = time.perf_counter() - t0

    meta = dict(res.meta)
    meta.update(albedo=np.asarray(rgb, dtype=np.float64), flip_normals=bool(flip_normals),
                fix_winding=bool(m.winding_fixed),
                normals_source=m.normals_source, load_seconds=t_load,
                n_degenerate_faces=m.n_degenerate_faces, n_zero_normals=m.n_zero_normals,
                n_split_normals=m.n_split_normals, n_bad_file_normals=m.n_bad_file_normals,
                n_triangulated=m.n_triangulated,
                n_unreferenced=m.n_unreferenced)
    if texture_path is not None:
        meta.update(texture_record(texture_path, out, absolute=not reproducible))
    if glossy and kn is not None:
        meta.update(cpca_clusters=kn[0], cpca_components=kn[1], cpca_error=packed.error,
                    cpca_iterations=packed.iterations, compress_seconds=t_compress)
        meta["storage"] = "float32"
    if reproducible:
        # Wall-clock times and the thread count describe the run, not the result.
        meta = {k: v for k, v in meta.items()
                if not k.endswith("_seconds") and k not in ("threads", "workers")}
    baked = Transport(res.transport, meta, arrays=res.arrays)
    if txt is not None:
        # What the target cannot hold is refused before either file is written.
        try:
            registry.check(beside[fmt], txt, transport=baked, mesh=m)
        except BaseException:
            if stream is not None:
                stream.abort()
            raise
    t0 = time.perf_counter()
    if stream is not None:
        stream.finish(res.transport, meta)
    elif glossy and kn is not None:
        save_transport(out, res.transport, meta, kind="glossy-cpca", arrays=packed.arrays)
    else:
        save_transport(out, res.transport, meta, kind=res.kind, arrays=res.arrays)
    if txt is not None:
        beside = registry.export(beside[fmt], txt, transport=baked, mesh=m)
    t_write = time.perf_counter() - t0

    shape = "x".join(str(d) for d in res.transport.shape)
    rays = res.stats.get("rays", 0)
    rate = f", {rays / max(t_bake, 1e-12) / 1e6:.1f} M rays/s" if rays else ""
    what = (f"{m.n_vertices} vertices" if atlas is None else
            f"{atlas.n_texels:,} texels of a {atlas.size}x{atlas.size} atlas")
    say(ctx, f"{out}: {mode} transport {shape} ({what}, {m.n_faces} faces, "
             f"{res.meta['bands']} bands{rate})")
    lb = res.meta.get("light_bands")
    if lb is not None:
        how = "--light-bands auto" if "light_bands" not in given else f"--light-bands {lb}"
        say(ctx, f"  the lights' bounce light at {lb} bands (lights_indirect; {how})" if lb else
                 f"  the lights' bounce light through the transport's {res.meta['bands']} "
                 f"bands ({how}: none at more)")
    if glossy:
        _say_glossy(ctx, res.transport.shape[0], bands, storage, kn, packed if kn else None,
                    "vertex" if atlas is None else "texel")
    report = res.stats.get("executor", {}).get("cluster")
    if report is not None:
        for line in report.lines(rows="vertices" if atlas is None else "texels"):
            say(ctx, line)
        for note in report.warnings:
            warn(ctx, note)
        if report.lost:
            warn(ctx, f"{len(report.lost)} Dask worker(s) left during the bake and their "
                      f"chunks were rerun: {', '.join(report.lost)}")
    if txt is not None:
        say(ctx, f"{txt}: {beside.summary}")
        for note in beside.notes:
            warn(ctx, f"{txt}: {note}")
    extra = "" if t_compress is None else f", compress {t_compress:.2f} s"
    cluster = "" if t_cluster is None else f"cluster {t_cluster:.2f} s, "
    say(ctx, f"time: load {t_load:.2f} s, {cluster}bake {t_bake:.2f} s{extra}, "
             f"write {t_write:.2f} s, "
             f"total {time.perf_counter() - t_start:.2f} s")


def _say_weld(ctx, m, mesh_path, weld: bool, n_copies: int, per_texel: bool) -> None:
    """What --weld does to this bake (a per-vertex bake bakes each shared position once and
    copies its row to every copy; a per-texel one averages the normals its texels
    interpolate), or, without it, one line of advice when the mesh is split at duplicated
    positions, where the seams may show."""
    if weld:
        if not n_copies:
            say(ctx, "--weld: no two vertices share a position; nothing to weld")
        elif per_texel:
            say(ctx, f"--weld: {n_copies} of {m.n_vertices} vertices repeat another's position: "
                     "their normals are averaged over the copies, so the texels interpolate "
                     "one normal across each seam (the rows stay the atlas's texels)")
        else:
            say(ctx, f"welded {n_copies} of {m.n_vertices} vertices onto copies at the same "
                     f"position: baking {m.n_vertices - n_copies}, each copy's row gets its "
                     "group's values")
        return
    if not n_copies:
        return
    split = (f"{mesh_path}: {n_copies} of its {m.n_vertices} vertices repeat another's position "
             "(the mesh is split there, at UV seams or hard edges): ")
    if per_texel:
        warn(ctx, split + "the texels interpolate each copy's own normal, so a normal split "
                          "there shows as a crease; --weld averages the normals over the copies")
    else:
        warn(ctx, split + "each copy is baked on its own and the seams may show; --weld bakes "
                          "them as one (the rows stay the file's vertices)")


def _advise_coarse(ctx, m, mesh_path, bands: int, transport) -> None:
    """One line when the baked mesh is too coarse for its bands (:func:`prt_cli.meshio.coarseness`)."""
    from ..meshio import coarseness

    c = coarseness(m.vertices, m.faces, bands, transport)
    if c.coarse:
        warn(ctx, f"{mesh_path}: coarse for {bands} bands: half its area is in triangles with "
                  f"edges over {c.edge:.3g}, and its vertices would need to be {c.detail:.3g} "
                  f"apart to hold what {bands} bands resolve across it; the shading is "
                  "blurred into the triangles (--texels bakes per texel; or subdivide it)")


def _say_sides(ctx, path, mesh, mode: str, two_sided: bool) -> None:
    """One line, once the bake goes on, on how the backs of an open mesh will look
    (conventions §12) and how to change it; a glossy --two-sided bake is told it has none."""
    if two_sided and mode == "glossy":
        warn(ctx, "--two-sided: a glossy bake has no transport for the backs of surfaces; "
                  "they render black")
        return
    if not mesh.n_boundary_edges:
        return
    edges = f"open ({mesh.n_boundary_edges:,} boundary edges)"
    if two_sided:
        say(ctx, f"{path}: {edges}: its backs get a transport of their own (--two-sided)")
    else:
        say(ctx, f"{path}: {edges}: its backs, wherever the camera or a bounce sees them, "
                 "are black (one-sided); --two-sided gives them their own light")


def _say_glossy(ctx, n_rows: int, bands: int, storage: str, kn, packed, row: str) -> None:
    """The lobes a glossy bake's bands hold and what its visibility (n_rows rows, each a
    ``row``: vertex or texel) or its CPCA form takes."""
    from ..render.glossy import ROUGHNESS, energy_beyond, sharpest_exponent
    from ..resources import size_text
    from ..transport.glossy import packed_size, visibility_size

    best = sharpest_exponent(bands)
    shown = sorted({2.0, float(best), *ROUGHNESS.values()})
    say(ctx, f"  lobes {bands} bands hold well: exponent <= {best}; energy beyond them: "
             + ", ".join(f"s={s:g} {100 * energy_beyond(s, bands):.1f} %" for s in shown))
    c, w = bands * bands, visibility_size(bands)
    raw = n_rows * w * 4
    dense = n_rows * packed_size(c) * 4
    if packed is None:
        size = n_rows * w * (2 if storage == "float16" else 4)
        say(ctx, f"  visibility {n_rows}x{w} {storage}, {size_text(size)}: each {row}'s "
                 f"{c}x{c} transfer matrix exactly (packed matrices would take "
                 f"{size_text(dense)} in float32)")
        return
    k, n = kn
    size = sum(a.nbytes for a in packed.arrays.values())
    say(ctx, f"  CPCA {k} clusters x {n} components: {size_text(size)}, {raw / size:.1f}x "
             f"smaller than the float32 visibility ({dense / size:.0f}x than packed matrices); "
             f"matrix error {100 * packed.error:.2f} % (relative RMS, Frobenius), "
             f"{packed.iterations} rounds")


def _texel_atlas(ctx, mesh, mesh_path, size, uv_source, mode, bands, samples, bounces,
                 two_sided, progress, light_bands: int = 0):
    """The atlas of a per-texel bake, after refusing (before any work) one that memory cannot
    hold; says where the atlas came from and why the mesh's UVs were replaced."""
    from ..atlas import build_atlas
    from ..atlas.bake import bake_needs
    from ..transport.interreflect import is_grey
    from .bake_fits import refuse_unless_fits

    rgb = mode == "interreflected" and bounces > 0 and not is_grey(mesh.vertex_albedo)
    need = bake_needs(size, mesh.n_faces, mode, bands, samples, bounces,
                      rgb or mesh.texture is not None, light_bands)
    hint = "; fewer --samples shrink its gather matrix" if mode == "interreflected" else ""
    refuse_unless_fits(f"a {size}x{size}-texel {mode} bake at {bands} bands", need, None,
                       mesh_path, None, needs="needs up to",
                       memory_hint=f"; use a smaller --texels{hint}")
    from ..progress import Ticker

    t0 = time.perf_counter()
    # xatlas reports nothing until it is done (a minute on 100 k triangles): the line says
    # what runs and for how long
    with Ticker(f"atlas {size}x{size}", enabled=progress_enabled(ctx, progress)) as ticker:
        atlas = build_atlas(mesh, size, uv_source, path=mesh_path, progress=ticker)
    if atlas.note and mesh.corner_uv is not None:
        warn(ctx, f"{mesh_path}: its UVs are not a usable lightmap atlas ({atlas.note}): "
                  f"xatlas made a new one")
    density = atlas.texels_per_unit(mesh.vertices, mesh.faces)
    charts = f", {atlas.charts} charts" if atlas.charts else ""
    source = "the mesh UVs" if atlas.source == "mesh" else (
        "xatlas" + (" (the mesh has no UVs)" if mesh.corner_uv is None else ""))
    say(ctx, f"atlas: {atlas.size}x{atlas.size} from {source}{charts}, "
             f"{atlas.n_texels:,} texels covered "
             f"({100 * atlas.n_texels / atlas.size ** 2:.1f} %), {density:.3g} texels per unit "
             f"({time.perf_counter() - t0:.2f} s)")
    return atlas
