"""``meshfix winding``: end to end, and every bad points/output argument as one line."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.cli import main
from meshfix.io import read_mesh, write_mesh
from meshfix.winding import winding_number


@pytest.fixture
def sphere_obj(tmp_path, sphere):
    return write_mesh(tmp_path / "sphere.obj", sphere)


@pytest.fixture
def queries(rng):
    return rng.uniform(-1.5, 1.5, (200, 3))


@pytest.mark.parametrize("method", ["fast", "exact"])
@pytest.mark.parametrize("fmt", ["npy", "csv", "txt"])
def test_winding_end_to_end(tmp_path, sphere_obj, queries, method, fmt, capsys):
    """The saved W equals winding_number on the same mesh, and is 1 inside / 0 outside the sphere."""
    qpath = tmp_path / f"q.{fmt}"
    if fmt == "npy":
        np.save(qpath, queries)
    else:
        header = "x,y,z" if fmt == "csv" else "# x y z"
        np.savetxt(qpath, queries, delimiter="," if fmt == "csv" else " ", header=header, comments="", fmt="%.17g")
    out = tmp_path / "w.npy"
    code = main(["winding", str(sphere_obj), "--points", str(qpath), "-o", str(out), "--accuracy", method])
    stdout, stderr = capsys.readouterr()
    assert code == 0, stderr
    W = np.load(out)
    mesh = read_mesh(sphere_obj)
    # libigl sums in parallel, so repeated calls agree to rounding only
    np.testing.assert_allclose(W, winding_number(mesh.V, mesh.F, queries, method=method), atol=1e-12)
    r = np.linalg.norm(queries, axis=1)
    clear = np.abs(r - 1) > 0.1  # the icosphere's facets sit within 0.02 of the unit sphere
    np.testing.assert_allclose(W[clear], (r[clear] < 1).astype(float), atol=1e-2)
    assert f"{len(queries)} winding numbers ({method})" in stdout
    assert not list(tmp_path.glob(".w.npy.*"))


def test_winding_no_weld_soup_same(tmp_path, sphere, queries, capsys):
    """An STL read as a soup (--no-weld) gives the same w as welded (with the old flag name --method,
    still accepted for --accuracy)."""
    stl = write_mesh(tmp_path / "s.stl", sphere)
    np.save(tmp_path / "q.npy", queries)
    args = ["winding", str(stl), "--points", str(tmp_path / "q.npy"), "--method", "exact"]
    assert main([*args, "-o", str(tmp_path / "a.npy")]) == 0
    assert main([*args, "-o", str(tmp_path / "b.npy"), "--no-weld"]) == 0
    np.testing.assert_allclose(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"), atol=1e-12)


def _npy(arr):
    def build(d):
        np.save(d / "q.npy", arr)
        return d / "q.npy"

    return build


def _text(name, text):
    def build(d):
        (d / name).write_text(text)
        return d / name

    return build


POINT_CASES = [
    ("missing", lambda d: d / "none.npy", "no such file"),
    ("directory", lambda d: (d / "qdir.npy").mkdir() or d / "qdir.npy", "is a directory"),
    ("unknown-ext", _text("q.xyz", "0 0 0\n"), "unknown points format"),
    ("two-columns", _npy(np.zeros((5, 2))), "shape (k, 3), got (5, 2)"),
    ("nan", _npy(np.array([[0, 0, 0], [np.nan, 0, 0]])), "NaN or inf"),
    ("empty-npy", _npy(np.zeros((0, 3))), "no points"),
    ("corrupt-npy", _text("q.npy", "not numpy"), "corrupt npy"),
    ("ragged-csv", _text("q.csv", "0,0,0\n1,2\n"), "corrupt csv"),
    ("words-txt", _text("q.txt", "x y z\na b c\n"), "corrupt txt"),
    ("empty-txt", _text("q.txt", ""), "no points"),
    ("object-npy", lambda d: np.save(d / "q.npy", np.array([{}], dtype=object), allow_pickle=True) or d / "q.npy", "corrupt npy"),
]  # fmt: skip


@pytest.mark.parametrize("case, build, fragment", POINT_CASES, ids=[c[0] for c in POINT_CASES])
def test_bad_points(tmp_path, sphere_obj, case, build, fragment, capsys):
    """A bad points file fails with one line naming the problem and writes nothing."""
    q = build(tmp_path)
    out = tmp_path / "w.npy"
    code = main(["winding", str(sphere_obj), "--points", str(q), "-o", str(out)])
    _, err = capsys.readouterr()
    assert code == 1
    assert len(err.splitlines()) == 1 and err.startswith("meshfix: error: ")
    assert fragment in err, err
    assert "Traceback" not in err
    assert not out.exists()


def test_bad_outputs(tmp_path, sphere_obj, capsys):
    """Output not .npy, in a missing folder, or over the points file: one line each, nothing written."""
    q = tmp_path / "q.npy"
    np.save(q, np.zeros((3, 3)))
    before = q.read_bytes()
    for out, fragment in [
        (tmp_path / "w.txt", "must be a .npy file"),
        (tmp_path / "missing" / "w.npy", "output folder does not exist"),
        (q, "refusing to overwrite the input file"),
    ]:
        code = main(["winding", str(sphere_obj), "--points", str(q), "-o", str(out)])
        _, err = capsys.readouterr()
        assert code == 1 and len(err.splitlines()) == 1 and fragment in err, err
    assert q.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.npy", "sphere.obj"]


@pytest.mark.parametrize("flag", ["--accuracy", "--method"])
def test_bad_method_is_an_argparse_error(tmp_path, sphere_obj, capsys, flag):
    """An unknown --accuracy (or its old name --method) exits 2 with one line."""
    with pytest.raises(SystemExit) as exc:
        main(["winding", str(sphere_obj), "--points", "q.npy", "-o", "w.npy", flag, "slow"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
