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

from .background import BACKGROUND_KINDS, SH_BLOCK, Background, parse_background
from .camera import (AUTO_FOV, AUTO_MARGIN, AUTO_VIEW, Camera, bounding_sphere, format_vec,
                     frame_bounding_sphere, look_at)
from .frames import NO_ALPHA_EXTENSIONS, contact_sheet, frame_paths, gif_frame_ms, write_frames
from .pixels import CHUNK_SAMPLES, pixel_chunks, sample_offsets, stratification
from .renderer import (BACKFACE_PROBE, BACKFACE_WARN, CACHE_SAMPLES, MAX_COORD, Renderer,
                       RenderResult, render)
from .settings import (ALBEDO_MODES, MAX_EXPOSURE, MAX_GIF_FRAMES, MAX_GIF_PIXELS, MAX_PIXELS,
                       MAX_RADIANCE, MAX_SAMPLES, MAX_SIDE, MAX_SPP, check_exposure,
                       check_image_size, check_seed, check_turntable_extras, parse_albedo,
                       parse_spin_axis)

__all__ = [
    "BACKGROUND_KINDS", "SH_BLOCK", "Background", "parse_background",
    "AUTO_FOV", "AUTO_MARGIN", "AUTO_VIEW", "Camera", "bounding_sphere", "format_vec",
    "frame_bounding_sphere", "look_at",
    "NO_ALPHA_EXTENSIONS", "contact_sheet", "frame_paths", "gif_frame_ms", "write_frames",
    "CHUNK_SAMPLES", "pixel_chunks", "sample_offsets", "stratification",
    "BACKFACE_PROBE", "BACKFACE_WARN", "CACHE_SAMPLES", "MAX_COORD", "Renderer", "RenderResult",
    "render",
    "ALBEDO_MODES", "MAX_EXPOSURE", "MAX_GIF_FRAMES", "MAX_GIF_PIXELS", "MAX_PIXELS",
    "MAX_RADIANCE", "MAX_SAMPLES", "MAX_SIDE", "MAX_SPP", "check_exposure", "check_image_size",
    "check_seed", "check_turntable_extras", "parse_albedo", "parse_spin_axis",
]
