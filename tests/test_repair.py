"""meshfix.pipeline: certified watertight output for every hard case, on the input surface."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.extract.metrics import surface_distance
from meshfix.pipeline import Repair, repair
from meshfix.winding import winding_number

N = 32


def _check(r: Repair) -> None:
    assert isinstance(r, Repair)
    assert r.certified, r.report["certificate"]["failed"]
    assert r.V.dtype == np.float64 and r.F.dtype == np.int64
    json.dumps(r.report)


@pytest.mark.parametrize("method", ["harnack", "mc"])
def test_holes_are_filled(holey_sphere, sphere, method):
    """A sphere with two holes becomes one certified shell near the sphere, both holes filled."""
    r = repair(*holey_sphere, resolution=N, method=method)
    _check(r)
    assert r.report["output"]["shells"] == 1 and r.report["output"]["holes_filled"] == 2
    assert surface_distance(r.V, r.F, *sphere, samples=5000).hausdorff < 0.03


def test_harnack_vertices_on_input_surface(sphere):
    """On a closed mesh every sparse vertex lies on an input face (exact crossings), unlike marching cubes."""
    V, F = sphere
    r = repair(V, F, resolution=N, method="harnack")
    m = repair(V, F, resolution=N, method="mc")
    import igl

    d_h = np.sqrt(igl.point_mesh_squared_distance(r.V, V, F)[0]).max()
    d_m = np.sqrt(igl.point_mesh_squared_distance(m.V, V, F)[0]).max()
    h = r.report["grid"]["h"]
    assert d_h < 2e-3 * h  # only the T_CLAMP nudge off grid corners
    assert d_m > 0.05 * h
    assert r.report["extraction"]["ambiguous_edges"] == 0


def test_harnack_more_accurate_than_mc(holey_sphere, sphere):
    """At the same N the sparse extraction is at least 3x closer (Chamfer) to the true sphere than marching cubes."""
    c = {m: surface_distance(*(lambda r: (r.V, r.F))(repair(*holey_sphere, resolution=N, method=m)),
                             *sphere, samples=20000).chamfer for m in ("harnack", "mc")}
    assert c["harnack"] * 3 <= c["mc"]


def test_soup(sphere_soup, sphere):
    """A triangle soup (every face unwelded) repairs to the closed sphere."""
    r = repair(*sphere_soup, method="exact")
    _check(r)
    assert r.report["output"]["shells"] == 1
    assert surface_distance(r.V, r.F, *sphere, samples=5000).hausdorff < 0.01


def test_overlapping_copies_union(overlapping_spheres):
    """Two intersecting spheres give their union: one shell, no interior walls, w = 1 in both centres."""
    r = repair(*overlapping_spheres, method="exact")
    _check(r)
    assert r.report["output"]["shells"] == 1
    w = winding_number(r.V, r.F, [[0, 0, 0], [0.8, 0, 0], [0.4, 0, 0], [3, 0, 0]], method="exact")
    assert np.allclose(w, [1, 1, 1, 0], atol=1e-6)
    assert all(c["fate"] == "on surface" for c in r.report["components"])


def test_inner_shell_absorbed(inner_shell):
    """A hidden inner sphere disappears into the union and is reported as inside it."""
    r = repair(*inner_shell, method="exact")
    _check(r)
    assert r.report["output"]["shells"] == 1
    fates = sorted(c["fate"] for c in r.report["components"])
    assert fates == ["inside union", "on surface"]


def test_duplicated_faces(doubled_sphere, sphere):
    """Doubled faces give the single sphere, not a shell at w = 2."""
    r = repair(*doubled_sphere, method="exact")
    _check(r)
    assert r.report["orientation"]["duplicates_removed"] == len(sphere[1])
    assert surface_distance(r.V, r.F, *sphere, samples=5000).hausdorff < 0.01


@pytest.mark.parametrize("method", ["harnack", "mc"])
def test_flipped_patch(flipped_patch, sphere, method):
    """A flipped patch is re-oriented first, so the output is the sphere (DESIGN §5 measured 0.099 without)."""
    r = repair(*flipped_patch, resolution=N, method=method)
    _check(r)
    assert surface_distance(r.V, r.F, *sphere, samples=5000).hausdorff < 0.03


def test_inverted(inverted_sphere, sphere):
    """An inverted sphere repairs to the outward sphere with positive volume."""
    r = repair(*inverted_sphere, method="exact")
    _check(r)
    assert r.report["orientation"]["inverted"]
    assert r.report["certificate"]["checks"]["outward_positive_volume"]["volume"] > 4.0


def test_double_sided_sheet(sphere):
    """A sphere stored with both orientations of every face (w = 0) repairs to the sphere."""
    V, F = sphere
    r = repair(V, np.concatenate([F, F[:, ::-1]]), method="exact")
    _check(r)
    assert surface_distance(r.V, r.F, V, F, samples=5000).hausdorff < 0.01


@pytest.mark.parametrize("method, rel", [("exact", 1e-9), ("harnack", 0.01)])
def test_open_cube_far_from_origin(method, rel):
    """A cube missing one side, scaled 1e3 and moved far away, is closed flat on its open side: its
    volume is the cube's, exactly up to rounding for exact (the input's faces plus a flat fill),
    within 1% for harnack (its vertices lie on the faces; only the 12 edges are rounded)."""
    V, F = synthetic.cube()
    F = F[~(V[F][:, :, 0] == -0.5).all(axis=1)]  # the two triangles of the side x = -1/2
    V = V * 1e3 + 1e5
    r = repair(V, F, resolution=N, method=method)
    _check(r)
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    assert vol == pytest.approx(1e9, rel=rel)


def test_decimation_recertified(holey_sphere):
    """--target-faces decimates and the smaller mesh is certified again."""
    r = repair(*holey_sphere, method="exact", target_faces=800)
    _check(r)
    assert len(r.F) <= 850 and r.report["output"]["decimation"]["faces_before"] > 800


def test_progress_reported(sphere):
    """The progress callback sees every stage of the grid method, ending at done == total."""
    seen = {}
    repair(*sphere, resolution=16, method="harnack", progress=lambda s, d, t: seen.__setitem__(s, (d, t)))
    for stage in ("orient", "active cells", "labels", "marching cubes", "crossings", "certify"):
        assert seen[stage][0] == seen[stage][1]


def test_progress_reported_exact(holey_sphere):
    """The progress callback sees every stage of the exact method, ending at done == total."""
    seen = {}
    repair(*holey_sphere, method="exact", progress=lambda s, d, t: seen.__setitem__(s, (d, t)))
    for stage in ("orient", "arrangement", "labels", "fill", "certify"):
        assert seen[stage][0] == seen[stage][1]


def test_bad_arguments(sphere):
    """Unknown methods, tiny resolutions and bad arrays raise MeshError."""
    with pytest.raises(MeshError, match="method"):
        repair(*sphere, method="voxel")
    with pytest.raises(MeshError, match="resolution"):
        repair(*sphere, resolution=2)
    with pytest.raises(MeshError):
        repair(np.zeros((4, 2)), [[0, 1, 2]])


def test_all_degenerate_is_a_clear_error():
    """A mesh whose every face repeats a corner raises MeshError saying so."""
    with pytest.raises(MeshError, match="degenerate"):
        repair(np.eye(3), [[0, 0, 1], [1, 2, 2]], resolution=16)


def test_flat_sheet_fails_certificate_with_reason():
    """A single open square (w <= 1/2 everywhere) gives no solid: with sheets="drop" the certificate
    fails on 'nonempty'; by default (issue 20) it becomes a certified thin shell."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    r = repair(V, [[0, 1, 2], [0, 2, 3]], resolution=16, sheets="drop")
    assert not r.certified and "nonempty" in r.report["certificate"]["failed"]
    r = repair(V, [[0, 1, 2], [0, 2, 3]], resolution=16)
    assert r.certified and r.report["thin_sheets"]["action"] == "thickened"


