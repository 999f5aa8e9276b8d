"""The certificate's winding agreement (meshfix.extract.agreement): the screening by the faces that
differ from the input's gives the unscreened check's counts, passes a fill on the sheet and fails a
balloon (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.agreement import face_difference, winding_agreement
from meshfix.extract.contacts import position_groups
from meshfix.extract.exact.holes import hole_loops
from meshfix.winding import winding_number


def _filled(apex_offset: float):
    """A unit sphere with one hole, and the same with the hole closed by a cone: its apex at the
    hole's centre pushed out by ``apex_offset`` (0: nearly on the sheet; 1.5: a balloon)."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0]], 0.4)
    V, F = V[np.unique(F)], np.searchsorted(np.unique(F), F)
    loop = hole_loops(F)[0]
    c = V[loop].mean(axis=0)
    apex = c + apex_offset * c / np.linalg.norm(c)
    VO = np.vstack([V, apex])
    a, b = loop[0], loop[1]
    runs_ab = bool(((F == a) & (np.roll(F, -1, axis=1) == b)).any())  # the mesh's half-edge a -> b
    nxt = np.roll(loop, -1)
    # the fan runs each loop edge the other way
    fan = np.stack([nxt, loop] if runs_ab else [loop, nxt], axis=1)
    FO = np.vstack([F, np.column_stack([fan, np.full(len(loop), len(V))])])
    return VO, FO, V, F


@pytest.mark.parametrize("offset, ok", [(0.0, True), (1.5, False)])
def test_screened_agreement_counts_as_unscreened(offset, ok):
    """Invariant: screening changes which samples are classified, not the count of disagreeing
    ones; a fill near the sheet passes, a balloon fails, and the screen classifies only a few
    samples (the rest are proven to agree)."""
    VO, FO, V, F = _filled(offset)
    fast = winding_agreement(VO, FO, V, F, len(F))
    full = winding_agreement(VO, FO, V, F, len(F), screen=False)
    keys = ("ok", "disagreeing", "output_inside_input_outside", "output_outside_input_inside")
    assert [fast[k] for k in keys] == [full[k] for k in keys]
    assert fast["ok"] is ok and full["ok"] is ok
    assert fast["inside_by"] == "screen" and full["inside_by"] == "sums"
    assert fast["faces_differing"] == len(FO) - len(F)
    assert fast["classified"] < full["classified"] == full["samples"]
    if not ok:
        assert fast["output_inside_input_outside"] > 0.01 * fast["samples"]


