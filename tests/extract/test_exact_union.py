"""Many closed shells: manifold3d's union of the input's own triangles (issue 16.6)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.exact.union import shells_union
from meshfix.extract.intersections import crossing_pairs
from meshfix.pipeline import repair


def _cgal_union_volume(V, F) -> float:
    import igl.copyleft.cgal

    VO, FO, _ = igl.copyleft.cgal.mesh_boolean(V, F, np.zeros((0, 3)), np.zeros((0, 3), np.int64), "union")
    return float(certify(np.asarray(VO), np.asarray(FO, np.int64))["checks"]["outward_positive_volume"]["volume"])


def test_ten_tori_union_keeps_the_input_triangles():
    """Ten overlapping closed tori: ``exact`` takes manifold3d's union; it is certified (the exact
    no-crossing test ran on the output as written), its volume is CGAL's exact union volume to 1e-9,
    every output face lies on the input face it names (plane distance ≤ 1e-12 of the diagonal, inside
    its corners), and every output face made of input vertices is its input face, bit for bit."""
    import manifold3d

    if not hasattr(manifold3d, "ExecutionContext"):  # 3.0 (tested; 3.5.5 and 4.0 keep them) names one triangle of a coplanar pair for both
        pytest.skip("this manifold3d does not keep face ids within the tori's planar quads; the union is declined")
    V, F = synthetic.torus_assembly(10, spread=3.0, rng=np.random.default_rng(5))
    r = repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    ext = r.report["extraction"]
    assert ext["shells_union"] == {"applied": True, "reason": None}
    assert ext["arrangement"]["shells"] == 10 and len(crossing_pairs(V, F)) > 100
    nc = r.report["certificate"]["checks"]["no_crossings"]
    assert "skipped" not in nc and nc["crossing_pairs"] == 0
    assert r.report["certificate"]["checks"]["outward_positive_volume"]["volume"] == pytest.approx(
        _cgal_union_volume(V, F), rel=1e-9)

    res, why = shells_union(V, F)
    assert why == ""
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    A, B, C = (V[F[res.birth, k]] for k in range(3))  # (m, 3) each: the birth face's corners
    n = np.cross(B - A, C - A)
    n /= np.linalg.norm(n, axis=1)[:, None]
    X = res.V[res.F]  # (m, 3, 3)
    assert np.abs(np.einsum("mkj,mj->mk", X - A[:, None], n)).max() <= 1e-12 * diag
    for P, Q in ((A, B), (B, C), (C, A)):  # inside each edge of the birth face, up to rounding
        side = np.einsum("mkj,mj->mk", X - P[:, None], np.cross(n, Q - P))  # >= 0 on the inner side
        assert side.min() >= -1e-12 * diag * diag
    index = {tuple(p): i for i, p in enumerate(V.tolist())}
    old = np.array([index.get(tuple(p), -1) for p in res.V.tolist()])
    whole = (old[res.F] >= 0).all(axis=1)
    assert whole.sum() > 0.3 * len(res.F)
    assert (np.sort(old[res.F[whole]], axis=1) == np.sort(F[res.birth[whole]], axis=1)).all()


def test_union_declines_what_it_cannot_take():
    """manifold3d's union applies only to shells that are closed, positive and cross only one another:
    a shell crossing itself (a spindle torus), a cavity (an inward inner sphere) and one shell are
    declined, with the reason (which ``repair`` reports in ``extraction.shells_union``)."""
    V, F = synthetic.concatenate(synthetic.torus(0.3, 0.5, 24, 12), synthetic.icosphere(2, center=(0.6, 0, 0)))
    res, why = shells_union(V, F)
    assert res is None and "crosses itself" in why

    outer, inner = synthetic.icosphere(2), synthetic.icosphere(2, radius=0.5, center=(0.6, 0, 0))
    V, F = synthetic.concatenate(outer, (inner[0], inner[1][:, ::-1]))
    res, why = shells_union(V, F)
    assert res is None and "negative volume" in why

    V, F = synthetic.icosphere(2)
    assert shells_union(V, F) == (None, "one shell")


def test_union_slivers_are_kept_and_certified():
    """Two cubes whose tops are 1e-9 apart: manifold3d's union leaves thin slivers where the
    intersection curves nearly meet the edges. They have nonzero area, so the degenerate-face step
    keeps them as they are (no vertex moves; counted as small faces), and the union certifies, each
    face on the input face it names."""
    V, F = synthetic.cube()
    V2 = np.concatenate([V, V + [0.5, 0.5, 1e-9]])
    F2 = np.concatenate([F, F + len(V)])
    res, why = shells_union(V2, F2)
    assert why == ""
    done = res.report["cleanup"]["arrangement"]
    assert done["small_faces"] > 0 and done["left"] == 0 and done["rounding_merges"] == 0
    cert = certify(res.V, res.F, reference=(V2, F2, len(res.F)))
    assert cert["ok"], cert["failed"]
    assert (res.birth >= 0).all()
    r = repair(V2, F2, method="exact")
    assert r.certified and r.report["extraction"]["shells_union"]["applied"]
    assert r.report["output"]["face_source"]["max_off_plane"] <= 1e-15


@pytest.mark.parametrize("dz", [1e-13, 3e-14])
def test_union_that_moves_points_off_their_planes_is_declined(dz):
    """Two cubes, the second's bottom dz above the first's: manifold3d merges the intersection points
    within its precision (1e-12 at the finest) with the first cube's edge, which moves them off the
    second cube's bottom plane. The union is declined with the reason, the exact arrangement does it,
    and every kept corner lies on its source face's plane (issue 21: within 1e-15 of the diagonal)."""
    V, F = synthetic.cube()
    V2 = np.concatenate([V, V + [0.5, 0.5, dz]])
    F2 = np.concatenate([F, F + len(V)])
    res, why = shells_union(V2, F2)
    assert res is None and "off their faces' planes" in why
    r = repair(V2, F2, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["extraction"]["shells_union"] == {"applied": False, "reason": why}
    assert r.report["output"]["face_source"]["max_off_plane"] <= 1e-15


def _joined_spheres(second_radius=1.0, flip=False):
    """Two overlapping spheres, the second's nearest vertex moved onto the first's (one shell, by
    that shared vertex, that crosses itself), the second reversed when ``flip`` (then its winding
    number is -1 where it pokes out of the first), and a third sphere crossing them."""
    A = synthetic.icosphere(2)
    VB, FB = synthetic.icosphere(2, radius=second_radius, center=(0.8, 0, 0))
    FB = FB[:, ::-1] if flip else FB
    d = np.linalg.norm(A[0][:, None] - VB[None], axis=2)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    FB = FB + len(A[0])
    FB[FB == j + len(A[0])] = i
    shell = (np.concatenate([A[0], VB]), np.concatenate([A[1], FB]))
    return synthetic.concatenate(shell, synthetic.icosphere(2, center=(0.4, 0.9, 0)))


def test_a_shell_that_crosses_itself_is_resolved_by_its_own_union(monkeypatch):
    """A shell that crosses itself, with w >= 0, beside another shell: libigl's union of that shell
    alone resolves it, then manifold3d unites the shells: the volume is CGAL's union of the whole to
    1e-9, it certifies against the input, and every output face names an input face it lies on.
    (The share rule, :data:`OWN_SHARE`, is about cost only: set to 1 here, where the shell's own
    pairs are about half.) Reversed, the second sphere makes w = -1 where it pokes out: declined."""
    from meshfix.extract.exact import union

    monkeypatch.setattr(union, "OWN_SHARE", 1.0)
    V, F = _joined_spheres()
    res, why = shells_union(V, F)
    assert why == "", why
    assert res.report["arrangement"]["shells"] == 2
    cert = certify(res.V, res.F, reference=(V, F, len(res.F)))
    assert cert["ok"], cert["failed"]
    assert cert["checks"]["outward_positive_volume"]["volume"] == pytest.approx(_cgal_union_volume(V, F), rel=1e-9)
    assert (res.birth >= 0).all() and res.birth.max() < len(F)

    V, F = _joined_spheres(0.5, flip=True)
    res, why = shells_union(V, F)
    assert res is None and "negative somewhere" in why


def test_a_shell_with_many_own_crossings_is_left_to_the_whole_union():
    """When a shell's own crossing pairs are a large share of all (here about half), resolving it
    alone would cost about what the one CGAL union of the whole does: declined, as before."""
    V, F = _joined_spheres()
    res, why = shells_union(V, F)
    assert res is None and "crosses itself" in why
