"""Repair.face_source and Repair.corner_bary (issue 21): every output face traced to the input face
it lies on, with its corners' barycentric coordinates there, on every method."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import repair, synthetic
from meshfix.face_source import ON_SOURCE, off_plane
from tests.conftest import shared_mesh

PLANE_TOL = 1e-15
"""Corners of exact outputs lie on their source face's plane to this fraction of the diagonal."""


@pytest.fixture(scope="module")
def torus_case():
    """A torus with two holes and a flipped patch; the rows of F that were flipped."""
    V, F = synthetic.torus(n_major=32, n_minor=12)
    V, F = synthetic.remove_faces(V, F, [[1.0, 0, 0.35], [-1.0, 0, 0]], 0.2)
    flipped = np.linalg.norm(V[F].mean(axis=1) - [0, 1.35, 0], axis=1) < 0.3
    V, F = synthetic.flip_patch(V, F, [0, 1.35, 0], 0.3)
    assert flipped.sum() > 5
    return V, F, flipped


@pytest.fixture(scope="module")
def exact_torus(torus_case):
    V, F, _ = torus_case
    return repair(V, F, method="exact")


def _check_map(V, F, r):
    """The contract: shapes and dtypes, sources in range, NaN rows exactly for faces without one."""
    s, B = r.face_source, r.corner_bary
    assert s.dtype == np.int64 and s.shape == (len(r.F),)
    assert B.dtype == np.float64 and B.shape == (len(r.F), 3, 3)
    assert ((s >= -1) & (s < len(F))).all()
    assert np.isnan(B[s < 0]).all() and np.isfinite(B[s >= 0]).all()
    rep = r.report["output"]["face_source"]
    assert rep["traced_faces"] == int((s >= 0).sum()) and rep["added_faces"] == int((s < 0).sum())
    return s, B


def _check_on_sources(V, F, r, plane_tol=PLANE_TOL, inside_tol=1e-12):
    """Every traced face's corners lie on its source face's plane and inside it; coordinates sum to 1
    and reproduce the corners' positions."""
    s, B = _check_map(V, F, r)
    live = s >= 0
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    assert off_plane(V, F, r.V, r.F, s)[live].max(initial=0.0) <= plane_tol * diag
    assert B[live].min(initial=0.0) >= -inside_tol
    assert np.abs(B[live].sum(axis=2) - 1).max(initial=0.0) <= 1e-15
    P = np.einsum("mjc,mcx->mjx", B[live], V[F[s[live]]])
    assert np.abs(P - r.V[r.F[live]]).max(initial=0.0) <= 1e-14 * diag


def _linear_error(V, F, r) -> float:
    """The largest error of an affine attribute (colour = A @ position + b) interpolated from the source
    faces' corners by corner_bary, against its value at the output corners."""
    A = np.array([[0.3, -1.2, 2.0], [1.1, 0.4, -0.7], [-2.5, 0.8, 0.1]])
    b = np.array([0.25, -3.0, 1.5])
    s, B = r.face_source, r.corner_bary
    live = s >= 0
    colour = V @ A.T + b  # (n, 3) per input vertex, so per input corner
    got = np.einsum("mjc,mck->mjk", B[live], colour[F[s[live]]])
    return float(np.abs(got - (r.V[r.F[live]] @ A.T + b)).max(initial=0.0))


@pytest.mark.parametrize("method", ["auto", "exact", "harnack", "mc"])
def test_every_method_maps_every_face(torus_case, exact_torus, method):
    """len(face_source) == len(F) and corner_bary is (m, 3, 3) on every method; the grid methods give
    -1 and NaN everywhere and say in the report that no attribute was carried."""
    V, F, _ = torus_case
    r = exact_torus if method == "exact" else repair(V, F, method=method, resolution=16)
    assert r.certified
    s, _ = _check_map(V, F, r)
    rep = r.report["output"]["face_source"]
    ran = r.report["chosen"] or r.report["method"]
    if ran == "exact":
        assert rep["attributes_carried"] and rep["reason"] is None
        assert (s >= 0).sum() == r.report["kept"]["faces"] and (s < 0).sum() == r.report["added"]["faces"] > 0
    else:
        assert (s == -1).all() and not rep["attributes_carried"] and "no attribute" in rep["reason"]


def test_kept_faces_copy_their_corners(torus_case, exact_torus):
    """Kept, unsplit faces: corner_bary is exactly a permutation matrix, so every corner is a corner of
    its source face, bit for bit, and each input face is the source of one output face."""
    V, F, _ = torus_case
    r = exact_torus
    s, B = _check_map(V, F, r)
    live = s >= 0
    K = B[live]
    assert set(np.unique(K).tolist()) == {0.0, 1.0}
    assert (K.sum(axis=1) == 1).all() and (K.sum(axis=2) == 1).all()
    assert np.array_equal(np.einsum("mjc,mcx->mjx", K, V[F[s[live]]]), r.V[r.F[live]])
    assert len(np.unique(s[live])) == live.sum()
    assert r.report["output"]["face_source"]["exact_corners"] == 3 * live.sum()
    _check_on_sources(V, F, r, plane_tol=0.0)


