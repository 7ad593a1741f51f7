"""The bake on this machine: the kernel's chunks on a pool of threads, then the bounces.

:func:`bake` plans the chunks (:func:`.kernel.plan`), runs :func:`.kernel.bake_chunk` on
:func:`prt_cli.parallel.shared_pool` — each call traces its rays on its own thread (Embree
releases the GIL) while another makes or reduces its rays (one thread at a time on the numpy
side, see the kernel's ``_NUMPY_TURN``) — and writes each chunk's rows into the output as it
completes, in whatever order. A few chunks per thread are in flight at a time, so memory
stays that of a few chunks beyond the output. The bounces then run on the whole gather
matrix with the kernel's :func:`.kernel.bounce_rows`, the arithmetic a distributed bake runs
chunk by chunk.

Throughput (bench/bench_raycast.py, the dragon at 256 samples, two threads, interleaved with
prt 0.1's pipeline on a shared 2-core machine): 87 % of the raw Embree ceiling (median of
12), against 90 % for prt 0.1, whose main thread did all the numpy work beside two
Embree-only threads. Running the numpy work on the workers costs those few per cent; it
buys chunks that any executor can run anywhere.

The output is bitwise identical for any thread count and chunk size (the kernel's module
docstring says why); ``block_rays`` is the one tuning knob that changes the bits.
"""

from __future__ import annotations

import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field

import numpy as np

from ..conventions import DEFAULT_BANDS
from ..errors import ParameterError
from ..parallel import available_cores, blas_threads, check_threads, shared_pool
from . import interreflect
from .diffuse import unshadowed_rows
from .kernel import (BLOCK_RAYS, CHUNK_RAYS, BakeScene, BakeSettings, bake_chunk, plan,
                     row_widths)
from .points import TwoSidedGather, VertexGather, vertex_points
from .points import two_sided as two_sided_points

#: Chunks queued per thread: one running, one waiting, so no thread idles between chunks.
IN_FLIGHT_PER_THREAD = 2

#: Storage types of the glossy visibility: float16 halves the file (|v_k| ≤ √(2π), so its
#: rounding is ≤ 1.2e-3 absolute; docs/accuracy.md measures what it does to an image).
GLOSSY_STORAGE = ("float32", "float16")


@dataclass
class BakeResult:
    """transport : (V, n²) or (V, n², 3) float32, the diffuse part; meta : file metadata;
    stats : timings; direct : (V, n²) float32, the direct part T⁰ of an interreflected
    transport (bounces ≥ 1), else None — kept beside the total so that lights split off a map
    reach the image through the indirect part only (conventions §5, §7); members : the kind's
    other members (the glossy mode's ``visibility`` (V, (2n−1)²), which holds its transfer
    matrices, or the output it was written to); :attr:`arrays` gives both as file members."""

    transport: np.ndarray
    meta: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    direct: np.ndarray | None = None
    members: dict = field(default_factory=dict)

    @property
    def arrays(self) -> dict:
        """The transport kind's members beside ``transport`` ({name: array}) for
        :func:`~prt_cli.formats.save_transport`: ``direct`` when kept, and the mode's own."""
        out = {} if self.direct is None else {"direct": self.direct}
        out.update(self.members)
        return out

    @property
    def kind(self) -> str:
        """The transport kind of the result (conventions §5): the one of the table of kinds
        (:data:`prt_cli.formats.KINDS`) that holds its members."""
        from ..formats.transport import kind_of

        return kind_of(self.transport, self.arrays)


# --------------------------------------------------------------------------- bake

