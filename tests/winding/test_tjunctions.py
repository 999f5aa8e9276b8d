"""T-junctions (meshfix.winding.tjunctions, issue 17 point 2): a vertex on another face's edge."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.diagnostics import diagnose
from meshfix.extract.certify import certify
from meshfix.pipeline import repair
from meshfix.winding.orient import orient
from meshfix.winding.tjunctions import split_t_junctions


def _box_with_t_junctions(n=3):
    """A unit box whose top square is tiled as an n x n grid of squares, while the four side
    faces keep their single long top edges: 4(n-1) T-junctions, closed as a surface, open by index."""
    V, F = synthetic.cube()
    top = np.isclose(V[F].mean(axis=1)[:, 2], 0.5)
    F = F[~top]
    u = np.linspace(-0.5, 0.5, n + 1)
    X, Y = np.meshgrid(u, u, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel(), np.full(X.size, 0.5)], 1)
    # reuse the cube's four top corners for the grid's corners (one vertex per position)
    idx = np.arange(len(P)) + len(V)
    for k, p in enumerate(P):
        same = np.flatnonzero((V == p).all(axis=1))
        if len(same):
            idx[k] = same[0]
    Vall = np.vstack([V, P])
    i = lambda a, b: idx[a * (n + 1) + b]  # noqa: E731
    quads = [(i(a, b), i(a + 1, b), i(a + 1, b + 1), i(a, b + 1)) for a in range(n) for b in range(n)]
    T = np.array([t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])
    return Vall, np.vstack([F, T])


def test_split_pairs_every_edge():
    """Invariant: after the split no boundary edge is left, no vertex is added or moved, and the
    surface (area, volume) is the same."""
    V, F = _box_with_t_junctions()
    assert diagnose(V, F, self_intersections=False).boundary_edges > 0
    G, n, _ = split_t_junctions(V, F)
    d = diagnose(V, G, self_intersections=False)
    assert n == 8 and d.boundary_edges == 0 and d.watertight
    assert d.signed_volume == pytest.approx(1.0)


def test_orient_reports_the_split():
    """orient() splits the junctions and then sees one closed, outward shell."""
    V, F = _box_with_t_junctions()
    o = orient(V, F)
    assert o.report["t_junctions_split"] == 8 and o.report["closed_patches"] == 1
    assert certify(V, o.F)["ok"]


@pytest.mark.parametrize("method", ["harnack", "exact"])
def test_repair_certifies_box_with_t_junctions(method):
    """Both the grid and the exact method certify the box, with its volume."""
    r = repair(*_box_with_t_junctions(), method=method, resolution=24)
    assert r.certified
    assert r.report["certificate"]["checks"]["outward_positive_volume"]["volume"] == pytest.approx(1.0, rel=0.02)


def test_no_junction_no_change(open_cube):
    """A hole that is a real hole (no vertex on its edges) is left alone."""
    V, F = open_cube
    G, n, _ = split_t_junctions(V, F)
    assert n == 0 and np.array_equal(G, F)
