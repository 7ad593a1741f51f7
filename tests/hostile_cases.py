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
import json
import math
import os
import struct
import zipfile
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
                 "glossy": "mesh.glossy.prt.npz",
                 "env": "env.exr", "faces": "faces", "texture": "tex.png",
                 "mesh_ply": "mesh.ply", "faces_exr": "faces_exr", "mip0": "ibl/mip0"}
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
    _bake_glossy(root / "mesh.obj", root / "mesh.glossy.prt.npz")
    write_image(root / "env.exr", env_pixels(32, 16))
    (root / "faces").mkdir()
    for name in ("posx", "negx", "posy", "negy", "posz", "negz"):
        (root / "faces" / f"{name}.png").write_bytes(png_bytes(8, 8))
    (root / "tex.png").write_bytes(png_bytes(8, 8))
    _layout_maps(root)
    return World(root)


#: Maps in every other layout prt reads (file name: (width, height)), made from one sky.
LAYOUT_MAPS = {"angular.exr": (16, 16), "vcross.exr": (12, 16), "hcross.exr": (16, 12)}


def _layout_maps(root: Path) -> None:
    """An angular map, both crosses, EXR faces and prefilter's own output (``ibl/mip0``, a
    folder of faces), as a user hands them to prefilter and export --env."""
    from click.testing import CliRunner

    from prt_cli.cli import cli
    from prt_cli.envmap import EnvMap
    from prt_cli.imageio import write_image

    def sky(d):
        return np.stack([0.5 + 0.4 * d[..., 1], 0.6 + 0.2 * d[..., 0], 0.7 + 0.1 * d[..., 2]],
                        axis=-1).astype(np.float32)

    for name, (w, h) in LAYOUT_MAPS.items():
        env = EnvMap(name.split(".")[0], name, image=np.zeros((h, w, 3), np.float32))
        for region in env.regions():
            region.pixels[...] = sky(region.directions())
        write_image(root / name, env.image)
    (root / "faces_exr").mkdir()
    for name in ("posx", "negx", "posy", "negy", "posz", "negz"):
        write_image(root / "faces_exr" / f"{name}.exr", env_pixels(8, 8))
    res = CliRunner().invoke(cli, ["-q", "prefilter", str(root / "env.exr"), "-o",
                                   str(root / "ibl"), "--size", "8", "--no-lut"],
                             prog_name="prt")
    assert res.exit_code == 0, res.output


def _bake_glossy(mesh, out) -> None:
    """A small glossy transport (--mode glossy), through the CLI as a user makes it."""
    from click.testing import CliRunner

    from prt_cli.cli import cli

    res = CliRunner().invoke(cli, ["-q", "bake", str(mesh), "-o", str(out), "--mode", "glossy",
                                   "--bands", "3", "--samples", "16"], prog_name="prt")
    assert res.exit_code == 0, res.output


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
    for _role in ("bake-texture", "render-texture", "project", "prefilter", "export-env"):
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


# --------------------------------------------------------------------------- meshes

