"""The float filter in front of the exact crossing test never changes its answer."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.crossing_filter import undecided_faces
from meshfix.extract.intersections import crossing_pairs


def _same(V, F):
    a = crossing_pairs(V, F)
    b = crossing_pairs(V, F, filtered=False)
    assert np.array_equal(a, b), (len(a), len(b))
    u = undecided_faces(V, F)
    assert np.isin(b.ravel(), u).all()  # every crossing pair is left to the exact test
    # the numpy pair tests (small meshes) and the compiled loop (large ones) decide the same pairs
    assert np.array_equal(undecided_faces(V, F, compiled=False), undecided_faces(V, F, compiled=True))
    return a


def _random_soup(rng, n, spread):
    """n small random triangles in a box of side ``spread``, welded at a few shared corners."""
    P = rng.random((n, 1, 3)) * spread + rng.normal(size=(n, 3, 3)) * 0.1
    V = P.reshape(-1, 3)
    F = np.arange(3 * n).reshape(n, 3)
    # share some corners by index: every 5th face reuses a corner of the previous one
    for f in range(1, n, 5):
        F[f, 0] = F[f - 1, 1]
    return V, F


@pytest.mark.parametrize("seed", range(4))
def test_random_soups_give_the_exact_pairs(seed):
    """Random welded soups (hundreds of true crossings, shared corners): filtered = exact, pair for pair."""
    rng = np.random.default_rng(seed)
    V, F = _random_soup(rng, 600, 1.5)
    assert len(_same(V, F)) > 50


@pytest.mark.parametrize(("scale", "offset"), [(1.0, 0.0), (1e-6, 0.0), (1.0, 1e8), (1e3, -3e7)])
def test_touching_and_coplanar_cases_at_any_scale(scale, offset):
    """Shared edges that fold flat, coplanar overlaps, corners touching a face, coincident but distinct
    vertices, a repeated face and a collinear (zero-area) face, scaled and moved far from the origin:
    filtered = exact."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0],  # 0-3: a square in z = 0
                  [0.5, 0.5, 0], [0.2, 0.2, 0],  # 4, 5: points in the square's plane
                  [0.25, 0.25, -1], [0.25, 0.25, 1],  # 6, 7: a segment through the plane
                  [1, 0, 0], [2, 0, 0], [0.5, 0, 0],  # 8 = 1 (distinct index), 9, 10 collinear with 1
                  [0.3, 0.6, 0], [0.6, 0.3, 0]], float)  # 11, 12: a coplanar overlapping triangle
    F = np.array([[0, 1, 2], [1, 3, 2],  # two faces sharing an edge, flat
                  [1, 2, 4],  # folds onto both across their shared edge (coplanar)
                  [6, 7, 5],  # pierces face 0 at (0.25, 0.25), touching its plane
                  [8, 9, 3],  # touches face 1 at the coincident vertex 8 = 1
                  [1, 10, 9],  # collinear: zero area
                  [0, 1, 2],  # the first face again
                  [5, 11, 12],  # coplanar, overlapping face 0
                  [0, 6, 7]])  # shares vertex 0 with face 0, crosses nothing else at 0
    _same(V * scale + offset, F)


def test_closed_meshes_need_no_exact_test_and_overlaps_are_found():
    """A clean icosphere leaves no undecided pair; overlapping spheres give the exact crossing pairs."""
    assert len(undecided_faces(*synthetic.icosphere(3))) == 0
    assert len(_same(*synthetic.overlapping_spheres(subdivisions=3))) > 0


def test_a_large_face_among_small_ones():
    """A face whose box spans many grid cells is tested against every box (it crosses the sphere)."""
    V, F = synthetic.icosphere(4)
    big = np.array([[-3, -3, 0.1], [3, -3, 0.1], [0, 4, 0.1]])
    V2 = np.concatenate([V, big])
    F2 = np.concatenate([F, [[len(V), len(V) + 1, len(V) + 2]]])
    pairs = _same(V2, F2)
    assert len(pairs) > 0 and (pairs == len(F)).any()


