"""The certificate: each check fails on the defect it names."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.certify import CHECKS, certify


def test_closed_sphere_passes(sphere):
    """A closed outward sphere passes every check, and the certificate is JSON."""
    c = certify(*sphere)
    assert c["ok"] and c["failed"] == [] and set(c["checks"]) == set(CHECKS)
    assert c["checks"]["components"]["shells"] == 1
    json.dumps(c)


def test_open_mesh_fails_edges(open_cube):
    """A cube missing a side fails the edge check and manifold3d."""
    c = certify(*open_cube)
    assert "edges_two_faces_opposite" in c["failed"] and "manifold3d" in c["failed"]


def test_inverted_fails_volume(inverted_sphere):
    """An inverted sphere fails the outward / positive volume check only."""
    assert certify(*inverted_sphere)["failed"] == ["outward_positive_volume"]


def test_flipped_patch_fails_edges(flipped_patch):
    """Inconsistent orientation is caught as edges used twice in the same direction."""
    c = certify(*flipped_patch)
    assert c["checks"]["edges_two_faces_opposite"]["edges_same_direction"] > 0


def _capped(V, F, offset):
    """Face 0's edge a -> b split at its midpoint m (moved by ``offset`` along the face's normal), the
    T-junction closed by the face (a, b, m): zero area when ``offset`` is 0 (V on a dyadic grid, so
    the midpoint is exact)."""
    V = np.round(V * 1024) / 1024
    a, b, c = F[0]
    n = np.cross(V[b] - V[a], V[c] - V[a])
    V = np.concatenate([V, [V[a] * 0.5 + V[b] * 0.5 + offset * n / np.linalg.norm(n)]])
    m = len(V) - 1
    return V, np.concatenate([F[1:], [[a, m, c], [m, b, c], [a, b, m]]])


def test_degenerate_face_fails(sphere):
    """A zero-area face (exactly collinear corners) is reported degenerate."""
    cert = certify(*_capped(*sphere, 0.0))
    assert "no_degenerate_faces" in cert["failed"]
    assert cert["checks"]["no_degenerate_faces"]["degenerate"] == 1


def test_tiny_face_of_nonzero_area_passes(sphere):
    """A face of area 1e-17 of the diagonal squared, far below any float tolerance but not zero, is not
    degenerate: its orientation is exact, and the certificate passes the mesh."""
    V, F = _capped(*sphere, 2.0**-50)
    cert = certify(V, F)
    assert cert["ok"], cert["failed"]
    assert cert["checks"]["no_degenerate_faces"]["min_area"] < 1e-15


def test_two_shells_counted():
    """Two disjoint spheres are two shells."""
    V, F = synthetic.concatenate(synthetic.icosphere(2), synthetic.icosphere(2, center=(3, 0, 0)))
    c = certify(V, F)
    assert c["ok"] and c["checks"]["components"]["shells"] == 2


def test_empty_fails():
    """An empty mesh fails, naming every check."""
    c = certify(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    assert not c["ok"] and c["failed"] == list(CHECKS)


# --- the fast edge check and shell count against their reference methods -----------------


def _face_components_bipartite(F, n):
    """The reference: components of the face–vertex graph, numbered by first face (scipy)."""
    import scipy.sparse
    import scipy.sparse.csgraph

    m = len(F)
    A = scipy.sparse.coo_matrix((np.ones(3 * m), (np.repeat(np.arange(m), 3), F.ravel())),
                                shape=(m, n)).tocsr()
    _, lab = scipy.sparse.csgraph.connected_components(scipy.sparse.bmat([[None, A], [A.T, None]]),
                                                       directed=False)
    _, first = np.unique(lab[:m], return_index=True)
    order = np.argsort(first)  # renumber components by their first face
    rename = np.empty(len(order), np.int64)
    rename[order] = np.arange(len(order))
    _, inv = np.unique(lab[:m], return_inverse=True)
    return len(order), rename[inv.ravel()]


def _mutations(rng):
    """Closed meshes and each kind of edge defect, several random draws of each."""
    S = synthetic.icosphere(2)
    two = synthetic.concatenate(S, synthetic.icosphere(1, center=(3, 0, 0)), synthetic.torus(n_major=12, n_minor=6))
    out = [("closed", *S), ("closed_three_shells", *two), ("cube", *synthetic.cube())]
    for k in range(4):
        V, F = two
        drop = rng.choice(len(F), size=1 + k, replace=False)
        out.append(("boundary", V, np.delete(F, drop, axis=0)))
        flip = F.copy()
        sel = rng.choice(len(F), size=1 + k, replace=False)
        flip[sel] = flip[sel, ::-1]
        out.append(("same_direction", V, flip))
        dup = np.concatenate([F, F[rng.choice(len(F), size=1 + k, replace=False)]])
        out.append(("duplicate_face", V, dup))
        f = F[rng.integers(len(F))]
        fin = np.concatenate([F, [[f[0], f[1], rng.integers(len(V))]]])  # a third face on an edge
        out.append(("non_manifold_edge", V, fin))
        rep = F.copy()
        j = rng.integers(len(F))
        rep[j, 1] = rep[j, 0]  # a face (a, a, c)
        out.append(("repeated_corner", V, rep))
        perm = rng.permutation(len(F))
        out.append(("closed_shuffled", V, np.roll(F[perm], rng.integers(3), axis=1)))
    return out


def test_fast_edge_check_agrees_with_counting(rng):
    """The half-edge pairing test passes exactly when every edge has two faces in opposite
    directions by the per-edge counts, on closed meshes and on every kind of defect."""
    from meshfix.extract.certify import _edge_check, _edge_counts, _half_edges_paired

    seen = set()
    for kind, V, F in _mutations(rng):
        F = np.ascontiguousarray(F, np.int64)
        fast = bool(_half_edges_paired(F, len(V)))
        ref = _edge_counts(F, len(V))
        assert fast == ref["ok"], kind
        assert fast == (kind.startswith("closed") or kind == "cube"), kind
        assert _edge_check(F, len(V))["ok"] == ref["ok"]
        if not fast:  # a failure reports the reference's detailed counts
            assert _edge_check(F, len(V)) == ref
        seen.add((kind, fast))
    assert {k for k, ok in seen if not ok} == {"boundary", "same_direction", "duplicate_face",
                                                "non_manifold_edge", "repeated_corner"}


def test_fast_edge_check_high_degree_vertex():
    """A fan with a vertex of degree 200 (above the insertion-sort bucket size) is checked
    the same way: the closed double cone passes, and with one face flipped it fails."""
    from meshfix.extract.certify import _edge_counts, _half_edges_paired

    k = 200
    ring = np.stack([np.cos(np.linspace(0, 2 * np.pi, k, endpoint=False)),
                     np.sin(np.linspace(0, 2 * np.pi, k, endpoint=False)), np.zeros(k)], 1)
    V = np.concatenate([ring, [[0, 0, 1], [0, 0, -1]]])
    i = np.arange(k)
    F = np.concatenate([np.stack([i, (i + 1) % k, np.full(k, k)], 1),
                        np.stack([(i + 1) % k, i, np.full(k, k + 1)], 1)])
    assert _half_edges_paired(F, len(V)) and _edge_counts(F, len(V))["ok"]
    assert certify(V, F)["ok"]
    F[5] = F[5, ::-1]
    assert not _half_edges_paired(F, len(V)) and not _edge_counts(F, len(V))["ok"]


@pytest.mark.parametrize("path", ["kernel", "numpy"])
def test_face_components_match_bipartite_graph(rng, path, monkeypatch):
    """Union-find shells (and, on small inputs, numpy's vertex components) equal the face–vertex
    graph's components, numbered by first face, on closed, broken and soup meshes (a soup's faces
    each form their own shell)."""
    from meshfix import topology
    from meshfix.extract.certify import face_components

    monkeypatch.setattr(topology, "NUMPY_MAX_FACES", 0 if path == "kernel" else 10**9)

    cases = [(V, F) for _, V, F in _mutations(rng)]
    cases.append(synthetic.soup(*synthetic.icosphere(1)))
    for V, F in cases:
        F = np.ascontiguousarray(F, np.int64)
        count, label = face_components(F, len(V))
        ref_count, ref_label = _face_components_bipartite(F, len(V))
        assert count == ref_count and np.array_equal(label, ref_label)
    V, F = synthetic.soup(*synthetic.icosphere(1))
    assert face_components(F, len(V))[0] == len(F)


def test_volumes_match_cross_product_formula(rng):
    """The one-cross-product volume equals Σ a·(b × c)/6 per shell (the divergence theorem)."""
    from meshfix.extract.certify import face_components, signed_volumes

    V, F = synthetic.concatenate(synthetic.icosphere(2), synthetic.icosphere(2, radius=0.5, center=(3, 0, 0)))
    V = V + rng.normal(scale=1e-3, size=V.shape)
    count, label = face_components(F, len(V))
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    ref = np.bincount(label, weights=np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0, minlength=count)
    assert np.allclose(signed_volumes(V, F, label, count), ref, rtol=1e-12, atol=0)


def test_out_of_range_faces_are_a_clear_error(sphere):
    """A face index beyond V is a MeshError, not a crash in compiled code."""
    import pytest

    from meshfix.errors import MeshError

    V, F = sphere
    with pytest.raises(MeshError, match="V has"):
        certify(V[:10], F)


def test_a_check_not_run_is_not_passed(monkeypatch):
    """A crossing check that did not run (here a face limit below the mesh's) proves nothing: the
    certificate is not ok and lists it in not_run and in failed, though every other check passed."""
    import functools

    import meshfix.extract.intersections as ix

    monkeypatch.setattr(ix, "crossing_check", functools.partial(ix.crossing_check, max_faces=10))
    c = certify(*synthetic.icosphere(2))
    assert not c["ok"]
    assert c["not_run"] == ["no_crossings"] and c["failed"] == ["no_crossings"]
    assert c["checks"]["no_crossings"]["run"] is False and "not run" in c["checks"]["no_crossings"]["reason"]


def test_crossings_are_found_on_a_large_mesh():
    """Two overlapping spheres of 81,920 faces each (163,840 in all, above the 150k faces where the
    check used to be skipped and counted as passed): the crossing check runs and fails, so the
    certificate is not ok, while every other check passes."""
    c = certify(*synthetic.overlapping_spheres(subdivisions=6))
    assert c["failed"] == ["no_crossings"] and c["not_run"] == []
    assert c["checks"]["no_crossings"]["crossing_pairs"] > 0


def test_faces_manifold3d_drops_fail_its_check(sphere, monkeypatch):
    """manifold3d may drop triangles it calls degenerate; then it did not accept our mesh as it is."""
    import manifold3d

    real = manifold3d.Manifold

    class Dropping:
        def __init__(self, mesh):
            self._m = real(mesh)

        def __getattr__(self, name):
            return getattr(self._m, name)

        def num_tri(self):
            return self._m.num_tri() - 1

    V, F = sphere
    assert certify(V, F)["checks"]["manifold3d"]["ok"]
    monkeypatch.setattr(manifold3d, "Manifold", Dropping)
    check = certify(V, F)["checks"]["manifold3d"]
    assert not check["ok"] and check["faces_kept"] == len(F) - 1
