"""Face measures: the numpy path of small inputs and the compiled one of large inputs agree bit for bit."""

from __future__ import annotations

import numpy as np

from meshfix import synthetic
from meshfix.geometry import COMPILED_MIN_FACES, _face_measures, face_measures


def test_small_and_compiled_face_measures_are_the_same_figures():
    """Invariant: below COMPILED_MIN_FACES faces numpy computes the areas and signed volumes with
    the kernel's operations, so both give the same floats (far from the origin too, and with a
    degenerate face)."""
    V, F = synthetic.with_holes(*synthetic.icosphere(3), rng=np.random.default_rng(0))
    V = V * 1e3 + 1e7
    F = np.concatenate([F, [[0, 0, 1]]])
    assert len(F) < COMPILED_MIN_FACES
    o = V.mean(axis=0)
    for got, want in zip(face_measures(V, F, o), _face_measures(V, F, o)):
        assert np.array_equal(got, want)
    area, det = face_measures(*synthetic.icosphere(3), np.zeros(3))
    assert 12.4 < area.sum() < 4 * np.pi and 4.0 < det.sum() < 4 * np.pi / 3  # an inscribed unit sphere
