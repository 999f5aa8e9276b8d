"""Scanline labels by lines: the same face jumps as the per-edge tests, and libigl's exact labels."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract import active as act
from meshfix.extract import level_crossings as xing
from meshfix.extract import sparse
from meshfix.extract.grid import Grid, make_grid
from meshfix.extract.line_hits import line_jumps
from meshfix.winding import winding_number
from meshfix.winding.orient import orient
from tests.winding.test_fill_cracks import cracked_sphere


def _upsampled_holes():
    """An icosphere refined to ~20k faces with holes: at N = 12 about 45 faces per face cell."""
    V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=3, radius=0.3)
    V, F = igl.upsample(V, F, 2)
    return np.ascontiguousarray(V), np.ascontiguousarray(F, dtype=np.int64)


def _aligned_grid(V, n):
    """A grid on which every coordinate -1 + k/8 (k integer) is a corner coordinate exactly."""
    h = 0.125
    origin = np.array([-1.0, -1.0, -1.0]) - 2 * h
    shape = np.full(3, 20, np.int64)
    return Grid(origin=origin, h=h, shape=shape, resolution=n)


def _plate_box():
    """A box [-0.5, 0.5]³ with each side split into 8 × 8 coplanar squares (2 triangles each) and
    one side removed: on the aligned grid its sides lie in grid planes, its vertices on grid corners,
    and grid lines run along its edges and its coplanar diagonals."""
    s = np.linspace(-0.5, 0.5, 9)
    Vs, Fs = [], []
    n = 0
    for axis in range(3):
        for side in (-0.5, 0.5):
            a, b = np.meshgrid(s, s, indexing="ij")
            P = np.zeros((81, 3))
            u, v = (axis + 1) % 3, (axis + 2) % 3
            P[:, axis], P[:, u], P[:, v] = side, a.ravel(), b.ravel()
            q = np.arange(81).reshape(9, 9)[:-1, :-1].ravel()
            F = np.concatenate([np.stack([q, q + 9, q + 10], 1), np.stack([q, q + 10, q + 1], 1)])
            if side < 0:
                F = F[:, ::-1]
            if not (axis == 2 and side > 0):  # the open side
                Vs.append(P)
                Fs.append(F + n)
                n += 81
    V, F = np.concatenate(Vs), np.concatenate(Fs)
    V, inv = np.unique(V, axis=0, return_inverse=True)
    return V, inv.ravel()[F]


CASES = {
    "upsampled_holes": lambda: (_upsampled_holes(), 12),
    "torus_holes": lambda: (synthetic.with_holes(*synthetic.torus(), n_holes=2, radius=0.3), 20),
    "overlap": lambda: (synthetic.overlapping_spheres(subdivisions=2), 20),
    "cracked": lambda: (cracked_sphere(), 20),
    "plate_box_aligned": lambda: (_plate_box(), None),
    "cube_aligned": lambda: (synthetic.cube(), None),
}


def _capture(name):
    """Run the sparse extraction and capture the arguments and result of its label call."""
    (V, F), n = CASES[name]()
    F = orient(V, F).F
    g = _aligned_grid(V, 16) if n is None else make_grid(V, n)
    got = {}
    real = sparse.scanline_labels

    def spy(*args):
        W, st = real(*args)
        got.update(args=args, W=W, stats=st)
        return W, st

    mp = pytest.MonkeyPatch()
    mp.setattr(sparse, "scanline_labels", spy)
    try:
        sparse.extract_sparse(V, F, g, needles=False)
    finally:
        mp.undo()
    return V, F, g, got


def _per_edge_reference(V, F, g, corners, GI, edge_cells):
    """The per-edge algorithm the labels used before: every walked x-edge against the faces of
    its first adjacent active cell (:func:`meshfix.extract.level_crossings.edge_hits`)."""
    cx = int(g.corner_shape[0])
    nxt = np.flatnonzero((corners[1:] == corners[:-1] + 1) & (corners[:-1] % cx < cx - 1))
    rank, _ = edge_cells(nxt, np.zeros(len(nxt), np.int64))
    has = rank >= 0
    active = g.cell_index(g.corner_ijk(corners[GI[:, 0]]))  # corner 0 of each cell is its ijk
    face, cell = act.face_cells(V, F, g)
    order = np.argsort(cell, kind="stable")
    cell, cell_faces = cell[order], face[order]
    r = np.searchsorted(active, cell)
    assert np.array_equal(active[r], cell)  # every face cell is active
    cell_ptr = np.zeros(len(active) + 1, np.int64)
    np.cumsum(np.bincount(r, minlength=len(active)), out=cell_ptr[1:])
    P0 = g.corner_points(corners[nxt[has]])
    T = np.ascontiguousarray(V[F])
    off, _, s, grazing = xing.edge_hits(P0, np.zeros(len(P0), np.int64), g.h, rank[has], cell_ptr, cell_faces, T)
    cs = np.concatenate([[0], np.cumsum(s)])
    dK = np.zeros(len(corners), np.int64)
    bad = np.zeros(len(corners), bool)
    dK[nxt[has] + 1] = cs[off[1:]] - cs[off[:-1]]
    bad[nxt[has] + 1] = grazing
    walked = np.zeros(len(corners), bool)
    walked[nxt[has]] = True
    return dK, bad, walked


@pytest.mark.parametrize("name", list(CASES))
def test_line_jumps_equal_per_edge_tests(name):
    """Counting each face once per x-line gives every walked edge exactly the net face jump and
    the touch flag the per-edge crossing test gives it, no crossing falls outside the walked
    edges, and the labels equal w > 1/2 from libigl's exact winding number at every corner not on
    the level set itself (where both are 1/2 to the last bit: corners on a side in a grid plane)."""
    V, F, g, got = _capture(name)
    _, _, _, corners, GI, _, _, edge_cells = got["args"]
    dK_ref, bad_ref, walked = _per_edge_reference(V, F, g, corners, GI, edge_cells)
    dK, bad, broken, st = line_jumps(V, F, g, corners, walked)
    assert st["stray_crossings"] == 0 and not broken.any()
    assert np.array_equal(dK, dK_ref)
    assert np.array_equal(bad, bad_ref)
    assert np.count_nonzero(dK) > 20
    exact = winding_number(V, F, g.corner_points(corners), method="exact")
    level = np.abs(exact - 0.5) < 1e-9  # corners on the level set itself (aligned sides)
    assert np.array_equal(got["W"][~level] > 0.5, exact[~level] > 0.5)
    assert level.sum() < 0.05 * len(corners)
    if name == "upsampled_holes":  # the case the per-edge tests were slow on: many faces per cell
        face, cell = act.face_cells(V, F, g)
        assert len(face) > 20 * len(np.unique(cell))  # 45 faces per face cell
    if name.endswith("aligned"):
        # faces through corners and lines along mesh edges: the touch fallback is exercised
        assert bad.sum() > 10 and got["stats"]["exact_corner_queries"] > 0


def test_stray_crossing_falls_back_to_exact():
    """A crossing on a line stretch no walked edge covers is not dropped: with every edge of a
    line unwalked, the face's jump still lands in dK and its stretch is marked bad; beyond the
    line's last active corner, the whole line is marked for the exact fallback."""
    V = np.array([[0.0, -1, -1], [0, 1, -1], [0, 0, 1.5]])
    g = make_grid(V, 4)
    cx = int(g.corner_shape[0])
    corners = cx * (4 + int(g.corner_shape[1]) * 4) + np.arange(cx, dtype=np.int64)
    dK, bad, broken, st = line_jumps(V, np.array([[0, 1, 2]]), g, corners, np.zeros(cx, bool))
    # the face crosses other lines too, which hold no active corner here: all of them are strays
    assert st["stray_crossings"] == st["face_line_crossings"] > 1
    assert dK.sum() == -1 and bad[np.flatnonzero(dK)[0]] and not broken.any()
    dK, bad, broken, st = line_jumps(V, np.array([[0, 1, 2]]), g, corners[:2], np.zeros(2, bool))  # x = 0 beyond the line
    assert broken.all() and not dK.any()


