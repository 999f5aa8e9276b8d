"""Closed shells oriented by nesting (meshfix.winding.nesting, DESIGN.md §5): cavities stay."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.io import read_mesh
from meshfix.pipeline import repair
from meshfix.winding.orient import orient
from tests.conftest import shared_mesh


def _hollow_box():
    """A 2-box with a 1-box cavity: the inner shell is oriented inward (negative volume)."""
    return synthetic.concatenate(synthetic.cube(2.0), synthetic.invert(*synthetic.cube(1.0)))


def _triangles(V, F):
    """The faces as sorted rows of corner coordinates, each face's corners in a canonical
    cyclic order (orientation kept): comparable between meshes whatever the vertex numbering."""
    out = []
    for t in V[F]:
        k = min(range(3), key=lambda i: tuple(t[i]))
        out.append(np.roll(t, -k, axis=0).ravel())
    out = np.array(out)
    return out[np.lexsort(out.T[::-1])]


def _same_faces(V, F, W, G) -> bool:
    return len(F) == len(G) and np.array_equal(_triangles(V, F), _triangles(W, G))


def _volume(V, F) -> float:
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def test_hollow_box_kept():
    """Invariant: a consistently oriented closed input is left as it is: a hollow box keeps its
    cavity (no face flipped)."""
    V, F = _hollow_box()
    o = orient(V, F)
    assert o.report["flipped_faces"] == 0 and np.array_equal(o.F, F)


def test_inverted_hollow_box_turned_over():
    """An inverted hollow box (outer shell inward, cavity outward) is turned over as a whole:
    both shells flip, the cavity stays (volume 8 - 1)."""
    V, F = synthetic.invert(*_hollow_box())
    o = orient(V, F)
    assert o.report["flipped_patches"] == 2
    assert _volume(V, o.F) == pytest.approx(7.0)


def test_box_in_box_both_outward_is_union():
    """An inner box oriented like its parent is an inner part: kept outward, absorbed by the union."""
    V, F = synthetic.concatenate(synthetic.cube(2.0), synthetic.cube(1.0))
    o = orient(V, F)
    assert o.report["flipped_faces"] == 0
    r = repair(V, F)
    assert r.certified and r.report["certificate"]["checks"]["components"]["shells"] == 1
    assert _volume(r.V, r.F) == pytest.approx(8.0)


def test_overlapping_shells_outward():
    """Two overlapping spheres, one inverted: neither holds the other, so each is outermost and
    turned outward (their union), not read as a cavity."""
    V, F = synthetic.concatenate(synthetic.icosphere(2),
                                 synthetic.invert(*synthetic.icosphere(2, radius=0.8, center=(0.5, 0, 0))))
    o = orient(V, F)
    assert o.report["flipped_patches"] == 1
    assert _volume(V, o.F) > 4.0  # both shells positive


def test_three_levels():
    """A ball in a cavity of a hollow ball: each level keeps its orientation relative to its
    parent; inverted as a whole, all three flip."""
    V, F = synthetic.concatenate(synthetic.icosphere(2, radius=3.0), synthetic.invert(*synthetic.icosphere(2, 2.0)),
                                 synthetic.icosphere(2, radius=1.0))
    assert orient(V, F).report["flipped_faces"] == 0
    assert orient(*synthetic.invert(V, F)).report["flipped_patches"] == 3


@pytest.mark.parametrize("method", ["auto", "exact", "harnack", "mc"])
@pytest.mark.parametrize("inverted", [False, True])
def test_repair_keeps_cavity(method, inverted):
    """Every method returns a hollow box with its cavity (two shells, one a cavity, volume 7);
    the exact methods return the input's own faces."""
    V, F = _hollow_box()
    if inverted:
        V, F = synthetic.invert(V, F)
    r = repair(V, F, method=method, resolution=32)
    checks = r.report["certificate"]["checks"]
    assert r.certified and checks["components"]["shells"] == 2 and checks["components"]["cavities"] == 1
    assert _volume(r.V, r.F) == pytest.approx(7.0, rel=0.01)
    if method in ("auto", "exact"):
        assert _same_faces(*_hollow_box(), r.V, r.F)


@pytest.mark.shared
def test_cray_clean_part_same_out():
    """cray_largecoord_clean.obj (a closed part with a cavity): the default repair returns the
    input's faces, and the output's volume equals the input's signed volume."""
    m = read_mesh(shared_mesh("wild/cray_largecoord_clean.obj"))
    r = repair(m.V, m.F)
    assert r.certified and _same_faces(m.V, m.F, r.V, r.F)
    assert _volume(r.V, r.F) == pytest.approx(_volume(m.V, m.F), rel=1e-12)
