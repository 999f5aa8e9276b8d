"""``meshfix repair``: certified output or a clear failure, never a half-written file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import read_mesh, write_mesh


@pytest.fixture
def holey_obj(tmp_path, holey_sphere):
    p = tmp_path / "holey.obj"
    write_mesh(p, holey_sphere)
    return p


def test_repair_writes_certified_mesh(tmp_path, holey_obj, capsys):
    """The written mesh is closed, the summary is one line and the report records the certificate."""
    out, rep = tmp_path / "fixed.ply", tmp_path / "report.json"
    code = main(["repair", str(holey_obj), "-o", str(out), "--resolution", "24", "--report", str(rep), "-q"])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "2 holes filled" in lines[0] and "certificate ok" in lines[0]
    report = json.loads(rep.read_text())
    assert report["certificate"]["ok"] and report["output_path"] == str(out)
    m = read_mesh(out)
    assert len(m.F) == report["output"]["faces"]
    from meshfix.extract.certify import certify

    assert certify(m.V, m.F)["ok"]


@pytest.mark.parametrize("method", ["harnack", "mc"])
def test_methods_and_decimation(tmp_path, holey_obj, method):
    """Both methods run from the CLI; --target-faces shrinks the mesh and keeps it certified."""
    out = tmp_path / f"{method}.obj"
    assert main(["repair", str(holey_obj), "-o", str(out), "--resolution", "24", "--method", method,
                 "--target-faces", "500", "-q"]) == 0
    assert len(read_mesh(out).F) <= 550


@pytest.mark.parametrize("method, stages", [
    (None, ("orient", "arrangement", "labels", "fill", "certify")),  # the default, auto: exact here
    ("harnack", ("orient", "labels", "crossings", "certify")),
])
def test_progress_bars_on_stderr(tmp_path, holey_obj, capsys, method, stages):
    """Without -q each stage of the method that ran shows a progress bar on stderr."""
    argv = ["repair", str(holey_obj), "-o", str(tmp_path / "o.obj"), "--resolution", "16"]
    assert main(argv + (["--method", method] if method else [])) == 0
    err = capsys.readouterr().err
    for stage in stages:
        assert stage in err


def test_failed_certificate_writes_nothing(tmp_path, holey_obj, capsys, monkeypatch):
    """When a check fails the exit code is 3, stderr names the check, no mesh is written, and the
    --report is written anyway, naming the failed checks and no output path."""
    from meshfix import pipeline as repair_mod

    real = repair_mod.repair

    def broken(*a, **k):
        r = real(*a, **k)
        F = r.F[1:]  # drop a face: the edges no longer pair up
        from meshfix.extract.certify import certify

        return repair_mod.Repair(V=r.V, F=F, report=dict(r.report, certificate=certify(r.V, F)))

    monkeypatch.setattr(repair_mod, "repair", broken)  # the CLI imports it from there when it runs
    out, rep = tmp_path / "o.obj", tmp_path / "r.json"
    code = main(["repair", str(holey_obj), "-o", str(out), "--resolution", "16", "--report", str(rep), "-q"])
    err = capsys.readouterr().err
    assert code == 3 and "edges_two_faces_opposite" in err and "manifold3d" in err
    assert not out.exists()
    report = json.loads(rep.read_text())
    assert report["certificate"]["ok"] is False and report["output_path"] is None
    assert "edges_two_faces_opposite" in report["certificate"]["failed"]


@pytest.mark.parametrize("argv, message", [
    (["missing.obj", "-o", "x.obj"], "no such file"),
    (["IN", "-o", "out.xyz"], "cannot write format"),
    (["IN", "-o", "nodir/out.obj"], "output folder does not exist"),
    (["IN", "-o", "IN"], "refusing to overwrite the input"),
    (["IN", "-o", "out.obj", "--resolution", "2"], "resolution"),
])
def test_bad_usage_one_line(tmp_path, holey_obj, capsys, monkeypatch, argv, message):
    """Each expected error is one stderr line, exit code 1, and no output file."""
    monkeypatch.chdir(tmp_path)
    argv = [str(holey_obj) if a == "IN" else a for a in argv]
    assert main(["repair", *argv, "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "out.obj").exists() and not (tmp_path / "x.obj").exists()


def test_soup_stl_repairs(tmp_path, capsys):
    """An STL triangle soup (welded on read) of two overlapping spheres repairs to one shell."""
    src = tmp_path / "two.stl"
    write_mesh(src, synthetic.overlapping_spheres(subdivisions=2))
    out = tmp_path / "one.obj"
    assert main(["repair", str(src), "-o", str(out), "--resolution", "24", "-q"]) == 0
    assert "-> 1 shell (" in capsys.readouterr().out
    V = read_mesh(out).V
    assert np.isclose(V[:, 0].max(), 1.8, atol=0.05) and np.isclose(V[:, 0].min(), -1.0, atol=0.05)


def test_a_check_not_run_is_named_with_its_reason(monkeypatch):
    """The error line for an uncertified mesh names a check that did not run with why it did not,
    so 'not run' never reads as 'passed' nor as 'found a defect'."""
    import functools

    import meshfix.extract.intersections as ix
    from meshfix import synthetic
    from meshfix.cli.repair import failed_checks
    from meshfix.extract.certify import certify

    monkeypatch.setattr(ix, "crossing_check", functools.partial(ix.crossing_check, max_faces=10))
    V, F = synthetic.icosphere(1)
    assert failed_checks(certify(V, F)) == "no_crossings (not run: 80 faces > 10)"
    assert failed_checks(certify(V, F[1:])).startswith("edges_two_faces_opposite, manifold3d")


def test_sheets_left_out_unasked_say_why():
    """The summary names why thin sheets were left out when the user did not ask for it (the shells'
    union over the budget, or not certifying), and gives no reason where ``--sheets drop`` asked."""
    from meshfix.cli.repair import _sheets

    found = {"patches": 2, "faces": 40}
    why = "not thickened: the shell union of 40 sheet faces would take 30 s, 5 s left"
    assert _sheets({"found": found, "action": "dropped", "reason": why}) == f"2 thin sheets dropped (40 faces: {why}), "
    assert _sheets({"found": found, "action": "dropped"}) == "2 thin sheets dropped (40 faces), "
    assert _sheets({"found": found, "action": "thickened", "thickness": 0.005}) == \
        "2 thin sheets thickened (40 faces, T = 0.005), "