def bake(mesh, mode: str = "shadowed", n_bands: int = DEFAULT_BANDS, samples: int = 256, bounces: int = 1,
         seed: int = 0, threads: int | None = None, progress=None, *, two_sided: bool = False,
         sampler: str = "lattice", control_variate: bool = True, epsilon: float | None = None,
         robust: bool = False, chunk_rays: int | None = None, caster=None,
         block_rays: int = BLOCK_RAYS, visibility_out=None,
         storage: str = "float32", executor=None, points=None, gather=None,
         albedo=None, light_bands: int = 0) -> BakeResult:
    """Bake the transport of a :class:`~prt_cli.meshio.Mesh`.

    mode : ``unshadowed`` | ``shadowed`` | ``interreflected`` | ``glossy``; n_bands : 1 … 16
    (glossy: 2 … 8);
    samples : rays per vertex S; bounces : interreflection bounces (0 = shadowed only);
    seed : makes the output bitwise reproducible; threads : worker threads (default: every
    core); progress : object with ``update(n_vertices)`` (e.g. :class:`prt_cli.progress.Progress`),
    called once per vertex chunk — an exception raised there (Ctrl-C) aborts the bake.
    two_sided : bake the backs of the surfaces too (the points again with negated normals;
    conventions §12): ``result.arrays["back"]`` (and ``back_direct``, ``back_lights_indirect``
    beside ``direct``, ``lights_indirect``), and in the gather a hit on a back reads the back's
    rows (a glossy bake has no back); sampler : see :data:`.kernel.SAMPLERS`;
    control_variate : subtract the occluded part from the closed form (default) rather than
    summing the visible part; epsilon : ray-origin offset (default EPSILON_REL × diagonal);
    robust : Embree's watertight traversal; chunk_rays : rays per chunk (scheduling only, the
    bytes do not depend on it; default: the executor's, CHUNK_RAYS here); caster : a
    :class:`~prt_cli.raycast.RayCaster` to trace against instead of the mesh's own;
    block_rays : see :data:`.kernel.BLOCK_RAYS`.
    light_bands : interreflected mode: also keep the indirect part T − T⁰ at this many bands
    (above ``n_bands``) as ``result.arrays["lights_indirect"]``, which the SH of lights split
    off a map goes through (conventions §5); 0 or ≤ ``n_bands``: none.
    visibility_out : where the glossy mode's visibility goes, rows written as chunks land
    (anything taking ``out[a:b] = rows``: a streaming member of
    :class:`prt_cli.formats.NpzWriter`, a memory map); default a new in-memory array of
    ``storage`` (``float32`` or ``float16``).
    executor : where the traced part runs (chunks, then bounces) — a callable
    ``executor(scene, settings, albedo, progress, chunk_rays, outputs) -> (transport (V, …)
    float64, direct (V, n²) float64 T⁰, rays, info dict)`` that writes every per-vertex field
    of the chunks' rows other than ``direct`` into ``outputs[name]`` (:func:`run_chunks`), such
    as :class:`prt_cli.transport.dask.DaskExecutor`; default (None): this machine's
    ``threads`` (:func:`run_here`). ``info`` may give ``threads`` and ``workers`` for the
    metadata and ``trace_seconds``; it is returned as ``stats["executor"]``.
    points, gather : the :class:`~.points.SamplePoints` to bake at instead of the mesh's
    vertices, and their gather basis (:mod:`.points`; needed with ``points`` when the mode
    gathers); albedo : (P, 3) linear albedo of the points for the bounces (default the mesh's
    ``vertex_albedo``; needed with ``points`` when the mode gathers).

    Returns :class:`BakeResult` with transport (P, n²) float32 (P the points: the vertices by
    default), or (P, n², 3) when the mode is interreflected, bounces ≥ 1 and the albedo is not
    grey; the glossy mode's visibility is ``result.arrays["visibility"]`` (:mod:`.glossy`:
    M_p = G·v_p).
    """
    settings = BakeSettings(mode, n_bands, samples, bounces, seed, sampler, control_variate,
                            epsilon, two_sided, block_rays, light_bands)
    n_threads = check_threads(threads) or available_cores()
    nb = settings.n_bands
    if points is None and (gather is not None or albedo is not None):
        raise ParameterError("{gather} and {albedo} describe the sample {points}: pass them "
                             "with the points")
    n_points = mesh.n_vertices if points is None else len(points)
    if albedo is None:
        if points is not None and settings.gathers:
            raise ParameterError("the bounces need the {albedo} of the sample {points}")
        # Read by the bounces only: points of a bake without them need none of their own.
        albedo = (mesh.vertex_albedo if points is None else
                  np.broadcast_to(np.mean(mesh.vertex_albedo, axis=0), (n_points, 3)))
    albedo = np.asarray(albedo, dtype=np.float64)
    if albedo.shape != (n_points, 3):
        raise ParameterError("{albedo} must be ({n}, 3), one linear RGB per sample point, got "
                             "{shape}", n=n_points, shape=albedo.shape)
    # Two-sided: the backs are baked too, as the same points with negated normals, and a
    # gather hit on a back reads their rows (.points.TwoSidedGather; conventions §12). The
    # glossy mode has no back: its backs render black.
    backs = settings.two_sided and mode != "glossy"
    eps = settings.ray_offset(mesh.scale)
    if backs:
        # (a vertex's back starts where its front does: off the planes of what meets its open
        # edges, .points.vertex_points)
        fronts = (points if points is not None else
                  vertex_points(mesh.vertices, mesh.faces, mesh.normals, eps))
        base = gather
        if base is None:
            if points is not None:
                raise ParameterError("{gather}: a two-sided bake of sample {points} needs "
                                     "their gather basis")
            base = VertexGather(mesh.faces, mesh.n_vertices)
        points, gather = two_sided_points(fronts), TwoSidedGather(base, n_points)
        albedo = np.concatenate([albedo, albedo])
    t0 = time.perf_counter()
    meta = {
        "mode": mode, "bands": nb, "samples": int(samples) if mode != "unshadowed" else 0,
        "bounces": int(bounces) if mode == "interreflected" else 0, "seed": int(seed),
        "epsilon": eps if mode != "unshadowed" else 0.0,
        "sampler": sampler if mode != "unshadowed" else "none",
        "two_sided": bool(two_sided), "n_faces": mesh.n_faces,
        "fingerprint": mesh.fingerprint, "source": str(mesh.path or ""),
        "albedo_source": mesh.albedo_source,
        "albedo_mean": np.asarray(albedo.mean(axis=0), dtype=np.float64),
    }
    if mode == "unshadowed":
        normals = mesh.normals if points is None else points.normals
        t = unshadowed_rows(normals, nb).astype(np.float32)
        if progress is not None:
            progress.update(n_points)
        dt = time.perf_counter() - t0
        meta["bake_seconds"] = dt
        members = {"back": t[n_points:]} if backs else {}
        return BakeResult(t[:n_points], meta, {"rays": 0, "bake_seconds": dt}, None, members)

    outputs, arrays = {}, {}
    if mode == "glossy":
        if storage not in GLOSSY_STORAGE:
            raise ParameterError("{storage} must be one of {names}, got {got!r}",
                                 names=", ".join(GLOSSY_STORAGE), got=storage)
        if visibility_out is None:
            visibility_out = np.empty((n_points, row_widths(settings)["visibility"]),
                                      dtype=storage)
        outputs["visibility"] = arrays["visibility"] = visibility_out
        meta["storage"] = str(np.dtype(getattr(visibility_out, "dtype", storage)))
    if executor is None:
        def executor(scene, settings, albedo, progress, chunk_rays, outputs):
            return run_here(scene, settings, albedo, progress, chunk_rays, n_threads, outputs)
    elif caster is not None:
        raise ParameterError("{caster} traces on this machine: it cannot be used with "
                             "{executor}")
    if points is None:
        # Off the planes of what meets an open or shared edge (.points.vertex_points).
        points = vertex_points(mesh.vertices, mesh.faces, mesh.normals, eps)
    with BakeScene.from_mesh(mesh, points=points, gather=gather, robust=robust,
                             caster=caster) as scene:
        total, direct, rays, info = executor(scene, settings, albedo, progress, chunk_rays,
                                             outputs)
    dt = time.perf_counter() - t0
    t_trace = info.get("trace_seconds", dt)
    meta["bake_seconds"] = dt
    meta["rays"] = rays
    meta["threads"] = int(info.get("threads", n_threads))
    if "workers" in info:
        meta["workers"] = int(info["workers"])
    stats = {"rays": rays, "bake_seconds": dt, "trace_seconds": t_trace,
             "rays_per_second": rays / max(t_trace, 1e-12), "executor": info}
    # The bounces only add to T⁰, which is already here: keeping it costs V·n² floats.
    # (The glossy mode has no bounces: its transport is its direct part.)
    c = nb * nb
    kept = np.ascontiguousarray(direct[:, :c], dtype=np.float32) if settings.gathers else None
    wide = settings.bounce_bands
    if wide > nb:
        # What the lights' SH goes through: the indirect part at the bounces' bands.
        indirect = total - (direct if total.ndim == 2 else direct[:, :, None])
        arrays["lights_indirect"] = indirect.astype(np.float32)
        meta["light_bands"] = wide
        total = total[:, :c]
    total = np.ascontiguousarray(total, dtype=np.float32)
    if backs:
        # rows P … 2P − 1 are the backs: their own members beside the fronts'
        for name in [k for k in arrays if k != "visibility"]:
            arrays["back_" + name] = arrays[name][n_points:]
            arrays[name] = arrays[name][:n_points]
        arrays["back"] = total[n_points:]
        if kept is not None:
            arrays["back_direct"] = kept[n_points:]
            kept = kept[:n_points]
        total = total[:n_points]
    return BakeResult(total, meta, stats, kept, arrays)