def test_flipped_faces_show_their_flip(torus_case, exact_torus):
    """A face turned over by the orientation maps to its source with its corners reversed:
    det(corner_bary) is -1 exactly on the faces whose source was in the flipped patch, and the
    output normal is the source's normal times that sign (what a normal transfer needs)."""
    V, F, flipped = torus_case
    r = exact_torus
    s = r.face_source
    live = np.flatnonzero(s >= 0)
    det = np.linalg.det(r.corner_bary[live])
    assert np.allclose(np.abs(det), 1.0)
    assert np.array_equal(det < 0, flipped[s[live]]) and flipped[s[live]].sum() == flipped.sum()
    X, P = V[F[s[live]]], r.V[r.F[live]]
    n_in = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    n_out = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    assert np.allclose(n_out, np.sign(det)[:, None] * n_in, atol=1e-15)


def _spheres_open():
    """Two crossing spheres, one with a hole on its far side: the labelled path (CGAL arrangement)."""
    V, F = synthetic.overlapping_spheres(subdivisions=2)
    return synthetic.remove_faces(V, F, [[-1.0, 0, 0]], 0.3)


@pytest.mark.parametrize("case, path", [
    ("spheres", "shells_union"),
    ("boxes", "shells_union"),
    ("spheres_open", "labelled"),
])
def test_split_faces_interpolate_linear_attributes(case, path):
    """Self-intersecting inputs (the union splits faces along the crossing curves): an affine
    attribute interpolated from the birth faces by corner_bary equals its value at every output corner
    with a source to 1e-12, and the corners lie on their source faces."""
    V, F = {"spheres": lambda: synthetic.overlapping_spheres(subdivisions=2),
            "boxes": lambda: synthetic.concatenate(synthetic.cube(), synthetic.cube(center=(0.4, 0.3, 0.2))),
            "spheres_open": _spheres_open}[case]()
    r = repair(V, F, method="exact")
    assert r.certified
    assert r.report["extraction"]["shells_union"]["applied"] == (path == "shells_union")
    s = r.face_source
    live = s >= 0
    assert live.sum() > len(np.unique(s[live]))  # faces were split: several pieces of one input face
    assert _linear_error(V, F, r) <= 1e-12
    _check_on_sources(V, F, r)
    if case == "spheres_open":
        assert (~live).sum() == r.report["added"]["faces"] > 0


@pytest.mark.shared
def test_self_intersect_a_traces_every_face():
    """../shared's self_intersectA: every output face traces to an input face, and an affine attribute
    interpolates exactly (issue 21's prototype: 16,948 faces from 16,431 input faces, 8.9e-16)."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh("broken/self_intersectA_manifold.obj"))
    r = repair(m.V, m.F, method="exact")
    assert r.certified
    assert (r.face_source >= 0).all() and len(r.F) == 16948 and len(np.unique(r.face_source)) == 16431
    assert _linear_error(m.V, m.F, r) <= 1e-12
    _check_on_sources(m.V, m.F, r)


@pytest.mark.shared
def test_cube_no_bottom_kept_faces_are_exact():
    """cube_no_bottom: the 40 kept faces trace to their input faces with coordinates exactly 0 or 1."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh("broken/cube_no_bottom.obj"))
    r = repair(m.V, m.F, method="exact")
    s, B = _check_map(m.V, m.F, r)
    assert r.certified and (s >= 0).sum() == 40 and set(np.unique(B[s >= 0]).tolist()) == {0.0, 1.0}


