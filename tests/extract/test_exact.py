"""The exact method (issue 10): the input's own triangles where they bound w > 1/2, plus hole fills."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.exact.holes import hole_loops
from meshfix.extract.exact.triangulate import min_area_triangulation
from meshfix.extract.intersections import crossing_pairs
from meshfix.extract.metrics import sample_surface
from meshfix.pipeline import repair
from meshfix.winding import singular_edges, winding_number


def _diag(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def _kept_share(V_in, F_in, r, rng, samples=4000):
    """Share of sampled input points within 1e-7 of the diagonal of the output surface."""
    import igl

    P = sample_surface(V_in, F_in, samples, rng)
    d = np.sqrt(igl.point_mesh_squared_distance(P, r.V, r.F)[0])
    return float((d <= 1e-7 * _diag(V_in)).mean())


def _check(r):
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["method"] == "exact"
    assert r.report["certificate"]["checks"]["no_crossings"]["crossing_pairs"] == 0


def _holey_torus():
    V, F = synthetic.torus(n_major=40, n_minor=20)
    return synthetic.remove_faces(V, F, [[1.35, 0, 0], [-1.0, 0, 0.35], [0, 0.65, 0]], 0.2)


HOLE_ONLY = {
    "holey_sphere": lambda: synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0], [0, 0, 1]], 0.3),
    "open_cube": lambda: (synthetic.cube()[0], synthetic.cube()[1][2:]),
    "holey_torus": _holey_torus,
    "far_holey_sphere": lambda: (lambda V, F: (V * 1e3 + 1e5, F))(
        *synthetic.with_holes(*synthetic.icosphere(3), n_holes=3, radius=0.3)),
}


@pytest.mark.parametrize("name", sorted(HOLE_ONLY))
def test_hole_only_keeps_input_and_fills_on_sheet(name, rng):
    """Hole-only inputs: >= 98% of the input kept exactly, faces <= 1.3 in + 2 boundary edges,
    fill interior vertices within 1e-9 of w = 1/2 (exact libigl w of the input), no crossings."""
    V, F = HOLE_ONLY[name]()
    r = repair(V, F, method="exact", fill="sheet")
    _check(r)
    assert _kept_share(V, F, r, rng) >= 0.98
    n_boundary = len(singular_edges(F)[0])
    assert len(r.F) <= 1.3 * len(F) + 2 * n_boundary
    assert r.report["output"]["holes_filled"] == len(hole_loops(F))
    kept = r.report["output"]["kept_faces"]
    fill_faces = r.F[kept:]
    interior = np.setdiff1d(np.unique(fill_faces), np.unique(r.F[:kept]))
    assert len(interior) > 0
    w = winding_number(V, F, r.V[interior], method="exact")
    assert np.abs(w - 0.5).max() <= 1e-9
    assert r.report["added"]["min_angle_deg"] > 1.0
    assert len(crossing_pairs(r.V, r.F)) == 0


def test_fair_fill_is_closer_to_the_sphere_than_the_sheet():
    """On a sphere with a small hole, the faired fill (Liepa) lies closer to the missing sphere than the
    sheet, and its change of the solid is within the fair budget (it stays faired, the certificate's
    winding agreement holds)."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0]], 0.2)
    err = {}
    for fill in ("sheet", "fair"):
        r = repair(V, F, method="exact", fill=fill)
        _check(r)
        kept = r.report["output"]["kept_faces"]
        inner = np.setdiff1d(np.unique(r.F[kept:]), np.unique(r.F[:kept]))
        err[fill] = float(np.abs(np.linalg.norm(r.V[inner], axis=1) - 1.0).mean())
    assert r.report["added"]["fair_kept_on_sheet"] == 0
    assert err["fair"] < 0.5 * err["sheet"]


