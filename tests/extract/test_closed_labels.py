"""Labels of arrangements with no singular edge from one sample pair per patch (closed_labels), against
the seven-face vote (label_faces) and the thin-sheet samples (find_sheets) on the same faces."""

from __future__ import annotations

import igl
import numpy as np
import pytest

import meshfix
from meshfix import synthetic
from meshfix.extract.exact.arrangement import arrange
from meshfix.extract.exact.patch_labels import closed_labels, label_faces
from meshfix.extract.exact.surface import exact_surface
from meshfix.extract.exact.thin_sheets import find_sheets, patch_sheets
from meshfix.winding import direct
from meshfix.winding.direct import direct_winding_number


def _sphere(r=1.0, c=(0.0, 0.0, 0.0), inverted=False, sub=2):
    V, F = synthetic.icosphere(sub, radius=r, center=c)
    return synthetic.invert(V, F) if inverted else (V, F)


CLOSED = {
    "nested": [_sphere(), _sphere(0.5)],  # w = 2 in the inner one: its faces are inside, dropped
    "cavity": [_sphere(), _sphere(0.5, inverted=True)],
    "island in a cavity": [_sphere(), _sphere(0.6, inverted=True), _sphere(0.3)],
    "inverted alone": [_sphere(inverted=True)],  # w = -1 inside: nothing straddles 1/2
    "inverted around a sphere": [_sphere(inverted=True), _sphere(0.5)],  # w = 0 in the inner one
    "coincident shells": [synthetic.duplicated_faces(*synthetic.icosphere(2))],  # multiplicity 2
    "three coincident, one reversed": [_sphere(), _sphere(), _sphere(inverted=True), _sphere(0.4)],
    "cubes sharing a face": [synthetic.cube(), synthetic.cube(center=(1.0, 0.0, 0.0))],
    "cubes sharing an edge": [synthetic.cube(), synthetic.cube(center=(1.0, 1.0, 0.0))],
    "cubes sharing a corner": [synthetic.cube(), synthetic.cube(center=(1.0, 1.0, 1.0))],
    "cube in a cube, touching": [synthetic.cube(2.0), synthetic.cube(center=(0.5, 0.5, 0.5))],
    "one crossing neighbour": [_sphere(), _sphere(0.3, (1.0, 0.0, 0.0))],
    "crossing spheres, one nested": [_sphere(), _sphere(c=(0.8, 0.0, 0.0)), _sphere(0.3, (0.4, 0.0, 0.0))],
}


def _arranged(parts):
    V, F = synthetic.concatenate(*parts)
    return arrange(V, F)


@pytest.mark.parametrize("case", list(CLOSED))
def test_one_sample_per_patch_labels_every_face_as_the_vote_does(case):
    """Every face's keep and flip, and every patch's thin-sheet class, equal those of the seven-face
    vote and of the sheet samples on the whole arrangement; the sides come from the whole mesh (w in
    front is not 0 on nested, inverted and coincident shells)."""
    arr = _arranged(CLOSED[case])
    c = closed_labels(arr.V, arr.F, arr.mult)
    assert c is not None
    lab = label_faces(arr.V, arr.F, arr.mult)
    assert lab.report["mixed_patches"] == 0
    assert np.array_equal(c.labels.patch, lab.patch)
    assert np.array_equal(c.labels.keep, lab.keep)
    assert np.array_equal(c.labels.flip & c.labels.keep, lab.flip & lab.keep)
    assert np.allclose(c.front, np.round(c.front), atol=1e-9) and np.allclose(c.back, np.round(c.back), atol=1e-9)
    fast = patch_sheets(arr.V, arr.F, c.labels.patch, (c.front + c.back) / 2)
    slow = find_sheets(arr.V, arr.F, arr.mult, lab.patch, lab.n_patches, cancelled=arr.cancelled)
    assert np.array_equal(fast.outside, slow.outside) and np.array_equal(fast.inside, slow.inside)


def test_nesting_decides_the_sides():
    """The sides are the whole mesh's w: an island in a cavity in a sphere has 0|1, 1|0 (reversed: the
    cavity) and 0|1 again; the inner sphere of a nested pair 1|2 and is dropped."""
    arr = _arranged(CLOSED["island in a cavity"])
    c = closed_labels(arr.V, arr.F, arr.mult)
    assert c.labels.keep.all() and not c.labels.flip.any()
    assert sorted(zip(np.round(c.front).tolist(), np.round(c.back).tolist())) == [(0, 1), (0, 1), (0, 1)]
    arr = _arranged(CLOSED["nested"])
    c = closed_labels(arr.V, arr.F, arr.mult)
    assert sorted(zip(np.round(c.front).tolist(), np.round(c.back).tolist())) == [(0, 1), (1, 2)]
    assert c.labels.keep.sum() == len(arr.F) // 2


