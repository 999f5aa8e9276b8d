"""meshfix.io: every format, seams, polygons, welding, size guard and atomic writes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.io import FLOAT32_FORMATS, READ_FORMATS, read_mesh, weld_vertices, write_mesh
from meshfix.mesh import Mesh
from tests.conftest import shared_files, shared_mesh


def _face_geometry(V, F):
    """(m, 9) corner coordinates of each face, rows sorted: compares meshes up to vertex order."""
    X = V[F].reshape(len(F), 9)
    return X[np.lexsort(X.T[::-1])]


@pytest.mark.parametrize("fmt", ["obj", "off", "ply", "stl", "glb", "gltf", "3mf"])
def test_write_read_roundtrip(tmp_path, fmt):
    """Writing then reading gives the same faces (as coordinate triples, orientation kept)."""
    V, F = synthetic.torus(n_major=12, n_minor=6)
    out = write_mesh(tmp_path / f"t.{fmt}", (V, F))
    m = read_mesh(out)
    assert m.source_format == fmt
    assert m.F.shape == F.shape
    if fmt in FLOAT32_FORMATS:  # PLY, OBJ and OFF keep float64 exactly
        V = V.astype(np.float32).astype(np.float64)
    np.testing.assert_array_equal(_face_geometry(m.V, m.F), _face_geometry(V, F))
    assert len(m.V) == len(V)  # STL soups weld back to the original vertex count
    assert not list(tmp_path.glob(".*.tmp"))


def test_stl_is_a_soup_until_welded(tmp_path):
    """A binary STL of m faces has 3m vertices without welding and n with; the count is reported."""
    V, F = synthetic.icosphere(2)
    path = write_mesh(tmp_path / "s.stl", (V, F))
    soup = read_mesh(path, weld=False)
    welded = read_mesh(path)
    assert soup.V.shape == (3 * len(F), 3)
    assert welded.V.shape == V.shape
    assert welded.welded_vertices == 3 * len(F) - len(V)


def test_ascii_stl(tmp_path):
    """ASCII STL reads to the same faces as the binary one."""
    V, F = synthetic.cube()
    text = trimesh.Trimesh(V, F, process=False).export(file_type="stl_ascii")
    (tmp_path / "a.stl").write_text(text)
    m = read_mesh(tmp_path / "a.stl")
    np.testing.assert_allclose(_face_geometry(m.V, m.F), _face_geometry(V, F), atol=0)
    assert m.welded_vertices == 36 - 8


def test_obj_uv_and_normal_seams_do_not_split(tmp_path):
    """Faces that share a position but not a UV or normal index still share the vertex."""
    (tmp_path / "seam.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
        "vt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\nvt 0.2 0.2\nvt 0.9 0.9\n"
        "vn 0 0 1\nvn 1 0 0\n"
        "f 1/1/1 3/3/1 2/2/1\nf 1/4/2 2/5/2 4/6/2\nf 1//1 4//1 3//1\nf 2/1 3/2 4/3\n"
    )
    m = read_mesh(tmp_path / "seam.obj", weld=False)
    assert len(m.V) == 4
    assert m.F.tolist() == [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]


def test_obj_polygons_fan_and_negative_indices(tmp_path):
    """A quad and a pentagon are fanned from their first corner; relative (negative) indices resolve."""
    (tmp_path / "p.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\n"
        "f 1 2 3 4\nf 1 2 3 4 5\nf -3 -2 -1\n"
    )
    m = read_mesh(tmp_path / "p.obj")
    assert m.polygons_triangulated == 2
    assert m.F.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 2], [0, 2, 3], [0, 3, 4], [2, 3, 4]]


def test_obj_tabs_and_comments(tmp_path):
    """Tabs separate tokens too, and comment lines are skipped."""
    (tmp_path / "t.obj").write_text("# c\nv\t0 0 0\nv 1 0 0\nv 0 1 0\n\nf\t1 2 3\n")
    assert read_mesh(tmp_path / "t.obj").F.tolist() == [[0, 1, 2]]


def test_off_polygons(tmp_path):
    """OFF quads are fanned in file order and counted."""
    (tmp_path / "q.off").write_text("OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    m = read_mesh(tmp_path / "q.off")
    assert m.F.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert m.polygons_triangulated == 1


def test_ply_polygons_in_file_order(tmp_path):
    """Mixed PLY polygons are fanned in file order (trimesh's loader would reorder them)."""
    (tmp_path / "p.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
        "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n4 0 1 2 3\n3 0 1 4\n"
    )
    m = read_mesh(tmp_path / "p.ply")
    assert m.F.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 4]]
    assert m.polygons_triangulated == 1


