"""The files prt reads and writes besides images and meshes: the versioned ``.npz`` sidecars
(conventions §5, §7), their text exports, and the one registry every writer goes through.

Lighting file (``format = "prt-lighting"``, :mod:`.lighting`)
    ``coeffs`` (n², 3) float32: l_i = ∫ L(ω) Y_i(ω) dω per colour channel; ``lights_direction``
    (K, 3), ``lights_radiance`` (K, 3), ``lights_solid_angle`` (K,) float32, the K ≥ 0 lights
    split off the map (:class:`~prt_cli.lights.Lights`); ``bands``, ``convention``, provenance.

Transport file (``format = "prt-transport"``, :mod:`.transport`)
    ``kind`` (:data:`KINDS`: ``diffuse`` (V, n²), ``diffuse-rgb`` (V, n², 3), ``glossy`` and
    ``glossy-cpca`` (conventions §8)) and the arrays the kind names, ``transport`` first (dimensionless: the exit radiance at vertex v is
    ``albedo(v) · Σ_i coeffs[i] · transport[v, i]``); ``bands``, ``mode``, ``samples``,
    ``bounces``, ``seed``, ``n_vertices``, ``n_faces``, the mesh ``fingerprint``, ``convention``, …

Both are plain ``numpy.load(path, allow_pickle=False)`` data with every metadata value its own
0-d array (:mod:`.npz`). Version 2 is written; versions 1 and 2 are read (a version-1 lighting
has no lights, a version-1 transport's kind follows from its shape); newer, foreign, damaged or
mistyped files are refused with one line naming the file and the field.

Exports (converted here only, by explicit tested functions — conventions §2), all through the
exporter registry (:mod:`.registry`: :func:`~.registry.pick`, :func:`~.registry.check`,
:func:`~.registry.export`, :func:`~.registry.register`, :data:`EXPORTERS`):

- ``npz``: the lighting or transport file itself.
- ``json`` (:mod:`.lighting_json`): ``{"format", "version", "bands", "convention", "coeffs":
  [[r, g, b], …], …}`` in prt's own convention.
- ``games202`` (:mod:`.games202`): the GAMES202 homework-2 ``light.txt`` (in GAMES202's
  OpenGL cube-map frame, prt's world mirrored in x) and ``transport.txt`` (×π, per face corner).
- other tools (docs/interop.md), each conversion in its own module on the 3-band tables of
  :mod:`.sh9`: ``threejs`` (:mod:`.threejs`, LightProbe JSON), ``filament`` (:mod:`.filament`,
  cmgen's ``sh.txt``), ``unity`` (:mod:`.unity`), ``babylon`` (:mod:`.babylon`), ``gltf``
  (:mod:`.gltf`: a ``.glb`` with ``EXT_lights_image_based``, ``KHR_lights_punctual``, a mesh
  with its transport and baked ``COLOR_0``) and ``ply`` (:mod:`.ply`).

``prt info`` describes every one of them (:mod:`.info`).
"""

from __future__ import annotations

from .games202 import (lighting_to_games202, mirror_x_signs, read_games202, read_games202_light,
                       transport_to_games202, write_games202_light, write_games202_transport)
from .info import describe
from .lighting import LIGHTING_FORMAT, Lighting, fold_lights, load_lighting, save_lighting
from .lighting_json import read_lighting_json, write_lighting_json
from .npz import FORMAT_VERSION, OLDEST_VERSION, NpzWriter, read_npz, save_npz
from .transport import (KINDS, TRANSPORT_FORMAT, Member, Transport, TransportKind,
                        TransportStream, diffuse_kind_of, load_transport, save_transport,
                        transport_kind)

__all__ = ["LIGHTING_FORMAT", "TRANSPORT_FORMAT", "FORMAT_VERSION", "OLDEST_VERSION",
           "Lighting", "Transport", "fold_lights", "load_lighting", "save_lighting", "load_transport",
           "save_transport", "TransportStream", "KINDS", "TransportKind", "Member", "transport_kind",
           "diffuse_kind_of", "mesh_fingerprint", "read_npz", "save_npz", "NpzWriter", "describe",
           "mirror_x_signs", "lighting_to_games202", "transport_to_games202",
           "write_games202_light", "read_games202_light", "read_games202",
           "write_games202_transport", "write_lighting_json", "read_lighting_json",
           "EXPORTERS", "Exporter", "ExportReport", "Holds", "export", "pick"]


#: What the exporter registry gives this package, loaded on first use: the registry imports
#: every target's module, which `prt info` (describing a file) does not need.
_REGISTRY_NAMES = ("EXPORTERS", "ExportReport", "Exporter", "Holds", "export", "pick")


def __getattr__(name: str):
    # The fingerprint belongs to the mesh (prt_cli.meshio.mesh); it stays importable from here,
    # but loading the mesh readers only when asked keeps `prt info` quick to start.
    if name == "mesh_fingerprint":
        from ..meshio.mesh import mesh_fingerprint

        return mesh_fingerprint
    if name in _REGISTRY_NAMES:
        from . import registry

        return getattr(registry, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
