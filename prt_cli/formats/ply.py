"""PLY (binary little-endian) with baked vertex colours and the transport: for viewers and
tools that read PLY (MeshLab, CloudCompare, Open3D, trimesh, prt itself).

Per vertex: ``x y z`` and ``nx ny nz`` (float), ``red green blue`` (uchar: the exit radiance
×2^exposure, clipped to [0, 1] and sRGB-encoded — PLY colours are display colours, and prt
decodes 8-bit vertex colours from sRGB, conventions §9), ``radiance_r radiance_g radiance_b``
(float: the exit radiance exactly, linear), and the transport as float properties ``t0 …
t{n²−1}`` (``diffuse``) or ``t0_r t0_g t0_b …`` (``diffuse-rgb``); faces as ``vertex_indices``
(uchar count, int indices). A header comment records the convention. Colours are written only
when a lighting is given; the transport always.
"""

from __future__ import annotations

import numpy as np

from ..atomic import atomic_path
from ..conventions import TRANSPORT_CONVENTION
from ..errors import FormatError, InputError
from .exporter import Exporter, Holds
from .gltf import display_colors

#: ``comment`` line of the files prt writes.
PLY_COMMENT = "prt export"


def _srgb8(linear01: np.ndarray) -> np.ndarray:
    from ..imageio import linear_to_srgb

    return np.round(np.clip(linear_to_srgb(linear01), 0.0, 1.0) * 255.0).astype(np.uint8)


def write_ply(path, mesh, transport=None, colors=None, exposure: float = 0.0) -> None:
    """Write ``mesh`` with its ``transport`` (a :class:`~prt_cli.formats.Transport`, or None)
    and baked ``colors`` (V, 3) linear exit radiance (or None) as binary PLY."""
    v = mesh.n_vertices
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4")]
    columns = [np.asarray(mesh.vertices, np.float32), np.asarray(mesh.normals, np.float32)]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        fields += [("radiance_r", "f4"), ("radiance_g", "f4"), ("radiance_b", "f4")]
        shown, _ = display_colors(colors, exposure)
        columns += [_srgb8(shown), np.asarray(colors, np.float32)]
    if transport is not None:
        t = np.asarray(transport.transport, np.float32)
        if t.ndim == 2:
            fields += [(f"t{i}", "f4") for i in range(t.shape[1])]
            columns.append(t)
        else:
            fields += [(f"t{i}_{ch}", "f4") for i in range(t.shape[1]) for ch in "rgb"]
            columns.append(t.reshape(v, -1))
    vertex = np.empty(v, dtype=[(n, "<" + d if d != "u1" else d) for n, d in fields])
    k = 0
    for col in columns:
        col = col.reshape(v, -1)
        for j in range(col.shape[1]):
            vertex[fields[k][0]] = col[:, j]
            k += 1
    faces = np.asarray(mesh.faces, dtype=np.int64)
    face = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = faces
    ply_type = {"f4": "float", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", f"comment {PLY_COMMENT}"]
    if transport is not None:
        header.append(f"comment transport kind {transport.kind}, {transport.bands} bands: "
                      f"{TRANSPORT_CONVENTION}")
    if colors is not None:
        header.append(f"comment red green blue: sRGB of radiance * 2^{float(exposure):g} "
                      "clipped to [0, 1]; radiance_*: linear exit radiance")
    header.append(f"element vertex {v}")
    header += [f"property {ply_type[d]} {n}" for n, d in fields]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices",
               "end_header"]
    data = ("\n".join(header) + "\n").encode("ascii") + vertex.tobytes() + face.tobytes()
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def read_ply_header(path) -> tuple[list, dict]:
    """The header lines of a PLY and {element: count} (for ``prt info``)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 20)
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except OSError as exc:
        raise FormatError("cannot be read ({why})", path, why=exc.strerror or exc) from None
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise FormatError("not a PLY file (no 'ply' … 'end_header' header)", path)
    lines = head[:end].decode("ascii", "replace").splitlines()
    counts = {}
    for line in lines:
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element":
            if not parts[2].isdigit():
                raise FormatError("element {element} has count {count!r}, not a whole number",
                                  path, element=parts[1], count=parts[2])
            counts[parts[1]] = int(parts[2])
    return lines, counts


# --------------------------------------------------------------------------- the exporter

def _write(path, *, mesh, transport, lighting=None, colors=None, exposure=0.0):
    write_ply(path, mesh, transport, colors, exposure)


def _notes(*, mesh, transport, lighting=None, colors=None, exposure=0.0):
    notes = []
    if lighting is not None and colors is None:
        notes.append("PLY holds no lighting: only the colours baked with it")
    if colors is not None:
        _, clipped = display_colors(colors, exposure)
        if clipped:
            notes.append(f"red/green/blue are clipped at {clipped} of {len(colors)} vertices; "
                         "radiance_r/g/b keep the exact values (lower --exposure to fit them)")
    return notes


def _exporter():
    return Exporter("ply", "mesh+transport", (".ply",), _write,
                    Holds(kinds=("diffuse", "diffuse-rgb"), per_channel=True),
                    label="PLY with vertex colours", writes="a PLY file", notes=_notes,
                    # no "specular": a PLY holds no environment (an --env is refused)
                    optional=("lighting",), options=("colors", "exposure"),
                    summary=lambda *, mesh, transport, colors=None, **_:
                    f"PLY: {mesh.n_vertices} vertices, {transport.bands}-band transport"
                    + (", baked colours" if colors is not None else ""))
