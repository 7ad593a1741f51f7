"""Image reading and writing through OpenImageIO, with the radiometry of conventions §3.

Reading (:func:`read_image`) always returns linear float32 pixels, shape (H, W, C), row 0 at the
top of the picture (OpenImageIO flips bottom-up formats such as PFM for us):

- ``.hdr`` (RGBE), ``.exr``, ``.pfm``, ``.tif``/``.tiff``: values as stored (linear radiance);
- ``.png``, ``.jpg``/``.jpeg``: display-encoded integers, decoded to linear with the sRGB
  transfer function (IEC 61966-2-1), or with a pure power law ``v ** gamma`` when ``gamma`` is
  given. Integer TIFFs are read as linear unless ``gamma`` is given. Decoding goes through an
  exact 2^bits-entry lookup table, so it costs one gather per sample.

Writing (:func:`write_image`) chooses the file type by extension and is atomic
(:mod:`prt_cli.atomic`): ``.exr``, ``.hdr``, ``.tif``/``.tiff`` and ``.pfm`` receive the linear
values unchanged (float32; ``.hdr`` and ``.pfm`` are RGB only, so alpha is dropped);
``.png``/``.jpg`` receive ``2**exposure ×`` the values, tone-mapped (:data:`TONEMAPS`),
sRGB-encoded and quantised to 8 bits (alpha is written linearly, PNG only).

Alpha. In memory prt's RGBA images carry **straight** (unassociated) alpha: colour is the colour
of what covers the pixel, alpha how much of it is covered. On disk each format gets its own
convention:

- ``.exr``: premultiplied (associated) colour, colour × alpha — the only convention OpenEXR
  defines ("Interpreting OpenEXR Images": RGB is premultiplied by A);
- ``.tif``/``.tiff``: premultiplied too, tagged ExtraSamples = associated alpha — what
  OpenImageIO (and so every OIIO-based reader) uses internally, and returns unconverted;
- ``.png``: straight, as the PNG specification requires.

:func:`read_image` undoes this: RGBA EXR files and TIFFs tagged associated are divided by
alpha where alpha > 0 (colour under alpha = 0 reads as stored, i.e. 0 for prt's files), so a
write/read round trip returns straight RGBA again (to float32 rounding: ≤ 2 ulp).
:func:`read_image_info` with ``unpremultiply=False`` returns colour as stored instead (the
environment-map reader uses that: a map's radiance is what it shows over black).

Tone-mapping operators: ``clamp`` (clip to [0, 1]); ``reinhard`` x/(1+x) [1]; ``aces`` the
fitted ACES filmic curve of Narkowicz [2].

References
[1] E. Reinhard, M. Stark, P. Shirley, J. Ferwerda, "Photographic Tone Reproduction for Digital
    Images", SIGGRAPH 2002.
[2] K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2015 (blog post).
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Iterator

import numpy as np

from .atomic import atomic_path, check_writable
from .errors import InputError, OutputError, ParameterError
from .paths import check_input, close_native, native_name

#: Extensions :func:`read_image` accepts (lower case, with the dot).
INPUT_EXTENSIONS = (".hdr", ".exr", ".pfm", ".tif", ".tiff", ".png", ".jpg", ".jpeg")
#: Extensions :func:`write_image` accepts.
OUTPUT_EXTENSIONS = (".exr", ".hdr", ".tif", ".tiff", ".pfm", ".png", ".jpg", ".jpeg")
#: Files whose integer samples are display-encoded (sRGB unless a gamma is given).
DISPLAY_EXTENSIONS = (".png", ".jpg", ".jpeg")
#: Extensions written as linear floats.
FLOAT_EXTENSIONS = (".exr", ".hdr", ".tif", ".tiff", ".pfm")
TONEMAPS = ("clamp", "reinhard", "aces")


def _oiio():
    # Imported lazily so ``prt --help`` stays fast and a broken install fails with the real error
    # at the first image operation.
    import OpenImageIO as oiio

    return oiio


# --------------------------------------------------------------------------- transfer functions

def srgb_to_linear(v: np.ndarray, dtype=np.float32) -> np.ndarray:
    """sRGB decoding (IEC 61966-2-1) of display values in [0, 1], computed in ``dtype``
    (float32 for images; meshio asks for float64 albedos)."""
    v = np.asarray(v, dtype=dtype)
    return np.where(v <= 0.04045, v / dtype(12.92),
                    ((v + dtype(0.055)) / dtype(1.055)) ** dtype(2.4)).astype(dtype)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    """sRGB encoding of linear values in [0, 1] (inputs are clipped); float32."""
    v = np.clip(np.asarray(v, dtype=np.float32), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * np.float32(12.92),
                    np.float32(1.055) * v ** np.float32(1.0 / 2.4) - np.float32(0.055)).astype(np.float32)


def _decode_table(bits: int, gamma: float | None) -> np.ndarray:
    """Lookup table code → linear value for ``bits``-bit integer samples, (2**bits,) float32."""
    v = np.arange(2 ** bits, dtype=np.float64) / (2 ** bits - 1)
    if gamma is None:
        lin = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    else:
        lin = v ** float(gamma)
    return lin.astype(np.float32)


def tonemap(pixels: np.ndarray, kind: str = "clamp") -> np.ndarray:
    """Map linear values ≥ 0 into [0, 1] with one of :data:`TONEMAPS`; NaN → 0. float32."""
    if kind not in TONEMAPS:
        raise ParameterError(f"tonemap must be one of {', '.join(TONEMAPS)}, got {kind!r}")
    x = np.nan_to_num(np.asarray(pixels, dtype=np.float32), nan=0.0, posinf=np.float32(3e38))
    # Beyond 1e18 every operator is saturated; capping keeps ACES's x² finite (inf/inf = NaN).
    x = np.clip(x, 0.0, np.float32(1e18))
    if kind == "reinhard":
        x = x / (1.0 + x)
    elif kind == "aces":
        x = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)
    return np.clip(x, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- reading

def _check_input(path) -> tuple[Path, str]:
    p = check_input(path)
    ext = p.suffix.lower()
    if ext not in INPUT_EXTENSIONS:
        raise InputError(f"unknown image extension {p.suffix or '(none)'!r}; "
                         f"expected one of {' '.join(INPUT_EXTENSIONS)}", path)
    return p, ext


#: What each extension promises about the file's content: OpenImageIO's format names. A file
#: whose content is another format is read by its content, except that display-encoded content
#: (PNG, JPEG) under a linear extension is refused: its 8-bit values would be taken as radiance.
_FORMAT_OF_EXTENSION = {".hdr": "hdr", ".exr": "openexr", ".pfm": "pnm", ".tif": "tiff",
                        ".tiff": "tiff", ".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg"}
_DISPLAY_FORMATS = {"png": "PNG", "jpeg": "JPEG"}


@contextlib.contextmanager
def c_stderr_captured() -> Iterator[list]:
    """Capture what C libraries write to file descriptor 2 inside the block (libpng prints
    ``libpng error: …`` itself before OpenImageIO reports the same failure through its error
    state), so that prt's one line is the only one. Yields a list that receives the captured
    text (one string) when the block ends. Process-wide: used only around image I/O, which
    runs before any progress bar."""
    import tempfile

    captured: list = []
    try:
        saved = os.dup(2)
    except OSError:            # no stderr at all: nothing to silence
        yield captured
        return
    sink = tempfile.TemporaryFile()
    try:
        sys.stderr.flush()
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", "replace"))
    finally:
        os.close(saved)
        sink.close()


def _first_error(oiio, obj=None) -> str:
    """The first line of OpenImageIO's error (libraries repeat a failure on later lines)."""
    msg = ""
    if obj is not None:
        try:
            msg = obj.geterror()
        except Exception:  # noqa: BLE001 - best-effort message only
            msg = ""
    if not msg:
        msg = oiio.geterror()
    first = next((ln.strip() for ln in str(msg).splitlines() if ln.strip()), "")
    return first or "unknown OpenImageIO error"


