"""A per-texel transport in the viewer's data (conventions §11): the atlas its rows are read
through.

The page shows a ``diffuse-texel``, ``diffuse-texel-rgb`` or ``glossy-texel`` file as
:mod:`prt_cli.render.texel` renders it, in the same order:

1. per lighting change, the radiance pass — the per-vertex one, run over the file's P rows
   instead of the vertices — gives every row's Σ_i l_i T_p,i (with the split-off lights'
   bounce light through T − T⁰ or the indirect part at more bands, and a two-sided bake's back
   rows beside the front's), copied into a texture; a glossy-texel file's transfer pass gives
   every row's M_p·l as per vertex;
2. per fragment, the atlas UV (its triangle's corners' ``atlas_uv`` interpolated), the four
   texels around it through the texel → row map ``texel_rows`` with bilinear weights —
   :func:`prt_cli.atlas.bilinear_taps`, renormalised where a tap reads nothing —, those rows'
   radiance mixed (times the albedo at the fragment), and for glossy-texel their lit vectors
   mixed and dotted with the lobe at the mirror direction.

Rows and the radiance of rows, not the transport as an N×N image: an atlas image of the
transport (``prt_cli.atlas.atlas_image``, gutters and empty texels included) would hold N²·n²
numbers where the rows hold P·n² (P the covered texels), need filterable float32 textures
(``OES_texture_float_linear``, which WebGL2 does not guarantee) and cost ⌈n²/4⌉ filtered reads
per fragment every frame, where this costs 8 reads a fragment and the rows' dot products only
when the light changes (docs/viewer.md has the figures).

Arrays per distinct atlas (transports of the same atlas share them): ``atlas<k>_rows`` (N, N)
int32, the texel → row map (−1: none; row 0 of the atlas at v = 1), and ``atlas<k>_uv``
(F, 3, 2) float32, every face corner's atlas UV.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..errors import ParameterError
from .data import MAX_TEXTURE_SIDE


def atlas_key(arrays: dict) -> str:
    """A key equal for two files of the same atlas (the same map and corner UVs)."""
    h = hashlib.sha1()
    for name in ("texel_rows", "atlas_uv"):
        a = np.ascontiguousarray(arrays[name])
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def texel_entry(transport, index: int, shared: dict, path: str = "the transport"
                ) -> tuple[dict, list]:
    """Header entry ``texel`` and the arrays [(name, array)] of a per-texel transport's
    atlas. shared : {atlas key: entry} of the atlases already added (updated here: a second
    file of the same atlas adds no array). ParameterError when the atlas is beyond what a
    browser loads (its side above :data:`~.data.MAX_TEXTURE_SIDE`)."""
    arrays = transport.arrays
    rows = np.ascontiguousarray(arrays["texel_rows"], dtype=np.int32)
    n = int(rows.shape[0])
    if n > MAX_TEXTURE_SIDE:
        raise ParameterError("{what}: its {n}x{n} atlas is larger than the {hi}x{hi} textures "
                             "of the viewer", what=path, n=n, hi=MAX_TEXTURE_SIDE)
    key = atlas_key(arrays)
    if key in shared:
        return dict(shared[key]), []
    p = int(np.asarray(transport.transport).shape[0])
    entry = {"size": n, "rows": p, "map": f"atlas{index}_rows", "corner_uv": f"atlas{index}_uv"}
    shared[key] = entry
    return dict(entry), [(entry["map"], rows),
                         (entry["corner_uv"], np.asarray(arrays["atlas_uv"], dtype=np.float32))]
