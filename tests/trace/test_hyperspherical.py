"""Hyperspherical harmonics in 4D, sliced at a fixed w: harmonicity, the bound, and traced hits against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.errors import MeshError
from meshfix.trace import KIND_LEVEL, REASON_LEVEL, HarnackTracer, HypersphericalHarmonic
from meshfix.trace.baselines import brute_force_trace
from meshfix.trace.camera import orbit_camera
from meshfix.trace.harnack import REASON_MAX_STEPS

AGREE_FRACTION = 0.995
AGREE_TOL = 1e-4  # of the scene diagonal
ORDERS = [(0, 0, 0), (1, 1, 0), (2, 0, 0), (3, -1, 2), (4, 2, -2), (5, 1, 0), (6, 0, -2)]


def _orders(l):  # noqa: E741
    return [(m1, m2) for m1 in range(-l, l + 1) for m2 in range(-l, l + 1)
            if abs(m1) + abs(m2) <= l and (l - abs(m1) - abs(m2)) % 2 == 0]


@pytest.mark.parametrize("l,m1,m2", ORDERS)
def test_harmonic_homogeneous_with_exact_gradient(l, m1, m2, rng):  # noqa: E741
    """Zero 4D Laplacian, homogeneous of degree l in (x, w), and the slice gradient matches differences."""
    fn = HypersphericalHarmonic(l, m1, m2, w=0.4)
    X4 = rng.uniform(-0.7, 0.7, (60, 4))
    h = 1e-3
    lap = sum(fn.value4(X4 + h * e) + fn.value4(X4 - h * e) - 2 * fn.value4(X4) for e in np.eye(4)) / h**2
    assert np.abs(lap).max() < 1e-3
    np.testing.assert_allclose(fn.value4(2 * X4), 2**l * fn.value4(X4), rtol=1e-9, atol=1e-12)
    X = X4[:, :3]
    np.testing.assert_allclose(fn.value(X), fn.value4(np.hstack([X, np.full((len(X), 1), 0.4)])), atol=1e-14)
    Gfd = np.stack([(fn.value(X + e) - fn.value(X - e)) / 2e-6 for e in np.eye(3) * 1e-6], axis=1)
    np.testing.assert_allclose(fn.gradient(X), Gfd, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("l", [1, 2, 3, 4])
def test_the_real_basis_spans_all_harmonics_of_degree_l(l, rng):  # noqa: E741
    """The (l+1)² real harmonics H_{l,m1,m2} are linearly independent (the dimension of degree-l harmonics in 4D)."""
    orders = _orders(l)
    assert len(orders) == (l + 1) ** 2
    X4 = rng.normal(size=(4 * len(orders), 4))
    A = np.stack([HypersphericalHarmonic(l, m1, m2).value4(X4) for m1, m2 in orders], axis=1)
    assert np.linalg.matrix_rank(A, tol=1e-9 * np.abs(A).max()) == len(orders)


@pytest.mark.parametrize("l,m1,m2", [*ORDERS, (12, 3, -5), (16, 0, 0)])
def test_sphere_bound_is_an_upper_bound_and_tight(l, m1, m2, rng):  # noqa: E741
    """H bounds |h| on the unit 3-sphere (200k random points) and is within 6% of the sampled maximum."""
    fn = HypersphericalHarmonic(l, m1, m2)
    Y = rng.normal(size=(200_000, 4))
    Y /= np.linalg.norm(Y, axis=1)[:, None]
    top = np.abs(fn.value4(Y)).max()
    assert top <= fn.sphere_max <= 1.06 * top + 1e-12


@pytest.mark.parametrize("l,m1,m2", [(3, 1, 0), (4, 2, -2), (5, -3, 0)])
def test_lower_bound_holds_on_every_ball(l, m1, m2, rng):  # noqa: E741
    """h > c on the 3D ball B(x, R) of the slice (it lies inside the 4D ball the bound is derived on)."""
    fn = HypersphericalHarmonic(l, m1, m2)
    X = rng.uniform(-1, 1, (20, 3))
    R = fn.radius(X)
    c = fn.lower_bound(X, R)
    for x, r, cc in zip(X, R, c):
        d = rng.normal(size=(500, 3))
        Y = x + r * rng.uniform(0, 1, (500, 1)) ** (1 / 3) * d / np.linalg.norm(d, axis=1)[:, None]
        assert fn.value(Y).min() > cc


def _rays(fn, size=(24, 18), view=(35, 25)):
    lo, hi = fn.bounds
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return orbit_camera(np.stack([c - 0.6 * r, c + 0.6 * r]), size=size, view=view).rays()


@pytest.mark.parametrize("l,m1,m2,w", [(3, -1, 2, 0.3), (4, 2, -2, 0.5), (2, 0, 0, 0.0)])
def test_hits_agree_with_brute_force_and_lie_on_the_level(l, m1, m2, w):  # noqa: E741
    """>= 99.5% of the rays the tracer decides agree with dense sampling + bisection, at most 1% run out
    of steps (reported as such, near the harmonic's critical lines); every level hit has |h − level| <= ε|∇h|."""
    fn = HypersphericalHarmonic(l, m1, m2, w=w)
    origins, directions = _rays(fn)
    tracer = HarnackTracer(fn)
    hits = tracer.trace(origins, directions)
    ref = brute_force_trace(fn, origins, directions, samples=4000)
    assert ref.hit.sum() > 40
    diag = np.linalg.norm(np.ptp(fn.bounds, axis=0))
    ok = hits.hit == ref.hit
    both = hits.hit & ref.hit
    ok[both] &= np.abs(hits.t[both] - ref.t[both]) <= AGREE_TOL * diag
    undecided = hits.reason == REASON_MAX_STEPS
    assert undecided.mean() <= 0.01
    assert ok[~undecided].mean() >= AGREE_FRACTION
    lev = hits.reason == REASON_LEVEL
    assert (hits.kind[hits.hit] == KIND_LEVEL).all() and lev.sum() > 10
    gap = np.abs(fn.value(hits.position[lev]) - tracer.level)
    gnorm = np.linalg.norm(fn.gradient(hits.position[lev]), axis=1)
    assert (gap <= tracer.eps_abs * gnorm * (1 + 1e-9)).all()
    assert (hits.reason[hits.hit] == REASON_LEVEL).all()


def test_bad_hyperspherical_arguments():
    """Orders out of range, odd l − |m1| − |m2|, degrees over the limit and bad radii raise MeshError."""
    with pytest.raises(MeshError, match="even"):
        HypersphericalHarmonic(3, 1, 1)
    with pytest.raises(MeshError, match="<= l"):
        HypersphericalHarmonic(2, 2, 2)
    with pytest.raises(MeshError, match="limit"):
        HypersphericalHarmonic(100, 0, 0)
    with pytest.raises(MeshError, match="radius"):
        HypersphericalHarmonic(2, 0, 0, radius=-1)
