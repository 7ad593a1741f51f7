"""Per-vertex diffuse transport in SH: unshadowed, shadowed and interreflected (Sloan et al. [1]).

Definitions (conventions §5). With lighting coefficients l_i = ∫ L(ω) Y_i(ω) dω, the exit
radiance of vertex (or sample point) v is L_o(v) = ρ(v) Σ_i l_i T_i(v), ρ the albedo. The transport vector is

    direct:   T⁰_i(v) = (1/π) ∫ Y_i(ω) V_v(ω) max(0, n_v·ω) dω          (V = 1: unshadowed)

and interreflection adds the light that reaches v after bounces off the mesh.

The package:

- :mod:`.kernel` — the pure chunk kernel every executor runs: :class:`BakeSettings`,
  :func:`plan` → :class:`ChunkSpec`, :func:`bake_chunk` → :class:`ChunkRows`,
  :func:`bounce_rows`, the mode registry, and why the bytes do not depend on the chunking;
- :mod:`.diffuse` — the closed form, the Monte Carlo estimators of T⁰, the SH rotation of
  local projections into the world;
- :mod:`.points` — what the rows are: the sample points (a mesh's vertices, an atlas's
  texels) and the gather basis that reads them back at a ray's hit;
- :mod:`.interreflect` — the gather matrix, front faces, the bounces;
- :mod:`.local` — :func:`bake` and :func:`trace_direct` on this machine's threads.

References
[1] P.-P. Sloan, J. Kautz, J. Snyder, "Precomputed Radiance Transfer for Real-Time Rendering
    in Dynamic, Low-Frequency Lighting Environments", SIGGRAPH 2002.
"""

from ..conventions import MAX_SEED
from .diffuse import bake_unshadowed, rotate_to_world, zonal_cosine
from .interreflect import bounce_rows, first_bounce_input
from .kernel import (AUTO_LIGHT_BANDS, BLOCK_RAYS, CHUNK_RAYS, EPSILON_REL, MAX_BOUNCES,
                     MAX_SAMPLES, MODE_KERNELS, MODES, SAMPLERS, BakeScene, BakeSettings,
                     ChunkRows, ChunkSpec, Mode, bake_chunk, plan, resolve_light_bands)
from .local import BakeResult, bake, run_chunks, run_here, trace_direct
from .points import SamplePoints, VertexGather

__all__ = ["AUTO_LIGHT_BANDS", "BLOCK_RAYS", "BakeResult", "BakeScene", "BakeSettings", "CHUNK_RAYS", "ChunkRows",
           "ChunkSpec", "EPSILON_REL", "MAX_BOUNCES", "MAX_SAMPLES", "MAX_SEED", "MODES",
           "MODE_KERNELS", "Mode", "SAMPLERS", "SamplePoints", "VertexGather", "bake",
           "bake_chunk", "bake_unshadowed", "bounce_rows", "first_bounce_input", "plan",
           "resolve_light_bands", "rotate_to_world", "run_chunks", "run_here", "trace_direct", "zonal_cosine"]
