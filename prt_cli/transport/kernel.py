"""The bake's chunk kernel: settings → a plan of chunk specs → ``bake_chunk`` → rows.

Every executor runs the same pure code: the thread pool of :mod:`.local` and the Dask
cluster of :mod:`.dask`. A bake is a frozen :class:`BakeSettings`, a :class:`BakeScene` (the
mesh arrays and an Embree scene of them, built once per process, and the P sample points the
rows are baked at, :mod:`.points`) and the list of :class:`ChunkSpec` that :func:`plan` cuts
the points into::

    settings = BakeSettings("interreflected", n_bands=4, samples=256, bounces=2, seed=7)
    scene = BakeScene.from_mesh(mesh)                     # the points: the mesh's vertices
    for spec in plan(scene.n_points, settings):           # any order, any thread, any worker
        rows = bake_chunk(scene, settings, spec)          # ChunkRows: a pure function
        direct[spec.start:spec.stop] = rows.direct
    t = first_bounce_input(direct, albedo)                # then, per bounce and chunk:
    t_next[spec.start:spec.stop] = bounce_rows(rows.gather, albedo, t)

(``albedo`` (P, 3): each point's; a mesh's ``vertex_albedo`` when the points are its vertices.)
The points are what a row is — a vertex of the mesh, or a texel of a UV atlas
(:mod:`prt_cli.atlas`) — and their gather basis says which rows a ray's hit reads back
(:mod:`.points`); nothing below depends on which. "Vertex" in the rest of this module is any
sample point.

``bake_chunk`` needs nothing but its three arguments: no shared state, no random generator
carried from one chunk to the next, no knowledge of the other chunks. Its result is written
into the output wherever and whenever it arrives. A distributed bake keeps each chunk's
gather rows on the worker that traced them and broadcasts ρ ⊙ T^k for every bounce
(:func:`bounce_rows` takes any set of rows; :func:`reflected` and :func:`apply_gather` are its
two halves, the first computed once per bounce, the second per chunk).

Modes are entries of :data:`MODE_KERNELS` (name → :class:`Mode`); :data:`MODES` lists them.
A mode is a chunk function over the same plan and the same block loop. The glossy mode
(per-vertex n² × n² transfer matrices, :mod:`.glossy`) is one of them: it reuses
:func:`blocks`, the per-vertex random numbers and the rays of :mod:`.diffuse` (uniformly
warped), projects the visibility without the cosine and at 2n − 1 bands (which holds the
matrices exactly), and returns it as one more per-vertex field of its rows,
``ChunkRows.visibility``. An executor lands every per-vertex
field the same way — ``out[name][spec.start:spec.stop] = rows`` for each
``(name, rows)`` of :attr:`ChunkRows.fields`, ``out`` sized by :func:`row_widths` — so it
runs the glossy mode with no code of its own (the output of a field may be any object that
takes slice assignment: an array, a memory map, a streaming file writer).

Determinism — what makes the bytes of the transport the same for every plan (one chunk or
many, any chunk size, any order, any number of threads or workers), given the settings:

1. **Random numbers are a function of (seed, point index).** Each per-vertex quantity (the
   lattice's azimuth α_v, the Cranley–Patterson shift, the jittered or i.i.d. points) is a
   fixed run of draws of a PCG64 stream keyed by (seed, stream); a chunk enters the stream
   at its first vertex by jump-ahead (:func:`prt_cli.sampling.vertex_uniforms`), so no chunk
   draws for another and no generator state passes between chunks. Turning 64-bit draws
   into doubles is exact integer arithmetic. (For the lattice and the Cranley–Patterson
   samplers these are the very values prt 0.1 drew for all vertices at once.)
2. **The arithmetic runs on fixed blocks.** The vertices are cut into blocks of
   ``settings.block_vertices`` (a function of the settings only), starting at multiples of
   it; :func:`plan` puts every chunk boundary on a block boundary, and :func:`bake_chunk`
   runs exactly the same numpy calls on each block, with the same shapes and memory layouts,
   whatever chunk the block is in. This matters because the bytes of a row can depend on
   what else is in the call: a BLAS product's rows change in the last bits with the number
   of rows (OpenBLAS's edge kernels; gemv for a single row — measured here: a one-vertex
   chunk changed a transport row by 5.6e-17), and numpy's strided and contiguous loops of a
   transcendental function can differ by an ulp (arctan2, measured). A chunk only copies its
   blocks' results side by side. What is not per block is a function of the settings or of
   the whole scene, computed the same way everywhere: the shared lattice and its SH table, the
   faces' front normals, the sample points and their gather basis (per hit, element-wise).
   The closed form (unshadowed) needs no blocks: it is +, − and × on
   each row's own normal, exact to the bit in any batch.
3. **Each ray's Embree answer depends on that ray alone** (:mod:`prt_cli.raycast`).
4. **Bounces are row-local.** Row v of G (ρ ⊙ T^k) is a sum over row v's stored entries in
   their order (scipy's CSR product), whatever other rows the matrix holds; ρ ⊙ T^k and the
   running sum Σ T^k are element-wise.
5. **BLAS runs on one thread.** A threaded BLAS splits a product's rows between threads,
   which is the hazard of point 2 again: executors call ``bake_chunk`` and
   :func:`bounce_rows` under :func:`prt_cli.parallel.blas_threads` (1) (or with
   OPENBLAS_NUM_THREADS=1 on a worker).

The executors add nothing to the arithmetic: rows land in disjoint slices of the output, in
any order, and the cast to float32 is element-wise. tests/test_kernel.py checks the float64
bytes of every mode and sampler over plans of one chunk, one block per chunk, uneven and
shuffled chunks, on one and two threads.

What the guarantee does not cover: another machine or another numpy/OpenBLAS build (an
AVX-512 and an AVX2 CPU take different code paths for sin/cos and for BLAS kernels), and
other settings — ``block_rays`` is a setting because changing the blocks changes the bits.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from ..conventions import DEFAULT_BANDS, MAX_BANDS, MAX_SEED
from ..errors import ParameterError
from . import diffuse, glossy, interreflect
from .interreflect import (apply_gather, bounce_rows, first_bounce_input,  # noqa: F401
                           reflected)  # (the kernel API)
from .points import SamplePoints, VertexGather

#: Samplers :func:`bake` accepts. ``lattice`` (default) takes the fast shared-set path; the
#: others (for comparisons) give every vertex its own local directions.
SAMPLERS = ("lattice", "lattice-cp", "sobol-cp", "jittered", "random", "uniform")

#: Ray origins are offset along the normal by this fraction of the bounding-box diagonal:
#: ~1000× Embree's float32 hit precision for the scene size, and far below any feature a
#: vertex-resolution bake resolves (contact shadows included).
EPSILON_REL = 1e-4

#: Rays per block, the unit the arithmetic runs on (module docstring, point 2): a block is
#: ⌊BLOCK_RAYS / S⌋ vertices, at least one and at most MAX_BLOCK_VERTICES. Measured on the
#: dragon (256 samples) and Mary (1,024): blocks of 2¹⁶ rays bake 4-10 % faster than blocks
#: of 2¹⁴ (a block is ~100 numpy calls, and each worker's numpy runs between its own traces)
#: and no slower than 2¹⁸ (whose ray arrays no longer fit a core's cache).
BLOCK_RAYS = 1 << 16

#: Most vertices per block: the per-vertex arrays ((B, n²) SH rows and their rotation) stay
#: in cache, and a bake of a few hundred vertices still has several chunks for the threads
#: and the progress bar.
MAX_BLOCK_VERTICES = 256

#: The per-vertex samplers evaluate the SH basis per ray: a block holds at most this many
#: values (B·S·n² float64, 32 MB), as the chunks of prt 0.1 did.
MAX_BLOCK_SH_VALUES = 1 << 22

#: Rays per chunk when no chunk size is given: a chunk is ⌊CHUNK_RAYS / S⌋ vertices rounded
#: up to whole blocks. One chunk is traced by one thread; ~20-40 ms of Embree work keeps the
#: threads' finishing times within a few per cent of each other at the end of a bake.
CHUNK_RAYS = 1 << 17

MAX_SAMPLES = 1 << 20
MAX_BOUNCES = 1000

#: The lights' bands an interreflected bake carries when asked for ``"auto"`` (the default of
#: :func:`~prt_cli.transport.bake` and ``prt bake --light-bands``) and its own bands are fewer.
#: Measured on the sunlit room (tests/test_sunlit_room.py, 6 bands, 2 bounces, 512 samples;
#: the sun's light against an independent path tracer): 1.99 % off without light bands, 1.57 %
#: at 10, 1.17 % at 12, 1.00 % at 16 — 12 takes four fifths of what 16 gains, for 1.4× the
#: bake time and 3× the file where 16 takes 2.6× and 4.5× (bench/bench_light_bands.py;
#: docs/accuracy.md, docs/benchmarks.md).
AUTO_LIGHT_BANDS = 12


def _whole(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def resolve_light_bands(light_bands, mode: str, n_bands, bounces) -> int:
    """The lights' bands a bake of these settings carries (:attr:`BakeSettings.light_bands`):
    a number as given (0: none; :class:`BakeSettings` checks it), and for ``"auto"`` (or
    None) :data:`AUTO_LIGHT_BANDS` when the bake gathers bounce light (interreflected, bounces
    ≥ 1) at fewer bands, else 0 — the one place the default is decided, for the API, ``prt
    bake`` and a Dask cluster alike."""
    if light_bands is None or (isinstance(light_bands, str) and light_bands.strip() == "auto"):
        gathers = (mode == "interreflected" and _whole(bounces) and bounces > 0)
        below = _whole(n_bands) and n_bands < AUTO_LIGHT_BANDS
        return AUTO_LIGHT_BANDS if gathers and below else 0
    if isinstance(light_bands, str):
        try:
            return int(light_bands)
        except ValueError:
            raise ParameterError("{light_bands} must be auto, 0 or between 1 and {hi}, got "
                                 "{got!r}", hi=MAX_BANDS, got=light_bands) from None
    return light_bands


@dataclass(frozen=True)
class BakeSettings:
    """Everything a chunk's result depends on besides the mesh: frozen, hashable, picklable.

    mode : a name of :data:`MODES`; n_bands : 1 … :data:`~prt_cli.conventions.MAX_BANDS` (n²
    coefficients; glossy 2 … 8); samples : rays per sample point S (traced modes); bounces :
    interreflection bounces (interreflected mode); seed : 0 … 2⁶³ − 1; sampler : one of :data:`SAMPLERS`; control_variate : subtract the occluded
    part from the closed form (default) rather than sum the visible part; epsilon : ray-origin
    offset in world units (None: EPSILON_REL × the mesh's bounding-box diagonal); two_sided :
    back faces reflect in the gather; block_rays : rays per block (module docstring);
    light_bands : interreflection only: carry the bounces at this many bands (0, or at most
    ``n_bands``: at ``n_bands``), so that the SH of lights split off a map reaches the image
    through an indirect part sharper than the transport's (:attr:`bounce_bands`); a number
    here — :func:`resolve_light_bands` turns the API's ``"auto"`` into one.

    Raises :class:`~prt_cli.errors.ParameterError` naming the parameter at fault. Fields a
    mode does not use (samples for unshadowed, bounces for all but interreflected) are not
    checked, as the command line never did.
    """

    mode: str = "shadowed"
    n_bands: int = DEFAULT_BANDS
    samples: int = 256
    bounces: int = 1
    seed: int = 0
    sampler: str = "lattice"
    control_variate: bool = True
    epsilon: float | None = None
    two_sided: bool = False
    block_rays: int = BLOCK_RAYS
    light_bands: int = 0

    def __post_init__(self):
        if self.mode not in MODE_KERNELS:
            raise ParameterError("{mode} must be one of {choices}, got {got!r}",
                                 choices=", ".join(MODES), got=self.mode)
        set_ = object.__setattr__
        set_(self, "n_bands", glossy.check_glossy_bands(self.n_bands) if self.mode == "glossy"
             else diffuse.check_n_bands(self.n_bands))
        if self.traced:
            if not _whole(self.samples) or not 1 <= self.samples <= MAX_SAMPLES:
                raise ParameterError("{samples} must be between 1 and {hi}, got {got}",
                                     hi=MAX_SAMPLES, got=self.samples)
            set_(self, "samples", int(self.samples))
        if self.mode == "interreflected":
            if not _whole(self.bounces) or not 0 <= self.bounces <= MAX_BOUNCES:
                raise ParameterError("{bounces} must be between 0 and {hi}, got {got}",
                                     hi=MAX_BOUNCES, got=self.bounces)
            set_(self, "bounces", int(self.bounces))
        if self.sampler not in SAMPLERS:
            raise ParameterError("{sampler} must be one of {choices}, got {got!r}",
                                 choices=", ".join(SAMPLERS), got=self.sampler)
        if not _whole(self.seed) or not 0 <= self.seed <= MAX_SEED:
            raise ParameterError("{seed} must be an integer from 0 to 2**63-1, got {got!r}",
                                 got=self.seed)
        set_(self, "seed", int(self.seed))
        if self.epsilon is not None:
            set_(self, "epsilon", float(self.epsilon))
        if not _whole(self.block_rays) or self.block_rays < 1:
            raise ParameterError("{block_rays} must be a whole number ≥ 1, got {got!r}",
                                 got=self.block_rays)
        set_(self, "control_variate", bool(self.control_variate))
        set_(self, "two_sided", bool(self.two_sided))
        if self.light_bands != 0:
            try:
                nb = diffuse.check_n_bands(self.light_bands)
            except ParameterError:
                raise ParameterError("{light_bands} must be 0 or between 1 and {hi}, got {got}",
                                     hi=MAX_BANDS, got=self.light_bands) from None
            set_(self, "light_bands", nb)

    @property
    def traced(self) -> bool:
        """The mode casts rays (everything but the closed form)."""
        return MODE_KERNELS[self.mode].traced

    @property
    def gathers(self) -> bool:
        """Chunks return gather rows: interreflection with at least one bounce."""
        return self.mode == "interreflected" and self.bounces > 0

    @property
    def bounce_bands(self) -> int:
        """Bands the direct part is traced at and the bounces carried at: ``light_bands`` when
        the mode gathers and it is above ``n_bands``, else ``n_bands``. The first n² columns
        are the transport's, bit for bit what they are without ``light_bands``; all of them
        make the lights' indirect part."""
        return max(self.n_bands, self.light_bands) if self.gathers else self.n_bands

    @property
    def warp(self) -> str:
        """How the mode's rays are distributed (:data:`.diffuse.WARPS`): uniform in solid
        angle for the glossy matrices, cosine-weighted for the diffuse modes."""
        return "uniform" if self.mode == "glossy" else "cosine"

    @property
    def rays_per_vertex(self) -> int:
        return self.samples if self.traced else 0

    @property
    def block_vertices(self) -> int:
        """Vertices per block: ⌊block_rays / S⌋ within 1 … MAX_BLOCK_VERTICES, fewer for the
        per-vertex samplers at high band counts (:data:`MAX_BLOCK_SH_VALUES`)."""
        if not self.traced:
            return MAX_BLOCK_VERTICES
        rays = self.block_rays
        if self.sampler != "lattice":
            per_ray = (glossy.visibility_size(self.n_bands) if self.mode == "glossy"
                       else self.n_bands * self.n_bands)
            rays = min(rays, MAX_BLOCK_SH_VALUES // per_ray)
        return max(1, min(MAX_BLOCK_VERTICES, rays // self.samples))

    def ray_offset(self, scale: float) -> float:
        """The ray-origin offset for a mesh whose bounding-box diagonal is ``scale``."""
        return self.epsilon if self.epsilon is not None else EPSILON_REL * max(scale, 1e-30)


class ChunkSpec(NamedTuple):
    """Vertices start … stop − 1 of the plan, the chunk numbered ``index``."""

    index: int
    start: int
    stop: int

    @property
    def size(self) -> int:
        return self.stop - self.start


def plan(n_points: int, settings: BakeSettings, chunk_vertices: int | None = None
         ) -> list[ChunkSpec]:
    """Cut sample points 0 … n_points − 1 into chunks of ``chunk_vertices`` points (default
    ⌊CHUNK_RAYS / S⌋), rounded up to whole blocks so that every chunk starts on a block
    boundary (module docstring, point 2); the last chunk ends at n_points.

    Any list of specs whose boundaries are multiples of ``settings.block_vertices`` gives the
    same bytes; this is the even one.
    """
    block = settings.block_vertices
    if chunk_vertices is None:
        chunk_vertices = max(1, CHUNK_RAYS // max(settings.rays_per_vertex, 1))
    if not _whole(chunk_vertices) or chunk_vertices < 1:
        raise ParameterError("{chunk_vertices} must be a whole number ≥ 1, got {got!r}",
                             got=chunk_vertices)
    size = block * math.ceil(chunk_vertices / block)
    return [ChunkSpec(i, a, min(a + size, n_points))
            for i, a in enumerate(range(0, int(n_points), size))]


def blocks(spec: ChunkSpec, settings: BakeSettings) -> list[tuple[int, int]]:
    """The blocks (a, b) of a chunk, global vertex indices; raises ``ValueError`` if the chunk
    does not start on a block boundary (its bytes would depend on the plan)."""
    size = settings.block_vertices
    if spec.start % size:
        raise ValueError(f"chunk {spec.index} starts at vertex {spec.start}, not a multiple "
                         f"of the block size {size}")
    return [(a, min(a + size, spec.stop)) for a in range(spec.start, spec.stop, size)]


@dataclass
class ChunkRows:
    """What :func:`bake_chunk` returns for one chunk of n = spec.size vertices.

    direct : (n, b²) float64, the direct transport T⁰ of the chunk's sample points at
    b = settings.bounce_bands (n² columns unless the lights' bounces are carried at more);
    gather : scipy CSR (n, P) float64 (P the gather basis's columns), the chunk's rows of G
    (interreflection with bounces ≥ 1), else None; rays : rays traced;
    visibility : (n, (2n−1)²) float64, the glossy mode's visibility, which holds the glossy
    transfer matrices exactly (:mod:`.glossy`), else None.
    """

    spec: ChunkSpec
    direct: np.ndarray
    gather: object = None
    rays: int = 0
    visibility: np.ndarray | None = None

    @property
    def fields(self) -> dict:
        """The per-vertex rows of the chunk by field name (``direct``, and ``visibility`` in
        the glossy mode): what an executor writes at rows spec.start … spec.stop − 1 of each
        output (:func:`row_widths`)."""
        out = {"direct": self.direct}
        if self.visibility is not None:
            out["visibility"] = self.visibility
        return out


def row_widths(settings: BakeSettings) -> dict:
    """Columns of each per-vertex field the chunks of ``settings`` return ({name: width}):
    ``direct`` b² (b = ``settings.bounce_bands``), and ``visibility`` (2n − 1)² in the glossy
    mode."""
    out = {"direct": settings.bounce_bands ** 2}
    if settings.mode == "glossy":
        out["visibility"] = glossy.visibility_size(settings.n_bands)
    return out


class BakeScene:
    """What a chunk reads: the mesh arrays, one Embree scene of them, and the sample points.

    vertices : (V, 3) float64; faces : (F, 3) int64; normals : (V, 3) float64, unit — the
    mesh the rays are traced against (its vertex normals orient the faces' fronts for the
    gather); points : the :class:`~.points.SamplePoints` the rows are baked at (default: the
    vertices with their normals); gather : their gather basis (:mod:`.points`; default the
    per-vertex one, which needs the points to be the vertices); fingerprint :
    :func:`prt_cli.formats.mesh_fingerprint` of vertices and faces (the Embree scene is a
    function of it: float32 positions and faces), part of the key a worker caches its scene
    under; robust : Embree's watertight traversal; caster : an existing
    :class:`~prt_cli.raycast.RayCaster` to trace against (it stays the caller's to close).

    The RayCaster is built on first use, with one thread: each ``bake_chunk`` call traces on
    the thread that runs it, and concurrent calls share the one scene (Embree queries are
    thread-safe). Pickling keeps the arrays and drops the Embree scene, which the receiving
    process rebuilds on its first chunk — so a scattered scene costs one BVH build per worker.
    """

    def __init__(self, vertices, faces, normals, *, points=None, gather=None,
                 fingerprint: str | None = None, robust: bool = False, caster=None):
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.normals = np.ascontiguousarray(normals, dtype=np.float64)
        if fingerprint is None:
            from ..formats import mesh_fingerprint

            fingerprint = mesh_fingerprint(self.vertices, self.faces)
        self.fingerprint = str(fingerprint)
        self.robust = bool(robust)
        if points is None:
            if gather is not None:
                raise ValueError("a gather basis belongs to its sample points: pass both")
            points = SamplePoints.of_vertices(self.vertices, self.normals)
        #: The sample points, the rows of the bake (:mod:`.points`).
        self.points = points
        #: Their gather basis; None: the per-vertex one, made on first use.
        self.gather = gather
        #: Bounding-box diagonal (world units), as :attr:`prt_cli.meshio.Mesh.scale`.
        self.scale = float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))
        self._init_runtime(caster)

    @classmethod
    def from_mesh(cls, mesh, *, points=None, gather=None, robust: bool = False,
                  caster=None) -> "BakeScene":
        """The scene of a :class:`~prt_cli.meshio.Mesh` (its arrays are shared, not copied),
        baked at its vertices unless ``points`` (and their ``gather`` basis) are given."""
        return cls(mesh.vertices, mesh.faces, mesh.normals, points=points, gather=gather,
                   fingerprint=mesh.fingerprint, robust=robust, caster=caster)

    def _init_runtime(self, caster=None) -> None:
        self._caster = caster
        self._own_caster = caster is None
        self._lock = threading.Lock()
        self._front = None
        self._basis = self.gather

    def __getstate__(self) -> dict:
        return {k: self.__dict__[k] for k in ("vertices", "faces", "normals", "fingerprint",
                                              "robust", "scale", "points", "gather")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._init_runtime()

    @property
    def n_vertices(self) -> int:
        """Vertices of the mesh (V)."""
        return int(self.vertices.shape[0])

    @property
    def n_points(self) -> int:
        """Sample points: the rows of the bake (P)."""
        return len(self.points)

    @property
    def points_are_vertices(self) -> bool:
        """The points are the mesh's own vertex arrays (nothing beyond the mesh to key)."""
        p = self.points
        return p.positions is self.vertices and p.normals is self.normals

    @property
    def caster(self):
        """The :class:`~prt_cli.raycast.RayCaster` (single-threaded), built on first use."""
        with self._lock:
            if self._caster is None:
                from ..raycast import RayCaster

                self._caster = RayCaster(self.vertices, self.faces, threads=1,
                                         robust=self.robust)
            return self._caster

    def gather_tables(self, two_sided: bool):
        """(the gather basis, front normals (F, 3) float32 — or None when two-sided with a
        basis that has no back rows: back faces then read the front rows)."""
        with self._lock:
            if self._basis is None:
                if self.n_points != self.n_vertices:
                    raise ValueError("the per-vertex gather basis needs the points to be the "
                                     "mesh's vertices: pass the points' own basis")
                self._basis = VertexGather(self.faces, self.n_vertices)
            sided = getattr(self._basis, "back_offset", None) is not None or not two_sided
            if self._front is None and sided:
                self._front = interreflect.front_normals(self).astype(np.float32)
            return self._basis, (self._front if sided else None)

    def close(self) -> None:
        """Free the Embree scene this object built (a caster passed in stays open)."""
        with self._lock:
            if self._caster is not None and self._own_caster:
                self._caster.close()
                self._caster = None

    def __enter__(self) -> "BakeScene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --------------------------------------------------------------------------- modes

def _unshadowed_chunk(scene: BakeScene, settings: BakeSettings, spec: ChunkSpec) -> ChunkRows:
    # Exact per row (diffuse.unshadowed_rows): no blocks needed.
    rows = diffuse.unshadowed_rows(scene.points.normals[spec.start:spec.stop], settings.n_bands)
    return ChunkRows(spec, rows)


#: Held by a chunk while it does its numpy work on a block (making the rays, reducing them)
#: and released while Embree traces them, so one thread at a time is on the Python side, as
#: in prt 0.1's pipeline. Without it, two threads' numpy calls hand the GIL back and forth at
#: almost every call (each hand-over a futex wake-up): the bake on Mary lost ~10 % of its
#: throughput. It changes no result, only who waits.
_NUMPY_TURN = threading.Lock()


def _direct_chunk(scene: BakeScene, settings: BakeSettings, spec: ChunkSpec) -> ChunkRows:
    """Shadowed, and interreflected (the direct part plus the gather rows).

    Block by block: make the rays, trace them, reduce them. Tracing a block at a time keeps
    its rays (~400 KB at 16,384 rays) in the core's cache between the three steps; tracing a
    whole chunk in one call (after copying the blocks' rays together) was slower on the dragon.
    """
    s, nb, sampler = settings.samples, settings.n_bands, settings.sampler
    eps = settings.ray_offset(scene.scale)
    gathers = settings.gathers
    if gathers:
        basis, front = scene.gather_tables(settings.two_sided)
    caster = scene.caster
    positions, normals = scene.points.positions, scene.points.normals
    wide = settings.bounce_bands
    with _NUMPY_TURN:
        u = diffuse.point_randoms(sampler, s, settings.seed, spec.start, spec.stop)
        direct = np.empty((spec.size, wide * wide))
    rows = []
    for a, b in blocks(spec, settings):
        i, j = a - spec.start, b - spec.start
        with _NUMPY_TURN:
            origins, dirs, state = diffuse.block_rays(caster.local(positions[a:b]),
                                                      normals[a:b], u[i:j], sampler, s, eps)
        if gathers:
            hits = caster.intersect(origins, dirs, local=True)
            blocked = hits.prim >= 0
        else:
            blocked = caster.occluded(origins, dirs, local=True)
        with _NUMPY_TURN:
            direct[i:j, :nb * nb] = diffuse.block_direct(blocked, normals[a:b], state,
                                                         sampler, s, nb,
                                                         settings.control_variate)
            if wide > nb:
                # The lights' bands from the same rays. The transport's n² columns come from
                # the n-band call above, so that they keep their bytes (a wider product may
                # round them differently in the last bit).
                direct[i:j, nb * nb:] = diffuse.block_direct(
                    blocked, normals[a:b], state, sampler, s, wide,
                    settings.control_variate)[:, nb * nb:]
            if gathers:
                rows.append(interreflect.gather_rows(basis, hits, dirs, b - a, s, front))
    gather = None
    if gathers:
        import scipy.sparse as sp

        with _NUMPY_TURN:
            gather = sp.vstack(rows, format="csr") if len(rows) > 1 else rows[0]
    return ChunkRows(spec, direct, gather, spec.size * s)


def _glossy_chunk(scene: BakeScene, settings: BakeSettings, spec: ChunkSpec) -> ChunkRows:
    """Glossy: the visibility that holds the transfer matrices, and the diffuse part they hold
    (:mod:`.glossy`), from uniformly warped rays, block by block like :func:`_direct_chunk`."""
    s, nb, sampler = settings.samples, settings.n_bands, settings.sampler
    eps = settings.ray_offset(scene.scale)
    caster = scene.caster
    positions, normals = scene.points.positions, scene.points.normals
    with _NUMPY_TURN:
        u = diffuse.point_randoms(sampler, s, settings.seed, spec.start, spec.stop)
        direct = np.empty((spec.size, nb * nb))
        vis = np.empty((spec.size, glossy.visibility_size(nb)))
    for a, b in blocks(spec, settings):
        i, j = a - spec.start, b - spec.start
        with _NUMPY_TURN:
            origins, dirs, state = diffuse.block_rays(caster.local(positions[a:b]),
                                                      normals[a:b], u[i:j], sampler, s, eps,
                                                      "uniform")
        blocked = caster.occluded(origins, dirs, local=True)
        with _NUMPY_TURN:
            direct[i:j], vis[i:j] = glossy.block_glossy(
                blocked, normals[a:b], state, sampler, s, nb, settings.control_variate)
    return ChunkRows(spec, direct, None, spec.size * s, vis)


@dataclass(frozen=True)
class Mode:
    """One bake mode: its name, whether it casts rays, and its chunk function
    ``chunk(scene, settings, spec) -> ChunkRows``."""

    name: str
    traced: bool
    chunk: Callable[[BakeScene, BakeSettings, ChunkSpec], ChunkRows]


#: The modes by name.
MODE_KERNELS: dict[str, Mode] = {
    m.name: m for m in (Mode("unshadowed", False, _unshadowed_chunk),
                        Mode("shadowed", True, _direct_chunk),
                        Mode("interreflected", True, _direct_chunk),
                        Mode("glossy", True, _glossy_chunk))}

#: Mode names :func:`bake` accepts.
MODES = tuple(MODE_KERNELS)


def bake_chunk(scene: BakeScene, settings: BakeSettings, spec: ChunkSpec) -> ChunkRows:
    """The rows of one chunk: a pure function of the scene's arrays (mesh, sample points and
    their gather basis), the settings and the spec.

    Call it under single-threaded BLAS (module docstring, point 5). Safe to call from several
    threads at once on one scene.
    """
    return MODE_KERNELS[settings.mode].chunk(scene, settings, spec)