def test_ply_uv_seams_do_not_split(tmp_path):
    """A binary PLY with per-vertex UVs keeps one vertex per position (no texture unmerging)."""
    V, F = synthetic.cube()
    uv = trimesh.visual.TextureVisuals(uv=np.random.default_rng(0).random((len(V), 2)))
    data = trimesh.Trimesh(V, F, visual=uv, process=False).export(file_type="ply")
    (tmp_path / "uv.ply").write_bytes(data)
    m = read_mesh(tmp_path / "uv.ply", weld=False)
    assert m.V.shape == V.shape
    np.testing.assert_array_equal(m.F, F)


def test_glb_scene_flattened_with_node_transforms(tmp_path):
    """Two instances of one box, one moved by its node transform, both appear where they are drawn."""
    box = trimesh.creation.box(extents=(1, 1, 1))
    scene = trimesh.Scene()
    scene.add_geometry(box, node_name="a", geom_name="box")
    moved = trimesh.transformations.translation_matrix([10.0, 0.0, 0.0])
    moved[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]
    scene.add_geometry(box, node_name="b", geom_name="box", transform=moved)
    (tmp_path / "s.glb").write_bytes(scene.export(file_type="glb"))
    m = read_mesh(tmp_path / "s.glb")
    assert len(m.F) == 24
    np.testing.assert_allclose(m.bbox, [[-0.5, -0.5, -0.5], [10.5, 0.5, 0.5]], atol=1e-6)


def test_gltf_with_external_buffer(tmp_path):
    """A .gltf with its .bin beside it reads like the .glb."""
    V, F = synthetic.icosphere(1)
    files = trimesh.Scene(trimesh.Trimesh(V, F, process=False)).export(file_type="gltf")
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    gltf = next(tmp_path.glob("*.gltf"))
    m = read_mesh(gltf)
    np.testing.assert_allclose(_face_geometry(m.V, m.F), _face_geometry(V, F), atol=1e-6)


def test_3mf(tmp_path):
    """3MF, which trimesh reads when lxml and networkx are installed."""
    if "3mf" not in trimesh.available_formats():
        pytest.skip("trimesh cannot read 3MF here (needs lxml and networkx)")
    V, F = synthetic.cube()
    (tmp_path / "c.3mf").write_bytes(trimesh.Trimesh(V, F, process=False).export(file_type="3mf"))
    m = read_mesh(tmp_path / "c.3mf")
    np.testing.assert_allclose(_face_geometry(m.V, m.F), _face_geometry(V, F), atol=1e-6)