@pytest.mark.shared
@pytest.mark.slow
def test_teapot_second_pass_keeps_sources():
    """The teapot goes through the second arrangement pass (its handle's fill crosses the body): the
    faces it splits keep their input faces, and lie on them."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh("broken/teapot.obj"))
    r = repair(m.V, m.F, method="exact")
    assert r.certified and r.report["second_pass"] is not None
    assert (r.face_source >= 0).sum() == r.report["kept"]["faces"]
    assert _linear_error(m.V, m.F, r) <= 1e-12
    _check_on_sources(m.V, m.F, r)


def test_rows_of_the_given_faces_with_dropped_and_merged_ones():
    """face_source indexes the F given, even where the orientation drops faces with a repeated corner,
    merges duplicates and unwelds nothing: a soup with a degenerate face first and duplicated faces."""
    V, F = synthetic.soup(*synthetic.remove_faces(*synthetic.icosphere(2), [[0, 0, 1]], 0.3))
    n = len(F)
    V, F = synthetic.duplicated_faces(V, F, 0.5)
    F = np.concatenate([[[F[0, 0], F[0, 0], F[0, 1]]], F])  # a repeated corner: dropped
    r = repair(V, F, method="exact")
    s, B = _check_map(V, F, r)
    assert r.certified and 0 not in s
    assert np.array_equal(np.sort(s[s >= 0]), np.arange(1, n + 1))  # the first copies, not the duplicates
    _check_on_sources(V, F, r, plane_tol=0.0)


def test_selection_maps_rows_of_the_full_input():
    """Selective repair: with --keep largest the small component's faces are never sources, the large
    one's are, by their rows in the F given; with holes left open too."""
    big = synthetic.remove_faces(*synthetic.icosphere(2), [[0, 0, 1]], 0.3)
    small = synthetic.cube(0.2, center=(3.0, 0, 0))
    V, F = synthetic.concatenate(small, big)  # the dropped component's rows come first
    for kw in ({"keep": "largest"}, {"keep": "largest", "max_hole_edges": 3}):
        r = repair(V, F, method="exact", **kw)
        s, _ = _check_map(V, F, r)
        assert r.certified and (s[s >= 0] >= len(small[1])).all()
        assert len(np.unique(s[s >= 0])) == len(big[1])
        _check_on_sources(V, F, r, plane_tol=0.0)
        if "max_hole_edges" in kw:
            assert r.report["output"]["holes_left_open"] and (s >= 0).all()


def test_decimated_faces_keep_a_source_only_inside_it(holey_sphere):
    """Decimation: a face keeps its source only where its three corners still lie in that input face
    (faces the collapses did not touch); the rest are -1."""
    V, F = holey_sphere
    r = repair(V, F, method="exact", target_faces=800)
    s, B = _check_map(V, F, r)
    assert r.certified and len(r.F) <= 800
    assert 0 < (s >= 0).sum() < len(s)
    _check_on_sources(V, F, r, plane_tol=ON_SOURCE, inside_tol=ON_SOURCE)


