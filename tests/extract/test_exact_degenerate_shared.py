"""Degenerate and touching configurations in the real meshes of ../shared/meshes (skipped when absent)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.extract.certify import degenerate_faces
from meshfix.pipeline import repair
from tests.conftest import shared_mesh

pytestmark = pytest.mark.shared


def _read(rel):
    from meshfix.io import read_mesh

    return read_mesh(shared_mesh(rel))


@pytest.mark.parametrize("rel", ["broken/office_chair.obj", "broken/thingi10k_52863_holes.stl",
                                 "wild/t10k_130976_fokker_triplane_holes_nmv.stl",
                                 "wild/t10k_68254_doric_temple_degenerate.stl",
                                 "wild/bathtub_modelnet_nonmanifold_degen.obj",
                                 "wild/generic_twin_7863_largecoord_selfint.obj"])
def test_degenerate_faces_never_stop_the_exact_method(rel):
    """Meshes with zero-area input faces or CGAL slivers (office_chair, 52863 and fokker stopped at
    "kept faces have zero area" before): the exact method runs to its end, says what it cleaned, no
    kept face of its output has zero area, and no vertex moved: every traced corner is on its source
    face's plane to 1e-15 of the diagonal (issue 21; the slivers' short edges were collapsed before)."""
    m = _read(rel)
    r = repair(m.V, m.F, method="exact")
    cleanup = r.report["cleanup"]
    assert cleanup is not None
    assert cleanup["arrangement"]["left"] == 0
    assert cleanup["input"] is None or cleanup["input"]["left"] == 0
    n = r.report["output"]["kept_faces"]
    assert not degenerate_faces(r.V, r.F[:n]).any()
    if r.certified:  # issue 21's bound is on certified exact outputs
        assert r.report["output"]["face_source"]["max_off_plane"] <= 1e-15


@pytest.mark.parametrize("rel", ["broken/thingi10k_52863_holes.stl", "wild/boolean_parts_overlap.ply",
                                 "wild/featuretype_cad_holes_selfint.STL",
                                 "wild/generic_twin_7863_largecoord_selfint.obj",
                                 "wild/rabbit_parts_overlap.obj", "wild/suzanne_open_selfint.obj",
                                 "wild/t10k_68254_doric_temple_degenerate.stl",
                                 "wild/building_3story_noindices_dup.ply", "broken/office_chair.obj"])
def test_real_meshes_made_exact(rel):
    """Real meshes that the exact method gave up on at 395633d (zero-area kept faces, CGAL slivers in the
    arrangement or the union, a fin filled by its own reverse), or that did not certify at 6bc2ac0
    (office_chair: three stacked flat loops whose fills meet on one sheet and cross only each other):
    now exact and certified, and at least 90% of the output's area is the input's own triangles."""
    m = _read(rel)
    r = repair(m.V, m.F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    kept = r.report["kept"]["area"]
    added = r.report["added"].get("area", 0.0)  # no "area" when there was no loop
    assert kept >= 0.9 * (kept + added)


def test_bathtub_is_exact_and_certified():
    """The ModelNet bathtub (276 non-manifold edges, 19 zero-area faces, 1,834 faces of thin sheets)
    fell back to the grid: a planar hole whose straight sides are split into collinear edges was not
    taken for a simple polygon, two holes side by side in one wall were filled as one strip, an empty
    pocket against the solid kept its edges non-manifold, and the labelled solid was compared with w
    of the input with its sheets left in. Now exact (sheets dropped, as their union does not certify)."""
    m = _read("wild/bathtub_modelnet_nonmanifold_degen.obj")
    r = repair(m.V, m.F, method="exact", sheets="drop")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["thin_sheets"]["action"] == "dropped"
    assert r.report["output"]["face_source"]["max_off_plane"] <= 1e-15
