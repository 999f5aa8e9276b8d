"""Re-meshing a fill in its own conformal map, where no plane shows the loop simply (issue 16.2)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.extract.exact.conformal import surface_triangulation
from meshfix.extract.exact.triangulate import planar_triangulation


def _min_angles(X, T):
    out = np.full(len(T), np.pi)
    for j in range(3):
        u, v = X[T[:, (j + 1) % 3]] - X[T[:, j]], X[T[:, (j + 2) % 3]] - X[T[:, j]]
        out = np.minimum(out, np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(axis=1)))
    return np.degrees(out)


def _wrapped_strip(turn: float, nu: int = 40, nv: int = 6, height: float = 1.0):
    """A rectangle wrapped ``turn`` radians round the unit cylinder (axis z), as a grid disk: its
    border loop (first in X, in order) and the grid triangles. Seen along any plane's normal, the
    loop's two arcs overlap once ``turn`` passes π."""
    a = np.linspace(0.0, turn, nu + 1)
    z = np.linspace(0.0, height, nv + 1)
    A, Z = np.meshgrid(a, z, indexing="ij")  # (nu + 1, nv + 1)
    G = np.stack([np.cos(A), np.sin(A), Z], axis=-1)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    border = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
    order = np.concatenate([border, np.setdiff1d(idx.ravel(), border)])
    local = np.empty(len(order), np.int64)
    local[order] = np.arange(len(order))
    q = idx[:-1, :-1].ravel()
    T = np.concatenate([np.stack([q, q + (nv + 1), q + 1], 1), np.stack([q + 1, q + (nv + 1), q + nv + 2], 1)])
    return G.reshape(-1, 3)[order], local[T], len(border)


@pytest.mark.parametrize("turn", [1.5 * np.pi, 1.8 * np.pi])
def test_loop_that_folds_on_every_plane_is_meshed_on_its_surface(turn):
    """A loop round a strip wrapped 270° and 324° on a cylinder: its best-fit-plane projection
    folds, so the planar construction gives nothing; meshed in the strip's conformal map, the fill
    has every 3D angle >= 20°, its points on the strip (the cylinder, up to the chords' sag), no
    point on the loop, and it is a disk bounded by the loop, running the loop's way round."""
    X, T, k = _wrapped_strip(turn)
    P = X[:k]
    assert planar_triangulation(P)[0] is None
    X2, T2 = surface_triangulation(P, X, T)
    assert X2 is not None and np.array_equal(X2[:k], P)
    assert _min_angles(X2, T2).min() >= 20.0
    r = np.linalg.norm(X2[k:, :2], axis=1)
    sag = 1.0 - np.cos(turn / 40 / 2)
    assert len(X2) > k and np.all((r <= 1.0 + 1e-12) & (r >= 1.0 - sag - 1e-12))
    assert np.all((X2[k:, 2] > 0) & (X2[k:, 2] < 1))
    # a disk: each loop edge once, the same way round as the loop; every other edge twice, opposite
    H = np.concatenate([T2[:, [0, 1]], T2[:, [1, 2]], T2[:, [2, 0]]])
    loop = {(i, (i + 1) % k) for i in range(k)}
    half = {tuple(h) for h in H.tolist()}
    assert len(half) == len(H) and loop <= half
    assert all((b, a) in half for a, b in half - loop)
    assert len(X2) - len(half - loop) // 2 - k + len(T2) == 1  # Euler: V - E + F
    # and no finer than the loop needs
    assert len(T2) <= 2 * k + len(T)


def test_tutte_map_where_the_conformal_one_is_not_there(monkeypatch):
    """Where the conformal map's border is not simple (here: no conformal map at all), Tutte's map
    onto a circle, which never folds, still gives a fill of the wrapped strip: a disk on the loop
    with its points on the strip and no flat triangle (its angles are kept less well)."""
    from meshfix.extract.exact import conformal

    X, T, k = _wrapped_strip(1.5 * np.pi)
    monkeypatch.setattr(conformal, "_lscm", lambda X, T, k: None)
    X2, T2 = surface_triangulation(X[:k], X, T)
    assert X2 is not None and np.array_equal(X2[:k], X[:k])
    assert not conformal._flat(X2, T2).any()
    r = np.linalg.norm(X2[k:, :2], axis=1)
    assert np.all((r <= 1.0 + 1e-12) & (r >= 1.0 - (1.0 - np.cos(1.5 * np.pi / 80)) - 1e-12))
    H = {tuple(h) for h in np.concatenate([T2[:, [0, 1]], T2[:, [1, 2]], T2[:, [2, 0]]]).tolist()}
    assert {(i, (i + 1) % k) for i in range(k)} <= H and len(H) == 3 * len(T2)
    assert _min_angles(X2, T2).min() > 2.0
