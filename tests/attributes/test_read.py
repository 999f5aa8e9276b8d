"""Reading attributes: face order as read_mesh's (polygons, negative indices, faces without vt),
bad attribute data dropped with a clear warning while the geometry reads as before, and the UV
seams of a real asset kept per corner."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.attributes import AttributeWarning, read_attributes, write_attributed
from meshfix.errors import MeshError
from meshfix.io import read_mesh
from tests.attributes._files import write_color_ply, write_textured_obj
from tests.conftest import shared_mesh

QUADS = """\
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
vt 0.0 0.0
vt 0.5 0.0
vt 0.5 0.5
vt 0.0 0.5
vt 1.0 0.0
vn 0 0 1
usemtl a
f 1/1/1 2/2/1 3/3/1 4/4/1
usemtl b
f -4/-4 -1/-1 -3/-3
f 1 2 4
"""


def read(path):
    mesh = read_mesh(path)
    return mesh, read_attributes(path, mesh)


def test_obj_polygons_negative_indices_and_faces_without_vt(tmp_path):
    """A quad is fanned like read_mesh fans it; negative vt indices count back from the last vt
    read; a face without vt has NaN UVs, one without vn NaN normals; usemtl switches materials
    (names kept though the file has no mtllib)."""
    p = tmp_path / "q.obj"
    p.write_text(QUADS)
    mesh, attrs = read(p)
    np.testing.assert_array_equal(mesh.F, [[0, 1, 2], [0, 2, 3], [1, 4, 2], [0, 1, 3]])
    np.testing.assert_array_equal(attrs.uv[:3], [[[0, 0], [0.5, 0], [0.5, 0.5]], [[0, 0], [0.5, 0.5], [0, 0.5]],
                                                 [[0.5, 0], [1, 0], [0.5, 0.5]]])
    assert np.isnan(attrs.uv[3]).all()
    assert np.isnan(attrs.normal[2:]).all() and (attrs.normal[:2] == [0, 0, 1]).all()
    np.testing.assert_array_equal(attrs.material, [0, 0, 1, 1])
    assert [m.name for m in attrs.materials] == ["a", "b"] and attrs.dropped == ()


def test_obj_vertex_colours(tmp_path):
    """``v x y z r g b`` gives per-corner colours (alpha 1), written back the same way."""
    p = tmp_path / "c.obj"
    p.write_text("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    mesh, attrs = read(p)
    np.testing.assert_array_equal(attrs.color[0], [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]])
    write_attributed(tmp_path / "o.obj", mesh.V, mesh.F, attrs)
    assert read(tmp_path / "o.obj")[1].color.tobytes() == attrs.color.tobytes()


@pytest.mark.parametrize("line, reason", [
    ("f 1/1 2/2 3/40\n", "refers to vt 40 but the file has only 3 vt lines"),
    ("f 1/-7 2/2 3/3\n", "vt index -7 refers to no vt line"),
    ("f 1/0 2/2 3/3\n", "vt index 0 refers to no vt line"),
])
def test_obj_bad_vt_index_drops_uvs_only(tmp_path, line, reason):
    """A vt index out of range drops the UVs with a warning naming it; positions, faces and
    normals read as without it."""
    p = tmp_path / "bad.obj"
    good = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n"
    p.write_text(good + line)
    mesh = read_mesh(p)
    with pytest.warns(AttributeWarning, match="uv dropped: .*" + reason.replace("-", r"\-")):
        attrs = read_attributes(p, mesh)
    assert attrs.uv is None and attrs.normal is not None and len(mesh.F) == 2
    assert attrs.dropped[0]["attribute"] == "uv" and reason in attrs.dropped[0]["reason"]


def test_obj_nan_uvs_are_dropped(tmp_path):
    """A vt line with NaN drops the UVs; the geometry is read as usual."""
    p = tmp_path / "nan.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt nan 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    with pytest.warns(AttributeWarning, match="uv dropped: 1 vt lines hold NaN or inf"):
        mesh, attrs = read(p)
    assert attrs.uv is None and len(mesh.F) == 1


def test_missing_mtl_keeps_material_names(tmp_path, rng):
    """A missing .mtl is reported; the materials keep the names usemtl gives them."""
    made = write_textured_obj(tmp_path, rng)
    (tmp_path / "cube.mtl").unlink()
    with pytest.warns(AttributeWarning, match="material library 'cube.mtl' not found"):
        mesh, attrs = read(made["path"])
    assert [m.name for m in attrs.materials] == ["red", "wood"]
    assert attrs.materials[0].params == {} and attrs.uv is not None
    np.testing.assert_array_equal(attrs.material, made["material"])


def test_missing_texture_is_dropped_and_the_rest_kept(tmp_path, rng):
    """A texture named by the .mtl but absent is reported and left out of its material; written
    again, the .mtl names no texture."""
    made = write_textured_obj(tmp_path, rng, texture=False)
    with pytest.warns(AttributeWarning, match="map_Kd of material 'wood': image 'textures/wood.png' not found"):
        mesh, attrs = read(made["path"])
    assert attrs.materials[1].textures == {} and attrs.materials[1].params == {"Kd": "1 1 1"}
    write_attributed(tmp_path / "o.obj", mesh.V, mesh.F, attrs)
    assert "map_Kd" not in (tmp_path / "o.mtl").read_text()


def test_texture_gone_before_writing_glb_is_reported(tmp_path, rng):
    """A texture file deleted between reading and writing a GLB is left out, and said."""
    made = write_textured_obj(tmp_path, rng)
    mesh, attrs = read(made["path"])
    made["texture"].unlink()
    with pytest.warns(AttributeWarning, match="map_Kd of material 'wood': cannot read"):
        dropped = write_attributed(tmp_path / "o.glb", mesh.V, mesh.F, attrs)
    assert dropped[0]["attribute"] == "texture"
    assert read(tmp_path / "o.glb")[1].uv is not None


def test_ply_nan_normals_and_uvs_are_dropped(tmp_path):
    """NaN in PLY vertex normals or texture coordinates drops that attribute alone."""
    p = tmp_path / "nan.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                 "property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                 "property float s\nproperty float t\nproperty uchar red\nproperty uchar green\n"
                 "property uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0 0 0 1 nan 0 255 0 0\n1 0 0 0 0 nan 1 0 0 255 0\n0 1 0 0 0 1 0 1 0 0 255\n3 0 1 2\n")
    with pytest.warns(AttributeWarning) as caught:
        mesh, attrs = read(p)
    messages = " ".join(str(w.message) for w in caught)
    assert "normal dropped: 1 vertex normals hold NaN or inf" in messages
    assert "uv dropped: 1 vertex texture coordinates hold NaN or inf" in messages
    assert attrs.uv is None and attrs.normal is None
    np.testing.assert_array_equal(attrs.color[0, :, :3], np.eye(3))


def test_ply_face_texcoords_per_corner(tmp_path):
    """A face ``texcoord`` list gives per-corner UVs, fanned with the polygon."""
    p = tmp_path / "t.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                 "property list uchar float texcoord\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                 "4 0 1 2 3 8 0 0 0.5 0 0.5 0.5 0 0.5\n3 0 1 3 6 1 1 0.75 1 1 0.75\n")
    mesh, attrs = read(p)
    np.testing.assert_array_equal(attrs.uv, [[[0, 0], [0.5, 0], [0.5, 0.5]], [[0, 0], [0.5, 0.5], [0, 0.5]],
                                             [[1, 1], [0.75, 1], [1, 0.75]]])


def test_bad_geometry_keeps_its_error(tmp_path):
    """Invalid geometry is still refused by read_mesh with its one-line error."""
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nvt 0 0\nf 1/1 2/1 9/1\n")
    with pytest.raises(MeshError, match="face refers to vertex 8 but there are only 2 vertices"):
        read_mesh(p)


def test_attributes_of_another_file_are_refused(tmp_path, rng):
    """Attributes are matched to the mesh corner by corner: a mesh from another file gets none."""
    made = write_color_ply(tmp_path / "a.ply", rng, binary=True)
    other = write_textured_obj(tmp_path, rng)
    with pytest.warns(AttributeWarning, match="do not match the mesh"):
        attrs = read_attributes(made["path"], read_mesh(other["path"]))
    assert attrs.empty and attrs.dropped[0]["attribute"] == "all"


@pytest.mark.shared
def test_cube_no_bottom_keeps_its_33_uvs():
    """cube_no_bottom.obj: 25 positions but 33 vt; read per corner, all 33 distinct UVs survive
    the welding, each corner with the vt its f line names."""
    p = shared_mesh("broken/cube_no_bottom.obj")
    mesh, attrs = read(p)
    assert len(mesh.V) == 25 and len(mesh.F) == 40
    assert len(np.unique(attrs.uv.reshape(-1, 2), axis=0)) == 33
    vt = np.array([ln.split()[1:3] for ln in p.read_text().splitlines() if ln.startswith("vt ")], dtype=float)
    refs = np.array([[int(t.split("/")[1]) - 1 for t in ln.split()[1:]]
                     for ln in p.read_text().splitlines() if ln.startswith("f ")])
    np.testing.assert_array_equal(attrs.uv, vt[refs])


def fan_fill(V, F):
    """Close each hole of (V, F) with a fan to its centroid, wound against its boundary edges:
    the fill faces come after the input's, with face_source -1."""
    he = F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2)
    twins = {tuple(e) for e in he.tolist()}
    boundary = {a: b for a, b in he.tolist() if (b, a) not in twins}
    V_out, fill = [V], []
    n = len(V)
    while boundary:
        start = next(iter(boundary))
        loop = [start]
        while boundary[loop[-1]] != start:
            loop.append(boundary.pop(loop[-1]))
        boundary.pop(loop[-1])
        c = n + len(V_out) - 1
        V_out.append(V[loop].mean(axis=0, keepdims=True))
        fill += [[b, a, c] for a, b in zip(loop, loop[1:] + loop[:1])]
    return np.vstack(V_out), np.vstack([F, fill]), len(fill)


