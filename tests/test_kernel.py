"""Partition independence: any chunking of the bake gives byte-identical transport.

The bake is cut into chunks of vertices (so that threads today, and a cluster later, can
share it); the bytes of the transport must not depend on how it was cut, in which order the
pieces ran or on how many threads ran them — for every mode and every sampler.
"""

from __future__ import annotations

import numpy as np
import pytest

from prt_cli import scenes, transport

SAMPLES = 16
N_BANDS = 3

#: Why a case fails today (the kernel fixes both): these samplers seed each chunk by its first
#: vertex, not each vertex by its index; and the lattice's SH projection is one BLAS product per
#: chunk, whose rows can change in the last bits with the number of rows (gemv for a single
#: row; whether the difference survives the float32 rounding depends on the data).
SEEDED_BY_CHUNK = {"jittered", "random", "uniform"}

#: (mode, bounces, albedo, two_sided): every mode, 0–2 bounces, grey and coloured albedo.
CASES = [("unshadowed", 0, 0.7, False), ("shadowed", 0, 0.7, False)] + [
    ("interreflected", b, albedo, two)
    for b in (0, 1, 2) for albedo in (0.7, (0.9, 0.5, 0.2)) for two in (False, True)]


def between_floor_and_ceiling(albedo):
    """A sphere resting on a floor under a ceiling that faces away from it (upwards): the
    floor's rays reach the ceiling's back, so ``two_sided`` changes the gather."""
    v, f, n = scenes.merge(scenes.icosphere(1, centre=(0.0, 1.0, 0.0)),
                           scenes.plane_part(5, 4.0, 0.0), scenes.plane_part(5, 4.0, 2.5))
    return scenes.to_mesh(v, f, n, albedo=albedo)


def case_id(case):
    mode, b, albedo, two = case
    return f"{mode}-b{b}-{'rgb' if isinstance(albedo, tuple) else 'grey'}" + \
        ("-two-sided" if two else "")


#: (threads, vertices per chunk): one chunk, one vertex per chunk, sizes that do not divide V.
PARTITIONS = [(1, None), (2, 1), (1, 7), (2, 13), (2, 40)]


def known_failure(case, sampler):
    if case[0] == "unshadowed":
        return ()
    if sampler in SEEDED_BY_CHUNK:
        return pytest.mark.xfail(strict=True, reason="seeded by the chunk's first vertex")
    if sampler == "lattice":
        return pytest.mark.xfail(strict=False, reason="BLAS rows can depend on the row count")
    return ()


@pytest.mark.parametrize("case, sampler", [
    pytest.param(c, s, id=f"{case_id(c)}-{s}", marks=known_failure(c, s))
    for c in CASES for s in transport.SAMPLERS])
def test_any_chunking_and_thread_count_gives_the_same_bytes(case, sampler):
    mode, bounces, albedo, two_sided = case
    mesh = between_floor_and_ceiling(albedo)
    assert mesh.n_vertices % 7 and mesh.n_vertices % 13 and mesh.n_vertices % 40
    runs = []
    for threads, per_chunk in PARTITIONS:
        chunk_rays = transport.CHUNK_RAYS if per_chunk is None else per_chunk * SAMPLES
        runs.append(transport.bake(mesh, mode, N_BANDS, SAMPLES, bounces, seed=11,
                                   threads=threads, sampler=sampler, two_sided=two_sided,
                                   chunk_rays=chunk_rays).transport)
    assert runs[0].dtype == np.float32
    for t in runs[1:]:
        assert t.tobytes() == runs[0].tobytes()


def test_two_sided_changes_the_gather_of_this_scene():
    mesh = between_floor_and_ceiling(0.7)
    one = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 1, seed=11).transport
    two = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 1, seed=11,
                         two_sided=True).transport
    assert not np.array_equal(one, two)