def test_adaptive_lift_equals_uniform_fine_lift():
    """The certified lift of Ω along an edge is the lift 2049 uniform samples give (to rounding), on
    edges that pass within a fraction of their length of the boundary curve; its slope bound
    rejects only a few of the edges whose 129 samples look smooth (those then fall back to exact)."""
    from meshfix.extract import corner_labels as lab
    from meshfix.winding import boundary, singular_edges

    V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=2, radius=0.3)
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    rng = np.random.default_rng(7)
    h = 0.05
    # edges along +x centred near points of the boundary curve, offset by up to 0.3 h
    P0 = V[E[rng.integers(0, len(E), 400), 0]] + rng.uniform(-0.3, 0.3, (400, 3)) * h
    P0[:, 0] -= 0.5 * h
    om_a, om_b = b.solid_angle(P0), b.solid_angle(P0 + np.array([h, 0.0, 0.0]))
    dL, ok = lab._lift_change(b, P0, h, om_a, om_b)

    def sampled(ns):
        t = np.linspace(0.0, 1.0, ns)
        Q = np.repeat(P0, len(t), axis=0)
        Q[:, 0] += h * np.tile(t, len(P0))
        om = b.solid_angle(Q).reshape(len(P0), len(t))
        om[:, 0], om[:, -1] = om_a, om_b
        d = np.diff(om, axis=1)
        d -= 4 * np.pi * np.floor((d + 2 * np.pi) / (4 * np.pi))
        return d.sum(axis=1), np.abs(d).max(axis=1)

    _, coarse = sampled(xing.FILL_SAMPLES_RETRY)
    fine_ok = coarse <= xing.MAX_LIFT_STEP / 2
    assert fine_ok.sum() > 300 and (coarse > np.pi / 2).sum() > 0  # some steep edges
    assert (fine_ok & ~ok).sum() <= 0.03 * fine_ok.sum()
    lift, step = sampled(2049)
    both = ok & (step <= np.pi / 8)
    assert both.sum() >= 0.95 * ok.sum()
    assert np.allclose(dL[both], lift[both], atol=1e-9)
    assert ((coarse > np.pi / 8) & both).sum() > 20  # edges that pass close to the boundary curve


