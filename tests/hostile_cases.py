"""The cases of tests/test_hostile.py: hostile inputs made on the fly, as an adversarial user
(or a half-finished download, a full disk, a killed CI job) would hand them to prt.

A :class:`Case` makes its inputs in an empty folder and returns the command line; the test
then holds prt to the contract of the README: exit code 2 (0 for the good inputs that must
succeed), exactly one line on stderr that names the file or the option at fault, no traceback,
and no new or changed file in the folder. Cases are grouped in classes (``Case.klass``); the
count per class is in docs/hostile.md.

Everything here is small (images of 32x16 pixels, meshes of 42 vertices): the whole suite runs
in seconds in-process through click's CliRunner.
"""

from __future__ import annotations

import io
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

#: Every case, in the order they are made.
CASES: list["Case"] = []


@dataclass
class Case:
    """One hostile (or good) input and what prt must do with it.

    make(folder, world) writes the inputs into ``folder`` and returns the command line (without
    ``prt``). ``needle`` must appear in the error line (the file or the option at fault; a
    callable gets the folder). ``exit`` is 2 for an error, 0 for a good input; a good case lists
    the ``outputs`` it must create (names relative to the folder) and may ``warn`` once.
    """

    klass: str
    name: str
    make: Callable
    needle: object = None
    exit: int = 2
    outputs: tuple = ()
    warn: str | None = None
    marks: tuple = field(default_factory=tuple)

    @property
    def id(self) -> str:
        return f"{self.klass}-{self.name}"


def case(klass, name, make, needle=None, **kw) -> Case:
    c = Case(klass, name, make, needle, **kw)
    CASES.append(c)
    return c


# --------------------------------------------------------------------------- the world

@dataclass
class World:
    """Good inputs shared by every case (made once per test session, never written to)."""

    root: Path

    def __getattr__(self, name):            # world.mesh → root/"mesh.obj" etc.
        files = {"mesh": "mesh.obj", "transport": "mesh.prt.npz", "light": "light.npz",
                 "env": "env.exr", "faces": "faces", "texture": "tex.png",
                 "mesh_ply": "mesh.ply"}
        if name in files:
            return self.root / files[name]
        raise AttributeError(name)


def make_world(root: Path) -> World:
    import trimesh

    from prt_cli import sh
    from prt_cli.formats import save_lighting, save_transport
    from prt_cli.imageio import write_image
    from prt_cli.meshio import load_mesh

    s = trimesh.creation.icosphere(subdivisions=1)
    write_obj(root / "mesh.obj", s.vertices, s.faces)
    s.export(root / "mesh.ply")
    mesh = load_mesh(root / "mesh.obj")
    a = sh.per_coeff(sh.clamped_cosine_factors(3)) / math.pi
    save_transport(root / "mesh.prt.npz", sh.eval_sh(mesh.normals, 3) * a,
                   dict(mode="unshadowed", fingerprint=mesh.fingerprint, n_faces=mesh.n_faces))
    c = np.zeros((9, 3))
    c[0] = math.sqrt(4 * math.pi)
    c[2] = 0.5
    save_lighting(root / "light.npz", c, dict(source="hostile"))
    write_image(root / "env.exr", env_pixels(32, 16))
    (root / "faces").mkdir()
    for name in ("posx", "negx", "posy", "negy", "posz", "negz"):
        (root / "faces" / f"{name}.png").write_bytes(png_bytes(8, 8))
    (root / "tex.png").write_bytes(png_bytes(8, 8))
    return World(root)


