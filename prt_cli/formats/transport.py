"""The transport file (``format = "prt-transport"``): :class:`Transport`, its kinds, save and load.

A transport file (conventions §5) stores its ``kind`` explicitly (sidecar version 2), and the
kind says which arrays the file holds and their shapes (:data:`KINDS`). Every kind has a
``transport`` member, the diffuse transport (V, n²) or (V, n², 3) dimensionless: the exit
radiance of vertex v is ``albedo(v) · Σ_i coeffs[i] · transport[v, i]``; kinds for other
materials add their members beside it, so a consumer that only knows diffuse shading can
always use the file. Metadata: ``bands``, ``mode``, ``samples``, ``bounces``, ``seed``,
``epsilon``, ``n_vertices``, ``n_faces``, ``fingerprint`` (of the mesh it belongs to, refused for
any other), ``albedo``, ``convention`` (:data:`prt_cli.conventions.TRANSPORT_CONVENTION`), …

A version-1 file has no ``kind``: its kind follows from the array's shape, because version 1
could hold only the two diffuse kinds. A version-2 file is never guessed from shapes: its stored
kind is checked against its arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .. import sh
from ..conventions import TRANSPORT_CONVENTION
from ..errors import FormatError, ParameterError
from .npz import (COMMON_FIELDS, FORMAT_VERSION, _check_storable, _from_array, check_fields,
                  check_format, read_npz, save_npz, typed)

TRANSPORT_FORMAT = "prt-transport"

#: The metadata fields prt writes into a transport file, with their types (checked on load).
TRANSPORT_FIELDS = {**COMMON_FIELDS, "kind": "text", "n_vertices": "int", "n_faces": "int",
                    "fingerprint": "text", "per_channel": "bool", "mode": "text",
                    "sampler": "text", "samples": "int", "bounces": "int", "seed": "int",
                    "epsilon": "float", "two_sided": "bool", "storage": "text", "light_bands": "int",
                    "flip_normals": "bool", "fix_winding": "bool",
                    "cpca_clusters": "int", "cpca_components": "int", "cpca_error": "float",
                    "cpca_iterations": "int", "n_texels": "int", "texels": "int",
                    "atlas_source": "text", "atlas_charts": "int",
                    "texels_per_unit": "float"}


# --------------------------------------------------------------------------- kinds

@dataclass(frozen=True)
class Member:
    """One array of a transport kind.

    name : the member's name in the file.
    shape : one symbol per axis — ``"V"`` the vertex count, ``"P"`` the texel rows of a
        per-texel kind, ``"N"`` an atlas side, ``"F"`` the face count, ``"C"`` the coefficient
        count n² (a square number: the band count is its root), ``"L"`` another band count's b²
        (checked by the kind), an int a fixed length, any other string
        a length that must be the same in every member that names it (e.g. a cluster count).
    dtype : the storage type written (float32 unless a writer chooses one of ``also``);
        reading accepts any dtype of the same kind (float or integer).
    also : other storage types a writer may choose (e.g. float16 for large glossy matrices).
    optional : a file of the kind may leave it out (a member added after files of the kind
        were written, e.g. the direct part of an interreflected transport).
    """

    name: str
    shape: tuple
    dtype: str = "float32"
    also: tuple = ()
    optional: bool = False

    def shape_text(self) -> str:
        """``(V, n², 3)``: the shape as the messages and the docs write it."""
        return "(" + ", ".join(_symbol_text(s) for s in self.shape) + ")"


def _symbol_text(symbol) -> str:
    return {"C": "n²", "L": "b²"}.get(symbol, str(symbol))


@dataclass(frozen=True)
class TransportKind:
    """What a transport ``kind`` stores: its members and how it is shaded.

    members : the arrays, ``transport`` (the diffuse part) first.
    per_channel : the diffuse ``transport`` has one vector per colour channel.
    summary : one line for ``prt info`` and the docs.
    check : rules across members beyond shapes (e.g. an index array that must stay below a
        length), ``check(arrays) -> problem text or None``; shapes are checked before it runs.
    per_texel : rows are the covered texels of an atlas the file holds (conventions §11),
        not the mesh's vertices.
    """

    name: str
    members: tuple
    per_channel: bool
    summary: str
    check: Callable | None = None
    per_texel: bool = False

    def bind(self, arrays: dict) -> dict:
        """Match ``arrays`` ({member name: ndarray}) against the members' shapes.

        Returns the symbol lengths ({"V": …, "C": …, …}); raises ValueError with a one-line
        problem (missing member, wrong dtype kind, wrong shape, disagreeing lengths).
        """
        dims: dict = {}
        where: dict = {}
        for m in self.members:
            a = arrays.get(m.name)
            if a is None and m.optional:
                continue
            if a is None:
                raise ValueError(f"has no {m.name!r} array (a {self.name} transport holds "
                                 f"{', '.join(repr(x.name) for x in self.members if not x.optional)})")
            want = np.dtype(m.dtype).kind
            ok = a.ndim == len(m.shape) and a.dtype.kind == want
            for axis, sym in enumerate(m.shape if ok else ()):
                n = int(a.shape[axis])
                if isinstance(sym, int):
                    ok &= n == sym
                elif dims.setdefault(sym, n) != n:
                    raise ValueError(f"{m.name!r} must be {m.shape_text()} with "
                                     f"{_symbol_text(sym)} = {dims[sym]} as in "
                                     f"{where[sym]!r}, got {a.shape}")
                where.setdefault(sym, m.name)
            if not ok:
                what = "a float" if want == "f" else "an integer"
                raise ValueError(f"{m.name!r} of a {self.name} transport must be {what} "
                                 f"{m.shape_text()} array, got {a.dtype} {a.shape}")
        return dims


def _glossy_bands_problem(arrays: dict, member: str) -> str | None:
    """The visibility of an n-band glossy transport has (2n − 1)² columns (conventions §8)."""
    nb = sh.bands_from_coeffs(arrays["transport"].shape[1])
    w = arrays[member].shape[-1]
    if w != (2 * nb - 1) ** 2:
        return (f"{member!r} has {w} columns, but the visibility of a {nb}-band glossy "
                f"transport has (2·{nb} − 1)² = {(2 * nb - 1) ** 2}")
    return None


def _check_glossy(arrays: dict) -> str | None:
    return _glossy_bands_problem(arrays, "visibility")


def _check_glossy_cpca(arrays: dict) -> str | None:
    problem = _glossy_bands_problem(arrays, "cpca_mean")
    if problem:
        return problem
    k = arrays["cpca_mean"].shape[0]
    cluster = arrays["cpca_cluster"]
    if k < 1:
        return "'cpca_mean' holds no cluster"
    if cluster.size and (cluster.min() < 0 or cluster.max() >= k):
        return (f"'cpca_cluster' must index the {k} clusters (0 … {k - 1}), got values "
                f"{cluster.min()} … {cluster.max()}")
    return None


#: The glossy kinds' diffuse part: the same for every colour channel (conventions §8).
_GLOSSY_DIFFUSE = Member("transport", ("V", "C"))

def _check_texel(arrays: dict) -> str | None:
    """The atlas of a per-texel kind (conventions §11): the covered texels are the rows, in
    raster order, and every other texel reads one of them or nothing (−1)."""
    rows, coverage = arrays["texel_rows"], arrays["coverage"]
    p = arrays["transport"].shape[0]
    if rows.shape[0] != rows.shape[1]:
        return f"'texel_rows' must be a square atlas, got {rows.shape}"
    if coverage.size and (coverage.min() < 0 or coverage.max() > 1):
        return "'coverage' must be 0 or 1"
    own = rows.reshape(-1)[coverage.reshape(-1) > 0]
    if own.size != p or not np.array_equal(own, np.arange(p)):
        return (f"the {own.size} covered texels must be the {p} rows in raster order "
                "('texel_rows' at covered texels: 0, 1, 2, …)")
    if rows.size and (rows.min() < -1 or rows.max() >= p):
        return f"'texel_rows' must index the {p} rows or be −1, got {rows.min()} … {rows.max()}"
    uv = arrays["atlas_uv"]
    if uv.size and not (np.isfinite(uv).all() and uv.min() >= 0.0 and uv.max() <= 1.0):
        return "'atlas_uv' must be finite UVs in [0, 1]"
    return None


#: The atlas members of a per-texel kind (conventions §11): the texel → row map (−1: none),
#: the coverage mask (1: the texel's own row) and each face corner's atlas UV.
_ATLAS = (Member("texel_rows", ("N", "N"), dtype="int32"),
          Member("coverage", ("N", "N"), dtype="uint8"),
          Member("atlas_uv", ("F", 3, 2)))


def _check_diffuse(arrays: dict) -> str | None:
    """``lights_indirect`` holds the coefficients of b > n bands: b² of them; the back's
    members come with the back, and its parts match the front's."""
    a = arrays.get("lights_indirect")
    if a is not None:
        width, n = a.shape[1], arrays["transport"].shape[1]
        b = int(round(width ** 0.5))
        if b * b != width or width <= n:
            return (f"'lights_indirect' has {width} columns: it must be b² for a band count b "
                    f"above the transport's {sh.bands_from_coeffs(n)} (more than {n} columns)")
    for part in ("direct", "lights_indirect"):
        if ("back_" + part in arrays) and "back" not in arrays:
            return f"'back_{part}' without 'back': the back's parts come with the back"
        if "back" in arrays and (part in arrays) != ("back_" + part in arrays):
            have, lack = ((part, "back_" + part) if part in arrays else ("back_" + part, part))
            return f"a two-sided transport with {have!r} needs {lack!r} too"
    return None