def run_here(scene: BakeScene, settings: BakeSettings, albedo: np.ndarray, progress=None,
             chunk_rays: int | None = None, threads: int | None = None,
             outputs: dict | None = None):
    """The default executor of :func:`bake`: the chunks on this machine's ``threads``
    (default every core), then the bounces on the whole gather matrix.

    albedo : (P, 3) float64, linear, per sample point; outputs : where the per-point fields
    other than ``direct`` go (:func:`run_chunks`). Returns (transport (P, …) float64, the
    direct part T⁰ (P, n²) float64 — the transport itself unless the mode gathers —, rays,
    {"threads", "trace_seconds"}).
    """
    n_threads = check_threads(threads) or available_cores()
    t0 = time.perf_counter()
    with blas_threads(1):
        specs = plan(scene.n_points, settings, chunk_points(settings, chunk_rays))
        direct, g, rays = run_chunks(scene, settings, specs, n_threads, progress, outputs)
        t_trace = time.perf_counter() - t0
        total = (interreflect.bounce(direct, g, albedo, settings.bounces)
                 if settings.gathers else direct)
    return total, direct, rays, {"threads": n_threads, "trace_seconds": t_trace}


def trace_direct(mesh, n_bands: int, samples: int, seed: int = 0, *, gather: bool = False,
                 two_sided: bool = False, threads: int | None = None, sampler: str = "lattice",
                 control_variate: bool = True, epsilon: float | None = None,
                 caster=None, chunk_rays: int | None = None, progress=None,
                 block_rays: int = BLOCK_RAYS):
    """The ray-traced part of :func:`bake`: direct transport and the gather matrix.

    Returns (direct (V, n²) float64, G, rays): G is a scipy CSR (V, V) matrix with
    (G f)(v) = (1/S) Σ_s [ray s of v hits a front face] Σ_j w_j f_j — the one-bounce gather of
    a per-vertex quantity f interpolated at the hits — or None unless ``gather``.
    """
    settings = BakeSettings("interreflected" if gather else "shadowed", n_bands, samples,
                            1 if gather else 0, seed, sampler, control_variate, epsilon,
                            two_sided, block_rays)
    n_threads = check_threads(threads) or available_cores()
    with BakeScene.from_mesh(mesh, caster=caster) as scene, blas_threads(1):
        return run_chunks(scene, settings,
                          plan(mesh.n_vertices, settings, chunk_points(settings, chunk_rays)),
                          n_threads, progress)