def read_image_info(path, *, gamma: float | None = None,
                    unpremultiply: bool = True) -> tuple[np.ndarray, dict]:
    """Like :func:`read_image`, also returning ``info``: width, height, channels, the stored
    sample type (``"float"``, ``"half"``, ``"uint8"`` …), ``encoding`` (``"linear"``,
    ``"srgb"`` or ``"gamma G"``) that was decoded and ``alpha`` (``"none"``, ``"straight"``
    or ``"premultiplied"``: the convention of the file). ``unpremultiply`` : return straight
    alpha (default) or, if False, the colour as stored."""
    if gamma is not None and not (np.isfinite(gamma) and gamma > 0):
        raise ParameterError("{gamma} must be a positive number, got {got}", got=gamma)
    p, ext = _check_input(path)
    oiio = _oiio()
    config = oiio.ImageSpec()
    # PFM stores rows bottom to top; OIIO 3.x flips them only when the open call carries a
    # configuration asking for it (pnminput.cpp), so always pass one.
    config.attribute("pnm:pfmflip", 1)
    # Keep straight alpha as stored: OIIO would otherwise premultiply the display-encoded values.
    config.attribute("oiio:UnassociatedAlpha", 1)
    name = native_name(p)
    try:
        with c_stderr_captured():
            pixels_raw = _read_pixels(oiio, name, config, ext, gamma, path)
    finally:
        close_native(name)
    raw, spec, stored, display, straight = pixels_raw
    w, h, nch = spec.width, spec.height, spec.nchannels
    alpha = spec.alpha_channel
    has_alpha = 0 <= alpha < nch
    raw = np.asarray(raw)
    if raw.ndim == 2:
        raw = raw[:, :, None]
    raw = raw.reshape(h, w, nch)
    if display:
        bits = 8 if raw.dtype == np.uint8 else 16
        pixels = _decode_table(bits, gamma)[raw]
        if has_alpha:  # alpha is stored linearly
            pixels[:, :, alpha] = raw[:, :, alpha] * np.float32(1.0 / (2 ** bits - 1))
        encoding = "srgb" if gamma is None else f"gamma {gamma:g}"
    else:
        pixels = raw if raw.dtype == np.float32 else raw.astype(np.float32)
        encoding = "linear"
    convention = "none" if not has_alpha else "straight" if straight else "premultiplied"
    if convention == "premultiplied" and unpremultiply:
        pixels = _unpremultiply(pixels, alpha, spec.z_channel)
    info = {"width": w, "height": h, "channels": nch, "stored": stored, "encoding": encoding,
            "channel_names": tuple(spec.channelnames), "alpha": convention}
    return pixels, info