def _sides(rows: str, per_channel: bool) -> tuple:
    """The optional members a diffuse kind holds beside its transport, for rows ``rows``
    (``"V"`` per vertex, ``"P"`` per texel); files baked before a member existed leave it out.

    - ``direct`` (rows, n²): the direct part T⁰ of an interreflected transport, kept beside
      the total so that the SH of lights split off the map (conventions §7) reaches the image
      through the indirect part only (their direct light is traced per pixel); the same for
      every colour channel: the direct part carries no albedo.
    - ``lights_indirect`` (rows, L[, 3]): the indirect part T − T⁰ at more bands than the
      transport (L = b², b > n), which the lights' SH goes through instead, so that a sun's
      bounce light lands where the sun puts it, not where its n-band blur would (§5, §7;
      ``--light-bands``).
    - ``back``, ``back_direct``, ``back_lights_indirect``: the backs of a two-sided bake
      (``--two-sided``, §12) — the same points with their normals negated, the hemisphere
      behind the surface, with its own parts; without them a back is black (one-sided).
    """
    rgb = (3,) if per_channel else ()
    return (Member("direct", (rows, "C"), optional=True),
            Member("lights_indirect", (rows, "L", *rgb), optional=True),
            Member("back", (rows, "C", *rgb), optional=True),
            Member("back_direct", (rows, "C"), optional=True),
            Member("back_lights_indirect", (rows, "L", *rgb), optional=True))


