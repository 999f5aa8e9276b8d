"""Read -> identity transfer -> write -> read keeps every attribute of every corner bit for bit, and
trimesh sees the same visual in the written file as in the original."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from meshfix.attributes import read_attributes, transfer_attributes, write_attributed
from meshfix.cli import main
from meshfix.io import read_mesh
from tests.attributes._files import (write_color_ply, write_textured_glb, write_textured_obj,
                                     write_two_material_glb)


def identity(mesh, attrs):
    """The transfer of a repair that kept every face as it was."""
    m = len(mesh.F)
    return transfer_attributes(mesh.V, mesh.F, attrs, mesh.V, mesh.F, np.arange(m),
                               np.broadcast_to(np.eye(3), (m, 3, 3)))


def round_trip(src, out):
    mesh = read_mesh(src)
    attrs = read_attributes(src, mesh)
    moved, report = identity(mesh, attrs)
    assert report["kept"] == len(mesh.F) and report["interpolated"] == 0
    assert write_attributed(out, mesh.V, mesh.F, moved) == []
    mesh2 = read_mesh(out)
    return mesh, attrs, mesh2, read_attributes(out, mesh2)


def assert_same(a, b):
    """Every array of ``a`` and ``b`` is bit-identical (NaN where NaN)."""
    assert a.names() == b.names()
    for name in ("uv", "normal", "color", "material"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name
    for da, db in ((a.corner_properties, b.corner_properties), (a.face_properties, b.face_properties)):
        assert list(da) == list(db)
        for k in da:
            assert da[k].tobytes() == db[k].tobytes(), k
    assert [m.name for m in a.materials] == [m.name for m in b.materials]
    for ma, mb in zip(a.materials, b.materials):
        assert ma.params == mb.params
        assert ma.textures == mb.textures


def trimesh_view(path, *, anywhere=False):
    """What trimesh shows: per material name, the sorted rows (corner positions, corner UVs or
    colours) of its faces, and the texture pixels (``anywhere``: textures outside the file's folder
    too, which trimesh refuses by default)."""
    resolver = trimesh.resolvers.FilePathResolver(str(path), allow_anywhere=anywhere)
    loaded = trimesh.load(str(path), process=False, force="scene", resolver=resolver)
    out = {}
    for node in loaded.graph.nodes_geometry:
        _, name = loaded.graph[node]
        g = loaded.geometry[name]
        vis = g.visual
        mat = getattr(vis, "material", None)
        key = getattr(mat, "name", None) or "-"
        cols = [np.asarray(g.vertices)[g.faces].reshape(len(g.faces), -1)]
        if getattr(vis, "uv", None) is not None:
            cols.append(np.asarray(vis.uv)[g.faces].reshape(len(g.faces), -1))
        if vis.kind == "vertex":
            cols.append(np.asarray(vis.vertex_colors, dtype=np.float64)[g.faces].reshape(len(g.faces), -1))
        rows = np.concatenate(cols, axis=1)
        image = getattr(mat, "image", None) if mat is not None else None
        if image is None and mat is not None:
            image = getattr(mat, "baseColorTexture", None)
        prev = out.get(key, (np.zeros((0, rows.shape[1])), None))[0]
        out[key] = (np.concatenate([prev, rows]), None if image is None else np.asarray(image.convert("RGB")))
    return {k: (rows[np.lexsort(rows.T[::-1])], img) for k, (rows, img) in out.items()}


def assert_same_view(p, q, *, anywhere=False):
    a, b = trimesh_view(p), trimesh_view(q, anywhere=anywhere)
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k][0], b[k][0])
        assert (a[k][1] is None) == (b[k][1] is None)
        if a[k][1] is not None:
            np.testing.assert_array_equal(a[k][1], b[k][1])


def test_obj_with_seams_normals_and_two_materials(tmp_path, rng):
    """An OBJ with a UV seam on every cube edge, flat normals and two materials (one textured)
    reads as the arrays it encodes and survives the round trip bit for bit; the .mtl written beside
    it names the texture by a relative path."""
    made = write_textured_obj(tmp_path, rng)
    out = tmp_path / "cube_fixed.obj"
    mesh, attrs, _, back = round_trip(made["path"], out)
    np.testing.assert_array_equal(attrs.uv, made["uv"])
    np.testing.assert_array_equal(attrs.normal, made["normal"])
    np.testing.assert_array_equal(attrs.material, made["material"])
    assert len(np.unique(attrs.uv.reshape(-1, 2), axis=0)) == 24 > len(mesh.V) == 8  # seams survive welding
    assert attrs.materials[1].textures["map_Kd"] == str(made["texture"].resolve())
    assert "map_Kd textures/wood.png" in out.with_suffix(".mtl").read_text()
    assert_same(attrs, back)
    assert_same_view(made["path"], out)
    away = tmp_path / "out" / "cube_fixed.obj"  # in another folder: the path goes up
    away.parent.mkdir()
    _, _, _, back = round_trip(made["path"], away)
    assert "map_Kd ../textures/wood.png" in away.with_suffix(".mtl").read_text()
    assert_same(attrs, back)
    assert_same_view(made["path"], away, anywhere=True)


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_ply_with_colours_normals_and_properties(tmp_path, rng, binary):
    """A PLY with 8-bit RGBA colours, float normals, a vertex 'quality' and a face 'flags' reads
    them per corner and per face, and survives the round trip bit for bit, vertex order included."""
    made = write_color_ply(tmp_path / "in.ply", rng, binary=binary)
    out = tmp_path / "out.ply"
    mesh, attrs, mesh2, back = round_trip(made["path"], out)
    F = made["F"]
    np.testing.assert_array_equal(attrs.color, made["color"][F] / 255.0)
    np.testing.assert_array_equal(attrs.normal, made["normal"][F])
    np.testing.assert_array_equal(attrs.corner_properties["quality"], made["quality"][F])
    np.testing.assert_array_equal(attrs.face_properties["flags"], made["flags"])
    assert_same(attrs, back)
    np.testing.assert_array_equal(mesh2.F, mesh.F)
    assert_same_view(made["path"], out)


def test_glb_with_uvs_and_texture(tmp_path, rng):
    """A GLB with float32 UVs, normals and a base colour texture survives the round trip bit for
    bit, and trimesh sees the same UVs and texture pixels; written as OBJ, the embedded texture
    goes beside it as a PNG that the .mtl names."""
    made = write_textured_glb(tmp_path / "in.glb", rng)
    out = tmp_path / "out.glb"
    mesh, attrs, _, back = round_trip(made["path"], out)
    assert attrs.uv.shape == (12, 3, 2) and attrs.normal is not None
    assert list(attrs.materials[0].images) == ["map_Kd"]
    assert_same(attrs, back)
    assert back.materials[0].images["map_Kd"] == attrs.materials[0].images["map_Kd"]
    assert_same_view(made["path"], out)
    obj = tmp_path / "as.obj"
    write_attributed(obj, mesh.V, mesh.F, attrs)
    assert "map_Kd as_0_map_Kd.png" in (tmp_path / "as.mtl").read_text()
    again = read_attributes(obj, read_mesh(obj))
    np.testing.assert_array_equal(again.uv, attrs.uv)
    assert again.materials[0].textures["map_Kd"] == str((tmp_path / "as_0_map_Kd.png").resolve())


def test_glb_keeps_materials_over_material_runs(tmp_path, rng):
    """Faces whose materials alternate are written as one mesh with a primitive per run, in face
    order; read back, the faces come in that order, each with its corners' UVs and its material,
    rounded to float32 as GLB stores them (v flipped)."""
    made = write_textured_obj(tmp_path, rng)
    mesh = read_mesh(made["path"])
    attrs = read_attributes(made["path"], mesh)
    assert len(np.flatnonzero(np.diff(attrs.material))) > 1  # several runs
    out = tmp_path / "runs.glb"
    write_attributed(out, mesh.V, mesh.F, attrs)
    mesh2 = read_mesh(out)
    back = read_attributes(out, mesh2)
    f32 = lambda a: a.astype(np.float32).astype(np.float64)  # noqa: E731
    np.testing.assert_array_equal(mesh2.V[mesh2.F], f32(mesh.V)[mesh.F])
    names = [m.name for m in attrs.materials]
    assert sorted(m.name for m in back.materials) == names
    assert [back.materials[i].name for i in back.material] == [names[i] for i in attrs.material]
    stored = np.stack([f32(attrs.uv[..., 0]), f32(1.0 - f32(1.0 - attrs.uv[..., 1]))], axis=-1)  # v is 1 - v, in float32
    np.testing.assert_array_equal(back.uv, stored)
    assert back.materials[[m.name for m in back.materials].index("wood")].images


@pytest.mark.parametrize("one_mesh", [False, True], ids=["nodes", "primitives"])
def test_glb_with_two_materials_through_repair(tmp_path, rng, one_mesh):
    """A closed GLB cube with UVs, normals, a colour and a texture over four runs of faces (as nodes,
    or as the primitives of one mesh), through ``meshfix repair`` with nothing broken: the output's
    faces come back in the input's order with every corner's position, UV, normal and material
    bit-identical, and trimesh shows the same visual."""
    made = write_two_material_glb(tmp_path / "in.glb", rng, one_mesh=one_mesh)
    mesh = read_mesh(made["path"])
    attrs = read_attributes(made["path"], mesh)
    if one_mesh:  # primitives are read in file order
        np.testing.assert_array_equal(mesh.V[mesh.F], made["V"].astype(np.float32).astype(np.float64)[made["F"]])
        np.testing.assert_array_equal(attrs.material, made["material"])
    out = tmp_path / "out.glb"
    assert main(["repair", str(made["path"]), "-o", str(out), "-q", "--method", "exact",
                 "--report", str(tmp_path / "r.json")]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["attributes"]["kept"] == len(mesh.F)
    mesh2 = read_mesh(out)
    back = read_attributes(out, mesh2)
    assert mesh2.V[mesh2.F].tobytes() == mesh.V[mesh.F].tobytes()
    assert_same(attrs, back)
    assert_same_view(made["path"], out)


def test_formats_without_attributes_say_what_they_drop(tmp_path, rng):
    """Writing attributes to .off gives the geometry alone and lists every attribute as dropped."""
    made = write_textured_obj(tmp_path, rng)
    mesh = read_mesh(made["path"])
    attrs = read_attributes(made["path"], mesh)
    with pytest.warns(UserWarning, match="carry no attributes"):
        dropped = write_attributed(tmp_path / "x.off", mesh.V, mesh.F, attrs)
    assert [d["attribute"] for d in dropped] == ["uv", "normal", "material"]
    assert read_attributes(tmp_path / "x.off", read_mesh(tmp_path / "x.off")).empty


@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_gltf_vertex_colours_round_trip(tmp_path, rng, ext):
    """PLY 8-bit colours written as glTF COLOR_0 (with normals) read back bit for bit, in both
    the binary and the text container, and trimesh sees the same vertex colours."""
    made = write_color_ply(tmp_path / "c.ply", rng, binary=True)
    mesh = read_mesh(made["path"])
    attrs = read_attributes(made["path"], mesh)
    out = tmp_path / f"c.{ext}"
    with pytest.warns(UserWarning, match="keep no extra properties"):
        write_attributed(out, mesh.V, mesh.F, attrs)
    back = read_attributes(out, read_mesh(out))
    assert back.color.tobytes() == attrs.color.tobytes()
    np.testing.assert_array_equal(back.normal, attrs.normal)  # float32 in both files
    g = trimesh.load(str(out), process=False, force="mesh")
    np.testing.assert_array_equal(np.asarray(g.visual.vertex_colors)[g.faces], made["color"][made["F"]])


def test_gltf_node_transform_moves_normals_with_positions(tmp_path):
    """A GLB whose node rotates its mesh: positions (as read_mesh reads them) and normals are
    both rotated, so each normal stays perpendicular to its face."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
    tm = trimesh.Trimesh(V, [[0, 1, 2]], process=False, vertex_normals=np.tile([0.0, 0.0, 1.0], (3, 1)))
    R = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    scene = trimesh.Scene()
    scene.add_geometry(tm, transform=R)
    p = tmp_path / "r.glb"
    p.write_bytes(scene.export(file_type="glb", include_normals=True))
    mesh = read_mesh(p)
    attrs = read_attributes(p, mesh)
    P = mesh.V[mesh.F[0]]
    n = np.cross(P[1] - P[0], P[2] - P[0])
    np.testing.assert_allclose(attrs.normal[0], np.tile(n / np.linalg.norm(n), (3, 1)), atol=1e-7)
    np.testing.assert_allclose(attrs.normal[0, 0], [0, -1, 0], atol=1e-7)


