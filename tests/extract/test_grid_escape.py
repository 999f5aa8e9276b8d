"""The grid methods close the level set or say why (issue 17 point 2): a grid too small for the
level set is detected, and repair grows its padding until the surface is closed."""

from __future__ import annotations

import numpy as np
import pytest

import meshfix.pipeline as pipeline
from meshfix import synthetic
from meshfix.extract.grid import escaped_corners, make_grid
from meshfix.io import read_mesh
from tests.conftest import shared_mesh


def test_escaped_corners_are_the_outer_inside_ones():
    """escaped_corners counts exactly the corners on the grid's outer faces labelled inside."""
    g = make_grid(np.array([[0.0, 0, 0], [1, 1, 1]]), 4)
    ijk = np.array([[0, 3, 3], [2, 2, 2], [int(g.shape[0]), 1, 1], [1, 1, int(g.shape[2])], [1, 0, 2]])
    S = np.array([1.0, 1.0, 1.0, 0.0, 2.0])
    assert escaped_corners(g, g.corner_index(ijk), S) == 3  # the inner corner and the outside one do not count


@pytest.mark.parametrize("method", ["harnack", "mc"])
def test_repair_grows_the_grid(monkeypatch, method):
    """When the first grid is too small (here: made over a box half the sphere's size), repair
    grows the padding and certifies; the report lists each grid that was too small."""
    import meshfix.extract.grid_repair as grid_repair

    real = grid_repair.make_grid

    def small_grid(V, resolution, *, pad):
        c = V.mean(axis=0)
        return real(c + 0.5 * (V - c), resolution, pad=pad)

    monkeypatch.setattr(grid_repair, "make_grid", small_grid)  # where the grid repair calls it
    r = pipeline.repair(*synthetic.icosphere(3), method=method, resolution=16)
    grown = r.report["extraction"]["grid_grown"]
    assert r.certified and len(grown) >= 1 and all(g["escaped_corners"] > 0 for g in grown)
    assert [g["pad"] for g in grown] == [2 * 4**k for k in range(len(grown))]


@pytest.mark.shared
@pytest.mark.slow
@pytest.mark.parametrize("name", ["wild/t10k_59849_truchet_tjunctions.stl",
                                  "wild/bathtub_modelnet_nonmanifold_degen.obj"])
def test_wild_grid_regressions(name):
    """The two wild files whose grid output failed its certificate (T-junctions; an open,
    non-manifold bathtub whose level set left the padded box) certify with --method harnack."""
    m = read_mesh(shared_mesh(name))
    r = pipeline.repair(m.V, m.F, method="harnack", resolution=128)
    assert r.certified, r.report["certificate"]["failed"]
    assert np.isfinite(r.V).all()
