"""``meshfix info`` lists what a file carries besides its geometry."""

from __future__ import annotations

import json

from meshfix.cli import main
from meshfix.io import write_mesh
from tests.attributes._files import write_color_ply, write_textured_obj


def test_info_lists_uvs_normals_materials_and_textures(tmp_path, rng, capsys):
    """The table names the UVs, normals and each material with its faces and texture."""
    made = write_textured_obj(tmp_path, rng)
    assert main(["info", str(made["path"])]) == 0
    out = capsys.readouterr().out
    assert "texture coordinates" in out and "12 faces, 24 distinct values" in out
    assert "12 faces, 6 distinct values" in out
    assert "material wood" in out and "map_Kd wood.png" in out and "material red" in out


def test_info_json_gives_attributes_and_warns_on_stderr(tmp_path, rng, capsys):
    """--json --attributes carries the summary under "attributes"; a missing texture is one warning line on
    stderr and a "dropped" entry, and the exit code stays 0."""
    made = write_textured_obj(tmp_path, rng, texture=False)
    assert main(["info", str(made["path"]), "--json", "--attributes"]) == 0
    out, err = capsys.readouterr()
    a = json.loads(out)["attributes"]
    assert a["uv"] == {"faces": 12, "distinct": 24}
    assert [m["name"] for m in a["materials"]] == ["red", "wood"]
    assert a["dropped"][0]["attribute"] == "texture"
    assert err.startswith("meshfix: warning: ") and "textures/wood.png' not found" in err
    assert len(err.strip().splitlines()) == 1


def test_info_ply_properties(tmp_path, rng, capsys):
    """PLY colours, normals and the other vertex and face properties are listed."""
    made = write_color_ply(tmp_path / "c.ply", rng, binary=True)
    assert main(["info", str(made["path"]), "--json", "--attributes"]) == 0
    a = json.loads(capsys.readouterr().out)["attributes"]
    assert a["color"]["faces"] == a["normal"]["faces"] == 80
    assert a["corner_properties"] == ["quality"] and a["face_properties"] == ["flags"]


def test_info_json_without_the_flag_is_the_diagnostics_alone(tmp_path, rng, sphere, capsys):
    """--json alone prints the diagnostics as before, even for a file with attributes; a file with
    geometry only lists nothing under --attributes, and its table has no attribute table."""
    made = write_textured_obj(tmp_path, rng)
    assert main(["info", str(made["path"]), "--json"]) == 0
    assert "attributes" not in json.loads(capsys.readouterr().out)
    p = write_mesh(tmp_path / "s.obj", sphere)
    assert main(["info", str(p), "--json", "--attributes"]) == 0
    assert json.loads(capsys.readouterr().out)["attributes"] == {"dropped": []}
    assert main(["info", str(p)]) == 0
    assert "attributes (per corner)" not in capsys.readouterr().out
