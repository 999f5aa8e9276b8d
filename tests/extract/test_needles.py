"""Needle removal: no more small angles than marching cubes, vertices left on their crossings."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.grid import make_grid
from meshfix.extract.mc import marching_cubes_dense
from meshfix.extract.needles import NEEDLE_DEGREES, _min_angles, remove_needles
from meshfix.extract.sparse import T_CLAMP, extract_sparse
from meshfix.winding import boundary, singular_edges
from meshfix.winding.orient import orient

CASES = {
    "holey": lambda: synthetic.with_holes(*synthetic.icosphere(4)),
    "torus_holes": lambda: synthetic.with_holes(*synthetic.torus(), n_holes=2, radius=0.3),
    "overlap": lambda: synthetic.overlapping_spheres(subdivisions=3),
}


def _share_under(V, F, degrees):
    return float((np.degrees(_min_angles(V, F)) < degrees).mean())


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("n", [24, 41])
def test_no_more_small_angles_than_mc(name, n):
    """The sparse output has more faces under 1° than dense marching cubes before needle removal
    (the exact crossings near grid corners), and after it no larger share under 0.1° and 1° than
    marching cubes on the same grid, and under NEEDLE_DEGREES at most a tenth of what it had; it
    stays certified."""
    V, F = CASES[name]()
    F = orient(V, F).F
    g = make_grid(V, n)
    VR, FR, _ = extract_sparse(V, F, g, needles=False)
    VS, FS, stats = extract_sparse(V, F, g)
    VD, FD, _ = marching_cubes_dense(V, F, g)
    assert _share_under(VR, FR, 1.0) > _share_under(VD, FD, 1.0)
    for deg in (0.1, 1.0):
        assert _share_under(VS, FS, deg) <= _share_under(VD, FD, deg), deg
    assert _share_under(VS, FS, NEEDLE_DEGREES) <= 0.1 * _share_under(VR, FR, NEEDLE_DEGREES)
    assert certify(VS, FS)["ok"]
    assert stats["needles"]["collapses"] > 0


@pytest.mark.parametrize("name", ["holey", "torus_holes"])
def test_vertices_stay_on_surface_or_level_set(name):
    """Every output vertex is a vertex of the raw extraction, bit for bit, and lies within T_CLAMP of a
    cell of the input surface or of the fill surface (|Ω − 2π| ≤ |∇Ω|·T_CLAMP·h, crossings being
    clamped that far from the grid corners, or 1e-9), apart from the ambiguous edges that keep
    marching cubes' position."""
    V, F = CASES[name]()
    F = orient(V, F).F
    g = make_grid(V, 32)
    VR, _, _ = extract_sparse(V, F, g, needles=False)
    VS, FS, stats = extract_sparse(V, F, g)
    raw = {tuple(p) for p in VR.tolist()}
    assert all(tuple(p) in raw for p in VS.tolist())
    assert len(np.unique(FS)) == len(VS)
    d = np.sqrt(igl.point_mesh_squared_distance(VS, V, F)[0])
    off = d > T_CLAMP * g.h * (1 + 1e-6)
    E, m = singular_edges(F)
    bnd = boundary(V, E, m)
    err = np.abs(bnd.solid_angle(VS[off]) - 2 * np.pi)
    slack = 1.5 * T_CLAMP * g.h * np.linalg.norm(bnd.gradient(VS[off]), axis=1)
    assert off.sum() > 20
    assert (err > np.maximum(slack, 1e-9)).sum() <= stats["ambiguous_edges"]


