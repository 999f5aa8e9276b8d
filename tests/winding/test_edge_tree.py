"""Edge clusters and their certified far-field bounds, against brute force over all edges."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.winding import boundary, singular_edges
from meshfix.winding.edge_tree import near_far_bounds
from meshfix.winding.orient import orient
from tests.winding.test_fill_cracks import cracked_sphere

FOUR_PI = 4 * np.pi


def seamed_sphere():
    """An icosphere cut at z = 0 into two halves whose seam vertices are not welded (two reversed,
    coincident boundary loops), with a hole at each pole: 4 loops."""
    V, F = synthetic.icosphere(3)
    top = V[F].mean(axis=1)[:, 2] > 0
    F = F.copy()
    F[~top] += len(V)
    V = np.concatenate([V, V])
    return synthetic.remove_faces(V, F, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]), 0.3)


def _boundary(name):
    V, F = {
        "seamed": seamed_sphere,
        "holey": lambda: synthetic.with_holes(*synthetic.icosphere(3)),
        "many_holes": lambda: synthetic.with_holes(*synthetic.icosphere(4), n_holes=24, radius=0.12),
        "torus_holes": lambda: synthetic.with_holes(*synthetic.torus(), n_holes=4, radius=0.25),
        "cracked": cracked_sphere,
        "two_shells": lambda: synthetic.concatenate(
            synthetic.with_holes(*synthetic.icosphere(3), n_holes=5, radius=0.2),
            synthetic.with_holes(*synthetic.icosphere(3, center=(3, 0.5, 0)), n_holes=5, radius=0.2)),
    }[name]()
    if name != "seamed":  # orient welds the seam; the halves are oriented already
        F = orient(V, F).F
    return V, boundary(V, *singular_edges(F))


def _balls(V, n, rng):
    lo, hi = V.min(0), V.max(0)
    d = float(np.linalg.norm(hi - lo))
    Q = lo - 0.3 * d + rng.random((n, 3)) * (hi - lo + 0.6 * d)
    r = rng.random(n) ** 3 * 0.2 * d
    return Q, r


@pytest.mark.parametrize("far_remainder", [0.25, 0.01])
@pytest.mark.parametrize("name", ["holey", "many_holes", "torus_holes", "cracked", "two_shells", "seamed"])
def test_far_field_bounds_hold(name, far_remainder, rng):
    """On random balls: Ω at the centre is within ε of the exact Ω mod 4π; the distance is at most
    the exact distance to ∂M; at random points of each ball |∇Ω| is at most the slope bound and the
    distance of Ω to 0 (mod 4π) at most the area bound."""
    V, b = _boundary(name)
    Q, r = _balls(V, 400, rng)
    nf = near_far_bounds(b.clusters, Q, r, far_remainder=far_remainder)
    exact = b.solid_angle(Q)
    diff = np.abs(nf.omega - exact)
    diff = np.minimum(diff, FOUR_PI - diff)
    assert (diff <= nf.eps + 1e-9).all()
    true_d = b.ball_bounds(Q, 0.0).distance
    assert (nf.distance <= true_d * (1 + 1e-12) + 1e-15).all()
    assert (nf.near_distance >= true_d * (1 - 1e-12) - 1e-15).all()  # the near edges are a subset
    assert (nf.near_slope <= nf.slope).all()
    # sample each ball
    k = 16
    u = rng.normal(size=(len(Q), k, 3))
    u *= (rng.random((len(Q), k, 1)) ** (1 / 3)) / np.linalg.norm(u, axis=2, keepdims=True)
    P = (Q[:, None, :] + r[:, None, None] * u).reshape(-1, 3)
    grad = np.linalg.norm(b.gradient(P), axis=1).reshape(len(Q), k)
    ok = np.isfinite(nf.slope)
    assert ok.sum() > 50
    assert (grad[ok] <= nf.slope[ok, None] * (1 + 1e-9)).all()
    om = b.solid_angle(P).reshape(len(Q), k)
    om = np.minimum(om, FOUR_PI - om)
    fin = nf.area_bound < 2 * np.pi
    assert fin.sum() > 20
    assert (om[fin] <= nf.area_bound[fin, None] * (1 + 1e-9) + 1e-12).all()


def test_far_field_prunes_edges():
    """With many holes, most balls near the surface evaluate only a fraction of the edges, far
    clusters contribute an error bound ε > 0, and with no far field allowed every edge is near
    and ε = 0 (the value is then the exact one)."""
    V, b = _boundary("many_holes")
    assert b.clusters.n_clusters >= 10
    rng = np.random.default_rng(3)
    Q = V[rng.choice(len(V), 300)] * 1.02
    nf = near_far_bounds(b.clusters, Q, 0.01, far_remainder=0.25)
    assert np.median(nf.near_edges) < 0.5 * b.n_edges
    assert (nf.eps > 0).mean() > 0.5
    nf0 = near_far_bounds(b.clusters, Q, 0.01, far_remainder=0.0)
    assert (nf0.near_edges == b.n_edges).all() and (nf0.eps == 0).all()
    diff = np.abs(nf0.omega - b.solid_angle(Q))
    assert (np.minimum(diff, FOUR_PI - diff) < 1e-10).all()


def test_touching_loops_share_a_cluster():
    """Two loops whose edges coincide (an unwelded seam, reversed on either side) form one cluster,
    so their Biot–Savart terms can cancel in its slope chain; loops that do not touch are clusters
    of their own, even where their bounding spheres overlap."""
    _, b = _boundary("seamed")
    assert b.n_loops == 4
    c = b.clusters
    assert c.n_clusters == 3
    comp = np.bincount(b.component)
    seam = np.abs(b.centers[:, 2]) < 0.5  # the two seam loops; the pole holes are near |z| = 1
    assert seam.sum() == 2
    assert sorted(np.diff(c.ptr)) == sorted([*comp[~seam], comp[seam].sum()])
    _, b = _boundary("many_holes")
    assert b.clusters.n_clusters == b.n_loops


@pytest.mark.parametrize("name", ["many_holes", "two_shells"])
def test_quadrupole_tightens_the_far_field(name, rng):
    """The stored moments (second moment and quadrupole, first-moment bound) give far remainders at
    most those of the crude A·r, A·r² bounds, and strictly smaller ones on most balls; both still
    bound the error of Ω against the exact value."""
    V, b = _boundary(name)
    Q, r = _balls(V, 400, rng)
    c = b.clusters
    crude = dataclasses.replace(c, moments=None, node_moments=None)
    exact = b.solid_angle(Q)
    got = {}
    for key, cl in (("tight", c), ("crude", crude)):
        nf = near_far_bounds(cl, Q, r, far_remainder=0.05)
        diff = np.abs(nf.omega - exact)
        assert (np.minimum(diff, FOUR_PI - diff) <= nf.eps + 1e-9).all()
        got[key] = nf
    # at one remainder threshold the tight bounds leave fewer clusters near and stay within it
    assert got["tight"].near_edges.sum() < got["crude"].near_edges.sum()
    # with every cluster far at the root, the remainders compare directly
    for key, cl in (("tight", c), ("crude", crude)):
        got[key] = near_far_bounds(cl, Q * 0 + V.mean(0) + 20 * np.ptp(V, axis=0), 0.0, far_remainder=1e9)
    assert (got["tight"].eps <= got["crude"].eps * (1 + 1e-12)).all()
    assert (got["tight"].eps < got["crude"].eps).mean() > 0.9
