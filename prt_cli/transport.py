"""Per-vertex diffuse transport in SH: unshadowed, shadowed and interreflected (Sloan et al. [1]).

Definitions (CONVENTIONS §5). With lighting coefficients l_i = ∫ L(ω) Y_i(ω) dω, the exit
radiance of vertex v is L_o(v) = ρ(v) Σ_i l_i T_i(v), ρ the albedo. The transport vector is

    direct:   T⁰_i(v) = (1/π) ∫ Y_i(ω) V_v(ω) max(0, n_v·ω) dω          (V = 1: unshadowed)

Unshadowed (closed form). max(0, n·ω) is zonal about n, so by the Funk–Hecke theorem
∫ Y_lm(ω) max(0, n·ω) dω = Â_l Y_lm(n) with the Ramamoorthi–Hanrahan factors Â_l [2]:
T_lm = (Â_l/π) Y_lm(n) exactly — no rays, no noise.

Shadowed (Monte Carlo). Directions ω_s are drawn with the cosine density p(ω) = cos θ/π, so
V·Y·cos/π divided by p leaves V·Y: T̂_i = (1/S) Σ_s V(ω_s) Y_i(ω_s). prt uses the equivalent
control-variate form T̂_i = T^unshadowed_i − (1/S) Σ_s [1 − V(ω_s)] Y_i(ω_s): the first term is
exact, so unoccluded directions add no error at all (a convex mesh gets the closed form
exactly) and only the blocked part of the hemisphere is estimated. Band 0 stays ≤ its
unshadowed value at every vertex, since Y_00 > 0.

Sampling (see :mod:`prt_cli.sampling` and the README's table): one cosine-weighted Fibonacci
lattice of S points is shared by all vertices, and each vertex turns it about its normal by a
random angle α_v (a Cranley–Patterson shift of the azimuth), which decorrelates the error of
neighbouring vertices. Because every vertex's *local* directions are then the same, the SH
basis is evaluated once for the set, the local projection of a whole chunk is one matrix
product (visibility (V_c, S) × Y (S, n²)), and each vertex's result is rotated to the world by
its frame R_v = Rz(φ_n) Ry(θ_n) Rz(α_v) in SH space: D(R_v) = Dz(φ)·X⁻·Dz(θ)·X⁺·Dz(α), where
Dz is a cos/sin mix of the ±m pairs and X± = D(Rx(±90°)) are fixed block matrices (Ry(θ) =
Rx(−90°) Rz(θ) Rx(90°)). The per-ray work left in Python is one 3×3 rotation per direction.

Interreflected (gathering). The diffuse rendering equation
L_o(x) = (ρ(x)/π) ∫ L_in(x, ω) max(0, n·ω) dω, with L_in = L (the environment) where V = 1 and
L_in = L_o(h(x, ω)) (the radiance leaving the first hit h) where V = 0, gives, inserting
L_o(h) = ρ(h) Σ_i l_i T_i(h):

    T_i(x) = T⁰_i(x) + (1/π) ∫ [1 − V_x(ω)] ρ(h) T_i(h) max(0, n·ω) dω.

So T = Σ_k T^k with T^{k+1}(x) = (1/π) ∫ (1 − V) ρ(h) T^k(h) cos dω, and with the same cosine
samples (the cos/π cancels against the pdf):

    T^{k+1}(v) ≈ (1/S) Σ_s [ω_s hits] Σ_j w_j(s) ρ_j T^k_j,

where j runs over the hit triangle's three vertices with barycentric weights w_j — the value a
Gouraud-shaded renderer shows at the hit. One set of closest-hit rays is traced; each ray's
hit triangle and barycentrics go into a sparse gather matrix G (V × V, row v = (1/S) Σ_s w_j)
and every bounce is one sparse product T^{k+1} = G (ρ ⊙ T^k): cost O(V·S) rays plus
O(bounces · nnz(G) · n²), not S^bounces. With albedo 1 and constant radiance 1 ("white
furnace") the exact answer is L_o = 1 everywhere; the partial sums approach it from below.
Per-channel albedo makes T per channel, (V, n², 3). Rays reaching the back of a triangle
(its flat normal, oriented like its vertex normals, facing the ray's direction) gather
nothing unless ``two_sided`` (then back faces reflect like front faces, as in Unity's
double-sided GI).

Determinism: per-vertex random angles are drawn once for all vertices from the seed, chunks
have a size fixed by the sample count, and each ray's answer depends on that ray only, so the
output is bitwise identical for any thread count.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
[2] R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment
    Maps", SIGGRAPH 2001.
[3] R. Green, "Spherical Harmonic Lighting: The Gritty Details", GDC 2003.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import sampling, sh
from .conventions import MAX_SEED
from .parallel import blas_threads
from .errors import ParameterError
from .raycast import RayCaster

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


# --------------------------------------------------------------------------- closed form

def zonal_cosine(n_bands: int) -> np.ndarray:
    """(n²,) per-coefficient Â_l/π (the clamped-cosine kernel over π)."""
    return sh.per_coeff(sh.clamped_cosine_factors(n_bands)) / math.pi


def bake_unshadowed(mesh, n_bands: int) -> np.ndarray:
    """T_lm(v) = (Â_l/π) Y_lm(n_v), (V, n²) float32 (exact)."""
    nb = sh.check_bands(n_bands)
    return (sh.eval_sh(mesh.normals, nb) * zonal_cosine(nb)).astype(np.float32)


# --------------------------------------------------------------------------- SH rotation

@functools.lru_cache(maxsize=None)
def _rotation_tables(n_bands: int):
    """Index/sign tables for Dz and the fixed X± = D(Rx(±90°)) block matrices (float64)."""
    from .rotation import rotation_from_axis_angle, sh_rotation_matrix

    m = sh.orders(n_bands)
    l = sh.degrees(n_bands)
    partner = l * (l + 1) - m
    sign = np.where(m > 0, -1.0, np.where(m < 0, 1.0, 0.0))
    xp = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], 90.0), n_bands)
    xm = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], -90.0), n_bands)
    return np.abs(m).astype(np.float64), partner, sign, xp, xm


def _rotate_z(c: np.ndarray, angle: np.ndarray, absm, partner, sign) -> np.ndarray:
    """Dz(β) c for coefficient rows c (N, n²): Y(Rz(β)ω) = Dz(β) Y(ω).

    Rz(β) turns the azimuth φ to φ + β, so cos mφ → cos m(φ+β), sin mφ → sin m(φ+β):
    c'_m = cos(mβ) c_m − sin(mβ) c_−m and c'_−m = cos(mβ) c_−m + sin(mβ) c_m (m > 0).
    """
    a = angle[:, None] * absm[None, :]
    return c * np.cos(a) + c[:, partner] * (sign * np.sin(a))


def rotate_to_world(c_local: np.ndarray, theta, phi, alpha) -> np.ndarray:
    """Apply D(R_v), R_v = Rz(φ) Ry(θ) Rz(α), to each row of c_local (N, n²) → (N, n²) float64."""
    nb = sh.bands_from_coeffs(c_local.shape[1])
    absm, partner, sign, xp, xm = _rotation_tables(nb)
    c = np.asarray(c_local, dtype=np.float64)
    c = _rotate_z(c, alpha, absm, partner, sign)
    c = c @ xp.T
    c = _rotate_z(c, theta, absm, partner, sign)
    c = c @ xm.T
    return _rotate_z(c, phi, absm, partner, sign)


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


def _local_directions(sampler, base, shifts, s, seed, start):
    """Per-vertex local directions (V_c, S, 3) and estimator weights f/p ÷ (V·Y) (V_c, S)."""
    n_c = shifts.shape[0]
    if sampler in ("lattice-cp", "sobol-cp"):
        u = sampling.cranley_patterson(base[None, :, :], shifts[:, None, :])
    else:
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, start)))
        if sampler == "jittered":
            u = sampling.jittered_point_sets(n_c, s, rng)
        else:
            u = rng.random((n_c, s, 2))
    if sampler == "uniform":
        w = sampling.sample_uniform_hemisphere(u)
        # f/p = V Y cos/π ÷ (1/2π) = 2 cos · V Y
        return w, 2.0 * w[..., 2]
    return sampling.sample_cosine_hemisphere(u), np.ones(u.shape[:2])


def _gather_block(faces32, hits, dirs, n_c, s, n_vertices, front_normals):
    """Rows of one chunk of the gather matrix: (1/S) Σ_s w_j(s) at the hit triangle's vertices.

    Rays are vertex-major, so the kept hits are already sorted by row and the CSR arrays are
    written directly (repeated columns stay separate entries; a product sums them anyway).
    """
    import scipy.sparse as sp

    keep = np.flatnonzero(hits.prim >= 0)
    prim = hits.prim[keep]
    if front_normals is not None:
        front = np.einsum("hk,hk->h", front_normals[prim], dirs[keep]) < 0.0
        keep, prim = keep[front], prim[front]
    counts = np.bincount(keep // s, minlength=n_c)
    indptr = np.zeros(n_c + 1, dtype=np.int64)
    np.cumsum(3 * counts, out=indptr[1:])
    u = hits.u[keep].astype(np.float64)
    v = hits.v[keep].astype(np.float64)
    data = np.empty((keep.shape[0], 3))
    data[:, 0] = (1.0 - u - v) / s
    data[:, 1] = u / s
    data[:, 2] = v / s
    return sp.csr_matrix((data.reshape(-1), faces32[prim].reshape(-1), indptr),
                         shape=(n_c, n_vertices))


def _front_normals(mesh) -> np.ndarray:
    """Per-face geometric normal (F, 3), turned to the side its vertex normals point to.

    The front/back test of a gather hit uses the flat triangle, not the interpolated shading
    normal: on a closed mesh every ray from outside meets a triangle's front, whereas
    interpolated normals tilt away from the facet where curvature is high (measured on the
    dragon: 3 % of hits would be called back faces, losing 4 % of the furnace's energy).
    Orienting by the vertex normals keeps --flip-normals and meshes with clockwise winding
    consistent.
    """
    v, f = mesh.vertices, mesh.faces
    geo = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    side = np.einsum("fk,fk->f", geo, mesh.normals[f].sum(axis=1))
    return geo * np.where(side < 0, -1.0, 1.0)[:, None]


def _bounce(direct: np.ndarray, g, albedo: np.ndarray, bounces: int) -> np.ndarray:
    """T = Σ_{k=0..bounces} T^k with T^{k+1} = G (ρ ⊙ T^k); per channel unless ρ is grey."""
    rho = np.asarray(albedo, dtype=np.float64)
    grey = bool(np.all(rho[:, 0] == rho[:, 1]) and np.all(rho[:, 1] == rho[:, 2]))
    if grey:
        tk = direct
        total = direct.copy()
        r = rho[:, :1]
        for _ in range(bounces):
            tk = g @ (r * tk)
            total += tk
        return total
    nv, k = direct.shape
    tk = np.repeat(direct[:, :, None], 3, axis=2)
    total = tk.copy()
    for _ in range(bounces):
        tk = (g @ (rho[:, None, :] * tk).reshape(nv, k * 3)).reshape(nv, k, 3)
        total += tk
    return total
