"""What ``prt bake`` checks before any work: that memory and the output's disk can hold the
bake (per vertex: :func:`check_diffuse_fits`, :func:`check_glossy_fits`; a per-texel bake's
check is its atlas's, in :mod:`.bake`), refused in one line naming the estimate — from the
bake modules' own ``bake_needs`` — and what would make it fit.
"""

from __future__ import annotations

from ..errors import InputError, OutputError


def refuse_unless_fits(what: str, memory: int | None, disk: int | None, mesh_path, out, *,
                       memory_hint: str = "", disk_hint: str = "",
                       needs: str = "needs") -> None:
    """Refuse, in one line, a bake (``what``: "a 6-band shadowed bake of …") whose estimated
    ``memory`` (bytes; InputError naming the mesh) or ``disk`` (bytes of the output file;
    OutputError naming ``out``) is more than this machine has; None skips a check. The hints
    say what would make it fit (each starts with "; ")."""
    from ..resources import available_memory, free_disk, size_text

    have = available_memory() if memory is not None else None
    if have is not None and memory > have:
        raise InputError(f"{what} {needs} {size_text(memory)} of memory, {size_text(have)} "
                         f"are available{memory_hint}", mesh_path)
    free = free_disk(out) if disk is not None else None
    if free is not None and disk > free:
        raise OutputError(f"{what} needs {size_text(disk)} on disk, its folder has "
                          f"{size_text(free)} free{disk_hint}", out)


def check_glossy_fits(mesh, bands: int, storage: str, kn, threads, out,
                      welded_vertices: int | None = None) -> None:
    """Refuse, before baking, a glossy bake that memory or the output's disk cannot hold
    (``welded_vertices``: the distinct positions a --weld bake bakes, in memory)."""
    from ..parallel import available_cores
    from ..transport.glossy import bake_needs

    need = bake_needs(mesh.n_vertices, mesh.n_faces, bands, storage, kn,
                      threads or available_cores(), welded_vertices)
    what = (f"a {bands}-band glossy bake of {mesh.n_vertices:,} vertices"
            + (f" compressed {kn[0]}:{kn[1]}" if kn else f" ({storage})")
            + (f", welded to {welded_vertices:,} held in memory" if welded_vertices else ""))
    hint = ("; bake without --compress (the visibility is then streamed to the file)"
            if kn else "; bake without --weld (the visibility is then streamed to the "
                       "file)" if welded_vertices else "")
    refuse_unless_fits(what, need["memory"], need["disk"], mesh.path, out, memory_hint=hint,
                       disk_hint="; --storage float16 halves it"
                       if storage == "float32" and not kn else "")


def check_diffuse_fits(mesh, mode: str, bands: int, samples: int, bounces: int, sampler: str,
                       threads, out, light_bands: int = 0, two_sided: bool = False,
                       welded_vertices: int | None = None) -> None:
    """Refuse, before baking, a diffuse bake (up to 1,024 coefficients a vertex at 32 bands)
    that memory or the output's disk cannot hold, naming the estimate (``welded_vertices``:
    the distinct positions of a --weld bake, whose rows are then copied to the file's)."""
    from ..parallel import available_cores
    from ..transport.diffuse import bake_needs, check_n_bands
    from ..transport.interreflect import is_grey

    nb = check_n_bands(bands)
    need = bake_needs(mesh.n_vertices, mesh.n_faces, nb, mode, samples, bounces, sampler,
                      not is_grey(mesh.vertex_albedo), threads or available_cores(),
                      light_bands, two_sided, welded_vertices)
    what = f"a {nb}-band {mode} bake of {mesh.n_vertices:,} vertices"
    refuse_unless_fits(what, need["memory"], need["disk"], mesh.path, out,
                       memory_hint="; use fewer --bands or --samples")
