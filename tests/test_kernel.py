"""Partition independence: any chunking of the bake gives byte-identical transport.

The bake is cut into chunks of vertices (so that threads today, and a cluster later, can
share it); the bytes of the transport must not depend on how it was cut, in which order the
pieces ran or on how many threads ran them — for every mode (the glossy mode's visibility
too) and every sampler. The plans
below run through an executor written here, the way a distributed one would: each chunk's
gather rows stay with the chunk, and every bounce multiplies them by the whole previous
bounce. The reference is :func:`prt_cli.transport.bake`, the local executor.
"""

from __future__ import annotations

import pickle
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from prt_cli import scenes, transport
from prt_cli.errors import ParameterError
from prt_cli.parallel import blas_threads
from prt_cli.transport import kernel
from prt_cli.transport.points import SamplePoints, TwoSidedGather, VertexGather
from prt_cli.transport.points import two_sided as two_sided_points

#: 100 samples and 9 coefficients: a shape at which this machine's OpenBLAS gives rows that
#: differ in the last bits for products of 2, 3, 7 or 13 rows against one of many rows, so a
#: kernel that let a product's row count follow the chunking would fail here.
SAMPLES = 100
N_BANDS = 3
#: Vertices per block in these tests (the default is ⌊65536 / S⌋, at most 256): small, so
#: that a 92-vertex scene has 31 blocks and the plans below cut it in many different ways.
BLOCK = 3

