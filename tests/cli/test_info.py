"""``meshfix info``: table and JSON through the CLI, on generated and shared meshes."""

from __future__ import annotations

import json

import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.diagnostics import diagnose
from meshfix.io import read_mesh, write_mesh
from tests.conftest import shared_files, shared_mesh


@pytest.fixture
def holey_obj(tmp_path, holey_sphere):
    return write_mesh(tmp_path / "holey.obj", holey_sphere)


def test_info_json_equals_library(holey_obj, capsys):
    """--json prints exactly diagnose(read_mesh(path)).to_dict(), and nothing on stderr."""
    assert main(["info", str(holey_obj), "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out) == diagnose(read_mesh(holey_obj)).to_dict()
    assert err == ""


def test_info_table(holey_obj, capsys):
    """The table names each property and shows the counts."""
    assert main(["info", str(holey_obj)]) == 0
    out = capsys.readouterr().out
    d = diagnose(read_mesh(holey_obj))
    assert "boundary loops" in out and "crossing face pairs (exact)" in out
    row = next(line for line in out.splitlines() if "boundary edges" in line)
    assert str(d.boundary_edges) in row


def test_info_no_weld(tmp_path, sphere, capsys):
    """--no-weld keeps an STL a soup: 3 vertices per face, every edge a boundary edge."""
    path = write_mesh(tmp_path / "s.stl", sphere)
    assert main(["info", str(path), "--json", "--no-weld"]) == 0
    d = json.loads(capsys.readouterr().out)
    m = len(sphere[1])
    assert (d["vertices"], d["welded_vertices"], d["boundary_edges"]) == (3 * m, 0, 3 * m)
    assert main(["info", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["welded_vertices"] == 3 * m - len(sphere[0]) and d["watertight"]


def test_info_reports_polygons(tmp_path, capsys):
    """Polygons are fan-triangulated and reported, not an error."""
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert main(["info", str(tmp_path / "q.obj")]) == 0
    out = capsys.readouterr().out
    assert "1 polygons were fan-triangulated" in out
    assert main(["info", str(tmp_path / "q.obj"), "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["faces"] == 2
    assert err.strip() == "meshfix: note: 1 polygons were fan-triangulated"


def test_info_reports_degenerate_faces(tmp_path, capsys):
    """Degenerate faces are counted and kept, not an error."""
    (tmp_path / "d.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\n")
    assert main(["info", str(tmp_path / "d.obj"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["faces"], d["degenerate_faces"]) == (2, 1)


def test_info_max_faces_ok_at_limit(tmp_path, capsys):
    """--max-faces equal to the face count is accepted."""
    path = write_mesh(tmp_path / "c.off", synthetic.cube())
    assert main(["info", str(path), "--max-faces", "12"]) == 0


@pytest.mark.shared
@pytest.mark.parametrize("rel", shared_files("clean") + shared_files("broken"))
def test_info_on_every_shared_mesh(rel, capsys):
    """meshfix info succeeds on every shared file, printing the library's counts (no self-check here)."""
    path = shared_mesh(rel)
    code = main(["info", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = json.loads(out)
    ref = diagnose(read_mesh(path), self_intersections=False).to_dict()
    for key in ("crossing_pairs", "crossing_faces"):
        d.pop(key), ref.pop(key)
    assert d == ref
