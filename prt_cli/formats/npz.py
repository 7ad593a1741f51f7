"""The sidecar container: reproducible, safely read ``.npz`` archives and their format checks.

Both sidecar files (conventions §5) are ``.npz`` archives of ``NAME.npy`` members: the arrays,
and every metadata value as its own 0-d (or small 1-d) array, so that plain
``numpy.load(path, allow_pickle=False)`` reads them. Writing is reproducible (fixed zip
timestamps: the same arrays give the same bytes) and atomic; values a float32 file cannot hold
are refused rather than written as Inf.

Reading never trusts the file: a member's ``.npy`` header is read first and refused when it
announces an object (pickled) array or more data than the member can hold (a forged header
would otherwise make numpy allocate it — 10¹² floats — before noticing), and each metadata
field prt reads is checked for its type (:func:`check_fields`), so a damaged or foreign file is
one :class:`~prt_cli.errors.FormatError` naming the file and the field, never an internal error.
"""

from __future__ import annotations

import contextlib
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..conventions import FLOAT32_MAX
from ..errors import FormatError, InputError, OutputError
from ..paths import check_input

#: The sidecar version this prt writes. Version 2 (conventions §5, §7): a transport file stores
#: its ``kind``, a lighting file its lights, both their ``convention``.
FORMAT_VERSION = 2
#: The oldest version this prt reads: a newer prt reads every older version.
OLDEST_VERSION = 1


# --------------------------------------------------------------------------- writing

def _to_array(key: str, value) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, (bool, np.bool_)):
        return np.array(bool(value))
    if isinstance(value, (int, np.integer)):
        return np.array(int(value), dtype=np.int64)
    if isinstance(value, (float, np.floating)):
        return np.array(float(value), dtype=np.float64)
    if isinstance(value, str):
        return np.array(value)
    if value is None:
        return np.array("")
    if isinstance(value, (list, tuple)):
        return np.asarray(value)
    raise TypeError(f"metadata {key!r}: unsupported type {type(value).__name__}")


def _from_array(a: np.ndarray):
    if a.ndim == 0:
        return a.item()
    return a


def _meta_payload(meta: dict, taken) -> dict:
    payload = {}
    for k, v in meta.items():
        if k in taken:
            raise ValueError(f"metadata key {k!r} collides with an array")
        payload[k] = _to_array(k, v)
    return payload


def save_npz(path: str | os.PathLike, arrays: dict, meta: dict) -> None:
    """Write arrays + metadata atomically as an uncompressed ``.npz``."""
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    payload.update(_meta_payload(meta, payload))
    for k, v in payload.items():
        if v.dtype == object:
            raise TypeError(f"{k!r}: object arrays are not allowed")
    with atomic_path(path) as tmp:
        _write_npz_reproducibly(tmp, payload)


