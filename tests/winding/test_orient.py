"""Orientation pre-pass: consistent, outward faces; duplicates and twins merged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.extract.certify import certify
from meshfix.winding import winding_number
from meshfix.winding.orient import orient


def _closed_outward(V, F) -> bool:
    c = certify(V, F)["checks"]
    return c["edges_two_faces_opposite"]["ok"] and c["outward_positive_volume"]["ok"]


def test_clean_sphere_untouched(sphere):
    """A closed outward sphere comes back face for face, with nothing flipped."""
    V, F = sphere
    o = orient(V, F)
    assert np.array_equal(o.F, F)
    assert o.report["flipped_faces"] == 0 and not o.report["inverted"]
    json.dumps(o.report)


def test_inverted_mesh_is_flipped(inverted_sphere):
    """Every face of an inverted sphere is reversed and the input is reported inverted."""
    V, F = inverted_sphere
    o = orient(V, F)
    assert o.report["inverted"] and o.report["flipped_faces"] == len(F)
    assert _closed_outward(V, o.F)


def test_flipped_patch_is_made_consistent(flipped_patch):
    """After orientation w is 1 at the centre of a sphere with a flipped patch, and its edges pair up."""
    V, F = flipped_patch
    o = orient(V, F)
    assert 0 < o.report["flipped_faces"] < len(F) / 2
    assert _closed_outward(V, o.F)
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] == pytest.approx(1.0)


def test_soup_is_welded(sphere_soup):
    """An unwelded soup of a sphere becomes one closed outward patch on the same V."""
    V, F = sphere_soup
    o = orient(V, F)
    assert o.report["patches"] == 1 and o.report["closed_patches"] == 1
    assert o.F.max() < len(V)
    assert np.allclose(V[o.F], V[F])  # same triangles, only indices changed


def test_duplicates_removed(doubled_sphere):
    """Exactly duplicated faces are kept once (w = 1 inside, not 2)."""
    V, F = doubled_sphere
    o = orient(V, F)
    assert o.report["duplicates_removed"] == len(F) // 2
    assert len(o.F) == len(F) // 2
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] == pytest.approx(1.0)


def test_double_sided_sheet_is_merged(sphere):
    """A sphere whose every face has a reversed twin (w = 0 everywhere) is reduced to one outward copy."""
    V, F = sphere
    twin = np.concatenate([F, F[:, ::-1]])
    assert abs(winding_number(V, twin, [[0, 0, 0]], method="exact")[0]) < 1e-9
    o = orient(V, twin)
    assert o.report["merged_twins"] == len(F) and len(o.F) == len(F)
    assert _closed_outward(V, o.F)


def test_open_inverted_patch_is_flipped(holey_sphere):
    """An inverted sphere with holes is flipped by the sign of its own winding number."""
    V, F = synthetic.invert(*holey_sphere)
    o = orient(V, F)
    assert o.report["closed_patches"] == 0 and o.report["inverted"]
    assert winding_number(V, o.F, [[0, 0, 0]], method="exact")[0] > 0.5


def test_each_shell_outward(inner_shell):
    """Nested and separate closed shells are each oriented outward (so w > 1/2 is their union)."""
    apart = synthetic.concatenate(synthetic.icosphere(2),
                                  synthetic.invert(*synthetic.icosphere(2, center=(3, 0, 0))))
    for (V, F), Q in ((inner_shell, [[0, 0, 0], [0.75, 0, 0]]), (apart, [[0, 0, 0], [3, 0, 0]])):
        o = orient(V, F)
        assert o.report["closed_patches"] == 2
        assert winding_number(V, o.F, Q, method="exact").min() > 0.5


def test_degenerate_faces_dropped(sphere):
    """Faces with a repeated corner are dropped and counted."""
    V, F = sphere
    o = orient(V, np.concatenate([F, [[0, 0, 1], [2, 3, 3]]]))
    assert o.report["degenerate_dropped"] == 2 and len(o.F) == len(F)


def test_bad_input_raises():
    """Malformed faces raise MeshError, not a numpy error."""
    with pytest.raises(MeshError):
        orient(np.zeros((3, 3)), [[0, 1, 5]])


def _cylinder_sheet(n=40, arc=2.0):
    u, v = np.meshgrid(np.linspace(0, arc, n), np.linspace(0, 1, n), indexing="ij")
    V = np.stack([np.cos(u), np.sin(u), v], -1).reshape(-1, 3)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    return V, np.concatenate([np.stack([i, i + n, i + 1], 1), np.stack([i + 1, i + n, i + n + 1], 1)])


@pytest.mark.parametrize("case", ["holey", "holey_inverted", "sheet_out", "sheet_in", "flat_out", "flat_in"])
def test_boundary_score_agrees_with_libigl(case, monkeypatch):
    """The boundary-only winding score used for large open patches (cones over the holes for the
    enclosed volume, Ω mod 4π from the boundary otherwise) orients every patch as libigl's winding
    number does: holey spheres either way round, curved and flat open sheets either way round."""
    import meshfix.winding.orient as om

    V, F = {
        "holey": lambda: synthetic.with_holes(*synthetic.icosphere(3)),
        "holey_inverted": lambda: synthetic.invert(*synthetic.with_holes(*synthetic.icosphere(3))),
        "sheet_out": lambda: _cylinder_sheet(),
        "sheet_in": lambda: (lambda V, F: (V, F[:, ::-1]))(*_cylinder_sheet()),
        "flat_out": lambda: _cylinder_sheet(arc=0.3),
        "flat_in": lambda: (lambda V, F: (V, F[:, ::-1]))(*_cylinder_sheet(arc=0.3)),
    }[case]()
    want = om.orient(V, F)
    monkeypatch.setattr(om, "LARGE_PATCH", 10)
    got = om.orient(V, F)
    assert np.array_equal(got.F, want.F)
    assert got.report == want.report


def test_weld_matches_numpy_unique_with_signed_zeros():
    """Welding by one lexsort groups exactly the rows np.unique(axis=0) groups, -0.0 with 0.0
    included, and each vertex maps to the first of its group."""
    from meshfix.winding.orient import _first_of_equal_rows

    rng = np.random.default_rng(5)
    V = rng.integers(-2, 3, size=(500, 3)).astype(np.float64) * 0.5
    V[rng.random(500) < 0.2, 0] *= -1.0  # some -0.0 among the zeros
    rep, n = _first_of_equal_rows((V + 0.0).view(np.uint64))
    _, first, inv = np.unique(V, axis=0, return_index=True, return_inverse=True)
    assert n == len(first)
    assert np.array_equal(rep, first[inv.ravel()])
