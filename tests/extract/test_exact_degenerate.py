"""Degenerate faces (collinear caps and needles, repeated corners, identical points) never stop the exact method."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.exact.degenerate import resolve_degenerate
from meshfix.pipeline import repair

GRID = 1024.0
"""Coordinates are snapped to multiples of 1/GRID, so that a + t (b - a) with t = 2^-k is exact."""


def _sphere():
    V, F = synthetic.icosphere(2)
    return np.round(V * GRID) / GRID, F


def _areas(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def _collinear(V, face) -> bool:
    P = [[Fraction(float(c)) for c in V[i]] for i in face]
    u = [P[1][i] - P[0][i] for i in range(3)]
    w = [P[2][i] - P[0][i] for i in range(3)]
    return (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]) == (0, 0, 0)


def insert_cap(V, F, f, t):
    """Split face f's edge a -> b at v = a + t (b - a) (exactly on the segment), only on f's side,
    and close the T-junction with the zero-area face (a, b, v): still closed where (V, F) was.

    Returns
    -------
    V, F, cap : the new mesh and the index of the cap face.
    """
    a, b, c = F[f]
    v = V[a] + t * (V[b] - V[a])
    V = np.concatenate([V, v[None]])
    iv = len(V) - 1
    assert _collinear(V, [a, b, iv])
    F = np.concatenate([np.delete(F, f, axis=0), [[a, iv, c], [iv, b, c], [a, b, iv]]])
    return V, F, len(F) - 1


def _with_caps(V, F, faces, ts):
    for f, t in zip(faces, ts, strict=True):
        V, F, _ = insert_cap(V, F, f, t)
    return V, F


PLANE_TOL = 1e-15
"""Corners of kept faces lie on their source face's plane to this fraction of the diagonal (issue 21)."""


def _on_sources(V, F, r, *, exact: bool):
    """Every traced output face's corners lie on its source face's plane: exactly (rational orientation
    test) when ``exact``, else within :data:`PLANE_TOL` of the diagonal (points CGAL rounded)."""
    from meshfix.face_source import off_plane

    s = r.face_source
    live = np.flatnonzero(s >= 0)
    assert len(live) > 0
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    assert off_plane(V, F, r.V, r.F, s)[live].max() <= PLANE_TOL * diag
    if exact:
        for i in live.tolist():
            X = [[Fraction(float(c)) for c in p] for p in V[F[s[i]]]]
            u, w = [X[1][j] - X[0][j] for j in range(3)], [X[2][j] - X[0][j] for j in range(3)]
            for p in r.V[r.F[i]]:
                d = [Fraction(float(p[j])) - X[0][j] for j in range(3)]
                det = (u[0] * (w[1] * d[2] - w[2] * d[1]) - u[1] * (w[0] * d[2] - w[2] * d[0])
                       + u[2] * (w[0] * d[1] - w[1] * d[0]))
                assert det == 0, (i, s[i])


def _check(r, V_ref, F_ref, *, share=None, V_in=None, F_in=None):
    """Certified by the exact method, no degenerate face, the area kept that the cap-free mesh keeps,
    and, given the input (V_in, F_in), every kept corner exactly on its source face's plane."""
    assert r.report["method"] == "exact"
    assert r.certified, r.report["certificate"]["failed"]
    cleanup = r.report["cleanup"]
    assert cleanup["input"]["caps_split"] >= 1
    if V_in is not None:
        _on_sources(V_in, F_in, r, exact=True)
    ref = repair(V_ref, F_ref, method="exact")
    assert ref.certified
    kept, kept_ref = r.report["kept"]["area"], ref.report["kept"]["area"]
    assert abs(kept - kept_ref) <= 1e-4 * kept_ref
    if share is not None:
        assert r.report["kept"]["share_of_input_area"] >= share
    return ref