class NpzWriter:
    """An ``.npz`` written member by member, a large member row block by row block.

    For arrays too large to hold in memory (a glossy bake's visibility): rows are written to
    the file as they arrive and then forgotten. Atomic like :func:`save_npz` (a temporary file
    beside the target, renamed when :meth:`close` succeeds; removed on any exception) and
    byte for byte what :func:`save_npz` writes for the same members in the same order::

        with NpzWriter(path) as out:
            rows = out.rows("visibility", (V, W), "float16")   # any order of row blocks
            rows[0:512] = block                                # cast, checked, written
            ...
            out.add("transport", t)                            # after the rows are complete
            out.close(meta)

    Only one member is open at a time (the zip format writes members one after the other).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = path
        self._atomic = atomic_path(path)
        self._tmp = self._atomic.__enter__()
        self._zip = zipfile.ZipFile(self._tmp, "w", compression=zipfile.ZIP_STORED,
                                    allowZip64=True)
        self._names: set = set()
        self._open = None
        self._closed = False

    def _entry(self, name: str, nbytes: int):
        if self._open is not None:
            raise ValueError(f"member {self._open.name!r} is still being written")
        if name in self._names:
            raise ValueError(f"member {name!r} written twice")
        self._names.add(name)
        info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
        info.external_attr = 0o644 << 16
        # zipfile decides Zip64 from the size for writestr; decide it the same way here.
        return self._zip.open(info, "w", force_zip64=nbytes > zipfile.ZIP64_LIMIT)

    def add(self, name: str, array) -> None:
        """One whole member (an array or a metadata value)."""
        import io

        a = np.asanyarray(array)
        if a.dtype == object:
            raise TypeError(f"{name!r}: object arrays are not allowed")
        buf = io.BytesIO()
        np.lib.format.write_array(buf, a, allow_pickle=False)
        data = buf.getvalue()
        with self._entry(name, len(data)) as fh:
            fh.write(data)

    def rows(self, name: str, shape, dtype, *, check=None) -> "RowMember":
        """Open member ``name`` of ``shape`` (rows first) and ``dtype`` for row blocks
        (:class:`RowMember`); ``check(rows)`` may raise for values the file must not hold."""
        return RowMember(self, name, tuple(int(n) for n in shape), np.dtype(dtype), check)

    def close(self, meta: dict | None = None) -> None:
        """Add the metadata, finish the archive and rename it into place."""
        if self._open is not None:
            self._open.close()
        for k, v in _meta_payload(meta or {}, self._names).items():
            self.add(k, v)
        self._zip.close()
        self._closed = True
        self._atomic.__exit__(None, None, None)

    def abort(self) -> None:
        """Remove the temporary file (nothing reaches the target)."""
        if self._closed:
            return
        self._closed = True
        if self._open is not None:
            self._open.abandon()
        with contextlib.suppress(Exception):
            self._zip.close()
        # atomic_path removes its temporary file when an exception reaches it.
        aborted = RuntimeError("aborted")
        self._atomic.__exit__(RuntimeError, aborted, None)

    def __enter__(self) -> "NpzWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None or not self._closed:
            self.abort()
            if exc_type is None:
                raise ValueError(f"{self.path}: NpzWriter left without close()")


class RowMember:
    """One ``.npy`` member of an :class:`NpzWriter`, written in row order as blocks arrive.

    ``member[a:b] = rows`` takes blocks in any order: a block that continues the written rows
    is written at once (and the blocks it makes contiguous after it); one that arrives early
    waits in memory until its turn, so memory holds only the blocks that overtook a slower
    one. Each block is cast to the member's dtype and passed to ``check`` first. The block
    that completes the member closes it.
    """

    def __init__(self, writer: NpzWriter, name: str, shape: tuple, dtype: np.dtype, check):
        self.name = name
        self.shape = shape
        self.dtype = dtype
        self._check = check
        self._next = 0
        self._waiting: dict = {}
        row = math.prod(shape[1:])
        self._row_bytes = row * dtype.itemsize
        header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                  "shape": shape}
        import io

        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(buf, header)
        head = buf.getvalue()
        self._fh = writer._entry(name, len(head) + shape[0] * self._row_bytes)
        writer._open = self
        self._writer = writer
        self._fh.write(head)

    @property
    def complete(self) -> bool:
        return self._next == self.shape[0]

    def __setitem__(self, index, rows) -> None:
        if not isinstance(index, slice) or index.step not in (None, 1):
            raise TypeError("rows are written by slices a:b")
        a, b, _ = index.indices(self.shape[0])
        with np.errstate(over="ignore", invalid="ignore"):      # check() sees what overflowed
            block = np.ascontiguousarray(rows, dtype=self.dtype)
        if block.shape != (b - a,) + self.shape[1:]:
            raise ValueError(f"{self.name!r}: rows {a}:{b} must have shape "
                             f"{(b - a,) + self.shape[1:]}, got {block.shape}")
        if self._check is not None:
            self._check(block)
        if a < self._next or a in self._waiting:
            raise ValueError(f"{self.name!r}: rows {a}:{b} written twice")
        self._waiting[a] = block
        while self._next in self._waiting:
            block = self._waiting.pop(self._next)
            self._fh.write(memoryview(block).cast("B"))
            self._next += block.shape[0]
        if self.complete:
            self.close()

    def close(self) -> None:
        """Finish the member (done by the block that completes it); ValueError if rows are
        missing."""
        if not self.complete:
            raise ValueError(f"{self.name!r}: only {self._next} of {self.shape[0]} rows were "
                             f"written")
        if self._writer._open is self:
            self._fh.close()
            self._writer._open = None

    def abandon(self) -> None:
        with contextlib.suppress(Exception):
            self._fh.close()
        self._writer._open = None


def check_rows_storable(dtype, name: str, path):
    """A ``check`` for :meth:`NpzWriter.rows`: refuse NaN/Inf and values beyond ``dtype``."""
    limit = float(np.finfo(np.dtype(dtype)).max)

    def check(block: np.ndarray) -> None:
        if not np.all(np.isfinite(block)):
            raise OutputError("refusing to write: '{name}' contains NaN, Inf or values beyond "
                              "{dtype} ({limit:.5g})", path, name=name, dtype=str(dtype),
                              limit=limit)

    return check


#: Zip entries carry this timestamp (the zip epoch) instead of the wall clock, so the same
#: arrays always give the same bytes (make-friendly, content-hashable).
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _write_npz_reproducibly(path: str, payload: dict) -> None:
    """Same layout as ``np.savez`` (uncompressed ``NAME.npy`` members), fixed timestamps."""
    import io

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, arr in payload.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arr), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())


def _check_storable(a: np.ndarray, name: str, path) -> None:
    """Refuse to write NaN/Inf or values that would overflow the file's float32."""
    a = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise OutputError("refusing to write: '{name}' contains NaN or Inf", path, name=name)
    if a.size and np.abs(a).max() > FLOAT32_MAX:
        raise OutputError("refusing to write: '{name}' overflows float32 (|value| up to "
                          "{peak})", path, name=name, peak=f"{np.abs(a).max():.3g}")


