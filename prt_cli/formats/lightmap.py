"""Per-texel transport to files (conventions §11): a GLB, an OBJ or a PLY whose mesh carries
the atlas UVs, its baked lighting as textures, and the transport as float images beside it.

For ``scene.glb`` (likewise ``scene.obj``, ``scene.ply``) prt writes, all together or none
(:class:`~prt_cli.atomic.StagedFiles`):

- the mesh with one vertex per face corner (UVs are per corner: charts have seams), its
  position, normal and UVs: in a GLB the mesh's own UVs (``TEXCOORD_0``, when it has them)
  and the atlas UVs (the next set, ``TEXCOORD_1`` or ``TEXCOORD_0``); an OBJ (``vt``) or a
  PLY (``s t``) holds one set, the atlas's — the mesh's own UVs are not written there.
  glTF's UVs run down the image (t = 1 − v), OBJ's and PLY's up (v), as prt's;
- an 8-bit texture of the **baked colour** (in the GLB; ``scene.lightmap.png`` beside an OBJ
  or a PLY): albedo × exit radiance
  for the lighting given, the split-off lights' direct light included, ×2^exposure, clipped,
  sRGB-encoded, N×N with the gutters filled — in a GLB it is the base colour of an unlit
  material (``KHR_materials_unlit``) through the atlas's UV set, in an OBJ the ``map_Kd`` of
  its ``.mtl`` (its only map); a GLB also keeps the mesh's own albedo texture (an image and
  a texture named in ``material.extras.prt.albedoTexture``), an OBJ or a PLY does not;
- ``scene.lightmap.exr``: the exit radiance of a white surface (float RGB, the lighting's SH
  part, its lights' bounce light and their direct light; no albedo) — what an engine's
  lightmap holds and multiplies by its own albedo;
- ``scene.transport.exr``: the transport itself, one float channel per SH coefficient
  (``T0 … T{n²−1}``; per channel ``R0 G0 B0 R1 …``) at every texel (gutters included), for
  an engine that relights: exit radiance = albedo · Σ_i coeffs[i] · T_i (conventions §5).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..conventions import TRANSPORT_CONVENTION
from ..errors import OutputError
from .exporter import Exporter, Holds

def _texel_kinds() -> tuple:
    """The per-texel kinds these writers take: every kind of the table whose rows are texels
    (a glossy one's diffuse part, as a per-vertex glossy GLB holds it)."""
    from .transport import KINDS

    return tuple(name for name, spec in KINDS.items() if spec.per_texel)


@dataclass
class Lightmap:
    """What a per-texel export writes as images, all (N, N, ·) with row 0 at v = 1.

    color : (N, N, 3) float32 linear, albedo × exit radiance (the baked colour); light :
    (N, N, 3) float32 linear, the exit radiance of a white surface; transport : (N, N, C)
    float32, the transport per texel; names : C channel names; exposure : stops applied to
    ``color`` for the 8-bit texture.
    """

    color: np.ndarray
    light: np.ndarray
    transport: np.ndarray
    names: list
    exposure: float = 0.0


def side_files(path) -> dict:
    """The files written beside ``path``: {"exr", "transport"}, and "png" (an OBJ's or a PLY's
    baked colour; a GLB embeds it) and "mtl" (an OBJ's)."""
    p = Path(path)
    stem = p.with_suffix("")
    out = {"exr": Path(f"{stem}.lightmap.exr"), "transport": Path(f"{stem}.transport.exr")}
    if p.suffix.lower() != ".glb":
        out["png"] = Path(f"{stem}.lightmap.png")
    if p.suffix.lower() == ".obj":
        out["mtl"] = p.with_suffix(".mtl")
    return out


def display8(color: np.ndarray, exposure: float) -> tuple[np.ndarray, int]:
    """(N, N, 3) uint8 sRGB of linear colour ×2^exposure clipped to [0, 1], and how many
    texels were clipped."""
    from ..imageio import linear_to_srgb

    c = np.asarray(color, dtype=np.float64) * 2.0 ** float(exposure)
    clipped = int(np.count_nonzero((c > 1.0).any(axis=-1)))
    return (np.round(np.clip(linear_to_srgb(np.clip(c, 0.0, 1.0)), 0, 1) * 255.0)
            .astype(np.uint8), clipped)


#: The EXR header attribute that says what a per-texel export's image holds (``prt info``
#: reads it back: :data:`LIGHTMAP_CONTENT`, :data:`TRANSPORT_CONTENT`).
CONTENT_ATTRIBUTE = "prt:content"
LIGHTMAP_CONTENT = "lightmap"
TRANSPORT_CONTENT = "texel-transport"


def write_channels_exr(path, pixels: np.ndarray, names, content: str | None = None) -> None:
    """A float EXR of any number of named channels (pixels (H, W, C) float32, row 0 at the
    top) at ``path`` (not atomic: callers stage it); ``content`` goes into its header as
    :data:`CONTENT_ATTRIBUTE`."""
    import OpenImageIO as oiio

    a = np.ascontiguousarray(pixels, dtype=np.float32)
    spec = oiio.ImageSpec(a.shape[1], a.shape[0], a.shape[2], "float")
    spec.channelnames = tuple(str(n) for n in names)
    spec.attribute("compression", "zip")
    if content is not None:
        spec.attribute(CONTENT_ATTRIBUTE, content)
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise OutputError(f"cannot write an EXR: {oiio.geterror() or 'no writer'}", path)
    try:
        if not out.write_image(a):
            raise OutputError(f"cannot write an EXR: {out.geterror()}", path)
    finally:
        out.close()


def _corners(mesh, transport):
    """Per-corner arrays (3F, …): positions, unit normals, own UVs or None, atlas UVs."""
    f = np.asarray(mesh.faces).reshape(-1)
    pos = np.asarray(mesh.vertices, np.float32)[f]
    nrm = np.asarray(mesh.normals, np.float64)[f]
    nrm = (nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)).astype(np.float32)
    own = getattr(mesh, "corner_uv", None)
    own = None if own is None else np.asarray(own, np.float32).reshape(-1, 2)
    atlas = np.asarray(transport.arrays["atlas_uv"], np.float32).reshape(-1, 2)
    return pos, nrm, own, atlas


