"""``meshfix batch`` carries attributes as ``meshfix repair`` does: read with each input, carried by
the repair's face map, written with the output (an OBJ's .mtl beside it, PLY properties), and each
file's record counts what was kept and what was dropped, through the warm and the fresh runners."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import meshfix.cli.batch

from meshfix.attributes import read_attributes
from meshfix.batch import run_batch
from meshfix.batch.job import Job, Settings, repair_file
from meshfix.cli import main
from meshfix.io import read_mesh
from tests.attributes._files import write_color_ply
from tests.attributes.test_cli_repair import open_textured_cube, position_map  # noqa: F401 - a fixture

EXACT = {"method": "exact"}


@pytest.fixture
def open_color_ply(tmp_path, rng):
    """The colour, normal and 'quality' PLY sphere of _files with its last face removed (one hole)."""
    path = tmp_path / "sphere.ply"
    parts = write_color_ply(path, rng, binary=False)
    lines = path.read_text().splitlines()
    m = len(parts["F"])
    lines[lines.index(f"element face {m}")] = f"element face {m - 1}"
    path.write_text("\n".join(lines[:-1]) + "\n")
    return path


def _inputs(tmp_path, obj, ply) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    for p in (obj, obj.with_suffix(".mtl"), ply):
        p.rename(d / p.name)
    return d


def _kept_corners_match(src_path: Path, out_path: Path, names) -> int:
    """Every output face whose corners are an input face's corners (matched by position, bit for bit)
    has that face's attribute values at those corners, bit for bit; returns how many such faces."""
    src_mesh = read_mesh(src_path)
    src = read_attributes(src_path, src_mesh)
    mesh = read_mesh(out_path)
    got = read_attributes(out_path, mesh)
    face_source, bary = position_map(src_mesh.V, src_mesh.F, mesh.V, mesh.F)
    kept = np.flatnonzero(face_source >= 0)
    order = np.argmax(bary[kept], axis=2)
    for name in names:
        if name == "material":
            assert [got.materials[i].name for i in got.material[kept]] == \
                   [src.materials[i].name for i in src.material[face_source[kept]]]
            continue
        a = getattr(got, name, None)
        a_src = getattr(src, name, None)
        if a is None:
            a, a_src = got.corner_properties[name], src.corner_properties[name]
        expected = a_src[face_source[kept][:, None], order]
        assert a[kept].tobytes() == expected.tobytes(), name
    return len(kept)


def _run_in_process(tmp_path, d: Path, fmt: str, **settings) -> dict:
    """The batch's job worker run here on each file of ``d`` (what a child runs), name -> record."""
    out = tmp_path / f"out_{fmt}"
    out.mkdir()
    records = {}
    for i, p in enumerate(sorted(d.glob("*.[op][bl][jy]"))):
        job = Job(i, str(p), str(out / f"{p.stem}.{fmt}"), "-", 0, "-")
        records[p.name] = dict(repair_file(job, Settings(format=fmt, **EXACT, **settings)), output=job.output)
    return records


def test_batch_carries_attributes(tmp_path, open_textured_cube, open_color_ply):  # noqa: F811
    """An OBJ with seamed UVs, normals and two materials and a PLY with colours, normals and float
    properties, batched to OBJ (by a warm child) and to PLY (the job worker in this process): each
    output keeps its kept faces' corners bit for bit, and each record counts kept, filled and
    dropped attributes, as written to the report."""
    d = _inputs(tmp_path, open_textured_cube, open_color_ply)
    res = run_batch([d], tmp_path / "out", format="obj", **EXACT)
    assert res.ok == 2, [r.get("error") for r in res.records]
    lines = {Path(json.loads(x)["input"]).name: json.loads(x) for x in res.report.read_text().splitlines()}
    runs = {"obj": {Path(r["input"]).name: r for r in res.records}, "ply": _run_in_process(tmp_path, d, "ply")}
    assert lines["open.obj"]["attributes"] == runs["obj"]["open.obj"]["attributes"]  # serialized as returned
    assert res.totals()["attributes_carried"] == 2 and res.totals()["attributes_dropped"] == 1

    for fmt, by_name in runs.items():
        cube = by_name["open.obj"]["attributes"]
        assert cube["kept"] == 10 and cube["interpolated"] == 0 and cube["fill"]["faces"] > 0
        assert cube["fill"]["uv_mapped"] + cube["fill"]["uv_unmapped"] == cube["fill"]["faces"]
        assert cube["read_dropped"] == []
        sphere = by_name["sphere.ply"]["attributes"]
        assert sphere["kept"] == 79 and sphere["fill"]["faces"] == 1 and sphere["fill"]["color_unset"] == 0
        out_cube, out_sphere = Path(by_name["open.obj"]["output"]), Path(by_name["sphere.ply"]["output"])
        if fmt == "obj":
            assert cube["carried"] == ["uv", "normal", "material"] and cube["dropped"] == []
            assert cube["written_beside"] == [str(out_cube.with_suffix(".mtl"))]
            assert out_cube.with_suffix(".mtl").is_file()
            assert _kept_corners_match(d / "open.obj", out_cube, ["uv", "normal", "material"]) == 10
            # an OBJ holds RGB vertex colours but no alpha nor extra properties: the record says they
            # were dropped, and why
            dropped = {x["attribute"]: x["reason"] for x in sphere["dropped"]}
            assert set(dropped) == {"color alpha", "quality", "flags"}, sphere["dropped"]
            assert _kept_corners_match(d / "sphere.ply", out_sphere, ["normal"]) == 79
        else:
            assert [x["attribute"] for x in cube["dropped"]] == ["material"]  # .ply has no materials
            assert _kept_corners_match(d / "open.obj", out_cube, ["uv", "normal"]) == 10
            assert {"color", "normal", "quality"} <= set(sphere["carried"]) and sphere["dropped"] == []
            assert sphere["written_beside"] == []
            assert _kept_corners_match(d / "sphere.ply", out_sphere, ["color", "normal", "quality"]) == 79


def test_batch_no_attributes(tmp_path, open_color_ply, monkeypatch):
    """--no-attributes reaches the job's settings, which then write the geometry alone, with no
    "attributes" in the record."""
    seen = {}

    def fake_run_batch(*args, **kw):
        seen.update(kw)
        raise KeyboardInterrupt  # stop there: the CLI says so and exits 130

    monkeypatch.setattr(meshfix.cli.batch, "run_batch", fake_run_batch)
    assert main(["batch", str(open_color_ply), "-o", str(tmp_path / "o"), "--no-attributes", "-q"]) == 130
    assert seen["attributes"] is False
    rec = _run_in_process(tmp_path, tmp_path, "ply", attributes=False)["sphere.ply"]
    assert "attributes" not in rec
    assert read_attributes(rec["output"], read_mesh(rec["output"])).empty