def image_header(path) -> dict:
    """What an image's header says, without reading its pixels: ``width``, ``height``,
    ``channel_names`` and ``attributes`` ({name: value} of its metadata). Raises
    :class:`~prt_cli.errors.InputError` naming ``path`` when it cannot be opened."""
    p, _ = _check_input(path)
    oiio = _oiio()
    name = native_name(p)
    try:
        with c_stderr_captured():
            inp = oiio.ImageInput.open(name)
            if inp is None:
                raise InputError("{problem}", path,
                                 problem=_first_error(oiio) or "not a readable image")
            try:
                spec = inp.spec()
            finally:
                inp.close()
    finally:
        close_native(name)
    attributes = {a.name: a.value for a in spec.extra_attribs}
    return {"width": spec.width, "height": spec.height,
            "channel_names": tuple(spec.channelnames), "attributes": attributes}


def _read_pixels(oiio, name: str, config, ext: str, gamma, path):
    """Open, read and close one image; every failure OpenImageIO records (also the ones it
    reports only through its error state after returning pixels, e.g. a truncated JPEG's
    "Premature end of JPEG file") is an InputError naming ``path``."""
    inp = oiio.ImageInput.open(name, config)
    if inp is None:
        raise InputError("cannot read image ({why})", path, why=_first_error(oiio))
    try:
        spec = inp.spec()
        w, h, nch = spec.width, spec.height, spec.nchannels
        if w <= 0 or h <= 0 or nch <= 0:
            raise InputError(f"image has no pixels ({w}x{h}, {nch} channels)", path)
        content = inp.format_name()
        if content in _DISPLAY_FORMATS and _FORMAT_OF_EXTENSION[ext] not in _DISPLAY_FORMATS:
            raise InputError("is a {content} image named {ext}: its 8-bit values are "
                             "display-encoded, not linear radiance; rename it to .{right}",
                             path, content=_DISPLAY_FORMATS[content], ext=ext,
                             right="png" if content == "png" else "jpg")
        stored = str(spec.format)
        # With the configuration above OIIO reports oiio:UnassociatedAlpha = 1 for files whose
        # alpha is straight (PNG, TIFF tagged unassociated) and returns their values as
        # stored; every other file with alpha (OpenEXR, TIFF tagged associated) is
        # premultiplied.
        straight = spec.get_int_attribute("oiio:UnassociatedAlpha", 0) == 1
        integer = stored in ("uint8", "uint16")
        display = integer and (ext in DISPLAY_EXTENSIONS or content in _DISPLAY_FORMATS
                               or gamma is not None)
        raw = inp.read_image(0, 0, 0, nch, stored if display else "float")
        if raw is None or inp.has_error:
            raise InputError("damaged or truncated image ({why})", path,
                             why=_first_error(oiio, inp))
    finally:
        inp.close()
    return raw, spec, stored, display, straight