#: Every transport kind prt reads and writes (conventions §5). A new kind is one entry: its
#: members and shapes; the loader, the writer and ``prt info`` follow from the table.
KINDS = {k.name: k for k in (
    TransportKind("diffuse", (Member("transport", ("V", "C")), *_sides("V", False)),
                  per_channel=False, check=_check_diffuse,
                  summary="diffuse transport, the same for every colour channel"),
    TransportKind("diffuse-rgb", (Member("transport", ("V", "C", 3)), *_sides("V", True)),
                  per_channel=True, check=_check_diffuse,
                  summary="diffuse transport, one vector per colour channel"),
    TransportKind("glossy", (_GLOSSY_DIFFUSE,
                             Member("visibility", ("V", "W"), also=("float16",))),
                  per_channel=False, check=_check_glossy,
                  summary="glossy transfer (conventions §8): the diffuse part and each "
                          "vertex's visibility at 2n − 1 bands, M_p = G·v_p"),
    TransportKind("glossy-cpca", (_GLOSSY_DIFFUSE,
                                  Member("cpca_mean", ("K", "W")),
                                  Member("cpca_basis", ("K", "N", "W")),
                                  Member("cpca_weights", ("V", "N"), also=("float16",)),
                                  Member("cpca_cluster", ("V",), dtype="int32")),
                  per_channel=False, check=_check_glossy_cpca,
                  summary="glossy transfer compressed by CPCA (Sloan et al. 2003): K cluster "
                          "means and N-vector bases of the visibility, per-vertex weights"),
    TransportKind("glossy-texel", (Member("transport", ("P", "C")),
                                   Member("visibility", ("P", "W"), also=("float16",)),
                                   *_ATLAS),
                  per_channel=False, check=lambda a: _check_glossy(a) or _check_texel(a),
                  per_texel=True,
                  summary="glossy transfer per texel of a UV atlas (conventions §8, §11): the "
                          "diffuse part and each texel's visibility at 2n − 1 bands"),
    TransportKind("diffuse-texel", (Member("transport", ("P", "C")), *_sides("P", False),
                                    *_ATLAS),
                  per_channel=False, check=lambda a: _check_diffuse(a) or _check_texel(a),
                  per_texel=True,
                  summary="diffuse transport per texel of a UV atlas (conventions §11), the "
                          "same for every colour channel"),
    TransportKind("diffuse-texel-rgb", (Member("transport", ("P", "C", 3)),
                                        *_sides("P", True), *_ATLAS),
                  per_channel=True, check=lambda a: _check_diffuse(a) or _check_texel(a),
                  per_texel=True,
                  summary="diffuse transport per texel of a UV atlas (conventions §11), one "
                          "vector per colour channel"),
)}