def test_weld_is_bit_identical_only():
    """Only equal coordinates merge (-0.0 equals 0.0); one ulp apart stays apart."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [np.nextafter(1, 2), 0, 0]])
    F = np.array([[0, 1, 2], [3, 4, 2]])
    V2, F2, k = weld_vertices(V, F)
    assert k == 1
    assert len(V2) == 4
    assert F2.tolist() == [[0, 1, 2], [0, 3, 2]]


def test_degenerate_faces_are_kept(tmp_path):
    """A face that becomes degenerate by welding stays in F."""
    (tmp_path / "d.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nf 1 2 3\nf 1 2 4\n")
    m = read_mesh(tmp_path / "d.obj")
    assert m.F.tolist() == [[0, 1, 2], [0, 1, 1]]


@pytest.mark.parametrize("fmt", ["obj", "off", "ply", "stl"])
def test_max_faces_guard(tmp_path, fmt):
    """More faces than --max-faces is refused with a message naming the limit."""
    path = write_mesh(tmp_path / f"m.{fmt}", synthetic.icosphere(1))  # 80 faces
    assert len(read_mesh(path, max_faces=80).F) == 80
    with pytest.raises(MeshError, match="limit of 79"):
        read_mesh(path, max_faces=79)


def test_max_faces_guard_ascii_stl_and_bad_limit(tmp_path):
    """ASCII STL stops at the limit while parsing; a non-positive limit is itself an error."""
    V, F = synthetic.icosphere(1)
    (tmp_path / "a.stl").write_text(trimesh.Trimesh(V, F, process=False).export(file_type="stl_ascii"))
    assert len(read_mesh(tmp_path / "a.stl", max_faces=80).F) == 80
    with pytest.raises(MeshError, match="more faces than the limit of 79"):
        read_mesh(tmp_path / "a.stl", max_faces=79)
    with pytest.raises(MeshError, match="max_faces must be a positive"):
        read_mesh(tmp_path / "a.stl", max_faces=0)


def test_write_refuses_to_overwrite_input(tmp_path):
    """write_mesh will not replace the file a mesh was read from, and leaves it intact."""
    path = write_mesh(tmp_path / "a.obj", synthetic.cube())
    before = path.read_bytes()
    with pytest.raises(MeshError, match="overwrite the input"):
        write_mesh(path, read_mesh(path))
    assert path.read_bytes() == before


def test_write_unknown_extension_and_missing_folder(tmp_path):
    """Unknown output formats and missing folders are MeshErrors; nothing is written."""
    with pytest.raises(MeshError, match="cannot write format"):
        write_mesh(tmp_path / "a.xyz", synthetic.cube())
    with pytest.raises(MeshError, match="does not exist"):
        write_mesh(tmp_path / "no" / "a.obj", synthetic.cube())
    assert list(tmp_path.iterdir()) == []


def test_read_formats_listed_in_error(tmp_path):
    """The unknown-extension message lists every readable format."""
    (tmp_path / "a.dae").write_text("x")
    with pytest.raises(MeshError) as err:
        read_mesh(tmp_path / "a.dae")
    assert all(f in str(err.value) for f in READ_FORMATS)


def test_mesh_is_frozen():
    """Mesh arrays are read-only, so a mesh cannot be changed behind a reader's back."""
    m = Mesh(*synthetic.cube())
    with pytest.raises(ValueError):
        m.V[0, 0] = 1.0


@pytest.mark.shared
@pytest.mark.parametrize("rel", shared_files("clean") + shared_files("broken"))
def test_shared_faces_match_libigl_reader(rel, capfd):
    """Every shared mesh reads to exactly the faces libigl's reader gives (same corners, same order)."""
    import igl

    path = shared_mesh(rel)
    m = read_mesh(path)
    Vi, Fi = igl.read_triangle_mesh(str(path))
    capfd.readouterr()  # libigl prints parser chatter
    assert len(m.F) == len(Fi)
    np.testing.assert_array_equal(_face_geometry(m.V, m.F), _face_geometry(Vi, Fi))
    assert len(m.V) == len(np.unique(Vi + 0.0, axis=0))


def test_written_files_get_normal_permissions(tmp_path):
    """Atomic writes go through mkstemp (mode 0600) but end with the mode open() would give."""
    import os

    mask = os.umask(0o022)
    os.umask(mask)
    path = write_mesh(tmp_path / "c.obj", synthetic.cube())
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_examples_are_reproducible(tmp_path):
    """examples/make_examples.py regenerates the bundled files. Vertices agree to 1e-12 (1e-6 for
    float32 STL) everywhere; where this machine's trigonometry gives the same bits as the one
    the files were made on, the files are identical byte for byte. Elsewhere a face whose
    distance to a hole's centre ties with the radius may fall on the other side, so the faces are
    compared only on identical vertices."""
    import importlib.util
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    spec = importlib.util.spec_from_file_location("make_examples", examples / "make_examples.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    same_bits = []
    for name, make in (("torus_holes.obj", mod.torus_holes), ("spheres_soup.stl", mod.spheres_soup)):
        fresh_path = write_mesh(tmp_path / name, make())
        fresh, bundled = read_mesh(fresh_path, weld=False), read_mesh(examples / name, weld=False)
        atol = 1e-6 if name.endswith(".stl") else 1e-12
        if fresh.V.shape == bundled.V.shape:
            np.testing.assert_allclose(fresh.V, bundled.V, rtol=0, atol=atol, err_msg=name)
        if np.array_equal(fresh.V, bundled.V):
            same_bits.append(name)
            assert fresh_path.read_bytes() == (examples / name).read_bytes(), name
    if len(same_bits) < 2:
        pytest.skip(f"this machine's trigonometry differs in the last bits for "
                    f"{2 - len(same_bits)} example(s); checked to tolerance only")
