"""Direct diffuse transport: the closed form (unshadowed) and Monte Carlo (shadowed) [1].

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
basis is evaluated once for the set, the local projection of a whole block of vertices is
one matrix product (visibility (B, S) × Y (S, n²)), and each vertex's result is rotated to the
world by its frame R_v = Rz(φ_n) Ry(θ_n) Rz(α_v) in SH space: D(R_v) = Dz(φ)·X⁻·Dz(θ)·X⁺·Dz(α),
where Dz is a cos/sin mix of the ±m pairs and X± = D(Rx(±90°)) are fixed block matrices
(Ry(θ) = Rx(−90°) Rz(θ) Rx(90°)). The per-ray work left in Python is one 3×3 rotation per direction.
The other samplers give every vertex its own local directions: their SH basis is evaluated
per ray ((B, S, n²) values per block), which is why they are for comparisons only.

The Monte Carlo functions here work on one block of vertices (see :mod:`.kernel` for why the
arithmetic runs block by block) and take their random numbers as arguments, drawn per vertex
by :func:`point_randoms`. A block's rows are sample points (:mod:`.points`): a mesh's
vertices, or the texels of an atlas; "vertex" below is any such point.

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

import numpy as np

from .. import sampling, sh
from ..conventions import MAX_BANDS
from ..errors import ParameterError

#: Per-vertex uniform streams (:func:`prt_cli.sampling.vertex_uniforms`): the lattice's
#: azimuth α_v, the Cranley–Patterson shifts, and the jittered / i.i.d. point sets.
STREAM_AZIMUTH, STREAM_SHIFT, STREAM_POINTS = 0, 1, 2


# --------------------------------------------------------------------------- closed form

def check_n_bands(n_bands) -> int:
    """A band count 1 … MAX_BANDS as int; raises :class:`ParameterError` naming ``n_bands``."""
    try:
        nb = int(n_bands)
    except (TypeError, ValueError):
        raise ParameterError("{n_bands} must be a whole number, got {got!r}",
                             got=n_bands) from None
    if nb != n_bands or nb < 1 or nb > MAX_BANDS:
        raise ParameterError("{n_bands} must be between 1 and {hi}, got {got}", hi=MAX_BANDS,
                             got=n_bands)
    return nb


def zonal_cosine(n_bands: int) -> np.ndarray:
    """(n²,) per-coefficient Â_l/π (the clamped-cosine kernel over π)."""
    return sh.per_coeff(sh.clamped_cosine_factors(n_bands)) / math.pi


def unshadowed_rows(normals: np.ndarray, n_bands: int) -> np.ndarray:
    """T_lm = (Â_l/π) Y_lm(n) for unit normals (N, 3): (N, n²) float64.

    Only +, − and × on each row's own normal (the SH recurrence), so every row is exact to
    the bit whatever the number of rows — the closed form needs no blocks.
    """
    return sh.eval_sh(normals, n_bands) * zonal_cosine(n_bands)


def bake_unshadowed(mesh, n_bands: int) -> np.ndarray:
    """T_lm(v) = (Â_l/π) Y_lm(n_v), (V, n²) float32 (exact)."""
    nb = check_n_bands(n_bands)
    return unshadowed_rows(mesh.normals, nb).astype(np.float32)


# --------------------------------------------------------------------------- SH rotation

@functools.lru_cache(maxsize=None)
def _rotation_tables(n_bands: int):
    """Index/sign tables for Dz and the fixed X± = D(Rx(±90°)) block matrices (float64; None
    above :data:`DENSE_ROTATION_BANDS`, where :func:`_rotation_blocks` serves instead and the
    dense pair would hold 17 MB at 32 bands for nothing)."""
    from ..rotation import rotation_from_axis_angle, sh_rotation_matrix

    m = sh.orders(n_bands)
    l = sh.degrees(n_bands)
    partner = l * (l + 1) - m
    sign = np.where(m > 0, -1.0, np.where(m < 0, 1.0, 0.0))
    xp = xm = None
    if n_bands <= DENSE_ROTATION_BANDS:
        xp = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], 90.0), n_bands)
        xm = sh_rotation_matrix(rotation_from_axis_angle([1, 0, 0], -90.0), n_bands)
    return np.abs(m).astype(np.float64), partner, sign, xp, xm


def _rotate_z(c: np.ndarray, angle: np.ndarray, absm, partner, sign) -> np.ndarray:
    """Dz(β) c for coefficient rows c (N, n²): Y(Rz(β)ω) = Dz(β) Y(ω).

    Rz(β) turns the azimuth φ to φ + β, so cos mφ → cos m(φ+β), sin mφ → sin m(φ+β):
    c'_m = cos(mβ) c_m − sin(mβ) c_−m and c'_−m = cos(mβ) c_−m + sin(mβ) c_m (m > 0).
    """
    # cos and sin of the n distinct mβ, gathered to the n² columns: the same values as taking
    # them column by column (the same products), 2n − 1 times fewer evaluations
    n = math.isqrt(c.shape[1])
    a = angle[:, None] * np.arange(n, dtype=np.float64)[None, :]
    order = absm.astype(np.intp)
    return c * np.cos(a)[:, order] + c[:, partner] * (sign * np.sin(a)[:, order])


#: Above this many bands X± are applied band by band: the dense (n², n²) products cost n⁴ per
#: vertex, 8× the lattice's projection at 32 bands (256 samples), where the blocks cost
#: n³·4/3. Up to it the dense product stays, so transports of ≤ 16 bands keep their bytes.
DENSE_ROTATION_BANDS = 16


@functools.lru_cache(maxsize=None)
def _rotation_blocks(n_bands: int):
    """The (2l+1)² blocks of X± = D(Rx(±90°)), transposed, for the band-by-band product."""
    from ..rotation import rotation_from_axis_angle, sh_rotation_blocks

    return tuple(tuple(np.ascontiguousarray(b.T) for b in
                       sh_rotation_blocks(rotation_from_axis_angle([1, 0, 0], a), n_bands))
                 for a in (90.0, -90.0))


def _rotate_x(c: np.ndarray, blocks) -> np.ndarray:
    out = np.empty_like(c)
    for l, bt in enumerate(blocks):
        s = l * l
        np.matmul(c[:, s:s + 2 * l + 1], bt, out=out[:, s:s + 2 * l + 1])
    return out


def rotate_to_world(c_local: np.ndarray, theta, phi, alpha) -> np.ndarray:
    """Apply D(R_v), R_v = Rz(φ) Ry(θ) Rz(α), to each row of c_local (N, n²) → (N, n²) float64."""
    nb = sh.bands_from_coeffs(c_local.shape[1])
    absm, partner, sign, xp, xm = _rotation_tables(nb)
    c = np.asarray(c_local, dtype=np.float64)
    c = _rotate_z(c, alpha, absm, partner, sign)
    if nb <= DENSE_ROTATION_BANDS:
        c = c @ xp.T
        c = _rotate_z(c, theta, absm, partner, sign)
        c = c @ xm.T
    else:
        plus, minus = _rotation_blocks(nb)
        c = _rotate_x(c, plus)
        c = _rotate_z(c, theta, absm, partner, sign)
        c = _rotate_x(c, minus)
    return _rotate_z(c, phi, absm, partner, sign)


# --------------------------------------------------------------------------- Monte Carlo

def point_randoms(sampler: str, samples: int, seed: int, start: int, stop: int) -> np.ndarray:
    """The uniforms sample points start … stop − 1 use, (stop − start, k) float64 in [0, 1).

    lattice: k = 1 (α_v = 2π u); lattice-cp, sobol-cp: k = 2 (the shift); jittered: the cell
    keys and jitter of one set (:func:`prt_cli.sampling.jittered_uniform_count`); random,
    uniform: k = 2S. Each point has its own run of its sampler's stream, so the values
    depend on (seed, point index) only (:func:`prt_cli.sampling.vertex_uniforms`).
    """
    if sampler == "lattice":
        k, stream = 1, STREAM_AZIMUTH
    elif sampler in ("lattice-cp", "sobol-cp"):
        k, stream = 2, STREAM_SHIFT
    elif sampler == "jittered":
        k, stream = sampling.jittered_uniform_count(samples), STREAM_POINTS
    else:
        k, stream = 2 * samples, STREAM_POINTS
    return sampling.vertex_uniforms(seed, stop - start, k, stream, start=start)


#: How points of the unit square become hemisphere directions: ``cosine`` (Malley's method,
#: density cos θ/π: the diffuse bake) or ``uniform`` (density 1/2π: the glossy bake, whose
#: integrand has no cosine — see :mod:`.glossy`).
WARPS = ("cosine", "uniform")


@functools.lru_cache(maxsize=16)
def lattice_directions(samples: int, warp: str = "cosine") -> np.ndarray:
    """The shared set: the Fibonacci lattice in the local frame through ``warp``, (S, 3)."""
    pts = sampling.fibonacci_lattice(samples)
    if warp == "uniform":
        return sampling.sample_uniform_hemisphere(pts)
    return sampling.sample_cosine_hemisphere(pts)


@functools.lru_cache(maxsize=16)
def _lattice_directions32(samples: int, warp: str = "cosine") -> np.ndarray:
    return lattice_directions(samples, warp).astype(np.float32)


@functools.lru_cache(maxsize=8)
def _lattice_tables(samples: int, n_bands: int):
    """Y of the shared set (S, n²) and the closed form of the local frame's normal +z (n²,)."""
    y_local = sh.eval_sh(lattice_directions(samples), n_bands)
    exact_local = zonal_cosine(n_bands) * sh.eval_sh(np.array([0.0, 0.0, 1.0]), n_bands)
    return y_local, exact_local