def test_collapse_on_a_tetrahedron():
    """A vertex 1e-3 from a tetrahedron's corner is collapsed into it: the closed tetrahedron is
    left, certified, with its vertices unmoved."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1e-3, 1e-3, 1e-3]], float)
    F = np.array([[0, 2, 1], [0, 1, 4], [1, 3, 4], [0, 4, 3], [0, 3, 2], [1, 2, 3]])
    assert certify(V, F)["ok"]
    VO, FO, st = remove_needles(V, F, 1.0)
    assert st["collapses"] == 1 and len(FO) == 4
    assert {tuple(p) for p in VO.tolist()} <= {tuple(p) for p in V.tolist()}
    assert certify(VO, FO)["ok"]


def test_cap_is_flipped():
    """A cap (face (a, b, k) with k 1e-4 from the midpoint of ab, inside face (a, b, c), which k
    splits in three) is flipped with collapses disabled: no face under 1° is left, no vertex
    moves, and the mesh stays a certified closed oriented manifold."""
    V, F = synthetic.icosphere(1)
    a, b, c = F[0]
    mid = 0.5 * (V[a] + V[b])
    k = len(V)
    V2 = np.concatenate([V, [mid + 1e-4 * (V[c] - mid)]])
    F2 = np.concatenate([F[1:], [[a, b, k], [b, c, k], [c, a, k]]])
    assert certify(V2, F2)["ok"]
    assert (np.degrees(_min_angles(V2, F2)) < 1).sum() == 1
    VO, FO, st = remove_needles(V2, F2, 1.0, max_edge=0.0)
    assert st["flips"] >= 1 and st["collapses"] == 0
    assert (np.degrees(_min_angles(VO, FO)) >= 1).all()
    assert certify(VO, FO)["ok"] and len(FO) == len(F2)
    assert np.array_equal(VO, V2)


def test_open_or_nonmanifold_input_is_returned_unchanged():
    """A mesh with a boundary edge, or an edge used twice in the same direction, is left as it is."""
    V, F = synthetic.icosphere(2)
    _, FO, st = remove_needles(V, F[1:], 1.0)
    assert np.array_equal(FO, F[1:]) and st["skipped"]
    F2 = F.copy()
    F2[0] = F2[0, ::-1]
    _, FO, st = remove_needles(V, F2, 1.0)
    assert np.array_equal(FO, F2) and st["skipped"]


def _twin_cases():
    V, F = synthetic.icosphere(2)
    rng = np.random.default_rng(3)
    yield "closed", F, len(V)
    yield "open", F[1:], len(V)
    yield "flipped face", np.concatenate([F[:1, ::-1], F[1:]]), len(V)
    yield "doubled", np.concatenate([F, F[:, ::-1]]), len(V)
    yield "shuffled", F[rng.permutation(len(F))][:, [1, 2, 0]], len(V)
    yield "repeated corner", np.array([[0, 0, 1], [1, 0, 0], [0, 1, 2], [2, 1, 0]]), 3
    yield "empty", np.zeros((0, 3), np.int64), 0


@pytest.mark.parametrize("case", list(_twin_cases()), ids=lambda c: c[0])
def test_compiled_twins_match_the_sorting_reference(case):
    """The compiled half-edge pairing returns the same twins as one global sort of the edge keys,
    and None exactly when the reference does (open, same-direction and over-used edges)."""
    from meshfix.extract.needles import _twins, _twins_reference

    _, F, n = case
    F = np.ascontiguousarray(F, np.int64)
    got = _twins(F, n)
    ref = _twins_reference(F, n) if len(F) else got
    assert (got is None) == (ref is None)
    if got is not None:
        np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("seed", range(3))
def test_needle_angles_are_exact_below_the_threshold(seed):
    """``_needle_angles`` equals ``_min_angles`` bit for bit wherever it does not say +inf, and says
    +inf only for faces whose smallest angle is at least the threshold (slivers, caps, degenerate
    faces and ordinary faces mixed)."""
    from meshfix.extract.needles import _needle_angles

    rng = np.random.default_rng(seed)
    V = rng.normal(size=(300, 3))
    V[200:] = V[:100] + rng.normal(scale=1e-3, size=(100, 3))  # near-duplicates make needles
    F = rng.integers(0, 300, size=(2000, 3))
    F[:100, 1] = F[:100, 0]  # repeated corners: zero area
    for deg in (0.5, 2.0, 20.0):
        lim = np.radians(deg)
        got, ref = _needle_angles(V, F, lim), _min_angles(V, F)
        fin = np.isfinite(got)
        np.testing.assert_array_equal(got[fin], ref[fin])
        assert (ref[~fin] >= lim).all()
        assert (ref < lim).sum() == (got < lim).sum()
