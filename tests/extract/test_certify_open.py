"""The open-output certificate passes exactly the oriented manifolds bounded by the holes left open."""

from __future__ import annotations

import numpy as np

from meshfix import synthetic
from meshfix.extract.certify_open import certify_open
from meshfix.extract.exact.holes import hole_loops


def _open_cube():
    V, F = synthetic.cube()
    F = F[2:]
    return V, F, hole_loops(F)[0]


def test_passes_with_its_hole():
    """A cube without one side, told its one hole (in either direction, from any corner): certified open."""
    V, F, loop = _open_cube()
    for P in (V[loop], V[np.roll(loop, 2)], V[loop[::-1]]):
        c = certify_open(V, F, [(7, P)])
        assert c["ok"] and c["kind"] == "open" and c["open_holes"] == [7], c["failed"]


def test_boundary_must_be_exactly_the_open_holes():
    """An unexpected loop, a missing one, or the right corners in another order: each fails the boundary check."""
    V, F, loop = _open_cube()
    assert certify_open(V, F, [])["failed"] == ["boundary_is_open_holes"]  # an extra loop
    Vc, Fc = synthetic.cube()
    c = certify_open(Vc, Fc, [(0, Vc[loop])])  # closed: the hole is missing
    assert c["failed"] == ["boundary_is_open_holes"] and c["checks"]["boundary_is_open_holes"]["missing"] == [0]
    if len(loop) >= 4:
        swapped = loop.copy()
        swapped[[1, 2]] = swapped[[2, 1]]
        assert "boundary_is_open_holes" in certify_open(V, F, [(0, V[swapped])])["failed"]


def test_misoriented_and_nonmanifold_edges_fail():
    """A face flipped (an edge used twice the same way) or an edge with three faces fails the edge check."""
    V, F, loop = _open_cube()
    G = F.copy()
    G[3] = G[3, ::-1]
    assert "edges_one_or_two_faces_opposite" in certify_open(V, G, [(0, V[loop])])["failed"]
    on_loop = set(loop.tolist())
    a, b = next((f[j], f[(j + 1) % 3]) for f in F for j in range(3)
                if not {f[j], f[(j + 1) % 3]} <= on_loop)  # an edge with two faces already
    V2 = np.vstack([V, [[5.0, 5.0, 5.0]]])
    F2 = np.vstack([F, [[b, a, len(V)]]])  # a third face on edge a-b
    assert "edges_one_or_two_faces_opposite" in certify_open(V2, F2, [(0, V[loop])])["failed"]


def test_pinched_vertex_fails():
    """Two triangles that share only a vertex have manifold edges but two fans at that vertex."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0.5], [0, -1, 0.5]], float)
    F = np.array([[0, 1, 2], [0, 3, 4]])
    loops = [(i, V[loop]) for i, loop in enumerate(hole_loops(F))]
    c = certify_open(V, F, loops)
    assert c["failed"] == ["vertices_one_fan"] or "vertices_one_fan" in c["failed"]
    assert c["checks"]["vertices_one_fan"]["vertices_with_several_fans"] == 1


def test_degenerate_and_crossing_faces_fail():
    """A zero-area face fails no_degenerate_faces; two sheets through each other fail no_crossings."""
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1]])  # the last is a sliver with all corners on a line
    loops = [(i, V[loop]) for i, loop in enumerate(hole_loops(F))]
    assert "no_degenerate_faces" in certify_open(V, F, loops)["failed"]
    P = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    Q = np.array([[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]], float)
    Vx = np.concatenate([P, Q])
    Fx = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    loops = [(i, Vx[loop]) for i, loop in enumerate(hole_loops(Fx))]
    c = certify_open(Vx, Fx, loops)
    assert c["failed"] == ["no_crossings"]


def test_empty_fails():
    """An empty mesh fails every check."""
    c = certify_open(np.zeros((0, 3)), np.zeros((0, 3), np.int64), [])
    assert not c["ok"] and c["failed"][0] == "nonempty"
