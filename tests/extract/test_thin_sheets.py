"""Thin sheets (issue 20, DESIGN.md §5b): found on the arranged faces, thickened into certified shells."""

from __future__ import annotations

import igl
import numpy as np
import pytest

import meshfix
from meshfix import synthetic
from meshfix.errors import OptionError
from meshfix.extract.exact.arrangement import arrange
from meshfix.extract.exact.patch_labels import label_faces
from meshfix.extract.exact.thin_sheets import find_sheets
from meshfix.extract.thicken import SLACK, shell_points, thicken
from meshfix.geometry import face_areas

DIAG = float(np.sqrt(3.0))  # the box's diagonal: the wing's span (2) is inside it in x, not in z
WINGS = {"flat": (0.0, False), "cambered": (0.08, False), "double-sided": (0.0, True)}


def _surface_samples(V, F, n, rng):
    """n points on (V, F), uniform by area."""
    a = face_areas(V, F)
    f = rng.choice(len(F), n, p=a / a.sum())
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    P = V[F[f]]
    return P[:, 0] + r[:, :1] * (P[:, 1] - P[:, 0]) + r[:, 1:] * (P[:, 2] - P[:, 0])


def _distance(V, F, Q):
    d2, _, _ = igl.point_mesh_squared_distance(Q, V, F)
    return np.sqrt(d2)


def _volume(V, F):
    P = V[F]
    return float(np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0)


CASES = [pytest.param(k, t, marks=[] if (k, t) in {("flat", 0.01), ("cambered", 0.002)} else pytest.mark.slow)
         for k in WINGS for t in (0.01, 0.002)]


@pytest.mark.parametrize(("kind", "relative"), CASES)
def test_wing_through_box_becomes_a_certified_shell(kind, relative):
    """A box with a wing through it: certified (no crossings included); every sample on the wing is
    inside the output or within T/2 of it; the output is within T/2·(1 + 1e-6) of the input; the
    volume added is the wing's area outside the box times T (1%); the box's surface outside the
    shell is on the output exactly."""
    camber, double = WINGS[kind]
    V, F, (VW, FW) = synthetic.box_with_wing(camber, double_sided=double)
    T = relative * DIAG
    r = meshfix.repair(V, F, method="exact", thickness=T)
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["no_crossings"]["ok"]
    note = r.report["thin_sheets"]
    assert note["action"] == "thickened" and note["found"]["patches"] == 2
    if double:
        assert note["found"]["double_sided_faces"] > 0
    rng = np.random.default_rng(20)
    S = _surface_samples(VW, FW, 4000, rng)
    inside = igl.fast_winding_number(r.V, r.F, S) > 0.5
    assert (inside | (_distance(r.V, r.F, S) <= T / 2 + 1e-9)).all()
    Q = np.concatenate([r.V, _surface_samples(r.V, r.F, 4000, rng)])
    assert _distance(V, F, Q).max() <= T / 2 * (1 + 1e-6)
    outside = np.abs(VW[FW].mean(axis=1)[:, 0]) > 0.5  # the wing's grid lines meet the box's walls
    expected = face_areas(VW, FW[outside]).sum() * T
    assert abs(_volume(r.V, r.F) - 1.0 - expected) <= 0.01 * expected
    VB, FB = synthetic.subdivided_box()
    B = _surface_samples(VB, FB, 4000, rng)
    VT, FT = thicken(VW, FW, T)
    off_shell = igl.fast_winding_number(VT, FT, B) < 0.5
    assert off_shell.mean() > 0.9
    assert _distance(r.V, r.F, B[off_shell]).max() <= 1e-9  # the cut along the shell is rounded once


def test_drop_keeps_the_box_alone():
    """--sheets drop: the box as before sheets were detected (its volume exactly), the wing reported dropped."""
    V, F, _ = synthetic.box_with_wing(0.08)
    r = meshfix.repair(V, F, method="exact", sheets="drop")
    assert r.certified
    assert abs(_volume(r.V, r.F) - 1.0) < 1e-12
    assert r.report["thin_sheets"]["action"] == "dropped"
    assert r.report["thin_sheets"]["found"]["faces"] > 0


