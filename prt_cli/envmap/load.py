"""Reading an environment map: the :class:`EnvMap` it becomes, face folders, pixel validation.

An alpha channel is ignored: the radiance is the colour as stored (for EXR, premultiplied: the
map over black).

An EnvMap never asks which layout it has: its layout object (:attr:`EnvMap.layout_type`, see
:mod:`.base`) knows where each pixel looks, how much of the sphere it covers, how to look a
direction up and how to project. Nothing derived from the pixels is cached, so a map whose
pixels are changed in place (through :meth:`EnvMap.regions`) or copied (:meth:`EnvMap.copy`)
can simply be looked up and projected again.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from .. import texture
from ..errors import InputError, ParameterError
from ..imageio import INPUT_EXTENSIONS, read_image_info
from ..paths import check_input
from .base import Layout, Region
from .cube import FACE_NAMES, FACE_SHORT_NAMES, FACE_TABLE, Face
from . import layouts
from .layouts import canonical_layout, detect_layout


@dataclass
class EnvMap:
    """An environment map as read, validated and (optionally) sanitised.

    ``layout`` is one of :data:`~.layouts.LAYOUTS`. Single-image layouts keep ``image``
    (H, W, 3) float32 linear radiance; cube layouts (``faces``, ``vcross``, ``hcross``) also
    list their six :class:`~.cube.Face` s (views into ``image`` for the crosses: made from
    ``image`` when not given). ``sanitized`` counts the pixels that were NaN/Inf
    (``nan_inf``) or negative (``negative``) and were clamped to 0.
    """

    layout: str
    path: str
    image: np.ndarray | None = None
    faces: list = field(default_factory=list)
    encoding: str = "linear"
    sanitized: dict = field(default_factory=lambda: {"nan_inf": 0, "negative": 0})
    files: tuple = ()

    def __post_init__(self):
        if not self.faces and self.image is not None:
            self.faces = self.layout_type.faces_in(self.image, self.path)

    @property
    def layout_type(self) -> Layout:
        """The object that knows this map's layout (:mod:`.base`)."""
        return layouts.layout_type(self.layout)

    @property
    def width(self) -> int:
        return self.image.shape[1] if self.image is not None else self.faces[0].size

    @property
    def height(self) -> int:
        return self.image.shape[0] if self.image is not None else self.faces[0].size

    @property
    def n_pixels(self) -> int:
        """Pixels that carry radiance (used pixels of the layout)."""
        return sum(r.shape[0] * r.shape[1] if r.used is None else int(r.used.sum())
                   for r in self.regions())

    def describe(self) -> str:
        return self.layout_type.describe(self)

    def regions(self) -> list[Region]:
        """The map's pixel arrays — the image, or the six faces — as writable views with
        their geometry (:class:`~.base.Region`): change ``region.pixels`` in place and the map
        changes (validation does; so can taking a light out of the map)."""
        return self.layout_type.regions(self)

    def copy(self) -> EnvMap:
        """A copy with its own pixels (faces of a cross are views into the copied image)."""
        image = None if self.image is None else self.image.copy()
        if image is not None and self.faces:          # a cross: the faces are views of the image
            faces = self.layout_type.faces_in(image, self.faces[0].source)
        else:
            faces = [dataclasses.replace(f, pixels=f.pixels.copy()) for f in self.faces]
        return dataclasses.replace(self, image=image, faces=faces, sanitized=dict(self.sanitized))

    # ---------------------------------------------------------------- reference quadrature

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every used pixel as a quadrature point: the slow, obvious reference.

        Returns ``dirs`` (N, 3) float64 unit world directions of the pixel centres,
        ``solid_angle`` (N,) float64 steradians (exact per-pixel solid angles, sum 4π), and
        ``radiance`` (N, 3) float32. For the angular map, a pixel's solid angle includes the
        slivers folded into it (see :mod:`.angular`). See :meth:`iter_samples` for a
        region-by-region version that needs less memory.
        """
        parts = list(self.iter_samples())
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))

    def iter_samples(self) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield (dirs, solid_angle, radiance) like :meth:`samples`, region by region
        (:meth:`regions`, in order) in blocks of whole rows, at most ~1 M pixels per part."""
        for region in self.regions():
            h, w = region.shape
            step = max(1, (1 << 20) // w)
            for r0 in range(0, h, step):
                rows = slice(r0, min(h, r0 + step))
                dirs = region.directions(rows).reshape(-1, 3)
                om = region.solid_angles(rows).reshape(-1)
                rad = region.pixels[rows].reshape(-1, 3)
                if region.used is not None:
                    keep = region.used[rows].reshape(-1)
                    dirs, om, rad = dirs[keep], om[keep], rad[keep]
                yield dirs, om, rad

    # ---------------------------------------------------------------- lookup

    def lookup(self, dirs: np.ndarray, *, filter: str = "bilinear") -> np.ndarray:
        """Radiance seen along world directions ``dirs`` (N, 3) (unit) → (N, 3) float32.

        ``filter`` is ``"bilinear"`` (default) or ``"nearest"``. Works for every layout (render
        backgrounds, contact sheets). Cube faces are filtered within a face (edges clamp).
        """
        if filter not in ("bilinear", "nearest"):
            raise ParameterError("{filter} must be bilinear or nearest, got {got!r}", got=filter)
        sampler = texture.nearest if filter == "nearest" else texture.bilinear
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        nrm = np.linalg.norm(d, axis=1, keepdims=True)
        d = d / np.where(nrm > 0, nrm, 1.0)
        return self.layout_type.lookup(self, d, sampler)


def _find_faces(folder: Path) -> dict[str, Path]:
    entries = {}
    try:
        for p in folder.iterdir():
            if p.is_file() and p.suffix.lower() in INPUT_EXTENSIONS:
                entries.setdefault(p.stem.lower(), []).append(p)
    except OSError as exc:  # an unreadable folder: one line, not a traceback
        raise InputError("cannot read the face folder ({reason})", folder,
                         reason=exc.strerror or exc) from None
    found = {}
    missing = []
    for long, short in zip(FACE_NAMES, FACE_SHORT_NAMES):
        cands = entries.get(long, []) + entries.get(short, [])
        if not cands:
            missing.append(long)
        elif len(cands) > 1:
            names = " and ".join(sorted(c.name for c in cands))
            raise InputError("face folder has more than one {face} image ({names})", folder,
                             face=long, names=names)
        else:
            found[long] = cands[0]
    if missing:
        raise InputError("face folder is missing {missing} (expected six images named posx negx "
                         "posy negy posz negz or px nx py ny pz nz)", folder,
                         missing=", ".join(missing))
    return found


def input_files(path) -> list[Path]:
    """The files ``prt project`` reads for ``path``: the path itself and, for a face folder,
    its six face images (none when the folder is not a complete face set; reading it then
    fails with the reason). For refusing outputs that would overwrite an input."""
    p = Path(path)
    files = [p]
    if p.is_dir():
        try:
            files += list(_find_faces(p).values())
        except InputError:
            pass
    return files


def _rgb(pixels: np.ndarray) -> np.ndarray:
    """(H, W, C) float32 → (H, W, 3) contiguous: grey is repeated, alpha and extras dropped."""
    c = pixels.shape[2]
    if c == 3:
        return np.ascontiguousarray(pixels)
    if c < 3:
        return np.ascontiguousarray(np.repeat(pixels[:, :, :1], 3, axis=2))
    return np.ascontiguousarray(pixels[:, :, :3])


def load_envmap(path, *, layout: str | None = None, gamma: float | None = None,
                sanitize: bool = False) -> EnvMap:
    """Read an environment map (image file or cube-face folder) and validate it.

    ``layout`` : one of :data:`~.layouts.LAYOUTS` (aliases accepted) or None/"auto" to detect it from the
    aspect ratio (2:1 lat-long, 1:1 angular, 3:4 vertical cross, 4:3 horizontal cross) or from
    a folder. ``gamma`` : decode 8-bit images with a power law instead of sRGB.
    ``sanitize`` : clamp NaN/Inf and negative pixels to 0 (counted in ``EnvMap.sanitized``)
    instead of refusing the map. Raises :class:`~prt_cli.errors.InputError` naming the file and
    the problem for a missing/unreadable file, a size that does not fit the layout, a face
    folder with a missing or differently-sized face, or invalid pixels.
    """
    lay = canonical_layout(layout)
    p = check_input(path, "any")
    if p.is_dir():
        if lay not in (None, "faces"):
            raise InputError("is a folder; {layout} {got} expects an image file "
                             "(folders are read as cube faces)", path, got=lay)
        env = _load_faces(p, gamma)
    else:
        if lay == "faces":
            raise InputError("{layout} faces expects a folder of six face images, got a file",
                             path)
        pixels, info = read_image_info(p, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if lay is None:
            lay = detect_layout(w, h)
            if lay is None:
                raise InputError(
                    "cannot tell the layout of a {w}x{h} image (lat-long is 2:1, angular 1:1, "
                    "vertical cross 3:4, horizontal cross 4:3); pass {layout}", path, w=w, h=h)
        layouts.layout_type(lay).check_size(w, h, path)
        env = EnvMap(layout=lay, path=str(p), image=_rgb(pixels), encoding=info["encoding"],
                     files=(str(p),))
    env.sanitized = _validate(env, sanitize)
    return env


def _load_faces(folder: Path, gamma) -> EnvMap:
    found = _find_faces(folder)
    faces = []
    first = None
    encodings: dict[str, list] = {}
    for name in FACE_NAMES:
        fp = found[name]
        pixels, info = read_image_info(fp, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if h != w:
            raise InputError("cube face must be square, got {w}x{h}", fp, w=w, h=h)
        if first is None:
            first = (fp, w)
        elif w != first[1]:
            raise InputError("face is {w}x{h} but {first} is {n}x{n}; all six faces must have "
                             "the same size", fp, w=w, h=h, first=first[0].name, n=first[1])
        c, s, t = FACE_TABLE[name]
        faces.append(Face(name, _rgb(pixels), c, s, t, str(fp)))
        encodings.setdefault(info["encoding"], []).append(fp)
    if len(encodings) > 1:
        # A float EXR among sRGB PNGs: one face in radiance, five in display values that were
        # decoded to linear — their scales have nothing in common, so the map would be wrong
        # without a sign. Name the odd face(s) out.
        odd = min(encodings, key=lambda e: len(encodings[e]))
        rest = ", ".join(sorted(e for e in encodings if e != odd))
        raise InputError("face is {odd} ({what}) but the other faces are {rest}; all six faces "
                         "must be of one kind (all float EXR/HDR, or all 8-bit PNG/JPG)",
                         encodings[odd][0], odd=odd,
                         what="float radiance" if odd == "linear" else "8-bit display values",
                         rest=rest)
    return EnvMap(layout="faces", path=str(folder), faces=faces,
                  encoding=",".join(sorted(encodings)),
                  files=tuple(str(found[n]) for n in FACE_NAMES))


#: Largest bit pattern of a finite float32 ≥ +0 (0x7F7FFFFF = FLT_MAX); +Inf, NaN and every
#: negative number (sign bit set) compare above it as unsigned integers.
_F32_MAX_BITS = np.uint32(0x7F7FFFFF)


def _all_valid(data: np.ndarray) -> bool:
    """True if every value is finite and ≥ 0, in one pass: the maximum of the float32 bit
    patterns read as unsigned integers (−0.0 = 0x80000000 falls to the slow path)."""
    if data.dtype != np.float32:
        data = data.astype(np.float32)
    return bool(data.view(np.uint32).max() <= _F32_MAX_BITS)


def _validate(env: EnvMap, sanitize: bool) -> dict:
    """One cheap pass per region; a second, counting pass only on failure."""
    counts = {"nan_inf": 0, "negative": 0}
    for region in env.regions():
        arr, mask = region.pixels, region.used
        data = arr if mask is None else arr[mask]
        if data.size == 0 or _all_valid(data):
            continue
        finite = np.isfinite(data)
        bad_px = ~finite.all(axis=-1)
        neg_px = ((data < 0) & finite).any(axis=-1) & ~bad_px
        n_bad, n_neg = int(bad_px.sum()), int(neg_px.sum())
        if n_bad == 0 and n_neg == 0:  # only −0.0 values: valid radiance
            continue
        if not sanitize:
            parts = []
            if n_bad:
                parts.append(f"{n_bad} NaN/Inf")
            if n_neg:
                parts.append(f"{n_neg} negative")
            raise InputError("{counts} pixel(s) (radiance must be finite and >= 0); use "
                             "{sanitize} to clamp them to 0", region.source,
                             counts=" and ".join(parts))
        counts["nan_inf"] += n_bad
        counts["negative"] += n_neg
        fixed = np.where(np.isfinite(data), np.maximum(data, 0.0), 0.0).astype(np.float32)
        if mask is None:
            arr[...] = fixed
        else:
            arr[mask] = fixed
    return counts