def transport_kind(kind: str) -> TransportKind:
    """The :class:`TransportKind` named ``kind``; ParameterError naming ``kind`` otherwise."""
    spec = KINDS.get(kind)
    if spec is None:
        raise ParameterError("{kind} must be one of {names}, got {got}",
                             names=", ".join(KINDS), got=repr(kind))
    return spec


def kind_of(transport: np.ndarray, members) -> str:
    """The kind (a key of :data:`KINDS`) whose members are ``transport`` and ``members``
    (names of the other arrays): the one kind that needs none missing, allows all of them and
    has the transport's per-channel shape. Raises ValueError when no kind fits."""
    names = {"transport", *members}
    per_channel = np.ndim(transport) == 3
    for name, spec in KINDS.items():
        allowed = {m.name for m in spec.members}
        needed = {m.name for m in spec.members if not m.optional}
        if needed <= names <= allowed and spec.per_channel == per_channel:
            return name
    raise ValueError(f"no transport kind holds the members {sorted(names)}")


def diffuse_kind_of(transport: np.ndarray) -> str:
    """The diffuse kind of an array by its shape: (V, n²) → diffuse, (V, n², 3) → diffuse-rgb.

    The rule version 1 relied on (it could hold nothing else), and what :func:`save_transport`
    assumes when it is given no kind. Raises ValueError for any other shape.
    """
    t = np.asarray(transport)
    if t.ndim == 2:
        return "diffuse"
    if t.ndim == 3 and t.shape[2] == 3:
        return "diffuse-rgb"
    raise ValueError(f"transport must be (V, n²) or (V, n², 3), got {t.shape}")


# --------------------------------------------------------------------------- the file

@dataclass
class Transport:
    """Per-vertex transport of one kind: ``transport`` (the diffuse part, (V, n²) or
    (V, n², 3) float32), the kind's other members in ``arrays`` ({name: ndarray}), ``meta``."""

    transport: np.ndarray
    meta: dict = field(default_factory=dict)
    path: str | None = None
    arrays: dict = field(default_factory=dict)

    @property
    def bands(self) -> int:
        return sh.bands_from_coeffs(self.transport.shape[1])

    @property
    def n_vertices(self) -> int:
        """Rows of a per-vertex kind (the mesh's vertices); a per-texel file records its mesh's
        count in ``meta["n_vertices"]``."""
        if self.per_texel:
            return int(self.meta.get("n_vertices", -1))
        return self.transport.shape[0]

    @property
    def per_texel(self) -> bool:
        """Rows are the texels of the atlas the file holds (conventions §11)."""
        spec = KINDS.get(self.kind)
        return bool(spec is not None and spec.per_texel)

    @property
    def per_channel(self) -> bool:
        return self.transport.ndim == 3

    @property
    def kind(self) -> str:
        """What the file holds (conventions §5; a key of :data:`KINDS`): the stored ``kind``.

        :func:`load_transport` always sets it (from a version-1 file's shape, the only kinds
        version 1 could hold). A Transport built in memory without one has the diffuse kind of
        its array's shape.
        """
        stored = self.meta.get("kind")
        if stored:
            return str(stored)
        return diffuse_kind_of(self.transport)

    @property
    def fingerprint(self) -> str:
        return str(self.meta.get("fingerprint", ""))


