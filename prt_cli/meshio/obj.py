"""prt's own OBJ/MTL reader: the file's vertices, in file order.

**OBJ** is read by prt's own vectorised reader. trimesh 5.2.5's OBJ loader cannot keep
that promise: it splits vertices per material and per (v, vt, vn) corner combination
(the textured Mary mesh becomes 14,564 rows for its 7,419 vertices), and it resolves
negative (relative) indices against the end of the file instead of the current position
(the Cornell box loads 32 of its 72 vertices). The reader here supports ``v`` (with
optional ``w`` or ``r g b`` vertex colours), ``vt``, ``vn``, ``f`` with any of
``i``, ``i/t``, ``i//n``, ``i/t/n``, positive or negative indices, polygons (fan
triangulated), ``usemtl``/``mtllib`` with ``Kd`` and ``map_Kd``. Lines, points, curves,
and everything else are ignored.

Indices are resolved, polygons fan-triangulated and materials looked up with numpy over all
lines at once; normals and albedo are resolved afterwards by :mod:`.mesh`.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..texture import sample_uv as sample_texture
from .mesh import _Raw, srgb_to_linear

#: Extensions routed to prt's own OBJ reader.
OBJ_EXTENSIONS = (".obj",)


# --------------------------------------------------------------------------- OBJ

_OBJ_LINE = re.compile(r"^[ \t]*(v|vt|vn|f|usemtl|mtllib)[ \t]+([^\n]*)", re.M)


def _read_obj(path: Path, default: np.ndarray) -> _Raw:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError("cannot read ({why})", path, why=exc.strerror or exc) from None
    text = data.decode("utf-8", errors="replace")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    text = text.replace("\\\n", " ")
    matches = _OBJ_LINE.findall(text)
    if not matches:
        raise InputError("no vertices or faces found (empty or not an OBJ file)", path)
    tags_l, rests_l = zip(*matches)
    tags = np.array(tags_l)
    rests = np.array(rests_l, dtype=object)
    if "#" in text:
        rests = np.array([r.split("#", 1)[0] for r in rests], dtype=object)

    is_v, is_vt, is_vn, is_f = (tags == t for t in ("v", "vt", "vn", "f"))
    vdata, counts = _floats(rests[is_v], path, "v")
    if vdata is None:
        raise InputError("mesh has no vertices", path)
    if counts.min() < 3:
        raise InputError("a 'v' line has fewer than 3 coordinates", path)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    vertices = vdata[starts[:, None] + np.arange(3)]
    colours = None
    if counts.min() >= 6:
        last = starts + counts
        colours = vdata[last[:, None] - 3 + np.arange(3)]

    uv_all = _leading_columns(rests[is_vt], path, "vt", 2) if is_vt.any() else None
    vn_all = _leading_columns(rests[is_vn], path, "vn", 3) if is_vn.any() else None

    raw = _Raw(vertices=vertices, faces=np.zeros((0, 3), np.int64), default_albedo=default)
    if not is_f.any():
        return raw

    # Per face line: how many v/vt/vn lines precede it (to resolve relative indices), and the
    # material in force (the last usemtl before it).
    line_no = np.arange(tags.shape[0])
    n_before = {k: np.cumsum(m)[is_f] for k, m in (("v", is_v), ("vt", is_vt), ("vn", is_vn))}
    last_mtl = np.maximum.accumulate(np.where(tags == "usemtl", line_no, -1))[is_f]

    face_rests = rests[is_f]
    tokens_per_face = [r.split() for r in face_rests]
    ncorner = np.fromiter((len(t) for t in tokens_per_face), dtype=np.int64,
                          count=len(tokens_per_face))
    tokens = np.array([tok for t in tokens_per_face for tok in t])
    fields = _face_fields(tokens, path)            # (C, 3) int64, 0 = absent
    face_of_corner = np.repeat(np.arange(len(ncorner)), ncorner)
    vi = _resolve(fields[:, 0], n_before["v"][face_of_corner], vertices.shape[0], path, "vertex")
    if (vi < 0).any():
        raise InputError("a face corner has no vertex index", path)
    ti = _resolve(fields[:, 1], n_before["vt"][face_of_corner],
                  0 if uv_all is None else uv_all.shape[0], path, "texture coordinate")
    ni = _resolve(fields[:, 2], n_before["vn"][face_of_corner],
                  0 if vn_all is None else vn_all.shape[0], path, "normal")

    # Fan-triangulate polygons; faces with < 3 corners (malformed) are dropped with a warning.
    corner_start = np.concatenate([[0], np.cumsum(ncorner)[:-1]])
    tri_corners, tri_face = [], []
    for k in np.unique(ncorner):
        if k < 3:
            continue
        sel = np.nonzero(ncorner == k)[0]
        s = corner_start[sel]
        j = np.arange(1, k - 1)
        c = np.stack([np.repeat(s, k - 2), (s[:, None] + j).ravel(), (s[:, None] + j + 1).ravel()],
                     axis=1)
        tri_corners.append(c)
        tri_face.append(np.stack([np.repeat(sel, k - 2), np.tile(j, len(sel))], axis=1))
    n_short = int((ncorner < 3).sum())
    if n_short:
        raw.warnings.append(f"{n_short} faces with fewer than 3 corners ignored")
    if not tri_corners:
        return raw
    key = np.concatenate(tri_face)
    order = np.lexsort((key[:, 1], key[:, 0]))
    tc = np.concatenate(tri_corners)[order]       # (F, 3) corner indices in file order
    raw.faces = vi[tc]
    raw.n_triangulated = int((ncorner > 3).sum())

    if vn_all is not None:
        have = ni[tc] >= 0
        cn = np.full(tc.shape + (3,), np.nan)
        cn[have] = vn_all[ni[tc][have]]
        raw.corner_normals = cn
        raw.corner_normal_given = have

    if uv_all is not None:
        # The per-vertex uv: the first corner that names one (vertices appear in many faces).
        cuv = ti[tc].reshape(-1)
        fv = raw.faces.reshape(-1)
        got = cuv >= 0
        if got.any():
            uv = np.full((vertices.shape[0], 2), np.nan)
            verts, pos = np.unique(fv[got], return_index=True)   # first corner of each vertex
            uv[verts] = uv_all[cuv[got][pos]]
            raw.uv = np.where(np.isfinite(uv), uv, 0.0)
            corner = raw.uv[raw.faces].copy()                   # corners without vt: vertex uv
            have = ti[tc] >= 0
            corner[have] = uv_all[ti[tc][have]]
            raw.corner_uv = corner

    if colours is not None:
        raw.vertex_albedo = srgb_to_linear(np.clip(colours, 0.0, 1.0))
        raw.albedo_source = "vertex colours"
        return raw

    # Materials.
    mtl_names = [r.strip() for r in rests[tags == "mtllib"]]
    materials = _read_mtls(path, mtl_names, raw.warnings)
    # Triangles are in file order, k − 2 per polygon line (short faces contribute none).
    face_mtl = last_mtl[np.repeat(np.arange(len(ncorner)), np.maximum(ncorner - 2, 0))]
    if not (face_mtl >= 0).any():
        return raw
    corner_alb = np.full(tc.shape + (3,), np.nan)
    corner_ti = ti[tc]
    sources = set()
    for line in np.unique(face_mtl[face_mtl >= 0]):
        name = str(rests[line]).strip()
        sel = face_mtl == line
        mat = materials.get(name)
        if mat is None:
            if materials or mtl_names:
                msg = f"material {name!r} is not defined in the .mtl; its faces use --albedo"
                if msg not in raw.warnings:
                    raw.warnings.append(msg)
            continue
        tex = mat.get("texture")
        if tex is not None and uv_all is not None:
            t_sel = corner_ti[sel]
            ok = t_sel >= 0
            vals = np.full(t_sel.shape + (3,), np.nan)
            vals[ok] = sample_texture(tex, uv_all[t_sel[ok]])[:, :3]
            if not ok.all() and mat.get("kd") is not None:
                vals[~ok] = mat["kd"]
            corner_alb[sel] = vals
            sources.add("texture")
            if raw.texture is None:
                raw.texture = tex
        elif mat.get("kd") is not None:
            corner_alb[sel] = mat["kd"]
            sources.add("material")
    if sources:
        raw.corner_albedo = corner_alb
        raw.albedo_source = "+".join(sorted(sources)) + (
            "+--albedo" if np.isnan(corner_alb).any() else "")
    return raw


def _leading_columns(rests, path, tag: str, width: int) -> np.ndarray:
    """The first ``width`` numbers of each ``tag`` line (extra ones, e.g. vt's w, ignored)."""
    data, counts = _floats(rests, path, tag)
    if counts.min() < width:
        raise InputError("a '{tag}' line has fewer than {width} coordinates", path, tag=tag,
                         width=width)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return data[starts[:, None] + np.arange(width)]


def _floats(lines: np.ndarray, path: Path, what: str):
    """Parse whitespace-separated floats of many lines: (flat values, per-line counts)."""
    if lines.shape[0] == 0:
        return None, None
    split = [ln.split() for ln in lines]
    counts = np.fromiter((len(s) for s in split), dtype=np.int64, count=len(split))
    try:
        values = np.array([tok for s in split for tok in s], dtype=np.float64)
    except ValueError:
        raise InputError("malformed {what} line (not a number)", path, what=repr(what)) from None
    return values, counts


def _face_fields(tokens: np.ndarray, path: Path) -> np.ndarray:
    """Corner tokens 'v', 'v/t', 'v//n', 'v/t/n' → (C, 3) int64 with 0 where a field is absent."""
    slashes = np.char.count(tokens, "/")
    out = np.zeros((tokens.shape[0], 3), dtype=np.int64)
    try:
        for k in np.unique(slashes):
            sel = slashes == k
            if k > 2:
                raise ValueError
            joined = "/".join(tokens[sel]).replace("//", "/0/") if k else " ".join(tokens[sel])
            if k == 0:
                out[sel, 0] = np.array(joined.split(), dtype=np.int64)
            else:
                vals = np.array(joined.split("/"), dtype=np.int64).reshape(-1, k + 1)
                out[sel, : k + 1] = vals
    except ValueError:
        raise InputError("malformed 'f' line (indices must be integers like 3, 3/1, 3//2 "
                         "or 3/1/2)", path) from None
    except OverflowError:        # an index beyond int64: no file has that many vertices
        raise InputError("an 'f' line has an index beyond ±2^63 (no mesh has that many "
                         "vertices)", path) from None
    return out


def _resolve(idx: np.ndarray, n_before: np.ndarray, n_total: int, path: Path, what: str):
    """OBJ 1-based (positive) or relative (negative) indices → 0-based, −1 where absent."""
    out = np.where(idx > 0, idx - 1, np.where(idx < 0, n_before + idx, -1))
    present = idx != 0
    if present.any():
        bad = present & ((out < 0) | (out >= n_total))
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError("a face refers to {what} {index}, which does not exist ({n} "
                             "defined)", path, what=what, index=int(idx[i]), n=n_total)
    return out


def _read_mtls(obj_path: Path, names: list[str], warnings: list[str]) -> dict:
    """Parse the .mtl files: {material name: {'kd': (3,), 'texture': (H, W, 3) | None}}."""
    materials: dict = {}
    for name in names:
        mp = obj_path.parent / name
        if not mp.is_file():
            warnings.append(f"material file {name!r} not found; using --albedo")
            continue
        try:
            text = mp.read_text(encoding="utf-8", errors="replace")
        except OSError:
            warnings.append(f"material file {name!r} cannot be read; using --albedo")
            continue
        current = None
        for line in text.splitlines():
            parts = line.split("#", 1)[0].split()
            if not parts:
                continue
            key = parts[0]
            if key == "newmtl":
                current = " ".join(parts[1:])
                # A repeated name (Blender exports do this) keeps the first definition.
                if current in materials:
                    current = None
                else:
                    materials[current] = {"kd": None, "texture": None}
            elif current is None:
                continue
            elif key == "Kd" and len(parts) >= 4:
                try:
                    materials[current]["kd"] = np.clip(np.array(parts[1:4], float), 0.0, 1.0)
                except ValueError:
                    warnings.append(f"{name}: material {current!r} has a malformed Kd; ignored")
            elif key == "map_Kd" and len(parts) >= 2:
                materials[current]["texture"] = _load_texture(mp.parent, line, parts, warnings)
    return materials


def _load_texture(folder: Path, line: str, parts: list[str], warnings: list[str]):
    # The file name is the rest of the line after the options; try it whole first (names with
    # spaces), then the last token.
    rest = line.split("map_Kd", 1)[1].strip()
    candidates = [rest, parts[-1]]
    for c in candidates:
        p = folder / c
        if p.is_file():
            from ..errors import PrtError
            from ..texture import read_texture

            try:
                return read_texture(p)
            except PrtError as exc:  # damaged, misnamed or NaN texels: the material colour
                warnings.append(f"texture {c!r} cannot be used ({exc.message}); using the "
                                "material colour")
                return None
    warnings.append(f"texture {parts[-1]!r} not found; using the material colour")
    return None

