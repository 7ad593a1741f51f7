"""The glossy kinds' files and CPCA: streamed members, checks on read and write, compression."""

from __future__ import annotations

import os

import numpy as np
import pytest

from prt_cli import scenes, transport
from prt_cli.errors import FormatError, OutputError, ParameterError
from prt_cli.formats import (NpzWriter, TransportStream, load_transport, read_npz, save_npz,
                             save_transport)
from prt_cli.formats.npz import check_rows_storable, member_shapes
from prt_cli.render.glossy import CpcaTransfer, RawTransfer
from prt_cli.transport import cpca, glossy

META = {"fingerprint": "0123456789abcdef", "n_faces": 1, "mode": "glossy"}


def arrays(v=30, nb=3, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.normal(size=(v, nb * nb)).astype(np.float32),
            rng.normal(size=(v, glossy.visibility_size(nb))).astype(np.float32))


# --------------------------------------------------------------------------- the writer

def test_streamed_rows_in_any_order_give_the_bytes_of_save_npz(tmp_path):
    t, vis = arrays(200, 4)
    meta = {"format": "x", "version": 2, "bands": 4}
    save_npz(tmp_path / "a.npz", {"visibility": vis, "transport": t}, meta)
    with NpzWriter(tmp_path / "b.npz") as out:
        rows = out.rows("visibility", vis.shape, vis.dtype)
        for a, b in ((50, 120), (0, 50), (160, 200), (120, 160)):
            rows[a:b] = vis[a:b].astype(np.float64)     # cast to the member's dtype
        assert rows.complete
        out.add("transport", t)
        out.close(meta)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert member_shapes(tmp_path / "b.npz")["visibility"] == ((200, 49), np.dtype("float32"))


def test_a_writer_left_by_an_error_leaves_nothing_and_refuses_bad_rows(tmp_path):
    with pytest.raises(ValueError, match="written twice"):
        with NpzWriter(tmp_path / "x.npz") as out:
            rows = out.rows("v", (10, 2), "float32")
            rows[0:5] = np.zeros((5, 2))
            rows[3:8] = np.zeros((5, 2))
    with pytest.raises(OutputError, match="beyond float16"):
        with NpzWriter(tmp_path / "y.npz") as out:
            rows = out.rows("v", (10, 2), "float16",
                            check=check_rows_storable("float16", "v", tmp_path / "y.npz"))
            rows[0:10] = np.full((10, 2), 1e6)
    with pytest.raises(ValueError, match="only 5 of 10 rows"):
        with NpzWriter(tmp_path / "z.npz") as out:
            rows = out.rows("v", (10, 2), "float32")
            rows[0:5] = np.zeros((5, 2))
            out.close({})
    assert os.listdir(tmp_path) == []


def test_a_transport_stream_is_checked_like_save_transport(tmp_path):
    t, vis = arrays(40, 3)
    with TransportStream(tmp_path / "s.npz", "glossy", "visibility", vis.shape,
                         "float16") as stream:
        stream.rows[0:40] = vis
        stream.finish(t, META)
    back = load_transport(tmp_path / "s.npz")
    assert back.kind == "glossy" and back.arrays["visibility"].dtype == np.float16
    np.testing.assert_array_equal(back.arrays["visibility"], vis.astype(np.float16))
    # A visibility of the wrong width for the bands is refused before anything is written.
    with pytest.raises(ValueError, match=r"\(2·3 − 1\)² = 25"):
        with TransportStream(tmp_path / "w.npz", "glossy", "visibility", (40, 16),
                             "float32") as stream:
            stream.rows[0:40] = np.zeros((40, 16))
            stream.finish(t, META)
    with pytest.raises(ValueError, match="float16"):
        TransportStream(tmp_path / "q.npz", "glossy", "visibility", (40, 25), "int8")
    assert sorted(os.listdir(tmp_path)) == ["s.npz"]


def test_glossy_files_are_checked_on_read(tmp_path):
    t, vis = arrays(30, 3)
    save_transport(tmp_path / "ok.npz", t, META, kind="glossy", arrays={"visibility": vis})
    data = read_npz(tmp_path / "ok.npz")
    bad = dict(data, visibility=data["visibility"][:, :16])
    save_npz(tmp_path / "bad.npz", {k: v for k, v in bad.items()}, {})
    with pytest.raises(FormatError, match="visibility of a 3-band glossy transport"):
        load_transport(tmp_path / "bad.npz")
    missing = {k: v for k, v in data.items() if k != "visibility"}
    save_npz(tmp_path / "missing.npz", missing, {})
    with pytest.raises(FormatError, match="has no 'visibility' array"):
        load_transport(tmp_path / "missing.npz")