def test_fair_fill_that_changes_the_solid_stays_on_the_sheet():
    """A faired fill whose volume change against the sheet exceeds the budget (a cap of 30° on a unit
    sphere: about 0.05, 7e-3 of the bounding box) is not {w > 1/2}: that hole keeps its sheet fill, and
    the output is the sheet's, certified with its winding agreement run."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0]], 0.5)
    out = {fill: repair(V, F, method="exact", fill=fill) for fill in ("sheet", "fair")}
    for r in out.values():
        _check(r)
        assert r.report["certificate"]["checks"]["winding_agreement"]["run"]
    assert out["fair"].report["added"]["fair_kept_on_sheet"] == 1
    assert np.array_equal(out["fair"].V, out["sheet"].V)


def _manifold_union_volume(*meshes):
    import manifold3d

    solids = [manifold3d.Manifold(manifold3d.Mesh64(np.array(V, np.float64), np.array(F, np.uint64)))
              for V, F in meshes]
    u = solids[0]
    for s in solids[1:]:
        u = u + s
    return float(u.volume())


def _volume(r):
    return r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]


def _on_input(r, V, F, rng):
    """99th percentile of output-to-input distance, as a fraction of the diagonal."""
    import igl

    P = sample_surface(r.V, r.F, 4000, rng)
    d = np.sqrt(igl.point_mesh_squared_distance(P, V, F)[0])
    return float(np.percentile(d, 99)) / _diag(V)


def test_overlapping_copies_exact_union(rng):
    """Two overlapping spheres: the output lies on the input and has the volume of manifold3d's union;
    closed shells take manifold3d's union, and the labelled path (arrangement and labels) agrees."""
    from meshfix.extract.exact import exact_surface

    a, b = synthetic.icosphere(3), synthetic.icosphere(3, center=(0.8, 0, 0))
    V, F = synthetic.concatenate(a, b)
    r = repair(V, F, method="exact")
    _check(r)
    assert len(crossing_pairs(V, F)) > 0
    assert r.report["extraction"]["arrangement"]["via"] == "manifold3d batch_boolean union"
    assert _volume(r) == pytest.approx(_manifold_union_volume(a, b), rel=1e-9)
    assert _on_input(r, V, F, rng) <= 1e-7
    lab = exact_surface(V, F)  # no coplanar crossing: the labelled path decides every patch
    assert "via" not in lab.report["arrangement"]
    c = certify(lab.V, lab.F)
    assert c["ok"], c["failed"]
    assert c["checks"]["outward_positive_volume"]["volume"] == pytest.approx(_volume(r), rel=1e-9)


def test_coplanar_overlap_takes_the_union_first(rng):
    """Two cubes that overlap with a shared face plane (coplanar crossing pairs): a closed input the
    labelled path may not decide; manifold3d's union of the shells runs first, and libigl's union
    agrees; the volume is manifold3d's union."""
    a, b = synthetic.cube(), synthetic.cube(center=(0.5, 0.3, 0.0))
    V, F = synthetic.concatenate(a, b)
    from meshfix.extract.exact.surface import exact_union

    r = repair(V, F, method="exact")
    _check(r)
    assert r.report["extraction"]["arrangement"]["via"] == "manifold3d batch_boolean union"  # closed shells
    assert _volume(r) == pytest.approx(_manifold_union_volume(a, b), rel=1e-9)
    assert _on_input(r, V, F, rng) <= 1e-7
    u = exact_union(V, F)  # libigl's union, which closed inputs manifold3d cannot take still use
    c = certify(u.V, u.F)
    assert c["ok"], c["failed"]
    assert c["checks"]["outward_positive_volume"]["volume"] == pytest.approx(_volume(r), rel=1e-9)


def test_inner_shell_dropped(inner_shell, rng):
    """A sphere hiding a smaller one: the output is the outer sphere alone, its volume exact."""
    r = repair(*inner_shell, method="exact")
    _check(r)
    outer = synthetic.icosphere(3)
    assert len(r.F) == len(outer[1])
    assert _volume(r) == pytest.approx(_manifold_union_volume(outer), rel=1e-12)
    fates = sorted(c["fate"] for c in r.report["components"])
    assert fates == ["inside union", "on surface"]


def test_duplicated_faces_merged(sphere):
    """Every face stored twice (w = 2 inside): the output is the sphere's own faces, once."""
    V, F = sphere
    r = repair(V, np.concatenate([F, F]), method="exact")
    _check(r)
    assert len(r.F) == len(F)
    assert _volume(r) == pytest.approx(_manifold_union_volume(sphere), rel=1e-12)


@pytest.mark.parametrize("case", ["flipped_patch", "inverted_sphere", "sphere_soup"])
def test_orientation_and_soup_give_the_sphere(case, request, sphere):
    """A flipped patch, an inverted sphere and an unwelded soup all come out as the outward sphere itself."""
    V, F = request.getfixturevalue(case)
    r = repair(V, F, method="exact")
    _check(r)
    assert len(r.F) == len(sphere[1])
    assert _volume(r) == pytest.approx(_manifold_union_volume(sphere), rel=1e-12)