def _write_images(staged, path, lightmap: Lightmap, png: bool = True) -> None:
    """The side files: the float lightmap and transport, and (``png``: not for a GLB, which
    embeds it) the 8-bit baked colour."""
    files = side_files(path)
    write_channels_exr(staged.temp(files["exr"]), lightmap.light, ("R", "G", "B"),
                       LIGHTMAP_CONTENT)
    write_channels_exr(staged.temp(files["transport"]), lightmap.transport, lightmap.names,
                       TRANSPORT_CONTENT)
    if png:
        from PIL import Image

        Image.fromarray(display8(lightmap.color, lightmap.exposure)[0], "RGB").save(
            staged.temp(files["png"]), format="PNG")


# --------------------------------------------------------------------------- glTF

def build_lightmap_glb(mesh, transport, lightmap: Lightmap, lighting=None, names=None) -> bytes:
    """The bytes of a per-texel GLB (module docstring). names : the side files' names."""
    import io

    from PIL import Image

    from ._text import plain
    from .gltf import _Builder, _lighting_extras

    b = _Builder()
    pos, nrm, own, atlas = _corners(mesh, transport)
    attrs = {"POSITION": b.accessor(pos, "VEC3", bounds=True), "NORMAL": b.accessor(nrm, "VEC3")}
    sets = 0
    flip = lambda uv: (uv * np.float32([1, -1]) + np.float32([0, 1])).astype(np.float32)
    if own is not None:
        attrs["TEXCOORD_0"] = b.accessor(flip(own), "VEC2")
        sets = 1
    attrs[f"TEXCOORD_{sets}"] = b.accessor(flip(atlas), "VEC2")

    def png(rgb) -> int:
        buf = io.BytesIO()
        Image.fromarray(rgb, "RGB").save(buf, format="PNG")
        images = b.doc.setdefault("images", [])
        images.append({"bufferView": b.view(buf.getvalue()), "mimeType": "image/png"})
        textures = b.doc.setdefault("textures", [])
        textures.append({"source": len(images) - 1, "sampler": 0})
        return len(textures) - 1

    # Linear filtering, clamped: the gutters hold each chart's edge texels.
    b.doc["samplers"] = [{"magFilter": 9729, "minFilter": 9729, "wrapS": 33071,
                          "wrapT": 33071}]
    baked = png(display8(lightmap.color, lightmap.exposure)[0])
    b.extension("KHR_materials_unlit")
    material = {"name": "prt baked lighting (unlit, through the atlas UVs)",
                "pbrMetallicRoughness": {"baseColorTexture": {"index": baked, "texCoord": sets},
                                         "metallicFactor": 0.0},
                "extensions": {"KHR_materials_unlit": {}}}
    tex = getattr(mesh, "texture", None)
    if tex is not None and own is not None:
        from ..imageio import linear_to_srgb

        rgb = np.round(np.clip(linear_to_srgb(np.clip(np.asarray(tex)[:, :, :3], 0, 1)), 0, 1)
                       * 255).astype(np.uint8)
        material["extras"] = {"prt": {"albedoTexture": {"index": png(rgb), "texCoord": 0}}}
    b.doc["materials"] = [material]
    side = {k: Path(v).name for k, v in (names or {}).items()}
    meta = {"transport": {"kind": transport.kind, "bands": transport.bands,
                          "fingerprint": transport.fingerprint, "atlasTexCoord": sets,
                          "atlasSize": int(lightmap.color.shape[0]),
                          "convention": TRANSPORT_CONVENTION,
                          "transportImage": side.get("transport"),
                          "lightmapImage": side.get("exr"),
                          **{k: plain(transport.meta[k]) for k in ("mode", "samples", "bounces",
                                                                   "seed")
                             if k in transport.meta}},
            "baseColorTexture": "albedo x exit radiance, x2^exposure, clipped, sRGB",
            "exposure": float(lightmap.exposure)}
    b.doc["meshes"] = [{"name": "prt mesh", "extras": {"prt": meta},
                        "primitives": [{"attributes": attrs, "mode": 4, "material": 0}]}]
    b.doc["nodes"] = [{"name": "prt mesh", "mesh": 0}]
    scene = {"name": "prt", "nodes": [0]}
    if lighting is not None:
        scene["extras"] = {"prt": {"lighting": _lighting_extras(lighting)}}
    b.doc["scenes"] = [scene]
    b.doc["scene"] = 0
    return b.glb()