def test_coplanar_pairs_beyond_float_precision_are_left_to_the_exact_test():
    """Pairs of triangles on one plane each, far apart, with integer corners whose orientation
    products reach 1e21: float64 evaluates their (exactly zero) orientation determinants to rounding
    noise, so only the error bound keeps the filter from reading a side into them and dropping a
    pair that overlaps. Filtered = exact, pair for pair."""
    rng = np.random.default_rng(7)
    Vs, Fs = [], []
    for k in range(200):
        u, v = rng.integers(-10**6, 10**6, 3), rng.integers(-10**6, 10**6, 3)
        st = rng.integers(0, 8, (6, 2))
        P = st[:, :1] * u + st[:, 1:] * v + np.array([k * 10**8, 0, 0])  # six points on one plane, apart
        Vs.append(P.astype(np.float64))
        Fs.append(np.array([[0, 1, 2], [3, 4, 5]]) + 6 * k)
    V, F = np.concatenate(Vs), np.concatenate(Fs)
    assert len(_same(V, F)) > 0


def _lattice_sheet(seed, k=12, extra=12):
    """A k x k sheet of unit squares in z = 0, each split by a random diagonal (as a grid output's flat
    part), and ``extra`` triangles on lattice points near it: corners welded to the sheet or distinct
    vertices at its positions, some lifted off the plane (touching at shared and unshared vertices,
    along segments, coplanar overlaps, crossings)."""
    rng = np.random.default_rng(seed)
    ii, jj = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    V = list(np.stack([ii.ravel(), jj.ravel(), np.zeros(ii.size)], axis=1).astype(float))
    F = []
    for i in range(k):
        for j in range(k):
            a, b, c, d = i * (k + 1) + j, (i + 1) * (k + 1) + j, (i + 1) * (k + 1) + j + 1, i * (k + 1) + j + 1
            F += [[a, b, c], [a, c, d]] if rng.random() < 0.5 else [[a, b, d], [b, c, d]]
    for _ in range(extra):
        corners = []
        base = rng.integers(0, k - 1, 2)
        for _ in range(3):
            p = np.array([*(base + rng.integers(0, 3, 2)), 0.0])
            if rng.random() < 0.3:
                p[2] = rng.choice([1.0, -1.0])
            if p[2] == 0 and rng.random() < 0.5:
                corners.append(int(p[0]) * (k + 1) + int(p[1]))
            else:
                V.append(p)
                corners.append(len(V) - 1)
        if len({tuple(V[c]) for c in corners}) == 3:
            F.append(corners)
    return np.array(V), np.array(F)


@pytest.mark.parametrize("seed", range(3))
def test_lattice_sheets_on_axis_planes_give_the_exact_pairs(seed):
    """A flat lattice sheet with lattice triangles on and off it: the axis-plane proof settles most
    of the sheet's pairs (coplanar, every corner on a grid line: no orientation sign is certain) and
    never drops a pair the exact test reports: filtered = exact, pair for pair."""
    V, F = _lattice_sheet(seed)
    assert len(_same(V, F)) > 5
    assert len(undecided_faces(V, F)) < len(F) // 2


def test_grid_output_flat_faces_need_no_exact_test():
    """A cube's grid output (flat faces: every vertex on a grid line, faces coplanar in axis planes)
    leaves no pair to the exact test: the axis-plane proof settles them."""
    from meshfix.pipeline import repair

    r = repair(*synthetic.cube(), method="harnack", resolution=24)
    assert r.certified
    assert len(undecided_faces(r.V, r.F)) == 0


@pytest.mark.parametrize("seed", range(3))
def test_grid_outputs_and_mutated_faces_give_the_exact_pairs(seed):
    """Grid outputs of randomly holed spheres: the compiled pair loop (each cell swept by lowest x, the
    axis plane read from the boxes) flags the faces the numpy path flags, and filtered = exact. A
    face folded onto an output face (sharing its edge, in its plane) and a face pushed through the
    surface are still found, by the filter and by the certificate."""
    from meshfix.extract.certify import certify
    from meshfix.pipeline import repair

    rng = np.random.default_rng(seed)
    V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=3, radius=0.3, rng=rng)
    r = repair(V, F, method="harnack", resolution=int(rng.integers(14, 22)))
    assert r.certified
    VO, FO = r.V, r.F
    assert len(_same(VO, FO)) == 0
    f = int(rng.integers(len(FO)))
    a, b, c = VO[FO[f]]
    fold = a + 0.5 * (c - a) + 0.25 * (b - a)  # inside face f, in its plane
    out = 1.5 * (a + b + c) / 3  # outside the sphere; its centre is inside
    V2 = np.concatenate([VO, [fold, out, 0.1 * out]])
    n = len(VO)
    F2 = np.concatenate([FO, [[FO[f, 0], FO[f, 1], n], [n + 1, n + 2, FO[f, 2]]]])
    pairs = _same(V2, F2)
    assert (pairs == len(FO)).any() and (pairs == len(FO) + 1).any()
    assert not certify(V2, F2)["checks"]["no_crossings"]["ok"]


