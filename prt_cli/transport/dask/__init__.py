"""The bake on a Dask cluster (dask.distributed [1]): the kernel's chunks on many machines, the
same bytes as a bake on this one.

Modules: :mod:`.client` (connecting, calls bounded in time, prt's errors), :mod:`.handshake`
(what answers at an address, checked with bounded reads before Dask is given it),
:mod:`.executor` (:class:`DaskExecutor`, what ran where), :mod:`.worker` (the tasks and each
worker process's scene cache).

:class:`DaskExecutor` is an executor of :func:`prt_cli.transport.bake` (its ``executor``
argument); :func:`connect` gives it a client, of a running scheduler or of a local cluster::

    with connect(scheduler="tcp://head:8786") as client:       # or connect(workers=2)
        result = bake(mesh, "interreflected", 4, 256, 2, seed=7, executor=DaskExecutor(client))

How a bake runs:

1. The client (this process) plans the chunks (:func:`.kernel.plan`) and scatters the
   :class:`.kernel.BakeScene` — the mesh arrays; it pickles without its Embree scene — once,
   broadcast (Dask sends it to one worker and copies it worker to worker, as a tree).
2. Each chunk is one task, :func:`.kernel.bake_chunk` on a worker. A worker process builds its
   Embree scene on its first chunk and keeps it, keyed by the mesh's content
   (:func:`scene_key`, which extends the mesh fingerprint), for its later chunks and later
   bakes of the same mesh (:data:`SCENES_KEPT` meshes per process).
3. Chunks' rows come back as they complete and the client writes them into the output. At
   most ``in_flight`` chunks are queued or running at any time (default
   :data:`IN_FLIGHT_PER_THREAD` per worker thread), and each result is released as soon as it
   is written, so the client holds the output plus at most that many chunks' rows — never the
   whole transport a second time.
4. Interreflected: a chunk's result (its direct rows and its gather rows) stays in its
   worker's memory; a second small task returns the direct rows to the client. Every bounce
   then broadcasts ρ ⊙ T^k, the previous bounce's transport times the albedo
   (:func:`.interreflect.reflected`, (V, n²) or (V, 3n²) float64), and runs one task per
   chunk where its gather rows are: T^{k+1} rows = G rows · (ρ ⊙ T^k)
   (:func:`.interreflect.apply_gather`). The client sums the bounces.

Why the bytes are those of a local bake (``run_here``): the tasks run the kernel's pure
functions on the same settings and the same block-aligned chunks (the kernel's module
docstring: the bytes depend on neither the plan nor where a chunk ran), every worker process
runs BLAS on one thread (set on its first chunk), and the client only copies rows into place
and adds the bounces element-wise, as ``run_here`` does. What this cannot cover is a worker
on another CPU or with another numpy/OpenBLAS build (the kernel's last caveat): the executor
compares the workers' versions of Python, prt, numpy, scipy and embreex with its own and
says when they differ (:attr:`ClusterReport.warnings`).

Faults: a worker that dies costs the chunks it was running and the results it held; Dask
reruns them (it knows how each was computed) and, the chunks being pure, the result is the
same to the bit. A scheduler that does not answer within ``scheduler_timeout`` seconds (when
connecting, or at a check whenever no chunk has completed for :data:`POLL_SECONDS`), that
drops the connection, or that has had no workers for that long raises
:class:`~prt_cli.errors.ClusterError`; the caller has written nothing.

The glossy mode and any other mode of :data:`.kernel.MODE_KERNELS` run through the same
path: the executor knows ``bake_chunk``, the gather and :attr:`.kernel.ChunkRows.fields`, not
the modes. Every per-vertex field of a chunk's rows is written at its rows of an output —
``direct`` into an array here, the others (the glossy visibility, (V, (2n−1)²)) into the
``outputs`` the caller gives, such as the member of the file :class:`prt_cli.formats.
TransportStream` is streaming (it takes blocks in any order). The interreflected bake returns
its direct part T⁰ beside the total, as the local bake does (``BakeResult.direct``).

References
[1] M. Rocklin, "Dask: Parallel Computation with Blocked algorithms and Task Scheduling",
    Proc. 14th Python in Science Conference (SciPy), 2015; https://distributed.dask.org.
"""

from .client import (DEFAULT_PORT, GRACE_SECONDS, INSTALL_HINT, SCHEDULER_TIMEOUT,
                     BoundedTimeout, bounded, connect, quiet_dask_logs, require_distributed)
from .executor import (CHUNKS_PER_THREAD, IN_FLIGHT_PER_THREAD, MAX_CHUNK_RAYS, POLL_SECONDS,
                       REORDER_WINDOW, ClusterReport, DaskExecutor, WorkerStats,
                       default_chunk_rays)
from .worker import SCENES_KEPT, forget_scenes, scene_key, worker_cache

__all__ = ["CHUNKS_PER_THREAD", "ClusterReport", "DEFAULT_PORT", "DaskExecutor",
           "GRACE_SECONDS", "INSTALL_HINT", "IN_FLIGHT_PER_THREAD", "MAX_CHUNK_RAYS",
           "POLL_SECONDS", "REORDER_WINDOW", "SCENES_KEPT", "SCHEDULER_TIMEOUT", "BoundedTimeout",
           "WorkerStats", "bounded", "connect", "default_chunk_rays", "forget_scenes",
           "quiet_dask_logs", "require_distributed", "scene_key", "worker_cache"]