# --------------------------------------------------------------------------- reading

#: Deflate cannot expand data by more than about 1032:1, so a deflated member that claims to
#: unpack to more than this many times its stored size is forged (and would make numpy allocate
#: the claimed size before failing).
_DEFLATE_MAX_RATIO = 1032
#: Largest ``.npy`` header prt reads (numpy's own default limit).
_MAX_HEADER = 10000
#: Bytes read per call while filling an array (numpy's own reader uses 256 KiB).
_CHUNK = 1 << 20


def read_npz(path: str | os.PathLike) -> dict:
    """Every array of an ``.npz``, ``{name: ndarray}``, read safely; one-line errors.

    Like ``numpy.load(path, allow_pickle=False)``, but each member's header is checked before
    its array is allocated: object (pickled) arrays, damaged headers, members that are not
    ``.npy`` arrays and arrays larger than the member can hold raise FormatError naming the
    file. A missing file or a folder raises InputError.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError("is a directory, expected a .npz file", path)
    check_input(p)
    if not zipfile.is_zipfile(p):
        # np.load would fall back to unpickling a non-zip file: refuse before that.
        raise FormatError("not a readable .npz file (not a zip archive)", path)
    try:
        archive_size = p.stat().st_size
        out = {}
        with zipfile.ZipFile(p) as zf:
            for info in zf.infolist():
                if info.is_dir():
                    continue
                name = info.filename
                if not name.endswith(".npy"):
                    raise FormatError("not a .npz file of arrays (member {member} is not a .npy "
                                      "array)", path, member=repr(name))
                with zf.open(info) as fh:
                    out[name[:-4]] = _read_member(fh, info, archive_size, path)
        return out
    except (OSError, zipfile.BadZipFile, EOFError, NotImplementedError) as exc:
        raise FormatError("not a readable .npz file ({why})", path,
                          why=exc.__class__.__name__) from None


def member_shapes(path: str | os.PathLike) -> dict:
    """{name: (shape, dtype)} of every array of an ``.npz``, from the headers alone (nothing
    is allocated: what a caller checks before deciding to read a large file). Raises like
    :func:`read_npz` for files that are not ``.npz`` archives of arrays."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", path)
    if not zipfile.is_zipfile(p):
        raise FormatError("not a readable .npz file (not a zip archive)", path)
    out = {}
    try:
        with zipfile.ZipFile(p) as zf:
            for info in zf.infolist():
                if info.is_dir() or not info.filename.endswith(".npy"):
                    continue
                with zf.open(info) as fh:
                    shape, _, dtype = _read_header(fh, repr(info.filename), path)
                out[info.filename[:-4]] = (tuple(shape), dtype)
    except (OSError, zipfile.BadZipFile, EOFError, NotImplementedError) as exc:
        raise FormatError("not a readable .npz file ({why})", path,
                          why=exc.__class__.__name__) from None
    return out


