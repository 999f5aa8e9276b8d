"""The exact method on the real meshes in ../shared/meshes (skipped when that folder is absent)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.extract.metrics import sample_surface
from meshfix.pipeline import repair
from meshfix.winding import singular_edges
from tests.conftest import shared_mesh

pytestmark = pytest.mark.shared


def _read(rel):
    from meshfix.io import read_mesh

    return read_mesh(shared_mesh(rel))


def _diag(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


@pytest.mark.parametrize("rel", ["broken/cube_no_bottom.obj", "broken/plane_holes.obj", "broken/camelhead.off"])
def test_hole_only_real_meshes(rel):
    """Real hole-only meshes: certified by exact, >= 98% of the input kept, faces <= 1.3 in + 2 boundary edges."""
    import igl

    m = _read(rel)
    r = repair(m.V, m.F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    P = sample_surface(m.V, m.F, 5000, np.random.default_rng(0))
    d = np.sqrt(igl.point_mesh_squared_distance(P, r.V, r.F)[0])
    assert (d <= 1e-7 * _diag(m.V)).mean() >= 0.98
    assert len(r.F) <= 1.3 * len(m.F) + 2 * len(singular_edges(m.F)[0])


def test_cube_no_bottom_is_exact():
    """cube_no_bottom: the fill is the missing square itself, so the output is the clean cube (Chamfer <= 1e-9)."""
    from meshfix.extract.metrics import surface_distance

    b, c = _read("broken/cube_no_bottom.obj"), _read("clean/cube.obj")
    r = repair(b.V, b.F)
    assert r.report["chosen"] == "exact"
    assert surface_distance(r.V, r.F, c.V, c.F, samples=20000).chamfer <= 1e-9


@pytest.mark.parametrize("rel", ["broken/self_intersectA_manifold.obj", "broken/cesium_milk_truck.ply",
                                 "broken/thingi10k_138201_dupfaces.stl"])
def test_closed_crossing_inputs_give_a_union_on_the_input(rel):
    """Closed inputs that cross themselves: certified with no fill, and the output lies on the input
    (99th percentile of output-to-input distance <= 1e-7 of the diagonal)."""
    import igl

    m = _read(rel)
    r = repair(m.V, m.F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["added"]["faces"] == 0
    P = sample_surface(r.V, r.F, 5000, np.random.default_rng(0))
    d = np.sqrt(igl.point_mesh_squared_distance(P, m.V, m.F)[0])
    assert np.percentile(d, 99) <= 1e-7 * _diag(m.V)


def test_every_broken_mesh_is_certified_and_exact_handles_eleven():
    """Every broken mesh in ../shared gets a certified output from auto, by exact or by the grid
    fallback with its reason; exact handles at least 11 of the 13 (issue 10's acceptance)."""
    from tests.conftest import shared_mesh

    folder = shared_mesh("broken/teapot.obj").parent
    names = sorted(p.name for p in folder.iterdir() if p.suffix in (".obj", ".off", ".ply", ".stl"))
    assert len(names) == 13
    chosen = {}
    for name in names:
        m = _read(f"broken/{name}")
        r = repair(m.V, m.F, resolution=64)
        assert r.certified, (name, r.report["certificate"]["failed"])
        chosen[name] = r.report["chosen"]
        if chosen[name] != "exact":
            assert r.report["fallback"]["reason"], name
    assert sum(c == "exact" for c in chosen.values()) >= 11, chosen


def test_teapot_lid_gap_is_one_annulus_and_the_spout_is_trimmed():
    """The teapot: the gap between lid and body is filled as one annulus, and the fill whose sheet
    runs on through the body is trimmed by the second arrangement pass. The output keeps the input
    where it bounds the solid (samples within 1e-7 of the diagonal: 97% of the area; the rest is
    inside the body) and has the grid method's volume within 0.1%."""
    m = _read("broken/teapot.obj")
    r = repair(m.V, m.F, method="exact", fill="sheet")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["added"]["annulus_fills"] == 1
    assert r.report["second_pass"] is not None
    assert r.report["kept"]["share_of_input_area"] >= 0.96
    g = repair(m.V, m.F, method="harnack", resolution=128)
    vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
    assert vol == pytest.approx(g.report["certificate"]["checks"]["outward_positive_volume"]["volume"], rel=1e-3)
