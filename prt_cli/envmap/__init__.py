"""Environment maps in every layout of conventions §3, and their exact projection onto SH.

One concept per module:

- :mod:`.base`         what every layout provides (:class:`Layout`) and a :class:`Region` of
  pixels with its geometry;
- :mod:`.layouts`      the layout objects by name, aliases, detection from an image's size;
- :mod:`.latlong`, :mod:`.angular`, :mod:`.cube`  each layout in one place: pixel directions,
  exact solid angles, lookup, quadrature and projection;
- :mod:`.grid`         exact patch integrals on square pixel grids (cube faces, angular map);
- :mod:`.basis`        the SH basis laid out for projection;
- :mod:`.load`         :class:`EnvMap`, reading files and face folders, pixel validation;
- :mod:`.projection`   :func:`project_envmap`, l_i = ∫ L(ω) Y_i(ω) dω;
- :mod:`.reconstruct`  SH back to lat-long images, minima over the sphere, the contact sheet;
- :mod:`.pipeline`     :func:`project_file`, the whole of ``prt project`` but the output.

Typical use::

    from prt_cli.envmap import load_envmap, project_envmap
    coeffs = project_envmap(load_envmap("sky.hdr"), 3)     # (9, 3) float64
"""

from .angular import angular_dir, angular_directions, angular_pixel_solid_angles
from .base import Layout, Region
from .basis import sh_rows
from .cube import (FACE_NAMES, FACE_SHORT_NAMES, FACE_TABLE, HCROSS_SLOTS, VCROSS_SLOTS, Face,
                   cube_texel_solid_angles, face_directions)
from .grid import deconvolve
from .latlong import latlong_dir, latlong_directions, latlong_row_solid_angles
from .layouts import (LAYOUT_TITLES, LAYOUT_TYPES, LAYOUTS, canonical_layout, detect_layout,
                      layout_type)
from .load import EnvMap, input_files, load_envmap
from .pipeline import (FLOAT32_MAX, MAX_EXPOSURE, Projection, check_float32_lighting,
                       exposure_scale, project_file)
from .projection import BLAS_THREADS, project_envmap
from .reconstruct import (compare_band_counts, contact_sheet, envmap_to_latlong,
                          reconstruct_latlong, sphere_minimum_latlong)

__all__ = [
    # layouts and their geometry
    "LAYOUTS", "LAYOUT_TITLES", "LAYOUT_TYPES", "Layout", "Region", "layout_type",
    "canonical_layout", "detect_layout", "FACE_NAMES", "FACE_SHORT_NAMES", "FACE_TABLE",
    "VCROSS_SLOTS", "HCROSS_SLOTS", "Face", "latlong_dir", "angular_dir", "latlong_directions",
    "latlong_row_solid_angles", "angular_directions", "angular_pixel_solid_angles",
    "face_directions", "cube_texel_solid_angles",
    # maps
    "EnvMap", "input_files", "load_envmap",
    # projection and back
    "sh_rows", "deconvolve", "BLAS_THREADS", "project_envmap", "reconstruct_latlong",
    "sphere_minimum_latlong", "envmap_to_latlong", "compare_band_counts", "contact_sheet",
    # prt project
    "Projection", "MAX_EXPOSURE", "FLOAT32_MAX", "exposure_scale", "check_float32_lighting",
    "project_file",
]