def _write_glb(path, *, mesh, transport, lightmap, lighting=None):
    from ..atomic import StagedFiles

    names = side_files(path)
    data = build_lightmap_glb(mesh, transport, lightmap, lighting, names)
    with StagedFiles() as staged:
        with open(staged.temp(path), "wb") as fh:
            fh.write(data)
        _write_images(staged, path, lightmap, png=False)


# --------------------------------------------------------------------------- OBJ and PLY

def _write_obj(path, *, mesh, transport, lightmap, lighting=None):
    from ..atomic import StagedFiles

    files = side_files(path)
    pos, nrm, own, atlas = _corners(mesh, transport)
    k = len(pos)
    idx = np.arange(1, k + 1).reshape(-1, 3)
    with StagedFiles() as staged:
        with open(staged.temp(path), "w") as fh:
            fh.write(f"# prt export: per-texel baked lighting, {transport.kind} "
                     f"({transport.bands} bands); vt = the atlas UVs\n")
            fh.write(f"mtllib {files['mtl'].name}\nusemtl prt_lightmap\n")
            np.savetxt(fh, pos, fmt="v %.7g %.7g %.7g")
            np.savetxt(fh, nrm, fmt="vn %.6g %.6g %.6g")
            np.savetxt(fh, atlas, fmt="vt %.7g %.7g")
            np.savetxt(fh, np.repeat(idx, 3, axis=1), fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
        with open(staged.temp(files["mtl"]), "w") as fh:
            fh.write("# prt export: the baked colour (albedo x exit radiance) as map_Kd; the "
                     f"float lightmap is {files['exr'].name}\nnewmtl prt_lightmap\n"
                     "Ka 0 0 0\nKd 1 1 1\nKs 0 0 0\nillum 0\n"
                     f"map_Kd {files['png'].name}\n")
        _write_images(staged, path, lightmap)


def _write_ply(path, *, mesh, transport, lightmap, lighting=None):
    from ..atomic import StagedFiles

    pos, nrm, own, atlas = _corners(mesh, transport)
    k = len(pos)
    vertex = np.empty(k, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"),
                                ("ny", "<f4"), ("nz", "<f4"), ("s", "<f4"), ("t", "<f4")])
    for i, name in enumerate("xyz"):
        vertex[name] = pos[:, i]
        vertex["n" + name] = nrm[:, i]
    vertex["s"], vertex["t"] = atlas[:, 0], atlas[:, 1]
    face = np.empty(k // 3, dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = np.arange(k, dtype=np.int32).reshape(-1, 3)
    files = side_files(path)
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"comment prt export: per-texel transport ({transport.kind}); s t = the atlas UVs\n"
              f"comment TextureFile {files['png'].name}\n"
              f"element vertex {k}\n" + "".join(f"property float {n}\n" for n in vertex.dtype.names)
              + f"element face {k // 3}\nproperty list uchar int vertex_indices\nend_header\n")
    with StagedFiles() as staged:
        with open(staged.temp(path), "wb") as fh:
            fh.write(header.encode("ascii"))
            fh.write(vertex.tobytes())
            fh.write(face.tobytes())
        _write_images(staged, path, lightmap)