@pytest.mark.shared
def test_cube_no_bottom_transfer_keeps_kept_corners_and_counts_the_fill():
    """cube_no_bottom closed by a fan over its bottom hole: the 40 kept faces' corners keep their
    vt bit for bit; the fill faces either take the bottom loop's chart or are counted as unmapped
    (here unmapped: the loop's corner vertices lie on UV seams), and get the fill's own normal."""
    from meshfix.attributes import transfer_attributes

    p = shared_mesh("broken/cube_no_bottom.obj")
    mesh, attrs = read(p)
    V_out, F_out, k = fan_fill(mesh.V, mesh.F)
    m = len(mesh.F)
    src = np.r_[np.arange(m), np.full(k, -1)]
    bary = np.full((m + k, 3, 3), np.nan)
    bary[:m] = np.eye(3)
    out, report = transfer_attributes(mesh.V, mesh.F, attrs, V_out, F_out, src, bary)
    assert out.uv[:m].tobytes() == attrs.uv.tobytes() and out.normal[:m].tobytes() == attrs.normal.tobytes()
    assert report["kept"] == 40 and report["fill"]["faces"] == k == 8
    assert report["fill"]["uv_mapped"] + report["fill"]["uv_unmapped"] == k
    assert report["fill"]["uv_unmapped"] == k and np.isnan(out.uv[m:]).all()
    P = V_out[F_out[m:]]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(out.normal[m:], np.repeat(n[:, None], 3, axis=1), atol=1e-15)
    assert (V_out[F_out[m:]].mean(axis=1) @ n[0] > 0).all()  # pointing out of the cube


