"""Orientation pre-pass: consistent, outward faces; duplicates and twins merged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.extract.certify import certify
from meshfix.winding import winding_number
from meshfix.winding.orient import orient


def _closed_outward(V, F) -> bool:
    c = certify(V, F)["checks"]
    return c["edges_two_faces_opposite"]["ok"] and c["outward_positive_volume"]["ok"]


def test_clean_sphere_untouched(sphere):
    """A closed outward sphere comes back face for face, with nothing flipped."""
    V, F = sphere
    o = orient(V, F)
    assert np.array_equal(o.F, F)
    assert o.report["flipped_faces"] == 0 and not o.report["inverted"]
    json.dumps(o.report)


def test_inverted_mesh_is_flipped(inverted_sphere):
    """Every face of an inverted sphere is reversed and the input is reported inverted."""
    V, F = inverted_sphere
    o = orient(V, F)
    assert o.report["inverted"] and o.report["flipped_faces"] == len(F)
    assert _closed_outward(V, o.F)


def test_flipped_patch_is_made_consistent(flipped_patch):
    """After orientation w is 1 at the centre of a sphere with a flipped patch, and its edges pair up."""
    V, F = flipped_patch
    o = orient(V, F)
    assert 0 < o.report["flipped_faces"] < len(F) / 2
    assert _closed_outward(V, o.F)
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] == pytest.approx(1.0)


def test_soup_is_welded(sphere_soup):
    """An unwelded soup of a sphere becomes one closed outward patch on the same V."""
    V, F = sphere_soup
    o = orient(V, F)
    assert o.report["patches"] == 1 and o.report["closed_patches"] == 1
    assert o.F.max() < len(V)
    assert np.allclose(V[o.F], V[F])  # same triangles, only indices changed


def test_duplicates_removed(doubled_sphere):
    """Exactly duplicated faces are kept once (w = 1 inside, not 2)."""
    V, F = doubled_sphere
    o = orient(V, F)
    assert o.report["duplicates_removed"] == len(F) // 2
    assert len(o.F) == len(F) // 2
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] == pytest.approx(1.0)


def test_double_sided_sheet_is_merged(sphere):
    """A sphere whose every face has a reversed twin (w = 0 everywhere) is reduced to one outward copy."""
    V, F = sphere
    twin = np.concatenate([F, F[:, ::-1]])
    assert abs(winding_number(V, twin, [[0, 0, 0]], method="exact")[0]) < 1e-9
    o = orient(V, twin)
    assert o.report["merged_twins"] == len(F) and len(o.F) == len(F)
    assert _closed_outward(V, o.F)


def test_partition_twins_cancel():
    """Two closed cubes glued at a face, each given whole (the shared square twice, reversed: a wall
    between two rooms): w = 1 in both, and stays 1 once both copies of the wall are dropped, where
    keeping one copy would leave its edges with three faces and put a jump of 1 across it. The result
    is the closed box around both; the exact method keeps it and certifies."""
    from meshfix.pipeline import repair

    V, F = synthetic.cube()
    V2 = np.concatenate([V, V * [-1, 1, 1] + [1, 0, 0]])  # the mirror image across x = 0.5
    F2 = np.concatenate([F, F[:, ::-1] + len(V)])
    X = [[0, 0, 0], [1, 0, 0]]
    assert np.allclose(winding_number(V2, F2, X, method="exact"), 1)
    o = orient(V2, F2)
    assert o.report["cancelled_twins"] == 2 and o.report["merged_twins"] == 0
    assert len(o.F) == 2 * len(F) - 4 and _closed_outward(V2, o.F)
    assert np.allclose(winding_number(V2, o.F, X, method="exact"), 1)
    r = repair(V2, F2, method="exact")
    assert r.certified
    assert r.report["certificate"]["checks"]["outward_positive_volume"]["volume"] == pytest.approx(2.0)


def test_twins_with_a_free_rim_stay_one_sheet(sphere):
    """Reversed copies of a few faces of a closed sphere: the rim of their patch has one other face per
    edge, so dropping both copies would open a hole; one copy is kept (merged), as for a sheet."""
    V, F = sphere
    o = orient(V, np.concatenate([F, F[:5, ::-1]]))
    assert o.report["merged_twins"] == 5 and o.report["cancelled_twins"] == 0
    assert len(o.F) == len(F) and _closed_outward(V, o.F)


def test_open_inverted_patch_is_flipped(holey_sphere):
    """An inverted sphere with holes is flipped by the sign of its own winding number."""
    V, F = synthetic.invert(*holey_sphere)
    o = orient(V, F)
    assert o.report["closed_patches"] == 0 and o.report["inverted"]
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] > 0.5


def test_each_shell_outward(inner_shell):
    """Nested and separate closed shells are each oriented outward (so w > 1/2 is their union)."""
    apart = synthetic.concatenate(synthetic.icosphere(2),
                                  synthetic.invert(*synthetic.icosphere(2, center=(3, 0, 0))))
    for (V, F), Q in ((inner_shell, [[0, 0, 0], [0.75, 0, 0]]), (apart, [[0, 0, 0], [3, 0, 0]])):
        o = orient(V, F)
        assert o.report["closed_patches"] == 2
        assert winding_number(V, o.F, Q, method="exact").min() > 0.5


def test_degenerate_faces_dropped(sphere):
    """Faces with a repeated corner are dropped and counted."""
    V, F = sphere
    o = orient(V, np.concatenate([F, [[0, 0, 1], [2, 3, 3]]]))
    assert o.report["degenerate_dropped"] == 2 and len(o.F) == len(F)


def test_bad_input_raises():
    """Malformed faces raise MeshError, not a numpy error."""
    with pytest.raises(MeshError):
        orient(np.zeros((3, 3)), [[0, 1, 5]])


def _cylinder_sheet(n=40, arc=2.0):
    u, v = np.meshgrid(np.linspace(0, arc, n), np.linspace(0, 1, n), indexing="ij")
    V = np.stack([np.cos(u), np.sin(u), v], -1).reshape(-1, 3)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    return V, np.concatenate([np.stack([i, i + n, i + 1], 1), np.stack([i + 1, i + n, i + n + 1], 1)])


@pytest.mark.parametrize("case", ["holey", "holey_inverted", "sheet_out", "sheet_in", "flat_out", "flat_in"])
def test_boundary_score_agrees_with_libigl(case, monkeypatch):
    """The boundary-only winding score used for large open patches (cones over the holes for the
    enclosed volume, Ω mod 4π from the boundary otherwise) orients every patch as libigl's winding
    number does: holey spheres either way round, curved and flat open sheets either way round."""
    import meshfix.winding.orient as om

    V, F = {
        "holey": lambda: synthetic.with_holes(*synthetic.icosphere(3)),
        "holey_inverted": lambda: synthetic.invert(*synthetic.with_holes(*synthetic.icosphere(3))),
        "sheet_out": lambda: _cylinder_sheet(),
        "sheet_in": lambda: (lambda V, F: (V, F[:, ::-1]))(*_cylinder_sheet()),
        "flat_out": lambda: _cylinder_sheet(arc=0.3),
        "flat_in": lambda: (lambda V, F: (V, F[:, ::-1]))(*_cylinder_sheet(arc=0.3)),
    }[case]()
    want = om.orient(V, F)
    monkeypatch.setattr(om, "LARGE_PATCH", 10)
    got = om.orient(V, F)
    assert np.array_equal(got.F, want.F)
    assert got.report == want.report


def test_weld_matches_numpy_unique_with_signed_zeros():
    """Welding by one lexsort groups exactly the rows np.unique(axis=0) groups, -0.0 with 0.0
    included, and each vertex maps to the first of its group."""
    from meshfix.winding.orient import _first_of_equal_rows

    rng = np.random.default_rng(5)
    V = rng.integers(-2, 3, size=(500, 3)).astype(np.float64) * 0.5
    V[rng.random(500) < 0.2, 0] *= -1.0  # some -0.0 among the zeros
    rep, n = _first_of_equal_rows((V + 0.0).view(np.uint64))
    _, first, inv = np.unique(V, axis=0, return_index=True, return_inverse=True)
    assert n == len(first)
    assert np.array_equal(rep, first[inv.ravel()])


def _reference_patches(G, n):
    """The sparse-matrix walk the compiled one replaced (one argsort of the edge keys, a CSR
    adjacency with sorted neighbours, breadth-first in face order), kept here as the oracle."""
    import scipy.sparse

    m = len(G)
    D = G[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    face = np.repeat(np.arange(m), 3)
    key = D.min(axis=1) * n + D.max(axis=1)
    fwd = D[:, 0] < D[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.concatenate([[True], ks[1:] != ks[:-1]]))
    count = np.diff(np.append(start, len(ks)))
    two = start[count == 2]
    a, b = order[two], order[two + 1]
    rel = (fwd[a] == fwd[b]).astype(np.int64)
    fa, fb = face[a], face[b]
    A = scipy.sparse.coo_matrix((np.concatenate([rel, rel]) + 1, (np.concatenate([fa, fb]), np.concatenate([fb, fa]))),
                                shape=(m, m)).tocsr()
    rel_csr = A.data.astype(np.int64) - 1
    flip = np.zeros(m, np.int64)
    patch = -np.ones(m, np.int64)
    conflict = []
    for s in range(m):
        if patch[s] >= 0:
            continue
        p = len(conflict)
        conflict.append(0)
        patch[s], queue, head = p, [s], 0
        while head < len(queue):
            f = queue[head]
            head += 1
            for e in range(A.indptr[f], A.indptr[f + 1]):
                g, want = A.indices[e], flip[f] ^ rel_csr[e]
                if patch[g] < 0:
                    patch[g], flip[g] = p, want
                    queue.append(g)
                elif flip[g] != want:
                    conflict[p] = 1
    per_half = np.zeros(3 * m, bool)
    per_half[a] = per_half[b] = True
    open_face = ~per_half.reshape(m, 3).all(axis=1)
    closed = np.bincount(patch, weights=open_face, minlength=len(conflict)) == 0
    return flip.astype(bool), patch, len(conflict), int(sum(conflict)), closed, open_face


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("case", ["flipped_patch", "inverted_part", "open_random_flips", "non_manifold", "moebius",
                                  "shuffled_shells"])
def test_compiled_walk_matches_reference(case, compiled):
    """The compiled pairing and walk (large inputs), and the numpy pairing with a Python walk
    (small ones), give the same flips, patch labels, conflicts, closed patches
    and open faces as the sparse-matrix walk it replaced, on flipped patches, an inverted part,
    open patches with random face flips, non-manifold edges (three faces on one edge, a fin) and
    a non-orientable strip, and consistent shells in shuffled face order (where no face flips, the
    small path's patches are components, numbered by first face as the walk's seeds are); and orient()
    then reports the same dedup counts as np.unique."""
    from meshfix.winding.orient import _area_and_det, _area_and_det_numpy, _orient_patches

    rng = np.random.default_rng(11)
    if case == "flipped_patch":
        V, F = synthetic.flip_patch(*synthetic.icosphere(2), center=(1, 0, 0), radius=0.6)
    elif case == "inverted_part":
        V, F = synthetic.concatenate(synthetic.icosphere(2), synthetic.invert(*synthetic.icosphere(2, center=(3, 0, 0))))
    elif case == "open_random_flips":
        V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=5, rng=rng)
        F = F.copy()
        pick = rng.random(len(F)) < 0.3
        F[pick] = F[pick][:, ::-1]
    elif case == "non_manifold":
        V, F = synthetic.icosphere(2)
        a, b = F[0, 0], F[0, 1]
        V = np.concatenate([V, [[2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0]]])
        n = len(V)
        F = np.concatenate([F, [[a, b, n - 3], [b, a, n - 2], [a, n - 1, F[5, 2]]]])  # 4 faces on ab, a fin
    elif case == "shuffled_shells":
        V, F = synthetic.concatenate(
            synthetic.icosphere(1), synthetic.invert(*synthetic.icosphere(1, center=(3, 0, 0))),
            synthetic.cube(center=(0, 3, 0)), synthetic.with_holes(*synthetic.icosphere(2, center=(0, 0, 3)), rng=rng))
        F = F[rng.permutation(len(F))]
    else:
        k = 30
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        V = np.concatenate([np.stack([np.cos(t) * (1 + s * np.cos(t / 2)), np.sin(t) * (1 + s * np.cos(t / 2)),
                                      s * np.sin(t / 2)], 1) for s in (-0.3, 0.3)])
        i = np.arange(k)
        j = (i + 1) % k
        # the last quad joins bottom to top: a Möbius strip, non-orientable
        top_j = np.where(j == 0, 0, k + j)
        bot_j = np.where(j == 0, k, j)
        F = np.concatenate([np.stack([i, bot_j, k + i], 1), np.stack([k + i, bot_j, top_j], 1)])
    F = np.asarray(F, np.int64)
    got = _orient_patches(F, len(V), compiled=compiled)
    want = _reference_patches(F, len(V))
    for g, w in zip(got, want):
        assert np.array_equal(np.asarray(g), np.asarray(w))
    if case == "moebius":
        assert got[3] == 1
    if case == "non_manifold":
        assert not got[4].all()
    c = V.mean(0)
    area, det = _area_and_det(V, F, c)
    a2, d2 = _area_and_det_numpy(V, F, c)
    assert np.array_equal(area, a2) and np.array_equal(det, d2)  # small inputs: the same figures
    P0, P1, P2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    assert np.allclose(area, 0.5 * np.linalg.norm(np.cross(P1 - P0, P2 - P0), axis=1), rtol=1e-14, atol=0)
    assert np.allclose(det, np.einsum("ij,ij->i", P0 - c, np.cross(P1 - c, P2 - c)), rtol=1e-12, atol=1e-15)
    # duplicates and reversed twins are counted as np.unique groups them
    Fd = np.concatenate([F, F[:7], F[7:12, ::-1], F[12:14, [1, 2, 0]]])
    o = orient(V, Fd)
    _, inv = np.unique(np.sort(Fd, axis=1), axis=0, return_inverse=True)
    assert o.report["duplicates_removed"] + o.report["merged_twins"] == len(Fd) - inv.max() - 1
    assert o.report["merged_twins"] == 5
