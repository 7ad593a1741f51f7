"""The bake on this machine: rays on Embree's threads, the SH reduction on this one.

Determinism: per-vertex random angles are drawn once for all vertices from the seed, chunks
have a size fixed by the sample count, and each ray's answer depends on that ray only, so the
output is bitwise identical for any thread count.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import sampling, sh
from ..conventions import MAX_SEED
from ..parallel import blas_threads
from ..errors import ParameterError
from ..raycast import RayCaster
from .diffuse import _local_directions, bake_unshadowed, rotate_to_world, zonal_cosine
from .interreflect import _bounce, _front_normals, _gather_block

MODES = ("unshadowed", "shadowed", "interreflected")

#: Samplers :func:`bake` accepts. ``lattice`` (default) takes the fast shared-set path; the
#: others (for comparisons) give every vertex its own local directions.
SAMPLERS = ("lattice", "lattice-cp", "sobol-cp", "jittered", "random", "uniform")

#: Ray origins are offset along the normal by this fraction of the bounding-box diagonal:
#: ~1000× Embree's float32 hit precision for the scene size, and far below any feature a
#: vertex-resolution bake resolves (contact shadows included).
EPSILON_REL = 1e-4

#: Rays traced per chunk (fast path); the vertex chunk is ⌊CHUNK_RAYS / S⌋ vertices. Large
#: enough to keep both Embree threads busy, small enough to stay in a few tens of MB.
CHUNK_RAYS = 1 << 18

MAX_SAMPLES = 1 << 20



@dataclass
class BakeResult:
    """transport : (V, n²) or (V, n², 3) float32; meta : file metadata; stats : timings."""

    transport: np.ndarray
    meta: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- bake

def _check(mode, n_bands, samples, bounces, sampler, seed=0):
    if mode not in MODES:
        raise ParameterError(f"--mode must be one of {', '.join(MODES)}, got {mode!r}")
    nb = sh.check_bands(n_bands)
    if mode != "unshadowed":
        if not isinstance(samples, (int, np.integer)) or samples < 1 or samples > MAX_SAMPLES:
            raise ParameterError(f"--samples must be between 1 and {MAX_SAMPLES}, got {samples}")
    if mode == "interreflected":
        if not isinstance(bounces, (int, np.integer)) or bounces < 0 or bounces > 1000:
            raise ParameterError(f"--bounces must be between 0 and 1000, got {bounces}")
    if sampler not in SAMPLERS:
        raise ParameterError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if (not isinstance(seed, (int, np.integer)) or isinstance(seed, bool)
            or not 0 <= seed <= MAX_SEED):
        raise ParameterError(f"--seed must be an integer from 0 to 2**63-1, got {seed!r}")
    return nb


def bake(mesh, mode: str = "shadowed", n_bands: int = 4, samples: int = 256, bounces: int = 1,
         seed: int = 0, threads: int | None = None, progress=None, *, two_sided: bool = False,
         sampler: str = "lattice", control_variate: bool = True, epsilon: float | None = None,
         robust: bool = False, chunk_rays: int = CHUNK_RAYS, caster: RayCaster | None = None
         ) -> BakeResult:
    """Bake the transport of a :class:`~prt_cli.meshio.Mesh`.

    mode : ``unshadowed`` | ``shadowed`` | ``interreflected``; n_bands : 1 … 16;
    samples : rays per vertex S; bounces : interreflection bounces (0 = shadowed only);
    seed : makes the output bitwise reproducible; threads : Embree worker threads;
    progress : object with ``update(n_vertices)`` (e.g. :class:`prt_cli.progress.Progress`),
    called once per vertex chunk — an exception raised there (Ctrl-C) aborts the bake.
    two_sided : back faces reflect light in the gather; sampler : see :data:`SAMPLERS`;
    control_variate : subtract the occluded part from the closed form (default) rather than
    summing the visible part; epsilon : ray-origin offset (default EPSILON_REL × diagonal).

    Returns :class:`BakeResult` with transport (V, n²) float32, or (V, n², 3) when the mode is
    interreflected, bounces ≥ 1 and the albedo is not grey.
    """
    nb = _check(mode, n_bands, samples, bounces, sampler, seed)
    t0 = time.perf_counter()
    scale = mesh.scale
    eps = float(epsilon) if epsilon is not None else EPSILON_REL * max(scale, 1e-30)
    meta = {
        "mode": mode, "bands": nb, "samples": int(samples) if mode != "unshadowed" else 0,
        "bounces": int(bounces) if mode == "interreflected" else 0, "seed": int(seed),
        "epsilon": eps if mode != "unshadowed" else 0.0,
        "sampler": sampler if mode != "unshadowed" else "none",
        "two_sided": bool(two_sided), "n_faces": mesh.n_faces,
        "fingerprint": mesh.fingerprint, "source": str(mesh.path or ""),
        "albedo_source": mesh.albedo_source,
        "albedo_mean": np.asarray(mesh.vertex_albedo.mean(axis=0), dtype=np.float64),
    }
    if mode == "unshadowed":
        t = bake_unshadowed(mesh, nb)
        if progress is not None:
            progress.update(mesh.n_vertices)
        dt = time.perf_counter() - t0
        meta["bake_seconds"] = dt
        return BakeResult(t, meta, {"rays": 0, "bake_seconds": dt})

    own = caster is None
    if own:
        caster = RayCaster(mesh.vertices, mesh.faces, threads=threads, robust=robust)
    try:
        with blas_threads(1):
            gather = mode == "interreflected" and bounces > 0
            direct, g, rays = _trace(mesh, caster, nb, int(samples), int(seed), eps, sampler,
                                     control_variate, gather, two_sided, chunk_rays, progress)
            t_trace = time.perf_counter() - t0
            total = _bounce(direct, g, mesh.vertex_albedo, int(bounces)) if gather else direct
    finally:
        if own:
            caster.close()
    dt = time.perf_counter() - t0
    meta["bake_seconds"] = dt
    meta["rays"] = rays
    meta["threads"] = caster.threads
    stats = {"rays": rays, "bake_seconds": dt, "trace_seconds": t_trace,
             "rays_per_second": rays / max(t_trace, 1e-12)}
    return BakeResult(total.astype(np.float32), meta, stats)


def trace_direct(mesh, n_bands: int, samples: int, seed: int = 0, *, gather: bool = False,
                 two_sided: bool = False, threads: int | None = None, sampler: str = "lattice",
                 control_variate: bool = True, epsilon: float | None = None,
                 caster: RayCaster | None = None, chunk_rays: int = CHUNK_RAYS, progress=None):
    """The ray-traced part of :func:`bake`: direct transport and the gather matrix.

    Returns (direct (V, n²) float64, G, rays): G is a scipy CSR (V, V) matrix with
    (G f)(v) = (1/S) Σ_s [ray s of v hits a front face] Σ_j w_j f_j — the one-bounce gather of
    a per-vertex quantity f interpolated at the hits — or None unless ``gather``.
    """
    nb = sh.check_bands(n_bands)
    eps = float(epsilon) if epsilon is not None else EPSILON_REL * max(mesh.scale, 1e-30)
    own = caster is None
    if own:
        caster = RayCaster(mesh.vertices, mesh.faces, threads=threads)
    try:
        with blas_threads(1):
            return _trace(mesh, caster, nb, int(samples), int(seed), eps, sampler,
                          control_variate, gather, two_sided, chunk_rays, progress)
    finally:
        if own:
            caster.close()


def _trace(mesh, caster, nb, s, seed, eps, sampler, control_variate, gather, two_sided,
           chunk_rays, progress):
    """Direct transport (V, n²) float64 and, if ``gather``, the sparse gather matrix."""
    nv = mesh.n_vertices
    normals = np.asarray(mesh.normals, dtype=np.float64)
    origins = (mesh.vertices + eps * normals).astype(np.float32)
    theta, phi = sampling.normal_angles(normals)
    alpha = 2.0 * math.pi * sampling.vertex_uniforms(seed, nv, 1, stream=0)[:, 0]
    zon = zonal_cosine(nb)
    fast = sampler == "lattice"
    if fast:
        local = sampling.sample_cosine_hemisphere(sampling.fibonacci_lattice(s))
        y_local = sh.eval_sh(local, nb)                        # (S, n²)
        local32 = local.astype(np.float32)
        exact_local = zon * sh.eval_sh(np.array([0.0, 0.0, 1.0]), nb)
        vc = max(1, chunk_rays // s)
    else:
        vc = max(1, min(chunk_rays, (1 << 22) // (nb * nb)) // s)
        shifts = sampling.vertex_uniforms(seed, nv, 2, stream=1)
        base = sampling.point_set("sobol" if sampler == "sobol-cp" else "lattice", s)
    direct = np.empty((nv, nb * nb))
    blocks = []
    rays = 0
    front_normals = (_front_normals(mesh).astype(np.float32)
                     if gather and not two_sided else None)
    faces32 = np.ascontiguousarray(mesh.faces, dtype=np.int32) if gather else None

    def prepare(a: int, b: int):
        n_c = b - a
        if fast:
            frames = sampling._zyz(phi[a:b], theta[a:b], alpha[a:b]).astype(np.float32)
            # Vertex-major rays (v, s): each vertex's S rays leave one origin one after the
            # other, which keeps Embree's BVH nodes near it in cache (17-25 % faster than
            # sample-major on the dragon and a 1 M-vertex field). d[v, s] = R_v ω_s.
            dirs = np.matmul(local32[None], frames.transpose(0, 2, 1)).reshape(-1, 3)
            extra = None
        else:
            frames = sampling._zyz(phi[a:b], theta[a:b], np.zeros(n_c))
            loc, weight = _local_directions(sampler, base, shifts[a:b], s, seed, a)
            d = np.einsum("vij,vsj->vsi", frames, loc)         # (V_c, S, 3)
            dirs = np.ascontiguousarray(d, dtype=np.float32).reshape(-1, 3)
            extra = (d, weight)
        orig = np.repeat(origins[a:b], s, axis=0)
        job = caster.intersect_async(orig, dirs) if gather else caster.occluded_async(orig, dirs)
        return a, b, dirs, job, extra

    def finish(a: int, b: int, dirs, job, extra) -> None:
        n_c = b - a
        if gather:
            hits = job.result()
            blocked = hits.prim >= 0
        else:
            blocked = job.result()
        occ = blocked.reshape(n_c, s)
        if fast:
            if control_variate:
                t_loc = exact_local[None, :] - (occ.astype(np.float64) @ y_local) / s
            else:
                t_loc = ((~occ).astype(np.float64) @ y_local) / s
            direct[a:b] = rotate_to_world(t_loc, theta[a:b], phi[a:b], alpha[a:b])
        else:
            d, weight = extra
            y = sh.eval_sh(d, nb)                               # (V_c, S, n²)
            if control_variate:
                exact = sh.eval_sh(normals[a:b], nb) * zon
                direct[a:b] = exact - np.einsum("vs,vsk->vk", occ * weight, y) / s
            else:
                direct[a:b] = np.einsum("vs,vsk->vk", (~occ) * weight, y) / s
        if gather:
            blocks.append(_gather_block(faces32, hits, dirs, n_c, s, nv, front_normals))
        if progress is not None:
            progress.update(n_c)

    # Two-stage pipeline: while the pool traces chunk k, this thread builds the rays of chunk
    # k+1 and then reduces chunk k, so the cores never wait for the Python-side work.
    in_flight = None
    for a in range(0, nv, vc):
        nxt = prepare(a, min(a + vc, nv))
        rays += nxt[2].shape[0]
        if in_flight is not None:
            finish(*in_flight)
        in_flight = nxt
    finish(*in_flight)
    g = None
    if gather:
        import scipy.sparse as sp

        g = sp.vstack(blocks, format="csr")
    return direct, g, rays