# --- the real meshes in ../shared (skipped when absent) ----------------------

from tests.conftest import shared_files, shared_mesh  # noqa: E402


@pytest.mark.shared
@pytest.mark.parametrize("rel", shared_files("broken"))
def test_shared_broken_files_certify(rel):
    """Every broken file in ../shared/meshes repairs to a certified mesh (at a small N)."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh(rel))
    r = repair(m.V, m.F, resolution=32)
    assert r.certified, r.report["certificate"]["failed"]
    assert not any(c["fate"] == "lost" for c in r.report["components"])


@pytest.mark.shared
@pytest.mark.slow
@pytest.mark.parametrize("broken, clean", [
    ("broken/stanford_bunny_res1_holes.obj", "clean/bunny_closed_libigl.off"),
    ("broken/plane_holes.obj", "clean/plane.obj"),
    ("broken/cube_no_bottom.obj", "clean/cube.obj"),
])
def test_shared_pairs_third_of_mc_chamfer(broken, clean):
    """On the clean/broken pairs the sparse result is within 1/3 of marching cubes' Chamfer at N = 64."""
    from meshfix.io import read_mesh

    b, c = read_mesh(shared_mesh(broken)), read_mesh(shared_mesh(clean))
    d = {m: surface_distance(*(lambda r: (r.V, r.F))(repair(b.V, b.F, resolution=64, method=m)),
                             c.V, c.F, samples=20000).chamfer for m in ("harnack", "mc")}
    assert d["harnack"] * 3 <= d["mc"]


