"""Thin sheets on the grid methods (:mod:`meshfix.extract.grid_sheets`): an uncertified union with
the shells is never the answer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import meshfix
from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.exact.thin_sheets import find_sheet_faces
from meshfix.winding.orient import orient_input


def _cap(z):
    """The part of a sphere above height z: a shallow open cap, all of it a thin sheet."""
    V, F = synthetic.icosphere(3)
    return V, F[V[F].mean(axis=1)[:, 2] > z]


@pytest.mark.parametrize("z", [0.7])
@pytest.mark.parametrize("method", ["harnack", "mc"])
def test_all_sheets_with_an_uncertified_shell_union_are_extracted_with_the_sheets(monkeypatch, method, z):
    """An input that is nothing but sheets leaves the grid nothing to extract; where the union of
    their shells does not certify (here made to lose a face), the result is not that union, and not
    an empty mesh: the grid extracts the input with its sheets in the field (as ``sheets="drop"``
    does), certified as written, the sheets reported dropped and why."""
    import meshfix.extract.grid_sheets as grid_sheets

    V, F = _cap(z)
    assert find_sheet_faces(V, orient_input(V, F)[0].F).outside.all()  # the class: all sheets
    real = grid_sheets.union_with_sheets

    def broken(*args, **kwargs):
        u = real(*args, **kwargs)
        return replace(u, F=u.F[:-1], birth=u.birth[:-1])

    monkeypatch.setattr(grid_sheets, "union_with_sheets", broken)
    r = meshfix.repair(V, F, method=method, resolution=24)
    assert r.certified, r.report["certificate"]["failed"]
    assert certify(r.V, r.F)["ok"]
    note = r.report["thin_sheets"]
    assert note["action"] == "dropped" and "edges_two_faces_opposite" in note["reason"]
    assert "extracted the input with its sheets" in note["reason"]
    drop = meshfix.repair(V, F, method=method, resolution=24, sheets="drop")
    assert len(r.F) == len(drop.F) and np.array_equal(np.sort(r.V, axis=0), np.sort(drop.V, axis=0))