def _prepare(path, transport, meta: dict, kind: str | None, arrays: dict | None,
             streamed: dict | None = None):
    """Check members against their kind and cast them: (stored members, file metadata).

    streamed : {name: (shape, dtype)} of members written elsewhere (:class:`TransportStream`),
    checked for shape and type only."""
    t = np.asarray(transport)
    kind = kind or meta.get("kind") or diffuse_kind_of(t)
    spec = transport_kind(kind)
    members = {"transport": t, **{k: np.asarray(v) for k, v in (arrays or {}).items()}}
    for name, (shape, dtype) in (streamed or {}).items():
        members[name] = np.broadcast_to(np.zeros((), dtype=dtype), shape)
    extra = set(members) - {m.name for m in spec.members}
    if extra:
        raise ValueError(f"a {kind} transport has no member {sorted(extra)[0]!r}")
    dims = spec.bind(members)
    bands = sh.bands_from_coeffs(dims["C"])
    if spec.check is not None:
        problem = spec.check({m.name: members[m.name] for m in spec.members
                              if m.name in members})
        if problem:
            raise ValueError(problem)
    stored = {}
    for m in spec.members:
        if m.name in (streamed or {}) or m.name not in members:
            continue                         # streamed elsewhere, or an optional member left out
        a = members[m.name]
        if a.dtype.kind == "f":
            _check_storable(a, m.name, path)
        dtype = a.dtype if a.dtype.name in m.also else np.dtype(m.dtype)
        stored[m.name] = a.astype(dtype, copy=False)
    m = dict(meta)
    m.update(format=TRANSPORT_FORMAT, version=FORMAT_VERSION, kind=kind, bands=bands,
             per_channel=spec.per_channel, convention=TRANSPORT_CONVENTION)
    if spec.per_texel:
        m.update(n_texels=dims["P"], texels=dims["N"], n_faces=dims["F"])
    else:
        m["n_vertices"] = dims["V"]
    return stored, m


def save_transport(path, transport: np.ndarray, meta: dict, *, kind: str | None = None,
                   arrays: dict | None = None) -> None:
    """Write a transport file (sidecar version 2).

    transport : (V, n²) or (V, n², 3), the diffuse part. meta : should carry fingerprint,
    n_faces, mode, … kind : a key of :data:`KINDS`; default ``meta["kind"]``, else the diffuse
    kind of the array's shape. arrays : the kind's other members ({name: ndarray}); optional
    members may be left out.
    Raises ParameterError for an unknown kind, ValueError for arrays that do not fit it,
    OutputError for values a float32 file cannot hold.
    """
    stored, m = _prepare(path, transport, meta, kind, arrays)
    save_npz(path, stored, m)


