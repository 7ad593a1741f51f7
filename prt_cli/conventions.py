"""The conventions prt writes into its files, and every numeric limit, one of each.

The conventions themselves are stated in ``docs/conventions.md`` (cited from the code as
"conventions §N"); this module holds what the code needs of them at run time: the wording
recorded in each lighting and transport file, and the limits that several modules check.
It imports nothing heavy, so the command line can read the limits without loading numpy.
"""

from __future__ import annotations

#: The world frame (docs/conventions.md §1).
FRAME = "right-handed, +y up, front +z"
#: The SH basis (docs/conventions.md §2).
SH_BASIS = "real orthonormal SH, Condon-Shortley phase, i=l(l+1)+m"
#: What a lighting file's ``convention`` field says (§2, §5).
LIGHTING_CONVENTION = (f"{SH_BASIS}; {FRAME}; coeffs[i] = integral over the sphere of "
                       "L * Y_i (radiance), per RGB channel")
#: What a transport file's ``convention`` field says (§5).
TRANSPORT_CONVENTION = (f"{SH_BASIS}; {FRAME}; exit radiance = albedo * sum_i "
                        "coeffs[i] * transport[v, i]")

#: Largest SH band count prt accepts: 32 bands = 1,024 coefficients, beyond the 26² of the
#: classic reconstruction figure (Ramamoorthi's, shown in the GAMES202 lectures). The basis,
#: the rotations and the projections stay exact to rounding there (docs/accuracy.md); the
#: glossy bake, whose per-vertex matrices grow as n⁴, has its own lower limit.
MAX_BANDS = 32
#: The band count of every command and API function that makes SH (prt project, prt bake,
#: prt sky --lighting, prt.mk, project_file, bake), chosen on measured accuracy, bake time and
#: file size (docs/accuracy.md, "One default band count"; docs/make_bands_table.py): one count,
#: so that a default lighting and a default transport are used together at all their bands.
DEFAULT_BANDS = 6
#: Largest finite float32, ``numpy.finfo(numpy.float32).max``: every file prt writes stores
#: float32, so values beyond it are refused rather than written as Inf.
FLOAT32_MAX = 3.4028234663852886e38
#: Largest |vertex coordinate|. Embree traces in float32 and a hit distance is a ratio whose
#: numerator is a triple product of coordinate differences (∝ x³): it overflows float32 from
#: x ≈ 7e12 on (measured on a scaled icosphere: exact to 4e-7 up to 1e13, Inf from 1e14).
#: 1e12 leaves room for differences of a few times the largest coordinate.
MAX_COORDINATE = 1e12
#: Radiance (and exit radiance) must stay this far below FLOAT32_MAX, so that interpolating,
#: averaging samples and ×2^EV tone mapping of finite values cannot overflow to Inf.
MAX_RADIANCE = 1e30
#: |exposure| limit in photographic stops: 2⁶⁴ ≈ 1.8e19 already maps any real radiance to
#: black or white; beyond it 2**EV leaves float32 (2⁻¹⁴⁹ … 2¹²⁸).
MAX_EXPOSURE = 64.0
#: Largest |camera coordinate|: a hit distance's numerator is a triple product of differences
#: between the ray origin and the vertices (see MAX_COORDINATE), so it leaves float32 from
#: FLOAT32_MAX^(1/3) ≈ 7e12 on. (Framing a mesh at MAX_COORDINATE puts the camera at ~3e12.)
MAX_CAMERA_COORDINATE = FLOAT32_MAX ** (1.0 / 3.0)
#: Widest lat-long map prt writes (a sky, a preview): 16384x8192 float32 RGB is 1.6 GB, and
#: no SH band count prt stores (≤ 32) has detail a small fraction of that width would miss.
MAX_MAP_WIDTH = 16384
#: Most worker threads a user may ask for: far above any machine prt runs on (a thread per
#: core is the useful maximum), low enough that a typo (10⁶) is refused instead of trying.
MAX_THREADS = 1024
#: The longest wait for a Dask scheduler that may be asked for (``--scheduler-timeout``), a
#: day: Dask turns it into a platform time_t deadline, which an infinite or astronomical
#: timeout overflows.
MAX_SCHEDULER_TIMEOUT = 86400.0
#: Most local Dask worker processes (``--workers``): each is a Python process with its own
#: copy of the mesh and its BVH, so far more processes than cores only cost memory.
MAX_LOCAL_WORKERS = 256
#: Seeds feed numpy's SeedSequence (non-negative) and are stored as an int64 in the files.
MAX_SEED = 2**63 - 1