def test_resolve_degenerate_removes_caps_and_needles_without_moving_a_vertex():
    """Caps (middle vertex at 1/2) and needles (at 2^-20 of the edge) on a closed sphere: every one is
    removed by splitting its long edge's other face, no vertex moves, the faces stay closed and
    oriented (each edge used once each way), none has zero area, and the total area is the same."""
    from meshfix.winding import singular_edges

    V, F = _sphere()
    V2, F2 = _with_caps(V, F, [0, 40, 80, 120], [0.5, 2.0**-20, 0.25, 1 - 2.0**-20])
    assert (_areas(V2, F2) == 0).sum() == 4
    c = resolve_degenerate(V2, F2)
    assert c.report["caps_split"] == 4 and c.report["left"] == 0 and c.report["merged_vertices"] == 0
    assert len(singular_edges(c.F)[0]) == 0
    assert _areas(V2, c.F).min() > 0
    assert abs(_areas(V2, c.F).sum() - _areas(V, F).sum()) <= 1e-12
    # every face is part of the input face it is born from (same plane)
    n_in = np.cross(V2[F2[c.birth, 1]] - V2[F2[c.birth, 0]], V2[F2[c.birth, 2]] - V2[F2[c.birth, 0]])
    n_out = np.cross(V2[c.F[:, 1]] - V2[c.F[:, 0]], V2[c.F[:, 2]] - V2[c.F[:, 0]])
    cos = (n_in * n_out).sum(1) / np.linalg.norm(n_in, axis=1) / np.linalg.norm(n_out, axis=1)
    assert cos.min() > 1 - 1e-9


def test_zero_length_edge_collapses_into_the_first_copy():
    """A face (a, b, c) moved onto a bit-identical copy a' of a, closed by the needle (a, b, a') with a
    zero-length edge a' - a: the copy merges into a, the needle (now a repeated corner) is dropped,
    and the faces are the sphere's again."""
    V, F = _sphere()
    a, b, c = F[5]
    V2 = np.concatenate([V, V[a][None]])
    F2 = F.copy()
    F2[5] = [len(V), b, c]
    F2 = np.concatenate([F2, [[a, b, len(V)]]])
    c2 = resolve_degenerate(V2, F2)
    assert c2.report["merged_vertices"] == 1 and c2.report["repeated_corner_faces"] == 1
    assert c2.report["caps_split"] == 0
    assert sorted(map(tuple, c2.F.tolist())) == sorted(map(tuple, F.tolist()))


def test_caps_in_a_closed_mesh_stay_exact():
    """Collinear caps and needles inserted into a closed sphere: exact, certified, >= 99.99% of the input's
    area kept (the caps have none), the same volume as the sphere without them, and every kept corner
    exactly on its source face's plane (no vertex moved)."""
    V, F = _sphere()
    V2, F2 = _with_caps(V, F, [3, 30, 60, 90, 150], [0.5, 2.0**-20, 0.125, 0.5, 1 - 2.0**-22])
    r = repair(V2, F2, method="exact")
    ref = _check(r, V, F, share=0.9999, V_in=V2, F_in=F2)
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    vol_ref = ref.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    assert abs(vol - vol_ref) <= 1e-12 * abs(vol_ref)


@pytest.mark.parametrize("t", [0.5, 2.0**-20])
def test_cap_on_a_holes_border_is_filled_exactly(t):
    """A cap whose long edge is on a hole's border (the face across it removed): exact, certified,
    >= 99.99% of the input's area kept, kept corners exactly on their source planes; the loop runs
    through the cap's middle vertex."""
    V, F = _sphere()
    f = 7
    a, b, _ = F[f]
    across = np.flatnonzero(np.isin(F, [a, b]).sum(axis=1) == 2)
    across = across[across != f]
    V2, F2, _ = insert_cap(V, F, f, t)
    hole = np.flatnonzero(np.isin(F2, [a, b]).sum(axis=1) == 2)
    hole = [h for h in hole if not _collinear(V2, F2[h]) and len(V2) - 1 not in F2[h]]
    assert len(hole) == 1
    V_ref, F_ref = V, np.delete(F, across, axis=0)
    F_in = np.delete(F2, hole, axis=0)
    r = repair(V2, F_in, method="exact")
    _check(r, V_ref, F_ref, share=0.9999, V_in=V2, F_in=F_in)


