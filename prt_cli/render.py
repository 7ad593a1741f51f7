"""Offline PRT images: per-vertex exit radiance by dot product, seen through a pinhole camera.

The run-time stage of Precomputed Radiance Transfer [1]. With lighting coefficients l (n², 3)
and a per-vertex transport T (V, n²) or (V, n², 3) (CONVENTIONS §5) the exit radiance of
vertex v is

    L_o(v) = albedo(v) · Σ_i l_i · T_v,i          (per colour channel; T per channel if 3-D)

computed once per frame as one (V, n²) × (n², 3) matrix product. Primary rays (one closest-hit
query per sample through :class:`~prt_cli.raycast.RayCaster`, both cores) give a triangle and
barycentrics per sample, and the three corner values are interpolated linearly — Gouraud
shading, as a GPU rasteriser would show the same per-vertex result [2]. When the mesh has a
texture, the *irradiance-like* part Σ_i l_i T_v,i is interpolated per vertex and the albedo is
looked up per pixel through the interpolated UVs (bilinear, repeat-wrapped), so texture detail
finer than the mesh survives.

Lighting and transport with different band counts use the first min(n_light, n_transport)²
coefficients (the SH basis is orthonormal, so the dropped terms are simply absent).
A rotation R of the lighting (CONVENTIONS §4, L'(ω) = L(R⁻¹ω)) rotates the coefficients
exactly (:func:`~prt_cli.rotation.rotate_coeffs`) and the ``env`` background is looked up at
R⁻¹d, so surface and background stay consistent.

Camera (CONVENTIONS §6): ``look_at(origin, target, up)``, f = normalize(target − origin),
right = normalize(f × up), image up = right × f; ``fov`` is horizontal, in degrees; square
pixels; column i grows to the right, row 0 is the top. Pixel (i, j) covers
[i, i+1) × [j, j+1) in image coordinates; a sample at offset (s, t) ∈ [0, 1)² inside it looks
along d ∝ f + x·tan(fov/2)·right + y·tan(fov/2)·(H/W)·up with x = 2(i+s)/W − 1,
y = 1 − 2(j+t)/H. One sample per pixel goes through the pixel centre (s = t = ½); N > 1
samples are jittered on a stratified a × b grid (a·b = N, a the largest divisor of N not above
√N), with a fresh random offset in every stratum of every pixel, seeded by ``seed``.

Output: (H, W, 4) float32 linear RGBA with **straight** (not premultiplied) alpha, as
:func:`prt_cli.imageio.write_image` expects. Alpha is the fraction of a pixel's samples that
hit the mesh when the background is ``transparent`` (and the colour is then the mean over the
hitting samples only), and 1 otherwise (the colour is the mean over all samples, background
included).

Backgrounds (:func:`parse_background`): ``env`` (the environment map, rotated with the light),
``sh`` (the lighting's own SH reconstruction Σ l_i Y_i(d), all its bands; may ring below zero),
``color:R,G,B`` (linear radiance) and ``transparent``.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
[2] H. Gouraud, "Continuous Shading of Curved Surfaces", IEEE Trans. Computers C-20(6), 1971.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from . import sh
from .values import parse_triple
from .parallel import available_cores
from .errors import InputError, MismatchError, ParameterError
from .atomic import StagedFiles, sigint_deferred
from .rotation import rotate_coeffs, rotation_from_axis_angle

#: Samples traced and shaded per chunk (about 80 bytes each of temporaries: ~20 MB per worker):
#: 8 chunks for a 1080p frame at 1 spp, so the worker pool overlaps one chunk's numpy work
#: with another's tracing. A chunk is whole image rows when a row fits, else a run of pixels,
#: so the temporaries stay bounded at any width × spp.
CHUNK_SAMPLES = 1 << 18
#: Limits of one frame (``check_image_size``). Memory grows with the pixels only (the samples
#: are traced chunk by chunk and not kept): rendering peaks at ~19 B/pixel (the (H, W, 4)
#: float32 image and the chunks in flight) and writing a PNG at ~70 B/pixel (tone-mapping
#: temporaries; measured at 4096², 1 spp), so the 2²⁶-pixel cap (8192², 67 Mpx) needs about
#: 5 GB. The sample cap bounds the time instead: 2³⁰ samples took 130 s on two (shared) cores.
MAX_SIDE = 16384
MAX_PIXELS = 1 << 26
MAX_SAMPLES = 1 << 30
MAX_SPP = 4096
#: --gif and --sheet keep every frame as 8-bit RGBA in memory (4 B/pixel): at most 2²⁸ frame
#: pixels (1 GB), and a contact sheet of at most MAX_PIXELS.
MAX_GIF_PIXELS = 1 << 28
#: GIF frame delays are 16-bit centiseconds and Pillow merges identical frames (a light spun
#: about its own symmetry axis) by adding their delays: 10 000 frames of ≤ 100 ms stay below
#: 65 535 cs even when all are identical.
MAX_GIF_FRAMES = 10000
#: |--exposure| limit in stops: 2⁶⁴ ≈ 1.8·10¹⁹ already maps any sensible radiance to black or
#: white; beyond it 2**EV overflows or underflows float32 (2⁻¹⁴⁹ … 2¹²⁸).
MAX_EXPOSURE = 64.0
#: Largest accepted |vertex coordinate|: Embree traces in float32, whose squared distances
#: overflow at 1.8·10¹⁹; above 10¹⁸ the camera framing and hit distances are not meaningful.
MAX_COORD = 1e18
#: Radiance values must stay this far below float32's maximum so that interpolating,
#: averaging samples and tone-mapping ×2^EV of finite values cannot overflow to Inf.
MAX_RADIANCE = 1e30
#: Extensions that cannot store an alpha channel (a transparent background loses it).
NO_ALPHA_EXTENSIONS = (".jpg", ".jpeg", ".hdr", ".pfm")
#: Turntables re-use the primary hits of frame 0 (the camera does not move) when the whole
#: image needs at most this many samples (≤ 20 bytes each kept: ≤ 80 MB).
CACHE_SAMPLES = 1 << 22
#: The SH background evaluates n² basis functions per miss: in blocks of this many directions
#: (256 coefficients × 65 536 × 8 bytes = 134 MB at 16 bands).
SH_BLOCK = 1 << 16
#: Warn that the camera seems to be inside the mesh when more than this fraction of the
#: visible surface faces away from it (normals interpolated per hit; open meshes seen from
#: behind show some back faces legitimately, a camera inside a closed mesh shows nearly only).
BACKFACE_WARN = 0.5
#: Back-facing test on about this many hits per chunk (a strided subsample is plenty).
BACKFACE_PROBE = 1 << 8

BACKGROUND_KINDS = ("env", "sh", "color", "transparent")
ALBEDO_MODES = ("auto", "vertex", "texture")


# --------------------------------------------------------------------------- camera

def format_vec(v) -> str:
    """``0,1,0``: a vector as the user would type it on the command line."""
    return ",".join(f"{float(c):.6g}" for c in np.asarray(v, dtype=np.float64).reshape(-1))


def _vec3(value, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be three finite numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError(f"{what} must be three finite numbers, got {format_vec(v)}")
    return v


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: position, orthonormal frame and horizontal field of view.

    origin : (3,) float64 world position. forward, right, up : (3,) float64 unit vectors,
    right-handed (right = forward × up). fov : horizontal field of view, degrees, in (0, 180).
    Build one with :func:`look_at` or :func:`frame_bounding_sphere`.
    """

    origin: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    fov: float

    def ray_dirs(self, width: int, height: int, px: np.ndarray, py: np.ndarray, *,
                 normalize: bool = True) -> np.ndarray:
        """Directions through image points (``px``, ``py``) in pixel units.

        ``px`` ∈ [0, W) grows right, ``py`` ∈ [0, H) grows down; (N,) float. Returns (N, 3)
        float32, unit when ``normalize`` (else f + x·right + y·up, which Embree accepts).
        """
        t = math.tan(math.radians(self.fov) / 2.0)
        x = ((px * (2.0 / width) - 1.0) * t).astype(np.float32)
        y = ((1.0 - py * (2.0 / height)) * (t * height / width)).astype(np.float32)
        f, r, u = (a.astype(np.float32) for a in (self.forward, self.right, self.up))
        d = x[:, None] * r
        d += y[:, None] * u
        d += f
        if normalize:
            d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d

    def row_dirs(self, width: int, height: int, row0: int, rows: int) -> np.ndarray:
        """Un-normalised directions through the pixel centres of rows [row0, row0 + rows).

        The same rays as :meth:`ray_dirs` at (i + ½, j + ½), built as (f + y_j·up) + x_i·right
        from one row and one column table. Returns (rows·W, 3) float32, row-major.
        """
        t = math.tan(math.radians(self.fov) / 2.0)
        x = (((np.arange(width) + 0.5) * (2.0 / width) - 1.0) * t).astype(np.float32)
        y = ((1.0 - (row0 + np.arange(rows) + 0.5) * (2.0 / height))
             * (t * height / width)).astype(np.float32)
        f, r, u = (a.astype(np.float32) for a in (self.forward, self.right, self.up))
        # Copy the column table into every row, then add the row term one component at a time:
        # long inner loops (W·3 and W) instead of numpy's slow length-3 broadcasts.
        d = np.empty((rows, width * 3), dtype=np.float32)
        d[:] = (x[:, None] * r).reshape(1, -1)
        d3 = d.reshape(rows, width, 3)
        row_term = y[:, None] * u + f
        for k in range(3):
            d3[:, :, k] += row_term[:, k, None]
        return d.reshape(-1, 3)

    def describe(self) -> str:
        o = ",".join(f"{c:.4g}" for c in self.origin)
        f = ",".join(f"{c:.3f}" for c in self.forward)
        return f"origin {o} looking along {f}, fov {self.fov:.4g}°"