@functools.lru_cache(maxsize=8)
def _base_points(sampler: str, samples: int) -> np.ndarray:
    """The point set a Cranley–Patterson sampler shifts per vertex, (S, 2)."""
    return sampling.point_set("sobol" if sampler == "sobol-cp" else "lattice", samples)


def block_rays(positions: np.ndarray, normals: np.ndarray, u: np.ndarray, sampler: str,
               samples: int, epsilon: float, warp: str = "cosine"):
    """The rays of one block of B sample points: (origins (B·S, 3) float32, dirs (B·S, 3)
    float32, state for :func:`block_direct` or :func:`.glossy.block_glossy`).

    positions, normals : (B, 3) float64 (normals unit), the positions in the ray caster's
    local frame (:meth:`prt_cli.raycast.RayCaster.local`: the origins are rounded to float32
    once, and near the scene's centre that rounding is fine); u : (B, k), :func:`point_randoms` of
    the block; epsilon : ray-origin offset along the normal (world units); warp : one of
    :data:`WARPS`. Rays are point-major: ray v·S + s is sample s of point v.
    """
    s = samples
    n_c = positions.shape[0]
    theta, phi = sampling.normal_angles(normals)
    if sampler == "lattice":
        alpha = 2.0 * math.pi * u[:, 0]
        frames = sampling.zyz_frames(phi, theta, alpha).astype(np.float32)
        # Vertex-major rays (v, s): each vertex's S rays leave one origin one after the
        # other, which keeps Embree's BVH nodes near it in cache (17-25 % faster than
        # sample-major on the dragon and a 1 M-vertex field). d[v, s] = R_v ω_s.
        dirs = np.matmul(_lattice_directions32(s, warp)[None], frames.transpose(0, 2, 1))
        state = (theta, phi, alpha)
    else:
        frames = sampling.zyz_frames(phi, theta, np.zeros(n_c))
        loc, weight = _local_directions(sampler, u, s, warp)
        d = np.einsum("vij,vsj->vsi", frames, loc)         # (B, S, 3)
        dirs = np.ascontiguousarray(d, dtype=np.float32)
        state = (d, weight)
    origins = repeat_rows((positions + epsilon * normals).astype(np.float32), s)
    return origins, dirs.reshape(-1, 3), state


