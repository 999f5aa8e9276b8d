"""Embree face hits: float64 refinement, coincident faces, multi-hit, and the missing-package message."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.trace.embree import FaceScene, merge_coincident_faces


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_first_hit_is_refined_to_float64(offset, rng):
    """Hits lie on the reported triangle's plane to float64 precision, also far from the origin."""
    V, F = synthetic.icosphere(3)
    V = V + offset
    scene = FaceScene(V, F)
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    origins = offset + np.zeros((200, 3)) - 3 * directions
    t, face = scene.first_hit(origins, directions)
    assert (face >= 0).all()
    P = origins + t[:, None] * directions
    n = scene.normals[face]
    dist = np.abs(np.einsum("ij,ij->i", P - scene.V[scene.F[face, 0]], n))
    assert dist.max() < 1e-9 * (1 + offset)
    # and the hit is the near side of the sphere: t ≈ 3 − r with r ∈ [0.99, 1]
    assert (t > 1.9).all() and (t < 2.02).all()


def test_coincident_faces_merge_with_net_multiplicity():
    """A doubled face has multiplicity 2; a face with its reverse cancels and is dropped."""
    F = np.array([[0, 1, 2], [1, 2, 0], [3, 4, 5], [5, 4, 3], [6, 7, 8]])
    Fu, mult = merge_coincident_faces(F)
    got = {tuple(sorted(f)): (tuple(f), m) for f, m in zip(Fu.tolist(), mult.tolist())}
    assert set(got) == {(0, 1, 2), (6, 7, 8)}
    assert got[(0, 1, 2)][1] == 2
    f = got[(0, 1, 2)][0]
    assert f in [(0, 1, 2), (1, 2, 0), (2, 0, 1)]  # orientation kept


def test_all_hits_of_nested_spheres(rng):
    """A ray through two concentric spheres meets 4 faces, sorted by t, at the right radii."""
    V, F = synthetic.inner_shell(3)
    scene = FaceScene(V, F)
    origins = np.array([[0.01, 0.02, -3.0]])
    directions = np.array([[0.0, 0.0, 1.0]])
    _ray, t, _face = scene.all_hits(origins, directions)
    assert len(t) == 4 and (np.diff(t) > 0).all()
    r = np.abs(origins[0, 2] + t)
    np.testing.assert_allclose(r, [1, 0.5, 0.5, 1], atol=0.02)


def test_tmin_tmax_window():
    """Hits outside (tmin, tmax] are not reported."""
    V, F = synthetic.icosphere(3)
    scene = FaceScene(V, F)
    origins, directions = np.array([[0, 0, -3.0]] * 3), np.array([[0, 0, 1.0]] * 3)
    t, face = scene.first_hit(origins, directions, tmin=np.array([0, 2.5, 0]), tmax=np.array([np.inf, np.inf, 1.5]))
    assert t[0] == pytest.approx(2.0, abs=0.01) and t[1] == pytest.approx(4.0, abs=0.01)
    assert np.isinf(t[2]) and face[2] == -1


def test_missing_embreex_names_the_install_command(monkeypatch):
    """Without embreex, building a scene raises ImportError naming `pip install embreex`."""
    monkeypatch.setitem(sys.modules, "embreex", None)
    monkeypatch.setitem(sys.modules, "embreex.rtcore_scene", None)
    with pytest.raises(ImportError, match="pip install embreex"):
        FaceScene(*synthetic.icosphere(1))