@pytest.mark.parametrize("flip", [1, -1])
def test_lift_does_not_alias_across_a_tiny_face(flip):
    """A fill edge that crosses a face a hair from its boundary (here a face 1/1000 of a cell)
    turns Ω by 4π over a stretch far shorter than any sample spacing; the wrapped samples then
    step by almost nothing. Trusting them lost the turn (two such edges on one x-line cancelled,
    so the line still closed and 2 corners between them were labelled inside: a spurious 8-face
    blob). The slope bound does not trust them: every label is libigl's exact one."""
    h = 0.125
    g = Grid(origin=np.zeros(3), h=h, shape=np.full(3, 8, np.int64), resolution=8)
    tri = np.array([[0.0, -1, -1], [0, 1, -1], [0, 0, 1]]) * 1e-3 * h
    V = np.concatenate([tri + [2.3 * h, 4 * h, 4 * h], tri + [5.3 * h, 4 * h, 4 * h]])
    F = np.array([[0, 1, 2], [5, 4, 3]])[:, :: flip]  # the two faces on one x-line, opposite ways
    got = {}
    real = sparse.scanline_labels

    def spy(*args):
        W, st = real(*args)
        got.update(corners=args[3], W=W, stats=st)
        return W, st

    mp = pytest.MonkeyPatch()
    mp.setattr(sparse, "scanline_labels", spy)
    try:
        VO, FO, _ = sparse.extract_sparse(V, F, g, needles=False)
    finally:
        mp.undo()
    assert got["stats"]["fill_edges_lifted"] == 2  # both crossings are on lifted fill edges
    exact = winding_number(V, F, g.corner_points(got["corners"]), method="exact")
    assert np.array_equal(got["W"] > 0.5, exact > 0.5)
    assert len(FO) == 0  # no corner is inside
