"""Selective repair (issue 22): hole limits, ``fill_holes``, ``keep``, and the open certificate."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from meshfix import repair, synthetic
from meshfix.cli import main
from meshfix.errors import MeshError, OptionError
from meshfix.extract.exact.holes import hole_loops
from meshfix.io import read_mesh, write_mesh
from meshfix.selection import check_selection, find_holes, list_holes
from meshfix.winding.orient import orient
from tests.conftest import shared_mesh


def terrain(n=40, size=10.0, holes=((3.0, 3.5, 0.45), (6.5, 6.0, 0.4))):
    """A height field on a square: an outer border and one small round hole per (x, y, r) in ``holes``."""
    x = np.linspace(0, size, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    Z = 0.3 * np.sin(X * 0.7) * np.cos(Y * 0.5)
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    C = V[F].mean(axis=1)
    drop = np.zeros(len(F), bool)
    for cx, cy, r in holes:
        drop |= np.hypot(C[:, 0] - cx, C[:, 1] - cy) < r
    return V, F[~drop]


def cyclic(P) -> tuple:
    """A loop's corner positions as a cycle, the same for every rotation and either direction."""
    rows = [tuple(x) for x in np.asarray(P).tolist()]
    s = rows.index(min(rows))
    fwd = rows[s:] + rows[:s]
    return min(tuple(fwd), tuple([fwd[0], *fwd[:0:-1]]))


def boundary_cycles(V, F) -> set:
    """The output's boundary loops, walked independently of the certificate."""
    return {cyclic(V[loop]) for loop in hole_loops(F)}


def input_holes(V, F) -> dict:
    """id -> the hole's corner positions, on the oriented input."""
    return {h.id: V[h.loop] for h in find_holes(V, orient(V, F).F)}


def test_bunny_max_hole_edges(tmp_path):
    """Loops of 22, 39, 40, 42, 80 edges with --max-hole-edges 40: exactly the first three are filled; the
    42- and 80-edge loops are the output's whole boundary, each with its input corner sequence; certified open."""
    src = shared_mesh("broken/stanford_bunny_res1_holes.obj")
    m = read_mesh(src)
    holes = input_holes(m.V, m.F)
    assert sorted(len(P) for P in holes.values()) == [22, 39, 40, 42, 80]
    out, rep = tmp_path / "bunny.ply", tmp_path / "r.json"
    assert main(["repair", str(src), "-o", str(out), "--max-hole-edges", "40", "--report", str(rep), "-q"]) == 0
    report = json.loads(rep.read_text())
    actions = {h["edges"]: h["action"] for h in report["selection"]["holes"]}
    assert actions == {22: "filled", 39: "filled", 40: "filled", 42: "left open", 80: "left open"}
    assert report["certificate"]["ok"] and report["certificate"]["kind"] == "open"
    assert report["output"]["holes_filled"] == 3
    o = read_mesh(out)
    assert boundary_cycles(o.V, o.F) == {cyclic(P) for P in holes.values() if len(P) > 40}
    out_positions = set(map(tuple, o.V.tolist()))
    assert all(tuple(x) in out_positions for x in m.V[np.unique(m.F)].tolist())  # every input vertex, bit for bit


def test_terrain_max_hole_diameter_percent():
    """A height field with --max-hole-diameter 10%: the outer border (the bbox diagonal) stays open, the two
    small inner holes are filled, and the result is certified as an open manifold bounded by the border."""
    V, F = terrain()
    holes = input_holes(V, F)
    border = max(holes, key=lambda i: len(holes[i]))
    r = repair(V, F, max_hole_diameter="10%")  # auto: exact only, with hole limits
    assert r.certified and r.report["certificate"]["kind"] == "open"
    assert r.report["chosen"] == "exact" and r.report["fallback"] is None
    assert r.report["output"]["holes_left_open"] == [border]
    assert r.report["output"]["holes_filled"] == 2
    assert boundary_cycles(r.V, r.F) == {cyclic(holes[border])}
    assert len(r.F) > len(F)  # the two inner holes got fill faces