def test_glb_colours_match_what_trimesh_shows(tmp_path, rng):
    """A GLB written from face colours (trimesh's exporter stores them per vertex): each corner
    has the colour trimesh shows for it."""
    from meshfix import synthetic

    V, F = synthetic.cube()
    fc = rng.integers(0, 256, (len(F), 4)).astype(np.uint8)
    tm = trimesh.Trimesh(V, F, process=False, face_colors=fc)
    p = tmp_path / "f.glb"
    p.write_bytes(tm.export(file_type="glb"))
    g = trimesh.load(str(p), process=False, force="mesh")
    mesh = read_mesh(p)
    attrs = read_attributes(p, mesh)
    expect = np.asarray(g.visual.face_colors if g.visual.kind == "face" else g.visual.vertex_colors[g.faces])
    expect = expect.reshape(len(F), -1, 4) / 255.0
    np.testing.assert_array_equal(attrs.color, np.broadcast_to(expect, (len(F), 3, 4)))


def test_an_exporter_failure_keeps_the_geometry(tmp_path, rng, monkeypatch):
    """When writing the attributes fails inside a third-party exporter, the geometry is written
    alone and every attribute is listed as dropped, with the reason."""
    import meshfix.attributes.write as write

    made = write_textured_glb(tmp_path / "in.glb", rng)
    mesh = read_mesh(made["path"])
    attrs = read_attributes(made["path"], mesh)

    def broken(*args, **kwargs):
        raise RuntimeError("exporter broke")

    monkeypatch.setattr(write, "gltf_bytes", broken)
    with pytest.warns(UserWarning, match="exporter broke"):
        dropped = write_attributed(tmp_path / "out.glb", mesh.V, mesh.F, attrs)
    assert {d["attribute"] for d in dropped} == {"uv", "normal", "material"}
    assert len(read_mesh(tmp_path / "out.glb").F) == len(mesh.F)
