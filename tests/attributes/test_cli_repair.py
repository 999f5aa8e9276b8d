"""``meshfix repair`` carries attributes through the repair's face map (``Repair.face_source`` and
``Repair.corner_bary``), and says so when the repair gives none."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix.attributes import read_attributes
from meshfix.cli import main
from meshfix.io import read_mesh
from tests.attributes._files import cube_parts


def position_map(V_in, F_in, V_out, F_out):
    """The face map of a repair that keeps input faces whole: output faces whose corners are an
    input face's corners (bit for bit) map to it with 0/1 coordinates, the others are -1."""
    index = {}
    for f, corners in enumerate(V_in[F_in]):
        index[frozenset(c.tobytes() for c in corners)] = f
    src = np.full(len(F_out), -1)
    bary = np.full((len(F_out), 3, 3), np.nan)
    for g, corners in enumerate(V_out[F_out]):
        f = index.get(frozenset(c.tobytes() for c in corners))
        if f is None:
            continue
        src[g] = f
        own = [c.tobytes() for c in V_in[F_in[f]]]
        bary[g] = np.eye(3)[[own.index(c.tobytes()) for c in corners]]
    return src, bary


@pytest.fixture
def open_textured_cube(tmp_path, rng):
    """The seamed cube of _files without its two bottom triangles, as OBJ with vt, vn, two materials."""
    V, F, uv, normal, material = cube_parts(rng)
    keep = np.arange(2, len(F))
    lines = ["mtllib open.mtl"] + [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    vt = uv[keep].reshape(-1, 2)
    vn = normal[keep].reshape(-1, 3)
    lines += [f"vt {u!r} {v!r}" for u, v in vt.tolist()] + [f"vn {a!r} {b!r} {c!r}" for a, b, c in vn.tolist()]
    for k, f in enumerate(keep):
        lines.append(f"usemtl {'ab'[material[f]]}")
        lines.append("f " + " ".join(f"{F[f, j] + 1}/{3 * k + j + 1}/{3 * k + j + 1}" for j in range(3)))
    (tmp_path / "open.obj").write_text("\n".join(lines) + "\n")
    (tmp_path / "open.mtl").write_text("newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\n")
    return tmp_path / "open.obj"


def test_grid_repair_says_attributes_are_not_carried(open_textured_cube, tmp_path, capsys):
    """A grid method maps no output face to an input face: the output is the geometry alone, a
    warning says why, and the report lists each dropped attribute."""
    out = tmp_path / "fixed.obj"
    code = main(["repair", str(open_textured_cube), "-o", str(out), "--report", str(tmp_path / "r.json"),
                 "-q", "--method", "harnack", "--resolution", "24"])
    assert code == 0
    err = capsys.readouterr().err
    assert "attributes not carried: uv, normal, material" in err
    report = json.loads((tmp_path / "r.json").read_text())["attributes"]
    assert [d["attribute"] for d in report["dropped"]] == ["uv", "normal", "material"]
    assert read_attributes(out, read_mesh(out)).empty


def test_repair_with_face_map_carries_them(open_textured_cube, tmp_path, capsys):
    """With the exact method's face map, the kept faces keep their corners' UVs, normals and
    materials bit for bit, the fill faces take the majority material and normals from the
    geometry, and the report counts them; the .mtl is written beside the output."""
    out = tmp_path / "fixed.obj"
    code = main(["repair", str(open_textured_cube), "-o", str(out), "--report", str(tmp_path / "r.json"),
                 "-q", "--method", "exact"])
    assert code == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "r.json").read_text())["attributes"]
    src_mesh = read_mesh(open_textured_cube)
    src = read_attributes(open_textured_cube, src_mesh)
    mesh = read_mesh(out)
    got = read_attributes(out, mesh)
    face_source, _ = position_map(src_mesh.V, src_mesh.F, mesh.V, mesh.F)
    kept = face_source >= 0
    assert kept.sum() == len(src_mesh.F) == report["kept"] == 10
    assert report["fill"]["faces"] == int((~kept).sum()) > 0
    # corner by corner, matched by position: the kept corners' values are the input's
    for g in np.flatnonzero(kept):
        f = face_source[g]
        order = [[c.tobytes() for c in src_mesh.V[src_mesh.F[f]]].index(c.tobytes()) for c in mesh.V[mesh.F[g]]]
        assert got.uv[g].tobytes() == src.uv[f][order].tobytes()
        assert got.normal[g].tobytes() == src.normal[f][order].tobytes()
        assert got.materials[got.material[g]].name == src.materials[src.material[f]].name
    fill_names = {got.materials[i].name for i in got.material[~kept]}
    assert len(fill_names) == 1
    assert np.isfinite(got.normal[~kept]).all()
    assert report["fill"]["uv_mapped"] + report["fill"]["uv_unmapped"] == report["fill"]["faces"]
    assert (tmp_path / "fixed.mtl").exists() and report["written_beside"] == [str(tmp_path / "fixed.mtl")]


def test_no_attributes_flag_writes_geometry_alone(open_textured_cube, tmp_path, capsys):
    """--no-attributes reads no attributes and says nothing about them."""
    out = tmp_path / "fixed.ply"
    assert main(["repair", str(open_textured_cube), "-o", str(out), "-q", "--no-attributes",
                 "--report", str(tmp_path / "r.json")]) == 0
    assert "attributes" not in capsys.readouterr().err
    assert "attributes" not in json.loads((tmp_path / "r.json").read_text())


def test_an_obj_output_never_overwrites_the_inputs_mtl(open_textured_cube, tmp_path, capsys):
    """An output whose .mtl would be the input's own material library is refused before the work,
    with one error line, and nothing is written."""
    (tmp_path / "lib.obj").write_text(open_textured_cube.read_text())  # its library is open.mtl
    code = main(["repair", str(tmp_path / "lib.obj"), "-o", str(tmp_path / "open.obj"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "refusing to overwrite the input file" in err and "open.mtl" in err
    assert (tmp_path / "open.mtl").read_text() == "newmtl a\nKd 1 0 0\nnewmtl b\nKd 0 0 1\n"
    assert not (tmp_path / "open.obj").read_text().startswith("# written by meshfix")
