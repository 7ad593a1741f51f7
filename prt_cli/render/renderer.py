"""The Renderer: a mesh and its transport, rendering frames and turntables."""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from .. import sh
from ..parallel import available_cores
from ..errors import InputError, MismatchError, ParameterError
from ..rotation import rotate_coeffs, rotation_from_axis_angle
from .background import SH_BLOCK, Background, parse_background
from .camera import Camera, frame_bounding_sphere
from .pixels import _Trace, pixel_chunks, sample_offsets
from .settings import MAX_RADIANCE, check_image_size, check_seed, parse_albedo, parse_spin_axis

#: Largest accepted |vertex coordinate|: Embree traces in float32, whose squared distances
#: overflow at 1.8·10¹⁹; above 10¹⁸ the camera framing and hit distances are not meaningful.
MAX_COORD = 1e18
#: Turntables re-use the primary hits of frame 0 (the camera does not move) when the whole
#: image needs at most this many samples (≤ 20 bytes each kept: ≤ 80 MB).
CACHE_SAMPLES = 1 << 22
#: Warn that the camera seems to be inside the mesh when more than this fraction of the
#: visible surface faces away from it (normals interpolated per hit; open meshes seen from
#: behind show some back faces legitimately, a camera inside a closed mesh shows nearly only).
BACKFACE_WARN = 0.5
#: Back-facing test on about this many hits per chunk (a strided subsample is plenty).
BACKFACE_PROBE = 1 << 8


# --------------------------------------------------------------------------- results

@dataclass
class RenderResult:
    """One rendered frame.

    image : (H, W, 4) float32 linear RGBA, straight alpha.
    coverage : fraction of samples that hit the mesh. bands : SH bands used;
    light_bands, transport_bands : what the inputs had. backfacing : fraction of visible
    surface facing away from the camera. timings : seconds per stage ("rays", "shade").
    warnings : one-line messages (camera sees nothing, camera inside the mesh, …).
    """

    image: np.ndarray
    coverage: float
    bands: int
    light_bands: int
    transport_bands: int
    backfacing: float
    timings: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


# --------------------------------------------------------------------------- renderer

def _lighting_coeffs(lighting) -> np.ndarray:
    c = getattr(lighting, "coeffs", lighting)
    c = np.asarray(c, dtype=np.float64)
    if c.ndim == 1:
        c = np.repeat(c[:, None], 3, axis=1)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"lighting coefficients must be (n², 3), got {c.shape}")
    sh.bands_from_coeffs(c.shape[0])
    return c


