"""PLY, STL, OFF, GLB/glTF through trimesh: the file sniffed first, then adapted to a mesh.

**PLY, STL, OFF, GLB/glTF** (and anything else trimesh reads) go through trimesh with
``process=False, maintain_order=True``; a scene's geometries are transformed to world
space and concatenated, each keeping its own vertex rows.

trimesh's own errors on damaged files are about its internals, so :func:`_sniff` recognises the
common cases from the first bytes and names them in words; the adapter keeps vertex colours,
base-colour textures and factors for :mod:`.mesh` to resolve.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..texture import sample_uv as sample_texture
from .mesh import _Raw, srgb_to_linear

#: Extensions read through trimesh, with the format name used in messages. Anything else is
#: refused up front (trimesh also reads point clouds, DXF drawings and archives, none of which
#: is a triangle mesh to bake).
TRIMESH_FORMATS = {".ply": "PLY", ".stl": "STL", ".off": "OFF", ".glb": "GLB", ".gltf": "glTF"}


# --------------------------------------------------------------------------- trimesh formats

def _sniff(path: Path, fmt: str) -> str | None:
    """Why ``path`` cannot be a ``fmt`` file, from its first bytes and size; None if it may be.

    trimesh's own errors on such files are internals ("No module named 'charset_normalizer'"
    for random bytes in an .stl, an IndexError for an empty .glb), so the common cases are
    recognised here and named in words.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        return f"cannot open it ({exc.strerror or exc.__class__.__name__})"
    if size == 0:
        return "the file is empty"
    if fmt == "STL":
        if head.removeprefix(b"\xef\xbb\xbf").lstrip()[:5].lower() == b"solid":
            return None  # ASCII (or a binary one whose header starts with 'solid')
        if size < 84:
            return "too short for a binary STL and not an ASCII STL"
        n = int.from_bytes(head[80:84], "little")
        if size != 84 + 50 * n:
            return (f"neither an ASCII STL ('solid' header) nor a binary STL: {size} bytes, "
                    f"but the binary header announces {n} triangles")
    elif fmt == "PLY" and not head.startswith(b"ply"):
        return "no 'ply' header line"
    elif fmt == "GLB" and not head.startswith(b"glTF"):
        return "no binary glTF header: the file must start with 'glTF'"
    elif fmt == "OFF":
        lines = [ln.strip() for ln in head.splitlines()]
        first = next((ln for ln in lines if ln and not ln.startswith(b"#")), b"")
        if not first.upper().startswith((b"OFF", b"COFF")):
            return "no 'OFF' header line"
    elif fmt == "glTF":
        import json

        try:
            with open(path, "rb") as fh:
                json.load(fh)
        except (ValueError, OSError) as exc:
            where = f" at line {exc.lineno}, column {exc.colno}" if hasattr(exc, "lineno") else ""
            return f"not valid JSON{where}"
    return None


def _read_trimesh(path: Path, default: np.ndarray, fmt: str) -> _Raw:
    import logging

    import trimesh

    why = _sniff(path, fmt)
    if why is not None:
        raise InputError("cannot read {fmt} mesh ({why})", path, fmt=fmt, why=why)
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        # A malformed file can make trimesh's numpy code warn (overflow, invalid casts) before
        # it fails or yields NaNs that are refused below: those warnings are not the user's.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), process=False, maintain_order=True)
    except OSError as exc:
        # trimesh's resolver raises FileNotFoundError(name) for a missing .bin or texture.
        name = exc.filename or next((a for a in exc.args if isinstance(a, str)), None)
        what = f"{Path(str(name)).name!r}" if name else exc.__class__.__name__
        raise InputError("cannot read {fmt} mesh (a file it refers to cannot be read: {what})",
                         path, fmt=fmt, what=what) from None
    except Exception as exc:  # noqa: BLE001 - trimesh raises many types for bad files
        # Only the class name: trimesh's messages are about its own code, not the file.
        raise InputError("cannot read {fmt} mesh (invalid or truncated file: {why})", path,
                         fmt=fmt, why=exc.__class__.__name__) from None
    try:
        # trimesh decodes some parts lazily (embedded textures, cached normals), so a broken
        # file can still fail while its geometry is gathered.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return _trimesh_raw(loaded, path, default)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise InputError("cannot read {fmt} mesh (invalid content: {why})", path, fmt=fmt,
                         why=exc.__class__.__name__) from None


