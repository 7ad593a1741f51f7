"""One registry of exporters: every file prt writes from a lighting, a transport, or a mesh with
its transport, looked up by name or by file extension (in the style of trimesh's
``exchange/export.py``).

Each :class:`Exporter` says what it **takes** (``"lighting"``, ``"transport"`` or
``"mesh+transport"``), the extension(s) its files are named with, its ``write`` function, and
what the target can **hold** (:class:`Holds`: band count, lights, transport kinds, per-channel
transport, metadata). :func:`check` compares the inputs with what the target holds before
anything is written (:func:`export` checks, then writes): what it cannot hold is refused with
one line, what it can hold only in a reduced form is written so and said
(:attr:`ExportReport.notes`); nothing is truncated in silence. The commands find their
targets here (``prt project`` and ``prt export`` by the -o name or ``--format``, ``prt bake
--format``), so a new target is one :func:`register` call and no command changes.

A target that holds only SH (``Holds.lights`` False: JSON, GAMES202 ``light.txt`` and any
exporter registered so) receives the SH of the whole map (conventions §7): :func:`export` folds
the lights into the coefficients (:func:`~.lighting.fold_lights`: ``coeffs`` plus the lights'
own SH projection) for every such exporter, in this one place, and says so in a note.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import MismatchError, OutputError, ParameterError
from .exporter import TAKES, Exporter, ExportReport, Holds  # noqa: F401  (re-exported)
from .games202 import write_games202_light, write_games202_transport
from .lighting import fold_lights, save_lighting
from .lighting_json import write_lighting_json
from .transport import save_transport

#: Every exporter, ``EXPORTERS[takes][name]``, in registration order.
EXPORTERS: dict = {t: {} for t in TAKES}


def register(exporter: Exporter) -> Exporter:
    """Add ``exporter`` to :data:`EXPORTERS`; a second one of the same takes and name is a bug."""
    if exporter.takes not in EXPORTERS:
        raise ValueError(f"an exporter takes one of {', '.join(TAKES)}, got {exporter.takes!r}")
    if exporter.name in EXPORTERS[exporter.takes]:
        raise ValueError(f"a {exporter.takes} exporter {exporter.name!r} is registered already")
    EXPORTERS[exporter.takes][exporter.name] = exporter
    return exporter


def exporters(takes: str) -> dict:
    """The exporters of what ``takes`` names, {name: Exporter}, in registration order."""
    return dict(EXPORTERS[takes])


def get(takes: str, fmt: str) -> Exporter:
    """The ``takes`` exporter named ``fmt``; ParameterError naming ``fmt`` if there is none."""
    table = EXPORTERS[takes]
    if fmt not in table:
        raise ParameterError("{fmt} must be one of {names}, got {got}", names=", ".join(table),
                             got=repr(fmt))
    return table[fmt]


def pick(takes: str, path, fmt: str | None = None, kind: str | None = None) -> Exporter:
    """The exporter for writing a ``takes`` file to ``path``: its extension decides (a file's
    name never lies about its content); ``fmt``, if given, must be an exporter that writes
    that extension. ``kind`` : a transport kind; among the exporters of one extension those
    that hold it come first (a per-texel ``.glb`` is another exporter than a per-vertex one).

    A target whose own client looks for a fixed file name is picked by that name. An extension
    that only such targets write (``.txt``: GAMES202's ``light.txt`` and Filament's ``sh.txt``,
    two different frames and scalings of the same numbers) decides through those names alone:
    any other name with it needs ``fmt`` — never silently the other target. Otherwise the
    first target registered for the extension is its default (``.json``: prt's JSON).

    Raises ParameterError naming ``fmt`` for an unknown name or one that disagrees with the
    extension, OutputError naming ``path`` for an extension no exporter writes or a shared
    extension under another name without ``fmt``.
    """
    table = EXPORTERS[takes]
    chosen = get(takes, fmt) if fmt is not None else None
    name = Path(path).name.lower()
    ext = Path(path).suffix.lower()
    by_ext: dict = {}
    ordered = list(table.values())
    if kind is not None:              # stable: registration order among equals
        ordered.sort(key=lambda e: e.holds.kinds is not None and kind not in e.holds.kinds)
    for e in ordered:
        for x in e.extensions:
            by_ext.setdefault(x, []).append(e)
    if ext not in by_ext:
        names = [f"{x} ({es[0].label})" for x, es in by_ext.items()]
        choices = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
        raise OutputError("a {takes} file is named {choices}, got {got}", path, takes=takes,
                          choices=choices, got=repr(ext or "no extension"))
    if chosen is not None:
        if ext not in chosen.extensions:
            raise ParameterError("{fmt} {name} writes {what}; name the output {want}", path,
                                 name=chosen.name, what=chosen.writes,
                                 want=" or ".join(chosen.extensions))
        return chosen
    candidates = by_ext[ext]
    for e in candidates:
        # a target whose client looks for a fixed file name (Filament's sh.txt) is picked by it
        if e.file_name and e.file_name == name:
            return e
    free = [e for e in candidates if not e.file_name]
    if free:
        return free[0]          # .json: prt's own JSON, the first registered
    fixed = [f"{e.file_name} ({e.label})" for e in candidates]
    raise OutputError("a {ext} {takes} file is {fixed}: name it so, or pass {fmt} "
                      "{names}", path, ext=ext, takes=takes, fixed=" or ".join(fixed),
                      names="|".join(e.name for e in candidates))


def check(exporter: Exporter, path, *, lighting=None, transport=None, mesh=None,
          **options) -> list:
    """Check the inputs against what ``exporter`` holds, before anything is written.

    lighting : :class:`~prt_cli.formats.Lighting`; transport : :class:`~prt_cli.formats.Transport`;
    mesh : :class:`~prt_cli.meshio.Mesh` — those that ``exporter.takes`` names are required.
    Raises OutputError (naming ``path``) for what the target cannot hold (a transport of
    more bands, a transport kind), MismatchError for a transport of another mesh. Returns the
    notes: what the target will hold in a reduced form (a lighting's first bands, lights
    folded into its SH, a per-channel transport averaged), and the exporter's own advice.
    """
    e = exporter
    shown = lighting
    if lighting is not None and e.takes == "lighting":
        shown = truncated(lighting, e.holds.max_bands)    # what the writer will receive
    inputs = _inputs(e, lighting=shown, transport=transport, mesh=mesh)
    _check_options(e, options)
    notes = []
    if lighting is not None:
        if e.takes == "lighting" and lighting.bands > e.holds.max_bands:
            notes.append(truncation_note(e, lighting))
        k = len(lighting.lights)
        # A mesh export takes the lighting for its baked colours, which carry the lights
        # exactly (shadowed, per vertex): nothing is folded into SH there.
        if k and not e.holds.lights and e.takes != "mesh+transport":
            # conventions §7: an SH-only target gets coeffs + the lights' own SH projection.
            notes.append(f"{e.label} holds SH only: the {k} light{'s' if k > 1 else ''} split "
                         f"off the map {'were' if k > 1 else 'was'} folded into its "
                         f"{shown.bands}-band SH (the whole map)")
    if transport is not None:
        _check_bands(e, transport.bands, "transport", path)
        kinds = e.holds.kinds
        if kinds is not None and transport.kind not in kinds:
            # the names a file of this kind could have instead
            others = sorted({x for o in EXPORTERS[e.takes].values()
                             if o.holds.kinds is None or transport.kind in o.holds.kinds
                             for x in o.extensions})
            instead = f"; name it {' or '.join(others)}" if others else ""
            raise OutputError("{name} cannot hold a {kind} transport (it holds {kinds}){instead}",
                              path, name=e.name, kind=transport.kind, kinds=", ".join(kinds),
                              instead=instead)
        if transport.per_channel and not e.holds.per_channel:
            notes.append(f"{e.label} holds one transport vector per vertex: the per-channel "
                         "transport was written as the mean of its three channels")
        if "back" in (transport.arrays or {}) and not e.holds.backs:
            # conventions §12: a two-sided bake's backs have their own transport
            notes.append(f"{e.label} holds the front side of the surfaces: the backs' own "
                         "transport of this two-sided bake is not written (the file's colours "
                         "and transport are the fronts')")
    if mesh is not None and transport is not None:
        fp = transport.fingerprint
        if fp and fp != mesh.fingerprint:
            raise MismatchError("the transport belongs to another mesh (fingerprint {theirs}, "
                                "this mesh {ours})", path, theirs=fp, ours=mesh.fingerprint)
    if e.notes is not None:
        notes += e.notes(**inputs, **options)
    return notes


def export(exporter: Exporter, path, *, lighting=None, transport=None, mesh=None,
           **options) -> ExportReport:
    """:func:`check` the inputs, then write ``path`` with ``exporter`` (atomically); a
    lighting with lights reaches a target that holds only SH folded (:func:`fold_lights`), and
    one with more bands than a lighting target holds its first ones (:func:`truncated`).

    ``options`` are the exporter's own (:attr:`Exporter.options`). Returns an
    :class:`ExportReport` (the notes of :func:`check` and a one-line summary).
    """
    e = exporter
    notes = check(e, path, lighting=lighting, transport=transport, mesh=mesh, **options)
    if lighting is not None and not e.holds.lights:
        lighting = fold_lights(lighting)
    if lighting is not None and e.takes == "lighting":
        lighting = truncated(lighting, e.holds.max_bands)
    inputs = _inputs(e, lighting=lighting, transport=transport, mesh=mesh)
    e.write(path, **inputs, **options)
    summary = e.summary(**inputs, **options) if e.summary is not None else e.label
    return ExportReport(str(path), e, notes, summary)


def truncated(lighting, n_bands: int):
    """``lighting`` with its first ``n_bands`` bands (itself when it has no more): SH truncate
    exactly — the first n² coefficients are the n-band projection of the same map — and lights
    travel unchanged (a target holding only SH receives them folded first)."""
    import dataclasses

    if lighting.bands <= n_bands:
        return lighting
    return dataclasses.replace(lighting, coeffs=lighting.coeffs[: n_bands * n_bands].copy())


def truncation_note(e: Exporter, lighting) -> str:
    """The one line a truncating export says: that the target holds fewer bands, then
    :func:`kept_bands_note`."""
    nb = e.holds.max_bands
    return f"{e.label} holds {nb} bands: {kept_bands_note(lighting, nb)}"


def kept_bands_note(lighting, nb: int) -> str:
    """What keeping the first ``nb`` bands of ``lighting`` keeps, drops, and how much that
    changes the irradiance (:func:`~.sh9.dropped_irradiance`, of the whole map: the lights
    folded in), for a target's own limit and a user's ``--bands`` alike."""
    from .sh9 import dropped_irradiance

    have = lighting.bands
    change = dropped_irradiance(fold_lights(lighting).coeffs, nb)
    return (f"kept the first {nb * nb} of {have * have} coefficients "
            f"({dropped_bands(nb, have)} dropped): the irradiance changes by up to "
            f"{100 * change:.3g}% of its maximum")


def dropped_bands(kept: int, had: int) -> str:
    """``band 3`` or ``bands 3-7``: the bands a truncation from ``had`` to ``kept`` drops."""
    return f"band {kept}" if had - kept == 1 else f"bands {kept}-{had - 1}"


def _inputs(e: Exporter, **given) -> dict:
    """The inputs ``e.takes`` names, each required, and the optional ones that are given."""
    needs = {"lighting": ("lighting",), "transport": ("transport",),
             "mesh+transport": ("mesh", "transport")}[e.takes]
    missing = [n for n in needs if given[n] is None]
    if missing:
        raise ValueError(f"the {e.name} {e.takes} exporter needs {' and '.join(missing)}")
    out = {n: given[n] for n in needs}
    out.update({n: given[n] for n in e.optional if given.get(n) is not None})
    return out


def _check_options(e: Exporter, options: dict) -> None:
    unknown = sorted(set(options) - set(e.options))
    if unknown:
        raise ValueError(f"the {e.name} exporter takes no option {unknown[0]!r}")


def _check_bands(e: Exporter, bands: int, what: str, path) -> None:
    if bands > e.holds.max_bands:
        raise OutputError("{name} holds at most {most} bands ({n} coefficients); the {what} "
                          "has {bands}", path, name=e.name, most=e.holds.max_bands,
                          n=e.holds.max_bands ** 2, what=what, bands=bands)


# --------------------------------------------------------------------------- today's targets

def _npz_lighting(path, *, lighting):
    save_lighting(path, lighting.coeffs, lighting.meta, lights=lighting.lights)


def _json_lighting(path, *, lighting):
    write_lighting_json(path, lighting.coeffs, lighting.meta)


def _games202_light(path, *, lighting):
    write_games202_light(path, lighting.coeffs)


def _games202_light_notes(*, lighting):
    n = lighting.bands
    if n == 3:
        return []
    return [f"GAMES202's WebGL framework reads 9 coefficients (3 bands); wrote {n * n}"]


def _npz_transport(path, *, transport):
    save_transport(path, transport.transport, transport.meta, kind=transport.kind,
                   arrays=transport.arrays)


def _games202_transport(path, *, mesh, transport):
    write_games202_transport(path, transport.transport, mesh.faces)


register(Exporter("npz", "lighting", (".npz",), _npz_lighting,
                  Holds(lights=True, metadata=True), label="prt", writes="a prt .npz file"))
register(Exporter("json", "lighting", (".json",), _json_lighting, Holds(metadata=True),
                  label="JSON", writes="a JSON file"))
register(Exporter("games202", "lighting", (".txt",), _games202_light, Holds(),
                  label="GAMES202 light.txt", writes="a text file", file_name="light.txt",
                  notes=_games202_light_notes))
register(Exporter("npz", "transport", (".npz",), _npz_transport, Holds(metadata=True), label="prt", writes="a prt .npz file"))
register(Exporter("games202", "mesh+transport", (".txt",), _games202_transport,
                  Holds(kinds=("diffuse", "diffuse-rgb"), per_channel=False),
                  label="GAMES202 transport", writes="a text file", file_name="transport.txt",
                  summary=lambda *, mesh, transport: f"GAMES202 transport ({mesh.n_faces} "
                                                     "faces x 3 corners)"))


# --------------------------------------------------------------------------- engine targets
# Each lives in its own module with its conversion (conventions §2; docs/interop.md).

def _register_engine_targets() -> None:
    from . import babylon, filament, gltf, lightmap, ply, threejs, unity

    for e in (threejs._exporter(), gltf._exporters()[0], filament._exporter(),
              unity._exporter(), babylon._exporter(), gltf._exporters()[1], ply._exporter(),
              *lightmap._exporters()):
        register(e)


_register_engine_targets()