def test_cpca_files_are_checked_on_read_and_write(tmp_path):
    t, vis = arrays(30, 3)
    c = cpca.compress(vis, 3, 4, 2, seed=1)
    save_transport(tmp_path / "c.npz", t, META, kind="glossy-cpca", arrays=c.arrays)
    back = load_transport(tmp_path / "c.npz")
    assert back.kind == "glossy-cpca" and back.arrays["cpca_cluster"].dtype == np.int32
    bad = dict(c.arrays, cpca_cluster=np.full(30, 7, dtype=np.int32))
    with pytest.raises(ValueError, match="must index the 4 clusters"):
        save_transport(tmp_path / "x.npz", t, META, kind="glossy-cpca", arrays=bad)
    data = read_npz(tmp_path / "c.npz")
    data["cpca_cluster"] = np.full(30, -1, dtype=np.int32)
    save_npz(tmp_path / "y.npz", data, {})
    with pytest.raises(FormatError, match="must index the 4 clusters"):
        load_transport(tmp_path / "y.npz")


# --------------------------------------------------------------------------- CPCA

@pytest.fixture(scope="module")
def knot_visibility():
    v, f, n = scenes.knot_on_plane(n_along=120, n_around=10, plane_n=30)
    mesh = scenes.to_mesh(v, f, n)
    return transport.bake(mesh, "glossy", 5, 128, seed=2).arrays["visibility"]


def test_cpca_error_decreases_with_components_and_clusters(knot_visibility):
    by_n = [cpca.compress(knot_visibility, 5, 16, n, seed=0).error for n in (0, 2, 4, 8, 16)]
    by_k = [cpca.compress(knot_visibility, 5, k, 4, seed=0).error for k in (1, 4, 16, 64)]
    assert all(a > b for a, b in zip(by_n, by_n[1:])), by_n
    assert all(a > b for a, b in zip(by_k, by_k[1:])), by_k
    assert by_n[-1] < 0.5 * by_n[0] and by_k[-1] < 0.5 * by_k[0]


def test_cpca_error_is_the_matrices_frobenius_error(knot_visibility):
    c = cpca.compress(knot_visibility, 5, 8, 3, seed=0)
    v = knot_visibility.astype(np.float64)
    approx = cpca.reconstruct(c.mean, c.basis, c.weights, c.cluster)
    m, m_hat = glossy.matrices(v[:400]), glossy.matrices(approx[:400])
    sub = cpca.relative_error(v[:400], 5, c.mean, c.basis, c.weights[:400], c.cluster[:400])
    direct = np.sqrt(np.sum((m - m_hat) ** 2) / np.sum(m ** 2))
    assert sub == pytest.approx(direct, rel=1e-6)


def test_one_cluster_per_vertex_is_lossless_and_the_result_is_reproducible():
    _, vis = arrays(25, 2, seed=4)
    c = cpca.compress(vis, 2, 25, 0, seed=0)
    assert c.error < 1e-6
    a = cpca.compress(vis, 2, 5, 2, seed=9)
    b = cpca.compress(vis, 2, 5, 2, seed=9)
    for name in a.arrays:
        assert a.arrays[name].tobytes() == b.arrays[name].tobytes()


@pytest.mark.parametrize("text, ok", [("64:8", (64, 8)), (" 3 : 0 ", (3, 0)), ("8", None),
                                      ("a:b", None), ("-1:2", None), ("1.5:2", None)])
def test_compress_text(text, ok):
    if ok is None:
        with pytest.raises(ParameterError) as err:
            cpca.parse_compress(text)
        assert err.value.params == ["compress"]
    else:
        assert cpca.parse_compress(text) == ok


def test_sizes_out_of_range_for_the_data_are_refused():
    _, vis = arrays(20, 3)
    for k, n in ((0, 2), (21, 2), (4, 25), (4, -1)):
        with pytest.raises(ParameterError) as err:
            cpca.compress(vis, 3, k, n)
        assert err.value.params == ["compress"]


def test_rendering_the_compressed_form_equals_rendering_its_reconstruction(knot_visibility):
    # The per-cluster products with the lighting (applied once per frame) give the same M_p c
    # as reconstructing every vertex's visibility first.
    c = cpca.compress(knot_visibility, 5, 12, 4, seed=0)
    rng = np.random.default_rng(0)
    coeffs = rng.normal(size=(25, 3))
    table = glossy.lighting_table(coeffs, 5).reshape(81, -1)
    direct = CpcaTransfer(c.mean, c.basis, c.weights, c.cluster, 5).transferred(table)
    rebuilt = RawTransfer(cpca.reconstruct(c.mean, c.basis, c.weights, c.cluster),
                          5).transferred(table)
    np.testing.assert_allclose(direct, rebuilt, atol=1e-4 * np.abs(rebuilt).max())
