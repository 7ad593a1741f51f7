"""glTF 2.0 binary (``.glb``): a mesh with its transport and baked colours, lights and the
image-based light — checked with Khronos glTF-Validator and Blender's importer.

What a prt GLB holds (each part only when it is given):

- **the mesh**: ``POSITION``, ``NORMAL`` (VEC3 float), ``indices`` (the file's vertices in
  file order, conventions §9; glTF's frame is prt's: right-handed, +y up, front +z); a mesh
  with an albedo texture (its material's, or the one its bake was given) also gets
  ``TEXCOORD_0`` and the texture as its material's ``baseColorTexture`` (an sRGB PNG). glTF
  holds one UV per vertex, so its vertices are then split where their corners' UVs differ
  (each distinct pair once), and ``_PRT_VERTEX`` (VEC4 float: component 0, exact below 2²⁴)
  gives each glTF vertex's row in the mesh file and the transport;
- **the transport** as custom vertex attributes, VEC4 float, coefficient 4k + j in component
  j of attribute k (the last one zero-padded): ``_PRT_T0 … _PRT_T{⌈n²/4⌉−1}`` for a
  ``diffuse`` transport, ``_PRT_TR*``, ``_PRT_TG*``, ``_PRT_TB*`` for ``diffuse-rgb`` (one set
  per channel); ``mesh.extras.prt.transport`` names them and states the convention
  (conventions §5: exit radiance = albedo · Σ_i coeffs[i] · T[v, i]). Of a ``glossy`` or
  ``glossy-cpca`` transport the GLB holds the diffuse part (``transport``, the same
  attributes; ``extras.prt.transport.holds`` says so): its glossy part — each vertex's
  transfer matrix, seen through a view-dependent lobe — has no place in glTF that a viewer
  would read (it would take 31 more VEC4 attributes at 6 bands, twice what a GPU reads);
- **baked colours**: the exit radiance for one lighting and rotation, exactly, in
  ``_PRT_RADIANCE`` (VEC4 float, alpha 1), and as ``COLOR_0`` (VEC3 float, linear, ×2^exposure and
  clipped to [0, 1]: glTF requires COLOR_0 in [0, 1]) on an unlit material
  (``KHR_materials_unlit``: what is shown is COLOR_0 itself; with a texture, the light
  without the albedo in COLOR_0, times the base-colour texture, as ``prt render`` shades a
  textured mesh per pixel);
- **lights** split off the map (conventions §7) as ``KHR_lights_punctual`` directional lights,
  one node each whose −z axis points along the light's travel (−d); ``color`` × ``intensity``
  is the light's irradiance at normal incidence, E = L·π sin²α, per channel;
- **the lighting**: its SH in prt's convention in ``scene.extras.prt.lighting`` (every band),
  and, when prefiltered specular cube faces are given, ``EXT_lights_image_based`` with
  ``irradianceCoefficients`` = Â·mirror_x(c) (9 × 3: the irradiance SH in the OpenGL cube
  frame, prt's world with x negated, as Babylon's loader reads it) and ``specularImages``
  (RGBD PNGs, mip k of N at roughness k/(N−1), the faces in the OpenGL order +x −x +y −y +z −z,
  which are prt's face-folder images posx … negz, conventions §3). The extension's schema
  requires the specular images, so without them it is left out (and the export says so);
  ``intensity`` is written as 1 (Babylon multiplies by it unguarded).

Extensions are listed in ``extensionsUsed`` only: a viewer that knows none of them still shows
the mesh.
"""

from __future__ import annotations

import io
import json
import math
import struct

import numpy as np

from .. import __version__
from ..atomic import atomic_path
from ..errors import FormatError, InputError
from ._text import plain
from .exporter import Exporter, Holds
from .sh9 import irradiance, mirror_x, three_bands

GLB_MAGIC = b"glTF"
_JSON, _BIN = 0x4E4F534A, 0x004E4942
_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
#: The attribute prefix of the transport (glTF: application-specific semantics start with _).
TRANSPORT_PREFIX = "_PRT_T"
#: Babylon's RGBD: rgb·D gamma-encoded with 2.2, D = floor(max(255 / max(rgb), 1)) / 255.
RGBD_MAX_RANGE = 255.0
RGBD_GAMMA = 2.2