def _colour_channels(nch: int, alpha: int, z: int = -1) -> list[int]:
    """Channels that alpha scales: all but alpha itself and depth."""
    return [c for c in range(nch) if c not in (alpha, z)]


def _unpremultiply(pixels: np.ndarray, alpha: int, z: int = -1) -> np.ndarray:
    """Premultiplied → straight colour, in place where alpha > 0; (H, W, C) float32."""
    a = pixels[:, :, alpha:alpha + 1]
    covered = a > 0
    cols = _colour_channels(pixels.shape[2], alpha, z)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        pixels[:, :, cols] = np.where(covered, pixels[:, :, cols] / np.where(covered, a, 1),
                                      pixels[:, :, cols])
    return pixels


def read_image(path, *, gamma: float | None = None) -> np.ndarray:
    """Read an image as linear radiance.

    ``path`` : a file with one of :data:`INPUT_EXTENSIONS`. ``gamma`` : for display-encoded
    integer images, decode with ``v ** gamma`` instead of sRGB (and read integer TIFFs that way
    too); ignored for float files. Returns (H, W, C) float32, C as stored (1, 3, 4, …),
    row 0 at the top; alpha straight (premultiplied files are divided by alpha, see the module
    docstring). Raises :class:`~prt_cli.errors.InputError` for a missing, unreadable or
    unknown-extension file, :class:`~prt_cli.errors.ParameterError` for a bad ``gamma``.
    """
    return read_image_info(path, gamma=gamma)[0]


# --------------------------------------------------------------------------- writing

def _as_hwc(pixels) -> np.ndarray:
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"pixels must be (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), got {a.shape}")
    return a


def encode_display(pixels, *, exposure: float = 0.0, tonemap_kind: str = "clamp") -> np.ndarray:
    """Linear (H, W, C) → 8-bit display values: ×2**exposure, tone map, sRGB encode, round.

    A fourth (alpha) channel is clipped to [0, 1] and stays linear. Returns (H, W, C) uint8.
    """
    a = _as_hwc(pixels).astype(np.float32, copy=False)
    colour = a[:, :, :3] if a.shape[2] == 4 else a
    with np.errstate(over="ignore"):  # overflow to inf is saturated by tonemap()
        exposed = colour * np.float32(2.0 ** exposure)
    c = linear_to_srgb(tonemap(exposed, tonemap_kind))
    out = np.rint(c * 255.0).astype(np.uint8)
    if a.shape[2] == 4:
        alpha = np.rint(np.clip(np.nan_to_num(a[:, :, 3:]), 0.0, 1.0) * 255.0).astype(np.uint8)
        out = np.concatenate([out, alpha], axis=2)
    return out


