"""The bake on a Dask cluster: the bytes of a local bake, faults, and the client's memory.

One local cluster of 2 worker processes × 1 thread serves the module (``cluster``); the
lost-scheduler cases start their own scheduler and worker as separate processes (``dask
scheduler`` / ``dask worker``, as on a real cluster) so that the scheduler can be killed or
stopped. dask.distributed is a test dependency (pyproject's ``test`` extra): these tests never
skip.
"""

from __future__ import annotations

import collections
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
from contextlib import contextmanager

import numpy as np
import pytest
import trimesh
from distributed.diagnostics.plugin import SchedulerPlugin

from conftest import modules_imported_by
from prt_cli import scenes, transport
from prt_cli.errors import ClusterError
from prt_cli.formats import load_transport
from prt_cli.transport import dask as tdask
from prt_cli.transport import kernel
from test_kernel import BLOCK, N_BANDS, SAMPLES, between_floor_and_ceiling

#: How long the tests let a scheduler take to answer (the CLI's default is 10 s), and what a
#: failure may take beyond it: POLL_SECONDS before the check, GRACE_SECONDS of the bounded call,
#: and a loaded 2-core machine's start-up of the prt process.
TIMEOUT = 2.0
MARGIN = 6.0


@pytest.fixture(scope="module")
def cluster():
    """A client of a local cluster of 2 worker processes, 1 thread each."""
    with tdask.connect(workers=2, threads=1) as client:
        yield client


def mode_outputs(mesh, settings) -> dict:
    """Arrays for the per-vertex fields a mode returns besides ``direct`` (the glossy
    visibility), as ``transport.bake`` gives the executors."""
    return {name: np.full((mesh.n_vertices, w), np.nan)
            for name, w in kernel.row_widths(settings).items() if name != "direct"}


def executor_run(client, mesh, settings, chunk_rays=None, in_flight=None, progress=None,
                 outputs=None):
    """The float64 transport (before the cast to float32), its direct part T⁰ and the report of
    a cluster bake; the mode's other fields are written into ``outputs``."""
    scene = kernel.BakeScene.from_mesh(mesh)
    ex = tdask.DaskExecutor(client, max_in_flight=in_flight)
    if outputs is None:
        outputs = mode_outputs(mesh, settings)
    total, direct, rays, info = ex(scene, settings, mesh.vertex_albedo, progress, chunk_rays,
                                   outputs)
    return total, direct, rays, info["cluster"]


def local_run(mesh, settings, outputs=None):
    if outputs is None:
        outputs = mode_outputs(mesh, settings)
    with kernel.BakeScene.from_mesh(mesh) as scene:
        total, direct, rays, _ = transport.run_here(scene, settings, mesh.vertex_albedo,
                                                    threads=2, outputs=outputs)
    return total, direct, rays


# --------------------------------------------------------------------------- same bytes

#: Every mode of the kernel (a new one, such as glossy, is picked up here), then
#: interreflection with a per-channel albedo, two-sided, two bounces, and another sampler.
CASES = [(m, 1, 0.7, False, "lattice") for m in transport.MODES] + [
    ("interreflected", 2, (0.9, 0.5, 0.2), True, "lattice"),
    ("interreflected", 2, (0.9, 0.5, 0.2), False, "random"),
    ("glossy", 1, 0.7, False, "random")]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-b{c[1]}-{c[4]}"
                         + ("-rgb" if isinstance(c[2], tuple) else "") + ("-2s" if c[3] else ""))