def test_fill_holes_by_info_ids(tmp_path, capsys):
    """`--fill-holes` with ids read from `meshfix info --holes --json` fills just those: the others are the
    output's boundary, corner for corner."""
    V, F = synthetic.icosphere(3)
    V, F = synthetic.remove_faces(V, F, [[1, 0, 0], [0, 0, 1], [0, -1, 0]], 0.3)
    src = tmp_path / "holes.obj"
    write_mesh(src, (V, F))
    assert main(["info", str(src), "--holes", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["holes"]
    assert [h["id"] for h in listed] == [0, 1, 2]
    m = read_mesh(src)
    holes = input_holes(m.V, m.F)
    out = tmp_path / "out.obj"
    assert main(["repair", str(src), "-o", str(out), "--fill-holes", "0,2", "--method", "exact", "-q"]) == 0
    assert "1 left open: ids 1" in capsys.readouterr().out
    o = read_mesh(out)
    assert boundary_cycles(o.V, o.F) == {cyclic(holes[1])}


def test_hole_ids_stable():
    """Hole ids depend on the vertices, not on the order of the faces: shuffled faces give the same holes
    under the same ids (each loop from its smallest vertex), and ids ascend with that vertex."""
    V, F = terrain()
    a = find_holes(V, orient(V, F).F)
    rng = np.random.default_rng(5)
    G = F[rng.permutation(len(F))]
    b = find_holes(V, orient(V, G).F)
    assert [(h.id, h.loop.tolist()) for h in a] == [(h.id, h.loop.tolist()) for h in b]
    assert [int(h.loop[0]) for h in a] == sorted(int(h.loop.min()) for h in a)
    assert list_holes(V, F)["holes"] == list_holes(V, F)["holes"]


CASES = ("sphere_exact", "cube_auto", "sphere_mc")


def _case(name):
    if name == "sphere_exact":
        V, F = synthetic.with_holes(*synthetic.icosphere(2), n_holes=3, radius=0.3, rng=np.random.default_rng(7))
        return V, F, {"method": "exact"}, {"max_hole_edges": 10**6, "max_hole_diameter": "100%"}
    if name == "cube_auto":
        V, F = synthetic.cube()
        return V, F[2:], {}, {"max_hole_area": "100%", "fill_holes": [0]}
    V, F = synthetic.with_holes(*synthetic.icosphere(2), n_holes=2, radius=0.3, rng=np.random.default_rng(3))
    return V, F, {"method": "mc", "resolution": 20}, {"keep": ("min-faces", 1)}


def _sha(tmp_path, r) -> str:
    p = tmp_path / "out.ply"
    write_mesh(p, (r.V, r.F), certified=r.certified)
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize("name", CASES)
def test_no_limits_byte_identical(tmp_path, name):
    """Options so loose that nothing changes (every hole within the limits, every component kept) write
    the file byte for byte as no options do; without options no selection runs at all. (When issue 22
    landed, the files without options were also compared with the code before it, 395633d: identical.)"""
    V, F, opts, loose = _case(name)
    r = repair(V, F, **opts)
    assert r.report["selection"] is None
    r2 = repair(V, F, **opts, **loose)
    assert r2.report["selection"] is not None and not r2.report["selection"]["components_dropped"]
    assert _sha(tmp_path, r2) == _sha(tmp_path, r)


def _parts():
    """A large sphere, a smaller one apart from it, and a tiny tetrahedron: three closed parts."""
    tet_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * 0.05 + [0, 3, 0]
    tet_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return synthetic.concatenate(synthetic.icosphere(3), synthetic.icosphere(2, radius=0.5, center=(3, 0, 0)),
                                 (tet_V, tet_F))


def test_keep_largest(tmp_path):
    """--keep largest on three parts: one shell, and the report lists the two dropped parts with their faces;
    the default keeps all three, drops nothing and marks every part on the surface."""
    V, F = _parts()
    src = tmp_path / "parts.obj"
    write_mesh(src, (V, F))
    out, rep = tmp_path / "one.ply", tmp_path / "r.json"
    assert main(["repair", str(src), "-o", str(out), "--keep", "largest", "--report", str(rep), "-q"]) == 0
    report = json.loads(rep.read_text())
    assert report["output"]["shells"] == 1 and report["certificate"]["ok"]
    dropped = report["selection"]["components_dropped"]
    assert sorted(d["faces"] for d in dropped) == [4, 320]
    r = repair(V, F)
    assert r.report["output"]["shells"] == 3
    assert r.report["selection"] is None  # one schema: the key is there, None without the options
    assert all(c["fate"] == "on surface" for c in r.report["components"])
    r = repair(V, F, keep="min-faces 5")
    assert r.report["output"]["shells"] == 2
    assert [d["faces"] for d in r.report["selection"]["components_dropped"]] == [4]
    r = repair(V, F, keep=("min-diameter", "20%"))
    assert r.report["output"]["shells"] == 2  # the tetrahedron is 0.087 across, the bbox diagonal 5.4


@pytest.mark.parametrize("args, flag", [
    (["--max-hole-edges", "-1"], "--max-hole-edges"),
    (["--max-hole-diameter", "101%"], "--max-hole-diameter"),
    (["--max-hole-area", "-0.5"], "--max-hole-area"),
    (["--max-hole-area", "nan"], "--max-hole-area"),
    (["--fill-holes", "7"], "--fill-holes"),
    (["--fill-holes", "-1"], "--fill-holes"),
    (["--keep", "biggest"], "--keep"),
    (["--keep", "min-faces", "-3"], "--keep"),
    (["--max-hole-edges", "5", "--method", "harnack"], "--method"),
    (["--max-hole-edges", "5", "-o", "OUT.stl"], "float64"),
    (["--fill-holes", "0", "--target-faces", "100"], "--target-faces"),
])
def test_bad_values_one_line_exit_1(tmp_path, capsys, args, flag):
    """A bad selective-repair value: exit 1, one `meshfix: error:` line naming the flag, nothing written."""
    V, F = synthetic.cube()
    src = tmp_path / "open.obj"
    write_mesh(src, (V, F[2:]))
    out = tmp_path / "out.ply"
    args = [str(tmp_path / "out.stl") if a == "OUT.stl" else a for a in args]
    cmd = ["repair", str(src), *([] if "-o" in args else ["-o", str(out)]), *args, "-q"]
    assert main(cmd) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("meshfix: error:") and flag in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["open.obj"]


@pytest.mark.parametrize("kwargs", [
    {"max_hole_edges": 2.5}, {"max_hole_diameter": "-1%"}, {"max_hole_area": "abc"}, {"fill_holes": "1,a"},
    {"keep": ("largest", 2)}, {"keep": "min-diameter"}, {"keep": ("min-diameter", "200%")},
])
def test_check_selection_rejects(kwargs):
    """Each malformed value is an OptionError naming its parameter, before any mesh is looked at."""
    with pytest.raises(OptionError) as e:
        check_selection(**kwargs)
    assert e.value.option == next(iter(kwargs))


def test_grid_methods_refuse_and_auto_means_exact(monkeypatch):
    """harnack and mc cannot leave a hole open: refused up front. auto with a limit is exact only: when exact
    cannot repair, the error gives exact's reason instead of a grid result that fills every hole; without
    limits auto still falls back."""
    import meshfix.extract.exact.repair as exact_repair_module

    V, F = synthetic.cube()
    for method in ("harnack", "mc"):
        with pytest.raises(OptionError, match="cannot leave a hole open"):
            repair(V, F[2:], method=method, max_hole_edges=3)
    monkeypatch.setattr(exact_repair_module, "repair_exact", lambda *a, **k: (None, "a stand-in reason"))
    with pytest.raises(MeshError, match="a stand-in reason .hole limits need the exact method"):
        repair(V, F[2:], max_hole_edges=3)
    r = repair(V, F[2:], resolution=12)
    assert r.report["chosen"] == "harnack" and r.report["fallback"]["reason"] == "a stand-in reason"
    V, F = terrain()
    # keep alone works on the grid methods; sheets="drop": the terrain is a thin sheet (issue 20), and the
    # shell of this one does not certify on the grid path yet (a known gap, see the thin-sheets report)
    r = repair(V, F, method="mc", resolution=16, keep="largest", sheets="drop")
    assert r.certified and r.report["selection"]["components_dropped"] == []


def test_keep_drops_hole_with_component():
    """A hole on a dropped component is reported as dropped with it, and is neither filled nor left open."""
    Vs, Fs = synthetic.icosphere(2, radius=0.3, center=(3, 0, 0))
    small = synthetic.remove_faces(Vs, Fs, Vs[np.argmax(Vs[:, 0])], 0.1)  # the faces around one vertex
    V, F = synthetic.concatenate(synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0]], 0.3), small)
    assert len(list_holes(V, F)["holes"]) == 2
    r = repair(V, F, method="exact", keep="largest", max_hole_edges=10**6)
    actions = sorted(h["action"] for h in r.report["selection"]["holes"])
    assert actions == ["dropped with its component", "filled"]
    assert r.certified and r.report["certificate"].get("kind") is None  # all filled: the closed certificate
    assert r.report["output"]["shells"] == 1