#: (mode, bounces, albedo, two_sided): every mode, 0–2 bounces, grey and coloured albedo.
CASES = [("unshadowed", 0, 0.7, False), ("shadowed", 0, 0.7, False),
         ("glossy", 0, 0.7, False)] + [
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


def settings_of(case, sampler, block=BLOCK):
    mode, bounces, _, two_sided = case
    return kernel.BakeSettings(mode, N_BANDS, SAMPLES, bounces, seed=11, sampler=sampler,
                               two_sided=two_sided, block_rays=block * SAMPLES)


def run_plan(mesh, settings, specs, threads=1, shuffle=None, field="direct"):
    """The transport from running ``specs`` in the given (or a shuffled) order, before the
    cast to float32 (float64 keeps every last-bit difference visible); ``field`` another
    per-vertex field of the rows (the glossy mode's ``visibility``)."""
    specs = list(specs)
    if shuffle is not None:
        np.random.default_rng(shuffle).shuffle(specs)
    albedo = mesh.vertex_albedo
    fronts = bake_points(mesh, settings)
    if backs_baked(settings):
        # a two-sided bake's rows: the vertices, then the same with negated normals (backs)
        scene = kernel.BakeScene.from_mesh(
            mesh, points=two_sided_points(fronts),
            gather=TwoSidedGather(VertexGather(mesh.faces, mesh.n_vertices), len(fronts)))
        albedo = np.concatenate([albedo, albedo])
    else:
        scene = kernel.BakeScene.from_mesh(mesh, points=fronts)
    with scene, blas_threads(1):
        if threads == 1:
            chunks = [kernel.bake_chunk(scene, settings, s) for s in specs]
        else:
            with ThreadPoolExecutor(threads) as pool:
                chunks = list(pool.map(lambda s: kernel.bake_chunk(scene, settings, s), specs))
        width = kernel.row_widths(settings)[field]
        direct = np.full((scene.n_points, width), np.nan)
        for c in chunks:
            direct[c.spec.start:c.spec.stop] = c.fields[field]
        if not settings.gathers:
            return direct[:mesh.n_vertices]
        tk = kernel.first_bounce_input(direct, albedo)
        total = tk.copy()
        for _ in range(settings.bounces):
            nxt = np.full_like(tk, np.nan)
            for c in chunks:           # the chunk's gather rows stay with the chunk
                nxt[c.spec.start:c.spec.stop] = kernel.bounce_rows(c.gather, albedo, tk)
            tk = nxt
            total += tk
        return total[:mesh.n_vertices]


def backs_baked(settings) -> bool:
    """A two-sided bake bakes the backs too (all but the glossy mode)."""
    return settings.two_sided and settings.mode != "glossy"


def bake_points(mesh, settings):
    """The sample points transport.bake bakes a mesh's vertices at: moved off the planes of
    what meets their open edges (transport.points.vertex_points)."""
    from prt_cli.transport.points import vertex_points

    return vertex_points(mesh.vertices, mesh.faces, mesh.normals,
                         settings.ray_offset(mesh.scale))


def uneven(n_vertices, seed):
    """Chunks of random sizes (whole blocks), numbered in order."""
    n_blocks = -(-n_vertices // BLOCK)
    cuts = np.sort(np.random.default_rng(seed).choice(np.arange(1, n_blocks), 6, replace=False))
    edges = [0, *(BLOCK * cuts).tolist(), n_vertices]
    return [kernel.ChunkSpec(i, a, b) for i, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]


#: name → (specs of a V-vertex plan, threads, shuffle seed).
PLANS = {
    "one chunk": (lambda v, s: kernel.plan(v, s, v), 1, None),
    "one block per chunk, shuffled": (lambda v, s: kernel.plan(v, s, BLOCK), 1, 1),
    "7 blocks per chunk (does not divide V), 2 threads": (
        lambda v, s: kernel.plan(v, s, 7 * BLOCK), 2, None),
    "5 vertices per chunk (rounded up to whole blocks), shuffled, 2 threads": (
        lambda v, s: kernel.plan(v, s, 5), 2, 2),
    "uneven chunks, shuffled": (lambda v, s: uneven(v, 3), 1, 4),
}


@pytest.mark.parametrize("sampler", transport.SAMPLERS)
@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_any_plan_order_and_thread_count_gives_the_same_bytes(case, sampler):
    mode, bounces, albedo, two_sided = case
    mesh = between_floor_and_ceiling(albedo)
    settings = settings_of(case, sampler)
    assert mesh.n_vertices % BLOCK and mesh.n_vertices % (7 * BLOCK)
    baked = transport.bake(mesh, mode, N_BANDS, SAMPLES, bounces, seed=11, threads=1,
                           sampler=sampler, two_sided=two_sided, block_rays=BLOCK * SAMPLES)
    ref = baked.transport
    assert ref.dtype == np.float32 and np.isfinite(ref).all()
    assert ref.ndim == (3 if settings.gathers and isinstance(albedo, tuple) else 2)
    fields = list(kernel.row_widths(settings))
    assert fields == (["direct", "visibility"] if mode == "glossy" else ["direct"])
    n_points = mesh.n_vertices * (2 if backs_baked(settings) else 1)
    for field in fields:
        runs = {name: run_plan(mesh, settings, specs(n_points, settings), threads,
                               shuffle, field)
                for name, (specs, threads, shuffle) in PLANS.items()}
        first = runs["one chunk"]
        stored = ref if field == "direct" else baked.arrays[field]
        assert first.astype(np.float32).tobytes() == stored.tobytes(), field
        for name, got in runs.items():
            assert got.dtype == np.float64 and got.tobytes() == first.tobytes(), (field, name)
    # The local executor itself, in many chunks on two threads.
    two = transport.bake(mesh, mode, N_BANDS, SAMPLES, bounces, seed=11, threads=2,
                         sampler=sampler, two_sided=two_sided, chunk_rays=2 * SAMPLES,
                         block_rays=BLOCK * SAMPLES)
    assert two.transport.tobytes() == ref.tobytes()
    for name, values in baked.arrays.items():
        assert two.arrays[name].tobytes() == values.tobytes(), name


@pytest.mark.parametrize("sampler", ["lattice", "random"])
def test_default_blocks_give_the_same_bytes_for_any_chunking_and_threads(sampler):
    # 2,946 vertices at 16 samples: twelve default blocks of 256 vertices.
    v, f, n = scenes.sphere_on_plane(3, 48)
    mesh = scenes.to_mesh(v, f, n, albedo=(0.9, 0.5, 0.2))
    assert kernel.BakeSettings(samples=16).block_vertices == 256 < mesh.n_vertices / 10
    runs = [transport.bake(mesh, "interreflected", N_BANDS, 16, 2, seed=5, threads=t,
                           sampler=sampler, chunk_rays=c).transport
            for t, c in ((1, 16 * mesh.n_vertices), (2, 1), (2, 700 * 16))]
    assert runs[0].tobytes() == runs[1].tobytes() == runs[2].tobytes()


def test_two_sided_changes_the_gather_of_this_scene():
    mesh = between_floor_and_ceiling(0.7)
    one = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 1, seed=11).transport
    two = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 1, seed=11,
                         two_sided=True).transport
    assert not np.array_equal(one, two)


def test_a_chunk_is_the_same_in_any_plan_and_after_pickling():
    # What a Dask worker receives: the settings, the scene (its Embree scene rebuilt there)
    # and one spec, numbered as in the client's plan.
    mesh = between_floor_and_ceiling((0.9, 0.5, 0.2))
    settings = settings_of(("interreflected", 2, None, False), "jittered")
    spec = kernel.plan(mesh.n_vertices, settings, 4 * BLOCK)[3]
    alone = kernel.ChunkSpec(0, spec.start, spec.stop)
    with kernel.BakeScene.from_mesh(mesh, points=bake_points(mesh, settings)) as scene, \
            blas_threads(1):
        a = kernel.bake_chunk(scene, settings, spec)
        moved = pickle.loads(pickle.dumps((scene, settings, alone)))
        assert moved[0]._caster is None and moved[1] == settings
        b = kernel.bake_chunk(*moved)
        moved[0].close()
    assert a.direct.tobytes() == b.direct.tobytes() and a.rays == b.rays == 12 * SAMPLES
    assert (a.gather != b.gather).nnz == 0 and a.gather.shape == (12, mesh.n_vertices)


