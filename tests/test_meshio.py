"""load_mesh: rows = the file's vertices, normals and albedo rules, repaired and refused input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from conftest import asset
from prt_cli.errors import InputError
from prt_cli.formats import mesh_fingerprint
from prt_cli.meshio import apply_texture, load_mesh, sample_texture, srgb_to_linear

#: Coordinates written with repr() round-trip exactly; normals/albedo computed in float64.
EXACT = 1e-12


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def obj_text(v, f, extra=""):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in v]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in f]
    return "\n".join(lines) + "\n" + extra


# --------------------------------------------------------------------------- rows and indices

def test_obj_rows_are_the_files_vertices_in_order(tmp_path):
    rng = np.random.default_rng(0)
    v = rng.normal(size=(9, 3))
    f = np.array([[8, 0, 4], [4, 0, 2], [2, 7, 8]])  # vertices 1, 3, 5, 6 unreferenced
    m = load_mesh(write(tmp_path, "a.obj", obj_text(v, f)))
    assert np.array_equal(m.vertices, v)
    assert np.array_equal(m.faces, f)
    assert m.n_unreferenced == 4
    assert m.fingerprint == mesh_fingerprint(v, f)


def test_relative_indices_equal_absolute_indices(tmp_path):
    absolute = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nv 1 1 1\nf 2 4 5\nf 3 4 5\n"
    relative = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nv 1 1 1\nf -4 -2 -1\nf 3 -2 -1\n"
    a = load_mesh(write(tmp_path, "abs.obj", absolute))
    r = load_mesh(write(tmp_path, "rel.obj", relative))
    assert np.array_equal(a.faces, r.faces)
    assert np.array_equal(r.faces, [[0, 1, 2], [1, 3, 4], [2, 3, 4]])


def test_cornell_box_relative_indices_load_all_72_vertices():
    m = load_mesh(asset("meshes/cornell_box/CornellBox-Original.obj"))
    assert m.n_vertices == 72 and m.n_faces == 36
    assert m.n_triangulated == 18 and m.n_unreferenced == 0
    # Every quad's four vertices are its own four rows (relative indices resolved locally).
    assert np.array_equal(np.unique(m.faces), np.arange(72))
    # The red left wall (Kd 0.63 0.065 0.05) colours its vertices.
    red = np.isclose(m.vertex_albedo, [0.63, 0.065, 0.05]).all(axis=1)
    assert red.sum() == 4


def test_polygons_are_fan_triangulated_in_file_order(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n"
    m = load_mesh(write(tmp_path, "q.obj", text))
    assert np.array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    assert m.n_triangulated == 1


def test_corner_formats_v_vt_vn_all_parse(tmp_path):
    head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n"
    for f in ("f 1 2 3", "f 1/1 2/2 3/3", "f 1//1 2//1 3//1", "f 1/1/1 2/2/1 3/3/1",
              "f 1 2/2 3//1"):
        m = load_mesh(write(tmp_path, "c.obj", head + f + "\n"))
        assert np.array_equal(m.faces, [[0, 1, 2]]), f


# --------------------------------------------------------------------------- normals

def test_file_normals_are_used_per_vertex(tmp_path):
    rng = np.random.default_rng(1)
    n = rng.normal(size=(4, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in TETRA_V)
    text += "".join(f"vn {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in n * 3.0)  # not unit in the file
    text += "".join("f " + " ".join(f"{i + 1}//{i + 1}" for i in face) + "\n" for face in TETRA_F)
    m = load_mesh(write(tmp_path, "n.obj", text))
    assert m.normals_source == "file"
    assert np.allclose(m.normals, n, atol=EXACT)
    assert m.n_split_normals == 0
    flipped = load_mesh(write(tmp_path, "n.obj", text), flip_normals=True)
    assert np.allclose(flipped.normals, -n, atol=EXACT)


def test_different_corner_normals_are_averaged_and_counted(tmp_path):
    # A hard edge: vertex 1 and 2 are shared by two faces with different corner normals.
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nvn 1 0 0\n"
            "f 1//1 2//1 3//1\nf 2//2 4//2 3//2\n")
    m = load_mesh(write(tmp_path, "h.obj", text))
    assert m.n_split_normals == 2
    assert np.allclose(m.normals[1], np.array([1, 0, 1]) / np.sqrt(2), atol=EXACT)
    assert np.allclose(m.normals[0], [0, 0, 1], atol=EXACT)
    assert np.allclose(m.normals[3], [1, 0, 0], atol=EXACT)


def test_area_weighted_normals_of_icosphere_are_radial(tmp_path):
    s = trimesh.creation.icosphere(subdivisions=2)
    m = load_mesh(write(tmp_path, "s.obj", obj_text(s.vertices, s.faces)))
    assert m.normals_source == "area-weighted"
    radial = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
    # Area-weighting on an irregular (subdivided, projected) icosahedron tilts normals from
    # radial by up to 1.35° at valence-6 vertices next to the 12 valence-5 ones; 2° bounds it.
    assert np.min(np.sum(m.normals * radial, axis=1)) > np.cos(np.radians(2.0))


def test_area_weighting_uses_triangle_area(tmp_path):
    # Two faces meet at vertex 0: a big one in z=0 (area 2) and a small one in x=0 (area 0.5).
    text = "v 0 0 0\nv 2 0 0\nv 0 2 0\nv 0 0 -1\nv 0 1 0\nf 1 2 3\nf 1 5 4\n"
    m = load_mesh(write(tmp_path, "w.obj", text))
    expected = np.array([0, 0, 2.0]) + np.array([-0.5, 0, 0])
    assert np.allclose(m.normals[0], expected / np.linalg.norm(expected), atol=EXACT)


def test_degenerate_faces_and_zero_normals_are_counted(tmp_path):
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 5 5 5\nv 6 6 6\n"
            "f 1 2 3\nf 1 2 4\nf 5 5 6\n")  # collinear + repeated index
    m = load_mesh(write(tmp_path, "d.obj", text))
    assert m.n_faces == 3 and m.n_degenerate_faces == 2
    # vertices 3 (only in the collinear face), 4 and 5 (only in the repeated-index face)
    assert m.n_zero_normals == 3
    assert np.allclose(m.normals[[3, 4, 5]], [0, 1, 0])
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
    assert any("degenerate" in r for r in m.repairs())


# --------------------------------------------------------------------------- albedo

def test_obj_vertex_colours_are_srgb_decoded(tmp_path):
    text = ("v 0 0 0 1 0.5 0\nv 1 0 0 0.2 0.2 0.2\nv 0 1 0 0 0 1\nf 1 2 3\n")
    m = load_mesh(write(tmp_path, "vc.obj", text))
    assert m.albedo_source == "vertex colours"
    expected = srgb_to_linear(np.array([[1, 0.5, 0], [0.2, 0.2, 0.2], [0, 0, 1]]))
    assert np.allclose(m.vertex_albedo, expected, atol=EXACT)


def test_material_kd_then_default_albedo(tmp_path):
    write(tmp_path, "m.mtl", "newmtl red\nKd 0.9 0.1 0.1\n")
    text = ("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 5 1 0\n"
            "usemtl red\nf 1 2 3\nusemtl nothere\nf 4 5 6\n")
    m = load_mesh(write(tmp_path, "k.obj", text), albedo=(0.3, 0.4, 0.5))
    assert np.allclose(m.vertex_albedo[:3], [0.9, 0.1, 0.1])
    assert np.allclose(m.vertex_albedo[3:], [0.3, 0.4, 0.5])
    assert any("nothere" in w for w in m.warnings)


def test_shared_vertex_gets_mean_of_its_corner_materials(tmp_path):
    write(tmp_path, "m.mtl", "newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\n")
    text = ("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
            "usemtl a\nf 1 2 3\nusemtl b\nf 2 4 3\n")
    m = load_mesh(write(tmp_path, "s.obj", text))
    assert np.allclose(m.vertex_albedo[[0, 3]], [[1, 0, 0], [0, 0, 1]])
    assert np.allclose(m.vertex_albedo[[1, 2]], [0.5, 0, 0.5])


def _textured_obj(tmp_path, with_texture=True):
    # 2×2 texture: top row red, green; bottom row blue, white (8-bit sRGB).
    img = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 255]]], np.uint8)
    if with_texture:
        Image.fromarray(img).save(tmp_path / "tex.png")
    write(tmp_path, "t.mtl", "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\n")
    # uv at texel centres: (0.25, 0.75) top-left red, (0.75, 0.75) green, (0.25, 0.25) blue
    text = ("mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.75\nvt 0.75 0.75\nvt 0.25 0.25\n"
            "usemtl tex\nf 1/1 2/2 3/3\n")
    return write(tmp_path, "t.obj", text)


def test_texture_is_sampled_at_vertex_uv(tmp_path):
    m = load_mesh(_textured_obj(tmp_path))
    assert m.albedo_source == "texture"
    assert np.allclose(m.vertex_albedo, np.eye(3), atol=1e-6)
    assert m.texture.shape == (2, 2, 3) and m.uv.shape == (3, 2)


def test_corner_uv_keeps_each_corners_own_coordinates(tmp_path):
    # A UV seam: vertex 2 has uv (0, 1) in the first face and (1, 1) in the second.
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
            "f 1/1 2/2 3/3\nf 2/2 4/4 3/4\n")
    m = load_mesh(write(tmp_path, "seam.obj", text))
    assert np.allclose(m.corner_uv, [[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [1, 1]]])
    assert np.allclose(m.uv[2], [0, 1])                      # the first corner's


def test_apply_texture_sets_vertex_albedo_from_corner_uvs(tmp_path):
    m = load_mesh(_textured_obj(tmp_path, with_texture=False))
    tex = np.zeros((2, 2, 3), np.float32)
    tex[0, 0] = [1, 0, 0]
    tex[0, 1] = [0, 1, 0]
    tex[1, 0] = [0, 0, 1]
    apply_texture(m, tex)
    assert np.allclose(m.vertex_albedo, np.eye(3), atol=1e-6)
    assert m.albedo_source == "--texture"
    bare = load_mesh(write(tmp_path, "bare.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
    with pytest.raises(InputError, match="texture coordinates"):
        apply_texture(bare, tex)


def test_missing_texture_warns_and_falls_back_to_kd(tmp_path):
    m = load_mesh(_textured_obj(tmp_path, with_texture=False))
    assert any("tex.png" in w and "not found" in w for w in m.warnings)
    assert np.allclose(m.vertex_albedo, 0.5)


def test_missing_mtl_warns_and_uses_default(tmp_path):
    text = "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n"
    m = load_mesh(write(tmp_path, "g.obj", text))
    assert any("gone.mtl" in w for w in m.warnings)
    assert np.allclose(m.vertex_albedo, 0.8)


def test_sample_texture_is_bilinear_between_texel_centres():
    tex = np.array([[[0.0], [1.0]], [[2.0], [3.0]]])
    uv = np.array([[0.25, 0.75], [0.75, 0.75], [0.5, 0.75], [0.5, 0.5], [0.0, 0.75]])
    got = sample_texture(tex, uv)[:, 0]
    # (0, 0.75) is half-way between texel 1 (wrapped from the right edge) and texel 0.
    assert np.allclose(got, [0.0, 1.0, 0.5, 1.5, 0.5])


def test_mary_mesh_keeps_its_7419_vertices():
    m = load_mesh(asset("meshes/games202_mary/mary.obj"))
    assert m.n_vertices == 7419 and m.n_faces == 10174
    assert m.normals_source == "file"
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)


# --------------------------------------------------------------------------- other formats

def test_ply_keeps_rows_normals_and_vertex_colours(tmp_path):
    s = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(2)
    colours = rng.integers(0, 256, size=(len(s.vertices), 4)).astype(np.uint8)
    colours[:, 3] = 255
    normals = rng.normal(size=s.vertices.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    t = trimesh.Trimesh(s.vertices, s.faces, vertex_normals=normals, vertex_colors=colours,
                        process=False)
    p = tmp_path / "c.ply"
    t.export(p, include_attributes=True)
    m = load_mesh(p)
    assert np.allclose(m.vertices, s.vertices, atol=1e-6)
    assert np.array_equal(m.faces, s.faces)
    assert m.albedo_source == "vertex colours"
    assert np.allclose(m.vertex_albedo, srgb_to_linear(colours[:, :3] / 255.0), atol=1e-9)


@pytest.mark.parametrize("ext", ["stl", "off", "ply"])
def test_trimesh_formats_load_triangles(tmp_path, ext):
    s = trimesh.creation.box()
    p = tmp_path / f"b.{ext}"
    s.export(p)
    m = load_mesh(p)
    assert m.n_faces == 12
    # Outward area-weighted normals of a box centred at the origin point away from it.
    assert np.all(np.sum(m.normals * m.vertices, axis=1) > 0)


def test_glb_scene_geometries_are_transformed_and_concatenated(tmp_path):
    a = trimesh.creation.box()
    b = trimesh.creation.icosphere(subdivisions=1)
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", geom_name="a")
    shift = np.eye(4)
    shift[:3, 3] = [5, 0, 0]
    scene.add_geometry(b, node_name="b", geom_name="b", transform=shift)
    p = tmp_path / "s.glb"
    scene.export(p)
    m = load_mesh(p)
    assert m.n_vertices == len(a.vertices) + len(b.vertices)
    assert m.n_faces == len(a.faces) + len(b.faces)
    assert m.vertices[:, 0].max() == pytest.approx(6.0, abs=1e-6)


# --------------------------------------------------------------------------- refused input

@pytest.mark.parametrize("text, needle", [
    ("", "no vertices"),
    ("# nothing\n", "no vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "NaN"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "vertex 4"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", "vertex -4"),
    ("v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", "malformed 'v'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.5\n", "malformed 'f'"),
])
def test_bad_obj_raises_one_line_input_error(tmp_path, text, needle):
    p = write(tmp_path, "bad.obj", text)
    with pytest.raises(InputError) as err:
        load_mesh(p)
    msg = str(err.value)
    assert needle in msg and str(p) in msg and "\n" not in msg


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_mesh(tmp_path / "nope.obj")
    with pytest.raises(InputError, match="directory"):
        load_mesh(tmp_path)
    p = tmp_path / "junk.ply"
    p.write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError):
        load_mesh(p)


# --------------------------------------------------------------------------- unusable file normals

def test_zero_and_nan_file_normals_take_the_area_weighted_normal_and_are_counted(tmp_path):
    # One triangle in z = 0, counter-clockwise from +z: its area-weighted normal is +z.
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\n"
            "vn 0 0 0\nvn nan 0 1\nvn 1 0 0\n"
            "f 1//1 2//2 3//3\n")
    m = load_mesh(write(tmp_path, "vn.obj", text))
    assert m.n_bad_file_normals == 2 and m.n_zero_normals == 0
    assert np.allclose(m.normals[:2], [0, 0, 1], atol=EXACT)
    assert np.allclose(m.normals[2], [1, 0, 0], atol=EXACT)       # a good file normal is kept
    assert any("zero-length or NaN normal" in r and r.startswith("2 ") for r in m.repairs())
    assert m.normals_source == "file+area-weighted"


def test_a_bad_corner_normal_makes_its_vertex_area_weighted(tmp_path):
    # Vertex 1 is in two faces; its corner normal in the second is vn 0 0 0. Its file normals
    # are then not all usable, so it takes the area-weighted normal (+z), not the first
    # corner's tilted one (which would be kept if the bad corner were just skipped).
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 -1 0\n"
            "vn 0.6 0 0.8\nvn 0 0 0\nvn 0 0 1\n"
            "f 1//1 2//3 3//3\nf 1//2 4//3 2//3\n")
    m = load_mesh(write(tmp_path, "corner.obj", text))
    assert m.n_bad_file_normals == 1
    assert np.allclose(m.normals[0], [0, 0, 1], atol=EXACT)


def test_absent_corner_normals_are_not_counted_as_bad(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2//1 3\n"
    m = load_mesh(write(tmp_path, "some.obj", text))
    assert m.n_bad_file_normals == 0 and m.repairs() == []
    assert np.allclose(m.normals, [0, 0, 1], atol=EXACT)


def test_ply_zero_and_nan_vertex_normals_are_counted(tmp_path):
    text = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0 0 0 0\n1 0 0 nan 0 1\n0 1 0 0 1 0\n3 0 1 2\n")
    m = load_mesh(write(tmp_path, "n.ply", text))
    assert m.n_bad_file_normals == 2
    assert np.allclose(m.normals[:2], [0, 0, 1], atol=1e-7)
    assert np.allclose(m.normals[2], [0, 1, 0], atol=1e-7)


@pytest.mark.filterwarnings("error")
def test_huge_file_normal_keeps_its_direction_without_overflow(tmp_path):
    # |n|² overflows float64; the direction is still +x.
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 1e200 0 0\nf 1//1 2//1 3//1\n"
    m = load_mesh(write(tmp_path, "big_n.obj", text))
    assert m.n_bad_file_normals == 0
    assert np.allclose(m.normals, [1, 0, 0], atol=EXACT)


# --------------------------------------------------------------------------- float32 range

@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("coord", ["1e39", "-2e12", "3.5e38", "1.0000001e12"])
def test_coordinates_beyond_float32_ray_casting_are_refused(tmp_path, coord):
    p = write(tmp_path, "far.obj", f"v 0 0 0\nv {coord} 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError) as err:
        load_mesh(p)
    msg = str(err.value)
    assert str(p) in msg and "float32" in msg and "vertex 2" in msg and "\n" not in msg


@pytest.mark.filterwarnings("error")
def test_coordinates_at_the_float32_limit_load(tmp_path):
    from prt_cli.raycast import MAX_COORDINATE

    p = write(tmp_path, "edge.obj", f"v 0 0 0\nv {MAX_COORDINATE!r} 0 0\nv 0 1 0\nf 1 2 3\n")
    assert load_mesh(p).vertices[1, 0] == MAX_COORDINATE


# --------------------------------------------------------------------------- unreadable trimesh files

def _noise(n, seed=0):
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


_GLTF_MISSING_BIN = (
    '{"asset": {"version": "2.0"}, "buffers": [{"uri": "mesh.bin", "byteLength": 36}],'
    ' "bufferViews": [{"buffer": 0, "byteLength": 36}], "accessors": [{"bufferView": 0,'
    ' "componentType": 5126, "count": 3, "type": "VEC3"}], "meshes": [{"primitives":'
    ' [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}]}')

BAD_TRIMESH_FILES = [
    ("empty.stl", b"", "STL", "the file is empty"),
    ("empty.ply", b"", "PLY", "the file is empty"),
    ("empty.glb", b"", "GLB", "the file is empty"),
    ("empty.off", b"", "OFF", "the file is empty"),
    ("empty.gltf", b"", "glTF", "the file is empty"),
    ("noise.stl", _noise(300), "STL", "neither an ASCII STL"),
    ("short.stl", _noise(40), "STL", "too short"),
    ("noise.ply", _noise(300), "PLY", "no 'ply' header"),
    ("noise.glb", _noise(300), "GLB", "no binary glTF header"),
    ("noise.off", _noise(300), "OFF", "no 'OFF' header"),
    ("noise.gltf", _noise(300), "glTF", "not valid JSON"),
    ("header.glb", b"glTF\x02\x00\x00\x00\xff\x00\x00\x00" + _noise(40), "GLB",
     "invalid or truncated file"),
    ("header.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", "PLY",
     "invalid or truncated file"),
    ("short.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n", "OFF", "invalid or truncated file"),
    ("nobin.gltf", _GLTF_MISSING_BIN.encode(), "glTF", "'mesh.bin'"),
]

#: Fragments of trimesh/numpy internals that must not reach the user.
INTERNALS = ("charset_normalizer", "module", "index", "axis", "out of bounds", "Traceback",
             "resolver", "model.gltf")


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("name, data, fmt, needle", BAD_TRIMESH_FILES,
                         ids=[b[0] for b in BAD_TRIMESH_FILES])
def test_unreadable_trimesh_files_say_format_and_reason_without_internals(tmp_path, name, data,
                                                                         fmt, needle):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(InputError) as err:
        load_mesh(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: cannot read {fmt} mesh (") and needle in msg, msg
    assert "\n" not in msg and not any(bad in msg for bad in INTERNALS), msg


def test_unsupported_extension_is_refused_before_reading(tmp_path):
    p = write(tmp_path, "points.xyz", "0 0 0\n1 0 0\n")
    with pytest.raises(InputError, match=r"unsupported mesh format '\.xyz'"):
        load_mesh(p)


def test_ascii_stl_with_solid_header_still_loads(tmp_path):
    # The sniffing must not refuse the ASCII form (its size has nothing to do with 84 + 50 n).
    s = trimesh.creation.box()
    p = tmp_path / "a.stl"
    p.write_bytes(trimesh.exchange.stl.export_stl_ascii(s).encode())
    assert load_mesh(p).n_faces == 12


def test_off_with_leading_comment_loads(tmp_path):
    p = write(tmp_path, "c.off", "# made by hand\nOFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    m = load_mesh(p)
    assert m.n_faces == 1 and np.allclose(m.normals, [0, 0, 1])


def test_file_text_in_messages_is_quoted_not_read_as_a_parameter(tmp_path):
    # File names and file content go into errors as values: braces in them stay as they are.
    p = tmp_path / "mesh.{layout}"
    p.write_text("v 0 0 0\n")
    with pytest.raises(InputError) as info:
        load_mesh(p)
    assert "unsupported mesh format '.{layout}'" in str(info.value) and info.value.params == []
    p = write(tmp_path, "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {n}\n")
    with pytest.raises(InputError, match="malformed 'f' line") as info:
        load_mesh(p)
    assert info.value.params == []
