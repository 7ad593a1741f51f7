"""Per-vertex diffuse transport in SH: unshadowed, shadowed and interreflected (Sloan et al. [1]).

Definitions (CONVENTIONS §5). With lighting coefficients l_i = ∫ L(ω) Y_i(ω) dω, the exit
radiance of vertex v is L_o(v) = ρ(v) Σ_i l_i T_i(v), ρ the albedo. The transport vector is

    direct:   T⁰_i(v) = (1/π) ∫ Y_i(ω) V_v(ω) max(0, n_v·ω) dω          (V = 1: unshadowed)

The package: :mod:`.diffuse` (the closed form, the Monte Carlo estimators, the SH rotation of
local projections into the world), :mod:`.interreflect` (the gather matrix and the bounces),
:mod:`.local` (:func:`bake` on this machine's threads).

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
"""

from .diffuse import bake_unshadowed, rotate_to_world, zonal_cosine
from .local import (CHUNK_RAYS, EPSILON_REL, MAX_SAMPLES, MAX_SEED, MODES, SAMPLERS, BakeResult,
                    bake, trace_direct)

__all__ = ["BakeResult", "CHUNK_RAYS", "EPSILON_REL", "MAX_SAMPLES", "MAX_SEED", "MODES",
           "SAMPLERS", "bake", "bake_unshadowed", "rotate_to_world", "trace_direct",
           "zonal_cosine"]