def test_caps_across_an_intersection_curve():
    """Two overlapping closed spheres, with caps and needles on faces that the other sphere crosses:
    exact, certified, the same union volume as manifold3d's union of the two spheres, >= 99.99% of the
    area that the cap-free spheres keep, and every kept corner on its source plane (within 1e-15 of
    the diagonal: the intersection curve's points are CGAL's, rounded)."""
    import manifold3d

    from meshfix.extract.intersections import crossing_pairs

    V, F = _sphere()
    V2 = np.concatenate([V, V + [0.75, 0.0, 0.0]])
    F2 = np.concatenate([F, F + len(V)])
    P = crossing_pairs(V2, F2)
    crossed = np.unique(P[P < len(F)])[:4]  # faces of the first sphere that the second crosses
    assert len(crossed) == 4
    V3, F3 = V2, F2
    for k, f in enumerate(sorted(crossed, reverse=True)):  # delete from the back so indices stay valid
        V3, F3, _ = insert_cap(V3, F3, f, [0.5, 2.0**-20, 0.25, 0.5][k])
    r = repair(V3, F3, method="exact")
    assert r.report["method"] == "exact"
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["cleanup"]["input"]["caps_split"] == 4
    _on_sources(V3, F3, r, exact=False)
    ref = repair(V2, F2, method="exact")
    assert abs(r.report["kept"]["area"] - ref.report["kept"]["area"]) <= 1e-4 * ref.report["kept"]["area"]
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    m = [manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.asarray(x, np.float32),
                                             tri_verts=F.astype(np.uint32)))
         for x in (V, V + [0.75, 0.0, 0.0])]
    union = (m[0] + m[1]).volume()
    assert abs(vol - union) <= 1e-5 * union  # manifold3d in float32
    assert r.report["kept"]["share_of_input_area"] > 0.5


def test_sliver_of_nonzero_area_is_kept_as_it_is():
    """A needle whose middle corner is 2^-46 off the edge (beyond the arrangement's rounding, but of
    area below the certificate's old floor of 1e-14 of the diagonal squared, and nonzero exactly) is
    no degenerate face: the cleanup leaves every face as it is (nothing merges, splits or collapses),
    and the exact method keeps it, certified, with every corner exactly on its source plane."""
    V, F = _sphere()
    f = 11
    a, b, c = F[f]
    n = np.cross(V[b] - V[a], V[c] - V[a])
    v = V[a] + 2.0**-20 * (V[b] - V[a]) + 2.0**-46 * n / np.linalg.norm(n)
    V2 = np.concatenate([V, v[None]])
    iv = len(V2) - 1
    F2 = np.concatenate([np.delete(F, f, axis=0), [[a, iv, c], [iv, b, c], [a, b, iv]]])
    assert 0 < _areas(V2, F2[-1:])[0] < 1e-14
    c = resolve_degenerate(V2, F2)
    assert not c.changed and c.report["small_faces"] == 1
    r = repair(V2, F2, method="exact")
    assert r.report["method"] == "exact"
    assert r.certified, r.report["certificate"]["failed"]
    assert len(r.F) == len(F2)
    _on_sources(V2, F2, r, exact=True)


def test_settled_cleanup_is_not_run_again_on_an_arrangement_that_remeshed_nothing():
    """clean_arrangement(settled=True) on an arrangement that split no face gives what running the
    cleanup again gives (the same faces, multiplicities, births and report); on one that remeshed
    faces it runs the cleanup."""
    from meshfix.extract.exact.arrangement import arrange
    from meshfix.extract.exact.degenerate import clean_arrangement

    V, F = synthetic.with_holes(*synthetic.icosphere(2), n_holes=2, radius=0.3)
    clean = resolve_degenerate(V, F)
    assert clean.settled and not clean.changed
    arr = arrange(V, clean.F)
    assert arr.report["faces_remeshed"] == 0
    fast, full = clean_arrangement(arr, clean.birth, settled=True), clean_arrangement(arr, clean.birth)
    for a, b in ((fast.F, full.F), (fast.mult, full.mult), (fast.birth, full.birth)):
        assert np.array_equal(a, b)
    assert fast.report == full.report
    crossing = arrange(*synthetic.overlapping_spheres(subdivisions=1))
    assert crossing.report["faces_remeshed"] > 0
    assert clean_arrangement(crossing, settled=True).report == clean_arrangement(crossing).report