class TransportStream:
    """A transport file written while it is baked: one member streamed by rows, then the rest.

    ``rows`` takes row blocks in any order (``stream.rows[a:b] = block``, a
    :class:`~.npz.RowMember`: the glossy bake's visibility is written as its chunks land and
    never held whole); :meth:`finish` checks the other members against the kind as
    :func:`save_transport` does, writes them and renames the file into place. Leaving the
    ``with`` block without :meth:`finish` (an error, Ctrl-C) leaves nothing behind.

    kind : a key of :data:`KINDS`; name : the streamed member; shape : its full shape;
    dtype : its storage type (the member's own or one of its ``also`` types).
    """

    def __init__(self, path, kind: str, name: str, shape, dtype):
        from .npz import NpzWriter, check_rows_storable

        spec = transport_kind(kind)
        member = {m.name: m for m in spec.members}.get(name)
        if member is None:
            raise ValueError(f"a {kind} transport has no member {name!r}")
        dtype = np.dtype(dtype)
        if dtype.name not in (member.dtype, *member.also):
            raise ValueError(f"{name!r} is stored as {member.dtype} or "
                             f"{', '.join(member.also) or 'nothing else'}, got {dtype}")
        self.path, self.kind, self.name = path, kind, name
        self.shape, self.dtype = tuple(int(n) for n in shape), dtype
        self._writer = NpzWriter(path)
        self.rows = self._writer.rows(name, self.shape, dtype,
                                      check=check_rows_storable(dtype, name, path))

    def finish(self, transport: np.ndarray, meta: dict, arrays: dict | None = None) -> None:
        """Write the remaining members and the metadata, and rename the file into place."""
        stored, m = _prepare(self.path, transport, {**meta, "kind": self.kind}, self.kind,
                             arrays, {self.name: (self.shape, self.dtype)})
        if not self.rows.complete:
            self.rows.close()                      # raises: rows are missing
        for name, a in stored.items():
            self._writer.add(name, a)
        self._writer.close(m)

    def abort(self) -> None:
        self._writer.abort()

    def __enter__(self) -> "TransportStream":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._writer.__exit__(exc_type, exc, tb)


def load_transport(path) -> Transport:
    """Read and validate a transport file of version 1 or 2 (see the module docstring)."""
    return transport_from_arrays(read_npz(path), path)


def transport_from_arrays(data: dict, path) -> Transport:
    """Validate the members of a transport file already read by :func:`~.npz.read_npz`."""
    data = dict(data)
    version = check_format(data, TRANSPORT_FORMAT, path)
    check_fields(data, TRANSPORT_FIELDS, path)
    if "transport" not in data:
        raise FormatError("has no 'transport' array", path)
    t = data["transport"]
    if version < 2:
        try:
            kind = diffuse_kind_of(t)
        except ValueError:
            kind = None
        if kind is None or t.dtype.kind != "f":
            raise FormatError("'transport' must be float (V, n²) or (V, n², 3), got {dtype} "
                              "{shape}", path, dtype=str(t.dtype), shape=str(t.shape))
    else:
        kind = typed(data, "kind", "text", path)
        if not kind:
            raise FormatError("has no transport 'kind' (version {version} files store it)",
                              path, version=version)
        if kind not in KINDS:
            raise FormatError("has transport kind {got}, which this prt does not know (it "
                              "reads {names})", path, got=repr(kind), names=", ".join(KINDS))
    spec = KINDS[kind]
    try:
        dims = spec.bind(data)
    except ValueError as exc:
        raise FormatError("{problem}", path, problem=str(exc)) from None
    try:
        bands = sh.bands_from_coeffs(dims["C"])
    except ValueError:
        raise FormatError("'transport' has {n} columns, not a square number", path,
                          n=dims["C"]) from None
    stored = typed(data, "bands", "int", path)
    if stored is not None and stored != bands:
        raise FormatError("'bands' = {stored} disagrees with {n} columns", path, stored=stored,
                          n=dims["C"])
    n_vertices = typed(data, "n_vertices", "int", path)
    if not spec.per_texel and n_vertices is not None and n_vertices != dims["V"]:
        raise FormatError("'n_vertices' disagrees with the transport array", path)
    n_faces = typed(data, "n_faces", "int", path)
    if spec.per_texel and n_faces is not None and n_faces != dims["F"]:
        raise FormatError("'n_faces' disagrees with the 'atlas_uv' array", path)
    if not typed(data, "fingerprint", "text", path):
        # Without it a transport could be applied to the wrong mesh in silence.
        raise FormatError("has no mesh 'fingerprint'; bake it again with prt bake", path)
    present = [m for m in spec.members if m.name in data]
    for m in present:
        if data[m.name].dtype.kind == "f" and not np.all(np.isfinite(data[m.name])):
            raise FormatError("'{name}' contains NaN or Inf", path, name=m.name)
    if spec.check is not None:
        problem = spec.check({m.name: data[m.name] for m in present})
        if problem:
            raise FormatError("{problem}", path, problem=problem)
    members = {m.name: data.pop(m.name) for m in present}
    meta = {k: _from_array(v) for k, v in data.items()}
    meta["kind"] = kind
    t = members.pop("transport")
    return Transport(t, meta, str(path), members)