class Renderer:
    """A mesh and its transport, ready to render any number of frames and lights.

    Parameters
    ----------
    mesh : a :class:`prt_cli.meshio.Mesh` (or any object with ``vertices`` (V, 3),
        ``faces`` (F, 3), ``normals`` (V, 3), ``vertex_albedo`` (V, 3) and optional ``uv``
        (V, 2), ``corner_uv`` (F, 3, 2) (preferred: exact across UV seams), ``texture``
        (H, W, 3) linear, ``fingerprint``).
    transport : a :class:`prt_cli.formats.Transport`, or an array (V, n²) / (V, n², 3).
    albedo : ``"auto"`` (texture if the mesh has one, else per-vertex albedo), ``"vertex"``,
        ``"texture"``, or an (r, g, b) constant in [0, 1] (see :func:`parse_albedo`).
    texture : (H, W, 3) float linear albedo texture used instead of the mesh's own (e.g. a
        model whose .mtl does not name its texture), mapped through the mesh's UVs.
    threads : ray-casting threads (default: all cores).
    mesh_path, transport_path : names used in error messages.

    Raises :class:`~prt_cli.errors.MismatchError` when the transport was baked for another
    mesh (vertex count or fingerprint), naming both files.
    """

    def __init__(self, mesh, transport, *, albedo="auto", texture=None,
                 threads: int | None = None, mesh_path=None, transport_path=None):
        self.mesh = mesh
        self._texture_override = texture
        self.vertices = np.asarray(mesh.vertices, dtype=np.float64)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.normals = np.asarray(mesh.normals, dtype=np.float32)
        tpath = transport_path or getattr(transport, "path", None) or "transport"
        mpath = mesh_path or getattr(mesh, "path", None) or "mesh"
        self._tpath = tpath
        if self.vertices.size:
            big = float(np.max(np.abs(self.vertices)))
            if not (math.isfinite(big) and big <= MAX_COORD):
                raise InputError(f"vertex coordinates reach {big:.3g}, beyond what float32 ray "
                                 f"tracing resolves (|x| ≤ {MAX_COORD:.0e}); rescale the mesh",
                                 mpath)
        t = np.asarray(getattr(transport, "transport", transport))
        if t.ndim not in (2, 3) or (t.ndim == 3 and t.shape[2] != 3):
            raise ValueError(f"transport must be (V, n²) or (V, n², 3), got {t.shape}")
        n_v = self.vertices.shape[0]
        fp_t = str(getattr(transport, "fingerprint", "") or "")
        fp_m = str(getattr(mesh, "fingerprint", "") or "")
        if t.shape[0] != n_v or (fp_t and fp_m and fp_t != fp_m):
            raise MismatchError(
                f"{tpath} was baked for another mesh: it has {t.shape[0]} vertices"
                f"{f' (fingerprint {fp_t})' if fp_t else ''}, {mpath} has {n_v}"
                f"{f' (fingerprint {fp_m})' if fp_m else ''}; bake it again for this mesh")
        self.transport = t
        self.transport_bands = sh.bands_from_coeffs(t.shape[1])
        self.albedo_mode = self._albedo_mode(parse_albedo(albedo) if isinstance(albedo, str)
                                             else albedo)
        if threads is not None and (int(threads) != threads or threads < 1):
            raise ParameterError(f"--threads must be a whole number ≥ 1, got {threads}")
        self.threads = threads
        self._caster = None
        self._workers = None

    # ---------------------------------------------------------------- set-up
    def _albedo_mode(self, albedo) -> str:
        tex = (self._texture_override if self._texture_override is not None
               else getattr(self.mesh, "texture", None))
        uv = getattr(self.mesh, "uv", None)
        if self._texture_override is not None and uv is None:
            raise ParameterError("--texture: the mesh has no UV coordinates to map it with")
        has_tex = tex is not None and uv is not None
        n_v = self.vertices.shape[0]
        if isinstance(albedo, tuple):
            self.vertex_albedo = np.tile(np.asarray(albedo, np.float32), (n_v, 1))
            return "constant"
        if albedo == "texture" and not has_tex:
            raise ParameterError("--albedo texture: the mesh has no texture with UV coordinates")
        if albedo == "texture" or (albedo == "auto" and has_tex):
            self.texture = np.ascontiguousarray(tex, dtype=np.float32)[:, :, :3]
            self.uv = np.asarray(uv, dtype=np.float32)
            cuv = getattr(self.mesh, "corner_uv", None)
            self.corner_uv = (None if cuv is None
                              else np.asarray(cuv, dtype=np.float32).reshape(-1, 3, 2))
            return "texture"
        va = getattr(self.mesh, "vertex_albedo", None)
        self.vertex_albedo = (np.full((n_v, 3), 0.8, np.float32) if va is None
                              else np.asarray(va, dtype=np.float32)[:, :3])
        return "vertex"

    @property
    def caster(self):
        """The mesh's :class:`~prt_cli.raycast.RayCaster`, single-threaded per call: the
        renderer's own pool of :attr:`n_threads` workers calls it concurrently, one image
        chunk each, so every core runs ray generation, Embree and shading of its own chunk
        with no hand-off between pools."""
        if self._caster is None:
            from ..raycast import RayCaster

            self._caster = RayCaster(self.vertices, self.faces, threads=1)
        return self._caster

    @property
    def n_threads(self) -> int:
        """Worker threads: ``threads`` or every core this process may use."""
        if self.threads:
            return int(self.threads)
        return available_cores()

    def close(self) -> None:
        if self._workers is not None:
            self._workers.shutdown(wait=True)
            self._workers = None
        if self._caster is not None:
            self._caster.close()
            self._caster = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---------------------------------------------------------------- shading
    def bands_for(self, light_bands: int) -> int:
        """SH bands used with a light of ``light_bands``: min(n_light, n_transport)."""
        return min(int(light_bands), self.transport_bands)

    def vertex_light(self, coeffs: np.ndarray) -> np.ndarray:
        """Σ_i l_i T_v,i over the first min(n_light, n_transport)² terms: (V, 3) float32.

        ``coeffs`` : (n², 3) lighting (already rotated). This is the exit radiance of a white
        (albedo 1) surface: T already carries the 1/π of the diffuse BRDF (CONVENTIONS §5).
        """
        k = self.bands_for(sh.bands_from_coeffs(coeffs.shape[0])) ** 2
        c = np.asarray(coeffs[:k], dtype=np.float32)
        t = self.transport[:, :k]
        if t.ndim == 2:
            return t @ c
        return np.einsum("vic,ic->vc", t, c, dtype=np.float32)

    def corner_table(self, coeffs: np.ndarray) -> np.ndarray:
        """Per-face corner values to interpolate: (3·C, F) float32, row k·C + c = channel c
        at corner k of every face (faces last, so that gathering the hit faces and blending
        the corners are long contiguous vector operations).

        C = 3 (exit radiance albedo·Σ l T) without texture, C = 5 (Σ l T, u, v) with one.
        """
        s = self.vertex_light(coeffs)
        if self.albedo_mode != "texture":
            per_vertex = np.ascontiguousarray((s * self.vertex_albedo).T)   # (C, V)
            corners = self.faces.T[:, None, :]                              # (3, 1, F)
            return per_vertex[np.arange(3)[None, :, None], corners].reshape(-1, len(self.faces))
        light = np.ascontiguousarray(s.T)[:, self.faces.T]              # (3, 3 corners, F)
        if self.corner_uv is not None:
            # Per-corner UVs keep texture seams sharp (a vertex on a seam has two UVs).
            uv = self.corner_uv.transpose(2, 1, 0)                      # (2, 3 corners, F)
        else:
            uv = np.ascontiguousarray(self.uv.T)[:, self.faces.T]
        table = np.concatenate([light, uv], axis=0)                     # (5, 3, F)
        return np.ascontiguousarray(table.transpose(1, 0, 2)).reshape(-1, len(self.faces))

    def _texture_lookup(self, uv: np.ndarray) -> np.ndarray:
        """Bilinear, repeat-wrapped texture lookup at (N, 2) UVs (v = 0 at the image bottom)."""
        from ..meshio import sample_texture

        return sample_texture(self.texture, uv)

    def _shade_hits(self, table: np.ndarray, prim: np.ndarray, u: np.ndarray,
                    v: np.ndarray) -> np.ndarray:
        """Interpolate the corner table at hits: (3, N) float32 radiance (channels first).

        Corner k of triangle ``prim`` weighs (1−u−v, u, v), Embree's barycentrics.
        """
        g = table.take(prim, axis=1)                                  # (3·C, N)
        c = g.shape[0] // 3
        vals = g[:c] * (1.0 - u - v)
        vals += g[c:2 * c] * u
        vals += g[2 * c:] * v
        if self.albedo_mode == "texture":
            return vals[:3] * self._texture_lookup(vals[3:5].T).T
        return vals

    # ---------------------------------------------------------------- primary rays
    def _pool(self) -> ThreadPoolExecutor:
        if self._workers is None:
            self._workers = ThreadPoolExecutor(self.n_threads)
        return self._workers

    def _map_chunks(self, fn, items) -> list:
        """``fn`` over chunks on the worker pool (Embree releases the GIL, numpy does on large
        arrays), so one chunk's ray generation and shading overlap another's tracing."""
        futures = [self._pool().submit(fn, item) for item in items]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise

    def _trace_chunk(self, camera: Camera, width: int, height: int, spp: int, seed: int,
                     index: int, p0: int, n_pix: int, origins: np.ndarray,
                     keep_dirs: bool) -> _Trace:
        """Primary hits of pixels [p0, p0 + n_pix) in row-major order (samples pixel-major).

        Chunk ``index`` seeds its own jitter stream ([seed, index]), so the image does not
        depend on which worker traces which chunk.
        """
        if spp == 1 and p0 % width == 0 and n_pix % width == 0:
            dirs = camera.row_dirs(width, height, p0 // width, n_pix // width)
        else:
            rng = None if spp == 1 else np.random.default_rng([int(seed), index])
            off = sample_offsets(n_pix, spp, rng)
            pix = p0 + np.arange(n_pix)
            px = (pix % width).astype(np.float32)[:, None] + off[:, :, 0]
            py = (pix // width).astype(np.float32)[:, None] + off[:, :, 1]
            dirs = camera.ray_dirs(width, height, px.reshape(-1), py.reshape(-1),
                                   normalize=False)
        n = dirs.shape[0]
        hits = self.caster.intersect(origins[:n], dirs)
        hit = np.flatnonzero(hits.prim >= 0)
        # Only the env and sh backgrounds need to know which samples missed.
        miss = np.flatnonzero(hits.prim < 0) if keep_dirs and hit.size < n else hit[:0]
        miss_dirs = None
        if keep_dirs and miss.size:
            miss_dirs = dirs[miss]
            miss_dirs /= np.linalg.norm(miss_dirs, axis=1, keepdims=True)
        prim, u, v = hits.prim[hit], hits.u[hit], hits.v[hit]
        probe = slice(None, None, max(1, hit.size // BACKFACE_PROBE))
        return _Trace(p0, n_pix, n, hit, prim, u, v, miss, miss_dirs,
                      self._backfacing(prim[probe], u[probe], v[probe], dirs[hit[probe]]))

    def _backfacing(self, prim, u, v, dirs) -> tuple[int, int]:
        """(back-facing, probed) counts of hits (prim, u, v) seen along ``dirs``: the
        interpolated vertex normal · ray direction > 0."""
        if prim.size == 0:
            return 0, 0
        corners = self.normals[self.faces[prim]]             # (k, 3, 3)
        w = np.stack([1.0 - u - v, u, v], axis=1)[:, :, None]
        n = np.sum(w * corners, axis=1)
        return int(np.count_nonzero(np.sum(n * dirs, axis=1) > 0)), int(prim.size)

    def _shade_chunk(self, tr: _Trace, table: np.ndarray, image: np.ndarray, width: int,
                     spp: int, bg: Background, rotated: np.ndarray, env, R,
                     pattern: np.ndarray | None) -> None:
        """Write the pixels of one traced chunk into ``image`` (its own pixels only).

        ``pattern`` : (≥ N, 4) float32 rows of the constant background (colour backgrounds).
        """
        block = image.reshape(-1, 4)[tr.p0:tr.p0 + tr.n_pix]
        n = tr.n
        if spp == 1:
            # One sample per pixel: write straight into the image, no accumulation buffer.
            target = block
        else:
            target = np.empty((n, 4), dtype=np.float32)
        if bg.kind in ("color", "transparent"):
            np.copyto(target, pattern[:n])           # memcpy, not a length-4 broadcast
        else:
            target[:, 3] = 1.0
            if tr.miss.size:
                target[tr.miss, :3] = self._background(bg, tr.miss_dirs, rotated, env, R)
        if tr.hit.size:
            vals = self._shade_hits(table, tr.prim, tr.u, tr.v)
            for ch in range(3):
                target[tr.hit, ch] = vals[ch]
            if bg.transparent:
                target[tr.hit, 3] = 1.0
        if spp == 1:
            return
        s = target.reshape(-1, spp, 4)
        if bg.transparent:
            # Straight alpha: colour = mean over the samples that hit, alpha = their fraction.
            cnt = s[:, :, 3].sum(axis=1)
            block[:, :3] = (s[:, :, :3] * s[:, :, 3:]).sum(axis=1) / np.maximum(cnt, 1.0)[:, None]
            block[:, 3] = cnt / spp
        else:
            block[:, :3] = s[:, :, :3].mean(axis=1)
            block[:, 3] = 1.0

    # ---------------------------------------------------------------- frames
    def render(self, lighting, camera: Camera, width: int, height: int, *, spp: int = 1,
               background: Background | str = "color:0,0,0", env=None, rotation=None,
               seed: int = 0, progress=None, _cache=None) -> RenderResult:
        """Render one frame.

        lighting : a :class:`~prt_cli.formats.Lighting` or coefficients (n², 3) (l_i =
            ∫ L Y_i dω, CONVENTIONS §5). camera : :class:`Camera`. width, height : pixels.
        spp : samples per pixel (1 = pixel centre). background : :class:`Background` or its
            text. env : an :class:`~prt_cli.envmap.EnvMap` (needed for the ``env``
            background). rotation : (3, 3) orthogonal or None, applied to the lighting
            (L'(ω) = L(R⁻¹ω)). seed : jitter seed. progress : a
            :class:`~prt_cli.progress.Progress` counting samples, or None.
        Returns :class:`RenderResult` with a (H, W, 4) float32 linear RGBA image; its
        ``timings`` hold "rays" and "shade" (seconds summed over the worker threads) and
        "total" (wall clock of the whole frame).
        """
        t_start = time.perf_counter()
        check_image_size(width, height, spp)
        seed = check_seed(seed)
        bg = parse_background(background) if isinstance(background, str) else background
        if bg.kind == "env" and env is None:
            raise ParameterError("--background env needs an environment map (--env FILE)")
        from ..parallel import blas_threads

        # The frame's matrix products are small (V × n² × 3); OpenBLAS's worker threads
        # would busy-wait after each and steal the cores from the Embree workers.
        with blas_threads(1):
            return self._render(lighting, camera, width, height, spp, bg, env, rotation, seed,
                                progress, _cache, t_start)

    def _check_radiance(self, lighting, rotated: np.ndarray, table: np.ndarray,
                        bg: Background) -> None:
        """Refuse lighting × transport products (or an SH background) too large for float32.

        Interpolating the corner table is a convex combination, so its maximum bounds the
        surface radiance; |Σ l_i Y_i| ≤ Σ |l_i| · max|Y_l^m| with max|Y_l^m| ≤ √((2l+1)/4π)
        bounds the SH background. Finite and ≤ :data:`MAX_RADIANCE` leaves room for sample
        sums and ×2^EV without reaching Inf.
        """
        # (The texture mode's table also holds UVs: harmless, they are nowhere near the limit.)
        peak = float(np.max(np.abs(table))) if table.size else 0.0
        where = getattr(lighting, "path", None)
        name = f"{where} with {self._tpath}" if where else f"the lighting with {self._tpath}"
        if not (math.isfinite(peak) and peak <= MAX_RADIANCE):
            raise ParameterError(f"{name}: exit radiance {peak:.3g} overflows float32 (limit "
                                 f"{MAX_RADIANCE:.0e}); scale the lighting down")
        if bg.kind == "sh":
            n = sh.bands_from_coeffs(rotated.shape[0])
            ymax = np.sqrt((2 * sh.degrees(n) + 1) / (4 * math.pi))
            bound = float(np.max(np.abs(rotated).T @ ymax))
            if not (math.isfinite(bound) and bound <= MAX_RADIANCE):
                raise ParameterError(f"{name}: the SH background reaches {bound:.3g}, beyond "
                                     f"float32 (limit {MAX_RADIANCE:.0e}); scale the lighting "
                                     "down or use another --background")

    def _render(self, lighting, camera, width, height, spp, bg, env, rotation, seed, progress,
                _cache, t_start) -> RenderResult:
        coeffs = _lighting_coeffs(lighting)
        light_bands = sh.bands_from_coeffs(coeffs.shape[0])
        R = None if rotation is None else np.asarray(rotation, dtype=np.float64)
        if R is not None and np.allclose(R, np.eye(3), rtol=0, atol=1e-15):
            R = None
        rotated = coeffs if R is None else rotate_coeffs(coeffs, R)
        with np.errstate(over="ignore", invalid="ignore"):
            table = self.corner_table(rotated)
        self._check_radiance(lighting, rotated, table, bg)
        shade_setup = time.perf_counter() - t_start

        image = np.empty((height, width, 4), dtype=np.float32)
        keep_dirs = bg.kind in ("env", "sh")
        chunks = pixel_chunks(width, height, spp)
        n_max = max(n_pix for _, n_pix in chunks) * spp
        # The hits are kept only for a turntable's cache; otherwise each chunk keeps its
        # counts and lets go of its arrays, so memory does not grow with W·H·spp.
        keep_traces = _cache is not None and _cache.get("traces") is None
        pattern = None
        if not keep_dirs:
            pattern = np.empty((n_max, 4), dtype=np.float32)
            pattern[:] = (*bg.color, 0.0 if bg.transparent else 1.0)
        origins = None
        if _cache is None or _cache.get("traces") is None:
            origins = np.empty((n_max, 3), dtype=np.float32)
            origins[:] = camera.origin.astype(np.float32)

        def work(item):
            index, (p0, n_pix) = item
            t0 = time.perf_counter()
            if origins is None:
                tr = _cache["traces"][index]
            else:
                tr = self._trace_chunk(camera, width, height, spp, seed, index, p0, n_pix,
                                       origins, keep_dirs)
                if progress is not None:
                    progress.update(tr.n)
            t1 = time.perf_counter()
            self._shade_chunk(tr, table, image, width, spp, bg, rotated, env, R, pattern)
            return (tr if keep_traces else None, tr.hit.size, tr.backfacing, t1 - t0,
                    time.perf_counter() - t1)

        out = self._map_chunks(work, list(enumerate(chunks)))
        if keep_traces:
            _cache["traces"] = [o[0] for o in out]
        rays = sum(o[3] for o in out) if origins is not None else 0.0
        shade = shade_setup + sum(o[4] for o in out)

        hit_total = sum(o[1] for o in out)
        back = np.sum([o[2] for o in out], axis=0)
        coverage = hit_total / (width * height * spp)
        backfacing = float(back[0] / back[1]) if back[1] else 0.0
        warnings = []
        if hit_total == 0:
            warnings.append(f"the camera sees nothing of the mesh ({camera.describe()}); the "
                            "image shows only the background — check --camera-origin/-target")
        elif backfacing > BACKFACE_WARN:
            warnings.append(f"the camera seems to be inside the mesh: {backfacing:.0%} of the "
                            f"visible surface faces away from it ({camera.describe()})")
        return RenderResult(image, coverage, self.bands_for(light_bands), light_bands,
                            self.transport_bands, backfacing,
                            {"rays": rays, "shade": shade,
                             "total": time.perf_counter() - t_start}, warnings)

    def _background(self, bg: Background, dirs: np.ndarray, rotated: np.ndarray, env,
                    R) -> np.ndarray:
        """Radiance (M, 3) float32 seen along missing unit directions ``dirs`` (M, 3)."""
        if bg.kind in ("color", "transparent"):
            return np.broadcast_to(np.asarray(bg.color, np.float32), dirs.shape)
        if bg.kind == "env":
            # L'(d) = L(R⁻¹d); for row vectors R⁻¹d = Rᵀd is d @ R.
            look = dirs if R is None else (dirs.astype(np.float64) @ R)
            return np.asarray(env.lookup(look), dtype=np.float32)[:, :3]
        out = np.empty(dirs.shape, dtype=np.float32)
        for a in range(0, dirs.shape[0], SH_BLOCK):
            out[a:a + SH_BLOCK] = sh.reconstruct(rotated, dirs[a:a + SH_BLOCK])
        return out

    def turntable(self, lighting, camera: Camera, width: int, height: int, frames: int, *,
                  spin_axis="y", spp: int = 1, background="color:0,0,0", env=None,
                  rotation=None, seed: int = 0, progress=None) -> Iterator[RenderResult]:
        """Frames of a light turning through 360° about ``spin_axis`` (camera fixed).

        Frame k uses the lighting rotated by Spin(360°·k/frames) · ``rotation`` (the user's
        rotation first, then the spin about the world axis), so frame ``frames`` would equal
        frame 0 and the loop is seamless. spin_axis : ``"x"``, ``"y"``, ``"z"`` or a (3,)
        vector. The primary hits of frame 0 are kept and re-used by the other frames when
        they fit in memory (:data:`CACHE_SAMPLES`). Yields :class:`RenderResult`.
        """
        if int(frames) != frames or frames < 1:
            raise ParameterError(f"--frames must be a whole number ≥ 1, got {frames}")
        check_image_size(width, height, spp)
        axis = parse_spin_axis(spin_axis)
        R0 = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        cache = {"traces": None} if width * height * spp <= CACHE_SAMPLES else None
        for k in range(int(frames)):
            R = rotation_from_axis_angle(axis, 360.0 * k / frames) @ R0
            yield self.render(lighting, camera, width, height, spp=spp, background=background,
                              env=env, rotation=R, seed=seed, progress=progress, _cache=cache)


def render(mesh, transport, lighting, camera: Camera | None, width: int, height: int, *,
           spp: int = 1, background="color:0,0,0", env=None, rotation=None, albedo="auto",
           texture=None, threads: int | None = None, seed: int = 0,
           progress=None) -> RenderResult:
    """Render one PRT image: the one-call form of :class:`Renderer`.

    mesh : :class:`~prt_cli.meshio.Mesh`. transport : :class:`~prt_cli.formats.Transport`
    or (V, n²[, 3]) array. lighting : :class:`~prt_cli.formats.Lighting` or (n², 3).
    camera : :class:`Camera`, or None to frame the mesh's bounding sphere automatically.
    Other arguments as in :meth:`Renderer.render`. Returns :class:`RenderResult`;
    ``result.image`` is (H, W, 4) float32 linear RGBA (straight alpha).
    """
    with Renderer(mesh, transport, albedo=albedo, texture=texture, threads=threads) as r:
        if camera is None:
            camera = frame_bounding_sphere(r.vertices, width, height)
        return r.render(lighting, camera, width, height, spp=spp, background=background,
                        env=env, rotation=rotation, seed=seed, progress=progress)