def test_double_sided_sheet_exact(sphere):
    """A sphere stored with both orientations of every face: the orientation pass keeps one of
    each pair of reversed twins, so exact sees the closed sphere and keeps exactly its faces."""
    V, F = sphere
    r = repair(V, np.concatenate([F, F[:, ::-1]]), method="exact")
    _check(r)
    assert len(r.F) == len(F)
    assert _volume(r) == pytest.approx(_manifold_union_volume(sphere), rel=1e-12)


def test_double_sided_sheet_auto_chooses_exact(sphere):
    """auto on the double-sided sphere takes the exact path (it certifies): no fallback recorded."""
    V, F = sphere
    r = repair(V, np.concatenate([F, F[:, ::-1]]), method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "exact" and r.report["fallback"] is None


def test_two_cubes_touching_along_an_edge_become_two_sheets():
    """Two cubes sharing an edge: the edge's four faces are paired into two manifold sheets."""
    a, b = synthetic.cube(), synthetic.cube(center=(1, 1, 0))
    r = repair(*synthetic.concatenate(a, b), method="exact")
    _check(r)
    assert r.report["extraction"]["sheets"]["nonmanifold_edges"] == 1
    assert r.report["certificate"]["checks"]["components"]["shells"] == 2
    assert _volume(r) == pytest.approx(2.0, rel=1e-12)


def test_auto_falls_back_with_reason(monkeypatch, holey_sphere):
    """When exact cannot produce a mesh, auto returns the certified grid result and records why."""
    import meshfix.extract.exact.repair as er

    monkeypatch.setattr(er, "exact_surface", _raise_failure)
    r = repair(*holey_sphere, method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "harnack"
    assert "fill: forced" in r.report["fallback"]["reason"]
    with pytest.raises(Exception, match="forced"):
        repair(*holey_sphere, method="exact")


def _raise_failure(*args, **kwargs):
    from meshfix.extract.exact.surface import ExactError

    raise ExactError("fill", "forced for the test")


def test_min_area_triangulation_of_a_planar_polygon():
    """The DP triangulation of a convex planar polygon has the polygon's area, k - 2 triangles."""
    th = np.linspace(0, 2 * np.pi, 13)[:-1]
    P = np.c_[np.cos(th), np.sin(th), np.zeros_like(th)]
    T = min_area_triangulation(P)
    a = 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1).sum()
    assert len(T) == 10 and a == pytest.approx(0.5 * 12 * np.sin(2 * np.pi / 12), rel=1e-12)


def test_crossing_pairs_finds_the_crossing_and_ignores_neighbours():
    """Two triangles through each other are one crossing pair; faces sharing an edge are not."""
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, -1], [0.5, 0.5, 1], [1.5, 1.5, 0.5]], float)
    assert crossing_pairs(V, [[0, 1, 2], [3, 4, 5]]).tolist() == [[0, 1]]
    assert len(crossing_pairs(*synthetic.icosphere(2))) == 0


def test_closed_input_union_path(monkeypatch):
    """A closed input whose labelled patches cannot be used goes through libigl's exact boolean union:
    certified, with manifold3d's union volume."""
    import meshfix.extract.exact.repair as er

    monkeypatch.setattr(er, "_union_first", lambda *a: (None, None, None))  # as when mesh_boolean refuses the input
    monkeypatch.setattr(er, "exact_surface", _raise_failure)
    a, b = synthetic.icosphere(2), synthetic.icosphere(2, center=(0.7, 0.2, 0))
    r = repair(*synthetic.concatenate(a, b), method="exact")
    _check(r)
    assert "forced" in r.report["kept"]["first_attempt"]
    assert _volume(r) == pytest.approx(_manifold_union_volume(a, b), rel=1e-9)


def _band_hole():
    """A sphere missing an equatorial band (|z| <= 0.12)."""
    V, F = synthetic.icosphere(3)
    return V, F[np.abs(V[F].mean(axis=1)[:, 2]) > 0.12]


