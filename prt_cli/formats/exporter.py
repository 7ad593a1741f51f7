"""The exporter interface: what a target format is (:class:`Exporter`), what it can hold
(:class:`Holds`) and what an export did (:class:`ExportReport`).

Every target module (``threejs.py``, ``gltf.py``, …) describes itself with these; the registry
(:mod:`prt_cli.formats.registry`) collects them and picks, checks and runs them. Keeping the
interface apart lets the targets depend on it without depending on the registry that imports
them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..conventions import MAX_BANDS

#: What an exporter can take.
TAKES = ("lighting", "transport", "mesh+transport")


@dataclass(frozen=True)
class Holds:
    """What a target format can hold.

    max_bands : the most SH bands it stores (a lighting or transport with more is refused).
    lights : it stores lights split off the map (conventions §7) as lights; otherwise it gets
        the SH of the whole map.
    kinds : the transport kinds it takes (None: every kind prt has, as stored).
    per_channel : it keeps a per-channel (``diffuse-rgb``) transport per channel; otherwise the
        writer reduces it to the channel mean, and the export says so.
    metadata : it keeps prt's provenance fields (source, mode, samples, …).
    """

    max_bands: int = MAX_BANDS
    lights: bool = False
    kinds: tuple | None = None
    per_channel: bool = True
    metadata: bool = False


@dataclass(frozen=True)
class Exporter:
    """One target format.

    name : the name ``--format`` (and later ``prt export --to``) uses; unique per ``takes``.
    takes : ``"lighting"``, ``"transport"`` or ``"mesh+transport"``.
    extensions : the file extensions (lower case, with the dot), the first one preferred; a
        file name with one of them picks this exporter unless an earlier one has it too.
    write : ``write(path, *, lighting=None, transport=None, mesh=None)`` writes the file
        atomically (:class:`~prt_cli.formats.Lighting`, :class:`~prt_cli.formats.Transport`,
        :class:`~prt_cli.meshio.Mesh`).
    holds : what the target can hold (:class:`Holds`).
    label : its short name in a list of extensions (``.txt (GAMES202 light.txt)``).
    writes : what it writes, in words (``a text file``).
    file_name : the fixed file name the target's own client looks for (GAMES202's
        ``transport.txt``), or None.
    notes : ``notes(lighting=…, transport=…, mesh=…) -> list[str]``, advice about the target
        beyond what :class:`Holds` covers (e.g. the band count its client reads), or None.
    summary : ``summary(lighting=…, transport=…, mesh=…) -> str``, one line on what was
        written, or None for ``label``.
    optional : inputs beyond those ``takes`` names that the target can also hold (a mesh
        export's ``"lighting"``); given ones are checked against :attr:`holds` like the others.
    options : the keyword options ``write``, ``notes`` and ``summary`` take besides the inputs
        (e.g. three.js's ``equirect``); :func:`export` passes them on, and refuses others.
    """

    name: str
    takes: str
    extensions: tuple
    write: Callable
    holds: Holds
    label: str
    writes: str
    file_name: str | None = None
    notes: Callable | None = None
    summary: Callable | None = None
    optional: tuple = ()
    options: tuple = ()


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export` wrote: the path, the exporter, what it reduced (one note each), a
    one-line summary, and the :class:`~prt_cli.render.exposure.Exposure` its display colours
    were chosen at when that was automatic (else None)."""

    path: str
    exporter: Exporter
    notes: list
    summary: str
    exposure: object = None