def write_obj(path, v, f, extra: str = "") -> None:
    lines = [f"v {a:.9g} {b:.9g} {c:.9g}" for a, b, c in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    Path(path).write_text(extra + "\n".join(lines) + "\n")


def env_pixels(w, h, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (0.2 + rng.random((h, w, 3))).astype(np.float32)


def display_pixels(w, h, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


def png_bytes(w, h, seed=0) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(display_pixels(w, h, seed)).save(buf, format="PNG")
    return buf.getvalue()


def jpg_bytes(w, h, seed=0) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(display_pixels(w, h, seed)).save(buf, format="JPEG", quality=90)
    return buf.getvalue()


def float_bytes(ext, w, h, tmp: Path, pixels=None) -> bytes:
    from prt_cli.imageio import write_image

    p = tmp / f".make{ext}"
    write_image(p, env_pixels(w, h) if pixels is None else pixels)
    data = p.read_bytes()
    p.unlink()
    return data


def image_bytes(ext, w, h, tmp) -> bytes:
    if ext == ".png":
        return png_bytes(w, h)
    if ext in (".jpg", ".jpeg"):
        return jpg_bytes(w, h)
    return float_bytes(ext, w, h, tmp)


# --------------------------------------------------------------------------- damaged images

def _cut(fraction):
    def damage(data: bytes) -> bytes:
        return data[:int(len(data) * fraction)]
    return damage


def _png_flip_idat(data: bytes) -> bytes:
    """Corrupt the compressed pixels (the CRC is recomputed, so only zlib notices)."""
    import zlib

    k = data.index(b"IDAT")
    n = struct.unpack(">I", data[k - 4:k])[0]
    body = bytearray(data[k + 4:k + 4 + n])
    for i in range(2, len(body), 7):
        body[i] ^= 0x5A
    crc = struct.pack(">I", zlib.crc32(b"IDAT" + bytes(body)) & 0xFFFFFFFF)
    return data[:k + 4] + bytes(body) + crc + data[k + 8 + n:]


def _png_bad_crc(data: bytes) -> bytes:
    k = data.index(b"IDAT")
    n = struct.unpack(">I", data[k - 4:k])[0]
    crc_at = k + 4 + n
    return data[:crc_at] + bytes(b ^ 0xFF for b in data[crc_at:crc_at + 4]) + data[crc_at + 4:]


def _jpg_garbled(data: bytes) -> bytes:
    """Scramble the entropy-coded data after the start-of-scan marker."""
    k = data.index(b"\xff\xda")
    body = bytearray(data)
    for i in range(k + 20, len(body) - 2, 5):
        body[i] = 0xFF if body[i] != 0xFF else 0x00
    return bytes(body)


#: (name, extension, damage): every way an image can arrive broken.
IMAGE_DAMAGE = [
    ("jpg-cut-55", ".jpg", _cut(0.55)),
    ("jpg-cut-95", ".jpg", _cut(0.95)),
    ("jpg-garbled", ".jpg", _jpg_garbled),
    ("png-cut-50", ".png", _cut(0.5)),
    ("png-bad-idat", ".png", _png_flip_idat),
    ("png-bad-crc", ".png", _png_bad_crc),
    ("png-header-only", ".png", lambda d: d[:33]),
    ("exr-cut-60", ".exr", _cut(0.6)),
    ("hdr-cut-60", ".hdr", _cut(0.6)),
    ("tif-cut-60", ".tif", _cut(0.6)),
    ("pfm-cut-60", ".pfm", _cut(0.6)),
    ("empty-png", ".png", lambda d: b""),
    ("text-as-exr", ".exr", lambda d: b"this is not an image\n"),
]


def _env_cmd(role, path: Path, d: Path, world: World) -> list:
    """The command line that reads ``path`` in ``role``."""
    if role == "project":
        return ["project", path, "-o", d / "out.npz"]
    if role == "prefilter":
        return ["prefilter", path, "-o", d / "ibl", "--size", 8, "--no-lut"]
    if role == "render-env":
        return [*_render(world, d / "out.png"), "--background", "env", "--env", path]
    if role == "bake-texture":
        return ["bake", world.mesh, "-o", d / "out.prt.npz", "--texture", path]
    if role == "render-texture":
        return [*_render(world, d / "out.png"), "--texture", path]
    if role == "export-env":
        return ["export", world.light, "--to", "gltf", "-o", d / "out.glb", "--env", path]
    raise ValueError(role)


def _render(world: World, out) -> list:
    return ["render", world.mesh, "-t", world.transport, "-l", world.light, "-o", out,
            "--width", 16, "--height", 12]


IMAGE_ROLES = ("project", "prefilter", "render-env", "bake-texture", "render-texture")


def _damaged_image(ext, damage, role):
    def make(d: Path, world: World):
        # Environment maps are 2:1 lat-longs; textures may be anything.
        data = damage(image_bytes(ext, 32, 16, d))
        p = d / f"damaged{ext}"
        p.write_bytes(data)
        return _env_cmd(role, p, d, world)
    return make


for _name, _ext, _damage in IMAGE_DAMAGE:
    for _role in IMAGE_ROLES:
        case("images", f"{_name}-{_role}", _damaged_image(_ext, _damage, _role),
             f"damaged{_ext}")


def _misnamed(content_ext, named_ext, role):
    def make(d: Path, world: World):
        p = d / f"misnamed{named_ext}"
        p.write_bytes(image_bytes(content_ext, 32, 16, d))
        return _env_cmd(role, p, d, world)
    return make


# An 8-bit display-encoded picture named as a linear format would be read as radiance.
for _content, _named in ((".png", ".exr"), (".jpg", ".exr"), (".png", ".hdr"), (".jpg", ".tif")):
    for _role in ("project", "render-texture"):
        case("images", f"{_content[1:]}-named{_named}-{_role}",
             _misnamed(_content, _named, _role), f"misnamed{_named}")


def _nan_image(role, value, ext=".exr"):
    def make(d: Path, world: World):
        px = env_pixels(32, 16)
        px[3, 5] = value
        p = d / f"bad{ext}"
        p.write_bytes(float_bytes(ext, 32, 16, d, px))
        return _env_cmd(role, p, d, world)
    return make


for _v, _vn in ((np.nan, "nan"), (np.inf, "inf"), (-1.0, "negative")):
    for _role in ("bake-texture", "render-texture", "project", "prefilter"):
        if _vn == "negative" and _role.endswith("texture"):
            continue        # an albedo texture is clipped to [0, 1]: see the good cases
        case("images", f"{_vn}-texel-{_role}", _nan_image(_role, _v), "bad.exr")


def _huge_header(role):
    def make(d: Path, world: World):
        import zlib

        def chunk(t, body):
            return (struct.pack(">I", len(body)) + t + body
                    + struct.pack(">I", zlib.crc32(t + body) & 0xFFFFFFFF))
        ihdr = struct.pack(">IIBBBBB", 200000, 100000, 8, 2, 0, 0, 0)
        data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                + chunk(b"IDAT", zlib.compress(b"\0" * 100)) + chunk(b"IEND", b""))
        (d / "huge.png").write_bytes(data)
        return _env_cmd(role, d / "huge.png", d, world)
    return make


for _role in ("project", "render-texture"):
    case("images", f"png-header-200000x100000-{_role}", _huge_header(_role), "huge.png")


# --------------------------------------------------------------------------- faces

def _face_set(damage_face: str, kind: str):
    def make(d: Path, world: World):
        f = d / "cube"
        f.mkdir()
        for name in ("posx", "negx", "posy", "negy", "posz", "negz"):
            if name == damage_face:
                continue
            (f / f"{name}.png").write_bytes(png_bytes(8, 8))
        if kind == "cut-png":
            (f / f"{damage_face}.png").write_bytes(png_bytes(8, 8)[:60])
        elif kind == "cut-jpg":
            (f / f"{damage_face}.jpg").write_bytes(jpg_bytes(64, 64)[:400])
        elif kind == "float-exr":
            (f / f"{damage_face}.exr").write_bytes(float_bytes(".exr", 8, 8, d))
        elif kind == "float-hdr":
            (f / f"{damage_face}.hdr").write_bytes(float_bytes(".hdr", 8, 8, d))
        elif kind == "empty":
            (f / f"{damage_face}.png").write_bytes(b"")
        elif kind == "nan-exr":
            px = env_pixels(8, 8)
            px[0, 0] = np.nan
            (f / f"{damage_face}.exr").write_bytes(float_bytes(".exr", 8, 8, d, px))
        elif kind == "png-as-exr":
            (f / f"{damage_face}.exr").write_bytes(png_bytes(8, 8))
        elif kind == "other-size":
            (f / f"{damage_face}.png").write_bytes(png_bytes(16, 16))
        elif kind == "not-square":
            (f / f"{damage_face}.png").write_bytes(png_bytes(8, 6))
        elif kind == "missing":
            pass
        elif kind == "twice":
            (f / f"{damage_face}.png").write_bytes(png_bytes(8, 8))
            (f / f"{damage_face}.jpg").write_bytes(jpg_bytes(8, 8))
        elif kind == "folder-named-face":
            (f / f"{damage_face}.png").mkdir()
        return ["project", f, "-o", d / "out.npz"]
    return make


_FACE_NEEDLES = {"missing": "cube", "twice": "cube", "folder-named-face": "cube"}
for _kind in ("cut-png", "cut-jpg", "float-exr", "float-hdr", "empty", "nan-exr",
              "png-as-exr", "other-size", "not-square", "missing", "twice",
              "folder-named-face"):
    for _face in ("posx", "negz"):
        case("faces", f"{_kind}-{_face}", _face_set(_face, _kind),
             _FACE_NEEDLES.get(_kind, _face))
