"""The versioned ``.npz`` sidecar files (CONVENTIONS §5) and the text exports.

Lighting file (``format = "prt-lighting"``)
    ``coeffs`` (n², 3) float32: l_i = ∫ L(ω) Y_i(ω) dω per colour channel (W·sr⁻¹·m⁻² · sr,
    i.e. radiance integrated against a unit-norm basis function); ``bands`` int; provenance.

Transport file (``format = "prt-transport"``)
    ``transport`` (V, n²) or (V, n², 3) float32, dimensionless: exit radiance at vertex v is
    ``albedo(v) · Σ_i coeffs[i] · transport[v, i]``; ``bands``, ``mode``, ``samples``,
    ``bounces``, ``seed``, ``epsilon``, ``n_vertices``, ``n_faces``, ``fingerprint``, ``albedo``, …

Every metadata value is a top-level 0-d (or small 1-d) array, so the files are plain
``numpy.load(path, allow_pickle=False)`` data with no pickled objects; prt itself always loads
with ``allow_pickle=False`` and refuses foreign or newer files with a one-line error.

Exports (converted here only, by explicit tested functions — CONVENTIONS §2):

- ``json``: ``{"format", "version", "bands", "convention", "coeffs": [[r, g, b], …], …}``
  in prt's own convention.
- ``games202``: the GAMES202 homework-2 text files. GAMES202's nori code reads cube faces in the
  plain OpenGL cube-map frame d, which is prt's world mirrored in x (ω = (−d_x, d_y, d_z));
  ``light.txt`` therefore holds the lighting re-expressed in that frame (a per-coefficient sign,
  see :func:`mirror_x_signs`), n² lines of ``r g b``. ``transport.txt`` holds the vertex count,
  then three rows per triangle (one per corner) of n² numbers, **times π**: GAMES202 projects
  V·max(0, n·ω) without the 1/π of the diffuse BRDF. The mesh frame is the same in both, so
  transport needs no mirror.
"""

from __future__ import annotations

from .games202 import (lighting_to_games202, mirror_x_signs, read_games202_light,
                       transport_to_games202, write_games202_light, write_games202_transport)
from .info import describe
from .lighting import LIGHTING_FORMAT, Lighting, load_lighting, save_lighting
from .lighting_json import write_lighting_json
from .npz import FORMAT_VERSION, read_npz, save_npz
from ..meshio.mesh import mesh_fingerprint
from .transport import TRANSPORT_FORMAT, Transport, load_transport, save_transport

__all__ = ["LIGHTING_FORMAT", "TRANSPORT_FORMAT", "FORMAT_VERSION", "Lighting", "Transport",
           "load_lighting", "save_lighting", "load_transport", "save_transport",
           "mesh_fingerprint", "read_npz", "save_npz", "describe", "mirror_x_signs",
           "lighting_to_games202", "transport_to_games202", "write_games202_light",
           "read_games202_light", "write_games202_transport", "write_lighting_json"]