def _lattice_soup(rng):
    """Random triangles on a coarse lattice (k points per axis, most vertices pushed onto one axis
    plane, some lattice steps not powers of two): faces coplanar in axis planes, corners touching
    other faces, shared corners and edges by index, crossings."""
    k = int(rng.integers(4, 9))
    V = rng.integers(0, k, (int(rng.integers(10, 40)), 3)).astype(float)
    flat = rng.random(len(V)) < 0.85
    V[flat, rng.integers(0, 3)] = rng.integers(0, k)
    V = np.unique(V * rng.choice([1.0, 0.1, 0.3]), axis=0)
    F = np.array([rng.choice(len(V), 3, replace=False) for _ in range(int(rng.integers(4, 25)))])
    return V, F


@pytest.mark.parametrize("seed", range(3))
def test_random_lattice_soups_on_axis_planes_give_the_exact_pairs(seed):
    """Seeded lattice soups (coplanar faces in axis planes, a corner of one face on another's plane,
    touching, crossing): the axis planes' lines (``_hulls_apart``) settle many of their pairs, the
    numpy and compiled paths flag the same faces, and filtered = exact (CGAL on every pair), pair for
    pair. Checked on 6000 such cases while writing the proof (278k crossing pairs, none missed)."""
    rng = np.random.default_rng(100 + seed)
    settled = crossings = 0
    for _ in range(40):
        V, F = _lattice_soup(rng)
        crossings += len(_same(V, F))
        settled += len(F) - len(undecided_faces(V, F))
    assert crossings > 100 and settled > 10


def _extruded_outline(n=160, h=0.37, rng=None):
    """A closed prism over n points at random angles on an ellipse (a convex outline), its caps
    triangulated as a zigzag strip: long slivers across the outline (a triangulated outline, as
    thingi10k 79741's butterfly), beside short walls whose top corners touch the caps' plane."""
    rng = np.random.default_rng(0) if rng is None else rng
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    P = np.stack([2.0 * np.cos(t), 0.7 * np.sin(t)], axis=1)
    V = np.concatenate([np.c_[P, np.zeros(n)], np.c_[P, np.full(n, h)]])
    i = np.arange(n)
    j = (i + 1) % n
    walls = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    order = [0]
    lo, hi = 1, n - 1
    while lo <= hi:
        order.append(lo)
        lo += 1
        if lo <= hi:
            order.append(hi)
            hi -= 1
    strip = np.array([order[q:q + 3] for q in range(n - 2)])
    caps = np.concatenate([strip[:, ::-1], strip + n])
    return V, np.concatenate([walls, caps])


def test_extruded_outline_with_sliver_caps_needs_no_exact_test():
    """A prism whose caps are long slivers: every pair is settled by the float proofs (the walls'
    top corners on the caps' plane by the lines in that axis plane), on both paths; with big
    triangles through it (boxes over many grid cells, tested through the grid's cells) filtered =
    exact, and the compiled path flags what numpy flags."""
    V, F = _extruded_outline()
    assert len(undecided_faces(V, F, compiled=True)) == 0
    assert len(undecided_faces(V, F, compiled=False)) == 0
    assert len(crossing_pairs(V, F, filtered=False)) == 0
    rng = np.random.default_rng(1)
    big = rng.normal(size=(6, 3, 3)) * [1.5, 0.5, 0.3] + [0, 0, 0.2]
    V2 = np.concatenate([V, big.reshape(-1, 3)])
    F2 = np.concatenate([F, len(V) + np.arange(18).reshape(6, 3)])
    assert len(_same(V2, F2)) > 6


def test_a_big_face_over_a_sparse_grid():
    """Tiny faces scattered far apart (a grid of far more cells than entries, looked up by binary
    search) and a few big triangles over all of them: each big face is compared with every small one
    instead of looking up the 1e12 cells its box covers; filtered = exact, both paths alike."""
    rng = np.random.default_rng(7)
    P = rng.uniform(-500, 500, (60, 1, 3)) * [1, 1, 0.001] + rng.normal(size=(60, 3, 3)) * 0.3
    big = np.array([[[-600.0, -600.0, -1.0], [600.0, -600.0, 1.0], [0.0, 600.0, 0.0]],
                    [[-600.0, 600.0, 1.0], [600.0, 600.0, -1.0], [0.0, -600.0, 0.5]]])
    V = np.concatenate([P, big]).reshape(-1, 3)
    F = np.arange(len(V)).reshape(-1, 3)
    assert len(_same(V, F)) > 5
