"""Touching shells, fins and duplicated faces on a hole's border: the exact output is a certified manifold."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.exact.manifold_split import cancelling_faces, nonmanifold_edge_count
from meshfix.pipeline import repair
from meshfix.winding import singular_edges

CONTACTS = {
    "face": ([[0, 0, 0], [1, 0, 0]], [1, 1]),
    "face_patch": ([[0, 0, 0], [0.75, 0.25, 0.25]], [1, 0.5]),
    "face_offset": ([[0, 0, 0], [1, 0.5, 0.5]], [1, 1]),
    "edge": ([[0, 0, 0], [1, 1, 0]], [1, 1]),
    "edge_part": ([[0, 0, 0], [1, 1, 0.5]], [1, 1]),
    "vertex": ([[0, 0, 0], [1, 1, 1]], [1, 1]),
    "four_around_edge": ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [1, 1, 1, 1]),
    "checkerboard": ([[0, 0, 0], [1, 1, 0], [1, 0, 1], [0, 1, 1]], [1, 1, 1, 1]),
    "inside_touching_a_wall": ([[0, 0, 0], [0.25, 0, 0]], [1, 0.5]),
    "face_and_edge": ([[0, 0, 0], [1, 0, 0], [0, 1, 1]], [1, 1, 1]),
    "face_patch_and_vertex": ([[0, 0, 0], [0.75, 0.25, 0.25], [1, 1, 1]], [1, 0.5, 1]),
    "overlap_and_edge": ([[0, 0, 0], [0.5, 0.3, 0.2], [1, -1, 0]], [1, 1, 1]),
}


def _boxes(centers, sizes, *, open_first: bool):
    Vs, Fs, n = [], [], 0
    for i, (c, s) in enumerate(zip(centers, sizes, strict=True)):
        V, F = synthetic.cube(size=s, center=c)
        if open_first and i == 0:
            F = F[V[F].mean(axis=1)[:, 0] > -0.49]  # the side x = -1/2, away from every contact
        Vs.append(V)
        Fs.append(F + n)
        n += len(V)
    return np.concatenate(Vs), np.concatenate(Fs)


def _union_volume(centers, sizes) -> float:
    import manifold3d

    parts = [manifold3d.Manifold.cube([s, s, s], center=True).translate(c)
             for c, s in zip(centers, sizes, strict=True)]
    return manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add).volume()


@pytest.mark.parametrize("open_first", [False, True], ids=["closed", "one_side_open"])
@pytest.mark.parametrize("name", sorted(CONTACTS))
def test_touching_boxes_are_a_certified_manifold_of_the_union_volume(name, open_first):
    """Boxes that touch along a face patch, an edge or a vertex, without crossing (closed, or the first
    with a side open, so that the labelled path and its fill run): exact, certified (every edge has
    two opposite faces, after splitting touching edges and vertices into sheets or cancelling shared
    face pairs), every input face kept in part or dropped as an inner wall, and the volume of
    manifold3d's union of the boxes."""
    centers, sizes = CONTACTS[name]
    V, F = _boxes(centers, sizes, open_first=open_first)
    r = repair(V, F, method="exact")
    assert r.report["method"] == "exact"
    assert r.certified, r.report["certificate"]["failed"]
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    assert abs(vol - _union_volume(centers, sizes)) <= 1e-9 * vol
    assert nonmanifold_edge_count(r.F) == 0 and len(singular_edges(r.F)[0]) == 0


def _holey_sphere():
    V, F = synthetic.icosphere(3)
    hole = np.linalg.norm(V[F].mean(axis=1) - [0, 0, 1], axis=1) < 0.3
    return V, F[~hole]


def _area(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()


def test_cancelling_faces():
    """A face and its reverse cancel; a face alone, or two copies the same way round, do not."""
    F = np.array([[0, 1, 2], [2, 1, 0], [1, 2, 3], [1, 2, 3], [3, 4, 5], [4, 5, 3]])
    assert cancelling_faces(F).tolist() == [True, True, False, False, False, False]


@pytest.mark.parametrize("defects", ["duplicates", "reversed_duplicates", "fin", "fin_and_duplicates"])
def test_hole_with_duplicates_and_a_fin_on_its_border(defects):
    """A hole whose border faces are duplicated (same or reversed orientation) and carry a non-manifold
    fin (a triangle on an edge next to the border): exact, certified, one shell with the volume of the
    plain holey sphere's repair (to 1e-9; to 1e-3 with the fin, whose loop bends the fill surface), and >= 99.99% of the plain holey sphere's area kept (a fin bounds
    nothing: it and the fill of its own loop cancel)."""
    V, F = _holey_sphere()
    E, _ = singular_edges(F)
    border = np.flatnonzero(np.isin(F, E.ravel()).sum(axis=1) >= 2)
    a, b, c = F[border[0]]
    edge = next(e for e in ((a, b), (b, c), (c, a)) if not ((E == e) | (E == e[::-1])).all(axis=1).any())
    V2 = np.concatenate([V, (V[list(edge)].mean(axis=0) * 1.3)[None]])
    fin = np.array([[edge[0], edge[1], len(V)]])
    extra = {"duplicates": [F[border[:6]]], "reversed_duplicates": [F[border[:6]][:, ::-1], F[border[:6]]],
             "fin": [fin], "fin_and_duplicates": [fin, F[border[:6]]]}[defects]
    F2 = np.concatenate([F, *extra])
    assert nonmanifold_edge_count(F2) >= 1
    r = repair(V2, F2, method="exact")
    ref = repair(V, F, method="exact")
    assert r.report["method"] == "exact"
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["components"]["shells"] == 1
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    vol_ref = ref.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    # the fin's own loop is a singular curve of w too, so the hole's fill surface moves a little
    # (1.2e-4 of the volume here); duplicates alone change nothing
    assert abs(vol - vol_ref) <= (1e-3 if "fin" in defects else 1e-9) * vol_ref
    assert r.report["kept"]["area"] >= 0.9999 * _area(V, F)
