"""The certificate's crossing check when it reuses the exact arrangement's proof (issue 10, round 2)."""

from __future__ import annotations

import numpy as np

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.exact.surface import exact_surface
from meshfix.extract.intersections import Disjoint, crossing_check, crossing_pairs
from meshfix.pipeline import repair


def _spike(V, F, f, depth=0.3):
    """A triangle through face f of (V, F), pointing along its normal: crosses it and nothing else far away."""
    a, b, c = V[F[f]]
    g = (a + b + c) / 3
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    t = 0.05 * (b - a) / np.linalg.norm(b - a)
    return np.array([g - depth * n, g + depth * n + t, g + depth * n - t])


def test_proof_still_catches_a_fill_through_a_kept_face():
    """With the kept faces proven disjoint, a further face that pierces one of them is still found,
    and the exact test ran on fewer faces than the mesh has."""
    V, F = synthetic.icosphere(3)
    X = _spike(V, F, 17)
    V2 = np.concatenate([V, X])
    F2 = np.concatenate([F, [[len(V), len(V) + 1, len(V) + 2]]])
    out = crossing_check(V2, F2, disjoint=Disjoint(corners=V[F]))
    assert out["proven_faces"] == len(F) and out["tested_faces"] < len(F2)
    assert not out["ok"] and [17, len(F)] in out["first_pairs"]
    assert out["crossing_pairs"] == len(crossing_pairs(V2, F2))


def test_proof_that_does_not_hold_is_not_used_for_two_kept_faces():
    """Two kept faces that cross are caught: a claim whose corners are not the mesh's as written
    (here one sphere moved into the other after the claim was made) is ignored and every pair is tested."""
    a = synthetic.icosphere(2)
    b = synthetic.icosphere(2, center=(3.0, 0, 0))
    V, F = synthetic.concatenate(a, b)
    claim = Disjoint(corners=V[F])  # true for the separated spheres
    Vm = V.copy()
    Vm[len(a[0]):, 0] -= 2.3  # now they overlap
    out = crossing_check(Vm, F, disjoint=claim)
    assert out["proven_faces"] == 0 and out["tested_faces"] == len(F)
    assert not out["ok"] and out["crossing_pairs"] == len(crossing_pairs(Vm, F)) > 0


def test_proof_is_not_used_across_split_vertices():
    """Where two vertices of the proven faces share a position (a sheet split), index sharing differs
    from the welded mesh the proof was made on, so the claim is set aside and every pair is tested."""
    V, F = synthetic.icosphere(2)
    Vs = np.concatenate([V, V[F[0, :1]]])
    Fs = F.copy()
    Fs[0, 0] = len(V)  # same corners, one of them now a distinct vertex
    out = crossing_check(Vs, Fs, disjoint=Disjoint(corners=V[F]))
    assert out["proven_faces"] == 0 and out["tested_faces"] == len(Fs)
    assert out["crossing_pairs"] == len(crossing_pairs(Vs, Fs))


def test_pipeline_proof_only_without_remeshing_and_matches_full_check():
    """exact_surface hands on a proof only when its arrangement found no crossing; on a holey sphere the
    certificate then tests a part of the mesh and agrees with the full check; on crossing input there is none."""
    V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=3, rng=np.random.default_rng(3))
    res = exact_surface(V, F)
    assert res.disjoint is not None
    k = res.report["kept"]["faces"]
    assert np.array_equal(res.V[res.F[:k]], res.disjoint.corners)
    r = repair(V, F, method="exact")
    entry = r.report["certificate"]["checks"]["no_crossings"]
    assert r.certified and entry["proven_faces"] == r.report["kept"]["faces"]
    assert entry["tested_faces"] < len(r.F)
    assert certify(r.V, r.F)["checks"]["no_crossings"]["ok"]
    Vo, Fo = synthetic.overlapping_spheres(subdivisions=2)
    assert exact_surface(Vo, Fo).disjoint is None
