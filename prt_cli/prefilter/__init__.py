"""GGX-prefiltered environment maps and the split-sum BRDF table (Karis 2013) — ``prt prefilter``.

Real-time engines light glossy surfaces with the *split-sum* approximation [1]: the specular
integral ∫ L(l) f(l, v) (n·l) dl is split into a prefiltered radiance, looked up per pixel in
a mip chain whose level k was convolved with the GGX lobe of roughness r_k, and a 2-D table
of the BRDF's directional albedo (scale A and bias B of F0) indexed by (n·v, roughness).

**The prefiltered radiance** of a direction r at GGX width α (α = roughness², the usual
"perceptual" mapping [1], [2]) assumes n = v = r, which makes the lobe symmetric about r:

    P_α(r) = ∫ L(l) K_α(r·l) dl / ∫ K_α(r·l) dl,   K_α(t) = max(t, 0) · D_α(√((1+t)/2)),

with D_α(cos θ_h) = α² / (π ((α² − 1) cos² θ_h + 1)²) the GGX (Trowbridge–Reitz) normal
distribution: the half vector of r and l makes cos θ_h = √((1 + r·l)/2) with r, so the weight
depends on r·l alone. :func:`prefilter_reference` evaluates this integral by brute force over
every pixel of the source map (exact per-pixel solid angles, conventions §3): the reference the
tests and the benchmark measure against.

**The fast path** (:func:`prefilter_latlong_rows`) is the same sum, exactly, organised so that
it is cheap. On a lat-long grid, the weight between an output direction on row θ and a source
pixel on row θ' depends on their columns only through the azimuth difference Δφ, so the sum over
each source row is a circular convolution along φ: one FFT per source row, and for each output
row the spectra of the kernel rows times the source rows, summed, and one inverse FFT. The lobe
out to an angle of :data:`NEAR_ALPHAS`·α is summed over the source's own pixels (only the source
rows that close to the output row contribute; the source mip used has pixels ≤ α /
:data:`PIXELS_PER_ALPHA` and ≤ :data:`MAX_SOURCE_PIXEL`); GGX's long tail (∝ α²/γ⁴) beyond
it, split off with a smooth partition of unity, is summed over a coarser mip
(:data:`FAR_PIXELS`). Whenever a mip stands in for the map, the :data:`BRIGHT_PIXELS`
brightest pixels are taken out of it and summed exactly at their own centres (a mip would
move a sun to the centre of its pixel block). Cube levels are computed on a pole-to-pole lat-long grid at least as fine as their texels
and the lobe (:data:`GRID_OVERSAMPLE`, :data:`GRID_PER_ALPHA`) and read with Catmull–Rom
bicubic interpolation at the texel centres. Measured against
:func:`prefilter_reference` on the shared 1k HDR maps (a sun holding half the energy in 0.1 %
of the sphere included): ≤ 0.06 % relative RMSE at every level (bench/bench_prefilter.py,
docs/accuracy.md). Filtered importance sampling [3] was tried first: with 128 GGX samples per
texel it stayed 6–17 % from brute force on the sunny map, because the sun is either missed by
the samples or smeared over a mip texel.

**Outputs** are in the layouts prt reads (conventions §3): each level a folder of six cube
faces ``posx … negz`` (the OpenGL faces of three.js, Babylon and glTF's
``EXT_lights_image_based``), or a lat-long image; ``prt project`` reads every level back.
Level k of N has roughness k/(N−1) (level 0 is the map itself, roughness 0) and size
``size >> k``.

**The BRDF table** (:func:`brdf_lut`): A(n·v, r) and B(n·v, r) with
∫ f (n·l) dl = F0·A + B for Schlick's Fresnel, the GGX distribution and Smith–Schlick
visibility with k = α/2 (Karis's choice for image-based lighting [1]), integrated by GGX importance
sampling of the half vector on the Fibonacci lattice (the BRDF is smooth: no source image to
miss), checked against plain quadrature over the hemisphere (:func:`brdf_reference`).

References
[1] B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course notes (split sum,
    prefiltered environment map, environment BRDF).
[2] B. Walter, S. Marschner, H. Li, K. Torrance, "Microfacet Models for Refraction through
    Rough Surfaces", EGSR 2007 (GGX).
[3] J. Křivánek, M. Colbert, "Real-time Shading with Filtered Importance Sampling", EGSR 2008
    (the approach measured and not kept, see above).
[4] T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.
"""

from __future__ import annotations

from .brdf import LUT_SAMPLES, LUT_SIZE, brdf_lut, brdf_reference, smith_schlick_g1
from .ggx import default_roughness, ggx_half_vectors, ggx_ndf, lobe_weight
from .levels import (LAYOUTS, MAX_SIZE, PrefilterLevel, Prefiltered, check_levels,
                     cube_directions, level_paths, output_paths, prefilter_cube,
                     prefilter_latlong, write_prefiltered)
from .sums import (BRIGHT_PIXELS, FAR_PIXELS, GRID_PER_ALPHA, MAX_SOURCE_PIXEL, NEAR_ALPHAS,
                   PIXELS_PER_ALPHA, Source, _pick_level, grid_rows, latlong_pyramid,
                   prefilter_directions, prefilter_latlong_rows, prefilter_reference)

__all__ = [
    "LUT_SAMPLES",
    "LUT_SIZE",
    "brdf_lut",
    "brdf_reference",
    "smith_schlick_g1",
    "default_roughness",
    "ggx_half_vectors",
    "ggx_ndf",
    "lobe_weight",
    "LAYOUTS",
    "MAX_SIZE",
    "PrefilterLevel",
    "Prefiltered",
    "check_levels",
    "cube_directions",
    "level_paths",
    "output_paths",
    "prefilter_cube",
    "prefilter_latlong",
    "write_prefiltered",
    "BRIGHT_PIXELS",
    "FAR_PIXELS",
    "GRID_PER_ALPHA",
    "MAX_SOURCE_PIXEL",
    "NEAR_ALPHAS",
    "PIXELS_PER_ALPHA",
    "Source",
    "_pick_level",
    "grid_rows",
    "latlong_pyramid",
    "prefilter_directions",
    "prefilter_latlong_rows",
    "prefilter_reference",
]
