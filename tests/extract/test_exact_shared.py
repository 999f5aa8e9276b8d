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
