"""Reading an environment map: the EnvMap it becomes, face folders, and pixel validation.

An alpha channel is ignored: the radiance is the colour as stored (for EXR, premultiplied: the
map over black).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import texture
from ..errors import InputError, ParameterError
from ..imageio import INPUT_EXTENSIONS, read_image_info
from .angular import _angular_quadrature, _angular_used_mask, angular_directions
from .cube import FACE_NAMES, FACE_SHORT_NAMES, FACE_TABLE, Face, _cross_faces, cube_texel_solid_angles, face_directions
from .grid import _subquad_nodes
from .latlong import latlong_dir, latlong_row_solid_angles
from .layouts import LAYOUT_TITLES, canonical_layout, detect_layout

@dataclass
class EnvMap:
    """An environment map as read, validated and (optionally) sanitised.

    ``layout`` is one of :data:`LAYOUTS`. Single-image layouts keep ``image`` (H, W, 3) float32
    linear radiance; cube layouts (``faces``, ``vcross``, ``hcross``) also list their six
    :class:`Face` s (views into ``image`` for the crosses). ``sanitized`` counts the pixels
    that were NaN/Inf (``nan_inf``) or negative (``negative``) and were clamped to 0.
    """

    layout: str
    path: str
    image: np.ndarray | None = None
    faces: list = field(default_factory=list)
    encoding: str = "linear"
    sanitized: dict = field(default_factory=lambda: {"nan_inf": 0, "negative": 0})
    files: tuple = ()

    @property
    def width(self) -> int:
        return self.image.shape[1] if self.image is not None else self.faces[0].size

    @functools.cached_property
    def _face_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C, S, T) as (6, 3) arrays and the face pixels stacked (6, N, N, 3), built once:
        render looks the background up for every chunk of every frame."""
        return (np.stack([f.C for f in self.faces]), np.stack([f.S for f in self.faces]),
                np.stack([f.T for f in self.faces]), np.stack([f.pixels for f in self.faces]))

    @property
    def height(self) -> int:
        return self.image.shape[0] if self.image is not None else self.faces[0].size

    @property
    def n_pixels(self) -> int:
        """Pixels that carry radiance (used pixels of the layout)."""
        if self.layout == "latlong":
            return self.width * self.height
        if self.layout == "angular":
            return int(_angular_used_mask(self.width).sum())
        return 6 * self.faces[0].size ** 2

    def describe(self) -> str:
        if self.layout == "faces":
            n = self.faces[0].size
            return f"{LAYOUT_TITLES['faces']}, 6 faces of {n}x{n}"
        return f"{LAYOUT_TITLES[self.layout]} {self.width}x{self.height}"

    # ---------------------------------------------------------------- reference quadrature

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every used pixel as a quadrature point: the slow, obvious reference.

        Returns ``dirs`` (N, 3) float64 unit world directions of the pixel centres,
        ``solid_angle`` (N,) float64 steradians (exact per-pixel solid angles, sum 4π), and
        ``radiance`` (N, 3) float32. For the angular map, a pixel's solid angle includes the
        slivers folded into it (see the module docstring). See :meth:`iter_samples` for a
        region-by-region version that needs less memory.
        """
        parts = list(self.iter_samples())
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))

    def iter_samples(self):
        """Yield (dirs, solid_angle, radiance) like :meth:`samples`, one face or row block at
        a time (at most ~1 M pixels per part)."""
        if self.layout == "latlong":
            h, w = self.image.shape[:2]
            om_rows = latlong_row_solid_angles(w, h)
            step = max(1, (1 << 20) // w)
            for r0 in range(0, h, step):
                r1 = min(h, r0 + step)
                v = (np.arange(r0, r1) + 0.5) / h
                u = (np.arange(w) + 0.5) / w
                dirs = latlong_dir(u[None, :], v[:, None]).reshape(-1, 3)
                yield dirs, np.repeat(om_rows[r0:r1], w), self.image[r0:r1].reshape(-1, 3)
            return
        if self.layout == "angular":
            n = self.width
            quad = _angular_quadrature(n, _subquad_nodes(2.0 * np.pi / n, 4))
            om = quad.pixel_solid_angles()
            used = om > 0
            yield (angular_directions(n).reshape(-1, 3)[used], om[used],
                   self.image.reshape(-1, 3)[used])
            return
        for f in self.faces:
            n = f.size
            yield (face_directions(f, n).reshape(-1, 3), cube_texel_solid_angles(n).reshape(-1),
                   np.ascontiguousarray(f.pixels).reshape(-1, 3))

    # ---------------------------------------------------------------- lookup

    def lookup(self, dirs: np.ndarray, *, filter: str = "bilinear") -> np.ndarray:
        """Radiance seen along world directions ``dirs`` (N, 3) (unit) → (N, 3) float32.

        ``filter`` is ``"bilinear"`` (default) or ``"nearest"``. Works for every layout (render
        backgrounds, contact sheets). Cube faces are filtered within a face (edges clamp).
        """
        if filter not in ("bilinear", "nearest"):
            raise ParameterError(f"filter must be bilinear or nearest, got {filter!r}")
        sampler = texture.nearest if filter == "nearest" else texture.bilinear
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        nrm = np.linalg.norm(d, axis=1, keepdims=True)
        d = d / np.where(nrm > 0, nrm, 1.0)
        x, y, z = d[:, 0], d[:, 1], d[:, 2]
        if self.layout == "latlong":
            h, w = self.image.shape[:2]
            phi = np.mod(np.arctan2(x, -z), 2.0 * np.pi)
            theta = np.arccos(np.clip(y, -1.0, 1.0))
            px = phi / (2.0 * np.pi) * w - 0.5
            py = theta / np.pi * h - 0.5
            return sampler(self.image, px, py, wrap_x=True)
        if self.layout == "angular":
            n = self.width
            theta = np.arccos(np.clip(z, -1.0, 1.0))
            r = theta / np.pi
            st = np.hypot(x, y)
            safe = st > 1e-12
            a = np.where(safe, -r * x / np.where(safe, st, 1.0), 0.0)
            b = np.where(safe, r * y / np.where(safe, st, 1.0), np.where(z < 0, -1.0, 0.0))
            px = (a + 1.0) * n / 2.0 - 0.5
            py = (1.0 - b) * n / 2.0 - 0.5
            return sampler(self.image, px, py)
        cs, s_all, t_all, stack = self._face_table
        proj = d @ cs.T                                   # (N, 6)
        fi = np.argmax(proj, axis=1)
        ss = s_all[fi]
        ts = t_all[fi]
        dc = proj[np.arange(d.shape[0]), fi]
        a = np.einsum("ij,ij->i", d, ss) / dc
        b = np.einsum("ij,ij->i", d, ts) / dc
        n = self.faces[0].size
        px = (a + 1.0) * n / 2.0 - 0.5
        py = (b + 1.0) * n / 2.0 - 0.5
        return sampler(stack, px, py, layer=fi)


def _find_faces(folder: Path) -> dict[str, Path]:
    entries = {}
    try:
        for p in folder.iterdir():
            if p.is_file() and p.suffix.lower() in INPUT_EXTENSIONS:
                entries.setdefault(p.stem.lower(), []).append(p)
    except OSError as exc:  # an unreadable folder: one line, not a traceback
        raise InputError(f"cannot read the face folder ({exc.strerror or exc})", folder) from None
    found = {}
    missing = []
    for long, short in zip(FACE_NAMES, FACE_SHORT_NAMES):
        cands = entries.get(long, []) + entries.get(short, [])
        if not cands:
            missing.append(long)
        elif len(cands) > 1:
            names = " and ".join(sorted(c.name for c in cands))
            raise InputError(f"face folder has more than one {long} image ({names})", folder)
        else:
            found[long] = cands[0]
    if missing:
        raise InputError(f"face folder is missing {', '.join(missing)} (expected six images named "
                         "posx negx posy negy posz negz or px nx py ny pz nz)", folder)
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

    ``layout`` : one of :data:`LAYOUTS` (aliases accepted) or None/"auto" to detect it from the
    aspect ratio (2:1 lat-long, 1:1 angular, 3:4 vertical cross, 4:3 horizontal cross) or from
    a folder. ``gamma`` : decode 8-bit images with a power law instead of sRGB.
    ``sanitize`` : clamp NaN/Inf and negative pixels to 0 (counted in ``EnvMap.sanitized``)
    instead of refusing the map. Raises :class:`~prt_cli.errors.InputError` naming the file and
    the problem for a missing/unreadable file, a size that does not fit the layout, a face
    folder with a missing or differently-sized face, or invalid pixels.
    """
    lay = canonical_layout(layout)
    p = Path(path)
    if not p.exists():
        raise InputError("no such file or folder", path)
    if p.is_dir():
        if lay not in (None, "faces"):
            raise InputError(f"is a folder; --layout {lay} expects an image file "
                             "(folders are read as cube faces)", path)
        env = _load_faces(p, gamma)
    else:
        if lay == "faces":
            raise InputError("--layout faces expects a folder of six face images, got a file",
                             path)
        pixels, info = read_image_info(p, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if lay is None:
            lay = detect_layout(w, h)
            if lay is None:
                raise InputError(
                    f"cannot tell the layout of a {w}x{h} image (lat-long is 2:1, angular 1:1, "
                    "vertical cross 3:4, horizontal cross 4:3); pass --layout", path)
        _check_shape(lay, w, h, path)
        img = _rgb(pixels)
        env = EnvMap(layout=lay, path=str(p), image=img, encoding=info["encoding"],
                     files=(str(p),))
        if lay in ("vcross", "hcross"):
            env.faces = _cross_faces(img, lay, str(p))
    env.sanitized = _validate(env, sanitize)
    return env


def _check_shape(lay: str, w: int, h: int, path) -> None:
    if lay == "latlong" and w != 2 * h:
        raise InputError(f"lat-long map must be 2:1 (width = 2 x height), got {w}x{h}", path)
    if lay == "angular" and w != h:
        raise InputError(f"angular map must be square, got {w}x{h}", path)
    if lay == "vcross" and not (4 * w == 3 * h and w % 3 == 0):
        raise InputError(f"vertical cross must be 3:4 with a width divisible by 3, got {w}x{h}",
                         path)
    if lay == "hcross" and not (3 * w == 4 * h and w % 4 == 0):
        raise InputError(f"horizontal cross must be 4:3 with a width divisible by 4, got {w}x{h}",
                         path)


def _load_faces(folder: Path, gamma) -> EnvMap:
    found = _find_faces(folder)
    faces = []
    first = None
    encodings = set()
    for name in FACE_NAMES:
        fp = found[name]
        pixels, info = read_image_info(fp, gamma=gamma, unpremultiply=False)
        h, w = pixels.shape[:2]
        if h != w:
            raise InputError(f"cube face must be square, got {w}x{h}", fp)
        if first is None:
            first = (fp, w)
        elif w != first[1]:
            raise InputError(f"face is {w}x{h} but {first[0].name} is {first[1]}x{first[1]}; "
                             "all six faces must have the same size", fp)
        c, s, t = FACE_TABLE[name]
        faces.append(Face(name, _rgb(pixels), c, s, t, str(fp)))
        encodings.add(info["encoding"])
    return EnvMap(layout="faces", path=str(folder), faces=faces,
                  encoding=",".join(sorted(encodings)), files=tuple(str(found[n]) for n in FACE_NAMES))


def _regions(env: EnvMap) -> list[tuple[np.ndarray, str]]:
    """The arrays of used radiance, each with the file it came from."""
    if env.layout in ("faces", "vcross", "hcross"):
        return [(f.pixels, f.source) for f in env.faces]
    return [(env.image, env.path)]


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
    angular = env.layout == "angular"
    mask = _angular_used_mask(env.width) if angular else None
    for arr, source in _regions(env):
        data = arr[mask] if angular else arr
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
            raise InputError(f"{' and '.join(parts)} pixel(s) (radiance must be finite and "
                             ">= 0); use --sanitize to clamp them to 0", source)
        counts["nan_inf"] += n_bad
        counts["negative"] += n_neg
        fixed = np.where(np.isfinite(data), np.maximum(data, 0.0), 0.0).astype(np.float32)
        if angular:
            arr[mask] = fixed
        else:
            arr[...] = fixed
    return counts