def look_at(origin, target, up=(0.0, 1.0, 0.0), fov: float = 45.0) -> Camera:
    """Camera at ``origin`` looking at ``target`` (CONVENTIONS §6).

    origin, target, up : (3,) float, world units. fov : horizontal, degrees, 0 < fov < 180.
    Raises ``ParameterError`` when origin = target, when up is zero or parallel to the view
    direction, or for a field of view out of range.
    """
    o = _vec3(origin, "--camera-origin")
    t = _vec3(target, "--camera-target")
    u = _vec3(up, "--camera-up")
    fov = float(fov)
    if not (0.0 < fov < 180.0):
        raise ParameterError(f"--fov must be between 0 and 180 degrees (horizontal), got {fov:g}")
    f = t - o
    n = float(np.linalg.norm(f))
    if n == 0.0:
        raise ParameterError(f"--camera-origin and --camera-target are the same point "
                             f"{format_vec(o)}")
    f /= n
    r = np.cross(f, u)
    rn = float(np.linalg.norm(r))
    if rn < 1e-9 * max(1.0, float(np.linalg.norm(u))):
        raise ParameterError(f"--camera-up {format_vec(u)} is zero or parallel to the view "
                             f"direction {format_vec(f)}; pick another up vector")
    r /= rn
    return Camera(o, f, r, np.cross(r, f), fov)


