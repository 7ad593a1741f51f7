"""What runs on the Dask workers: the chunk, row and bounce tasks, and each worker process's
cache of scenes — the mesh and its Embree scene, built once per process and kept by
:func:`scene_key` for later chunks and later bakes of the same mesh. Imports nothing of
dask.distributed at module level (the tasks run under any worker)."""


from __future__ import annotations

import dataclasses
import hashlib
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..interreflect import apply_gather
from ..kernel import BakeScene, BakeSettings, ChunkRows, bake_chunk

#: Meshes (BakeScene with its Embree scene) a worker process keeps between bakes.
SCENES_KEPT = 2


def scene_key(scene: BakeScene) -> str:
    """What a worker keys its scene by: the mesh fingerprint (float32 positions and faces,
    which is what the Embree scene depends on) and a digest of everything else a chunk reads —
    the float64 positions, the normals, the sample points (unless they are the vertices
    themselves) and their gather basis's arrays, the traversal."""
    h = hashlib.sha256()
    arrays = [scene.vertices, scene.faces, scene.normals]
    if not scene.points_are_vertices:
        arrays += [scene.points.positions, scene.points.normals]
    if scene.gather is not None:
        arrays += [np.asarray(a) for a in scene.gather.key_arrays()]
    for a in arrays:
        h.update(str(a.shape).encode())
        h.update(memoryview(np.ascontiguousarray(a)).cast("B"))
    h.update(b"robust" if scene.robust else b"fast")
    return f"{scene.fingerprint}-{h.hexdigest()[:16]}"


# --------------------------------------------------------------------------- on the workers

@dataclass
class _Done:
    """A chunk's result as a task returns it: the rows, where they were made, in how long."""

    rows: ChunkRows
    worker: str
    seconds: float


_SCENES: "OrderedDict[str, BakeScene]" = OrderedDict()   # key → scene, its Embree scene built
_SCENES_LOCK = threading.Lock()
_STATE = {"builds": 0, "blas_one_thread": False}


def _scene_here(scene: BakeScene, key: str, traced: bool) -> BakeScene:
    """This process's scene for ``key``: the first copy that arrived, with its Embree scene
    built once (by the first chunk of a traced mode) and kept, so neither another chunk nor a
    later bake of the same mesh builds a BVH again."""
    with _SCENES_LOCK:
        if not _STATE["blas_one_thread"]:
            # For the life of the worker process (the kernel's point 5); not a context, which
            # two tasks on two threads would enter and leave out of order.
            from threadpoolctl import threadpool_limits

            threadpool_limits(limits=1, user_api="blas")
            _STATE["blas_one_thread"] = True
        here = _SCENES.get(key)
        if here is None:
            here = _SCENES[key] = scene
            while len(_SCENES) > SCENES_KEPT:
                _SCENES.popitem(last=False)   # freed once no running chunk holds it
        else:
            _SCENES.move_to_end(key)
        if traced and key not in _BUILT:
            here.caster                       # built now, once, under the lock
            _BUILT.add(key)
            _STATE["builds"] += 1
        for gone in _BUILT - set(_SCENES):
            _BUILT.discard(gone)
        return here


_BUILT: set = set()


def worker_cache() -> dict:
    """This process's scene cache: ``{"scenes": [scene keys kept], "builds": Embree scenes
    built since it started}`` (run it on the workers: ``client.run(worker_cache)``)."""
    with _SCENES_LOCK:
        return {"scenes": list(_SCENES), "builds": _STATE["builds"]}


def forget_scenes() -> int:
    """Drop the scenes this process keeps (run it on the workers: ``client.run(forget_scenes)``,
    e.g. to time a bake that builds its Embree scenes). Returns how many there were."""
    with _SCENES_LOCK:
        n = len(_SCENES)
        _SCENES.clear()
        _BUILT.clear()
    return n


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except Exception:                        # run outside a worker (tests, a local client)
        return "local"


def _trace_task(scene: BakeScene, key: str, settings: BakeSettings, spec) -> _Done:
    t0 = time.perf_counter()
    rows = bake_chunk(_scene_here(scene, key, settings.traced), settings, spec)
    return _Done(rows, _worker_address(), time.perf_counter() - t0)


def _direct_task(done: _Done) -> _Done:
    """The part of an interreflected chunk the client needs: its rows without the gather."""
    return _Done(dataclasses.replace(done.rows, gather=None), done.worker, done.seconds)


def _bounce_task(done: _Done, reflected_input: np.ndarray, per_channel: bool) -> np.ndarray:
    return apply_gather(done.rows.gather, reflected_input, per_channel)


def _versions() -> dict:
    """What decides a chunk's bytes besides its inputs: the software and the CPU."""
    import platform
    import sys

    import scipy

    from ... import __version__

    try:
        from importlib.metadata import version

        embree = version("embreex")
    except Exception:
        embree = "?"
    return {"python": sys.version.split()[0], "prt": __version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "embreex": embree,
            "cpu": " ".join([platform.machine(), *_vector_extensions()])}


def _vector_extensions() -> list[str]:
    """The SIMD extensions numpy's and Embree's kernels choose between (Linux; else none)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f
                          if line.startswith(("flags", "Features"))), [])
    except OSError:
        return []
    return [x for x in ("avx2", "avx512f", "sve") if x in flags]