def test_a_glossy_chunk_is_the_same_after_pickling_and_lands_through_its_fields():
    # What a Dask worker does with the glossy mode: the same call, one more field of rows.
    mesh = between_floor_and_ceiling(0.7)
    settings = settings_of(("glossy", 0, None, False), "lattice")
    spec = kernel.plan(mesh.n_vertices, settings, 4 * BLOCK)[2]
    with kernel.BakeScene.from_mesh(mesh) as scene, blas_threads(1):
        a = kernel.bake_chunk(scene, settings, spec)
        moved = pickle.loads(pickle.dumps((scene, settings, spec)))
        b = kernel.bake_chunk(*moved)
        moved[0].close()
    widths = kernel.row_widths(settings)
    assert widths == {"direct": N_BANDS ** 2, "visibility": (2 * N_BANDS - 1) ** 2}
    assert set(a.fields) == set(widths)
    for name, rows in a.fields.items():
        assert rows.shape == (spec.size, widths[name])
        assert rows.tobytes() == b.fields[name].tobytes()
    assert a.gather is None and a.rays == spec.size * SAMPLES


@pytest.mark.parametrize("n, chunk", [(1, 1), (92, 1), (92, 5), (92, 92), (92, 1000),
                                      (3000, 7)])
def test_plan_covers_every_vertex_once_in_whole_blocks(n, chunk):
    settings = kernel.BakeSettings(samples=SAMPLES, block_rays=BLOCK * SAMPLES)
    specs = kernel.plan(n, settings, chunk)
    assert [s.index for s in specs] == list(range(len(specs)))
    assert specs[0].start == 0 and specs[-1].stop == n
    assert all(a.stop == b.start for a, b in zip(specs[:-1], specs[1:]))
    assert all(s.start % BLOCK == 0 and s.size > 0 for s in specs)
    assert all(s.size == specs[0].size for s in specs[:-1]) and specs[0].size >= chunk or n < chunk


def test_a_chunk_off_the_block_grid_is_refused():
    mesh = between_floor_and_ceiling(0.7)
    settings = settings_of(("shadowed", 0, None, False), "lattice")
    with kernel.BakeScene.from_mesh(mesh) as scene, pytest.raises(ValueError, match="block"):
        kernel.bake_chunk(scene, settings, kernel.ChunkSpec(0, 1, 7))


@pytest.mark.parametrize("kw, param", [
    (dict(mode="specular"), "mode"), (dict(n_bands=0), "n_bands"),
    (dict(n_bands=2.5), "n_bands"), (dict(mode="glossy", n_bands=1), "n_bands"),
    (dict(mode="glossy", n_bands=9), "n_bands"),
    (dict(samples=0), "samples"), (dict(samples=2**20 + 1), "samples"),
    (dict(mode="interreflected", bounces=-1), "bounces"), (dict(sampler="halton"), "sampler"),
    (dict(seed=-1), "seed"), (dict(seed=True), "seed"), (dict(block_rays=0), "block_rays")])
def test_bad_settings_name_their_parameter(kw, param):
    with pytest.raises(ParameterError) as err:
        kernel.BakeSettings(**kw)
    assert err.value.params == [param]


def test_threads_are_checked_by_name():
    mesh = between_floor_and_ceiling(0.7)
    with pytest.raises(ParameterError) as err:
        transport.bake(mesh, "shadowed", 2, 4, threads=0)
    assert err.value.params == ["threads"]


def test_unused_fields_are_not_checked_as_the_command_line_never_did():
    # prt bake --mode unshadowed ignores --samples and --bounces.
    s = kernel.BakeSettings("unshadowed", samples=0, bounces=-3)
    assert not s.traced and not s.gathers
    assert kernel.BakeSettings("shadowed", bounces=-3).gathers is False


# --------------------------------------------------------------------------- sample points

class FaceGather:
    """A gather basis of one row per face (a test double of the per-texel basis): a hit reads
    its triangle's row with weight 1."""

    def __init__(self, n_faces):
        self.n_columns = int(n_faces)

    def lookup(self, prim, u, v):
        return prim.astype(np.int64)[:, None], np.ones((prim.shape[0], 1))

    def key_arrays(self):
        return ()


def face_points(mesh):
    """Sample points at the face centroids, facing the faces' fronts."""
    from prt_cli.transport.interreflect import front_normals

    n = front_normals(mesh)
    return kernel.SamplePoints(mesh.vertices[mesh.faces].mean(axis=1),
                               n / np.linalg.norm(n, axis=1, keepdims=True), "faces")


