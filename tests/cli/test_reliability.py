"""Issue 9's defects, each as the user saw it: one line, the right exit code, nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import write_mesh


@pytest.fixture
def holey_obj(tmp_path, holey_sphere):
    p = tmp_path / "holey.obj"
    write_mesh(p, holey_sphere)
    return p


@pytest.fixture
def no_work(monkeypatch):
    """Make the repair itself fail loudly: a check that must come first never reaches it."""
    import meshfix.pipeline  # the CLI imports repair from it when it runs

    def refuse(*a, **k):
        raise AssertionError("the repair ran before the output was checked")

    monkeypatch.setattr(meshfix.pipeline, "repair", refuse)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshfix: error: "), err
    assert "Traceback" not in err and ".tmp" not in err
    return lines[0]


@pytest.mark.parametrize("target", ["dir", "/proc/x.ply", "report"])
def test_unwritable_outputs_fail_before_the_work(tmp_path, holey_obj, capsys, no_work, target):
    """-o naming a folder, -o in /proc and --report in a missing folder: one line, exit 1, no
    repair run (no_work), no file left behind."""
    out = tmp_path / "o.ply"
    argv = ["repair", str(holey_obj), "-o", str(out), "-q"]
    if target == "dir":
        (tmp_path / "d.ply").mkdir()
        argv[3] = str(tmp_path / "d.ply")
    elif target == "/proc/x.ply":
        argv[3] = "/proc/x.ply"
    else:
        argv += ["--report", str(tmp_path / "nodir" / "r.json")]
    assert main(argv) == 1
    line = _one_error_line(capsys)
    assert "folder" in line or "cannot write" in line
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["holey.obj"] + (["d.ply"] if target == "dir" else []))


def test_resolution_out_of_range_is_refused_at_once(holey_obj, tmp_path, capsys, no_work):
    """--resolution 100000 used to hang in face_cells: now one line naming the flag and the range."""
    assert main(["repair", str(holey_obj), "-o", str(tmp_path / "o.ply"), "--resolution", "100000",
                 "--method", "harnack", "-q"]) == 1
    line = _one_error_line(capsys)
    assert "--resolution must be an integer from 4 to" in line


def test_sparse_budget_refuses_before_extracting(holey_obj, tmp_path, capsys):
    """A resolution under the cap whose sparse extraction would not fit in memory is refused with
    its estimate and a resolution that fits."""
    import meshfix.extract.budget as budget

    code = main(["repair", str(holey_obj), "-o", str(tmp_path / "o.ply"), "--resolution", "8000",
                 "--method", "harnack", "-q"])
    line = _one_error_line(capsys)
    assert code == 1 and "GiB" in line and "use a resolution of at most about" in line
    assert budget.SPARSE_MAX_BYTES <= 8 * 2**30


@pytest.mark.parametrize("method", ["harnack", "auto"])
@pytest.mark.parametrize("scale, offset, fragment", [
    (1e-300, 0.0, "outside"),                  # areas and volumes would underflow
    (1.0, 1e15, "too small for its distance"),  # float64 steps are 0.125 there
])
def test_extreme_placements_are_one_line(tmp_path, capsys, scale, offset, fragment, method):
    """A valid tetrahedron at 1e-300 scale (IndexError before, and a casting error in the exact
    labels) or 1e15 from the origin (ManifoldError before): with the grid method one line, exit 1,
    no output; auto refuses the 1e-300 one the same way, and keeps the far tetrahedron exactly."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]) * scale + offset
    F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    src = tmp_path / "tet.obj"
    write_mesh(src, (V, F))
    out = tmp_path / "o.ply"
    code = main(["repair", str(src), "-o", str(out), "--method", method, "-q"])
    if method == "auto" and offset:  # the exact method needs no grid: the input is the answer
        from meshfix.io import read_mesh

        assert code == 0 and np.array_equal(np.sort(read_mesh(out).V, axis=0), np.sort(V, axis=0))
        return
    assert code == 1
    assert fragment in _one_error_line(capsys)
    assert not out.exists()