def test_mtl_libraries_on_one_line_and_texture_options(tmp_path):
    """``mtllib a.mtl b.mtl`` reads both libraries; a texture's options are kept and written back
    before its path."""
    (tmp_path / "bump.png").write_bytes(b"")
    (tmp_path / "a.mtl").write_text("newmtl one\nKd 1 0 0\n")
    (tmp_path / "b.mtl").write_text("newmtl two\nmap_Bump -bm 0.5 bump.png\n")
    p = tmp_path / "m.obj"
    p.write_text("mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl one\nf 1 2 3\nusemtl two\nf 1 3 2\n")
    mesh, attrs = read(p)
    assert attrs.materials[0].params == {"Kd": "1 0 0"}
    assert attrs.materials[1].textures == {"map_Bump": str((tmp_path / "bump.png").resolve())}
    assert attrs.materials[1].texture_options == {"map_Bump": "-bm 0.5"}
    assert set(attrs.files) == {str(tmp_path / n) for n in ("a.mtl", "b.mtl", "bump.png")}
    write_attributed(tmp_path / "out.obj", mesh.V, mesh.F, attrs)
    assert "map_Bump -bm 0.5 bump.png" in (tmp_path / "out.mtl").read_text()


@pytest.mark.parametrize("text, carries", [
    ("# plain\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\no part\ng a\nmtllib m.mtl\nf 1 2 3\nf 1 3 4 2\n", False),
    ("v 0 0 0 1\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", False),  # a w coordinate is no colour
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1 2 3\n", True),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n  vn 0 0 1\nf 1 2 3\n", True),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n", True),  # vn references without vn lines: dropped
    ("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n", True),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n", True),
    ("v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n", True),  # not judged by the scan: read by lines
    ("# a/b, vt in a comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", False),
])
def test_obj_scan_agrees_with_the_line_reader(tmp_path, text, carries):
    """The quick scan that skips the line reader says 'no attributes' only where the line reader
    finds none and drops none."""
    from meshfix.attributes.obj import obj_carries_attributes, read_obj_attributes

    p = tmp_path / "m.obj"
    p.write_bytes(text.encode())
    assert obj_carries_attributes(p) is carries
    full, _ = read_obj_attributes(p)
    if not carries:
        assert full.empty and not full.dropped
        attrs = read_attributes(p, read_mesh(p))
        assert attrs.empty and not attrs.dropped
    elif "\r" not in text:
        assert not full.empty or full.dropped