def bounding_sphere(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere enclosing all ``vertices`` (V, 3): centre of the bounding box, farthest vertex.

    Always enclosing, and at most √3 times the radius of the minimal sphere (a cube's
    corners). Returns ((3,) float64 centre, radius).
    """
    v = np.asarray(vertices, dtype=np.float64)
    c = 0.5 * (v.min(axis=0) + v.max(axis=0))
    r = float(np.sqrt(np.max(np.sum((v - c) ** 2, axis=1))))
    return c, r


#: Default viewing direction of the automatic framing (from the mesh towards the camera):
#: from the front (+z, the environment's front, CONVENTIONS §1), 20° above the horizon.
AUTO_VIEW = (0.0, math.sin(math.radians(20.0)), math.cos(math.radians(20.0)))
AUTO_FOV = 40.0
#: Fraction of the narrower half field of view the bounding sphere may fill.
AUTO_MARGIN = 1.05


def frame_bounding_sphere(vertices, width: int, height: int, *, fov: float = AUTO_FOV,
                          view=AUTO_VIEW, up=(0.0, 1.0, 0.0)) -> Camera:
    """Camera that fits the bounding sphere of ``vertices`` into a ``width``×``height`` image.

    The camera sits on the ray ``centre + s·view`` (``view`` from the mesh towards the camera,
    default: front, 20° above the horizon) at the distance where the sphere fills the narrower
    of the horizontal and vertical fields of view (with a 5 % margin), looking at the centre.
    ``fov`` : horizontal, degrees.
    """
    c, r = bounding_sphere(vertices)
    r = max(r, 1e-6)
    half_h = math.radians(fov) / 2.0
    half_v = math.atan(math.tan(half_h) * height / width)
    dist = AUTO_MARGIN * r / math.sin(min(half_h, half_v))
    w = _vec3(view, "view direction")
    w /= np.linalg.norm(w)
    return look_at(c + dist * w, c, up, fov)


# --------------------------------------------------------------------------- options

@dataclass(frozen=True)
class Background:
    """What a sample that misses the mesh sees: ``kind`` in :data:`BACKGROUND_KINDS`.

    color : (3,) linear radiance for ``kind == "color"``.
    """

    kind: str
    color: tuple = (0.0, 0.0, 0.0)

    @property
    def transparent(self) -> bool:
        return self.kind == "transparent"


def parse_background(text: str) -> Background:
    """``env``, ``sh``, ``transparent`` or ``color:R,G,B`` (linear, ≥ 0; one value = grey)."""
    s = str(text).strip().lower()
    if s in ("env", "sh", "transparent"):
        return Background(s)
    if s.startswith("color:") or s.startswith("colour:"):
        vals = parse_triple(s.split(":", 1)[1], lo=0.0, hi=MAX_RADIANCE, grey=True)
        if vals is None:
            raise ParameterError(f"--background {text!r}: expected color:R,G,B with three "
                                 f"values from 0 to {MAX_RADIANCE:.0e} (linear radiance)")
        return Background("color", vals)
    raise ParameterError(f"--background must be env, sh, color:R,G,B or transparent, got {text!r}")


def parse_albedo(text) -> str | tuple:
    """``auto`` | ``vertex`` | ``texture`` | ``R,G,B`` | a single grey value, in [0, 1].

    Returns the mode string or an (r, g, b) tuple (a constant albedo overriding the mesh's).
    """
    if isinstance(text, np.ndarray):
        text = text.tolist()
    if not isinstance(text, (tuple, list)):
        s = str(text).strip().lower()
        if s in ALBEDO_MODES:
            return s
        if parse_triple(s, grey=True) is None:
            raise ParameterError(f"--albedo must be auto, vertex, texture, R,G,B or one grey "
                                 f"value, got {text!r}")
        text = s
    vals = parse_triple(text, lo=0.0, hi=1.0, grey=True)
    if vals is None:
        raise ParameterError(f"--albedo values must be three numbers in [0, 1], got {text!r}")
    return vals


def check_image_size(width: int, height: int, spp: int = 1) -> None:
    """Refuse a zero, negative or absurd image size / sample count (``ParameterError``).

    Limits: sides ≤ :data:`MAX_SIDE`, W·H ≤ :data:`MAX_PIXELS` (memory), spp ≤ :data:`MAX_SPP`
    and W·H·spp ≤ :data:`MAX_SAMPLES` (time).
    """
    for name, v in (("--width", width), ("--height", height)):
        if int(v) != v or v < 1 or v > MAX_SIDE:
            raise ParameterError(f"{name} must be a whole number from 1 to {MAX_SIDE}, got {v}")
    if int(spp) != spp or spp < 1 or spp > MAX_SPP:
        raise ParameterError(f"--spp must be a whole number from 1 to {MAX_SPP}, got {spp}")
    pixels = int(width) * int(height)
    if pixels > MAX_PIXELS:
        raise ParameterError(f"{width}x{height} is {pixels / 1e6:.1f} Mpx, more than the limit "
                             f"of {MAX_PIXELS / 1e6:.1f} Mpx (e.g. 8192x8192, ~5 GB of memory); "
                             "lower --width/--height")
    total = pixels * int(spp)
    if total > MAX_SAMPLES:
        raise ParameterError(f"{width}x{height} at {spp} spp is {total:.3g} samples, more than "
                             f"the limit of {MAX_SAMPLES:.3g} per frame; lower the size or --spp")


def check_exposure(exposure: float) -> float:
    """``--exposure`` in stops, finite and within ±:data:`MAX_EXPOSURE` (``ParameterError``)."""
    ev = float(exposure)
    if not (math.isfinite(ev) and abs(ev) <= MAX_EXPOSURE):
        raise ParameterError(f"--exposure must be between -{MAX_EXPOSURE:g} and "
                             f"{MAX_EXPOSURE:g} stops, got {exposure:g}")
    return ev


def check_seed(seed) -> int:
    """A jitter seed: a whole number ≥ 0 (numpy's SeedSequence takes any size)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"--seed must be a whole number ≥ 0, got {seed!r}")
    return int(seed)


def check_turntable_extras(width: int, height: int, frames: int, *, gif: bool = False,
                           sheet: bool = False) -> None:
    """Refuse a GIF or contact sheet that would not fit in memory (``ParameterError``).

    Both keep every frame as 8-bit RGBA: frames·W·H ≤ :data:`MAX_GIF_PIXELS`; the sheet
    itself (√frames columns) ≤ :data:`MAX_PIXELS`; a GIF has ≤ :data:`MAX_GIF_FRAMES` frames.
    """
    if not (gif or sheet) or frames < 2:
        return
    if gif and frames > MAX_GIF_FRAMES:
        raise ParameterError(f"--gif takes at most {MAX_GIF_FRAMES} frames, got --frames "
                             f"{frames}")
    total = int(frames) * int(width) * int(height)
    if total > MAX_GIF_PIXELS:
        what = "--gif/--sheet" if gif and sheet else "--gif" if gif else "--sheet"
        raise ParameterError(f"{what} keeps all {frames} frames of {width}x{height} in memory "
                             f"({total / 1e6:.0f} Mpx), more than the limit of "
                             f"{MAX_GIF_PIXELS / 1e6:.0f} Mpx; use fewer --frames or a smaller "
                             "image")
    if sheet:
        cols = int(math.ceil(math.sqrt(frames)))
        rows = int(math.ceil(frames / cols))
        px = rows * height * cols * width
        if px > MAX_PIXELS:
            raise ParameterError(f"--sheet of {frames} frames of {width}x{height} would be "
                                 f"{cols * width}x{rows * height} ({px / 1e6:.0f} Mpx), more "
                                 f"than the limit of {MAX_PIXELS / 1e6:.1f} Mpx; use fewer "
                                 "--frames or a smaller image")


def pixel_chunks(width: int, height: int, spp: int) -> list[tuple[int, int]]:
    """Work items of a frame: (first pixel, pixel count) in row-major pixel order.

    Whole rows, as many as fit in :data:`CHUNK_SAMPLES` samples, when one row fits; else runs
    of ⌊CHUNK_SAMPLES / spp⌋ pixels (wide images at high spp), so no chunk holds more than
    max(CHUNK_SAMPLES, spp) samples.
    """
    if width * spp <= CHUNK_SAMPLES:
        rows = CHUNK_SAMPLES // (width * spp)
        return [(r * width, min(rows, height - r) * width) for r in range(0, height, rows)]
    per = max(1, CHUNK_SAMPLES // spp)
    n = width * height
    return [(p, min(per, n - p)) for p in range(0, n, per)]


def stratification(spp: int) -> tuple[int, int]:
    """(a, b) with a·b = spp, a the largest divisor ≤ √spp: columns a, rows b of the strata."""
    a = int(math.isqrt(spp))
    while spp % a:
        a -= 1
    return a, spp // a


def sample_offsets(n_pixels: int, spp: int, rng: np.random.Generator | None) -> np.ndarray:
    """Sub-pixel sample positions, (n_pixels, spp, 2) float32 in [0, 1)², (x right, y down).

    spp = 1 → the pixel centre. spp > 1 → one jittered sample in each cell of the a × b grid of
    :func:`stratification`, with independent jitter per pixel (``rng``).
    """
    if spp == 1:
        return np.full((n_pixels, 1, 2), 0.5, dtype=np.float32)
    a, b = stratification(spp)
    k = np.arange(spp)
    base = np.stack([(k % a).astype(np.float32), (k // a).astype(np.float32)], axis=1)
    jitter = rng.random((n_pixels, spp, 2), dtype=np.float32)
    out = (base[None] + jitter) / np.array([a, b], dtype=np.float32)
    # float32 rounding could give exactly 1.0: keep samples inside their pixel.
    return np.minimum(out, np.float32(1.0 - 2 ** -24))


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


@dataclass
class _Trace:
    """Primary hits of one chunk of pixels (samples pixel-major, sample-minor)."""

    p0: int                   # first pixel (row-major index)
    n_pix: int                # pixels in the chunk
    n: int                    # samples in the chunk
    hit: np.ndarray           # (K,) int64 indices of hitting samples
    prim: np.ndarray          # (K,) int32 triangle of each hit
    u: np.ndarray             # (K,) float32 barycentrics of each hit
    v: np.ndarray             # (K,) float32
    miss: np.ndarray          # (M,) int64 indices of missing samples (env/sh backgrounds only)
    miss_dirs: np.ndarray | None  # (M, 3) float32 unit directions (env/sh backgrounds only)
    backfacing: tuple = (0, 0)  # (back-facing, probed) hits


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
            from .raycast import RayCaster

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
        from .meshio import sample_texture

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
        from .parallel import blas_threads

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


def parse_spin_axis(axis) -> np.ndarray:
    """``"x"``, ``"y"``, ``"z"`` (optionally signed, ``"-y"``) or ``"X,Y,Z"`` / (3,) → unit (3,)."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        name = s.lstrip("+-")
        if name in ("x", "y", "z"):
            v = np.zeros(3)
            v["xyz".index(name)] = sign
            return v
        try:
            axis = [float(x) for x in s.split(",")]
        except ValueError:
            raise ParameterError(f"--spin-axis must be x, y, z or X,Y,Z, got {axis!r}") from None
    v = np.asarray(axis, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise ParameterError(f"--spin-axis must be x, y, z or a non-zero X,Y,Z, got {axis!r}")
    return v / np.linalg.norm(v)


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


def frame_paths(output, frames: int) -> list:
    """Output names of a turntable: ``out.png`` → ``out_0000.png`` … (one frame: ``out.png``)."""
    p = Path(output)
    if frames == 1:
        return [p]
    return [p.with_name(f"{p.stem}_{k:04d}{p.suffix}") for k in range(frames)]


def contact_sheet(frames: list, columns: int | None = None) -> np.ndarray:
    """Tile equally sized (H, W, C) frames into a grid, row-major: (rows·H, cols·W, C).

    Missing cells of the last row stay 0 (black, or transparent with alpha).
    """
    n = len(frames)
    cols = columns or int(math.ceil(math.sqrt(n)))
    rows = int(math.ceil(n / cols))
    h, w, c = frames[0].shape
    sheet = np.zeros((rows * h, cols * w, c), dtype=frames[0].dtype)
    for k, f in enumerate(frames):
        r, q = divmod(k, cols)
        sheet[r * h:(r + 1) * h, q * w:(q + 1) * w] = f
    return sheet


def gif_frame_ms(frames: int) -> int:
    """Milliseconds per GIF frame: a 360° turn in about 3 s, 20–100 ms a frame."""
    return int(min(100, max(20, round(3000 / max(frames, 1)))))


def write_frames(results: Iterable[RenderResult], paths, *, alpha: bool = False,
                 exposure: float = 0.0, tonemap: str = "clamp", gif_path=None,
                 sheet_path=None, on_result=None) -> float:
    """Write rendered frames (and optionally a GIF and a contact sheet), all or nothing.

    results : frames in order (e.g. :meth:`Renderer.turntable`), one per entry of ``paths``.
    alpha : keep the alpha channel (``--background transparent``; formats without alpha drop
    it). exposure, tonemap : for 8-bit outputs (:func:`prt_cli.imageio.write_image`).
    gif_path : animated GIF of the frames (:func:`gif_frame_ms` per frame, looping);
    sheet_path : PNG of :func:`contact_sheet`. on_result(k, result) is called before frame k
    is written (warnings, timings, progress).

    Everything goes to hidden temporaries first (:class:`StagedFiles`) and is renamed into
    place only after the last frame succeeded: an exception or Ctrl-C anywhere leaves the
    folder as it was. Returns the seconds spent encoding and writing.
    """
    from . import imageio

    paths = [Path(p) for p in paths]
    check_exposure(exposure)
    t_write = 0.0
    display = []
    keep_display = gif_path is not None or sheet_path is not None
    count = 0
    with StagedFiles() as staged:
        for k, res in enumerate(results):
            if k >= len(paths):
                raise ValueError(f"more frames than the {len(paths)} output paths")
            if on_result is not None:
                on_result(k, res)
            tw = time.perf_counter()
            img = res.image if alpha else res.image[:, :, :3]
            with sigint_deferred():
                imageio.write_image(staged.temp(paths[k]), img, exposure=exposure,
                                    tonemap=tonemap)
            if keep_display:
                display.append(imageio.encode_display(img, exposure=exposure,
                                                      tonemap_kind=tonemap))
            t_write += time.perf_counter() - tw
            count += 1
        if count != len(paths):
            raise ValueError(f"{count} frames for {len(paths)} output paths")
        tw = time.perf_counter()
        if gif_path is not None:
            from PIL import Image

            ims = [Image.fromarray(np.ascontiguousarray(d[:, :, :3])) for d in display]
            ims[0].save(staged.temp(gif_path), format="GIF", save_all=True,
                        append_images=ims[1:], duration=gif_frame_ms(len(ims)), loop=0)
        if sheet_path is not None:
            from PIL import Image

            Image.fromarray(contact_sheet(display)).save(staged.temp(sheet_path), format="PNG")
        t_write += time.perf_counter() - tw
    return t_write
