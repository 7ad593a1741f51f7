"""The glossy transports in the viewer's data: what the page needs to evaluate M_p·l and the lobe.

A glossy file holds, beside its diffuse part, each vertex's visibility v_p at 2n − 1 bands
(W = (2n − 1)² numbers), with M_p = G·v_p exactly (conventions §8, :mod:`prt_cli.transport.glossy`),
or its CPCA (Sloan, Hall, Hart & Snyder 2003): cluster means and bases, and per vertex a
cluster and N weights. The page does what :class:`~prt_cli.render.glossy.GlossyShader` does:

1. per lighting change, on the CPU (JavaScript, float64), the table A_w = G_w·l — the
   lighting multiplied into the Gaunt coefficients G_ij,w (:func:`gaunt_arrays`, sparse: 5,605
   non-zero of 156,816 at 6 bands) — W × n² × 3 numbers;
2. per lighting change, on the GPU, one *transfer pass*: M_p·l = Σ_w v_p,w A_w for every row,
   rendered into a float texture array of n²·3 numbers a row (the *lit* texture). For a raw
   file the rows are the vertices' visibilities; for a CPCA file the pass runs over the
   K·(N + 1) cluster means and basis vectors, and a second pass combines each vertex's
   M_p·l = (m_k·l) + Σ_n w_pn (b_kn·l) from its cluster's lit vectors (Sloan et al. §4);
3. per pixel, the three corners' lit vectors interpolated with the pixel's barycentrics and
   dotted with ks·ρ_l·Y(r) at the mirror direction r of the view — prt render's order.

Layout of every per-row array here (:class:`PlanarLayout`): row i's numbers 4p … 4p + 3 are
texel (i mod 2048, ⌊i / 2048⌋ mod 2048) of layer p·S + ⌊i / 2048²⌋ (S slices of 2048² rows)
of an RGBA32F 2-D texture array — one *plane* per group of four numbers, so that a pass that
writes one plane of every row renders one layer, and a fragment that needs one row's numbers
reads the same (x, y) of successive layers.

Limits: a glossy transport's textures on the GPU (the transfer rows, the CPCA weights, the lit
texture) must fit :data:`MAX_GLOSSY_GPU_BYTES`, and its bands the one table block a transfer
pass reads (:data:`MAX_TABLE_VEC4`: up to 8 bands, prt's glossy limit).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: Rows of one texture row and of one slice's side: the smallest MAX_TEXTURE_SIZE of WebGL2.
PLANAR_WIDTH = 2048
#: Rows of one slice (2048²).
SLICE_ROWS = PLANAR_WIDTH * PLANAR_WIDTH
#: The smallest MAX_ARRAY_TEXTURE_LAYERS of WebGL2.
MAX_PLANAR_LAYERS = 256
#: GPU memory one glossy transport's textures may take: 1 GiB, what a laptop's integrated GPU
#: can spare for one page. A raw 6-band transport takes 928 B a vertex (its 121-number
#: visibility in 31 texels, its lit vectors in 27, 16 B each), so ~1.1 M vertices; 8 bands
#: 1,680 B (~640 k vertices); a CPCA file of 8 components 480 B (6 bands: its weights in 3
#: texels), ~2.2 M vertices.
MAX_GLOSSY_GPU_BYTES = 2 ** 30
#: vec4 of one transfer-pass table block (4 output planes × 4·⌈W/4⌉ rows): the 16 KB every
#: WebGL2 implementation gives a uniform block. 8 bands (W = 225) take 912.
MAX_TABLE_VEC4 = 1024


@dataclass(frozen=True)
class PlanarLayout:
    """``count`` rows of ``planes`` RGBA texels each, laid out as the module docstring says."""

    count: int
    planes: int

    @property
    def slices(self) -> int:
        return max(1, -(-self.count // SLICE_ROWS))

    @property
    def height(self) -> int:
        return PLANAR_WIDTH if self.slices > 1 else max(1, -(-self.count // PLANAR_WIDTH))

    @property
    def layers(self) -> int:
        return self.planes * self.slices

    @property
    def shape(self) -> tuple:
        return (self.layers, self.height, PLANAR_WIDTH, 4)

    @property
    def nbytes(self) -> int:
        return self.layers * self.height * PLANAR_WIDTH * 16

    def to_json(self) -> dict:
        return {"count": self.count, "planes": self.planes, "slices": self.slices,
                "height": self.height, "layers": self.layers}


@dataclass
class PlanarArray:
    """Rows (count, C) of numbers laid out as :class:`PlanarLayout` planes of four (zero-padded),
    written plane by plane and in chunks of rows, without a padded copy of the whole."""

    rows: np.ndarray
    layout: PlanarLayout
    dtype: str = "float32"

    CHUNK = 1 << 16

    @classmethod
    def of(cls, rows, dtype: str = "float32") -> "PlanarArray":
        rows = np.asarray(rows)
        return cls(rows, PlanarLayout(int(rows.shape[0]), -(-int(rows.shape[1]) // 4)), dtype)

    @property
    def shape(self) -> tuple:
        return self.layout.shape

    def write(self, f) -> None:
        lay, r = self.layout, self.rows
        per_slice = lay.height * PLANAR_WIDTH
        dt = np.dtype(self.dtype).newbyteorder("<")
        for p in range(lay.planes):
            cols = r[:, 4 * p:4 * p + 4]
            for s in range(lay.slices):
                start, stop = s * SLICE_ROWS, min((s + 1) * SLICE_ROWS, lay.count)
                for a in range(start, stop, self.CHUNK):
                    b = min(a + self.CHUNK, stop)
                    block = np.zeros((b - a, 4), dtype=dt)
                    block[:, :cols.shape[1]] = cols[a:b]
                    f.write(block.tobytes())
                f.write(bytes((per_slice - max(0, stop - start)) * 16))


def unpack_planar(texels: np.ndarray, layout: dict, n_values: int) -> np.ndarray:
    """Rows (count, n_values) back from a :class:`PlanarArray`'s texels (for tests)."""
    count, planes, slices = int(layout["count"]), int(layout["planes"]), int(layout["slices"])
    t = texels.reshape(planes, slices, -1, 4)
    rows = t.transpose(1, 2, 0, 3).reshape(slices * t.shape[2], planes * 4)
    return rows[:count, :n_values]


