"""Ray casting against a triangle mesh with Embree (embreex), threaded over a pool.

One :class:`RayCaster` holds one committed Embree scene of the mesh's triangles and answers two
queries in bulk:

- :meth:`RayCaster.occluded` — any-hit "is anything within ``tfar``?" (shadow rays);
- :meth:`RayCaster.intersect` — closest hit: triangle index and barycentrics (gathering).

Embree's rays start at ``tnear = 0`` (embreex does not expose tnear), so callers offset their
origins off the surface themselves (``p + ε n`` with ε ∝ :attr:`RayCaster.scale`).

The local frame. Embree holds the triangles in float32, whose spacing at a coordinate x is
about 6e-8·|x|: a unit-size scene placed at 1e4 (a geo-referenced scan, a CAD part in its
assembly's coordinates) would have its vertices rounded by 1e-3 of its size and its ray
origins too, enough to start a ray below the surface it leaves. So the scene is traced in a
frame local to it: its triangles and every ray origin are moved by
:attr:`RayCaster.frame_origin` (:func:`local_frame`: the bounding box's centre, snapped towards
zero to a multiple of the power of two at or above the box's diagonal) in float64 *before* the
cast to float32, and float32 then resolves the scene as finely as if it sat at the world's
origin. Directions, distances, triangles and barycentrics do not depend on the frame. Because
the snap leaves the frame at the world's origin for any scene whose centre lies within its
diagonal of it, such scenes are traced exactly as before, bit for bit. Queries take world
origins (float64 keeps them exact) unless ``local=True`` says they are in the frame already
(:meth:`RayCaster.local`), which the bake and the render's primary rays use to convert each
origin once before it is repeated for many rays.

Threads: embreex's ``scene.run`` traces one ray after another in C but releases the GIL, so the
batch is cut into chunks of ~128 k rays traced concurrently by a ``ThreadPoolExecutor``. Every
ray's answer depends on that ray alone, so results are identical for any thread count or chunk
size.

Robustness: Embree's default (``robust=False``) traversal is ~25 % faster than
``RTC_SCENE_FLAG_ROBUST`` but is not watertight: a ray passing exactly through a shared edge or
vertex can slip between the two triangles. Measured here (tests/test_raycast.py): rays shot from
just inside a closed icosphere leak at a rate of about 1–2 per million with ``robust=False`` and
never with ``robust=True``. For Monte Carlo transport a leak rate of 2·10⁻⁶ biases a
per-vertex estimate by at most that fraction, four orders of magnitude below the sampling noise
of even 16,384 samples per vertex (1/√S ≈ 8·10⁻³), so prt bakes with ``robust=False``; pass
``robust=True`` where an exact count matters (e.g. inside/outside tests).

References
[1] I. Wald, S. Woop, C. Benthin, G. S. Johnson, M. Ernst, "Embree: A Kernel Framework for
    Efficient CPU Ray Tracing", ACM TOG 33(4), 2014.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from .conventions import MAX_COORDINATE
from .parallel import available_cores

#: Rays per ``scene.run`` call: large enough to amortise the Python call (~µs) and the output
#: allocation, small enough that a 2-thread pool stays balanced on small batches.
CHUNK_RAYS = 1 << 17

#: Smallest piece of a batch handed to one thread.
MIN_PIECE = 1 << 14

#: Embree's "no tfar": embreex fills 1e37 when no distance is given.
FAR = 1e37

# MAX_COORDINATE (conventions §10) is the largest |coordinate| a scene may have. Embree works
# in float32: a hit distance is a ratio whose numerator is a triple product of coordinate
# differences (∝ x³), which overflows float32 (3.4e38) from x ≈ 7e12 on. Measured on an
# icosphere scaled by k: hit distances are exact to 4e-7 (relative) up to k = 1e13 and come
# back Inf from k = 1e14; occlusion answers turn wrong from k = 1e19 (squares overflow);
# beyond 3.4e38 the float32 cast itself is Inf. 1e12 leaves room for differences of a few
# times the largest coordinate.


class Pending:
    """A batch being traced on the pool; :meth:`result` waits and returns the answer."""

    def __init__(self, futures, out):
        self._futures = futures
        self._out = out

    def result(self):
        for f in self._futures:
            f.result()  # re-raises a worker's exception here
        self._futures = []
        return self._out


class Hits(NamedTuple):
    """Closest hits of N rays.

    prim : (N,) int32, triangle index (row of ``faces``), −1 for a miss.
    u, v : (N,) float32 barycentrics, hit point = (1−u−v)·v0 + u·v1 + v·v2 (undefined on a miss).
    t    : (N,) float32 ray parameter of the hit (distance for unit directions; FAR on a miss).
    """

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray


def local_frame(vertices) -> tuple[np.ndarray, float]:
    """The frame rays are traced in (module docstring): ((3,) float64 origin, extent).

    vertices : (V, 3) float, world units (V ≥ 1). The origin is the bounding box's centre c
    snapped towards zero to a multiple of 2^⌈log₂ D⌉ (D the box's diagonal): every component
    within 2D of c's, and 0 wherever |c| < 2^⌈log₂ D⌉, so a scene modelled about the world's
    origin keeps it. (A power-of-two multiple is also exact in float64.) extent : the largest
    |coordinate| of a vertex in that frame, world units — with D, the scale that float32
    rounds the scene's rays by.
    """
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    diagonal = float(np.linalg.norm(hi - lo))
    if diagonal > 0.0:
        step = 2.0 ** math.ceil(math.log2(diagonal))
        origin = np.trunc(centre / step) * step
    else:                                   # a single point (degenerate triangles only)
        origin = centre
    origin = origin + 0.0                   # no −0.0: it would print as such, nothing else
    extent = float(np.max(np.abs(v - origin))) if v.size else 0.0
    return origin, extent


def _f32_rows(a, name: str, n: int | None = None, origin: np.ndarray | None = None
              ) -> np.ndarray:
    if origin is not None:
        # world points into the local frame in float64, then one rounding to float32
        a = np.asarray(a, dtype=np.float64)
        if a.ndim == 2 and a.shape[1] == 3:
            a = a - origin
    a = np.ascontiguousarray(a, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be (N, 3), got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} has {a.shape[0]} rows, expected {n}")
    return a


class RayCaster:
    """An Embree scene of one triangle mesh, queried in bulk on a thread pool.

    Parameters
    ----------
    vertices : (V, 3) float, positions (converted once to Embree's float32).
    faces : (F, 3) int, vertex indices of each triangle (F ≥ 1).
    threads : worker threads (default: all cores available to this process).
    robust : use Embree's watertight (robust) traversal; see the module docstring.

    Attributes
    ----------
    scale : float, diagonal of the axis-aligned bounding box (world units).
    frame_origin : (3,) float64, the world point the scene is traced about
        (:func:`local_frame`); local coordinates are world − frame_origin.
    extent : float, the largest |local coordinate| of a vertex (world units).
    threads : int, number of threads used per query.
    """

    def __init__(self, vertices, faces, *, threads: int | None = None, robust: bool = False,
                 chunk: int = CHUNK_RAYS):
        from embreex import mesh_construction as mc
        from embreex import rtcore_scene as rs

        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must be (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1:
            raise ValueError(f"faces must be (F, 3) with F >= 1, got {f.shape}")
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise ValueError("faces index outside the vertex array")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices contain NaN or Inf")
        if np.abs(v).max() > MAX_COORDINATE:
            raise ValueError(f"vertex coordinates beyond ±{MAX_COORDINATE:g} (float32 overflow)")
        self.threads = int(threads) if threads else available_cores()
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self.chunk = int(chunk)
        self.robust = bool(robust)
        lo, hi = v.min(axis=0), v.max(axis=0)
        self.scale = float(np.linalg.norm(hi - lo))
        self.frame_origin, self.extent = local_frame(v)
        self._moved = bool(np.any(self.frame_origin != 0.0))
        self.n_faces = int(f.shape[0])

        self._scene = rs.EmbreeScene(robust=self.robust)
        # The (F, 3, 3) triangle-soup form: one array, no index validation inside embreex.
        local = v - self.frame_origin if self._moved else v
        tris = np.ascontiguousarray(local.astype(np.float32)[f])
        self._mesh = mc.TriangleMesh(self._scene, tris)
        # scene.run commits lazily on its first call; do it now, single-threaded, so that
        # concurrent first calls from the pool cannot race on the commit.
        self._scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32),
                        query="OCCLUDED")
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    # ------------------------------------------------------------------ plumbing
    def close(self) -> None:
        """Shut the thread pool down (the scene is freed with the object)."""
        if self._pool is not None:
            # cancel_futures: after Ctrl-C, queued pieces are dropped rather than traced.
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "RayCaster":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _spans(self, n: int) -> list[tuple[int, int]]:
        # Several pieces per thread so the pool's queue balances the threads' load; pieces of
        # at least MIN_PIECE rays keep the per-call overhead (~10 µs) negligible.
        size = min(self.chunk, max(MIN_PIECE, math.ceil(n / (4 * self.threads))))
        return [(a, min(a + size, n)) for a in range(0, n, size)]

    def _submit(self, fn, n: int, out) -> "Pending":
        return self._submit_spans(fn, self._spans(n), out)

    def _submit_spans(self, fn, spans, out) -> "Pending":
        if self._pool is None or len(spans) == 1:
            for a, b in spans:
                fn(a, b)
            return Pending([], out)
        return Pending([self._pool.submit(fn, a, b) for a, b in spans], out)

    def local(self, points) -> np.ndarray:
        """World points (N, 3) (or (3,)) in the caster's local frame, float64: what a query
        with ``local=True`` takes (cast to float32 by the query, or by the caller before it
        repeats an origin for many rays). The same array when the frame is the world's."""
        p = np.asarray(points, dtype=np.float64)
        return p - self.frame_origin if self._moved else p

    def _origins(self, origins, local: bool, n: int | None = None) -> np.ndarray:
        return _f32_rows(origins, "origins", n,
                         None if local or not self._moved else self.frame_origin)

    @staticmethod
    def _tfar(tfar, n: int) -> np.ndarray | None:
        if np.ndim(tfar) == 0:
            t = float(tfar)
            return None if not math.isfinite(t) or t >= FAR else np.full(n, t, np.float32)
        t = np.array(tfar, dtype=np.float32).reshape(-1)  # a copy: embree writes tfar back
        if t.shape[0] != n:
            raise ValueError(f"tfar has {t.shape[0]} entries, expected {n}")
        return np.minimum(t, np.float32(FAR))

    # ------------------------------------------------------------------ queries
    def occluded(self, origins, dirs, tfar=math.inf, *, local: bool = False) -> np.ndarray:
        """Any-hit test of N rays ``origins + t·dirs``, 0 < t < ``tfar``.

        origins : (N, 3) float world points (float64 keeps a far scene's origins exact), or
        (N/k, 3) shared by k runs of N/k rays (ray i starts at origins[i mod N/k]: several
        rays from each of a set of points, sample-major, as the render's shadow rays are,
        without k copies of the points); with ``local`` True, in the local frame already
        (:meth:`local`). dirs : (N, 3) float (directions need not be unit; t is in their
        units). tfar : float or (N,) float, far limit (default: infinite). Returns (N,) bool,
        True where the ray hits any triangle.
        """
        return self.occluded_async(origins, dirs, tfar, local=local).result()

    def occluded_async(self, origins, dirs, tfar=math.inf, *, local: bool = False) -> Pending:
        """:meth:`occluded` queued on the pool; returns at once (the caller may prepare the
        next batch meanwhile). The inputs must not be modified until ``result()``."""
        o = self._origins(origins, local)
        d = _f32_rows(dirs, "dirs")
        n, m = d.shape[0], o.shape[0]
        if m != n and (m == 0 or n % m):
            raise ValueError(f"origins has {m} rows: expected {n} or a divisor of it")
        out = np.empty(n, dtype=bool)
        if n == 0:
            return Pending([], out)
        tf = self._tfar(tfar, n)
        scene = self._scene

        def work(a: int, b: int) -> None:
            start = a - a % m                     # the run holding rays a … b − 1
            r = scene.run(o[a - start:b - start], d[a:b],
                          dists=None if tf is None else tf[a:b], query="OCCLUDED")
            np.equal(r, 0, out=out[a:b])  # embreex: 0 = geometry 0 hit, −1 = unoccluded

        if m == n:
            return self._submit(work, n, out)
        spans = [(k + a, k + b) for k in range(0, n, m) for a, b in self._spans(m)]
        return self._submit_spans(work, spans, out)

    def intersect(self, origins, dirs, tfar=math.inf, *, local: bool = False) -> Hits:
        """Closest hit of N rays ``origins + t·dirs``, 0 < t < ``tfar``.

        origins, dirs : (N, 3) float (origins world points, or local ones with ``local``:
        :meth:`occluded`). tfar : float or (N,) float.
        Returns :class:`Hits` (prim −1 on a miss).
        """
        return self.intersect_async(origins, dirs, tfar, local=local).result()

    def intersect_async(self, origins, dirs, tfar=math.inf, *, local: bool = False) -> Pending:
        """:meth:`intersect` queued on the pool (see :meth:`occluded_async`)."""
        o = self._origins(origins, local)
        d = _f32_rows(dirs, "dirs", o.shape[0])
        n = o.shape[0]
        prim = np.empty(n, np.int32)
        u = np.empty(n, np.float32)
        v = np.empty(n, np.float32)
        t = np.empty(n, np.float32)
        if n == 0:
            return Pending([], Hits(prim, u, v, t))
        tf = self._tfar(tfar, n)
        scene = self._scene

        def work(a: int, b: int) -> None:
            r = scene.run(o[a:b], d[a:b], dists=None if tf is None else tf[a:b].copy(),
                          query="INTERSECT", output=1)
            prim[a:b] = r["primID"]
            u[a:b] = r["u"]
            v[a:b] = r["v"]
            t[a:b] = r["tfar"]
            miss = prim[a:b] < 0
            prim[a:b][miss] = -1
            t[a:b][miss] = FAR

        return self._submit(work, n, Hits(prim, u, v, t))