def repeat_rows(rows: np.ndarray, times: int) -> np.ndarray:
    """``np.repeat(rows, times, axis=0)`` for rows (B, 3): the same array, made by doubling
    copies — row b's first copy, then its first 1, 2, 4, … copies copied after themselves —
    whose inner runs grow to whole cache lines. np.repeat copies each 12-byte row on its own
    and a broadcasting assignment's inner loop is 3 floats long: at 256 rays a point this is
    2.6× faster than np.repeat (a bake's origins, ~2 % of its time on a cheap scene)."""
    b = rows.shape[0]
    out = np.empty((b, times) + rows.shape[1:], dtype=rows.dtype)
    if times == 0 or b == 0:
        return out.reshape((-1,) + rows.shape[1:])
    out[:, 0] = rows
    done = 1
    while done < times:
        n = min(done, times - done)
        out[:, done:done + n] = out[:, :n]
        done += n
    return out.reshape((-1,) + rows.shape[1:])


def block_direct(blocked: np.ndarray, normals: np.ndarray, state, sampler: str, samples: int,
                 n_bands: int, control_variate: bool) -> np.ndarray:
    """Direct transport T⁰ of one block, (B, n²) float64, from its rays' visibility.

    blocked : (B·S,) bool, True where ray v·S + s hits the mesh; normals : (B, 3); state :
    from :func:`block_rays`. With ``control_variate`` the blocked part is subtracted from the
    closed form, otherwise the visible part is summed (module docstring).
    """
    s = samples
    occ = blocked.reshape(-1, s)
    if sampler == "lattice":
        y_local, exact_local = _lattice_tables(s, n_bands)
        theta, phi, alpha = state
        if control_variate:
            t_loc = exact_local[None, :] - (occ.astype(np.float64) @ y_local) / s
        else:
            t_loc = ((~occ).astype(np.float64) @ y_local) / s
        return rotate_to_world(t_loc, theta, phi, alpha)
    d, weight = state
    y = sh.eval_sh(d, n_bands)                                 # (B, S, n²)
    if control_variate:
        exact = unshadowed_rows(normals, n_bands)
        return exact - np.einsum("vs,vsk->vk", occ * weight, y) / s
    return np.einsum("vs,vsk->vk", (~occ) * weight, y) / s


