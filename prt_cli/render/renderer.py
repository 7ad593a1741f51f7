"""The Renderer: a mesh and its transport, ready to render frames and turntables of any light.

It resolves the surface's albedo (:mod:`~prt_cli.render.surface`), picks the transport kind's
shader (:mod:`~prt_cli.render.shading`), owns the ray caster, and runs the loop on the
process's shared worker pool (:func:`prt_cli.parallel.map_threads`): the frame is cut into
chunks of samples (:func:`~prt_cli.render.pixels.pixel_chunks`), and each worker takes a chunk
through

    primary rays → closest hits → background of the misses → (shadow rays) → shade → pixels

on its own single-threaded Embree caster with single-threaded BLAS, so every core traces and
shades its own chunk with no hand-off between pools. A turntable keeps the hits of its first
frame (the camera does not move) and re-shades them for every other frame.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from .. import sh
from ..parallel import available_cores, check_threads, map_threads
from ..conventions import MAX_COORDINATE, MAX_RADIANCE
from ..errors import InputError, MismatchError, ParameterError
from ..rotation import rotate_coeffs
from .background import (Background, constant_rows, fill_background, parse_background,
                         resolve_background, sh_background_bound)
from .camera import Camera, resolve_camera
from .frames import orbit_cameras, turntable_rotations
from .pixels import ChunkRays, pixel_chunks, resolve_samples, sample_buffer, trace_chunk
from .settings import check_image_size, check_seed
from .shading import Hits, make_shader, transport_kind
from .surface import resolve_surface

#: Turntables re-use the primary hits of frame 0 (the camera does not move) when the whole
#: image needs at most this many samples (≤ 20 bytes each kept: ≤ 80 MB).
CACHE_SAMPLES = 1 << 22
#: Warn that the camera seems to be inside the mesh when more than this fraction of the
#: visible surface faces away from it (normals interpolated per hit; open meshes seen from
#: behind show some back faces legitimately, a camera inside a closed mesh shows nearly only).
BACKFACE_WARN = 0.5


@dataclass
class RenderResult:
    """One rendered frame.

    image : (H, W, 4) float32 linear RGBA, straight alpha.
    coverage : fraction of samples that hit the mesh. hit_fraction : (H, W) float32, the
    fraction of each pixel's samples that hit it (what automatic exposure meters,
    :func:`~prt_cli.render.exposure.image_exposure`). bands : SH bands used;
    light_bands, transport_bands : what the inputs had. backfacing : fraction of visible
    surface facing away from the camera. timings : seconds per stage ("rays", "shade",
    "total") and the count of shadow rays traced ("shadow_rays").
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
    hit_fraction: np.ndarray | None = None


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
    transport : a :class:`prt_cli.formats.Transport`, whose ``kind`` chooses the shader
        (:data:`~prt_cli.render.shading.SHADERS`); or a bare array, accepted for the diffuse
        kinds only: (V, n²) is ``diffuse``, (V, n², 3) ``diffuse-rgb``.
    albedo : ``"auto"`` (texture if the mesh has one, else per-vertex albedo), ``"vertex"``,
        ``"texture"``, or an (r, g, b) constant in [0, 1] (see :func:`parse_albedo`).
    texture : (H, W, 3) float linear albedo texture used instead of the mesh's own (e.g. a
        model whose .mtl does not name its texture), mapped through the mesh's UVs.
    threads : ray-casting threads (default: all cores).
    mesh_path, transport_path : names used in error messages.
    shading : render-time options for the transport kind's shader (none for the diffuse
        kinds).

    Raises :class:`~prt_cli.errors.MismatchError` when the transport was baked for another
    mesh (vertex count or fingerprint), naming both files.

    Frames run on :func:`prt_cli.parallel.shared_pool`: render from the main thread (or any
    thread that is not itself a task of that pool, which would wait on its own workers).
    """

    def __init__(self, mesh, transport, *, albedo="auto", texture=None,
                 threads: int | None = None, mesh_path=None, transport_path=None,
                 shading: dict | None = None):
        from ..meshio import as_baked

        # the normals the transport was baked with (a bake's --flip-normals, --fix-winding)
        mesh = as_baked(mesh, getattr(transport, "meta", None))
        self.mesh = mesh
        self.vertices = np.asarray(mesh.vertices, dtype=np.float64)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.normals = np.asarray(mesh.normals, dtype=np.float32)
        tpath = transport_path or getattr(transport, "path", None) or "transport"
        mpath = mesh_path or getattr(mesh, "path", None) or "mesh"
        self._tpath = tpath
        if self.vertices.size:
            big = float(np.max(np.abs(self.vertices)))
            if not (math.isfinite(big) and big <= MAX_COORDINATE):
                # The mesh loaders refuse these already; a mesh built in Python may not be.
                raise InputError("vertex coordinates reach {big:.3g}, beyond what float32 ray "
                                 "tracing resolves (|x| ≤ {limit:.0e}); rescale the mesh",
                                 mpath, big=big, limit=MAX_COORDINATE)
        self.kind = transport_kind(transport)
        t = np.asarray(getattr(transport, "transport", transport))
        n_v = self.vertices.shape[0]
        fp_t = str(getattr(transport, "fingerprint", "") or "")
        fp_m = str(getattr(mesh, "fingerprint", "") or "")
        # A per-texel transport's rows are texels; its atlas UVs are per face.
        atlas_uv = (getattr(transport, "arrays", None) or {}).get("atlas_uv")
        per_texel = bool(getattr(transport, "per_texel", False))
        count_t, count_m, what = ((atlas_uv.shape[0] if atlas_uv is not None else -1,
                                   self.faces.shape[0], "faces") if per_texel
                                  else (t.shape[0], n_v, "vertices"))
        if count_t != count_m or (fp_t and fp_m and fp_t != fp_m):
            raise MismatchError(
                "{transport_file} was baked for another mesh: it has {n_t} {what}{fp_t}, "
                "{mesh_file} has {n_m}{fp_m}; bake it again for this mesh",
                transport_file=tpath, n_t=count_t, mesh_file=mpath, n_m=count_m, what=what,
                fp_t=f" (fingerprint {fp_t})" if fp_t else "",
                fp_m=f" (fingerprint {fp_m})" if fp_m else "")
        self.transport = t
        self.surface = resolve_surface(mesh, albedo, texture)
        self.shader = make_shader(self.surface, transport, shading, path=tpath)
        #: (F, 3) float32, the triangles' flat normals on their fronts' side (conventions §12)
        self.front_normals = self.surface.front_normals
        self.transport_bands = self.shader.bands
        self.threads = check_threads(threads)
        self._caster = None

    @property
    def albedo_mode(self) -> str:
        """``"vertex"``, ``"constant"`` or ``"texture"`` (:func:`resolve_surface`)."""
        return self.surface.albedo_mode

    # ---------------------------------------------------------------- set-up
    @property
    def caster(self):
        """The mesh's :class:`~prt_cli.raycast.RayCaster`, single-threaded per call: the
        :attr:`n_threads` workers call it concurrently, one image chunk each, so every core
        runs ray generation, Embree and shading of its own chunk with no hand-off between
        pools."""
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
        """Free the Embree scene (the worker threads are the process's shared pool)."""
        if self._caster is not None:
            self._caster.close()
            self._caster = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def bands_for(self, light_bands: int) -> int:
        """SH bands used with a light of ``light_bands``: min(n_light, n_transport)."""
        return min(int(light_bands), self.transport_bands)

    def _map_chunks(self, fn, items) -> list:
        """``fn`` over chunks on :attr:`n_threads` workers of the process's shared pool
        (:func:`~prt_cli.parallel.map_threads`; Embree releases the GIL, numpy does on large
        arrays), so one chunk's ray generation and shading overlap another's tracing. A
        failure or Ctrl-C cancels the chunks not yet started. Measured against a pool of the
        renderer's own: the same throughput (1080p dragon, medians of 21 alternated frames)."""
        return map_threads(fn, items, self.n_threads)

    # ---------------------------------------------------------------- frames
    def render(self, lighting, camera: Camera, width: int, height: int, *, spp: int = 1,
               background: Background | str = "auto", env=None, rotation=None,
               seed: int = 0, progress=None, _cache=None) -> RenderResult:
        """Render one frame.

        lighting : a :class:`~prt_cli.formats.Lighting` or coefficients (n², 3) (l_i =
            ∫ L Y_i dω, conventions §5); a Lighting's ``lights`` (conventions §7) are shaded
            with shadow rays by the shader, and the ``sh`` background draws them as discs. camera : :class:`Camera`. width, height : pixels.
        spp : samples per pixel (1 = pixel centre). background : :class:`Background` or its
            text (``auto``, the default: ``env`` with ``env``, else the map the lighting
            records, else ``sh``; :func:`~prt_cli.render.background.resolve_background`). env : an :class:`~prt_cli.envmap.EnvMap` (needed for the ``env``
            background). rotation : (3, 3) orthogonal or None, applied to the lighting
            (L'(ω) = L(R⁻¹ω), conventions §4). seed : jitter seed. progress : a
            :class:`~prt_cli.progress.Progress` counting samples, or None.
        Returns :class:`RenderResult` with a (H, W, 4) float32 linear RGBA image; its
        ``timings`` hold "rays" (primary and shadow rays) and "shade" (seconds summed over the
        worker threads) and "total" (wall clock of the whole frame).
        """
        t_start = time.perf_counter()
        check_image_size(width, height, spp)
        seed = check_seed(seed)
        bg = parse_background(background) if isinstance(background, str) else background
        if bg.kind == "auto" or (bg.kind == "env" and env is None):
            resolved = resolve_background(bg, lighting, env)
            bg, env = resolved.background, resolved.env
        from ..parallel import blas_threads

        # The frame's matrix products are small (V × n² × 3); OpenBLAS's worker threads
        # would busy-wait after each and steal the cores from the Embree workers.
        with blas_threads(1):
            return self._render(lighting, camera, width, height, spp, bg, env, rotation, seed,
                                progress, _cache, t_start)

    def _check_radiance(self, lighting, rotated: np.ndarray, peak: float,
                        bg: Background) -> None:
        """Refuse lighting × transport products (or an SH background) too large for float32.

        ``peak`` bounds the surface radiance (the frame shader's ``radiance_bound``);
        :func:`~prt_cli.render.background.sh_background_bound` bounds the SH background.
        Finite and ≤ :data:`MAX_RADIANCE` leaves room for sample sums and ×2^EV without
        reaching Inf.
        """
        where = getattr(lighting, "path", None)
        name = f"{where} with {self._tpath}" if where else f"the lighting with {self._tpath}"
        if not (math.isfinite(peak) and peak <= MAX_RADIANCE):
            raise ParameterError("{inputs}: exit radiance {peak:.3g} overflows float32 (limit "
                                 "{limit:.0e}); scale the lighting down", inputs=name,
                                 peak=peak, limit=MAX_RADIANCE)
        if bg.kind == "sh":
            bound = sh_background_bound(rotated)
            if not (math.isfinite(bound) and bound <= MAX_RADIANCE):
                raise ParameterError("{inputs}: the SH background reaches {bound:.3g}, beyond "
                                     "float32 (limit {limit:.0e}); scale the lighting down or "
                                     "use another {background}", inputs=name, bound=bound,
                                     limit=MAX_RADIANCE)

    def _render(self, lighting, camera, width, height, spp, bg, env, rotation, seed, progress,
                _cache, t_start) -> RenderResult:
        coeffs = _lighting_coeffs(lighting)
        light_bands = sh.bands_from_coeffs(coeffs.shape[0])
        R = None if rotation is None else np.asarray(rotation, dtype=np.float64)
        if R is not None and np.allclose(R, np.eye(3), rtol=0, atol=1e-15):
            R = None
        rotated = coeffs if R is None else rotate_coeffs(coeffs, R)
        lights = getattr(lighting, "lights", None)
        # The SH background shows the SH part (the map without its lights, which would ring)
        # and the lights as their discs (conventions §7).
        shown = rotated
        discs = None
        if bg.kind == "sh" and lights is not None and len(lights):
            discs = lights if R is None else lights.rotated(R)
        with np.errstate(over="ignore", invalid="ignore"):
            shader = self.shader.frame(rotated, R, lights)
            peak = shader.radiance_bound()
        self._check_radiance(lighting, shown, peak, bg)
        shade_setup = time.perf_counter() - t_start

        image = np.empty((height, width, 4), dtype=np.float32)
        hit_fraction = np.zeros(height * width, dtype=np.float32)
        keep_misses = bg.needs_directions
        chunks = pixel_chunks(width, height, spp, cost=1 + shader.shadow_rays_per_hit)
        n_max = max(n_pix for _, n_pix in chunks) * spp
        # The hits are kept only for a turntable's cache; otherwise each chunk keeps its
        # counts and lets go of its arrays, so memory does not grow with W·H·spp.
        cached = (_cache is not None and _cache.get("traces") is not None
                  and _cache.get("chunks") == chunks)
        keep_traces = _cache is not None and not cached
        rows = constant_rows(bg, n_max)
        origins = None
        surface, caster = self.surface, self.caster
        if not cached:
            # the camera in the caster's local frame, rounded to float32 once (raycast.py)
            origins = np.empty((n_max, 3), dtype=np.float32)
            origins[:] = caster.local(camera.origin).astype(np.float32)

        def work(item):
            index, (p0, n_pix) = item
            rays = ChunkRays(camera, width, height, spp, seed, index, p0, n_pix)
            t0 = time.perf_counter()
            if cached:
                tr = _cache["traces"][index]
            else:
                tr = trace_chunk(caster, rays, origins, keep_misses, surface.normals,
                                 surface.faces, self.front_normals)
                if progress is not None:
                    progress.update(tr.n)
            t1 = time.perf_counter()
            block, samples = sample_buffer(image, p0, n_pix, spp)
            fill_background(samples, tr, bg, rows, shown, env, R, discs)
            t_shadow = 0.0
            n_shadow = 0
            if tr.hit.size:
                hit = tr.hit
                hits = Hits(surface, tr.prim, tr.u, tr.v, camera.origin,
                            lambda: rays.dirs()[hit], first_sample=rays.first_sample,
                            index=hit, seed=seed,
                            away=tr.away)
                shadow = shader.shadow_rays(hits)
                occluded = None
                if shadow is not None:
                    ts = time.perf_counter()
                    occluded = caster.occluded(*shadow)
                    t_shadow = time.perf_counter() - ts
                    n_shadow = len(occluded)
                vals = shader.shade(hits, occluded)
                for ch in range(3):
                    samples[hit, ch] = vals[ch]
                if bg.transparent:
                    samples[hit, 3] = 1.0
            resolve_samples(block, samples, spp, bg.transparent)
            if tr.hit.size:
                hit_fraction[p0:p0 + n_pix] = (np.bincount(tr.hit // spp, minlength=n_pix)
                                               * np.float32(1.0 / spp))
            return (tr if keep_traces else None, tr.hit.size, tr.backfacing,
                    (0.0 if cached else t1 - t0) + t_shadow,
                    time.perf_counter() - t1 - t_shadow, n_shadow)

        out = self._map_chunks(work, list(enumerate(chunks)))
        if keep_traces:
            _cache["traces"] = [o[0] for o in out]
            _cache["chunks"] = chunks
        rays = sum(o[3] for o in out)
        shade = shade_setup + sum(o[4] for o in out)

        hit_total = sum(o[1] for o in out)
        back = np.sum([o[2] for o in out], axis=0)
        coverage = hit_total / (width * height * spp)
        backfacing = float(back[0] / back[1]) if back[1] else 0.0
        warnings = list(getattr(shader, "warnings", []))
        if hit_total == 0:
            warnings.append(f"the camera sees nothing of the mesh ({camera.describe()}); the "
                            "image shows only the background — check --camera-origin/-target")
        elif backfacing > BACKFACE_WARN:
            warnings.append(f"the camera seems to be inside the mesh: {backfacing:.0%} of the "
                            f"visible surface faces away from it ({camera.describe()})")
        return RenderResult(image, coverage, self.bands_for(light_bands), light_bands,
                            self.transport_bands, backfacing,
                            {"rays": rays, "shade": shade,
                             "total": time.perf_counter() - t_start,
                             "shadow_rays": sum(o[5] for o in out)}, warnings,
                            hit_fraction.reshape(height, width))

    def turntable(self, lighting, camera: Camera, width: int, height: int, frames: int, *,
                  spin_axis="y", spp: int = 1, background="auto", env=None,
                  rotation=None, seed: int = 0, progress=None) -> Iterator[RenderResult]:
        """Frames of a light turning through 360° about ``spin_axis`` (camera fixed).

        Frame k uses the lighting rotated by Spin(360°·k/frames) · ``rotation``
        (:func:`~prt_cli.render.frames.turntable_rotations`), so frame ``frames`` would
        equal frame 0 and the loop is seamless. spin_axis : ``"x"``, ``"y"``, ``"z"`` or a
        (3,) vector. The primary hits of frame 0 are kept and re-used by the other frames
        when they fit in memory (:data:`CACHE_SAMPLES`). Yields :class:`RenderResult`.
        """
        rotations = turntable_rotations(frames, spin_axis, rotation)
        check_image_size(width, height, spp)
        resolved = resolve_background(background, lighting, env)   # read once, not per frame
        background, env = resolved.background, resolved.env
        cache = {"traces": None} if width * height * spp <= CACHE_SAMPLES else None
        for R in rotations:
            yield self.render(lighting, camera, width, height, spp=spp, background=background,
                              env=env, rotation=R, seed=seed, progress=progress, _cache=cache)


    def orbit(self, lighting, camera: Camera, width: int, height: int, frames: int, *,
              spin_axis="y", spp: int = 1, background="auto", env=None, rotation=None,
              seed: int = 0, progress=None) -> Iterator[RenderResult]:
        """Frames of the camera circling the mesh through 360° about ``spin_axis`` through
        the point it looks at (:func:`~prt_cli.render.frames.orbit_cameras`), the lighting
        fixed (``rotation``). Every frame traces its own rays. Yields :class:`RenderResult`."""
        check_image_size(width, height, spp)
        resolved = resolve_background(background, lighting, env)   # read once, not per frame
        for cam in orbit_cameras(camera, frames, spin_axis):
            yield self.render(lighting, cam, width, height, spp=spp,
                              background=resolved.background, env=resolved.env,
                              rotation=rotation, seed=seed, progress=progress)


def render(mesh, transport, lighting, camera: Camera | None, width: int, height: int, *,
           spp: int = 1, background="auto", env=None, rotation=None, albedo="auto",
           texture=None, threads: int | None = None, seed: int = 0,
           progress=None) -> RenderResult:
    """Render one PRT image: the one-call form of :class:`Renderer`.

    mesh : :class:`~prt_cli.meshio.Mesh`. transport : :class:`~prt_cli.formats.Transport`
    (any kind with a shader), or a bare (V, n²) / (V, n², 3) array for the diffuse kinds.
    lighting : :class:`~prt_cli.formats.Lighting` or (n², 3).
    camera : :class:`Camera`, or None for ``prt render``'s automatic camera
    (:func:`~prt_cli.render.camera.resolve_camera`).
    Other arguments as in :meth:`Renderer.render`. Returns :class:`RenderResult`;
    ``result.image`` is (H, W, 4) float32 linear RGBA (straight alpha).
    """
    with Renderer(mesh, transport, albedo=albedo, texture=texture, threads=threads) as r:
        if camera is None:
            camera = resolve_camera(r.vertices, width, height)
        return r.render(lighting, camera, width, height, spp=spp, background=background,
                        env=env, rotation=rotation, seed=seed, progress=progress)