# --------------------------------------------------------------------------- conversions

def lighting_to_gltf_irradiance(coeffs) -> np.ndarray:
    """prt lighting (9, 3) → ``EXT_lights_image_based.irradianceCoefficients`` (9, 3): the
    irradiance SH Â·c in the OpenGL cube frame (x negated)."""
    return irradiance(mirror_x(three_bands(coeffs)))


def gltf_irradiance_to_lighting(irr) -> np.ndarray:
    """The inverse of :func:`lighting_to_gltf_irradiance`."""
    from .. import sh

    a = sh.per_coeff(sh.clamped_cosine_factors(3))
    return mirror_x(three_bands(irr) / a[:, None])


def transport_attributes(transport: np.ndarray) -> dict:
    """The custom attributes of a transport (V, n²) or (V, n², 3): {name: (V, 4) float32},
    coefficient 4k + j in component j of attribute k (zero-padded)."""
    t = np.asarray(transport, dtype=np.float32)
    channels = [("", t)] if t.ndim == 2 else [(ch, t[:, :, c]) for c, ch in enumerate("RGB")]
    out = {}
    for ch, a in channels:
        v, n = a.shape
        k = -(-n // 4)
        padded = np.zeros((v, 4 * k), dtype=np.float32)
        padded[:, :n] = a
        for j in range(k):
            out[f"{TRANSPORT_PREFIX}{ch}{j}"] = np.ascontiguousarray(padded[:, 4 * j:4 * j + 4])
    return out


def attributes_to_transport(attributes: dict, n_coeffs: int, per_channel: bool) -> np.ndarray:
    """The inverse of :func:`transport_attributes`: (V, n²) or (V, n², 3) float32."""
    def one(ch):
        k = -(-n_coeffs // 4)
        cols = [np.asarray(attributes[f"{TRANSPORT_PREFIX}{ch}{j}"]) for j in range(k)]
        return np.concatenate(cols, axis=1)[:, :n_coeffs]
    if not per_channel:
        return one("")
    return np.stack([one(ch) for ch in "RGB"], axis=2)


def light_node_rotation(direction) -> list:
    """Quaternion (x, y, z, w) turning a node's +z axis onto the unit ``direction`` d (so its
    −z axis, along which a KHR_lights_punctual directional light shines, is −d)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return [1.0, 0.0, 0.0, 0.0]              # half a turn about x
    axis = np.cross(z, d)
    s = math.sqrt(2.0 * (1.0 + c))
    q = [axis[0] / s, axis[1] / s, axis[2] / s, s / 2.0]
    n = math.sqrt(sum(v * v for v in q))
    return [float(v / n) for v in q]


def encode_rgbd(pixels: np.ndarray) -> np.ndarray:
    """Linear radiance (H, W, 3) → Babylon RGBD (H, W, 4) uint8: D = ⌊max(255/max(rgb), 1)⌋/255
    in alpha, (rgb·D)^(1/2.2) in colour (values above 255 clip: RGBD's range)."""
    p = np.maximum(np.asarray(pixels, dtype=np.float64), 0.0)
    m = np.maximum(p.max(axis=-1, keepdims=True), 1e-7)
    d = np.clip(np.floor(np.maximum(RGBD_MAX_RANGE / m, 1.0)) / 255.0, 0.0, 1.0)
    rgb = np.clip(p * d, 0.0, 1.0) ** (1.0 / RGBD_GAMMA)
    out = np.concatenate([rgb, d], axis=-1)
    return np.round(out * 255.0).astype(np.uint8)


def decode_rgbd(rgbd: np.ndarray) -> np.ndarray:
    """Babylon's ``fromRGBD``: (H, W, 4) uint8 → linear (H, W, 3) float32 (rgb^2.2 / D)."""
    v = np.asarray(rgbd, dtype=np.float64) / 255.0
    d = np.maximum(v[..., 3:4], 1.0 / 255.0)
    return (v[..., :3] ** RGBD_GAMMA / d).astype(np.float32)


def _png(rgba: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba), "RGBA").save(buf, format="PNG")
    return buf.getvalue()


# --------------------------------------------------------------------------- the writer

class _Builder:
    """The JSON document and its one binary buffer, grown part by part (4-byte aligned)."""

    def __init__(self):
        self.doc = {"asset": {"version": "2.0", "generator": f"prt {__version__}"},
                    "buffers": [], "bufferViews": [], "accessors": []}
        self.chunks: list = []
        self.length = 0
        self.used: list = []

    def view(self, data: bytes, target: int | None = None) -> int:
        pad = (-self.length) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.length += pad
        bv = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if target is not None:
            bv["target"] = target
        self.chunks.append(data)
        self.length += len(data)
        self.doc["bufferViews"].append(bv)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str, *, target=_ARRAY_BUFFER,
                 bounds: bool = False) -> int:
        a = np.ascontiguousarray(array)
        comp = _UINT if a.dtype == np.uint32 else _FLOAT
        acc = {"bufferView": self.view(a.tobytes(), target), "componentType": comp,
               "count": int(a.shape[0]), "type": kind}
        if bounds:
            flat = a.reshape(a.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def extension(self, name: str) -> None:
        if name not in self.used:
            self.used.append(name)

    def glb(self) -> bytes:
        binary = b"".join(self.chunks)
        binary += b"\0" * ((-len(binary)) % 4)
        doc = dict(self.doc)
        if binary:
            doc["buffers"] = [{"byteLength": len(binary)}]
        for key in ("buffers", "bufferViews", "accessors"):
            if not doc.get(key):                        # glTF: arrays, if present, not empty
                doc.pop(key, None)
        if self.used:
            doc["extensionsUsed"] = list(self.used)
        text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
        text += b" " * ((-len(text)) % 4)
        total = 12 + 8 + len(text) + (8 + len(binary) if binary else 0)
        out = [GLB_MAGIC, struct.pack("<II", 2, total), struct.pack("<II", len(text), _JSON),
               text]
        if binary:
            out += [struct.pack("<II", len(binary), _BIN), binary]
        return b"".join(out)


def display_colors(colors, exposure: float = 0.0) -> tuple[np.ndarray, int]:
    """``COLOR_0`` of exit radiance (V, 3): ×2^exposure, clipped to [0, 1] (float32), and how
    many vertices were clipped."""
    c = np.asarray(colors, dtype=np.float64) * 2.0 ** float(exposure)
    clipped = int(np.count_nonzero((c > 1.0).any(axis=1)))
    return np.clip(c, 0.0, 1.0).astype(np.float32), clipped


def build_glb(*, mesh=None, transport=None, colors=None, lighting=None, specular=None,
              lights=None, exposure: float = 0.0, extras: dict | None = None,
              display=None) -> bytes:
    """The bytes of a prt GLB (see the module docstring). Every argument is optional.

    mesh : :class:`~prt_cli.meshio.Mesh` (vertices, faces, normals; with a ``texture`` and
    UVs, also ``TEXCOORD_0`` and the base-colour texture). transport :
    :class:`~prt_cli.formats.Transport` of that mesh (a diffuse kind). colors : (V, 3) linear
    exit radiance (``_PRT_RADIANCE``; ``COLOR_0`` after ``exposure`` stops, clipped).
    display : (V, 3) what ``COLOR_0`` shows instead of ``colors`` (a textured mesh: the light
    without the albedo, which the texture multiplies in). lighting :
    :class:`~prt_cli.formats.Lighting` (its SH go to the extras; with ``specular``, to
    ``EXT_lights_image_based``). specular : the prefiltered cube, a list of mips, each six
    (s, s, 3) float faces in prt's face order. lights : :class:`~prt_cli.lights.Lights`
    written as ``KHR_lights_punctual`` (default: the lighting's). extras : more of
    ``scene.extras.prt``.
    """
    b = _Builder()
    nodes, scene_nodes = [], []
    prt_extras = dict(extras or {})
    if mesh is not None:
        nodes.append({"name": "prt mesh", "mesh": 0})
        scene_nodes.append(len(nodes) - 1)
        b.doc["meshes"] = [_mesh(b, mesh, transport, colors, exposure, display)]
        texture = _base_colour_texture(b, mesh)
        material = None
        if colors is not None:
            b.extension("KHR_materials_unlit")
            material = {"name": "prt baked exit radiance (COLOR_0, unlit)",
                        "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1],
                                                 "metallicFactor": 0.0},
                        "extensions": {"KHR_materials_unlit": {}}}
        elif texture is not None:
            material = {"name": "prt albedo texture",
                        "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 1.0}}
        if material is not None:
            if texture is not None:
                material["name"] += " × base-colour texture"
                material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": texture}
            b.doc["materials"] = [material]
            b.doc["meshes"][0]["primitives"][0]["material"] = 0
    if lights is None and lighting is not None:
        lights = lighting.lights
    if lights is not None and len(lights):
        b.extension("KHR_lights_punctual")
        punctual = []
        e = lights.irradiance
        for k in range(len(lights)):
            peak = float(e[k].max())
            color = [float(v / peak) for v in e[k]] if peak > 0 else [1.0, 1.0, 1.0]
            punctual.append({"type": "directional", "name": f"prt light {k + 1}",
                             "color": color, "intensity": peak})
            nodes.append({"name": f"prt light {k + 1}",
                          "rotation": light_node_rotation(lights.direction[k]),
                          "extensions": {"KHR_lights_punctual": {"light": k}}})
            scene_nodes.append(len(nodes) - 1)
        b.doc.setdefault("extensions", {})["KHR_lights_punctual"] = {"lights": punctual}
    scene = {"name": "prt"}
    if scene_nodes:
        scene["nodes"] = scene_nodes
    if lighting is not None:
        prt_extras["lighting"] = _lighting_extras(lighting)
        if specular is not None:
            b.extension("EXT_lights_image_based")
            b.doc.setdefault("extensions", {})["EXT_lights_image_based"] = {
                "lights": [_image_based_light(b, lighting, specular)]}
            scene["extensions"] = {"EXT_lights_image_based": {"light": 0}}
    if prt_extras:
        scene["extras"] = {"prt": prt_extras}
    if nodes:
        b.doc["nodes"] = nodes
    b.doc["scenes"] = [scene]
    b.doc["scene"] = 0
    return b.glb()


def write_glb(path, **parts) -> None:
    """Write :func:`build_glb` ``(**parts)`` to ``path`` atomically."""
    data = build_glb(**parts)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def textured(mesh) -> bool:
    """Whether a GLB of ``mesh`` carries its texture: it has one, and UVs at every corner."""
    return (getattr(mesh, "texture", None) is not None
            and getattr(mesh, "corner_uv", None) is not None)


def _base_colour_texture(b: _Builder, mesh) -> int | None:
    """The mesh's albedo texture as the GLB's texture 0 (an sRGB 8-bit PNG, as glTF's base
    colour is), or None without one."""
    if not textured(mesh):
        return None
    from ..imageio import linear_to_srgb

    t = np.clip(np.asarray(mesh.texture, dtype=np.float32)[:, :, :3], 0.0, 1.0)
    rgba = np.full(t.shape[:2] + (4,), 255, dtype=np.uint8)
    rgba[:, :, :3] = np.rint(linear_to_srgb(t) * 255.0).astype(np.uint8)
    b.doc.setdefault("images", []).append({"bufferView": b.view(_png(rgba)),
                                           "mimeType": "image/png", "name": "albedo"})
    b.doc.setdefault("samplers", []).append({"wrapS": 10497, "wrapT": 10497})   # REPEAT
    b.doc.setdefault("textures", []).append({"source": len(b.doc["images"]) - 1,
                                             "sampler": len(b.doc["samplers"]) - 1})
    return len(b.doc["textures"]) - 1


def _mesh(b: _Builder, mesh, transport, colors, exposure: float, display=None) -> dict:
    from ..conventions import TRANSPORT_CONVENTION

    faces = np.asarray(mesh.faces, dtype=np.int64)
    rows = None                                  # each glTF vertex's row in the mesh file
    if textured(mesh):
        from ..texture import split_uv_seams

        rows, uv, faces = split_uv_seams(faces, mesh.corner_uv)
        rows = rows.astype(np.int64)

    def per_vertex(a):
        a = np.asarray(a)
        return a if rows is None else a[rows]

    pos = per_vertex(np.asarray(mesh.vertices, dtype=np.float32))
    nrm = np.asarray(mesh.normals, dtype=np.float64)
    nrm = per_vertex((nrm / np.linalg.norm(nrm, axis=1, keepdims=True)).astype(np.float32))
    attrs = {"POSITION": b.accessor(pos, "VEC3", bounds=True),
             "NORMAL": b.accessor(nrm, "VEC3")}
    if rows is not None:
        # glTF's UV origin is the image's top-left corner, OBJ's (and prt's) its bottom-left
        attrs["TEXCOORD_0"] = b.accessor(np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
                                         .astype(np.float32), "VEC2")
        # VEC4 like every custom attribute here (Blender's importer fails on custom
        # attributes of different widths in one primitive): the row in component 0
        vertex = np.zeros((len(rows), 4), dtype=np.float32)
        vertex[:, 0] = rows
        attrs["_PRT_VERTEX"] = b.accessor(vertex, "VEC4")
    if colors is not None:
        shown = colors if display is None else display
        attrs["COLOR_0"] = b.accessor(per_vertex(display_colors(shown, exposure)[0]), "VEC3")
        # VEC4 (alpha 1) like the transport: Blender 5.0's importer fails on custom attributes
        # of different widths in one primitive (docs/interop.md)
        rad = np.ones((len(colors), 4), dtype=np.float32)
        rad[:, :3] = colors
        attrs["_PRT_RADIANCE"] = b.accessor(per_vertex(rad), "VEC4")
    meta = {}
    if rows is not None:
        meta["vertices"] = {"_PRT_VERTEX": "component 0: the row of each glTF vertex in the "
                                           "mesh file (and in its transport): vertices are "
                                           "split where their UVs differ, as glTF needs",
                            "count": int(mesh.vertices.shape[0])}
    if transport is not None:
        names = {}
        for name, a in transport_attributes(transport.transport).items():
            attrs[name] = b.accessor(per_vertex(a), "VEC4")
            names.setdefault(name[len(TRANSPORT_PREFIX):].rstrip("0123456789") or "all",
                             []).append(name)
        meta["transport"] = {
            "kind": transport.kind, "bands": transport.bands,
            **({"holds": GLOSSY_HOLDS} if transport.kind in GLOSSY_KINDS else {}),
            "attributes": names,
            "packing": "coefficient 4k+j in component j of attribute k (zero-padded)",
            "convention": TRANSPORT_CONVENTION,
            "fingerprint": transport.fingerprint,
            **{k: plain(transport.meta[k]) for k in ("mode", "samples", "bounces", "seed")
               if k in transport.meta}}
    if colors is not None:
        meta["colors"] = {"_PRT_RADIANCE": "linear exit radiance, albedo * sum_i coeffs[i] * "
                                           "T[v, i] (conventions 5)",
                          "COLOR_0": ("_PRT_RADIANCE * 2^exposure, clipped to [0, 1]"
                                      if display is None else
                                      "the light without the albedo * 2^exposure, clipped to "
                                      "[0, 1]: the base-colour texture multiplies it"),
                          "exposure": float(exposure)}
    idx = np.asarray(faces, dtype=np.uint32).reshape(-1)
    prim = {"attributes": attrs, "mode": 4,
            "indices": b.accessor(idx, "SCALAR", target=_ELEMENT_ARRAY_BUFFER)}
    out = {"name": "prt mesh", "primitives": [prim]}
    if meta:
        out["extras"] = {"prt": meta}
    return out


def _lighting_extras(lighting) -> dict:
    from ..conventions import LIGHTING_CONVENTION

    out = {"bands": lighting.bands, "convention": LIGHTING_CONVENTION,
           "coeffs": [[float(v) for v in row] for row in lighting.coeffs]}
    for key in ("source", "layout", "window", "rotation"):
        if key in lighting.meta:
            out[key] = plain(lighting.meta[key])
    return out


def _image_based_light(b: _Builder, lighting, specular) -> dict:
    images = b.doc.setdefault("images", [])
    mips = []
    for level, faces in enumerate(specular):
        row = []
        for face in faces:
            images.append({"bufferView": b.view(_png(encode_rgbd(face))),
                           "mimeType": "image/png", "name": f"specular mip {level} face {len(row)}"})
            row.append(len(images) - 1)
        mips.append(row)
    irr = lighting_to_gltf_irradiance(lighting.coeffs[:9])
    return {"name": "prt environment", "intensity": 1.0, "rotation": [0.0, 0.0, 0.0, 1.0],
            "irradianceCoefficients": [[float(v) for v in row] for row in irr],
            "specularImageSize": int(specular[0][0].shape[0]), "specularImages": mips}



# --------------------------------------------------------------------------- reading

def read_glb(path) -> tuple[dict, bytes]:
    """The JSON document and the binary chunk of a GLB. InputError for a missing file,
    FormatError for anything that is not a GLB version 2."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise InputError("no such file", path) from None
    except OSError as exc:
        raise FormatError("cannot be read ({why})", path, why=exc.strerror or exc) from None
    if len(data) < 20 or data[:4] != GLB_MAGIC:
        raise FormatError("not a GLB file (no 'glTF' header)", path)
    version, total = struct.unpack_from("<II", data, 4)
    if version != 2 or total > len(data):
        raise FormatError("not a complete glTF 2.0 binary (version {v}, {n} of {t} bytes)",
                          path, v=version, n=len(data), t=total)
    pos, doc, binary = 12, None, b""
    while pos + 8 <= total:
        n, kind = struct.unpack_from("<II", data, pos)
        chunk = data[pos + 8:pos + 8 + n]
        if kind == _JSON and doc is None:
            try:
                doc = json.loads(chunk.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
                raise FormatError("its JSON chunk is not valid JSON", path) from None
        elif kind == _BIN and not binary:
            binary = chunk
        pos += 8 + n
    if not isinstance(doc, dict):
        raise FormatError("has no JSON chunk", path)
    return doc, binary


def accessor_array(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """The data of accessor ``index`` (non-interleaved float or uint32, as prt writes)."""
    acc = doc["accessors"][index]
    bv = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    dtype = {_FLOAT: np.float32, _UINT: np.uint32}[acc["componentType"]]
    start = bv.get("byteOffset", 0) + acc.get("byteOffset", 0)
    a = np.frombuffer(binary, dtype=dtype, count=acc["count"] * width, offset=start)
    return a.reshape(acc["count"], width) if width > 1 else a


# --------------------------------------------------------------------------- the exporters

#: GPUs (and WebGL) take 16 vertex attributes; more transport attributes than that are
#: valid glTF but more than a shader can read at once.
MAX_GPU_ATTRIBUTES = 16


#: The glossy kinds (conventions §8): the GLB holds their diffuse part.
GLOSSY_KINDS = ("glossy", "glossy-cpca")
#: What ``extras.prt.transport.holds`` says of them.
GLOSSY_HOLDS = ("the diffuse part only: the glossy part (each vertex's transfer matrix, a "
                "view-dependent lobe) is not stored; prt render and prt view show it")


def _lighting_notes(lighting, specular) -> list:
    notes = []
    if len(lighting.lights) and specular is not None:
        notes.append(f"the specular cube is prefiltered from the map as given: if it still holds "
                     f"the {len(lighting.lights)} light(s) split off the lighting, a viewer that "
                     "also shines the KHR_lights_punctual lights counts them twice in its "
                     "specular (the SH hold the map without them)")
    if lighting.bands > 3 and specular is not None:
        notes.append(f"EXT_lights_image_based holds 3 bands: its irradiance uses the first 9 of "
                     f"{lighting.bands ** 2} coefficients (all of them are in "
                     "scene.extras.prt.lighting)")
    return notes


def _write_lighting(path, *, lighting, specular=None):
    write_glb(path, lighting=lighting, specular=specular)


def _notes_lighting(*, lighting, specular=None):
    if specular is None:
        from ..errors import ParameterError

        raise ParameterError("a glTF environment needs the map's prefiltered specular cube "
                             "(EXT_lights_image_based requires specularImages): pass {env}")
    return _lighting_notes(lighting, specular)


def _write_mesh(path, *, mesh, transport, lighting=None, colors=None, specular=None,
                exposure=0.0, display=None):
    write_glb(path, mesh=mesh, transport=transport, lighting=lighting, colors=colors,
              specular=specular, exposure=exposure, display=display)


def _notes_mesh(*, mesh, transport, lighting=None, colors=None, specular=None, exposure=0.0,
                display=None):
    notes = []
    if transport.kind in GLOSSY_KINDS:
        notes.append(f"a {transport.kind} transport: the GLB holds its diffuse part (the "
                     "_PRT_T attributes" + (", COLOR_0 baked from it with the lights' diffuse "
                                            "light" if colors is not None else "")
                     + "); its glossy part, view-dependent, is not in glTF (prt render and "
                     "prt view show it)")
    if lighting is not None:
        if specular is None:
            notes.append("EXT_lights_image_based not written: its schema requires the "
                         "prefiltered specular cube of the map (pass --env MAP); the lighting's "
                         "SH are in scene.extras.prt.lighting")
        notes += _lighting_notes(lighting, specular)
    n_attr = len(transport_attributes(transport.transport[:1]))
    if n_attr > MAX_GPU_ATTRIBUTES - 3:
        notes.append(f"the transport takes {n_attr} VEC4 attributes; GPUs and WebGL read 16 "
                     "vertex attributes at most, so a real-time shader can use only part of "
                     "them (bake fewer bands for one)")
    if colors is not None:
        shown = colors if display is None else display
        _, clipped = display_colors(shown, exposure)
        if clipped:
            peak = float(np.max(shown)) * 2.0 ** exposure
            notes.append(f"COLOR_0 is clipped to [0, 1] at {clipped} of {len(colors)} vertices "
                         f"(brightest {peak:.4g}); _PRT_RADIANCE keeps the exact values "
                         "(lower --exposure to fit them)")
    return notes


def _summary_mesh(*, mesh, transport, lighting=None, colors=None, specular=None, exposure=0.0,
                  display=None):
    parts = [f"{mesh.n_vertices} vertices, {transport.bands}-band {transport.kind} transport"
             + (" (its diffuse part)" if transport.kind in GLOSSY_KINDS else "")]
    if textured(mesh):
        parts.append("UVs and the base-colour texture")
    if colors is not None:
        parts.append("COLOR_0")
    if lighting is not None and len(lighting.lights):
        parts.append(f"{len(lighting.lights)} KHR_lights_punctual light(s)")
    if specular is not None:
        parts.append(f"EXT_lights_image_based ({len(specular)} mips)")
    return "glTF binary: " + ", ".join(parts)


def _exporters():
    lighting = Exporter("gltf", "lighting", (".glb",), _write_lighting,
                        Holds(lights=True, metadata=True), label="glTF binary",
                        writes="a glTF binary (.glb)", notes=_notes_lighting,
                        options=("specular",),
                        summary=lambda *, lighting, specular=None:
                        f"glTF binary: EXT_lights_image_based ({len(specular)} mips)"
                        + (f", {len(lighting.lights)} KHR_lights_punctual light(s)"
                           if len(lighting.lights) else ""))
    mesh = Exporter("gltf", "mesh+transport", (".glb",), _write_mesh,
                    Holds(lights=True, kinds=("diffuse", "diffuse-rgb") + GLOSSY_KINDS,
                          per_channel=True, metadata=True),
                    label="glTF binary", writes="a glTF binary (.glb)", notes=_notes_mesh,
                    summary=_summary_mesh, optional=("lighting",),
                    options=("colors", "specular", "exposure", "display"))
    return lighting, mesh