#: (name, file name, content): meshes no loader should accept.
BAD_MESHES = [
    ("obj-index-beyond-int64", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"),
    ("obj-index-huge", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9223372036854775807\n"),
    ("obj-index-zero", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
    ("obj-index-out-of-range", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"),
    ("obj-negative-out-of-range", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n"),
    ("obj-nan-vertex", "m.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj-inf-vertex", "m.obj", "v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj-1e300-vertex", "m.obj", "v 1e300 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj-empty", "m.obj", ""),
    ("obj-no-faces", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("obj-two-corners", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"),
    ("obj-two-coords", "m.obj", "v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
    ("obj-word-index", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 two 3\n"),
    ("obj-binary", "m.obj", bytes(range(256)) * 8),
    ("obj-degenerate-only", "m.obj", "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"),
    ("ply-truncated", "m.ply", None),
    ("ply-claims-1e12-vertices", "m.ply",
     "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
     "property float y\nproperty float z\nelement face 1\nproperty list uchar int "
     "vertex_indices\nend_header\n"),
    ("ply-garbage", "m.ply", b"ply\n\x00\xff\x13 nonsense"),
    ("stl-truncated", "m.stl", None),
    ("stl-claims-1e9-triangles", "m.stl", b"\0" * 80 + struct.pack("<I", 10 ** 9) + b"\0" * 100),
    ("glb-garbage", "m.glb", b"glTF\x02\x00\x00\x00" + b"\xff" * 40),
    ("glb-huge-json-length", "m.glb",
     b"glTF" + struct.pack("<II", 2, 64) + struct.pack("<I", 2 ** 31) + b"JSON" + b"{}"),
    ("off-empty", "m.off", ""),
    ("unknown-extension", "m.xyz", "v 0 0 0\n"),
]


def _bad_mesh(fname, content, name):
    def make(d: Path, world: World):
        p = d / fname
        if name == "ply-truncated":
            data = world.mesh_ply.read_bytes()
            p.write_bytes(data[:len(data) * 2 // 3])
        elif name == "stl-truncated":
            import trimesh

            buf = trimesh.creation.icosphere(subdivisions=1).export(file_type="stl")
            p.write_bytes(buf[:len(buf) // 2])
        elif name.startswith("mtl-texture"):
            (d / "m.mtl").write_text("newmtl skin\nmap_Kd skin.exr\n" if name.endswith("nan")
                                     else "newmtl skin\nmap_Kd skin.png\n")
            if name.endswith("nan"):
                px = env_pixels(4, 4)
                px[1, 1] = np.nan
                (d / "skin.exr").write_bytes(float_bytes(".exr", 4, 4, d, px))
            else:
                (d / "skin.png").write_bytes(png_bytes(8, 8)[:50])
            p.write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
                         "usemtl skin\nf 1/1 2/2 3/3\n")
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        return ["bake", p, "-o", d / "out.prt.npz"]
    return make


for _name, _fname, _content in BAD_MESHES:
    case("meshes", _name, _bad_mesh(_fname, _content, _name), _fname)
# A texture the .mtl names is optional (a missing one is common in downloaded models): a
# damaged or NaN one is one warning naming it, and the material colour is used.
for _name in ("mtl-texture-damaged", "mtl-texture-nan"):
    case("meshes", _name, _bad_mesh("m.obj", None, _name), exit=0, outputs=("out.prt.npz",),
         warn="skin.")


def _render_bad_mesh(content):
    def make(d: Path, world: World):
        (d / "m.obj").write_text(content)
        return ["render", d / "m.obj", "-t", world.transport, "-l", world.light,
                "-o", d / "o.png", "--width", 8, "--height", 8]
    return make


case("meshes", "render-obj-index-beyond-int64",
     _render_bad_mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"), "m.obj")
case("meshes", "render-obj-nan", _render_bad_mesh("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
     "m.obj")


# --------------------------------------------------------------------------- sidecars

def _npz(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, arr in members.items():
            b = io.BytesIO()
            np.lib.format.write_array(b, np.asanyarray(arr), allow_pickle=True)
            zf.writestr(f"{name}.npy", b.getvalue())
    return buf.getvalue()


def _lighting_members(**over):
    c = np.zeros((9, 3), np.float32)
    c[0] = 3.5
    m = {"format": np.array("prt-lighting"), "version": np.array(2), "bands": np.array(3),
         "coeffs": c, "convention": np.array("prt-sh-v1")}
    m.update(over)
    return {k: v for k, v in m.items() if v is not None}


def _transport_members(world, **over):
    from prt_cli.formats import read_npz

    m = dict(read_npz(world.transport))
    m.update(over)
    return {k: v for k, v in m.items() if v is not None}


def _forged_header() -> bytes:
    """A member whose .npy header announces 10¹² float32 values and holds a few bytes."""
    hdr = "{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000000,), }"
    hdr = hdr + " " * (63 - len(hdr) % 64) + "\n"
    npy = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(hdr)) + hdr.encode() + b"\0" * 64
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("format.npy", _npy(np.array("prt-lighting")))
        zf.writestr("version.npy", _npy(np.array(2)))
        zf.writestr("coeffs.npy", npy)
    return buf.getvalue()


def _npy(a) -> bytes:
    b = io.BytesIO()
    np.lib.format.write_array(b, a)
    return b.getvalue()


def _plain_zip() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("README.txt", "hello")
    return buf.getvalue()


def _empty_zip() -> bytes:
    buf = io.BytesIO()
    zipfile.ZipFile(buf, "w").close()
    return buf.getvalue()


LIGHTING_NPZ = {
    "foreign": lambda w: _npz({"x": np.arange(3)}),
    "version-abc": lambda w: _npz(_lighting_members(version=np.array("abc"))),
    "version-bytes": lambda w: _npz(_lighting_members(version=np.array(b"2"))),
    "version-2.5": lambda w: _npz(_lighting_members(version=np.array(2.5))),
    "version-nan": lambda w: _npz(_lighting_members(version=np.array(np.nan))),
    "version-array": lambda w: _npz(_lighting_members(version=np.array([2, 2]))),
    "version-0": lambda w: _npz(_lighting_members(version=np.array(0))),
    "version-99": lambda w: _npz(_lighting_members(version=np.array(99))),
    "no-version": lambda w: _npz(_lighting_members(version=None)),
    "format-bytes": lambda w: _npz(_lighting_members(format=np.array(b"prt-lighting"))),
    "format-array": lambda w: _npz(_lighting_members(format=np.array(["prt-lighting"] * 2))),
    "format-other": lambda w: _npz(_lighting_members(format=np.array("prt-transport"))),
    "bands-nan": lambda w: _npz(_lighting_members(bands=np.array(np.nan))),
    "bands-text": lambda w: _npz(_lighting_members(bands=np.array("three"))),
    "bands-wrong": lambda w: _npz(_lighting_members(bands=np.array(5))),
    "convention-int": lambda w: _npz(_lighting_members(convention=np.array(7))),
    "coeffs-text": lambda w: _npz(_lighting_members(coeffs=np.array([["a", "b", "c"]] * 9))),
    "coeffs-complex": lambda w: _npz(_lighting_members(coeffs=np.ones((9, 3), complex))),
    "coeffs-nan": lambda w: _npz(_lighting_members(coeffs=np.full((9, 3), np.nan, np.float32))),
    "coeffs-1d": lambda w: _npz(_lighting_members(coeffs=np.ones(9, np.float32))),
    "coeffs-10-rows": lambda w: _npz(_lighting_members(coeffs=np.ones((10, 3), np.float32))),
    "coeffs-missing": lambda w: _npz(_lighting_members(coeffs=None)),
    "coeffs-pickled": lambda w: _npz(_lighting_members(coeffs=np.array([{"a": 1}], object))),
    "header-1e12-floats": lambda w: _forged_header(),
    "plain-zip": lambda w: _plain_zip(),
    "empty-zip": lambda w: _empty_zip(),
    "truncated": lambda w: w.light.read_bytes()[:200],
    "text": lambda w: b"just some text\n",
    "empty": lambda w: b"",
}


TRANSPORT_NPZ = {
    "n-vertices-text": lambda w: _npz(_transport_members(w, n_vertices=np.array("three"))),
    "fingerprint-int": lambda w: _npz(_transport_members(w, fingerprint=np.array(7))),
    "bands-nan": lambda w: _npz(_transport_members(w, bands=np.array(np.nan))),
    "kind-unknown": lambda w: _npz(_transport_members(w, kind=np.array("sparkly"))),
    "kind-bytes": lambda w: _npz(_transport_members(w, kind=np.array(b"diffuse"))),
    "transport-nan": lambda w: _npz(_transport_members(
        w, transport=np.full((42, 9), np.nan, np.float32))),
    "transport-3d": lambda w: _npz(_transport_members(w, transport=np.ones((2, 2, 2, 2)))),
    "version-abc": lambda w: _npz(_transport_members(w, version=np.array("abc"))),
    # a glossy transport whose transfer matrices are damaged
    "glossy-visibility-nan": lambda w: _npz(_glossy_members(w, "nan")),
    "glossy-visibility-shape": lambda w: _npz(_glossy_members(w, "shape")),
    "glossy-visibility-missing": lambda w: _npz(_glossy_members(w, "missing")),
}


def _glossy_members(w, damage):
    from prt_cli.formats import read_npz

    m = dict(read_npz(w.glossy))
    if damage == "nan":
        m["visibility"] = np.full_like(m["visibility"], np.nan)
    elif damage == "shape":
        m["visibility"] = m["visibility"][:, :5]
    else:
        del m["visibility"]
    return m


def _sidecar_info(data_fn, name, quiet):
    def make(d: Path, world: World):
        p = d / name
        p.write_bytes(data_fn(world))
        return (["-q"] if quiet else []) + ["info", p]
    return make


def _sidecar_render(data_fn, name, as_transport):
    def make(d: Path, world: World):
        p = d / name
        p.write_bytes(data_fn(world))
        args = _render(world, d / "o.png")
        args[args.index("-t" if as_transport else "-l") + 1] = p
        return args
    return make


for _k, _fn in LIGHTING_NPZ.items():
    case("sidecars", f"lighting-{_k}-info-q", _sidecar_info(_fn, "l.npz", True), "l.npz")
    case("sidecars", f"lighting-{_k}-render", _sidecar_render(_fn, "l.npz", False), "l.npz")
for _k, _fn in TRANSPORT_NPZ.items():
    case("sidecars", f"transport-{_k}-info-q", _sidecar_info(_fn, "t.prt.npz", True),
         "t.prt.npz")
    case("sidecars", f"transport-{_k}-render", _sidecar_render(_fn, "t.prt.npz", True),
         "t.prt.npz")
case("sidecars", "foreign-npz-info", _sidecar_info(LIGHTING_NPZ["foreign"], "f.npz", False),
     "f.npz")


TEXT_SIDECARS = {
    # prt's JSON lighting
    "json-ragged": ("l.json", json.dumps({"format": "prt-lighting", "coeffs": [[1, 2, 3], [1, 2]]})),
    "json-words": ("l.json", json.dumps({"format": "prt-lighting", "coeffs": [["a", "b", "c"]]})),
    "json-nan": ("l.json", '{"format": "prt-lighting", "coeffs": [[NaN, 0, 0]]}'),
    "json-1e999": ("l.json", '{"format": "prt-lighting", "coeffs": [[1e999, 0, 0]]}'),
    "json-list": ("l.json", "[1, 2, 3]"),
    "json-truncated": ("l.json", '{"format": "prt-lighting", "coeffs": [[1, '),
    "json-deep": ("l.json", "[" * 100000 + "]" * 100000),
    "json-not-utf8": ("l.json", b'{"format": "\xff\xfe"}'),
    "json-coeffs-object": ("l.json", json.dumps({"format": "prt-lighting", "coeffs": {"a": 1}})),
    "json-empty": ("l.json", ""),
    "threejs-short-sh": ("p.json", json.dumps({"metadata": {"version": 4.6},
                                                "object": {"type": "LightProbe", "sh": [1, 2]}})),
    # GAMES202 text files
    "light-txt-empty": ("light.txt", ""),
    "light-txt-nan": ("light.txt", "nan nan nan\n" * 9),
    "light-txt-two-columns": ("light.txt", "1 2\n" * 9),
    "light-txt-eight-rows": ("light.txt", "1 2 3\n" * 8),
    "light-txt-words": ("light.txt", "one two three\n" * 9),
    "light-txt-not-utf8": ("light.txt", b"\xff\xfe 1 2\n"),
    "light-txt-1e999": ("light.txt", "1e999 0 0\n" * 9),
    "transport-txt-ragged": ("transport.txt", "3\n1 2 3 4 5 6 7 8 9\n1 2 3\n"),
    # other files prt info reads
    "glb-garbage": ("m.glb", b"glTF\x02\x00\x00\x00garbage"),
    "ply-garbage": ("m.ply", b"ply\nformat ascii 1.0\nelement vertex -5\nend_header\n"),
    "unity-json-short": ("u.json", json.dumps({"format": "prt-unity-sh", "coefficients": [1]})),
}


def _text_sidecar(fname, content, quiet):
    def make(d: Path, world: World):
        p = d / fname
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        return (["-q"] if quiet else []) + ["info", p]
    return make


for _k, (_fname, _content) in TEXT_SIDECARS.items():
    case("sidecars", f"{_k}-info-q", _text_sidecar(_fname, _content, True), _fname)
    if _k.startswith(("json-ragged", "json-words", "light-txt-empty", "light-txt-nan")):
        case("sidecars", f"{_k}-info", _text_sidecar(_fname, _content, False), _fname)


# --------------------------------------------------------------------------- options

def _opt(cmd, extra, needle):
    def make(d: Path, world: World):
        if cmd == "project":
            return ["project", world.env, "-o", d / "out.npz", *extra]
        if cmd == "render":
            return [*_render(world, d / "out.png"), *extra]
        if cmd == "render-glossy":
            args = _render(world, d / "out.png")
            args[args.index("-t") + 1] = world.glossy
            return [*args, *extra]
        if cmd == "bake":
            return ["bake", world.mesh, "-o", d / "out.prt.npz", *extra]
        if cmd == "sky":
            return ["sky", "-o", d / "sky.exr", "--width", 16, *extra]
        if cmd == "prefilter":
            return ["prefilter", world.env, "-o", d / "ibl", "--size", 8, *extra]
        if cmd == "view":
            return ["view", world.mesh, "-t", world.transport, "-l", world.light,
                    "-o", d / "site", *extra]
        if cmd == "export":
            return ["export", world.light, "--to", "gltf", "-o", d / "out.glb", *extra]
        if cmd == "export-threejs":
            return ["export", world.light, "--to", "threejs", "-o", d / "p.json", *extra]
        if cmd == "export-mesh":
            return ["export", world.mesh, "-t", world.transport, "-o", d / "m.glb", *extra]
        if cmd == "export-games202":
            return ["export", world.mesh, "-t", world.transport, "-o", d / "transport.txt",
                    *extra]
        if cmd == "export-ply":
            return ["export", world.mesh, "-t", world.transport, "-l", world.light, "-o",
                    d / "m.ply", *extra]
        raise ValueError(cmd)
    return make


BAD_OPTIONS = [
    ("project", ["--preview", "p.png", "--preview-width", 10 ** 9], "--preview-width"),
    ("project", ["--preview", "p.png", "--preview-width", 0], "--preview-width"),
    ("project", ["--preview", "p.png", "--preview-width", -4], "--preview-width"),
    ("project", ["--compare", "c.png", "--preview-width", 10 ** 6], "--preview-width"),
    ("project", ["--bands", 0], "--bands"),
    ("project", ["--bands", 33], "--bands"),
    ("project", ["--bands", 10 ** 20], "--bands"),
    ("project", ["--scale", "inf"], "--scale"),
    ("project", ["--scale", "nan"], "--scale"),
    ("project", ["--scale", 0], "--scale"),
    ("project", ["--exposure", "1e308"], "--exposure"),
    ("project", ["--exposure", "nan"], "--exposure"),
    ("project", ["--window", "hann", "--window-strength", 0], "--window-strength"),
    ("project", ["--window", "hann", "--window-strength", "nan"], "--window-strength"),
    ("project", ["--gamma", 0], "--gamma"),
    ("project", ["--gamma", "nan"], "--gamma"),
    ("project", ["--lights", -1], "--lights"),
    ("project", ["--lights", 10 ** 9], "--lights"),
    ("project", ["--rotate", "1,2"], "--rotate"),
    ("project", ["--rotate", "y:nan"], "--rotate"),
    ("project", ["--rotate", "quat:0,0,0,0"], "--rotate"),
    ("project", ["--rotate", "axis:0,0,0,90"], "--rotate"),
    ("render", ["--width", 0], "--width"),
    ("render", ["--width", 10 ** 6], "--width"),
    ("render", ["--height", 10 ** 7], "--height"),
    ("render", ["--spp", 0], "--spp"),
    ("render", ["--spp", 10 ** 9], "--spp"),
    ("render", ["--frames", 0], "--frames"),
    ("render", ["--frames", 10 ** 9], "--frames"),
    ("render", ["--light-samples", 10 ** 9], "--light-samples"),
    ("render", ["--fov", 0], "--fov"),
    ("render", ["--fov", 180], "--fov"),
    ("render", ["--fov", "nan"], "--fov"),
    ("render", ["--exposure", 1000], "--exposure"),
    ("render", ["--camera-origin", "1e300,0,0"], "--camera-origin"),
    ("render", ["--camera-origin", "nan,0,0"], "--camera-origin"),
    ("render", ["--camera-origin", "0,0,0", "--camera-target", "0,0,0"], "--camera-origin"),
    ("render", ["--camera-origin", "0,5,0", "--camera-target", "0,0,0"], "--camera-up"),
    ("render", ["--camera-up", "0,0,0"], "--camera-up"),
    ("render", ["--camera-target", "1e300,1e300,1e300"], "--camera-target"),
    ("render", ["--threads", 0], "--threads"),
    ("render", ["--threads", 10 ** 6], "--threads"),
    ("render", ["--spin-axis", "0,0,0", "--frames", 2], "--spin-axis"),
    ("render", ["--albedo", "nan,0,0"], "--albedo"),
    ("render", ["--background", "color:1,2"], "--background"),
    ("bake", ["--samples", 0, "--mode", "shadowed"], "--samples"),
    ("bake", ["--samples", 10 ** 12, "--mode", "shadowed"], "--samples"),
    ("bake", ["--bounces", -1, "--mode", "interreflected"], "--bounces"),
    ("bake", ["--bounces", 10 ** 6, "--mode", "interreflected"], "--bounces"),
    ("bake", ["--bands", 33], "--bands"),
    ("bake", ["--threads", 0], "--threads"),
    ("bake", ["--albedo", "nan,0,0"], "--albedo"),
    ("bake", ["--albedo", "2,0,0"], "--albedo"),
    ("sky", ["--width", 0], "--width"),
    ("sky", ["--width", 10 ** 7], "--width"),
    ("sky", ["--turbidity", 0], "--turbidity"),
    ("sky", ["--sun-elevation", 91], "--sun-elevation"),
    ("sky", ["--lighting", "l.npz", "--bands", 0], "--bands"),
    ("prefilter", ["--size", 10 ** 6], "--size"),
    ("prefilter", ["--levels", 100], "--levels"),
    ("prefilter", ["--lut-size", 10 ** 6], "--lut-size"),
    ("prefilter", ["--lut-size", 0], "--lut-size"),
    ("prefilter", ["--roughness", "0,2"], "--roughness"),
    ("view", ["--width", 10 ** 6], "--width"),
    ("view", ["--port", 70000, "--serve"], "--port"),
    ("export", ["--specular-size", 10 ** 6, "--env", "ENV"], "--specular-size"),
    ("export", ["--bands", 0], "--bands"),
    # glossy PRT's options
    ("bake", ["--mode", "glossy", "--bands", 9], "--bands"),
    ("bake", ["--mode", "glossy", "--compress", "0:8"], "--compress"),
    ("bake", ["--mode", "glossy", "--compress", "abc"], "--compress"),
    ("bake", ["--mode", "glossy", "--compress", "100000000:8"], "--compress"),
    ("bake", ["--compress", "64:8"], "--compress"),
    ("render-glossy", ["--specular", "nan,0,0"], "--specular"),
    ("render-glossy", ["--specular", "2,0,0"], "--specular"),
    ("render-glossy", ["--exponent", 0], "--exponent"),
    ("render-glossy", ["--exponent", "1e9"], "--exponent"),
    ("render-glossy", ["--exponent", "shiny"], "--exponent"),
    # options given to an export they do nothing for (each was dropped in silence)
    ("export-threejs", ["--specular-levels", 3], "--specular-levels"),
    ("export-threejs", ["--specular-size", 64], "--specular-size"),
    # (old spellings of --gamma and --layout: the message teaches the one spelling)
    ("export-threejs", ["--env-gamma", 2.2], "--gamma applies to --env"),
    ("export-threejs", ["--env-layout", "angular"], "--layout applies to --env"),
    ("export-threejs", ["--gamma", 2.2], "--gamma applies to --env"),
    ("export-threejs", ["--sanitize"], "--sanitize"),
    ("export-threejs", ["--env", "ENV"], "--env"),
    ("export-threejs", ["--exposure", 1], "--exposure"),
    ("export-mesh", ["--bands", 2], "--bands"),
    ("export-mesh", ["--equirect"], "--equirect"),
    ("export-mesh", ["--exposure", 2], "--exposure"),
    ("export-mesh", ["--rotate", "y:30"], "--rotate"),
    ("export-ply", ["--env", "ENV"], "--env"),
    ("export-ply", ["--specular-levels", 2], "--specular-levels"),
    ("export-games202", ["-l", "LIGHT"], "--light"),
]


def _bad_option(cmd, extra, needle):
    make = _opt(cmd, extra, needle)

    def with_env(d, world):
        args = make(d, world)
        return [world.env if a == "ENV" else world.light if a == "LIGHT" else
                (d / a if a in ("p.png", "c.png", "l.npz") else a) for a in args]
    return with_env


for _i, (_cmd, _extra, _needle) in enumerate(BAD_OPTIONS):
    _label = "-".join(str(x).lstrip("-").replace(",", "_").replace(".", "_")
                      for x in _extra if x not in ("p.png", "c.png", "l.npz", "ENV", "LIGHT"))[:48]
    case("options", f"{_cmd}-{_label}", _bad_option(_cmd, _extra, _needle), _needle)


# --------------------------------------------------------------------------- paths

LONG = "a" * 249       # fits NAME_MAX (255) alone, not with prt's temporary prefix and suffix


def _path_case(kind):
    def make(d: Path, world: World):
        if kind == "loop-input-project":
            os.symlink("loop.exr", d / "loop.exr")
            return ["project", d / "loop.exr", "-o", d / "out.npz"]
        if kind == "loop-input-bake":
            os.symlink("loop.obj", d / "loop.obj")
            return ["bake", d / "loop.obj", "-o", d / "out.prt.npz"]
        if kind == "loop-input-info":
            os.symlink("loop.npz", d / "loop.npz")
            return ["info", d / "loop.npz"]
        if kind == "loop-input-render-light":
            os.symlink("loop.npz", d / "loop.npz")
            args = _render(world, d / "o.png")
            args[args.index("-l") + 1] = d / "loop.npz"
            return args
        if kind == "loop-output-project":
            os.symlink("loop.npz", d / "loop.npz")
            return ["project", world.env, "-o", d / "loop.npz"]
        if kind == "loop-output-render":
            os.symlink("loop.png", d / "loop.png")
            return _render(world, d / "loop.png")
        if kind == "loop-folder-output":
            os.symlink("sub", d / "sub")
            return ["project", world.env, "-o", d / "sub" / "out.npz"]
        if kind == "long-output-project":
            return ["project", world.env, "-o", d / f"{LONG}.npz"]
        if kind == "long-output-bake":
            return ["bake", world.mesh, "-o", d / f"{LONG[:245]}.prt.npz"]
        if kind == "long-output-render":
            return _render(world, d / f"{LONG}.png")
        if kind == "long-output-sky":
            return ["sky", "-o", d / f"{LONG}.exr", "--width", 16]
        if kind == "long-output-turntable":
            return [*_render(world, d / f"{LONG[:246]}.png"), "--frames", 2]
        if kind == "long-output-preview":
            return ["project", world.env, "-o", d / "out.npz", "--preview", d / f"{LONG}.png"]
        if kind == "long-output-gif":
            return [*_render(world, d / f"{LONG[:240]}.png"), "--frames", 2, "--gif"]
        if kind == "name-too-long-itself":
            return ["project", world.env, "-o", d / ("b" * 300 + ".npz")]
        if kind == "long-input-name":
            return ["project", d / ("c" * 300 + ".exr"), "-o", d / "out.npz"]
        if kind == "output-is-folder":
            (d / "out.npz").mkdir()
            return ["project", world.env, "-o", d / "out.npz"]
        if kind == "output-folder-missing":
            return ["project", world.env, "-o", d / "nope" / "out.npz"]
        if kind == "output-folder-missing-and-map-bad":
            # the folder -o needs is made, and removed again when the run fails
            (d / "bad.exr").write_bytes(b"not an image")
            return ["project", d / "bad.exr", "-o", d / "nope" / "deeper" / "out.npz"]
        if kind == "output-under-a-file":
            (d / "file").write_text("x")
            return ["project", world.env, "-o", d / "file" / "out.npz"]
        if kind == "input-under-a-file":
            (d / "file").write_text("x")
            return ["project", d / "file" / "env.exr", "-o", d / "out.npz"]
        if kind == "output-empty":
            return ["project", world.env, "-o", ""]
        if kind == "output-equals-input":
            (d / "env.exr").write_bytes(world.env.read_bytes())
            return ["sky", "-o", d / "env.exr", "--width", 16, "--lighting", d / "env.exr"]
        if kind == "newline-input-damaged":
            (d / "bad\nname.png").write_bytes(b"")
            return ["project", d / "bad\nname.png", "-o", d / "out.npz"]
        if kind == "newline-input-missing":
            return ["bake", d / "no\nsuch.obj", "-o", d / "out.prt.npz"]
        if kind == "newline-output-folder":
            return ["project", world.env, "-o", d / "new\nline" / "out.npz"]
        if kind == "newline-sidecar":
            (d / "l\n.npz").write_bytes(b"not a zip")
            return ["info", d / "l\n.npz"]
        if kind == "tab-and-escape-name":
            (d / "a\tb\x1b[31m.npz").write_bytes(b"not a zip")
            return ["info", d / "a\tb\x1b[31m.npz"]
        if kind == "not-utf8-damaged":
            p = os.fsdecode(os.fsencode(str(d)) + b"/bad\xff.png")
            Path(p).write_bytes(b"\x89PNG junk")
            return ["project", p, "-o", d / "out.npz"]
        if kind == "fifo-input-info":
            os.mkfifo(d / "pipe.npz")
            return ["info", d / "pipe.npz"]
        if kind == "fifo-input-project":
            os.mkfifo(d / "pipe.exr")
            return ["project", d / "pipe.exr", "-o", d / "out.npz"]
        if kind == "fifo-input-bake":
            os.mkfifo(d / "pipe.obj")
            return ["bake", d / "pipe.obj", "-o", d / "out.prt.npz"]
        if kind == "fifo-input-light":
            os.mkfifo(d / "pipe.npz")
            args = _render(world, d / "o.png")
            args[args.index("-l") + 1] = d / "pipe.npz"
            return args
        if kind == "dev-zero-input-info":
            return ["info", "/dev/zero"]
        if kind == "dev-zero-input-bake":
            return ["bake", "/dev/zero", "-o", d / "out.prt.npz"]
        if kind == "folder-as-light":
            (d / "l.npz").mkdir()
            args = _render(world, d / "o.png")
            args[args.index("-l") + 1] = d / "l.npz"
            return args
        if kind == "gif-target-is-folder":
            (d / "f_0000.png").write_bytes(b"earlier run")
            (d / "f.gif").mkdir()
            return [*_render(world, d / "f.png"), "--frames", 2, "--gif"]
        if kind == "sheet-target-is-folder":
            (d / "f_0001.png").write_bytes(b"earlier run")
            (d / "f_sheet.png").mkdir()
            return [*_render(world, d / "f.png"), "--frames", 2, "--sheet"]
        if kind == "frame-target-is-folder":
            (d / "f_0000.png").write_bytes(b"earlier run")
            (d / "f_0001.png").mkdir()
            return [*_render(world, d / "f.png"), "--frames", 2]
        if kind == "loop-output-prefilter":
            os.symlink("ibl", d / "ibl")
            return ["prefilter", world.env, "-o", d / "ibl", "--size", 8]
        if kind == "long-output-export":
            return ["export", world.light, "--to", "threejs", "-o", d / f"{LONG}.json"]
        if kind == "preview-equals-output":
            return ["project", world.env, "-o", d / "o.npz", "--preview", d / "o.npz"]
        raise ValueError(kind)
    return make


PATH_CASES = {
    "loop-input-project": "loop.exr", "loop-input-bake": "loop.obj",
    "loop-input-info": "loop.npz", "loop-input-render-light": "loop.npz",
    "loop-output-project": "loop.npz", "loop-output-render": "loop.png",
    "loop-folder-output": "sub",
    "long-output-project": LONG, "long-output-bake": LONG[:245],
    "long-output-render": LONG, "long-output-sky": LONG,
    "long-output-turntable": LONG[:246], "long-output-preview": LONG,
    "long-output-gif": LONG[:240],
    "name-too-long-itself": "bbbb", "long-input-name": "cccc",
    "output-is-folder": "out.npz", "output-folder-missing-and-map-bad": "bad.exr",
    "output-under-a-file": "file", "input-under-a-file": "file",
    "output-empty": "output", "output-equals-input": "env.exr",
    "newline-input-damaged": "bad\\nname.png", "newline-input-missing": "no\\nsuch.obj",
    "newline-sidecar": "l\\n.npz",
    "tab-and-escape-name": "a\\tb\\x1b[31m.npz", "not-utf8-damaged": "bad\\xff.png",
    "fifo-input-info": "pipe.npz", "fifo-input-project": "pipe.exr",
    "fifo-input-bake": "pipe.obj", "fifo-input-light": "pipe.npz",
    "dev-zero-input-info": "/dev/zero", "dev-zero-input-bake": "/dev/zero",
    "folder-as-light": "l.npz",
    "gif-target-is-folder": "f.gif", "sheet-target-is-folder": "f_sheet.png",
    "frame-target-is-folder": "f_0001.png", "preview-equals-output": "o.npz",
    "loop-output-prefilter": "ibl", "long-output-export": LONG,
}

for _kind, _needle in PATH_CASES.items():
    case("paths", _kind, _path_case(_kind), _needle)
# Every -o makes the folder it names (as mkdir -p), also one with a newline in its name.
case("paths", "output-folder-missing", _path_case("output-folder-missing"), exit=0,
     outputs=("nope", "nope/out.npz"))
case("paths", "newline-output-folder", _path_case("newline-output-folder"), exit=0,
     outputs=("new\nline", "new\nline/out.npz"))


# --------------------------------------------------------------------------- multi-file outputs
# A prefiltered mip chain, a viewer site, a turntable: many files written all or nothing. A
# folder where one of them goes, a file (or a dangling symlink) where one of their folders
# goes: refused before any work, the old output kept whole.

FACE_FILES = ("posx", "negx", "posy", "negy", "posz", "negz")


def _prefilter_into(d: Path, world: World, *extra) -> list:
    return ["prefilter", world.env, "-o", d / "ibl", "--size", 4, "--no-lut", *extra]


def _old_prefilter_output(d: Path, world: World) -> None:
    """An earlier run's output in d/ibl (what a re-run must keep whole when it is refused)."""
    from click.testing import CliRunner

    from prt_cli.cli import cli

    # another rotation than the re-run's: its bytes differ from what the re-run would write
    res = CliRunner().invoke(cli, ["-q", *map(str, _prefilter_into(d, world, "--rotate", "y:90"))],
                             prog_name="prt")
    assert res.exit_code == 0, res.output


def _earlier_site(d: Path) -> Path:
    """A folder holding an earlier viewer's files (small stand-ins: only the names matter)."""
    from prt_cli.viewer import SITE_FILES

    site = d / "site"
    site.mkdir()
    for name in SITE_FILES:
        (site / name).write_bytes(b"an earlier viewer")
    return site


def _site_files() -> tuple:
    from prt_cli.viewer import SITE_FILES

    return SITE_FILES


def _view_into(d: Path, world: World) -> list:
    return ["view", world.mesh, "-t", world.transport, "-l", world.light, "-o", d / "site",
            "--width", 16, "--height", 12]


def _output_case(kind):
    def make(d: Path, world: World):
        ibl = d / "ibl"
        if kind == "prefilter-manifest-is-folder":
            (ibl / "prefilter.json").mkdir(parents=True)
        elif kind == "prefilter-lut-is-folder":
            (ibl / "brdf_lut.exr").mkdir(parents=True)
            return _prefilter_into(d, world)[:-1]               # with the table
        elif kind == "prefilter-face-is-folder":
            (ibl / "mip1" / "negz.exr").mkdir(parents=True)
        elif kind == "prefilter-level-is-file":
            ibl.mkdir()
            (ibl / "mip2").write_bytes(b"not a folder")
        elif kind == "prefilter-level-dangling-symlink":
            ibl.mkdir()
            os.symlink("nowhere", ibl / "mip0")
        elif kind == "prefilter-latlong-level-is-folder":
            (ibl / "mip1.exr").mkdir(parents=True)
            return [*_prefilter_into(d, world), "--output-layout", "latlong"]
        elif kind == "prefilter-old-output-kept":
            _old_prefilter_output(d, world)
            (ibl / "mip1" / "posy.exr").unlink()
            (ibl / "mip1" / "posy.exr").mkdir()
        elif kind == "prefilter-output-under-a-file":
            (d / "file").write_text("x")
            return ["prefilter", world.env, "-o", d / "file" / "ibl", "--size", 4]
        elif kind == "prefilter-parent-missing":
            return ["prefilter", world.env, "-o", d / "nope" / "ibl", "--size", 4]
        elif kind == "prefilter-output-empty":
            return ["prefilter", world.env, "-o", "", "--size", 4]
        elif kind == "view-data-is-folder":
            from prt_cli.viewer import DATA_NAME

            site = _earlier_site(d)
            (site / DATA_NAME).unlink()
            (site / DATA_NAME).mkdir()
            return _view_into(d, world)
        elif kind == "view-page-is-folder":
            site = _earlier_site(d)
            (site / "main.js").unlink()
            (site / "main.js").mkdir()
            return _view_into(d, world)
        elif kind == "view-output-empty":
            return [*_view_into(d, world)[:7], "", "--width", 16, "--height", 12]
        elif kind == "turntable-last-frame-is-folder":
            (d / "f_0000.png").write_bytes(b"earlier run")
            (d / "f_0002.png").mkdir()
            return [*_render(world, d / "f.png"), "--frames", 3, "--sheet"]
        else:
            raise ValueError(kind)
        return _prefilter_into(d, world)
    return make


OUTPUT_CASES = {
    "prefilter-manifest-is-folder": "prefilter.json", "prefilter-lut-is-folder": "brdf_lut.exr",
    "prefilter-face-is-folder": "negz.exr", "prefilter-level-is-file": "mip2",
    "prefilter-level-dangling-symlink": "mip0",
    "prefilter-latlong-level-is-folder": "mip1.exr", "prefilter-old-output-kept": "posy.exr",
    "prefilter-output-under-a-file": "file", "prefilter-parent-missing": "nope",
    "prefilter-output-empty": "output", "view-data-is-folder": "scene.prtv",
    "view-page-is-folder": "main.js", "view-output-empty": "output",
    "turntable-last-frame-is-folder": "f_0002.png",
}

for _kind, _needle in OUTPUT_CASES.items():
    case("outputs", _kind, _output_case(_kind), _needle)


# --------------------------------------------------------------------------- every layout
# prefilter and export --env read every layout prt reads, as project does.

def _prefilter_made(size: int) -> tuple:
    """What ``prefilter -o ibl --size SIZE --no-lut`` creates: the folder, one face folder
    per level down to 1x1, the manifest."""
    levels = size.bit_length()
    return ("ibl", "ibl/prefilter.json", *(f"ibl/mip{k}" for k in range(levels)),
            *(f"ibl/mip{k}/{f}.exr" for k in range(levels) for f in FACE_FILES))


def _layout_input(name, world: World) -> Path:
    return {"faces-png": world.faces, "faces-exr": world.faces_exr,
            "prefilters-own-mip0": world.mip0}.get(name) or world.root / f"{name}.exr"


def _layout_case(tool, name):
    def make(d: Path, world: World):
        src = _layout_input(name, world)
        if tool == "prefilter":
            return ["prefilter", src, "-o", d / "ibl", "--size", 4, "--no-lut"]
        return ["export", world.light, "--to", "gltf", "-o", d / "env.glb", "--env", src,
                "--specular-size", 8]
    return make


for _name in ("angular", "vcross", "hcross", "faces-png", "faces-exr", "prefilters-own-mip0"):
    case("layouts", f"prefilter-{_name}", _layout_case("prefilter", _name), exit=0,
         outputs=_prefilter_made(4))
    case("layouts", f"export-env-{_name}", _layout_case("export", _name), exit=0,
         outputs=("env.glb",))


# --------------------------------------------------------------------------- good inputs

def _good(kind):
    def make(d: Path, world: World):
        if kind == "project-exr":
            return ["project", world.env, "-o", d / "out.npz"]
        if kind == "project-faces":
            return ["project", world.faces, "-o", d / "out.npz"]
        if kind == "project-jpg":
            (d / "env.jpg").write_bytes(jpg_bytes(32, 16))
            return ["project", d / "env.jpg", "-o", d / "out.npz"]
        if kind == "project-hdr":
            (d / "env.hdr").write_bytes(float_bytes(".hdr", 32, 16, d))
            return ["project", d / "env.hdr", "-o", d / "out.npz"]
        if kind == "project-png-named-jpg":
            (d / "env.jpg").write_bytes(png_bytes(32, 16))
            return ["project", d / "env.jpg", "-o", d / "out.npz"]
        if kind == "project-unicode-names":
            (d / "кадр é 雪.exr").write_bytes(world.env.read_bytes())
            return ["project", d / "кадр é 雪.exr", "-o", d / "свет ☀.npz"]
        if kind == "project-not-utf8-names":
            raw = os.fsencode(str(d))
            src = os.fsdecode(raw + b"/env\xff.exr")
            Path(src).write_bytes(world.env.read_bytes())
            return ["project", src, "-o", os.fsdecode(raw + b"/out\xfe.npz")]
        if kind == "project-newline-names":
            (d / "a\nb.exr").write_bytes(world.env.read_bytes())
            return ["project", d / "a\nb.exr", "-o", d / "c\nd.npz"]
        if kind == "project-long-name-fits":
            # 255 − len(".") − len(".XXXXXXXX.tmp.npz") = 237 characters with ".npz"
            return ["project", world.env, "-o", d / ("n" * 233 + ".npz")]
        if kind == "bake-obj":
            return ["bake", world.mesh, "-o", d / "out.prt.npz"]
        if kind == "bake-obj-latin1-comment":
            (d / "m.obj").write_bytes(b"# caf\xe9\n" + world.mesh.read_bytes())
            return ["bake", d / "m.obj", "-o", d / "out.prt.npz"]
        if kind == "bake-ply":
            return ["bake", world.mesh_ply, "-o", d / "out.prt.npz"]
        if kind == "render-png":
            return _render(world, d / "out.png")
        if kind == "render-symlinked-inputs":
            os.symlink(world.light, d / "l.npz")
            args = _render(world, d / "out.png")
            args[args.index("-l") + 1] = d / "l.npz"
            return args
        if kind == "render-turntable":
            (d / "f_0000.png").write_bytes(b"old")
            return [*_render(world, d / "f.png"), "--frames", 2, "--gif"]
        if kind == "info-light":
            return ["info", world.light]
        if kind == "info-q-transport":
            return ["-q", "info", world.transport]
        if kind == "sky":
            return ["sky", "-o", d / "sky.exr", "--width", 16]
        if kind in ("texture-grey-png", "texture-negative-exr"):
            from PIL import Image

            (d / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\n"
                                        "vt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")
            if kind == "texture-grey-png":
                Image.fromarray(np.full((4, 4), 128, np.uint8)).save(d / "t.png")
                tex = d / "t.png"
            else:
                px = env_pixels(4, 4)
                px[0, 0] = -1.0
                tex = d / "t.exr"
                tex.write_bytes(float_bytes(".exr", 4, 4, d, px))
            return ["bake", d / "quad.obj", "-o", d / "out.prt.npz", "--texture", tex]
        raise ValueError(kind)
    return make


GOOD = {
    "project-exr": ("out.npz",), "project-faces": ("out.npz",), "project-jpg": ("out.npz",),
    "project-hdr": ("out.npz",), "project-png-named-jpg": ("out.npz",),
    "project-unicode-names": ("свет ☀.npz",), "project-not-utf8-names": ("out\udcfe.npz",),
    "project-newline-names": ("c\nd.npz",), "project-long-name-fits": ("n" * 233 + ".npz",),
    "bake-obj": ("out.prt.npz",), "bake-obj-latin1-comment": ("out.prt.npz",),
    "bake-ply": ("out.prt.npz",), "render-png": ("out.png",),
    "render-symlinked-inputs": ("out.png",),
    "render-turntable": ("f_0000.png", "f_0001.png", "f.gif"),
    "info-light": (), "info-q-transport": (), "sky": ("sky.exr",),
    "texture-grey-png": ("out.prt.npz",),
    "texture-negative-exr": ("out.prt.npz",),
}

for _kind, _outs in GOOD.items():
    case("good", _kind, _good(_kind), exit=0, outputs=_outs)


def _sanitized(role):
    def make(d: Path, world: World):
        return [*_nan_image(role, np.nan)(d, world), "--sanitize"]
    return make


# The advice of the NaN error ("use --sanitize") holds wherever it is given.
case("good", "prefilter-sanitize", _sanitized("prefilter"), exit=0,
     outputs=_prefilter_made(8), warn="clamped 1 NaN/Inf")
case("good", "export-env-sanitize", _sanitized("export-env"), exit=0,
     outputs=("out.glb",), warn="clamped 1 NaN/Inf")
# Options given where they do nothing are said to do nothing (render and bake warn so).
case("good", "render-env-gamma-without-env",
     lambda d, w: [*_render(w, d / "out.png"), "--gamma", 2.2], exit=0,
     outputs=("out.png",), warn="--gamma applies to --env")
case("good", "view-env-layout-without-env",
     lambda d, w: [*_view_into(d, w), "--layout", "angular"], exit=0,
     outputs=("site", *(f"site/{n}" for n in _site_files())), warn="--layout applies to --env")
case("good", "render-spin-axis-of-one-frame",
     lambda d, w: [*_render(w, d / "out.png"), "--spin-axis", "x"], exit=0,
     outputs=("out.png",), warn="--spin-axis only applies to a turntable")
case("good", "bake-unshadowed-samples-and-seed",
     lambda d, w: ["bake", w.mesh, "-o", d / "out.prt.npz", "--mode", "unshadowed",
                   "--samples", 64, "--seed", 3, "--bands", 2], exit=0,
     outputs=("out.prt.npz",), warn="--samples/--seed apply to the bakes that cast rays")
# A gamma for a linear map does nothing: said, as prt project says it.
case("good", "prefilter-gamma-of-a-linear-map",
     lambda d, w: ["prefilter", w.env, "-o", d / "ibl", "--size", 4, "--no-lut", "--gamma", 2.2],
     exit=0, outputs=_prefilter_made(4), warn="--gamma only applies to 8/16-bit")
case("good", "export-env-gamma-of-a-linear-map",
     lambda d, w: [*_env_cmd("export-env", w.env, d, w), "--gamma", 2.2,
                   "--specular-size", 8],
     exit=0, outputs=("out.glb",), warn="--gamma only applies to 8/16-bit")