def test_messages_name_flags_not_parameters(holey_obj, tmp_path, capsys):
    """Out-of-range values are reported under the flag the user typed."""
    assert main(["repair", str(holey_obj), "-o", str(tmp_path / "o.ply"), "--target-faces", "2", "-q"]) == 1
    line = _one_error_line(capsys)
    assert "--target-faces must be" in line and "target_faces" not in line
    assert main(["info", str(holey_obj), "--max-faces", "0"]) == 1
    line = _one_error_line(capsys)
    assert "--max-faces must be" in line and "max_faces" not in line


def test_usage_errors_share_the_error_form(capsys):
    """An argparse error reads like every other error ("meshfix: error: ...") and exits 2."""
    with pytest.raises(SystemExit) as exc:
        main(["repair", "x.obj"])  # no -o
    assert exc.value.code == 2
    assert "the following arguments are required: -o/--output" in _one_error_line(capsys)


def test_float32_format_that_breaks_the_mesh_is_refused(tmp_path, capsys):
    """A certified repair far from the origin is refused as STL (float32) with one line, and
    written as PLY (float64), which reads back certified."""
    from meshfix.extract.certify import certify
    from meshfix.io import read_mesh

    V, F = synthetic.with_holes(*synthetic.torus(n_major=24, n_minor=12))
    src = tmp_path / "far.obj"
    write_mesh(src, (V * 10 + [5e5, 4e6, 100], F))
    stl, ply = tmp_path / "r.stl", tmp_path / "r.ply"
    assert main(["repair", str(src), "-o", str(stl), "--resolution", "64", "--method", "harnack", "-q"]) == 1
    assert "float32" in _one_error_line(capsys) and not stl.exists()
    assert main(["repair", str(src), "-o", str(ply), "--resolution", "64", "--method", "harnack", "-q"]) == 0
    m = read_mesh(ply)
    assert certify(m.V, m.F)["ok"]


def test_manifold3d_exception_fails_its_check(monkeypatch):
    """A dependency that raises inside a check fails that check, with its message, instead of
    escaping (manifold3d 4.x raises ManifoldError where 3.x returned a status)."""
    import manifold3d

    from meshfix.extract.certify import certify

    def raising(*a, **k):
        raise RuntimeError("Not manifold")

    monkeypatch.setattr(manifold3d, "Manifold", raising)
    cert = certify(*synthetic.icosphere(2))
    assert cert["failed"] == ["manifold3d"]
    assert cert["checks"]["manifold3d"]["status"] == "RuntimeError: Not manifold"


def test_compare_with_nothing_to_compare_is_one_line(tmp_path, capsys):
    """A zero-area triangle bounds no solid and is no sheet to thicken (a lone triangle of positive
    area is one now, issue 20), so every repair is empty: one line, exit 1, and no output folder
    left behind (it used to raise from sample_surface, then from the scanline labels)."""
    src = tmp_path / "tri.obj"
    write_mesh(src, (np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.array([[0, 1, 2]])))
    out = tmp_path / "cmp"
    code = main(["compare", str(src), "-o", str(out), "--resolutions", "16", "--methods", "harnack,mc", "-q"])
    assert code == 1 and "no method produced a mesh" in _one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("method", ["auto", "exact"])
def test_repair_of_only_zero_area_faces_is_one_line(tmp_path, capsys, method):
    """Only zero-area faces: the degenerate-face cleanup leaves nothing, and the repair says the
    input bounds no solid in one line, writes nothing and exits nonzero (it used to reach the
    crossing test with no faces and report "F is empty")."""
    src = tmp_path / "tri.obj"
    write_mesh(src, (np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.array([[0, 1, 2]])))
    out = tmp_path / "out.ply"
    code = main(["repair", str(src), "-o", str(out), "-q", "--method", method])
    assert code != 0 and "bounds no solid" in _one_error_line(capsys)
    assert not out.exists()


# the first-run note: tests/cli/test_first_run.py
