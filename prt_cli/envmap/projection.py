"""Projection of an environment map onto SH: l_i = ∫ L(ω) Y_i(ω) dω, exact per pixel patch.

Projection (conventions §5): l_i = ∫ L(ω) Y_i(ω) dω. Pixel values are radiance samples at the
pixel centres (conventions §9). prt first turns them into pixel averages — a deconvolution that is exact along
φ for the lat-long (per Fourier mode) and accurate to O(h⁴) elsewhere (the 5-point stencil
L − Δ_h L / 24 with zero-flux edges, h = pixel size; it leaves constants unchanged) — and then
integrates the resulting pixel-constant function exactly over each pixel's patch of the sphere:

    l_i = Σ_p L̄_p ∫_{patch p} Y_i(ω) dω.

Hence the weights of Y_00 are the exact per-pixel solid angles (sum 4π to rounding, every layout
and size), a constant map gives exactly √(4π)·value and zeros (white furnace, exact by
construction because the patches tile the sphere), and a band-limited map sampled at the pixel
centres comes back to ~1e-6 relative at the smallest sizes the tests use (a plain
"solid angle × Y at the centre" rule has O(h²) errors, ~1e-4 at 256 rows).

How each layout is integrated: :mod:`.latlong` (separable), :mod:`.grid` (square grids and
their symmetries), :mod:`.angular` (the disc's slivers).

References
[3] R. Ramamoorthi, P. Hanrahan, "An Efficient Representation for Irradiance Environment
    Maps", SIGGRAPH 2001.
"""

from __future__ import annotations

import numpy as np

from .. import sh
from ..parallel import blas_threads
from .load import EnvMap

#: BLAS threads used by the projection (see prt_cli.parallel): one, so that its busy-waiting
#: workers cannot stall the product on a shared machine (104 → 56 ms measured under load).
BLAS_THREADS = 1


def project_envmap(env: EnvMap, n_bands: int, *, rotation: np.ndarray | None = None) -> np.ndarray:
    """SH lighting coefficients of ``env``: l_i = ∫ L(ω) Y_i(ω) dω, (n², 3) float64.

    ``n_bands`` : 1 … :data:`prt_cli.conventions.MAX_BANDS`. ``rotation`` : optional (3, 3) orthogonal
    matrix applied to the lighting (L'(ω) = L(R⁻¹ω), conventions §4), folded into the exact
    frame change so it costs nothing extra. Exact projection of the pixel-constant image (see
    the module docstring); no Python loop over pixels. Reads the map's current pixels: a map
    changed in place (:meth:`~.load.EnvMap.regions`) is projected as it now is.
    """
    nb = sh.check_bands(n_bands)
    with blas_threads(BLAS_THREADS):
        return env.layout_type.project(env, nb, rotation)
