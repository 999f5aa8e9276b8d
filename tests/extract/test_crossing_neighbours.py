"""The crossing filter never calls a crossing pair of neighbouring faces apart.

On lattice surfaces and a grid output with faces added around their vertices and edges (folds onto a
neighbour, fins, faces poked through a vertex neighbour, coplanar overlaps, needles, random lattice
faces that touch, overlap or cross), every pair of faces that share a vertex is tested alone by
CGAL; every face of a crossing pair must be left undecided by the filter (compiled and numpy, which
must agree), and the filtered crossing test must equal the unfiltered one on the whole mesh.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract import crossing_kernels as K
from meshfix.extract.crossing_filter import undecided_faces
from meshfix.extract.intersections import crossing_pairs


def _lattice_surface(rng, n=7):
    """A height field on an n × n lattice (heights 0..2, random diagonals): every corner on grid
    lines, flat parts coplanar, neighbours touching along axis planes."""
    h = rng.integers(0, 3, (n, n))
    ij = np.array([(i, j) for i in range(n) for j in range(n)])
    V = np.c_[ij, h.ravel()].astype(np.float64)
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            F += [[a, b, c], [a, c, d]] if rng.random() < 0.5 else [[a, b, d], [b, c, d]]
    return V * 0.25 + 3.0, np.array(F)  # exact scale and shift: the lattice stays exact


def _grid_output(seed):
    from meshfix.pipeline import repair

    rng = np.random.default_rng(seed)
    V, F = synthetic.with_holes(*synthetic.icosphere(2), n_holes=2, radius=0.3, rng=rng)
    r = repair(V, F, method="harnack", resolution=12)
    return r.V, r.F


def _add_neighbours(rng, V, F, k=60):
    """(V, F) with faces added that share a vertex or an edge with existing faces, crossing them or
    not: the cases the neighbour proofs must get right."""
    V, F = list(V), [list(f) for f in F]
    base = len(F)

    def point(p):
        V.append(np.asarray(p, np.float64))
        return len(V) - 1

    step = float(np.median(np.linalg.norm(np.asarray(V)[np.asarray(F)[:, 1]] - np.asarray(V)[np.asarray(F)[:, 0]],
                                          axis=1)))
    for _ in range(k):
        f = int(rng.integers(base))
        a, b, c = F[f]
        A, B, C = np.asarray(V[a]), np.asarray(V[b]), np.asarray(V[c])
        n = np.cross(B - A, C - A)
        n = n / max(np.linalg.norm(n), 1e-300)
        g = (A + B + C) / 3
        kind = int(rng.integers(9))
        if kind == 0:  # folded onto f across its edge (b, a): coplanar overlap
            F.append([b, a, point(A + 0.5 * (C - A) + 0.25 * (B - A))])
        elif kind == 1:  # folded away from f in its plane: touches along the edge only
            F.append([b, a, point(A + B - C)])
        elif kind == 2:  # a fin on the edge, off the plane
            F.append([a, b, point(g + step * n)])
        elif kind == 3:  # through f's interior from its corner a (shares only a)
            F.append([a, point(g + 0.3 * step * n), point(g - 0.3 * step * n)])
        elif kind == 4:  # in f's plane from its corner a, overlapping f
            F.append([a, point(A + 0.6 * (B - A) + 0.2 * (C - A)), point(A + 0.2 * (B - A) + 0.6 * (C - A))])
        elif kind == 5:  # a needle on the edge (a, b): its third corner on or next to the edge
            t = rng.random()
            off = [0.0, 1e-13, -1e-13][int(rng.integers(3))] * step
            F.append([a, b, point(A + t * (B - A) + off * n)])
        elif kind == 6:  # a needle from a, along the edge (a, c), nearly in f's plane
            F.append([a, point(A + 0.5 * (C - A) + 1e-14 * step * n), point(A + 0.7 * (C - A))])
        elif kind == 7:  # a lattice face at a: touches, overlaps or crosses the faces around a
            d = rng.integers(-1, 2, (2, 3)) * (step / 2)
            F.append([a, point(A + d[0]), point(A + d[1])])
        else:  # a lattice face on the edge (a, b)
            F.append([a, b, point(A + rng.integers(-1, 2, 3) * (step / 2))])
    return np.array(V), np.array(F)


def _neighbour_pairs(F, lo, hi):
    """(k, 2): the pairs of faces that share a vertex index and whose boxes overlap."""
    m = len(F)
    rows = np.repeat(np.arange(m), 3)
    order = np.argsort(F.ravel(), kind="stable")
    verts, faces = F.ravel()[order], rows[order]
    pairs = set()
    for s, e in zip(*_runs(verts)):
        star = faces[s:e]
        for i in range(len(star)):
            for j in range(i + 1, len(star)):
                if star[i] != star[j]:
                    pairs.add((min(star[i], star[j]), max(star[i], star[j])))
    P = np.array(sorted(pairs), np.int64).reshape(-1, 2)
    a, b = P[:, 0], P[:, 1]
    keep = ~((lo[a] > hi[b]) | (lo[b] > hi[a])).any(axis=1)
    return P[keep]


def _runs(x):
    cut = np.flatnonzero(np.r_[True, x[1:] != x[:-1], True])
    return cut[:-1], cut[1:]


def _case(name):
    """A lattice surface (``lattice<seed>``) or a grid output with neighbour faces added."""
    if name == "grid_output":
        return _add_neighbours(np.random.default_rng(10), *_grid_output(10), k=80)
    rng = np.random.default_rng(int(name[len("lattice"):]))
    return _add_neighbours(rng, *_lattice_surface(rng))



@pytest.mark.parametrize("name", ["lattice0", "lattice1", "lattice2", "grid_output"])
def test_neighbour_pairs_apart_only_when_the_exact_test_says_so(name):
    V, F = _case(name)
    T = np.ascontiguousarray(V[F])
    lo, hi, _ = K.face_boxes(T)
    pairs = _neighbour_pairs(F, lo, hi)
    assert len(pairs) > 200
    crossing = np.array([len(crossing_pairs(V, F[p], filtered=False)) > 0 for p in pairs])
    assert crossing.sum() >= 5, name  # the cases put crossing neighbours in
    compiled = undecided_faces(V, F, compiled=True)
    assert np.array_equal(compiled, undecided_faces(V, F, compiled=False))
    flagged = np.zeros(len(F), bool)
    flagged[compiled] = True
    hit = pairs[crossing]
    assert flagged[hit].all(), hit[~flagged[hit].all(axis=1)][:5]
    assert np.array_equal(crossing_pairs(V, F), crossing_pairs(V, F, filtered=False))