def test_the_bakes_vertex_points_given_explicitly_bake_the_default_bytes():
    mesh = between_floor_and_ceiling((0.9, 0.5, 0.2))
    settings = settings_of(("interreflected", 2, None, False), "lattice")
    default = run_plan(mesh, settings, kernel.plan(mesh.n_vertices, settings, 7 * BLOCK))
    points = bake_points(mesh, settings)
    gather = kernel.VertexGather(mesh.faces, mesh.n_vertices)
    got = transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 2, seed=11, threads=2,
                         block_rays=BLOCK * SAMPLES, points=points, gather=gather,
                         albedo=mesh.vertex_albedo, chunk_rays=2 * SAMPLES)
    assert got.transport.tobytes() == default.astype(np.float32).tobytes()


def test_points_other_than_the_vertices_bake_the_same_bytes_for_any_plan_and_threads():
    # Rows at the face centroids (P = F, not V), read back one row per hit triangle.
    mesh = between_floor_and_ceiling((0.9, 0.5, 0.2))
    points, gather = face_points(mesh), FaceGather(mesh.n_faces)
    albedo = np.tile([0.9, 0.5, 0.2], (mesh.n_faces, 1))
    runs = [transport.bake(mesh, "interreflected", N_BANDS, SAMPLES, 2, seed=11, threads=t,
                           block_rays=BLOCK * SAMPLES, chunk_rays=c, points=points,
                           gather=gather, albedo=albedo).transport
            for t, c in ((1, None), (2, SAMPLES), (2, 5 * BLOCK * SAMPLES))]
    assert runs[0].shape == (mesh.n_faces, N_BANDS ** 2, 3) != (mesh.n_vertices, 9, 3)
    assert runs[0].tobytes() == runs[1].tobytes() == runs[2].tobytes()
    # A chunk of the points survives the trip to a worker.
    settings = settings_of(("interreflected", 1, None, True), "random")
    spec = kernel.plan(mesh.n_faces, settings, 4 * BLOCK)[2]
    with kernel.BakeScene.from_mesh(mesh, points=points, gather=gather) as scene, \
            blas_threads(1):
        a = kernel.bake_chunk(scene, settings, spec)
        moved = pickle.loads(pickle.dumps(scene))
        b = kernel.bake_chunk(moved, settings, spec)
        moved.close()
    assert a.direct.tobytes() == b.direct.tobytes() and (a.gather != b.gather).nnz == 0


def test_a_gather_row_through_the_basis_holds_each_hit_once():
    # Two-sided, every blocked ray gathers: with one row of weight 1 per hit, a point's gather
    # row sums to its blocked fraction, which the lattice's band-0 estimate also gives exactly
    # (T₀₀ = Y₀₀ (1 − blocked/S): the control variate on band 0, which no rotation mixes).
    mesh = between_floor_and_ceiling(0.7)
    points = face_points(mesh)
    settings = kernel.BakeSettings("interreflected", N_BANDS, SAMPLES, 1, seed=2,
                                   two_sided=True)
    with kernel.BakeScene.from_mesh(mesh, points=points,
                                    gather=FaceGather(mesh.n_faces)) as scene, blas_threads(1):
        rows = kernel.bake_chunk(scene, settings, kernel.ChunkSpec(0, 0, mesh.n_faces))
    y00 = 0.5 / np.sqrt(np.pi)
    blocked = 1.0 - rows.direct[:, 0] / y00
    assert rows.gather.shape == (mesh.n_faces, mesh.n_faces)
    assert blocked.max() > 0.3 and blocked.min() == 0.0         # the scene occludes, or not
    np.testing.assert_allclose(np.asarray(rows.gather.sum(axis=1)).ravel(), blocked,
                               rtol=0, atol=1e-12)


def test_the_per_vertex_basis_needs_the_points_to_be_the_vertices():
    mesh = between_floor_and_ceiling(0.7)
    settings = settings_of(("interreflected", 1, None, False), "lattice")
    with kernel.BakeScene.from_mesh(mesh, points=face_points(mesh)) as scene, \
            pytest.raises(ValueError, match="gather basis"):
        kernel.bake_chunk(scene, settings, kernel.ChunkSpec(0, 0, 3))
    with pytest.raises(ParameterError) as err:
        transport.bake(mesh, "shadowed", 2, 4, albedo=mesh.vertex_albedo)
    assert "points" in err.value.params


@pytest.mark.parametrize("times", [1, 2, 3, 7, 256, 1000])
def test_the_origins_repeat_is_np_repeat(times):
    from prt_cli.transport.diffuse import repeat_rows

    rows = np.random.default_rng(times).random((37, 3)).astype(np.float32)
    got = repeat_rows(rows, times)
    assert got.dtype == rows.dtype and np.array_equal(got, np.repeat(rows, times, axis=0))
    assert repeat_rows(rows[:0], times).shape == (0, 3)
