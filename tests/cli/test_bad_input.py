"""Every bad input of issue 2 §3, through the CLI: nonzero exit, one stderr line, no traceback, no output."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh

from meshfix import synthetic
from meshfix.cli import main

OBJ_TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"


def _write(name, data):
    def build(d: Path) -> Path:
        p = d / name
        p.write_bytes(data if isinstance(data, bytes) else data.encode())
        return p

    return build


def _missing(d):
    return d / "nope.obj"


def _directory(d):
    (d / "dir.obj").mkdir()
    return d / "dir.obj"


def _fifo(d):
    os.mkfifo(d / "pipe.obj")
    return d / "pipe.obj"


def _unreadable(d):
    p = d / "locked.obj"
    p.write_text(OBJ_TRI + "f 1 2 3\n")
    p.chmod(0)
    return p


def _stl_bytes(V, F):
    return trimesh.Trimesh(V, F, process=False).export(file_type="stl")


def _nan_stl():
    V, F = synthetic.cube()
    V = V.copy()
    V[3, 1] = np.nan
    return _stl_bytes(V, F)


def _truncated_ply():
    return trimesh.Trimesh(*synthetic.cube(), process=False).export(file_type="ply")[:300]


def _truncated_ascii_stl():
    text = trimesh.Trimesh(*synthetic.cube(), process=False).export(file_type="stl_ascii")
    return text[: text.index("endfacet") + len("endfacet")]


def _out_of_range_ply():
    return (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"
    )


# (case id, builder(dir) -> path, fragment of the one-line message, extra CLI args)
CASES = [
    ("missing", _missing, "no such file", []),
    ("directory", _directory, "is a directory", []),
    ("fifo", _fifo, "not a regular file", []),
    ("unreadable", _unreadable, "permission denied", []),
    ("unknown-extension", _write("m.dae", "<xml/>"), "unknown mesh format '.dae'", []),
    ("no-extension", _write("mesh", OBJ_TRI), "unknown mesh format (no extension)", []),
    ("empty-file", _write("e.obj", b""), "empty file", []),
    ("empty-obj", _write("c.obj", "# only a comment\n"), "empty mesh (no vertices)", []),
    ("no-faces", _write("v.obj", OBJ_TRI), "empty mesh (no faces)", []),
    ("empty-stl", _write("z.stl", b"\0" * 84), "empty mesh", []),
    ("corrupt-ply", _write("g.ply", b"\x01\x02" * 500), "corrupt", []),
    ("truncated-ply", _write("t.ply", _truncated_ply()), "corrupt", []),
    ("corrupt-stl", _write("g.stl", b"\x01\x02" * 500), "corrupt STL", []),
    ("truncated-ascii-stl", _write("t.stl", _truncated_ascii_stl()), "truncated ASCII STL", []),
    ("corrupt-glb", _write("g.glb", b"\x01\x02" * 500), "corrupt", []),
    ("binary-obj", _write("b.obj", b"v 0 0 0\n\x00\x01\x02garbage"), "corrupt OBJ", []),
    ("bad-float-obj", _write("f.obj", "v 0 zero 0\n"), "bad vertex coordinates", []),
    ("truncated-off", _write("t.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n"), "truncated OFF", []),
    ("two-corner-face", _write("two.obj", OBJ_TRI + "f 1 2\n"), "only 2 corners", []),
    ("nan-obj", _write("n.obj", OBJ_TRI + "v nan 0 0\nf 1 2 4\n"), "NaN or inf", []),
    ("inf-off", _write("i.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n"), "NaN or inf", []),
    ("nan-stl", _write("n.stl", _nan_stl()), "NaN or inf", []),
    ("negative-off", _write("neg.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"), "negative vertex index", []),
    ("negative-obj", _write("neg.obj", OBJ_TRI + "f -1 -2 -9\n"), "before the first vertex", []),
    ("zero-index-obj", _write("z.obj", OBJ_TRI + "f 0 1 2\n"), "index 0", []),
    ("out-of-range-obj", _write("r.obj", OBJ_TRI + "f 1 2 99\n"), "only 3 vertices", []),
    ("out-of-range-ply", _write("r.ply", _out_of_range_ply()), "only 3 vertices", []),
    ("max-faces", _write("s.stl", _stl_bytes(*synthetic.icosphere(1))), "limit of 10", ["--max-faces", "10"]),
]  # fmt: skip


@contextlib.contextmanager
def _as_nobody_if_root():
    """Root reads any file regardless of its mode, so drop to 'nobody' for the permission case."""
    if os.geteuid() != 0:
        yield
        return
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)


@pytest.fixture
def world_dir():
    """A scratch folder that an unprivileged user can enter (pytest's tmp_path is private to root)."""
    d = Path(tempfile.mkdtemp(prefix="meshfix-bad-", dir="/tmp"))
    d.chmod(0o777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _check_one_line_failure(code, capsys, fragment, out_path=None):
    out, err = capsys.readouterr()
    assert code != 0
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("meshfix: error: ")
    assert fragment.lower() in lines[0].lower(), lines[0]
    assert "Traceback" not in err
    if out_path is not None:
        assert not out_path.exists()
        assert not list(out_path.parent.glob(f".{out_path.name}.*"))  # no leftover temp file


@pytest.mark.parametrize("case, build, fragment, extra", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("command", ["info", "winding"])
def test_bad_input(command, case, build, fragment, extra, world_dir, capsys):
    """Each bad input fails with exit 1, exactly one 'meshfix: error:' line naming it, and no output file."""
    path = build(world_dir)
    points = world_dir / "q.npy"
    np.save(points, np.zeros((4, 3)))
    out = world_dir / "w.npy"
    argv = [command, str(path), *extra]
    if command == "winding":
        argv += ["--points", str(points), "-o", str(out)]
    guard = _as_nobody_if_root() if case == "unreadable" else contextlib.nullcontext()
    with guard:
        code = main(argv)
    assert code == 1
    _check_one_line_failure(code, capsys, fragment, out)


def test_unreadable_case_really_cannot_be_read(world_dir):
    """The permission case is real: under the same guard, opening the file fails."""
    path = _unreadable(world_dir)
    with _as_nobody_if_root(), pytest.raises(PermissionError):
        path.open("rb")


def test_polygons_and_degenerate_faces_are_not_errors(tmp_path, capsys):
    """Polygons and degenerate faces are reported by info and accepted by winding."""
    p = tmp_path / "poly.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 1 2\n")
    assert main(["info", str(p), "--json"]) == 0
    capsys.readouterr()
    np.save(tmp_path / "q.npy", np.zeros((2, 3)))
    assert main(["winding", str(p), "--points", str(tmp_path / "q.npy"), "-o", str(tmp_path / "w.npy")]) == 0
    assert np.load(tmp_path / "w.npy").shape == (2,)
