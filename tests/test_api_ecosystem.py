"""The public API takes and gives the ecosystem's meshes: (V, F), meshfix.Mesh, trimesh.Trimesh, Repair."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest
import trimesh

import meshfix
from meshfix import synthetic
from meshfix.cli import main
from meshfix.errors import MeshError, MeshfixWarning, UncertifiedWarning
from meshfix.io import FLOAT32_FORMATS, WRITE_FORMATS, read_mesh, write_mesh


@pytest.fixture(scope="module")
def holey():
    return synthetic.with_holes(*synthetic.icosphere(2))


@pytest.fixture(scope="module")
def repaired(holey):
    return meshfix.repair(*holey, resolution=12, method="mc")


def _uncertified(r):
    """The same arrays with a failed certificate: what write_mesh sees of a repair that failed."""
    cert = dict(r.report["certificate"], ok=False, failed=["no_crossings"])
    return dataclasses.replace(r, report=dict(r.report, certificate=cert))


@pytest.mark.parametrize("kind", ["arrays", "pair", "Mesh", "Trimesh"])
def test_repair_accepts_every_mesh_type(holey, repaired, kind):
    """repair(x) gives the same mesh whether x is V and F, a (V, F) pair, a meshfix.Mesh or a
    trimesh.Trimesh of the same arrays (the grid method is deterministic)."""
    V, F = holey
    args = {"arrays": (V, F), "pair": ((V, F),), "Mesh": (meshfix.Mesh(V=V, F=F),),
            "Trimesh": (trimesh.Trimesh(V, F, process=False),)}[kind]
    r = meshfix.repair(*args, resolution=12, method="mc")
    assert r.certified
    assert np.array_equal(r.V, repaired.V) and np.array_equal(r.F, repaired.F)


def test_repair_refuses_ambiguous_arguments(holey):
    """An array without F, or a mesh object with an F of its own, is one MeshError that says so."""
    V, F = holey
    with pytest.raises(MeshError, match="without F"):
        meshfix.repair(V)
    with pytest.raises(MeshError, match="has its own faces"):
        meshfix.repair(meshfix.Mesh(V=V, F=F), F)


def test_repair_unpacks_and_converts(repaired):
    """A Repair unpacks as V, F (the same arrays), and to_trimesh() is the same closed mesh with the
    report in its metadata."""
    V, F = repaired
    assert V is repaired.V and F is repaired.F
    tm = repaired.to_trimesh()
    assert isinstance(tm, trimesh.Trimesh) and tm.is_watertight
    assert np.array_equal(tm.vertices, V) and np.array_equal(tm.faces, F)
    assert tm.metadata["meshfix"]["certificate"]["ok"]


@pytest.mark.parametrize("fmt", WRITE_FORMATS)
@pytest.mark.parametrize("kind", ["pair", "Mesh", "Repair", "Trimesh"])
def test_write_mesh_accepts_every_mesh_type(tmp_path, repaired, fmt, kind):
    """write_mesh writes a (V, F) pair, a Mesh, a Repair and a Trimesh in every writable format, and
    reading the file back gives the same faces (coordinates float32-rounded only in FLOAT32_FORMATS)."""
    V, F = repaired
    mesh = {"pair": (V, F), "Mesh": meshfix.Mesh(V=V, F=F), "Repair": repaired,
            "Trimesh": repaired.to_trimesh()}[kind]
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshfixWarning)  # a certified repair writes without a warning
        out = write_mesh(tmp_path / f"o.{fmt}", mesh)
    m = read_mesh(out)
    assert m.F.shape == F.shape
    expect = V.astype(np.float32).astype(np.float64) if fmt in FLOAT32_FORMATS else V
    X, Y = np.sort(m.V[m.F].reshape(-1, 9), axis=0), np.sort(expect[F].reshape(-1, 9), axis=0)
    assert np.array_equal(X, Y)


def test_write_mesh_refuses_an_uncertified_repair_unless_forced(tmp_path, repaired):
    """A Repair that failed its certificate is not written (one MeshError naming the failed check,
    no file); with force=True it is written, with an UncertifiedWarning."""
    bad = _uncertified(repaired)
    out = tmp_path / "bad.ply"
    with pytest.raises(MeshError, match="failed its certificate \\(no_crossings\\)"):
        write_mesh(out, bad)
    assert not out.exists()
    with pytest.warns(UncertifiedWarning, match="no_crossings"):
        write_mesh(out, bad, force=True)
    assert read_mesh(out).F.shape == repaired.F.shape


def test_acceptance_roundtrip_through_files(tmp_path, holey):
    """The issue's two lines run: write_mesh(out, repair(trimesh.load(stl))) and
    write_mesh(out, repair(read_mesh(p))); both outputs read back closed."""
    src = write_mesh(tmp_path / "x.stl", holey)
    write_mesh(tmp_path / "o.ply", meshfix.repair(trimesh.load(src), resolution=12, method="mc"))
    write_mesh(tmp_path / "p.ply", meshfix.repair(read_mesh(src), resolution=12, method="mc"))
    for name in ("o.ply", "p.ply"):
        assert meshfix.diagnose(read_mesh(tmp_path / name), self_intersections=False).watertight


def test_batch_result_is_public():
    """BatchResult, which run_batch returns, is a public name, the class itself."""
    from meshfix.batch import BatchResult

    assert meshfix.BatchResult is BatchResult


def test_cli_mesh_to_stdout(tmp_path, holey, capsysbinary):
    """-o - --format ply writes the mesh (and only it) to stdout; the summary goes to stderr."""
    src = write_mesh(tmp_path / "h.obj", holey)
    assert main(["repair", str(src), "-o", "-", "--format", "ply", "--method", "mc",
                 "--resolution", "12", "-q"]) == 0
    out, err = capsysbinary.readouterr()
    (tmp_path / "s.ply").write_bytes(out)
    assert read_mesh(tmp_path / "s.ply").F.shape[0] > 0
    assert b"stdout:" in err and b"certificate ok" in err


def test_cli_stdout_needs_a_format(tmp_path, holey, capsys):
    """-o - without --format is one error line naming --format, exit 1, before any work."""
    src = write_mesh(tmp_path / "h.obj", holey)
    assert main(["repair", str(src), "-o", "-", "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs --format" in err[0]


def test_cli_report_to_stdout(tmp_path, holey, capsys):
    """--report - prints the report as JSON on stdout (no file named '-'); the summary goes to stderr."""
    src = write_mesh(tmp_path / "h.obj", holey)
    assert main(["repair", str(src), "-o", str(tmp_path / "o.ply"), "--report", "-", "--method", "mc",
                 "--resolution", "12", "-q"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["certificate"]["ok"]
    assert "certificate ok" in cap.err and not (tmp_path / "-").exists()


def test_cli_force_writes_an_uncertified_mesh(tmp_path, holey, repaired, monkeypatch, capsys):
    """Without --force an uncertified result is not written (exit 3); with --force it is written,
    stderr says so, and the exit code is still 3."""
    import meshfix.pipeline

    # the CLI imports repair from meshfix.pipeline when it runs
    monkeypatch.setattr(meshfix.pipeline, "repair", lambda *a, **k: _uncertified(repaired))
    src = write_mesh(tmp_path / "h.obj", holey)
    out = tmp_path / "o.ply"
    assert main(["repair", str(src), "-o", str(out), "-q"]) == 3 and not out.exists()
    assert "was not written" in capsys.readouterr().err
    assert main(["repair", str(src), "-o", str(out), "-q", "--force"]) == 3 and out.exists()
    assert "written anyway (--force)" in capsys.readouterr().err


@pytest.mark.parametrize("n, word, text", [(0, "hole", "0 holes"), (1, "hole", "1 hole"),
                                           (2, "shell", "2 shells")])
def test_summary_grammar(n, word, text):
    """A count takes the singular for exactly one, the plural otherwise."""
    from meshfix.cli._common import plural

    assert plural(n, word) == text


def test_batch_job_refuses_an_uncertified_output_unless_forced(tmp_path, holey, repaired, monkeypatch):
    """A batch file whose repair fails its certificate fails as 'certificate' and writes nothing, as
    write_mesh refuses; with force it is written (the record says certified False)."""
    import meshfix.pipeline
    from meshfix.batch.jobs import Job, JobError, Settings, repair_file

    monkeypatch.setattr(meshfix.pipeline, "repair", lambda *a, **k: _uncertified(repaired))
    src = write_mesh(tmp_path / "h.obj", holey)
    job = Job(index=0, input=str(src), output=str(tmp_path / "o.ply"), input_sha256="-", input_bytes=0,
              settings_sha256="-")
    with pytest.raises(JobError, match="certificate failed: no_crossings") as exc:
        repair_file(job, Settings())
    assert exc.value.kind == "certificate" and not (tmp_path / "o.ply").exists()
    rec = repair_file(job, Settings(force=True))
    assert rec["certified"] is False and read_mesh(tmp_path / "o.ply").F.shape == repaired.F.shape


def test_scene_and_diagnose(tmp_path, holey):
    """A trimesh.Scene (what trimesh.load gives for a GLB) repairs as its meshes placed by their
    transforms, and diagnose takes a Trimesh as it takes the arrays."""
    V, F = holey
    tm = trimesh.Trimesh(V, F, process=False)
    scene = trimesh.Scene()
    scene.add_geometry(tm, transform=trimesh.transformations.translation_matrix([5.0, 0, 0]))
    r = meshfix.repair(scene, resolution=12, method="mc")
    assert r.certified and np.allclose(r.V.mean(axis=0), [5.0, 0, 0], atol=0.1)
    assert meshfix.diagnose(tm, self_intersections=False) == meshfix.diagnose(V, F, self_intersections=False)
