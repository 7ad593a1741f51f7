"""A new UV atlas with xatlas (PyPI ``xatlas``), run in a child process.

xatlas segments the surface into charts, flattens each and packs them into one N×N atlas
with a few texels of padding between charts (``bilinear``: so a bilinear lookup near a
chart's edge never reads its neighbour). It is C++ behind a thin binding, and it is known to
crash (segfault, abort) on some large or broken meshes: running it in a child process keeps a
crash from taking prt down — the parent names what happened in one line
(:class:`~prt_cli.errors.InputError`) and nothing was written. The child reads the positions
and faces from a temporary .npz and writes the corner UVs back into another; it needs no
pickled Python state.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import InputError

#: Texels of padding xatlas keeps between charts (the dilation fills them: raster.GUTTER).
PADDING = 2

#: The share of the N×N atlas the charts' texel density is chosen to fill (xatlas's own
#: guess when given a resolution). xatlas's packer reaches less on real meshes (42–70 %
#: measured), so the packed atlas comes out larger than N. prt 0.x then packed the charts
#: again at the density that fits — and xatlas cut the charts again, which is most of its
#: time: the dragon's 100 k triangles took twice 40 s. Now the charts are packed once, with
#: :data:`PACK_PADDING` texels between them, and the packed atlas is scaled into N by one
#: factor: an atlas up to 1.5× too wide shrinks and keeps :data:`PADDING` texels (one too
#: small grows). Coverage within a few per cent of the two passes' (docs/benchmarks.md).
FIRST_FILL = 0.75

#: Texels of padding the charts are packed with: more than PADDING, so that an atlas that
#: comes out larger than N can be shrunk into it (by up to PADDING / PACK_PADDING) and keep
#: PADDING texels between charts; beyond that the charts are packed again at a density that
#: fits (a mesh whose charts pack below a third of the area: none measured).
PACK_PADDING = 3

#: xatlas's chart and pack options beside the resolution (docs/benchmarks.md measures them:
#: time, charts, coverage, texel density spread).
CHART_OPTIONS: dict = {}
PACK_OPTIONS: dict = {"bilinear": True}

#: The child's time limit (seconds): xatlas on 1 M triangles takes a few minutes here.
TIMEOUT = 3600.0


#: The bounding-box diagonal (world units) a mesh is scaled to for xatlas: measured on the
#: demo's sphere on a plane, the teapot and the bunny at 1e-3, 1, 10 and 100, charts and atlas
#: use were best at 1–10 and broke down at 1e-3.
UNWRAP_DIAGONAL = 10.0


def unwrap(vertices: np.ndarray, faces: np.ndarray, size: int, *, path=None, progress=None,
           options: dict | None = None):
    """Corner UVs (F, 3, 2) float64 in [0, 1] (prt's convention, v up) and the chart count of
    a new N×N atlas of the mesh (vertices (V, 3), faces (F, 3)). progress : an object with
    ``update(0)``, called every 0.2 s while xatlas runs (:class:`prt_cli.progress.Ticker`);
    options : {"chart": {…}, "pack": {…}, "first_fill": x} in place of :data:`CHART_OPTIONS`,
    :data:`PACK_OPTIONS`, :data:`FIRST_FILL` (for bench/bench_texels.py's comparison).

    Raises :class:`~prt_cli.errors.InputError` naming ``path`` when xatlas is missing,
    crashes, or returns something other than one atlas of the mesh's faces.
    """
    try:
        import xatlas  # noqa: F401  (in the parent only to refuse early and clearly)
    except ImportError:
        raise InputError("needs a UV atlas and xatlas is not installed (pip install xatlas), "
                         "or give the mesh usable UVs of its own", path) from None
    # A layout does not depend on the mesh's size or place, but xatlas's area and length
    # tolerances are absolute: a millimetre-sized mesh came back as one chart of 4 texels, the
    # Stanford bunny at its own scale (a 0.25 m diagonal) as 1,053 charts filling 7.6 % of the
    # atlas (61 charts, 43 % at a 1–10 m diagonal), and a mesh far from the origin loses its
    # shape to float32. Unwrap it centred, at UNWRAP_DIAGONAL.
    v = np.asarray(vertices, np.float64)
    if v.size:
        lo, hi = v.min(axis=0), v.max(axis=0)
        v = (v - 0.5 * (lo + hi)) * (UNWRAP_DIAGONAL
                                     / max(float(np.linalg.norm(hi - lo)), 1e-300))
    with tempfile.TemporaryDirectory(prefix="prt-xatlas-") as tmp:
        src, dst = Path(tmp, "mesh.npz"), Path(tmp, "atlas.npz")
        np.savez(src, vertices=v.astype(np.float32),
                 faces=np.asarray(faces, np.uint32), size=np.int64(size),
                 padding=np.int64(PADDING), options=np.array(json.dumps(options or {})))
        env = dict(os.environ, OMP_NUM_THREADS="1")
        proc = _run_child([sys.executable, "-m", "prt_cli.atlas.unwrap", str(src), str(dst)],
                          env, progress)
        if proc is None:
            raise InputError(f"xatlas took more than {TIMEOUT:g} s to unwrap its "
                             f"{len(faces):,} triangles; give the mesh UVs of its own",
                             path) from None
        if proc.returncode != 0:
            raise InputError(f"xatlas {_how(proc)} unwrapping its {len(faces):,} triangles; "
                             "give the mesh usable UVs of its own (--uv mesh)", path)
        with np.load(dst) as got:
            cuv, charts, atlases = got["corner_uv"], int(got["charts"]), int(got["atlases"])
    if atlases != 1 or cuv.shape != (len(faces), 3, 2) or not np.isfinite(cuv).all():
        raise InputError(f"xatlas made {atlases} atlases of shape {cuv.shape} for its "
                         f"{len(faces):,} triangles (one was asked for); give the mesh UVs of "
                         "its own", path)
    return np.clip(cuv.astype(np.float64), 0.0, 1.0), charts


def _run_child(command: list, env: dict, progress):
    """Run the xatlas child to its end: a finished :class:`subprocess.CompletedProcess` (its
    output as text), or None when it ran past :data:`TIMEOUT` (it is killed). ``progress``
    (``update(0)``) is ticked every 0.2 s meanwhile — xatlas says nothing until it is done,
    a minute on 100 k triangles; an interrupt kills the child before the caller's temporary
    folder goes."""
    deadline = time.monotonic() + TIMEOUT
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, env=env) as child:
        try:
            while True:
                try:
                    out, err = child.communicate(timeout=0.2)
                    break
                except subprocess.TimeoutExpired:
                    if time.monotonic() > deadline:
                        child.kill()
                        child.communicate()
                        return None
                    if progress is not None:
                        progress.update(0)
        except BaseException:
            child.kill()
            raise
    return subprocess.CompletedProcess(command, child.returncode, out, err)


def _how(proc) -> str:
    """What ended the child: a signal by name, or the last line it printed."""
    if proc.returncode < 0:
        try:
            name = signal.Signals(-proc.returncode).name
        except ValueError:
            name = f"signal {-proc.returncode}"
        return f"crashed ({name})"
    last = (proc.stderr or "").strip().splitlines()
    return f"failed ({last[-1][:200] if last else f'exit {proc.returncode}'})"


def _options(kind, values: dict):
    out = kind()
    for name, value in values.items():
        setattr(out, name, value)
    return out


def _child(src: str, dst: str) -> None:
    """The child process: xatlas on the mesh of ``src``, corner UVs into ``dst``.

    One pass: the charts are packed, :data:`PACK_PADDING` texels apart, at the texel density
    that fills :data:`FIRST_FILL` of the N×N atlas, into an atlas as large as they need
    (resolution 0: xatlas grows it), and the result is scaled by one factor so that its
    larger side is N: the layout is kept and the padding stays at least :data:`PADDING`.
    Only if that would take the padding below PADDING are the charts packed again, at a
    density that fits.
    """
    import xatlas

    with np.load(src) as m:
        v, f = m["vertices"], m["faces"]
        size, min_padding = int(m["size"]), int(m["padding"])
        options = json.loads(str(m["options"]))
    chart_options = options.get("chart", CHART_OPTIONS)
    pack_options = options.get("pack", PACK_OPTIONS)
    first_fill = float(options.get("first_fill", FIRST_FILL))
    padding = int(options.get("padding", PACK_PADDING))
    area = float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                      axis=1).sum())
    atlas = xatlas.Atlas()
    atlas.add_mesh(v, f)
    density = size * math.sqrt(first_fill / max(area, 1e-30))
    for _ in range(3):
        pack = _options(xatlas.PackOptions, {**pack_options, "padding": padding,
                                             "resolution": 0, "texels_per_unit": density})
        atlas.generate(_options(xatlas.ChartOptions, chart_options), pack)
        fit = size / max(atlas.width, atlas.height)
        if fit * padding >= min_padding:
            break
        density *= fit * padding / min_padding * 0.99
    vmap, idx, uvs = atlas[0]
    if idx.shape != f.shape:
        raise SystemExit(f"xatlas returned {idx.shape[0]} faces for {f.shape[0]}")
    # xatlas's uvs are normalised to its own width × height (u right, v down from the top of
    # the image); as texels of the N×N atlas they are scaled by one factor so that the
    # larger side is N. prt's UVs have v up.
    w, h = atlas.width, atlas.height
    cuv = uvs[idx].astype(np.float64)
    cuv[..., 0] *= w * fit / size
    cuv[..., 1] = 1.0 - cuv[..., 1] * (h * fit / size)
    np.savez(dst, corner_uv=cuv, charts=np.int64(atlas.chart_count),
             atlases=np.int64(atlas.atlas_count))


if __name__ == "__main__":
    _child(*sys.argv[1:3])