@functools.lru_cache(maxsize=None)
def gaunt_arrays(n_bands: int) -> tuple[np.ndarray, np.ndarray]:
    """The non-zero real Gaunt coefficients G_ij,w = ∫ Y_i Y_j Y_w dω of an n-band glossy
    transport (:func:`prt_cli.transport.glossy.gaunt`, exact to float64 rounding) as the page
    reads them: (index (nnz, 3) uint32 rows (i, j, w), value (nnz,) float64)."""
    from ..transport.glossy import gaunt

    g = gaunt(n_bands)
    i, j, w = np.nonzero(g)
    return (np.stack([i, j, w], axis=1).astype(np.uint32),
            np.ascontiguousarray(g[i, j, w], dtype=np.float64))


def lit_planes(n_bands: int) -> int:
    """Planes of the lit texture: n² coefficients per channel, each channel padded to a whole
    number of texels, R then G then B."""
    return 3 * (-(-n_bands * n_bands // 4))


def glossy_entry(transport, shader, index: int, path: str = "the transport"
                 ) -> tuple[dict, list]:
    """Header entry and arrays of a glossy or glossy-cpca transport's glossy part.

    shader : prt render's :class:`~prt_cli.render.glossy.GlossyShader` of it (its lobe: the
    specular colour and exponent, defaults resolved, and its notes). Returns (entry, [(name,
    array)]) — the Gaunt arrays are named by band count (``gaunt6_index``, ``gaunt6_value``),
    shared by transports of the same bands. ParameterError when it would not fit
    (module docstring).
    """
    from ..transport.glossy import bands_from_visibility, visibility_size

    arrays = dict(getattr(transport, "arrays", None) or {})
    n = int(shader.bands)
    w = visibility_size(n)
    q = lit_planes(n)
    if 16 * -(-w // 4) > MAX_TABLE_VEC4:
        raise ParameterError("{what}: {n}-band glossy transfer is more than the viewer's "
                             "transfer pass holds (8 bands)", what=path, n=n)
    n_vertices = int(np.asarray(transport.transport).shape[0])
    out = []
    if "visibility" in arrays:
        vis = arrays["visibility"]
        if bands_from_visibility(vis.shape[1]) != n:
            raise ParameterError("{what}: its visibility does not hold {n} bands", what=path, n=n)
        rows = PlanarArray.of(vis)
        out.append((f"glossy{index}", rows))
        form = {"form": "raw", "rows": {"array": f"glossy{index}",
                                        "layout": rows.layout.to_json()},
                "weights": None, "clusters": 0, "components": 0, "error": None}
        extra = 0
    else:
        mean = np.asarray(arrays["cpca_mean"], dtype=np.float32)
        basis = np.asarray(arrays["cpca_basis"], dtype=np.float32)
        k, m = basis.shape[:2]
        vectors = np.concatenate([mean[:, None, :], basis], axis=1).reshape(k * (m + 1), w)
        cluster = np.asarray(arrays["cpca_cluster"]).astype(np.float32)
        weights = np.concatenate([cluster[:, None], np.asarray(arrays["cpca_weights"],
                                                                dtype=np.float32)], axis=1)
        rows, wts = PlanarArray.of(vectors), PlanarArray.of(weights)
        out += [(f"glossy{index}", rows), (f"cpca_weights{index}", wts)]
        meta = getattr(transport, "meta", {}) or {}
        error = meta.get("cpca_error")
        form = {"form": "cpca", "rows": {"array": f"glossy{index}",
                                         "layout": rows.layout.to_json()},
                "weights": {"array": f"cpca_weights{index}", "layout": wts.layout.to_json()},
                "clusters": int(k), "components": int(m),
                "error": None if error is None else float(error)}
        extra = wts.layout.nbytes + PlanarLayout(k * (m + 1), q).nbytes
    lit = PlanarLayout(n_vertices, q)
    gpu = rows.layout.nbytes + extra + lit.nbytes
    if gpu > MAX_GLOSSY_GPU_BYTES:
        raise ParameterError(
            "{what}: its glossy part needs {need:.2f} GiB of GPU textures ({v} vertices, {n} "
            "bands{form}), more than the {hi:.0f} GiB the viewer allows a transport; compress "
            "it (prt bake --compress K:N) or use fewer bands or a smaller mesh", what=path,
            need=gpu / 2 ** 30, v=n_vertices, n=n,
            form=", CPCA" if form["form"] == "cpca" else ", raw", hi=MAX_GLOSSY_GPU_BYTES / 2 ** 30)
    for layout in (rows.layout, lit):
        if layout.layers > MAX_PLANAR_LAYERS:
            raise ParameterError("{what}: its glossy part needs {k} texture layers, more than "
                                 "the {hi} every WebGL2 browser supports", what=path,
                                 k=layout.layers, hi=MAX_PLANAR_LAYERS)
    gi, gv = gaunt_arrays(n)
    out += [(f"gaunt{n}_index", gi), (f"gaunt{n}_value", gv)]
    entry = {**form, "bands": n, "vis_coeffs": w, "lit": lit.to_json(),
             "gaunt": {"index": f"gaunt{n}_index", "value": f"gaunt{n}_value",
                       "count": int(len(gv))},
             "specular": [float(x) for x in shader.specular],
             "exponent": float(shader.exponent),
             "notes": list(shader.notes)}
    return entry, out