def _read_header(fh, member: str, path):
    """(shape, fortran_order, dtype) of the ``.npy`` stream ``fh``; FormatError if damaged."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            return np.lib.format.read_array_header_1_0(fh, _MAX_HEADER)
        if version in ((2, 0), (3, 0)):
            # 3.0 differs from 2.0 only in allowing UTF-8 field names in the header.
            return np.lib.format.read_array_header_2_0(fh, _MAX_HEADER)
        raise ValueError(version)
    except (ValueError, SyntaxError, TypeError, EOFError):
        raise FormatError("member {member} is not a readable .npy array (damaged header)", path,
                          member=member) from None


def _read_member(fh, info: zipfile.ZipInfo, archive_size: int, path) -> np.ndarray:
    """One ``.npy`` member: header first, checked, then exactly the bytes it announces."""
    member = repr(info.filename)
    shape, fortran, dtype = _read_header(fh, member, path)
    if dtype.hasobject:
        raise FormatError("contains pickled objects; prt never loads those", path)
    count = math.prod(shape)
    nbytes = count * dtype.itemsize
    # What the member can hold: its stored bytes when uncompressed, at most the deflate limit
    # when compressed; the header's announcement must fit.
    if info.compress_type == zipfile.ZIP_STORED:
        capacity = min(info.file_size, info.compress_size, archive_size)
    elif info.compress_type == zipfile.ZIP_DEFLATED:
        capacity = min(info.file_size, _DEFLATE_MAX_RATIO * info.compress_size)
    else:
        raise FormatError("member {member} uses a zip compression prt does not read", path,
                          member=member)
    header = fh.tell()
    if nbytes > capacity - header:
        raise FormatError("member {member} announces a {dtype} array of shape {shape} "
                          "({size}) but holds {held} bytes: damaged or forged", path,
                          member=member, dtype=str(dtype), shape=str(tuple(shape)),
                          size=_size_text(nbytes), held=max(capacity - header, 0))
    if nbytes == 0:
        return np.zeros(shape, dtype=dtype, order="F" if fortran else "C")
    buf = np.empty(nbytes, dtype=np.uint8)
    view = memoryview(buf)
    got = 0
    while got < nbytes:
        # In chunks: one read of the whole member is several times slower (zipfile copies it).
        n = fh.readinto(view[got:got + min(_CHUNK, nbytes - got)])
        if not n:
            raise FormatError("member {member} is truncated ({got} of {size} bytes)", path,
                              member=member, got=got, size=nbytes)
        got += n
    return buf.view(dtype).reshape(shape, order="F" if fortran else "C")


def _size_text(nbytes: int) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes} bytes"


# --------------------------------------------------------------------------- metadata types

#: The types a metadata field can be declared with, and how a message names each.
_TYPE_NAMES = {"int": "an integer", "float": "a finite number", "text": "text",
               "bool": "true or false"}


def _shown(a: np.ndarray) -> str:
    """A short, one-line picture of a stored value for an error message."""
    if a.ndim:
        return f"an array of shape {tuple(a.shape)}"
    if a.dtype.kind == "S":
        return f"bytes {a.item()!r}"[:60]
    text = repr(a.item())
    return text if len(text) <= 40 else text[:37] + "..."


def typed(data: dict, key: str, kind: str, path):
    """``data[key]`` as a Python value of ``kind`` (int, float, text, bool); FormatError if not.

    The member must be a 0-d array of that type: an integer field refuses floats (also NaN),
    text and bytes; a text field refuses bytes and numbers; a float field takes integers too but
    not NaN or Inf. Returns None when the member is absent.
    """
    a = data.get(key)
    if a is None:
        return None
    k = a.dtype.kind
    ok = a.ndim == 0 and {"int": k in "iu", "float": k in "iuf", "text": k == "U",
                          "bool": k == "b"}[kind]
    if ok and kind == "float" and not math.isfinite(float(a)):
        ok = False
    if not ok:
        raise FormatError("'{field}' must be {what}, got {got}", path, field=key,
                          what=_TYPE_NAMES[kind], got=_shown(a))
    return {"int": int, "float": float, "text": str, "bool": bool}[kind](a.item())


def check_fields(data: dict, fields: dict, path) -> None:
    """Check every field of ``fields`` ({name: kind}) that ``data`` has (see :func:`typed`)."""
    for key, kind in fields.items():
        typed(data, key, kind, path)


#: Fields every sidecar carries (conventions §5).
COMMON_FIELDS = {"format": "text", "version": "int", "bands": "int", "convention": "text"}


def check_format(data: dict, expected: str, path) -> int:
    """Check the ``format`` and ``version`` entries; returns the file's version.

    Refuses a foreign file, a file of the other sidecar kind, and versions outside
    :data:`OLDEST_VERSION` … :data:`FORMAT_VERSION`.
    """
    fmt = data.get("format")
    if fmt is None:
        raise FormatError("not a prt file (no 'format' entry); expected {expected}", path,
                          expected=expected)
    fmt = typed(data, "format", "text", path)
    if fmt != expected:
        raise FormatError("is a {got} file, expected {expected}", path, got=repr(fmt),
                          expected=repr(expected))
    version = typed(data, "version", "int", path)
    if version is None or version < OLDEST_VERSION:
        raise FormatError("has no valid 'version' entry", path)
    if version > FORMAT_VERSION:
        raise FormatError("format version {got} is newer than this prt understands ({ours})",
                          path, got=version, ours=FORMAT_VERSION)
    return version

