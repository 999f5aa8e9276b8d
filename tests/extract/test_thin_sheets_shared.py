"""Thin-sheet detection on the real meshes in ../shared (skipped when absent): none on clean meshes,
none on the broken ones that have no sheet (so their repair takes the same path as before sheets were
detected: nothing is left out of the kept faces or of the fills' sheet)."""

from __future__ import annotations

import pytest

from tests.conftest import shared_files, shared_mesh
from meshfix.extract.exact.arrangement import arrange
from meshfix.extract.exact.degenerate import clean_arrangement, resolve_degenerate
from meshfix.extract.exact.patch_labels import label_faces
from meshfix.extract.exact.thin_sheets import find_sheets
from meshfix.io import read_mesh
from meshfix.winding.orient import orient_input

WITH_SHEETS = {"broken/office_chair.obj", "broken/thingi10k_1004825_overlap_inverted.stl"}
"""Broken meshes where the detector finds sheets (office_chair: 39 faces in 7 patches; thingi10k_1004825:
26 faces, 0.036 of area, but it is closed and takes the union path, which does not look for sheets)."""

SMALL = 20000  # the arrangement of larger meshes is left to the benchmark


def _sheets(path):
    m = read_mesh(path)
    o, _, _ = orient_input(m.V, m.F)
    if len(o.F) > SMALL:
        pytest.skip(f"{len(o.F)} faces")
    clean = resolve_degenerate(m.V, o.F)
    arr = clean_arrangement(arrange(m.V, clean.F), clean.birth)
    lab = label_faces(arr.V, arr.F, arr.mult)
    return find_sheets(arr.V, arr.F, arr.mult, lab.patch, lab.n_patches, cancelled=arr.cancelled)


@pytest.mark.slow
@pytest.mark.parametrize("name", shared_files("clean"))
def test_no_sheet_on_clean_meshes(name):
    """A clean mesh is a solid: no patch has both sides outside (or inside) it."""
    s = _sheets(shared_mesh(name))
    assert s.report["faces"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(shared_files("broken")) - WITH_SHEETS))
def test_no_sheet_on_broken_meshes_without_sheets(name):
    """The broken meshes without sheets have none found, so their default output is unchanged."""
    s = _sheets(shared_mesh(name))
    assert s.report["faces"] == 0
