"""The viewer's data file (``scene.prtv``): everything the page draws, in one binary file.

Layout (little-endian throughout)::

    bytes 0–3    magic  b"PRTV"
    bytes 4–7    uint32 format version (:data:`DATA_VERSION`)
    bytes 8–11   uint32 length J of the JSON header, a multiple of 16
    bytes 12–15  uint32 0 (reserved)
    16 … 16+J    the header: UTF-8 JSON, padded with spaces
    16+J …       the arrays, each starting at a multiple of :data:`ALIGN` bytes

The header describes the scene (mesh bounds, transports, lightings and their lights, the first
view) and lists every array as ``{"dtype", "shape", "offset", "bytes"}``, the offset counted
from the start of the array block, so the page takes zero-copy typed-array views of one
``ArrayBuffer``. Arrays:

``position`` (V', 3) float32, ``normal`` (V', 3) float32
    the mesh's drawn vertices and unit shading normals (the Surface prt render shades); the
    positions relative to the header's ``mesh.frame_origin`` (world units, float64: the frame
    prt traces in, :func:`prt_cli.raycast.local_frame`), so that float32 holds a scene far from
    the world's origin as finely as a centred one.
``albedo`` (V', 3) float32
    linear per-vertex albedo (absent with a texture).
``uv`` (V', 2) float32, ``texture`` (H, W, 4) uint8 sRGB or float16 linear
    texture coordinates and the albedo texture (textured surfaces only).
``vid`` (V',) uint32
    the transport row of each drawn vertex (absent when V' = V and row = vertex). A mesh with
    per-corner UVs has vertices split along its UV seams (each distinct (vertex, UV) pair
    once), exactly as a GPU needs it; each copy reads the transport of its original vertex.
``index`` (F, 3) uint32
    triangles, counter-clockwise from the front.
``transport<k>`` (L, H, W, 4) float32
    transport k as a 2-D texture array (:class:`TextureLayout`): vertex v's coefficients are
    the ``stride`` consecutive RGBA texels starting at texel v·stride of the array read in
    row-major order, n² coefficients padded with zeros to a multiple of 4 (per-channel
    transports hold the R, G and B vectors one after the other).
``direct<k>`` (L, H, W, 4) float32
    the direct part T⁰ (V, n²) of transport k, laid out the same way (mono), when split-off
    lights send their bounce light through it (an interreflected transport that keeps it).
``env`` (H, W, 3) float32
    the ``--env`` map as a lat-long (conventions §3), linear: every lighting's background.
``env<k>`` (H, W, 3) float32
    the map lighting k was projected from (its header entry's ``env`` names the array; a
    map several lightings share is stored once), shown while lighting k is.
``glossy<k>`` (L, H, 2048, 4) float32, ``cpca_weights<k>`` likewise
    the glossy part of a ``glossy`` or ``glossy-cpca`` transport k in the planar layout of
    :mod:`.glossy`: the per-vertex visibility v_p (W = (2n − 1)² numbers a vertex), or the
    CPCA cluster means and bases (K·(N + 1) rows of W, cluster k's mean then its N basis
    vectors) and per vertex its cluster (as a float: exact below 2²⁴) and N weights.
``gaunt<n>_index`` (nnz, 3) uint32, ``gaunt<n>_value`` (nnz,) float64
    the non-zero real Gaunt coefficients G_ij,w of n-band glossy transfer (conventions §8).

Lighting coefficients (n² × 3) and lights (conventions §7) are small: they are in the header,
as JSON numbers that round-trip float32 exactly; with lights, also their own SH projection
``lights_sh`` (float64). Each transport's ``lights`` entry says how the lights combine with it,
as prt render's shader does: ``shadowed``, ``bounce`` (through T − T⁰) and the ``note`` the
page shows when their bounce light is left out.

Version 2 added ``direct<k>``, ``lights_sh`` and the transports' ``lights``; version 3 the
glossy arrays, each glossy transport's ``glossy`` entry (:func:`.glossy.glossy_entry`) and the
view's lobe (``specular``, ``exponent``, ``glossy``); version 4 the positions relative to
``mesh.frame_origin``. A page reads only its own version (page and data are always written
together).

Limits (:func:`check_limits`): every texture must fit the sizes every WebGL2 implementation
supports (:data:`TRANSPORT_TEXTURE_WIDTH`, :data:`MAX_TEXTURE_LAYERS`, :data:`MAX_TEXTURE_SIDE`),
and the file must stay below :data:`MAX_DATA_BYTES`; data that does not fit is refused before
anything is written, saying what would be needed.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FormatError, ParameterError

MAGIC = b"PRTV"
DATA_VERSION = 4
#: Every array starts at a multiple of this many bytes (typed arrays need their element size;
#: 16 keeps every view aligned whatever the dtype).
ALIGN = 16
#: Width in texels of a transport texture array and its largest layer height: 2048 is the
#: smallest MAX_TEXTURE_SIZE a WebGL2 implementation may have (OpenGL ES 3.0, table 6.28),
#: so the layout works in every WebGL2 browser.
TRANSPORT_TEXTURE_WIDTH = 2048
#: The smallest MAX_ARRAY_TEXTURE_LAYERS of WebGL2 (OpenGL ES 3.0: 256).
MAX_TEXTURE_LAYERS = 256
#: Largest side of the albedo texture and the environment map. WebGL2 guarantees only 2048,
#: but 8192 is what SwiftShader (Chromium's CPU fallback) and the desktop GPUs of the last
#: decade support; the page checks the browser's own MAX_TEXTURE_SIZE when it loads.
MAX_TEXTURE_SIDE = 8192
#: Lat-long maps wider than this are box-filtered down for the background (a 4096 × 2048
#: float32 map is already 100 MB of texture).
MAX_ENV_WIDTH = 4096
#: Largest data file: 2 GiB, the largest ArrayBuffer every current browser allocates (and
#: what a page can reasonably download and keep in memory twice — once as the file, once as
#: textures).
MAX_DATA_BYTES = 2 ** 31
#: Split-off lights shadowed in real time (one shadow-map layer each).
MAX_VIEW_LIGHTS = 8
#: Most SH bands the page reads (static/shrotation.js's MAX_BANDS, which data.js checks):
#: 32, 1,024 coefficients a vertex — the transport textures' layout, the lighting's uniform
#: blocks (12 KB each at 32 bands) and the JavaScript rotation hold that many. Transports and
#: lightings with more are refused by ``prt view`` before anything is written.
MAX_VIEW_BANDS = 32
#: The data file's name inside the site folder.
DATA_NAME = "scene.prtv"


@dataclass(frozen=True)
class TextureLayout:
    """Where vertex v's transport texels are: a 2-D texture array of ``layers`` × ``height``
    rows of ``width`` RGBA32F texels.

    stride : texels per vertex (⌈n²/4⌉, or 3·⌈n²/4⌉ per channel). Rows hold ``per_row`` =
    ⌊2048 / stride⌋ whole vertices, so ``width`` = per_row · stride and vertex v starts at
    texel v·stride of the array read in row-major order: row v // per_row, column
    (v % per_row)·stride, layer row // height.
    """

    vertices: int
    stride: int
    per_row: int
    width: int
    height: int
    layers: int

    @classmethod
    def for_vertices(cls, n_vertices: int, stride: int) -> "TextureLayout":
        per_row = max(1, TRANSPORT_TEXTURE_WIDTH // stride)
        rows = max(1, -(-n_vertices // per_row))
        layers = -(-rows // TRANSPORT_TEXTURE_WIDTH)
        height = -(-rows // layers)          # layers of equal height: < 1 row of padding each
        return cls(n_vertices, stride, per_row, per_row * stride, height, layers)

    @property
    def texels(self) -> int:
        return self.width * self.height * self.layers

    @property
    def nbytes(self) -> int:
        return self.texels * 16

    def to_json(self) -> dict:
        return {"stride": self.stride, "per_row": self.per_row, "width": self.width,
                "height": self.height, "layers": self.layers}


def transport_stride(n_coeffs: int, per_channel: bool) -> int:
    """Texels per vertex of a transport with ``n_coeffs`` coefficients per channel."""
    return (3 if per_channel else 1) * (-(-n_coeffs // 4))


@dataclass
class Array:
    """One array of the data file: ``data`` (any numpy array) or, for transports, a
    :class:`TransportArray` that streams its texels."""

    name: str
    data: object
    dtype: str
    shape: tuple

    @property
    def nbytes(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize


@dataclass
class TransportArray:
    """A transport (V, n²) or (V, n², 3) laid out as :class:`TextureLayout` texels, written in
    chunks of vertices so that no padded copy of the whole transport is ever made."""

    transport: np.ndarray
    layout: TextureLayout

    CHUNK = 1 << 16

    def write(self, f) -> None:
        t = self.transport
        v = t.shape[0]
        c4 = -(-t.shape[1] // 4) * 4
        per_channel = t.ndim == 3
        for a in range(0, v, self.CHUNK):
            block = np.asarray(t[a:a + self.CHUNK], dtype=np.float32)
            if per_channel:
                block = block.transpose(0, 2, 1)                  # (n, 3, n²): R, G, B vectors
            pad = np.zeros(block.shape[:-1] + (c4,), dtype="<f4")
            pad[..., :block.shape[-1]] = block
            f.write(pad.tobytes())
        rest = self.layout.nbytes - v * self.layout.stride * 16
        _write_zeros(f, rest)


def _write_zeros(f, n: int) -> None:
    block = bytes(min(n, 1 << 20))
    while n > 0:
        f.write(block[:min(n, len(block))])
        n -= len(block)


@dataclass
class ViewData:
    """The header (a JSON-able dict) and the arrays of one data file."""

    header: dict
    arrays: list = field(default_factory=list)

    def add(self, name: str, data, dtype: str | None = None, shape=None) -> None:
        if isinstance(data, TransportArray):
            lay = data.layout
            self.arrays.append(Array(name, data, "float32", (lay.layers, lay.height, lay.width, 4)))
            return
        if hasattr(data, "write"):            # streamed (glossy.PlanarArray)
            self.arrays.append(Array(name, data, data.dtype, tuple(data.shape)))
            return
        a = np.ascontiguousarray(data, dtype=dtype)
        self.arrays.append(Array(name, a, a.dtype.name, tuple(a.shape)))

    def table(self) -> tuple[dict, int]:
        """The header's array table ({name: {dtype, shape, offset, bytes}}) and the total
        size of the array block."""
        out, offset = {}, 0
        for a in self.arrays:
            out[a.name] = {"dtype": a.dtype, "shape": list(a.shape), "offset": offset,
                           "bytes": a.nbytes}
            offset += -(-a.nbytes // ALIGN) * ALIGN
        return out, offset

    def encoded_header(self) -> bytes:
        table, _ = self.table()
        text = json.dumps({**self.header, "arrays": table}, separators=(",", ":"),
                          allow_nan=False).encode("utf-8")
        return text + b" " * (-len(text) % ALIGN)

    @property
    def nbytes(self) -> int:
        """Size of the file in bytes."""
        _, block = self.table()
        return 16 + len(self.encoded_header()) + block


def check_limits(data: ViewData, what: str = "the viewer data") -> None:
    """Refuse data that a browser could not load (ParameterError naming what is too big)."""
    for a in data.arrays:
        if isinstance(a.data, TransportArray):
            lay = a.data.layout
            if lay.layers > MAX_TEXTURE_LAYERS:
                need = -(-lay.vertices * lay.stride // (lay.width * lay.height))
                raise ParameterError(
                    "{what}: {name} needs {need} texture layers of {w}x{h} ({v} vertices x "
                    "{k} texels), more than the {hi} every WebGL2 browser supports; use fewer "
                    "bands or a smaller mesh", what=what, name=a.name, need=need,
                    w=lay.width, h=lay.height, v=lay.vertices, k=lay.stride,
                    hi=MAX_TEXTURE_LAYERS)
        elif a.name == "texture" or a.name.startswith("env"):
            h, w = a.shape[:2]
            if max(h, w) > MAX_TEXTURE_SIDE:
                raise ParameterError("{what}: the {name} is {w}x{h}, larger than the "
                                     "{hi}x{hi} texture limit of the viewer", what=what,
                                     name=a.name, w=w, h=h, hi=MAX_TEXTURE_SIDE)
    size = data.nbytes
    if size > MAX_DATA_BYTES:
        parts = ", ".join(f"{a.name} {a.nbytes / 2 ** 20:.0f} MiB"
                          for a in sorted(data.arrays, key=lambda a: -a.nbytes)[:3])
        raise ParameterError("{what} would be {size:.2f} GiB ({parts}, …), more than the "
                             "{hi:.0f} GiB a browser can load; use fewer transports or bands, "
                             "or a smaller mesh", what=what, size=size / 2 ** 30, parts=parts,
                             hi=MAX_DATA_BYTES / 2 ** 30)


def write_data(path, data: ViewData) -> int:
    """Write ``data`` to ``path`` (a file the caller makes atomic). Returns the bytes written."""
    head = data.encoded_header()
    table, block = data.table()
    with open(path, "wb") as f:
        f.write(MAGIC + struct.pack("<III", DATA_VERSION, len(head), 0))
        f.write(head)
        pos = 0
        for a in data.arrays:
            start = table[a.name]["offset"]
            _write_zeros(f, start - pos)
            if hasattr(a.data, "write"):
                a.data.write(f)
            else:
                f.write(np.ascontiguousarray(a.data).astype(a.data.dtype.newbyteorder("<"),
                                                            copy=False).tobytes())
            pos = start + a.nbytes
        _write_zeros(f, block - pos)
    return 16 + len(head) + block


def read_data(path) -> tuple[dict, dict]:
    """Read a data file back: (header, {name: ndarray}). For tests and tools; FormatError for a
    file that is not one (the page makes the same checks in JavaScript)."""
    raw = Path(path).read_bytes()
    if len(raw) < 16 or raw[:4] != MAGIC:
        raise FormatError("not a prt viewer data file (no PRTV signature)", path)
    version, n_head, _ = struct.unpack("<III", raw[4:16])
    if version != DATA_VERSION:
        raise FormatError("viewer data version {got}, this prt reads {want}", path,
                          got=version, want=DATA_VERSION)
    if 16 + n_head > len(raw):
        raise FormatError("truncated header", path)
    try:
        header = json.loads(raw[16:16 + n_head].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError("damaged header ({problem})", path, problem=str(exc)) from None
    base = 16 + n_head
    arrays = {}
    for name, spec in header.get("arrays", {}).items():
        dt = np.dtype(spec["dtype"]).newbyteorder("<")
        count = int(np.prod(spec["shape"], dtype=np.int64))
        start = base + int(spec["offset"])
        if start + count * dt.itemsize > len(raw):
            raise FormatError("array {name} runs past the end of the file", path, name=name)
        arrays[name] = np.frombuffer(raw, dtype=dt, count=count, offset=start).reshape(
            spec["shape"])
    return header, arrays


def unpack_transport(texels: np.ndarray, layout: dict, n_vertices: int, n_coeffs: int,
                     per_channel: bool) -> np.ndarray:
    """The transport (V, n²) or (V, n², 3) back from its texture texels (the inverse of
    :class:`TransportArray`; for tests)."""
    stride = int(layout["stride"])
    flat = texels.reshape(-1, 4)[:n_vertices * stride].reshape(n_vertices, stride * 4)
    if not per_channel:
        return flat[:, :n_coeffs]
    c4 = stride * 4 // 3
    return flat.reshape(n_vertices, 3, c4)[:, :, :n_coeffs].transpose(0, 2, 1)


def json_floats(a) -> list:
    """A float array as nested lists of Python floats (float32 values round-trip exactly)."""
    arr = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError("non-finite value in viewer header data")
    return arr.tolist()

