"""The near/far pass of the fill certificate (meshfix.extract.active): what it skips and keeps."""

from __future__ import annotations

import numpy as np
import pytest

import meshfix.extract.active as act
from meshfix import synthetic
from meshfix.extract.grid import make_grid
from meshfix.winding import boundary, singular_edges
from meshfix.winding.orient import orient


def _many_holes():
    V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=12, radius=0.15)
    return V, orient(V, F).F


@pytest.mark.parametrize("n", [16, 40])
def test_far_field_pass_matches_exact_pass(n, monkeypatch):
    """With the near/far pass on every level, blocks it cannot clear and that no exact pass could
    clear (Ω within ε of 2π for the near clusters' slope) skip the exact pass; the cells kept this
    way and not by the exact pass alone are at most 1% of the fill cells, and the cells the
    near/far pass clears beyond the exact pass (its loop bounds are tighter) are cleared there
    by a rigorous certificate (checked by sampling in tests/extract/test_sparse.py)."""
    monkeypatch.setattr(act, "FAR_FIELD_MAX_NEAR", 2.0)
    V, F = _many_holes()
    b = boundary(V, *singular_edges(F))
    g = make_grid(V, n)
    ff, st = act.fill_cells(b, g)
    ex, st_ex = act.fill_cells(b, g, far_field=False)
    assert st["far_field_levels"] == st["levels"] and st["skipped_exact"] > 0
    assert st["exact_blocks"] < 0.5 * st_ex["exact_blocks"]
    assert len(np.setdiff1d(ff, ex)) <= 0.01 * len(ex) + 2


def test_harnack_radius_upper_bounds_the_interval():
    """_harnack_radius_upper is at least the Harnack radius at every value within ε."""
    rng = np.random.default_rng(0)
    val = rng.uniform(0, 4 * np.pi, 200)
    eps = rng.uniform(0, 1, 200)
    R = rng.uniform(0.1, 2, 200)
    up = act._harnack_radius_upper(val, eps, R, 1.0)
    for s in np.linspace(-1, 1, 41):
        v = np.clip(val + s * eps, 0, 4 * np.pi)
        got = act.harnack_radius(v + 2 * np.pi, R)
        assert (got <= up * (1 + 1e-9)).all()