def test_cli_face_map(tmp_path, capsys):
    """meshfix repair --face-map writes face_source (.npy) or both arrays (.npz), one row per output
    face; a map path of another kind is one error line before any work, and nothing is written."""
    from meshfix.cli import main
    from meshfix.io import read_mesh, write_mesh

    src, out = tmp_path / "in.obj", tmp_path / "out.ply"
    V, F = synthetic.remove_faces(*synthetic.icosphere(2), [[0, 0, 1]], 0.3)
    write_mesh(src, (V, F))
    rep = tmp_path / "report.json"
    assert main(["repair", str(src), "-o", str(out), "--face-map", str(tmp_path / "map.npy"), "--report", str(rep),
                 "-q"]) == 0
    assert json.loads(rep.read_text())["face_map_path"] == str(tmp_path / "map.npy")
    s = np.load(tmp_path / "map.npy")
    m_in, m_out = read_mesh(src), read_mesh(out)
    assert s.dtype == np.int64 and len(s) == len(m_out.F) and s.max() < len(m_in.F) and (s == -1).any()
    live = s >= 0
    assert np.array_equal(np.sort(m_out.V[m_out.F[live]], axis=1), np.sort(m_in.V[m_in.F[s[live]]], axis=1))
    assert main(["repair", str(src), "-o", str(out), "--face-map", str(tmp_path / "map.npz"), "-q"]) == 0
    z = np.load(tmp_path / "map.npz")
    assert np.array_equal(z["face_source"], s) and z["corner_bary"].shape == (len(s), 3, 3)
    capsys.readouterr()
    bad = tmp_path / "map.txt"
    assert main(["repair", str(src), "-o", str(tmp_path / "o2.ply"), "--face-map", str(bad), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".npy" in err[0] and not bad.exists() and not (tmp_path / "o2.ply").exists()


def test_auto_fallback_to_the_grid_carries_no_attribute(monkeypatch, holey_sphere):
    """When auto falls back to harnack, the map is the grid's: one -1 per output face, NaN coordinates,
    and the report says no attribute was carried."""
    import meshfix.extract.exact.repair as er
    from meshfix.extract.exact.surface import ExactError

    def fail(*args, **kwargs):
        raise ExactError("fill", "forced")

    monkeypatch.setattr(er, "exact_surface", fail)
    V, F = holey_sphere
    r = repair(V, F, method="auto", resolution=16)
    assert r.report["chosen"] == "harnack"
    s, B = _check_map(V, F, r)
    assert (s == -1).all() and np.isnan(B).all()
    assert not r.report["output"]["face_source"]["attributes_carried"]


def test_faces_split_at_t_junctions_keep_their_source():
    """A box whose top is tiled 2 x 2 while its sides keep their long top edges: the orientation splits
    the side faces at the junction vertices, and each piece maps to the side face it is part of."""
    V, F = synthetic.cube()
    F = F[~np.isclose(V[F].mean(axis=1)[:, 2], 0.5)]  # the top goes
    u = np.array([-0.5, 0.0, 0.5])
    grid = np.array([[x, y, 0.5] for x in u for y in u])
    idx = [int(np.flatnonzero((V == p).all(axis=1))[0]) if (V == p).all(axis=1).any() else len(V) + k
           for k, p in enumerate(grid)]
    V = np.vstack([V, grid])
    T = []
    for a in range(2):
        for b in range(2):
            q = [idx[3 * a + b], idx[3 * (a + 1) + b], idx[3 * (a + 1) + b + 1], idx[3 * a + b + 1]]
            T += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
    F = np.vstack([F, T])
    r = repair(V, F, method="exact")
    assert r.certified and r.report["orientation"]["t_junctions_split"] == 4
    s, _ = _check_map(V, F, r)
    assert (s >= 0).all() and len(np.unique(s)) == len(F) < len(r.F)
    assert _linear_error(V, F, r) <= 1e-12
    _check_on_sources(V, F, r)


def _sphere_with_flap():
    """An icosphere with a flap: a strip of 2 x 10 triangles attached along a third of its equator
    (sharing its vertices), leaning out and up, a thin sheet outside the solid."""
    V, F = synthetic.icosphere(2)
    eq = np.flatnonzero(np.abs(V[:, 2]) < 1e-12)
    row = eq[np.argsort(np.arctan2(V[eq, 1], V[eq, 0]))][: len(eq) // 3]
    out = V[row] / np.linalg.norm(V[row], axis=1)[:, None]
    top = V[row] + 0.3 * (np.cos(1.0) * np.array([0.0, 0.0, 1.0]) + np.sin(1.0) * out)
    k, n = len(row), len(V)
    ring = np.r_[row, n + np.arange(k)]
    strip = [f for i in range(k - 1) for f in ([i, i + 1, k + i + 1], [i, k + i + 1, k + i])]
    return np.vstack([V, top]), np.vstack([F, ring[np.array(strip)]])


@pytest.mark.parametrize("projected", [True, False])
def test_a_sheet_attached_to_a_curved_solid_keeps_its_corners_on_their_planes(monkeypatch, projected):
    """A flap attached to a sphere, thickened from convex pieces (the shell of faces the direct offset
    shell leaves; forced here for all its faces) and unioned: the pieces meet the sphere's faces in
    clusters of points closer than manifold3d's precision, and its union merges them, moving kept
    corners off their faces' planes (1e-13 of the diagonal here; suzanne in ../shared: 9.7e-13). The
    moved points are put back onto their faces' planes, edges or vertices, or, where that is refused
    (forced here with ``projected=False``), the union is CGAL's; either way every kept corner lies on
    its source face's plane."""
    from meshfix.extract import thicken
    from meshfix.extract.exact import sheet_union
    from meshfix.extract.offset_shell import OffsetShell

    def pieces_only(V, F, thickness, **_):
        """The direct shell's plan with every face left to the convex pieces."""
        F = np.asarray(F).reshape(-1, 3)
        return OffsetShell(V=np.zeros((0, 3)), F=np.zeros((0, 3), np.int64), fallback=np.ones(len(F), bool),
                           report={"faces": len(F), "direct_faces": 0, "fallback_faces": len(F)})

    monkeypatch.setattr(sheet_union, "offset_shell", pieces_only)
    if not projected:
        monkeypatch.setattr(thicken, "_onto_planes", lambda *a, **k: None)
    V, F = _sphere_with_flap()
    r = repair(V, F, method="exact", thickness=0.004)
    assert r.certified, r.report["certificate"]["failed"]
    shell = r.report["thin_sheets"]["shell"]
    assert r.report["thin_sheets"]["action"] == "thickened"
    assert shell["direct_shell_faces"] == 0 and shell["pieces"] > 0
    assert shell["manifold3d_off_plane"] > 10 * PLANE_TOL
    assert shell["union"] == ("manifold3d, new points onto their planes" if projected else "cgal")
    s = r.face_source
    assert (s >= 0).sum() == r.report["kept"]["faces"] and np.isin(np.arange(len(F) - 20), s).all()
    assert r.report["output"]["face_source"]["max_off_plane"] <= PLANE_TOL
    assert _linear_error(V, F, r) <= 1e-12
    _check_on_sources(V, F, r)
