"""The per-edge arithmetic of Ω and ∇Ω is written once (meshfix.winding.edge_terms) and serves both
the numpy path of small batches and the compiled loops."""

import ast
from pathlib import Path

import numpy as np

from meshfix import synthetic
from meshfix.winding import boundary, edge_terms, singular_edges
from meshfix.winding.angle_valued import (
    _biot_savart_numpy,
    _biot_savart_serial,
    _cone_solid_angle_numpy,
    _cone_solid_angle_serial,
    _edge_rows,
)


def test_edge_terms_imports_no_numba():
    """Invariant: the numpy path's arithmetic needs no numba (issue 19: nothing to compile)."""
    tree = ast.parse(Path(edge_terms.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [n for n in names if n.split(".")[0] == "numba"], names


def test_degenerate_points_give_the_same_figures_on_both_paths():
    """Invariant: at points on an edge, at a cone apex and at a vertex (zero denominators, factors
    that take their own atan2) the numpy and compiled paths agree bit for bit, and stay finite."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(2), [[0.0, 0.0, 1.0]], 0.5)
    b = boundary(V, *singular_edges(F))
    Q = np.concatenate([b.A[:5], 0.5 * (b.A[:5] + b.B[:5]), b.Z[:2], [[0.0, 0.0, 0.0], [0.0, 0.0, 3.0]]])
    om = _cone_solid_angle_numpy(Q, b._soa, b.m)
    assert np.array_equal(om, _cone_solid_angle_serial(Q, b._soa, b.m))
    assert np.isfinite(om).all()
    S = _edge_rows(b.A, b.B)
    g = _biot_savart_numpy(Q, S, b.m)
    assert np.array_equal(g, _biot_savart_serial(Q, S, b.m))
    assert np.isfinite(g).all()


def test_terms_on_scalars_equal_the_terms_on_arrays(rng):
    """Invariant: each function is elementwise: Python floats give the arrays' entries."""
    a = rng.normal(size=(9, 20))
    m = np.where(rng.random(20) < 0.2, 2.0, 1.0)
    arr = edge_terms.cone_factor(*a, m)
    bs = edge_terms.biot_savart_term(*a[:6], m)
    for e in range(20):
        one = edge_terms.cone_factor(*(float(x) for x in a[:, e]), float(m[e]))
        assert [float(x) for x in one[:4]] == [float(x[e]) for x in arr[:4]] and bool(one[4]) == bool(arr[4][e])
        assert [float(x) for x in edge_terms.biot_savart_term(*(float(x) for x in a[:6, e]), float(m[e]))] == \
            [float(x[e]) for x in bs]