def test_batch_records_holes_left_open(tmp_path):
    """`meshfix batch` takes the same options; each file's record lists the holes it left open, and the
    settings hash without them is the one earlier reports have (no new key)."""
    from meshfix.batch.jobs import Settings
    from meshfix.batch.state import read_report

    assert "selection" not in Settings().as_dict()
    V, F = synthetic.icosphere(3)
    a = tmp_path / "in" / "three.obj"
    a.parent.mkdir()
    write_mesh(a, synthetic.remove_faces(V, F, [[1, 0, 0], [0, 0, 1], [0, -1, 0]], 0.3))
    write_mesh(tmp_path / "in" / "cube.obj", (synthetic.cube()[0], synthetic.cube()[1][2:]))
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--method", "exact", "--fill-holes", "0",
                 "--isolation", "fresh", "-q"]) == 0
    recs = {r["input"].rsplit("/", 1)[-1]: r for r in read_report(out / "meshfix-batch.jsonl")}
    assert recs["three.obj"]["holes_left_open"] == [1, 2] and recs["three.obj"]["certified"]
    assert recs["cube.obj"]["holes_left_open"] == [] and recs["cube.obj"]["certificate"].get("kind") is None
    assert main(["batch", str(tmp_path / "in"), "-o", str(out), "--max-hole-edges", "3", "--format", "stl"]) == 1


def test_batch_refuses_bad_selection_up_front(tmp_path, capsys):
    """A bad value stops the batch before any file runs: one error line, exit 1, no output folder."""
    write_mesh(tmp_path / "cube.obj", synthetic.cube())
    assert main(["batch", str(tmp_path / "cube.obj"), "-o", str(tmp_path / "out"), "--max-hole-area", "150%"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-hole-area" in err[0]
    assert not (tmp_path / "out").exists()
