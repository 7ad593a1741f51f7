"""The mip chain of ``prt prefilter``: level k of N at roughness k/(N−1) and size ``size >> k``,
as six cube faces or a lat-long, computed on a pole-to-pole grid and read bicubically at the
texel centres, and written in the layouts prt reads (conventions §3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..envmap.cube import FACE_NAMES, FACE_TABLE, Face, face_directions
from ..errors import ParameterError
from .ggx import default_roughness
from .sums import (MAX_SIZE, _pick_level, grid_rows, latlong_pyramid, prefilter_directions,
                   prefilter_latlong_rows)


#: Output layouts of ``prt prefilter``.
LAYOUTS = ("faces", "latlong")


def cube_directions(size: int) -> np.ndarray:
    """Pixel-centre directions of a cube of face size ``size`` in prt's face order and
    orientation (conventions §3), (6, s, s, 3) float64."""
    return np.stack([face_directions(_face(name, size)) for name in FACE_NAMES])


def _face(name: str, size: int) -> Face:
    c, s, t = FACE_TABLE[name]
    return Face(name, np.zeros((size, size, 3), np.float32), c, s, t)


def _onb(n: np.ndarray):
    """Tangent and bitangent (N, 3) completing unit normals n to orthonormal frames [4]."""
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    t = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    bt = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return t, bt


@dataclass
class PrefilterLevel:
    """One level: ``roughness`` (α = roughness²), ``size`` (face size, or lat-long height),
    ``image`` — (6, s, s, 3) float32 faces in prt's order, or (s, 2s, 3) lat-long."""

    roughness: float
    size: int
    image: np.ndarray

    @property
    def alpha(self) -> float:
        return self.roughness ** 2

    @property
    def faces(self) -> list:
        """The six faces as a list (faces layout only)."""
        return list(self.image)


@dataclass
class Prefiltered:
    """The levels of :func:`prefilter_cube` / :func:`prefilter_latlong` and how they were
    made (``meta``: base size, samples, layout)."""

    levels: list
    meta: dict = field(default_factory=dict)


def check_levels(size: int, levels: int | None, roughness=None) -> np.ndarray:
    """Validate ``size`` (a power of two, 1 … MAX_SIZE), ``levels`` (1 … log2(size)+1,
    default all of them) and explicit ``roughness`` values; returns the roughness per level."""
    if not (isinstance(size, (int, np.integer)) and 1 <= size <= MAX_SIZE
            and size & (size - 1) == 0):
        raise ParameterError("{size} must be a power of two from 1 to {hi}, got {got}",
                             hi=MAX_SIZE, got=size)
    most = int(math.log2(size)) + 1
    if roughness is not None:
        r = np.asarray(roughness, dtype=np.float64).reshape(-1)
        if r.size < 1 or r.size > most or not np.all((r >= 0) & (r <= 1)):
            raise ParameterError("{roughness} must be 1 to {most} values in [0, 1] (one per "
                                 "level), got {got}", most=most, got=", ".join(f"{v:g}" for v in r))
        return r
    n = most if levels is None else levels
    if not (isinstance(n, (int, np.integer)) and 1 <= n <= most):
        raise ParameterError("{levels} must be from 1 to {most} for size {size_value}, got {got}",
                             most=most, size_value=size, got=levels)
    return default_roughness(int(n))


def _resample(levels: list, dirs: np.ndarray, texel: float, k: int = 2) -> np.ndarray:
    """The map averaged over texels of about ``texel`` rad centred on ``dirs`` (N, 3): k×k
    bilinear lookups spread over the texel, on the mip matching it. (N, 3) float32."""
    from ..envmap.load import EnvMap

    img = _pick_level(levels, texel / k)
    grid = EnvMap("latlong", "", image=np.ascontiguousarray(img, dtype=np.float32))
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    t, b = _onb(d)
    offs = ((np.arange(k) + 0.5) / k - 0.5) * texel
    acc = np.zeros((d.shape[0], 3))
    for oa in offs:
        for ob in offs:
            p = d + oa * t + ob * b
            acc += grid.lookup(p / np.linalg.norm(p, axis=1, keepdims=True))
    return (acc / (k * k)).astype(np.float32)


def prefilter_cube(env, size: int = 256, levels: int | None = None, roughness=None,
                   progress=None) -> Prefiltered:
    """Prefilter ``env`` (an :class:`~prt_cli.envmap.EnvMap`) into cube levels: level k has
    face size ``size >> k`` and roughness ``roughness[k]`` (default k/(N−1)).

    size : face size of level 0, a power of two. levels : how many (default down to 1×1).
    progress : called with (levels done, level count).
    """
    r = check_levels(size, levels, roughness)
    pyramid = latlong_pyramid(env)
    out = []
    for k, rough in enumerate(r):
        s = max(1, size >> k)
        dirs = cube_directions(s).reshape(-1, 3)
        texel = 0.5 * math.pi / s
        if rough == 0.0:
            img = _resample(pyramid.levels, dirs, texel)
        else:
            alpha = rough ** 2
            img = prefilter_directions(pyramid, dirs, alpha, height=grid_rows(alpha, texel))
        out.append(PrefilterLevel(float(rough), s, img.reshape(6, s, s, 3)))
        if progress is not None:
            progress(k + 1, len(r))
    return Prefiltered(out, {"layout": "faces", "source_height": pyramid.levels[0].shape[0]})