def _no_fill_fill_mend(monkeypatch):
    """The second pass as it was before fills crossing only each other were arranged (issue 16)."""
    import meshfix.extract.exact.repair as er

    real = er._second_pass_applies
    monkeypatch.setattr(er, "_second_pass_applies",
                        lambda res, cert: (False, 0, 0) if real(res, cert)[2] else real(res, cert))


def test_band_hole_fills_that_cross_only_each_other_are_arranged():
    """On the band hole exact fills each of its two loops with a disk; the disks cross each other
    only (no provisional face, no kept face crossed: the pass's reason counts them). A level set
    does not cross itself, so they are not both on the sheet: the second pass arranges them, and its
    result, kept because it certifies, has no crossing and the grid method's volume within 0.3% (the
    missing band is 0.9%)."""
    V, F = _band_hole()
    r = repair(V, F, method="exact")
    _check(r)
    why = r.report["second_pass"]["reason"]
    assert "(0 provisional, 0 fills crossing kept faces," in why and "crossing only other fills" in why
    assert r.report["kept"]["share_of_input_area"] > 0.999
    g = repair(V, F, method="harnack", resolution=64)
    assert _volume(r) == pytest.approx(_volume(g), rel=3e-3)


def test_band_hole_under_auto_is_exact_or_falls_back(monkeypatch):
    """auto on the band hole is exact with no fallback; where exact does not certify (the fill
    against fill mend taken away) it is the local fallback, with the failed check as the reason
    (without the local fallback, the grid's: :func:`test_auto_fallback_orients_once`)."""
    r = repair(*_band_hole(), method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "exact" and r.report["fallback"] is None
    _no_fill_fill_mend(monkeypatch)
    r = repair(*_band_hole(), method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "exact" and r.report["fallback"]["to"] == "local"
    assert r.report["fallback"]["reason"] == "certificate failed: no_crossings"


def test_second_pass_arranges_again_while_its_union_crosses(monkeypatch):
    """When a union round leaves crossing faces (CGAL's rounding can make slivers cross), the
    second pass takes the union of its own output again: here the first round is made to return its
    input as it was (a closed mesh whose fill crosses a kept part), and the pass still ends with no
    crossing, after two rounds."""
    import meshfix.extract.exact.surface as es
    from meshfix.winding.orient import orient_input

    V, F = _part_through_hole()
    Fo = orient_input(V, F)[0].F
    res = es.exact_surface(V, Fo, fill="sheet")
    assert len(crossing_pairs(res.V, res.F))  # what the pass must mend
    real, calls = es.exact_union, []

    def first_unchanged(V, F, **kw):
        calls.append(len(F))
        if len(calls) == 1:  # the first round as if its rounding had left every crossing
            return es.union_result(V, F, V, F, np.arange(len(F)), {}, "stand-in", 0.0)
        return real(V, F, **kw)

    monkeypatch.setattr(es, "exact_union", first_unchanged)
    again = es.second_pass(res, V, Fo, "test")
    assert again.report["second_pass"]["rounds"] == 2 and len(calls) == 2
    assert len(crossing_pairs(again.V, again.F)) == 0
    assert (again.birth[: again.report["kept"]["faces"]] >= 0).all()


def _part_through_hole(z=0.85):
    """A sphere with its top cap cut off, and a small closed sphere (centre height z) poking out
    through the hole."""
    V, F = synthetic.icosphere(3)
    F = F[V[F].mean(axis=1)[:, 2] < 0.8]
    return synthetic.concatenate((V, F), synthetic.icosphere(2, radius=0.3, center=(0, 0, z)))


@pytest.mark.parametrize("fill", ["sheet", "fair"])
def test_second_pass_trims_a_fill_through_another_part(fill):
    """The hole's sheet runs on through a closed part that pokes out of it (w = 3/2 there): the fill
    is provisional, the second arrangement pass trims it, and the result is certified with no
    crossing. With ``sheet`` it is the w > 1/2 solid: its volume is the grid method's within 0.3%
    (losing the part above the hole would cost 1.4%)."""
    V, F = _part_through_hole()
    r = repair(V, F, method="exact", fill=fill)
    _check(r)
    assert r.report["second_pass"] is not None
    assert r.report["added"]["fills_through_other_parts"] + r.report["added"]["off_sheet_fills"] >= 1
    if fill == "sheet":
        g = repair(V, F, method="harnack", resolution=64)
        assert _volume(r) == pytest.approx(_volume(g), rel=3e-3)


def test_second_pass_mends_a_sheet_fill_through_an_open_part():
    """An open cap (half of a small sphere) pokes out of a sphere's hole: the hole's fill is on the
    sheet (not provisional) but crosses the cap's kept faces, and the cap's own fill crosses it. A fill
    that crosses a kept face is off the sheet there: the second pass arranges them, and its result,
    used only where it certifies, is certified with no crossing and the grid method's volume within
    0.3%."""
    from meshfix.extract.exact.surface import exact_surface
    from meshfix.extract.intersections import crossing_pairs
    from meshfix.winding.orient import orient_input

    V, F = synthetic.icosphere(3)
    F = F[V[F].mean(axis=1)[:, 2] < 0.8]
    Vc, Fc = synthetic.icosphere(2, radius=0.3, center=(0, 0, 0.9))
    V, F = synthetic.concatenate((V, F), (Vc, Fc[Vc[Fc].mean(axis=1)[:, 0] < -0.2]))
    res = exact_surface(V, orient_input(V, F)[0].F)
    P = crossing_pairs(res.V, res.F)
    is_fill = np.arange(len(res.F)) >= res.report["kept"]["faces"]
    assert (is_fill[P].sum(axis=1) == 1).any() and not res.provisional.any()  # the class: no provisional face
    r = repair(V, F, method="exact")
    _check(r)
    assert "fills crossing kept faces" in r.report["second_pass"]["reason"]
    assert r.report["kept"]["share_of_input_area"] > 0.999
    g = repair(V, F, method="harnack", resolution=64)
    assert _volume(r) == pytest.approx(_volume(g), rel=3e-3)


@pytest.mark.parametrize(("z", "path"), [(0.62, "dropped_crossed"), (0.66, "mixed_against_vote"),
                                         (0.85, "mixed_by_vote")])
def test_part_poking_out_of_a_hole_keeps_its_top(z, path):
    """The small sphere's top pokes out above the fill. Its patch is labelled dropped with every
    sample inside (0.62: the fill crosses it, which finds it), mixed with the vote against keeping
    it (0.66), or mixed and kept (0.85). In each case it is kept whole and the second pass trims it:
    the sphere's top vertex is on the output, and the volume is the grid method's within 0.3%."""
    from meshfix.extract.exact.patch_labels import label_faces

    V, F = _part_through_hole(z)
    lab = label_faces(V, F, np.ones(len(F), np.int64)).report
    assert {"dropped_crossed": lab["mixed_patches"] == 0,
            "mixed_against_vote": lab["mixed_kept_against_vote"] == 1,
            "mixed_by_vote": lab["mixed_patches"] == 1 and lab["mixed_kept_against_vote"] == 0}[path]
    r = repair(V, F, method="exact", fill="sheet")
    _check(r)
    assert r.report["second_pass"] is not None
    if path == "dropped_crossed":
        assert r.report["kept"]["dropped_faces_crossed_by_fills"] > 0
    assert r.V[:, 2].max() == pytest.approx(z + 0.3, abs=1e-9)
    g = repair(V, F, method="harnack", resolution=64)
    assert _volume(r) == pytest.approx(_volume(g), rel=3e-3)


def test_auto_fallback_orients_once(monkeypatch):
    """When auto falls back to the grid (the band hole, exact and local fallback both made to fail),
    the result is certified with exact's failed check as the reason, and the grid method reuses the
    exact attempt's orientation (it cost 3.6 s a second time on a 4.4M-face input)."""
    import meshfix.winding.orient as wo

    calls = []
    real = wo.orient

    def counting(V, F, **kw):
        calls.append(len(F))
        return real(V, F, **kw)

    monkeypatch.setattr(wo, "orient", counting)  # what orient_input, the first step of every method, calls
    import meshfix.extract.local_fallback as lf

    monkeypatch.setattr(lf, "repair_local", lambda *a, **k: (None, []))  # to the grid for the whole mesh
    _no_fill_fill_mend(monkeypatch)
    V, F = _band_hole()  # with the fill against fill mend taken away, exact does not certify
    r = repair(V, F, method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "harnack"
    assert r.report["fallback"]["reason"] == "certificate failed: no_crossings"
    assert len(calls) == 1
    assert r.report["timings"]["total"] >= r.report["timings"]["orient"] + r.report["timings"]["exact_attempt"]
