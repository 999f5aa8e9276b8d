"""Issue 16, the defect classes of the ModelNet bathtub (wild/bathtub_modelnet_nonmanifold_degen.obj),
each on a small generated mesh: an empty pocket that touches the solid along an edge, a planar hole
whose straight sides are split into several edges, and two holes side by side in one wall."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from meshfix.extract.certify import certify
from meshfix.extract.exact.hole_fill import _facing
from meshfix.extract.exact.manifold_split import nonmanifold_edge_count, split_sheets
from meshfix.extract.exact.surface import exact_surface
from meshfix.extract.exact.triangulate import _simple_polygon, planar_triangulation


def _oriented(V, T, inside, *, towards: bool):
    """The triangles T turned so that their normals point away from ``inside`` (or towards it)."""
    T = np.array(T, np.int64)
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    away = np.einsum("ij,ij->i", n, V[T].mean(axis=1) - inside) > 0
    return np.where((away != towards)[:, None], T, T[:, ::-1])


def _box_with_pocket():
    """The unit box with an empty tetrahedron inside whose edge p-q lies in the box's bottom face: the
    pocket touches the outside along p-q, used by four faces (two of the bottom, two of the pocket)."""
    corners = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], np.float64)
    p, q, r, s = [0.3, 0.5, 0], [0.7, 0.5, 0], [0.5, 0.3, 0.3], [0.5, 0.7, 0.3]
    V = np.concatenate([corners, [p, q, r, s]])
    bottom = [0, 1, 2, 3, 8, 9]
    tri = Delaunay(V[bottom, :2]).simplices
    T = [[bottom[i] for i in t] for t in tri]
    assert any({8, 9} <= set(t) for t in T)  # p-q is an edge of the bottom
    sides = [[0, 1, 5], [0, 5, 4], [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 3, 7], [1, 7, 5],
             [4, 5, 7], [4, 7, 6]]
    box = _oriented(V, T + sides, V[:8].mean(axis=0), towards=False)
    pocket = _oriented(V, [[8, 9, 10], [8, 9, 11], [8, 10, 11], [9, 10, 11]], V[8:].mean(axis=0), towards=True)
    tet = abs(np.linalg.det(V[9:] - V[8])) / 6
    return V, np.concatenate([box, pocket]), 1.0 - tet


def test_an_empty_pocket_touching_the_solid_along_an_edge_splits_into_sheets():
    """Paired by the solid wedges, the pocket's faces join the two sheets around p and q, and p-q keeps
    its four faces; paired by the empty wedges the pocket is its own sheet: every edge has two faces."""
    V, F, _ = _box_with_pocket()
    assert nonmanifold_edge_count(F) == 1
    V2, F2, report = split_sheets(V, F)
    assert report == {"nonmanifold_edges": 1, "split_vertices": 2}
    assert nonmanifold_edge_count(F2) == 0
    E = np.sort(F2[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    assert (np.unique(E, axis=0, return_counts=True)[1] == 2).all()


def test_box_with_a_pocket_touching_its_bottom_gives_a_certified_exact_surface():
    """The exact surface of the box with its pocket, as oriented (the pocket is a cavity: w = 0 in it):
    every face kept, the pocket's edge split into two sheets, certified against the input's w, with the
    box's volume less the pocket's."""
    V, F, volume = _box_with_pocket()
    res = exact_surface(V, F)
    assert len(res.F) == len(F) and res.report["sheets"]["split_vertices"] == 2
    cert = certify(res.V, res.F, reference=(V, F, len(res.F)))
    assert cert["ok"], cert["failed"]
    assert cert["checks"]["manifold3d"]["volume"] == pytest.approx(volume, rel=1e-12)


def test_collinear_loop_edges_are_a_simple_polygon():
    """A rectangle whose sides are split into several edges (three or more collinear): simple, and the
    planar fill meshes it; an outline that runs back along itself is not simple."""
    t = np.linspace(0, 1, 5)[:-1]
    Q = np.concatenate([np.c_[2 * t, 0 * t], np.c_[2 + 0 * t, t], np.c_[2 - 2 * t, 1 + 0 * t], np.c_[0 * t, 1 - t]])
    assert _simple_polygon(Q)
    X, T = planar_triangulation(np.c_[Q, np.zeros(len(Q))])
    assert X is not None and len(T) >= len(Q) - 2
    back = np.array([[0, 0], [2, 0], [1, 0], [3, 0], [3, 1], [0, 1]], np.float64)
    assert not _simple_polygon(back)


def _loop(center, radius, n=16, z=0.0):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(n, z)]


def test_only_loops_that_face_each_other_pair_into_an_annulus():
    """Two holes side by side in one wall do not face each other (a strip between them would cover the
    wall); a lid's gap (concentric loops) and a tube's two ends do."""
    assert not _facing(_loop((0, 0), 1.0), _loop((3, 0), 1.0))
    assert _facing(_loop((0, 0), 1.0), _loop((0, 0), 0.8))
    assert _facing(_loop((0, 0), 1.0), _loop((0.1, 0), 1.0, z=2.0))