def test_thin_solid_is_not_a_sheet():
    """Two parallel sheets 1e-3 apart facing outward bound a thin solid (mid value 1/2): no sheet is
    found, and thicken gives exactly the result of drop. (Each loop's disk lies on its own sheet and
    cancels it, so the second pass's union is empty: the result is not certified, where a zero-volume
    union of slivers was before; a certified result must have the thin solid's volume.)"""
    VA, FA = synthetic.wing(0.0, n=6)  # n=4 does not certify, with or without this issue (crossing fills)
    VB = VA + [0.0, 0.0, -1e-3]
    V, F = synthetic.concatenate((VA, FA), (VB, FB := FA[:, ::-1].copy()))
    assert len(FB)
    a = meshfix.repair(V, F, method="exact")
    b = meshfix.repair(V, F, method="exact", sheets="drop")
    assert a.report["thin_sheets"]["found"]["faces"] == 0
    assert np.array_equal(a.V, b.V) and np.array_equal(a.F, b.F)
    assert not a.certified or _volume(a.V, a.F) > 0.5 * face_areas(VA, FA).sum() * 1e-3


def test_sheet_alone_is_its_shell():
    """An input that is nothing but an open sheet: thicken gives its shell, certified; drop refuses."""
    V, F = synthetic.wing(0.05, n=6)
    r = meshfix.repair(V, F, method="exact", thickness="1%")
    assert r.certified, r.report["certificate"]["failed"]
    assert abs(_volume(r.V, r.F) - face_areas(V, F).sum() * r.report["thin_sheets"]["thickness"]) < 0.01 * _volume(r.V, r.F)
    with pytest.raises(meshfix.MeshError):
        meshfix.repair(V, F, method="exact", sheets="drop")


def _sheet_with_a_pillar(height=0.8, half_width=0.2):
    """An open heightfield sheet, coarse far out, with a square pillar pushed up from its middle (200
    faces): a sheet (its mid value is about 0), but under the pillar, where no solid is meant, its own
    w is above 1/2 (0.54 at the pillar's foot), as under the folds and overhangs of a scan."""
    t = np.array([0.0, 0.15, 0.3, 0.6, 1.2, 2.5])
    xs = np.r_[-t[:0:-1], t]
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = height * (np.maximum(abs(X), abs(Y)) < half_width)
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    n = len(xs)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    return V, np.r_[np.c_[a, a + n, a + n + 1], np.c_[a, a + n + 1, a + 1]]


def test_folded_sheet_is_compared_without_its_own_winding_number():
    """A sheet whose own w is above 1/2 under a fold is thickened and certified: the winding agreement
    compares with the input whose sheet is replaced by its shell (the sheet's w taken out), which the
    input with its sheet left in (share 0.004 here) is not."""
    from meshfix.extract.agreement import winding_agreement
    from meshfix.winding import winding_number

    V, F = _sheet_with_a_pillar()
    assert winding_number(V, F, np.array([[0.0, 0.0, 0.2]]))[0] > 0.5
    r = meshfix.repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    note = r.report["thin_sheets"]
    assert note["action"] == "thickened" and note["found"]["faces"] == len(F)
    assert r.report["certificate"]["checks"]["winding_agreement"]["disagreeing"] == 0
    # the shell alone is the output here: against the input with its sheet left in, it disagrees
    assert not winding_agreement(r.V, r.F, np.concatenate([V, r.V]), np.concatenate([F, r.F + len(V)]), 0)["ok"]


def test_shell_union_over_the_budget_does_not_start():
    """The shell's union is part of the exact attempt's budget: when its estimate (convex pieces for
    every face here) exceeds the time left, the attempt ends at once and says why (``auto`` then
    falls back); a sheet with the direct shell is estimated at a fraction of that."""
    from meshfix.extract.exact.budget import Deadline
    from meshfix.extract.exact.repair import repair_exact
    from meshfix.extract.exact.sheet_union import SHELL_SECONDS_PER_FACE

    V, F = _pinched_checkerboard()
    budget = 0.75 * SHELL_SECONDS_PER_FACE * len(F)  # 3 s: the stages before it take about 1 s
    r, why = repair_exact(V, F, deadline=Deadline.after(budget))
    assert r is None and why.startswith("thin sheets: estimated"), why
    # the wing, of 4 times as many faces, gets the direct shell: its estimate is well within that
    V, F = synthetic.wing(0.05)
    r, why = repair_exact(V, F, deadline=Deadline.after(budget))
    assert r is not None and r.report["thin_sheets"]["shell"]["direct"]["fallback_faces"] == 0, why