def write_image(path, pixels, *, exposure: float = 0.0, tonemap: str = "clamp") -> None:
    """Write an image, atomically, choosing the file type by the extension of ``path``.

    ``pixels`` : (H, W), (H, W, 1|3|4) float, linear, row 0 at the top; a fourth channel is
    straight alpha. Float formats (:data:`FLOAT_EXTENSIONS`) store the values as given
    (``exposure`` and ``tonemap`` do not apply), except that ``.exr`` and ``.tif`` store RGBA
    premultiplied (colour × alpha, see the module docstring); ``.png``/``.jpg`` store
    ``encode_display(pixels)`` (PNG alpha straight).
    ``.hdr``, ``.pfm`` and ``.jpg`` cannot hold alpha: a fourth channel is dropped.
    Raises :class:`~prt_cli.errors.OutputError` for an unknown extension or a failed write.
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in OUTPUT_EXTENSIONS:
        raise OutputError(f"unknown image extension {p.suffix or '(none)'!r}; "
                          f"expected one of {' '.join(OUTPUT_EXTENSIONS)}", path)
    if tonemap not in TONEMAPS:
        raise ParameterError(f"tonemap must be one of {', '.join(TONEMAPS)}, got {tonemap!r}")
    check_writable(p)
    a = _as_hwc(pixels)
    if a.shape[2] == 4 and ext in (".hdr", ".pfm", ".jpg", ".jpeg"):
        a = a[:, :, :3]
    if ext in (".hdr", ".pfm") and a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    oiio = _oiio()
    if ext in DISPLAY_EXTENSIONS:
        data = encode_display(a, exposure=exposure, tonemap_kind=tonemap)
        fmt = oiio.UINT8
    else:
        data = np.array(a, dtype=np.float32)  # a copy: premultiplied below, caller's untouched
        fmt = oiio.FLOAT
        if data.shape[2] == 4:
            with np.errstate(invalid="ignore"):  # inf × 0: the caller's inf stays theirs
                data[:, :, :3] *= data[:, :, 3:]
    h, w, nch = data.shape
    spec = oiio.ImageSpec(w, h, nch, fmt)
    names = {1: ("Y",), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[nch]
    spec.channelnames = names
    if nch == 4:
        spec.alpha_channel = 3
        if ext == ".png":
            # straight in the file, as given; without this OIIO would divide by alpha
            spec.attribute("oiio:UnassociatedAlpha", 1)
        # (.exr and .tif get the premultiplied data; OIIO tags the TIFF associated)
    if ext in DISPLAY_EXTENSIONS:
        spec.attribute("oiio:ColorSpace", "sRGB")
        if ext != ".png":
            spec.attribute("Compression", "jpeg:95")
    with atomic_path(p) as tmp, c_stderr_captured():
        _write_pixels(oiio, tmp, ext, spec, data, path)


def _write_pixels(oiio, tmp: str, ext: str, spec, data: np.ndarray, path) -> None:
    """Write ``data`` to the file ``tmp`` (a name that is not UTF-8 through its descriptor)."""
    fd = None
    try:
        tmp.encode("utf-8")
        name = tmp
    except UnicodeEncodeError:
        fd = os.open(os.fsencode(tmp), os.O_WRONLY | os.O_TRUNC)
        name = f"/proc/self/fd/{fd}"
    try:
        out = oiio.ImageOutput.create(tmp if fd is None else f"x{ext}")
        if out is None:
            raise OutputError("cannot create writer ({why})", path, why=_first_error(oiio))
        try:
            if not out.open(name, spec) or not out.write_image(np.ascontiguousarray(data)):
                raise OutputError("cannot write ({why})", path, why=_first_error(oiio, out))
        except BaseException:
            out.close()
            raise
        # A full disk often shows only here (the PNG and JPEG writers flush on close) or not
        # at all (an empty file): check both, so a failed write is never renamed into place.
        if not out.close():
            raise OutputError("cannot write ({why})", path, why=_first_error(oiio, out))
        size = os.fstat(fd).st_size if fd is not None else os.path.getsize(tmp)
        if size == 0:
            raise OutputError("cannot write: nothing was written (is the disk full?)", path)
    finally:
        if fd is not None:
            os.close(fd)