def _trimesh_raw(loaded, path: Path, default: np.ndarray) -> _Raw:
    """Geometry, normals, albedo and UVs of what trimesh loaded (a Trimesh or a Scene)."""
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            geom = loaded.geometry[name]
            if isinstance(geom, trimesh.Trimesh):
                parts.append((geom, transform))
    elif isinstance(loaded, trimesh.Trimesh):
        parts = [(loaded, None)]
    else:
        parts = []
    if not parts:
        raise InputError("contains no triangle mesh (empty, or points/lines only)", path)

    verts, faces, vnorm, valb, uvs = [], [], [], [], []
    texture = None
    sources = set()
    have_normals = all("vertex_normals" in g._cache for g, _ in parts)
    offset = 0
    for geom, transform in parts:
        v = np.asarray(geom.vertices, dtype=np.float64)
        n = np.asarray(geom.vertex_normals, dtype=np.float64) if have_normals else None
        if transform is not None and not np.allclose(transform, np.eye(4)):
            v = v @ transform[:3, :3].T + transform[:3, 3]
            if n is not None:
                # Normals transform by the inverse transpose.
                n = n @ np.linalg.inv(transform[:3, :3])
        verts.append(v)
        faces.append(np.asarray(geom.faces, dtype=np.int64) + offset)
        if n is not None:
            vnorm.append(n)
        alb, uv, tex, src = _trimesh_albedo(geom, default, path)
        valb.append(alb)
        uvs.append(uv)
        sources.add(src)
        if texture is None and tex is not None:
            texture = tex
        offset += v.shape[0]
    raw = _Raw(vertices=np.concatenate(verts), faces=np.concatenate(faces))
    if have_normals and vnorm:
        raw.vertex_normals = np.concatenate(vnorm)
    raw.vertex_albedo = np.concatenate(valb)
    raw.albedo_source = "+".join(sorted(sources))
    if any(u is not None for u in uvs):
        raw.uv = np.concatenate([u if u is not None else np.zeros((v.shape[0], 2))
                                 for u, v in zip(uvs, verts)])
        raw.corner_uv = raw.uv[raw.faces]
    raw.texture = texture
    return raw


def _trimesh_albedo(geom, default: np.ndarray, path: Path):
    """(V, 3) linear albedo, uv or None, texture or None, source name for one trimesh geometry."""
    nv = len(geom.vertices)
    visual = geom.visual
    is_gltf = path.suffix.lower() in (".glb", ".gltf")
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        c = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        return (c if is_gltf else srgb_to_linear(c)), None, None, "vertex colours"
    if kind == "face":
        fc = np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
        fc = fc if is_gltf else srgb_to_linear(fc)
        f = np.asarray(geom.faces).reshape(-1)
        count = np.bincount(f, minlength=nv)
        out = np.tile(default, (nv, 1))
        got = count > 0
        for k in range(3):
            out[got, k] = np.bincount(f, weights=np.repeat(fc[:, k], 3), minlength=nv)[got] / count[got]
        return out, None, None, "face colours"
    material = getattr(visual, "material", None)
    uv = getattr(visual, "uv", None)
    uv = None if uv is None or len(uv) != nv else np.asarray(uv, dtype=np.float64)
    if material is None:
        return np.tile(default, (nv, 1)), uv, None, "--albedo"
    factor = None
    image = None
    if hasattr(material, "baseColorFactor"):
        bcf = material.baseColorFactor
        if bcf is not None:
            factor = np.asarray(bcf, dtype=np.float64)[:3] / 255.0
        image = material.baseColorTexture
    else:
        image = getattr(material, "image", None)
        diffuse = getattr(material, "diffuse", None)
        if diffuse is not None:
            factor = np.asarray(diffuse, dtype=np.float64)[:3] / 255.0
    if image is not None and uv is not None:
        tex = srgb_to_linear(np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0)
        tex = tex.astype(np.float32)
        alb = sample_texture(tex, uv)
        if factor is not None and is_gltf:
            alb = alb * factor
        return np.clip(alb, 0, 1), uv, tex, "texture"
    if factor is not None:
        return np.tile(np.clip(factor, 0, 1), (nv, 1)), uv, None, "material"
    return np.tile(default, (nv, 1)), uv, None, "--albedo"