def chunk_points(settings: BakeSettings, chunk_rays: int | None) -> int:
    """Sample points per chunk for ``chunk_rays`` rays per chunk (None:
    :data:`.kernel.CHUNK_RAYS`)."""
    rays = CHUNK_RAYS if chunk_rays is None else int(chunk_rays)
    return max(1, rays // max(settings.rays_per_vertex, 1))


def run_chunks(scene: BakeScene, settings: BakeSettings, specs, threads: int, progress=None,
               outputs: dict | None = None):
    """Run ``bake_chunk`` for every spec on ``threads`` threads; write rows as they arrive.

    Returns (direct (P, b²) float64 (b = ``settings.bounce_bands``), G (P, P) CSR or None,
    rays). ``progress.update(n)`` is called on this thread as each chunk of n points lands;
    if it raises (or the wait is interrupted), the queued chunks are cancelled and the running
    ones finish before the exception propagates, so no thread outlives the scene.

    outputs : where each per-point field of the rows goes ({name: array-like taking
    ``out[a:b] = rows``}, :func:`.kernel.row_widths`); ``direct`` defaults to a new float64
    array. Every field the chunks return must have an output (the glossy matrices are too
    large to be collected here unasked).
    """
    outputs = dict(outputs or {})
    direct = outputs.setdefault("direct",
                                np.empty((scene.n_points, row_widths(settings)["direct"])))
    missing = set(row_widths(settings)) - set(outputs)
    if missing:
        raise ValueError(f"run_chunks needs an output for {sorted(missing)}")
    gather = [None] * len(specs)
    rays = 0

    def land(rows) -> None:
        nonlocal rays
        for name, values in rows.fields.items():
            outputs[name][rows.spec.start:rows.spec.stop] = values
        gather[rows.spec.index] = rows.gather
        rays += rows.rays
        if progress is not None:
            progress.update(rows.spec.size)

    if threads <= 1 or len(specs) <= 1:
        for spec in specs:
            land(bake_chunk(scene, settings, spec))
    else:
        pool = shared_pool(threads)
        queue = iter(specs)
        pending = set()
        try:
            while True:
                for spec in queue:
                    pending.add(pool.submit(bake_chunk, scene, settings, spec))
                    if len(pending) >= IN_FLIGHT_PER_THREAD * threads:
                        break
                if not pending:
                    break
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    land(f.result())
        except BaseException:
            for f in pending:
                f.cancel()
            wait(pending)
            raise
    g = None
    if settings.gathers:
        import scipy.sparse as sp

        g = sp.vstack(gather, format="csr") if len(gather) > 1 else gather[0]
    return direct, g, rays