def test_same_faces_need_no_sample():
    """An output with the input's faces (renumbered, corners rotated) agrees with no sample classified."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(2), [[0, 0, 1]], 0.5)
    perm = np.random.default_rng(0).permutation(len(V))
    inv = np.argsort(perm)
    W, G = V[perm], np.roll(inv[F], 1, axis=1)[::-1]
    a = winding_agreement(W, G, V, F)
    assert a["ok"] and a["faces_differing"] == 0 and a["classified"] == 0 and a["disagreeing"] == 0


def test_face_difference_is_the_difference_of_winding_numbers(rng):
    """w of the difference soup equals w_out − w_in at random points, with a reversed face, a
    duplicated face and a missing face."""
    V, F = synthetic.icosphere(1)
    G = F.copy()
    G[3] = G[3, ::-1]
    G = np.vstack([np.delete(G, 7, axis=0), G[:2]])
    P, D = face_difference(V, G, V, F)
    assert len(D) == 2 + 1 + 2  # the reversed face twice, the missing one reversed, two extra
    Q = rng.uniform(-1.5, 1.5, (200, 3))
    w = winding_number(V, G, Q, method="exact") - winding_number(V, F, Q, method="exact")
    assert np.allclose(winding_number(P, D, Q, method="exact"), w, atol=1e-9)


def test_position_groups_match_numpy_unique(rng):
    """The grouping by hash gives np.unique's groups (up to their order), with -0.0 and 0.0 one
    position as the callers pass them (+ 0.0)."""
    X = (rng.integers(-2, 3, (400, 3)) * rng.choice([1.0, 0.5, -0.0], (400, 3))) + 0.0
    P, inv, cnt = position_groups(X)
    Pu, invu, cntu = np.unique(X, axis=0, return_inverse=True, return_counts=True)
    assert np.array_equal(P[inv], X) and len(P) == len(Pu)
    order = np.lexsort(P.T[::-1])
    assert np.array_equal(P[order], Pu) and np.array_equal(cnt[order], cntu)


@pytest.mark.parametrize("limit", [0.25, 2.0])
def test_numpy_screen_is_the_kernels(monkeypatch, rng, limit):
    """The screen's bound in numpy (few balls) says what the compiled loop says, sample for sample,
    with samples inside balls, near them and far away."""
    from meshfix.extract import agreement

    P, D = synthetic.icosphere(2)
    Q = np.concatenate([rng.normal(size=(3000, 3)) * s for s in (0.3, 1.0, 3.0)])
    answers = []
    for most in (10**9, -1):  # numpy, then the kernel
        monkeypatch.setattr(agreement, "NUMPY_MAX_BALLS", most)
        answers.append(agreement._screen(P, D, Q, limit))
    assert answers[0].dtype == bool and 0 < answers[0].sum() < len(Q)
    np.testing.assert_array_equal(answers[0], answers[1])


def test_bound_skipped_where_it_proves_nothing(monkeypatch):
    """Every face of a sphere re-triangulated at its centroid (D all over it), with two small
    tetrahedra, the same in both, stretching the box to ±2.2: the probe finds the bound proving
    almost no sample (3%), so w_D decides every sample, and the check's figures are those of the
    bound computed at every sample (it drops samples, and w_D the same ones)."""
    from meshfix.extract import agreement

    V, F = synthetic.icosphere(1)
    k = len(V) + np.arange(len(F))
    VO = np.vstack([V, V[F].mean(axis=1)])
    FO = np.concatenate([np.stack([F[:, j], F[:, (j + 1) % 3], k], axis=1) for j in range(3)])
    tet_V = 0.05 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    tet_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    for corner in (2.2, -2.2):
        F, V = np.concatenate([F, tet_F + len(V)]), np.vstack([V, tet_V + corner])
        FO, VO = np.concatenate([FO, tet_F + len(VO)]), np.vstack([VO, tet_V + corner])
    P, D = face_difference(VO, FO, V, F)
    assert len(D) == 4 * 80
    Q = np.random.default_rng(0).uniform(-2.2, 2.2, (4096, 3))
    assert len(agreement._screened(P, D, Q)) == len(Q)
    monkeypatch.setattr(agreement, "RAY_MIN_DIFFER", 10**9)  # the screen's path, not the rays'
    skipped = winding_agreement(VO, FO, V, F)
    monkeypatch.setattr(agreement, "SCREEN_SKIP", 2.0)  # never skipped
    assert len(agreement._screened(P, D, Q)) < 0.99 * len(Q)
    bounded = winding_agreement(VO, FO, V, F)
    assert skipped == bounded and skipped["ok"] and skipped["disagreeing"] == 0
    assert skipped["inside_by"] == "screen"
    monkeypatch.setattr(agreement, "RAY_MIN_DIFFER", 0)
    rays = winding_agreement(VO, FO, V, F)
    assert rays["inside_by"] == "rays" and rays["ok"] and rays["disagreeing"] == 0


@pytest.mark.parametrize("offset, ok", [(0.0, True), (1.5, False)])
def test_rays_and_cones_count_as_unscreened(monkeypatch, offset, ok):
    """Invariant: the insides by ray crossings and the input's cones (the path of many faces that
    differ) give the unscreened check's counts: the balloon still fails, the fill on the sheet passes."""
    from meshfix.extract import agreement

    VO, FO, V, F = _filled(offset)
    monkeypatch.setattr(agreement, "RAY_MIN_DIFFER", 0)
    rays = winding_agreement(VO, FO, V, F, len(F))
    full = winding_agreement(VO, FO, V, F, len(F), screen=False)
    keys = ("ok", "disagreeing", "output_inside_input_outside", "output_outside_input_inside")
    assert [rays[k] for k in keys] == [full[k] for k in keys]
    assert rays["ok"] is ok and rays["inside_by"] == "rays"
    if not ok:
        assert rays["output_inside_input_outside"] > 0.01 * rays["samples"]


def test_rays_on_a_closed_input_sum_nothing(monkeypatch):
    """A closed input (no singular edge: no cones) and an output missing one of its two shells: the
    ray counts alone decide every sample, and the lost shell's volume disagrees."""
    from meshfix.extract import agreement

    V1, F1 = synthetic.icosphere(2)
    V = np.vstack([V1, V1 * 0.5 + [3.0, 0, 0]])
    F = np.vstack([F1, F1 + len(V1)])
    monkeypatch.setattr(agreement, "RAY_MIN_DIFFER", 0)
    same = winding_agreement(V, F, V, F[::-1])
    lost = winding_agreement(V1, F1, V, F)
    full = winding_agreement(V1, F1, V, F, screen=False)
    assert same["ok"] and same["disagreeing"] == 0
    assert lost["classified"] == 0 and lost["inside_by"] == "rays" and not lost["ok"]
    assert lost["disagreeing"] == full["disagreeing"] == lost["output_outside_input_inside"] > 0


def test_capped_chain_is_closed_and_its_cones_give_w(rng):
    """The input closed by its cones has every edge's net multiplicity zero, and w_F = w_(F ∪ C) − w_C,
    on a mesh with two holes, a reversed face and a duplicated one."""
    from meshfix.extract.agreement import capped_chain
    from meshfix.winding import singular_edges

    V, F = synthetic.remove_faces(*synthetic.icosphere(2), [[1, 0, 0], [0, 0, 1]], 0.5)
    F = np.vstack([F, F[:1]])
    F[5] = F[5, ::-1]
    P, G, weight, C = capped_chain(V, F)
    E, m = singular_edges(np.repeat(G, weight, axis=0))
    assert len(E) == 0
    Q = rng.uniform(-1.5, 1.5, (300, 3))
    w = winding_number(P, np.repeat(G, weight, axis=0), Q, method="exact")
    assert np.allclose(w, np.rint(w), atol=1e-9)
    assert np.allclose(w - winding_number(P, C, Q, method="exact"), winding_number(V, F, Q, method="exact"),
                       atol=1e-9)