def test_compact_drops_unused_vertices_in_order(rng):
    """compact keeps the used vertices in their order and renumbers faces to match, as
    np.unique with return_inverse would; a mesh with every vertex used is returned as is."""
    from meshfix.topology import compact

    V = rng.normal(size=(50, 3))
    F = rng.choice(np.arange(0, 50, 3), size=(20, 3))  # every third vertex at most
    VC, FC = compact(V, F)
    used, inv = np.unique(F, return_inverse=True)
    assert np.array_equal(VC, V[used]) and np.array_equal(FC, inv.reshape(-1, 3))
    assert np.array_equal(VC[FC], V[F])
    V2, F2 = compact(VC, FC)
    assert np.array_equal(V2, VC) and np.array_equal(F2, FC)


# --- one report schema, one option check -------------------------------------


@pytest.mark.parametrize("method", ["auto", "exact", "harnack", "mc"])
def test_every_method_reports_every_key(holey_sphere, method):
    """Every method's report has every key of REPORT_KEYS (and its output every key of OUTPUT_KEYS),
    in that order; the parts that do not apply are None: grid for exact, kept and added for the
    grid methods, chosen and fallback outside auto."""
    from meshfix.result import OUTPUT_KEYS, REPORT_KEYS

    r = repair(*holey_sphere, resolution=16, method=method)
    _check(r)
    assert list(r.report) == list(REPORT_KEYS)
    assert set(OUTPUT_KEYS) <= set(r.report["output"])
    ran = r.report["chosen"] if method == "auto" else method
    assert (r.report["grid"] is None) == (ran == "exact")
    assert (r.report["kept"] is None) == (r.report["added"] is None) == (ran != "exact")
    if method != "auto":
        assert r.report["chosen"] is None and r.report["fallback"] is None


@pytest.mark.parametrize("method", ["auto", "exact", "harnack", "mc"])
def test_unknown_fill_is_refused_by_every_method(sphere, method, monkeypatch):
    """fill="bogus" raises OptionError naming fill, for the grid methods too, before any work."""
    import meshfix.pipeline as pipeline
    from meshfix.errors import OptionError

    monkeypatch.setattr(pipeline, "orient_input", _no_work)
    monkeypatch.setattr(pipeline, "repair_grid", _no_work)
    with pytest.raises(OptionError, match="^fill must be one of"):
        repair(*sphere, resolution=16, method=method, fill="bogus")
    with pytest.raises(OptionError, match="^fill must be one of"):
        pipeline.check_options(resolution=16, method=method, target_faces=None, fill="bogus")


def _no_work(*args, **kwargs):
    raise AssertionError("the options were not checked first")