def _local_directions(sampler: str, u: np.ndarray, s: int, warp: str = "cosine"):
    """Per-vertex local directions (B, S, 3) and the diffuse estimator's weights
    f/p ÷ (V·Y) (B, S). With ``warp="uniform"`` every sampler's points are warped uniformly
    (``random`` and ``uniform`` are then the same)."""
    n_c = u.shape[0]
    if sampler in ("lattice-cp", "sobol-cp"):
        pts = sampling.cranley_patterson(_base_points(sampler, s)[None, :, :], u[:, None, :])
    elif sampler == "jittered":
        pts = sampling.jittered_from_uniforms(u, s)
    else:
        pts = u.reshape(n_c, s, 2)
    if sampler == "uniform" or warp == "uniform":
        w = sampling.sample_uniform_hemisphere(pts)
        # f/p = V Y cos/π ÷ (1/2π) = 2 cos · V Y
        return w, 2.0 * w[..., 2]
    return sampling.sample_cosine_hemisphere(pts), np.ones(pts.shape[:2])


# --------------------------------------------------------------------------- resources

def bake_needs(n_vertices: int, n_faces: int, n_bands: int, mode: str = "shadowed",
               samples: int = 256, bounces: int = 1, sampler: str = "lattice",
               per_channel: bool = False, threads: int = 2, light_bands: int = 0,
               two_sided: bool = False, welded_vertices: int | None = None) -> dict:
    """Bytes a diffuse bake needs: {"memory": …, "disk": …}, estimates of the arrays it
    allocates, so that a bake memory cannot hold is refused before it starts.

    At 32 bands (1,024 coefficients) the per-vertex rows dominate: the float64 direct part
    (V × n² × 8) and the float32 output; the lattice's SH table is S × n² × 8 (8 GB at the
    most samples, 2²⁰, and 32 bands); the per-vertex samplers evaluate the basis per ray, at
    least one vertex of S rays per block and thread (B·S·n² float64, twice while it is
    transposed); interreflection adds its sparse gather matrix (up to 3 entries per ray that
    hits) and four bounce arrays of V × n² (× 3 channels for a coloured albedo). The lights'
    bands b (``light_bands`` > n) widen the direct part and the bounces to b² columns and add
    the lights' indirect part to the output; a two-sided bake has twice the rows. A welded
    bake (``bake(weld=True)``, ``welded_vertices`` distinct positions) bakes fewer rows (counted
    here as the mesh's, an upper bound) and then copies every output to the mesh's rows.
    """
    from .kernel import BLOCK_RAYS, MAX_BLOCK_SH_VALUES, MAX_BLOCK_VERTICES

    mesh_v, f, c = int(n_vertices), int(n_faces), int(n_bands) ** 2
    v = mesh_v * (2 if two_sided else 1)                               # the rows: the points
    s = int(samples) if mode != "unshadowed" else 0
    gathers = mode == "interreflected" and bounces > 0
    k = 3 if (gathers and per_channel) else 1
    wide = max(c, int(light_bands) ** 2) if gathers else c
    mesh = mesh_v * (3 * 8 * 2 + 3 * 4) + f * (3 * 8 + 3 * 4 * 3 + 64)   # arrays, Embree, BVH
    rows = v * wide * 8                                                # float64 direct part
    out = v * c * k * 4 + (v * c * 4 if gathers else 0) + (v * wide * k * 4 if wide > c else 0)
    memory = mesh + rows + out
    if s:
        if sampler == "lattice":
            memory += s * (c * 8 + 3 * 8 + 3 * 4)                      # Y (S, n²), directions
            block = min(MAX_BLOCK_VERTICES, max(1, BLOCK_RAYS // s))
            memory += threads * block * (s * (3 * 4 * 2 + 1) + 6 * c * 8)
        else:
            block = max(1, min(MAX_BLOCK_VERTICES, min(BLOCK_RAYS, MAX_BLOCK_SH_VALUES // c) // s))
            memory += threads * block * s * (2 * c * 8 + 3 * 8 * 3 + 3 * 4 * 2)
        if gathers:
            memory += v * s * 3 * (8 + 4) + 4 * v * wide * k * 8      # gather, bounces
    if welded_vertices is not None:
        memory += out + int(welded_vertices) * (3 * 8 * 2 + 3 * 4)      # copies, welded mesh
    return {"memory": memory, "disk": out}