def prefilter_latlong(env, size: int = 256, levels: int | None = None, roughness=None,
                      progress=None) -> Prefiltered:
    """As :func:`prefilter_cube`, each level a lat-long image of ``size >> k`` rows
    (2:1, conventions §3), computed on its own pixel centres."""
    from ..envmap.latlong import latlong_directions

    r = check_levels(size, levels, roughness)
    pyramid = latlong_pyramid(env)
    out = []
    for k, rough in enumerate(r):
        h = max(1, size >> k)
        if rough == 0.0:
            same = [lv for lv in pyramid.levels if lv.shape[0] == h]
            img = (same[0].astype(np.float32) if same else
                   _resample(pyramid.levels, latlong_directions(2 * h, h).reshape(-1, 3),
                             math.pi / h)
                   .reshape(h, 2 * h, 3))
        else:
            img = prefilter_latlong_rows(pyramid, h, rough ** 2).astype(np.float32)
        out.append(PrefilterLevel(float(rough), h, img.reshape(h, 2 * h, 3)))
        if progress is not None:
            progress(k + 1, len(r))
    return Prefiltered(out, {"layout": "latlong", "source_height": pyramid.levels[0].shape[0]})


def level_paths(folder, n_levels: int, layout: str, ext: str) -> list:
    """The files of each level: ``mip{k}/posx{ext}`` … (faces) or ``mip{k}{ext}`` (latlong)."""
    from pathlib import Path

    root = Path(folder)
    if layout == "faces":
        return [[root / f"mip{k}" / f"{name}{ext}" for name in FACE_NAMES]
                for k in range(n_levels)]
    return [[root / f"mip{k}{ext}"] for k in range(n_levels)]


def output_paths(folder, n_levels: int, layout: str, ext: str, *, lut: bool) -> list:
    """Every file :func:`write_prefiltered` writes into ``folder``: the levels'
    (:func:`level_paths`), ``brdf_lut{ext}`` when ``lut``, and ``prefilter.json``."""
    from pathlib import Path

    root = Path(folder)
    files = [p for level in level_paths(root, n_levels, layout, ext) for p in level]
    return files + ([root / f"brdf_lut{ext}"] if lut else []) + [root / "prefilter.json"]


def write_prefiltered(folder, result: Prefiltered, *, ext: str = ".exr", lut: np.ndarray | None,
                      source: str = "") -> list:
    """Write every level (and the BRDF table ``brdf_lut{ext}`` and ``prefilter.json``) into
    ``folder``, all renamed into place together (:class:`~prt_cli.atomic.StagedFiles`, which
    also creates the folders, removed again if the write fails). Returns the paths written."""
    import json
    from pathlib import Path

    from ..atomic import StagedFiles
    from ..imageio import write_image

    root = Path(folder)
    layout = result.meta["layout"]
    paths = level_paths(root, len(result.levels), layout, ext)
    written = []
    with StagedFiles() as staged:
        manifest = {"format": "prt-prefiltered", "version": 1, "layout": layout,
                    "source": source, "base": result.meta.get("base"),
                    "samples": result.meta.get("samples"),
                    "distribution": "GGX (Trowbridge-Reitz), alpha = roughness^2, n = v = r "
                                    "(Karis 2013 split sum)",
                    "levels": []}
        for lvl, files in zip(result.levels, paths):
            images = lvl.image if layout == "faces" else [lvl.image]
            for img, p in zip(images, files):
                write_image(staged.temp(p), img)
                written.append(p)
            manifest["levels"].append({"roughness": lvl.roughness, "alpha": lvl.alpha,
                                       "size": lvl.size,
                                       "path": str(files[0].parent.relative_to(root)
                                                   if layout == "faces"
                                                   else files[0].relative_to(root))})
        if lut is not None:
            p = root / f"brdf_lut{ext}"
            rgb = np.concatenate([lut, np.zeros(lut.shape[:2] + (1,), np.float32)], axis=2)
            write_image(staged.temp(p), rgb)
            written.append(p)
            manifest["brdf_lut"] = {"path": p.name, "size": int(lut.shape[0]),
                                    "channels": "R = scale A, G = bias B of F0 (B channel 0)",
                                    "axes": "column i: n.v = (i+0.5)/N; row j (top = 0): "
                                            "roughness = (j+0.5)/N",
                                    "visibility": "Smith-Schlick, k = alpha/2"}
        p = root / "prefilter.json"
        with open(staged.temp(p), "w", encoding="utf-8") as fh:
            fh.write(json.dumps(manifest, indent=1) + "\n")
        written.append(p)
    return written