def _notes(*, mesh, transport, lightmap=None, lighting=None):
    notes = []
    if transport is not None and transport.kind.startswith("glossy"):
        notes.append("the textures hold the diffuse part of the glossy transport: its glossy "
                     "part, view-dependent, is in no texture (prt render and prt view show it)")
    if lightmap is None:                       # checked before the lightmap is baked
        return notes
    _, clipped = display8(lightmap.color, lightmap.exposure)
    if clipped:
        notes.append(f"the 8-bit baked colour is clipped at {clipped:,} texels (lower "
                     "--exposure to fit them); the .lightmap.exr keeps the exact light")
    return notes


def _summary(label):
    def summary(*, mesh, transport, lightmap, lighting=None):
        n = lightmap.color.shape[0]
        return (f"{label}: {mesh.n_faces} faces with the {n}x{n} atlas UVs, baked colour "
                f"{n}x{n} 8-bit, lightmap and {transport.bands}-band transport as EXR beside it")
    return summary


def _exporters():
    holds = Holds(lights=True, kinds=_texel_kinds(), per_channel=True, metadata=True)
    common = dict(optional=("lighting",), options=("lightmap",), notes=_notes)
    return (Exporter("gltf-lightmap", "mesh+transport", (".glb",), _write_glb, holds,
                     label="glTF binary + lightmap", writes="a glTF binary (.glb)",
                     summary=_summary("glTF binary"), **common),
            Exporter("obj", "mesh+transport", (".obj",), _write_obj, holds,
                     label="OBJ + lightmap", writes="an OBJ file (.obj)",
                     summary=_summary("OBJ"), **common),
            Exporter("ply-lightmap", "mesh+transport", (".ply",), _write_ply, holds,
                     label="PLY + lightmap", writes="a PLY file (.ply)",
                     summary=_summary("PLY"), **common))