@pytest.mark.parametrize("case", ["shell and a sheet outside", "box with a wing", "a hole"])
def test_singular_edges_take_the_vote(case):
    """An open sheet beside or through a closed shell, or a hole, leaves singular edges: w is not an
    integer, and closed_labels declines."""
    if case == "shell and a sheet outside":
        VW, FW = synthetic.wing()
        V, F = synthetic.concatenate(synthetic.icosphere(2), (VW + [0.0, 0.0, 2.0], FW))
    elif case == "box with a wing":
        V, F, _ = synthetic.box_with_wing()
    else:
        V, F = synthetic.icosphere(2)
        F = F[1:]
    arr = arrange(V, F)
    assert closed_labels(arr.V, arr.F, arr.mult) is None


def test_a_sample_next_to_another_face_declines():
    """Two coincident-but-one-offset shells closer than the sample offset: the sample pair of one
    crosses the other, its jump is not its multiplicity, and closed_labels declines (with no cap on
    the offset)."""
    V, F = synthetic.concatenate(_sphere(), _sphere(1.0 + 1e-4))
    arr = arrange(V, F)
    assert closed_labels(arr.V, arr.F, arr.mult, offset=1.0, max_offset=1.0) is None
    assert closed_labels(arr.V, arr.F, arr.mult) is not None  # the default offset is below the gap


def test_exact_surface_of_a_closed_input_uses_one_sample_per_patch():
    """The exact surface of a sphere with a cavity and an island takes the one-sample labels, keeps
    every face, and repairs certified."""
    V, F = synthetic.concatenate(*CLOSED["island in a cavity"])
    r = exact_surface(V, F)
    assert r.report["labels"]["via"].startswith("one sample per patch")
    assert r.report["kept"]["faces"] == len(F)
    assert meshfix.repair(V, F, method="exact").certified


@pytest.mark.parametrize("how", ["numpy", "serial", "parallel"])
def test_direct_winding_number_is_libigl_exact(how, monkeypatch):
    """The direct sum equals igl.winding_number to rounding on an open mesh, near and far from it, in
    numpy and compiled (one thread, and the parallel kernel)."""
    monkeypatch.setattr(direct, "_compiled", lambda n_faces: how != "numpy")
    if how == "parallel":
        monkeypatch.setattr(direct, "PARALLEL_MIN_WORK", 0)
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[0.0, 0.0, 1.0]], 0.5)
    rng = np.random.default_rng(1)
    Q = np.concatenate([rng.normal(size=(20, 3)), V[F[:12]].mean(axis=1) * (1 + 1e-7)])
    w = direct_winding_number(V, F, Q)
    assert np.abs(w - igl.winding_number(V, F, Q)).max() < 1e-12
    assert 0.05 < np.abs(w).max() and np.abs(w - np.round(w)).max() > 0.05  # open: not integers


def test_split_sheets_splits_a_pinch_and_returns_a_manifold_input_as_it_is():
    """Two cubes touching at a corner: that vertex gets a second copy; one cube alone, or two apart,
    come back with the same vertices and faces (the shortcut when every vertex has one sheet)."""
    from meshfix.extract.exact.manifold_split import split_sheets

    V, F = synthetic.concatenate(synthetic.cube(), synthetic.cube(center=(1.0, 1.0, 1.0)))
    arr = arrange(V, F)
    V2, F2, rep = split_sheets(arr.V, arr.F)
    assert rep == {"nonmanifold_edges": 0, "split_vertices": 1} and len(V2) == len(arr.V) + 1
    for parts in ([synthetic.cube()], [synthetic.cube(), synthetic.cube(center=(3.0, 0.0, 0.0))]):
        V, F = synthetic.concatenate(*parts)
        V2, F2, rep = split_sheets(V, F)
        assert rep["split_vertices"] == 0 and V2 is V and np.array_equal(F2, F)


def test_many_patches_on_many_faces_take_the_fast_winding_number(monkeypatch):
    """Over the exact budget, and where the direct sum is not the cheapest, the sides come from the
    fast winding number (error ~3e-3), and the labels are the same."""
    from meshfix.extract.exact import patch_labels

    arr = _arranged(CLOSED["crossing spheres, one nested"])
    exact = closed_labels(arr.V, arr.F, arr.mult)
    monkeypatch.setattr(patch_labels, "EXACT_BUDGET", 0)
    monkeypatch.setattr(direct, "cheaper", lambda n_faces, n_points: False)
    fast = closed_labels(arr.V, arr.F, arr.mult)
    assert exact.labels.report["winding_method"] == "exact" and fast.labels.report["winding_method"] == "fast"
    assert np.array_equal(fast.labels.keep, exact.labels.keep) and np.array_equal(fast.labels.flip, exact.labels.flip)
    assert np.abs(fast.front - exact.front).max() < 0.01