def test_every_mode_on_the_cluster_gives_the_bytes_of_a_local_bake(cluster, case):
    mode, bounces, albedo, two_sided, sampler = case
    mesh = between_floor_and_ceiling(albedo)
    settings = kernel.BakeSettings(mode, N_BANDS, SAMPLES, bounces, seed=11, sampler=sampler,
                                   two_sided=two_sided, block_rays=BLOCK * SAMPLES)
    ref_fields = mode_outputs(mesh, settings)
    ref, ref_direct, ref_rays = local_run(mesh, settings, ref_fields)
    assert ref.dtype == np.float64 and np.isfinite(ref).all()
    assert all(np.isfinite(a).all() for a in ref_fields.values())
    assert ("visibility" in ref_fields) == (mode == "glossy")
    # One block per chunk (31 chunks) 4 at a time, 7 blocks (not dividing V) one at a time,
    # and the default plan.
    for chunk_rays, in_flight in ((BLOCK * SAMPLES, 4), (7 * BLOCK * SAMPLES, 1), (None, None)):
        fields = mode_outputs(mesh, settings)
        got, direct, rays, report = executor_run(cluster, mesh, settings, chunk_rays, in_flight,
                                                 outputs=fields)
        for name, a in fields.items():                       # the glossy visibility
            assert a.tobytes() == ref_fields[name].tobytes(), name
        assert got.dtype == np.float64 and got.shape == ref.shape
        assert got.tobytes() == ref.tobytes(), (chunk_rays, in_flight)
        assert direct.tobytes() == ref_direct.tobytes()       # T⁰, kept beside the bounces
        assert rays == ref_rays
        assert sum(w.chunks for w in report.workers.values()) == report.chunks
        assert report.peak_in_flight <= (in_flight or report.in_flight)
        if chunk_rays == BLOCK * SAMPLES and settings.traced:
            assert report.chunks == -(-mesh.n_vertices // BLOCK)
            assert sum(1 for w in report.workers.values() if w.chunks) == 2  # spread


def test_the_bake_api_on_the_cluster_gives_the_same_result_and_metadata(cluster):
    mesh = between_floor_and_ceiling((0.9, 0.5, 0.2))
    args = ("interreflected", N_BANDS, SAMPLES, 2)
    here = transport.bake(mesh, *args, seed=3)
    there = transport.bake(mesh, *args, seed=3, executor=tdask.DaskExecutor(cluster))
    assert there.transport.dtype == np.float32 and there.transport.shape[1:] == (9, 3)
    assert there.transport.tobytes() == here.transport.tobytes()
    # The direct part T⁰ an interreflected bake keeps beside the total (the 'direct' member),
    # and the lights' indirect part at the bands "auto" chose, decided as here.
    assert set(there.arrays) == set(here.arrays) == {"direct", "lights_indirect"}
    for name in ("direct", "lights_indirect"):
        assert there.arrays[name].tobytes() == here.arrays[name].tobytes(), name
    assert there.meta["light_bands"] == here.meta["light_bands"] == transport.AUTO_LIGHT_BANDS
    run_keys = {"bake_seconds", "threads", "workers"}
    assert {k for k in there.meta if k not in run_keys} == {k for k in here.meta
                                                           if k not in run_keys}
    assert there.meta["workers"] == 2 and there.meta["threads"] == 2
    assert there.stats["rays"] == here.stats["rays"] == mesh.n_vertices * SAMPLES


def test_a_welded_bake_on_the_cluster_is_the_welded_bake_here(cluster):
    """``bake(weld=True)`` sends the welded mesh to the workers and copies the rows back here:
    the same bytes as on this machine's threads, the file's rows."""
    from prt_cli.meshio import Mesh

    base = between_floor_and_ceiling((0.9, 0.5, 0.2))
    # every triangle its own three vertices, as an STL file has them
    v = np.asarray(base.vertices)[np.asarray(base.faces)].reshape(-1, 3)
    mesh = Mesh(vertices=v, faces=np.arange(len(v)).reshape(-1, 3),
                normals=np.asarray(base.normals)[np.asarray(base.faces)].reshape(-1, 3),
                vertex_albedo=np.asarray(base.vertex_albedo)[np.asarray(base.faces)].reshape(-1, 3))
    args = ("interreflected", N_BANDS, SAMPLES, 1)
    here = transport.bake(mesh, *args, seed=2, weld=True)
    there = transport.bake(mesh, *args, seed=2, weld=True, executor=tdask.DaskExecutor(cluster))
    assert there.transport.shape[0] == mesh.n_vertices and there.meta["welded"] > 0
    assert there.transport.tobytes() == here.transport.tobytes()
    assert set(there.arrays) == set(here.arrays)
    for name in here.arrays:
        assert there.arrays[name].tobytes() == here.arrays[name].tobytes(), name
    assert there.meta["welded"] == here.meta["welded"]
    assert there.meta["fingerprint"] == here.meta["fingerprint"] == mesh.fingerprint


# --------------------------------------------------------------------------- the CLI

@pytest.fixture
def sphere_ply(tmp_path):
    v, f, n = scenes.sphere_on_plane(2, 24)
    p = tmp_path / "sphere.ply"
    trimesh.Trimesh(v, f, vertex_normals=n, process=False).export(p)
    return p


@pytest.mark.parametrize("flags", [
    ("--samples", 256, "--seed", 5),
    ("--mode", "interreflected", "--samples", 64, "--bounces", 2, "--albedo", "0.9,0.4,0.2"),
    ("--mode", "glossy", "--bands", 3, "--samples", 64, "--storage", "float16")],
    ids=["shadowed", "interreflected-rgb", "glossy-streamed"])
def test_prt_bake_on_a_scheduler_writes_the_bytes_of_a_local_bake(prt, cluster, tmp_path,
                                                                  flags):
    v, f, n = scenes.sphere_on_plane(3, 48)              # 2,946 vertices: several chunks
    mesh = tmp_path / "sphere.ply"
    trimesh.Trimesh(v, f, vertex_normals=n, process=False).export(mesh)
    here, there = tmp_path / "here.prt.npz", tmp_path / "there.prt.npz"
    r = prt("bake", mesh, "-o", here, *flags, "--reproducible")
    assert r.exit_code == 0, r.output
    r = prt("bake", mesh, "-o", there, *flags, "--reproducible",
            "--scheduler", cluster.scheduler.address)
    assert r.exit_code == 0, r.output
    assert here.read_bytes() == there.read_bytes()
    # ... with the mode's own members: the interreflected bake's direct part T⁰, the glossy
    # bake's visibility (streamed into the file as chunks land, in any order).
    with np.load(there) as z:
        members = set(z.files)
    mode = flags[1] if flags[0] == "--mode" else "shadowed"
    assert ("direct" in members) == (mode == "interreflected")
    assert ("visibility" in members) == (mode == "glossy")
    # Where the work ran: the scheduler, workers × threads, chunks, rays/s per worker.
    head = re.search(r"ran on Dask at (\S+): 2 workers × 1 thread, (\d+) chunks", r.stdout)
    assert head and head.group(1) == cluster.scheduler.address, r.stdout
    per_worker = re.findall(r"  tcp://\S+: (\d+) chunks?, [\d.]+ M rays/s", r.stdout)
    assert per_worker and sum(map(int, per_worker)) == int(head.group(2))


def test_prt_bake_on_workers_started_here_writes_the_same_bytes(prt, sphere_ply, tmp_path):
    here, there = tmp_path / "here.prt.npz", tmp_path / "there.prt.npz"
    flags = ("--mode", "interreflected", "--samples", 16, "--bounces", 1, "--reproducible")
    assert prt("bake", sphere_ply, "-o", here, *flags).exit_code == 0
    r = prt("bake", sphere_ply, "-o", there, *flags, "--workers", 1)
    assert r.exit_code == 0, r.output
    assert re.search(r"ran on Dask at tcp://127\.0\.0\.1:\d+: 1 worker × \d+ threads?, ",
                     r.stdout), r.stdout
    assert re.search(r"time: load [\d.]+ s, cluster [\d.]+ s, bake", r.stdout), r.stdout
    assert here.read_bytes() == there.read_bytes()
    # Without --reproducible the file says where it ran.
    r = prt("bake", sphere_ply, "-o", there, "--samples", 8, "--workers", 1, "--threads", 2)
    assert r.exit_code == 0, r.output
    meta = load_transport(there).meta
    assert meta["workers"] == 1 and meta["threads"] == 2


def test_without_cluster_options_the_bake_never_imports_dask(sphere_ply, tmp_path):
    args = ["bake", sphere_ply, "-o", tmp_path / "o.npz", "--samples", 8, "-q"]
    assert modules_imported_by(args, "dask", "distributed", "prt_cli.transport.dask") == []
    assert (tmp_path / "o.npz").exists()


def test_missing_dask_is_one_line_naming_what_to_install(prt, sphere_ply, tmp_path,
                                                         monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)     # import distributed fails
    out = tmp_path / "o.npz"
    r = prt("bake", sphere_ply, "-o", out, "--workers", 2)
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'prt-cli[dask]'" in lines[0], r.stderr
    assert "Traceback" not in r.output and not out.exists()


@pytest.mark.parametrize("flags, message", [
    (("--scheduler", "tcp://127.0.0.1:1", "--workers", 2), "--scheduler and --workers"),
    (("--scheduler", "tcp://127.0.0.1:1", "--threads", 2), "--threads does not apply"),
    (("--workers", 0), "--workers must be from 1 to 256, got 0"),
    (("--workers", 100000), "--workers must be from 1 to 256, got 100000"),
    (("--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", 0), "--scheduler-timeout"),
    (("--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "inf"),
     "--scheduler-timeout must be a positive number of seconds up to 86400, got inf"),
    (("--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "1e300"),
     "--scheduler-timeout must be a positive number of seconds up to 86400"),
    (("--scheduler", "no such host"), "--scheduler must be a Dask scheduler address"),
    (("--scheduler", "bogus://127.0.0.1:1"), "unknown address scheme")])
def test_bad_cluster_options_are_one_line(prt, sphere_ply, tmp_path, flags, message):
    out = tmp_path / "o.npz"
    r = prt("bake", sphere_ply, "-o", out, *flags)
    assert r.exit_code == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


@pytest.mark.parametrize("content,message", [
    ('{"address": 5}', "is not a Dask scheduler file"),
    ('{"address": ""}', "is not a Dask scheduler file"),
    ('{"address": "bogus://127.0.0.1:1"}', "unknown address scheme")])
def test_a_scheduler_file_with_a_bad_address_is_one_line(prt, sphere_ply, tmp_path, content,
                                                          message):
    """The address inside a scheduler file gets the checks of one typed as --scheduler."""
    sched = tmp_path / "scheduler.json"
    sched.write_text(content)
    out = tmp_path / "o.npz"
    r = prt("bake", sphere_ply, "-o", out, "--scheduler", sched)
    assert r.exit_code == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def test_unshadowed_on_a_cluster_is_computed_here(prt, sphere_ply, tmp_path, monkeypatch):
    def no_cluster(*a, **k):
        raise AssertionError("the closed form needs no cluster")

    monkeypatch.setattr(tdask, "connect", no_cluster)
    here, there = tmp_path / "a.npz", tmp_path / "b.npz"
    assert prt("bake", sphere_ply, "-o", here, "--mode", "unshadowed",
               "--reproducible").exit_code == 0
    r = prt("bake", sphere_ply, "-o", there, "--mode", "unshadowed", "--reproducible",
            "--workers", 2)
    assert r.exit_code == 0, r.output
    assert "computed here" in r.stderr and here.read_bytes() == there.read_bytes()


# --------------------------------------------------------------------------- the workers

def test_each_worker_builds_its_embree_scene_once_and_keeps_it(cluster):
    mesh = between_floor_and_ceiling(0.7)
    settings = kernel.BakeSettings("shadowed", N_BANDS, SAMPLES, block_rays=BLOCK * SAMPLES)
    cluster.run(tdask.forget_scenes)
    before = cluster.run(tdask.worker_cache)
    key = tdask.scene_key(kernel.BakeScene.from_mesh(mesh))
    for _ in range(2):                  # two bakes of 31 chunks each on the same mesh
        executor_run(cluster, mesh, settings, BLOCK * SAMPLES, 4)
    after = cluster.run(tdask.worker_cache)
    for worker, state in after.items():
        assert state["scenes"] == [key]
        assert state["builds"] == before[worker]["builds"] + 1, worker
    # The same mesh with its normals flipped is another scene (rays leave the other side).
    flipped = scenes.to_mesh(mesh.vertices, mesh.faces, -mesh.normals)
    assert tdask.scene_key(kernel.BakeScene.from_mesh(flipped)) != key


def test_workers_with_other_software_are_named_in_a_warning(cluster, monkeypatch):
    import prt_cli

    monkeypatch.setattr(prt_cli, "__version__", "0.0.0+test")
    mesh = between_floor_and_ceiling(0.7)
    settings = kernel.BakeSettings("shadowed", N_BANDS, 8)
    *_, report = executor_run(cluster, mesh, settings)
    assert len(report.warnings) == 2
    assert all("(here 0.0.0+test)" in w and "last bits" in w for w in report.warnings)


class _Starts(SchedulerPlugin):
    """Counts, per task key, how many times the scheduler sent the task to a worker."""

    def __init__(self):
        self.started = collections.Counter()

    def transition(self, key, start, finish, *args, **kwargs):
        if finish == "processing":
            self.started[key] += 1


class _KillAtFirstChunk:
    """A progress object that SIGKILLs the worker process with the most work at the moment the
    first chunk lands (chunks running there and gather rows held there)."""

    def __init__(self, client):
        self.client, self.killed = client, None

    def update(self, n):
        if self.killed is not None:
            return
        pids = self.client.run(os.getpid)
        running = self.client.processing()
        held = self.client.has_what()
        self.killed = max(pids, key=lambda w: (len(running.get(w, ())), len(held.get(w, ()))))
        assert running.get(self.killed) or held.get(self.killed)
        os.kill(pids[self.killed], signal.SIGKILL)


def test_a_worker_killed_mid_bake_costs_its_chunks_and_not_a_bit(cluster):
    v, f, n = scenes.sphere_on_plane(4, 64)
    mesh = scenes.to_mesh(v, f, n, albedo=(0.9, 0.5, 0.2))
    settings = kernel.BakeSettings("interreflected", N_BANDS, 64, 2, seed=5)
    ref, ref_direct, _ = local_run(mesh, settings)
    starts = _Starts()
    cluster.cluster.scheduler.add_plugin(starts, name="prt-test-starts")
    try:
        killer = _KillAtFirstChunk(cluster)
        got, direct, _, report = executor_run(cluster, mesh, settings, 64 * 256,
                                              progress=killer)
    finally:
        cluster.cluster.scheduler.remove_plugin(name="prt-test-starts")
        cluster.wait_for_workers(2, timeout=60)      # the nanny restarts it, for later tests
    assert killer.killed is not None and report.chunks >= 20
    assert got.tobytes() == ref.tobytes() and direct.tobytes() == ref_direct.tobytes()
    assert report.lost == [killer.killed]
    rerun = [k for k, c in starts.started.items() if c > 1]
    assert rerun and all(k.startswith("prt-") for k in rerun), starts.started


# --------------------------------------------------------------------------- the client's memory

def test_the_clients_memory_stays_bounded_on_a_bake_of_many_batches(cluster):
    # 16 bands (256 coefficients) and 8 samples: the rows are large beside the rays. 23,000
    # vertices in 90 chunks of 256, at most 4 in flight: 22 batches.
    v, f = scenes.grid(152, 2.0)
    v[:, 1] = 0.2 * np.sin(7 * v[:, 0]) * np.cos(5 * v[:, 2])
    mesh = scenes.to_mesh(v, f)
    settings = kernel.BakeSettings("shadowed", 16, 8)
    out_bytes = mesh.n_vertices * 256 * 8
    chunk_bytes = 256 * 256 * 8
    executor_run(cluster, mesh, settings, 256 * 8, 4)          # warm (imports, connections)
    tracemalloc.start()
    try:
        got, _, _, report = executor_run(cluster, mesh, settings, 256 * 8, 4)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert report.chunks >= 22 * 4 and report.peak_in_flight == 4
    # The output, the rows of the chunks in flight (each may be in flight twice: as it is
    # received and as it is written), and CLIENT_SLACK for the client's and the in-process
    # scheduler's own bookkeeping — against the output twice over if the chunks piled up.
    print(f"client peak {peak / 2**20:.1f} MiB for {out_bytes / 2**20:.1f} MiB of output")
    assert peak < out_bytes + 2 * 4 * chunk_bytes + CLIENT_SLACK, (peak, out_bytes)
    assert got.shape == (mesh.n_vertices, 256)


class _LateFirstChunk(tdask.DaskExecutor):
    """The executor's submit-and-land loop with scripted completions instead of a cluster:
    chunk 0 finishes only when nothing else is left to finish (a chunk rerun after its worker
    died), every other chunk as soon as it is asked for."""

    def __init__(self):
        self.timeout = 1.0

    def _wait_any(self, pending):
        others = [f for f, spec in pending.items() if spec.index != 0]
        return {others[0]} if others else set(pending)

    def _result(self, f, spec):
        return spec


class _Released:
    def release(self):
        pass


def test_no_chunk_runs_further_ahead_of_a_late_one_than_the_reorder_window():
    # What a writer that writes rows in order (the glossy file) holds while chunk 0 is late:
    # the chunks landed after it. The window bounds them to REORDER_WINDOW × in_flight − 1.
    settings = kernel.BakeSettings("shadowed", N_BANDS, SAMPLES, block_rays=BLOCK * SAMPLES)
    specs = kernel.plan(100 * BLOCK, settings, BLOCK)             # 100 chunks
    report = tdask.ClusterReport(in_flight=2)
    landed, held = [], []

    def submit(spec):
        return _Released()

    def land(spec, value):
        landed.append(spec.index)
        held.append(len(landed) if 0 not in landed else 0)

    _LateFirstChunk()._stream(specs, submit, land, report)
    window = tdask.REORDER_WINDOW * report.in_flight
    assert sorted(landed) == list(range(len(specs))) and len(specs) > 2 * window
    assert landed.index(0) == window - 1             # the window filled, then it waited
    assert max(held) == window - 1
    assert report.peak_in_flight <= report.in_flight


#: Bytes the client and the scheduler of the local cluster allocate besides rows during the
#: bake above (tracemalloc measured 2–3 MB here); a fifth of the output.
CLIENT_SLACK = 8 << 20


# --------------------------------------------------------------------------- the scheduler

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def silent_listener():
    """A TCP port that accepts connections and never says a word."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    yield s.getsockname()[1]
    s.close()


@pytest.mark.parametrize("kind", ["refused", "silent"])
def test_a_scheduler_that_does_not_answer_is_one_line_in_seconds(prt, sphere_ply, tmp_path,
                                                                 kind, silent_listener):
    port = _free_port() if kind == "refused" else silent_listener
    out = tmp_path / "o.prt.npz"
    out.write_bytes(b"the previous bake")
    t = time.perf_counter()
    r = prt("bake", sphere_ply, "-o", out, "--scheduler", f"tcp://127.0.0.1:{port}",
            "--scheduler-timeout", TIMEOUT)
    took = time.perf_counter() - t
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("prt: ") and f":{port}" in lines[0], r.stderr
    assert ("no Dask scheduler answered" if kind == "refused" else "did not answer") in lines[0]
    assert TIMEOUT <= took + 0.5 and took < TIMEOUT + MARGIN
    assert out.read_bytes() == b"the previous bake"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.prt.npz", "sphere.ply"]


@contextmanager
def scheduler_and_worker(folder):
    """A ``dask scheduler`` and a ``dask worker`` (1 thread) as separate processes."""
    sched_file = folder / "scheduler.json"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not (sched_file.exists() and sched_file.stat().st_size):
            assert time.monotonic() < deadline and procs[0].poll() is None
            time.sleep(0.05)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "worker", address, "--nthreads", "1",
             "--no-dashboard", "--no-nanny"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        yield procs[0], address
    finally:
        for p in procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
                p.kill()
            p.wait()


@pytest.mark.parametrize("how, mode", [
    # slow: killed-glossy-streaming covers the same lost connection, and the streamed file too
    pytest.param(signal.SIGKILL, "shadowed", marks=pytest.mark.slow),
    (signal.SIGSTOP, "shadowed"), (signal.SIGKILL, "glossy")],
    ids=["killed", "stopped", "killed-glossy-streaming"])
def test_a_scheduler_lost_mid_bake_is_one_line_and_the_old_output_stays(tmp_path, how, mode):
    # The glossy bake streams its visibility into the output's temporary file as chunks land:
    # that file goes too.
    v, f, n = scenes.sphere_on_plane(5, 160)              # ~36 k vertices: seconds of rays
    mesh_path = tmp_path / "big.ply"
    trimesh.Trimesh(v, f, vertex_normals=n, process=False).export(mesh_path)
    out = tmp_path / "big.prt.npz"
    out.write_bytes(b"the previous bake")
    with scheduler_and_worker(tmp_path) as (scheduler, address):
        bake = subprocess.Popen(
            [sys.executable, "-m", "prt_cli.cli", "bake", str(mesh_path), "-o", str(out),
             "--samples", "256", "--mode", mode, "--bands", "3", "--scheduler", address, "--scheduler-timeout", str(TIMEOUT),
             "--progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        err = []
        reader = threading.Thread(target=lambda: err.extend(iter(
            lambda: bake.stderr.read1(4096), b"")), daemon=True)
        reader.start()
        deadline = time.monotonic() + 90
        # Mid-bake: a chunk has landed (the bar shows a share above 0 %).
        while not any(float(x) > 0 for x in re.findall(rb"(\d+\.\d)%", b"".join(err))):
            assert bake.poll() is None and time.monotonic() < deadline, b"".join(err)
            time.sleep(0.05)
        os.kill(scheduler.pid, how)
        t = time.perf_counter()
        bake.wait(timeout=TIMEOUT + MARGIN + 10)
        took = time.perf_counter() - t
        reader.join(5)
    text = b"".join(err).decode()
    assert bake.returncode == 2, text
    last = text.replace("\r", "\n").strip().splitlines()[-1]
    expect = "lost the connection" if how == signal.SIGKILL else "stopped answering"
    assert last.startswith("prt: ") and expect in last and address in last, text
    assert "Traceback" not in text and "distributed." not in text
    assert took < TIMEOUT + MARGIN
    assert out.read_bytes() == b"the previous bake"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.ply", "big.prt.npz",
                                                          "scheduler.json"]


def test_connect_refuses_both_or_neither():
    with pytest.raises(Exception) as err:
        with tdask.connect():
            pass
    assert err.value.params == ["scheduler", "workers"]
    with pytest.raises(ClusterError, match="did not answer|no Dask scheduler"):
        with tdask.connect(scheduler=f"127.0.0.1:{_free_port()}", scheduler_timeout=0.5):
            pass


def test_points_other_than_the_vertices_on_the_cluster_give_the_bytes_of_a_local_bake(cluster):
    # The scene a worker receives carries the sample points and their gather basis, and its
    # cache key tells them apart from a bake of the same mesh at its vertices.
    from test_kernel import FaceGather, face_points

    mesh = between_floor_and_ceiling((0.9, 0.5, 0.2))
    points, gather = face_points(mesh), FaceGather(mesh.n_faces)
    albedo = np.tile([0.9, 0.5, 0.2], (mesh.n_faces, 1))
    args = dict(points=points, gather=gather, albedo=albedo, block_rays=BLOCK * SAMPLES)
    here = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 2, seed=3, **args)
    there = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 2, seed=3,
                           executor=tdask.DaskExecutor(cluster), chunk_rays=4 * BLOCK * SAMPLES,
                           **args)
    assert there.transport.shape == (mesh.n_faces, N_BANDS ** 2, 3)
    assert there.transport.tobytes() == here.transport.tobytes()
    assert there.arrays["direct"].tobytes() == here.arrays["direct"].tobytes()
    at_vertices = kernel.BakeScene.from_mesh(mesh)
    assert tdask.scene_key(kernel.BakeScene.from_mesh(mesh, points=points, gather=gather)) \
        != tdask.scene_key(at_vertices)


def test_a_per_texel_bake_on_the_cluster_gives_the_bytes_of_one_and_two_threads(cluster):
    # Texels are sample points with a bilinear gather basis: the same kernel, the same bytes.
    from prt_cli import atlas
    from prt_cli.atlas.bake import bake_texels

    mesh = scenes.to_mesh(*scenes.sphere_on_plane(1, 2), albedo=(0.9, 0.5, 0.2))
    a = atlas.build_atlas(mesh, 32)
    args = (mesh, a, "interreflected", N_BANDS, 32, 2)
    one = bake_texels(*args, seed=4, threads=1)
    two = bake_texels(*args, seed=4, threads=2, chunk_rays=64 * 32)
    there = bake_texels(*args, seed=4, executor=tdask.DaskExecutor(cluster),
                        chunk_rays=64 * 32)
    assert one.kind == there.kind == "diffuse-texel-rgb"
    assert one.transport.shape == (a.n_texels, N_BANDS ** 2, 3)
    assert one.transport.tobytes() == two.transport.tobytes() == there.transport.tobytes()
    assert one.arrays["direct"].tobytes() == there.arrays["direct"].tobytes()
    assert there.stats["executor"]["cluster"].chunks >= 2          # cut, and the same bytes