def _pinched_checkerboard(k: int = 20):
    """A k × k/2 checkerboard of quads that touch only at their corners: every vertex a pinch (two
    fans), so no face can have the direct shell and every one needs convex pieces."""
    X, Y = np.meshgrid(np.linspace(0, 1, k + 1), np.linspace(0, 0.5, k // 2 + 1), indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    i, j = [a.ravel() for a in np.meshgrid(np.arange(k), np.arange(k // 2), indexing="ij")]
    a = (i * (k // 2 + 1) + j)[(i + j) % 2 == 0]
    return V, np.r_[np.c_[a, a + k // 2 + 1, a + k // 2 + 2], np.c_[a, a + k // 2 + 2, a + 1]]


def _box_beside_checkerboard():
    """A closed box above the checkerboard of pinched quads (every face needs convex pieces)."""
    VS, FS = _pinched_checkerboard()
    VB, FB = synthetic.cube(size=0.5, center=(0.5, 0.25, 1.0))
    V, F = synthetic.concatenate((VB, FB), (VS, FS))
    return V, F, len(FB), len(FS)


def test_shell_union_over_the_budget_drops_the_sheets_of_a_certified_solid():
    """A closed box beside a sheet whose shell union is estimated over the time left: the attempt does
    not end (``auto`` would remesh everything on the grid); the box comes out exact and certified with
    the sheet dropped, and the report says why."""
    from meshfix.extract.exact.budget import Deadline
    from meshfix.extract.exact.repair import repair_exact
    from meshfix.extract.exact.sheet_union import SHELL_SECONDS_PER_FACE

    V, F, n_box, n_sheet = _box_beside_checkerboard()
    r, why = repair_exact(V, F, deadline=Deadline.after(0.75 * SHELL_SECONDS_PER_FACE * n_sheet))
    assert r is not None and why is None, why
    note = r.report["thin_sheets"]
    assert note["action"] == "dropped" and note["reason"].startswith("not thickened: thin sheets: estimated")
    assert r.report["certificate"]["ok"] and len(r.F) == n_box


@pytest.mark.parametrize("error", ["timeout", "failure"])
def test_shell_that_cannot_be_built_leaves_a_solid_certified_without_the_sheets(monkeypatch, error):
    """The direct shell's native call runs out of time (a timeout, not a failed thickening: the sheets
    are dropped as over the budget) or fails: either way the result has no sheet, and it is compared
    with the input's w with the sheets taken out (a cupped sheet has w above 1/2 under it)."""
    from meshfix.errors import MeshError
    from meshfix.extract.exact import sheet_union
    from meshfix.extract.exact.budget import ExactTimeout
    from meshfix.extract.exact.repair import repair_exact

    def broken(*args, **kwargs):
        raise ExactTimeout("thin sheets: ran over") if error == "timeout" else MeshError("no shell")

    monkeypatch.setattr(sheet_union, "offset_shell", broken)
    monkeypatch.setattr(sheet_union, "run_native", lambda fn, *a, deadline=None, stage="", **k: fn(*a, **k))
    V, F, n_box, n_sheet = _box_beside_checkerboard()
    r, why = repair_exact(V, F)
    assert r is not None and why is None, why
    note = r.report["thin_sheets"]
    assert note["action"] == ("dropped" if error == "timeout" else "failed"), note
    assert r.report["certificate"]["ok"] and len(r.F) == n_box
    if error == "failure":  # the reference has the sheet's faces taken out (added reversed)
        from meshfix.extract.exact.surface import exact_surface

        _, reference, _ = sheet_union.apply_sheets(exact_surface(V, F), V, F, F)
        assert reference is not None and len(reference[1]) == len(F) + n_sheet


def test_grid_method_adds_the_shell():
    """harnack with thicken: certified, and the wing's samples are inside the output or within T/2 of it."""
    V, F, (VW, FW) = synthetic.box_with_wing(0.0)
    r = meshfix.repair(V, F, method="harnack", resolution=24, thickness=0.01 * DIAG)
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["thin_sheets"]["action"] == "thickened"
    S = _surface_samples(VW, FW, 2000, np.random.default_rng(1))
    inside = igl.fast_winding_number(r.V, r.F, S) > 0.5
    assert (inside | (_distance(r.V, r.F, S) <= 0.005 * DIAG + 1e-9)).all()


def test_shell_points_within_half_thickness():
    """Every point a shell piece is the hull of is within T/2·(1 + SLACK) of the sheet (so, by
    convexity, the whole piece is), on a wing curved in two directions."""
    V, F = synthetic.wing(0.0, n=6)
    V[:, 2] = 0.1 * V[:, 0] ** 2 - 0.2 * V[:, 1] ** 2
    T = 0.02
    P = np.concatenate(shell_points(V, F, T))
    assert _distance(V, F, P).max() <= T / 2 * (1 + SLACK) + 1e-12


def test_cancelled_coincident_faces_are_a_double_sided_sheet():
    """Coincident faces of opposite orientation cancel in the arrangement; outside the solid they are
    a double-sided sheet, kept once."""
    Vc, Fc = synthetic.cube()
    VW, FW = synthetic.wing(0.0, span=0.3, chord=0.3, n=2)
    VW = VW + [2.0, 0.0, 0.0]
    V, F = synthetic.concatenate((Vc, Fc), (VW, FW))
    F = np.concatenate([F, F[len(Fc):, ::-1]])
    arr = arrange(V, F)
    lab = label_faces(arr.V, arr.F, arr.mult)
    s = find_sheets(arr.V, arr.F, arr.mult, lab.patch, lab.n_patches, cancelled=arr.cancelled)
    assert len(s.double) == len(FW) and s.report["double_sided_faces"] == len(FW)
    assert not s.outside.any()


@pytest.mark.parametrize("bad", [{"sheets": "keep"}, {"thickness": -1}, {"thickness": "200%"},
                                 {"thickness": "thin"}, {"sheets": "drop", "thickness": 0.1}])
def test_bad_sheet_options_are_refused(bad):
    """Unknown --sheets, a thickness that is not positive or not a percentage in (0, 100], or a
    thickness with drop: one OptionError before any work."""
    V, F = synthetic.cube()
    with pytest.raises(OptionError):
        meshfix.repair(V, F, **bad)


def test_union_with_sheets_refuses_an_open_solid_by_mesherror():
    """A solid that is not closed (manifold3d 4.x raises ManifoldError, 3.x returns a status): one
    MeshError, which the callers turn into sheets dropped or failed, never a traceback."""
    from meshfix.errors import MeshError
    from meshfix.extract.thicken import union_with_sheets

    V, F = synthetic.cube()
    with pytest.raises(MeshError, match="not a manifold3d manifold"):
        union_with_sheets(V, F[2:], np.arange(len(F) - 2), V, F[:2], 0.01)


def test_uncertified_union_with_the_shells_drops_the_sheets(monkeypatch):
    """Where the union of the solid with the shells does not certify (here made to lose a face) and the
    exact result without them does, the exact method keeps the latter, with the sheets reported
    dropped and why, as the grid methods do: the box alone, certified, its volume exactly."""
    from dataclasses import replace

    import meshfix.extract.exact.sheet_union as sheet_union

    real = sheet_union.union_with_sheets

    def broken(*args, **kwargs):
        u = real(*args, **kwargs)
        return replace(u, F=u.F[:-1], birth=u.birth[:-1])

    monkeypatch.setattr(sheet_union, "union_with_sheets", broken)
    V, F, _ = synthetic.box_with_wing(0.0)
    r = meshfix.repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    note = r.report["thin_sheets"]
    assert note["action"] == "dropped" and "edges_two_faces_opposite" in note["reason"]
    assert abs(_volume(r.V, r.F) - 1.0) < 1e-12
