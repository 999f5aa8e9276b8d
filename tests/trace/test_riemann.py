"""Riemann surfaces as graphs F = Re/Im g(x + iy) − z: values, bounds and traced hits against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.errors import MeshError
from meshfix.trace import (
    KIND_LEVEL,
    REASON_BOUNDARY,
    REASON_LEVEL,
    HarnackTracer,
    RiemannGraph,
    riemann_surface,
)
from meshfix.trace.baselines import brute_force_trace
from meshfix.trace.camera import orbit_camera

AGREE_FRACTION = 0.995
AGREE_TOL = 1e-4  # of the scene diagonal
TWO_PI = 2 * np.pi

SPECS = [
    ("log", None, "im"),  # the helicoid (angle-valued)
    ("log", None, "re"),
    ("sqrt", None, "re"),
    ("sqrt", None, "im"),
    ("root", 3, "im"),
    ("pow", 3, "re"),
    ("exp", None, "im"),
]
IDS = [f"{n}{'' if k is None else k}-{p}" for n, k, p in SPECS]


def _fn(spec):
    name, n, part = spec
    return riemann_surface(name, n=n, part=part)


def _lifted(fn, X, theta_ref):
    """Sheet values (k, S) of F, each sheet continued from the lift of arg w nearest theta_ref (k,).

    For the helicoid (one sheet, period 2π) the value itself is lifted. Returns the
    values and the lifted angles (k,).
    """
    V = fn.sheet_values(X)
    th = np.arctan2(X[:, 1], X[:, 0])
    m = np.round((theta_ref - th) / TWO_PI).astype(np.int64)
    if fn.period is not None:
        return V + TWO_PI * m[:, None], th + TWO_PI * m
    S = V.shape[1]
    idx = (np.arange(S)[None] + m[:, None]) % S
    return np.take_along_axis(V, idx, axis=1), th + TWO_PI * m


def _brute_force_sheets(fn, origins, directions, samples=4000):
    """First crossing of the level by any sheet: dense samples with the angle unwrapped along the ray, then bisection.

    The reference for many-sheeted functions: each sheet is followed continuously
    along the ray (np.unwrap of arg w between samples), so a crossing of any sheet is
    found, not only of the one nearest the level.
    """
    from meshfix.trace.harnack import as_rays, clip_to_box

    origins, directions = as_rays(origins, directions)
    t0, t1 = clip_to_box(origins, directions, *fn.bounds)
    i0, i1 = fn.interval(origins, directions)
    t0, t1 = np.maximum(t0, i0), np.minimum(t1, i1)
    t = np.full(len(origins), np.inf)
    live = np.flatnonzero(t1 > t0)
    ts = t0[live, None] + (t1 - t0)[live, None] * np.linspace(0, 1, samples)[None]  # (c, s)
    X = origins[live, None] + ts[..., None] * directions[live, None]  # (c, s, 3)
    th = np.unwrap(np.arctan2(X[..., 1], X[..., 0]), axis=1)  # (c, s)
    V, _ = _lifted(fn, X.reshape(-1, 3), th.reshape(-1))
    G = V.reshape(len(live), samples, -1) - fn.level  # (c, s, S)
    cross = (np.sign(G[:, :-1]) != np.sign(G[:, 1:])).any(axis=2)  # (c, s-1)
    has = cross.any(axis=1)
    rows = np.flatnonzero(has)
    j = np.argmax(cross, axis=1)[rows]
    Oa, Da = origins[live[rows]], directions[live[rows]]
    ta, tb = ts[rows, j], ts[rows, j + 1]
    tha = th[rows, j]
    ga = G[rows, j]  # (h, S)
    sheet = np.argmax(np.sign(ga) != np.sign(G[rows, j + 1]), axis=1)
    ga = ga[np.arange(len(rows)), sheet]
    for _ in range(60):
        tm = 0.5 * (ta + tb)
        Vm, thm = _lifted(fn, Oa + tm[:, None] * Da, tha)
        gm = Vm[np.arange(len(rows)), sheet] - fn.level
        left = np.sign(gm) != np.sign(ga)
        tb = np.where(left, tm, tb)
        ta = np.where(left, ta, tm)
        ga = np.where(left, ga, gm)
        tha = np.where(left, tha, thm)
    t[live[rows]] = 0.5 * (ta + tb)
    return t


def _rays(fn, size=(32, 24), view=(35, 25)):
    lo, hi = fn.bounds
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return orbit_camera(np.stack([c - 0.6 * r, c + 0.6 * r]), size=size, view=view).rays()


def _off_axis(rng, fn, k):
    """Points inside the box, away from the branch line and the cut (x > 0.1)."""
    lo, hi = fn.bounds
    X = rng.uniform(lo, hi, (k, 3))
    X[:, 0] = np.abs(X[:, 0]) + 0.1
    return X


def _in_ball(rng, x, r, k):
    d = rng.normal(size=(k, 3))
    return x + r * rng.uniform(0, 1, (k, 1)) ** (1 / 3) * d / np.linalg.norm(d, axis=1)[:, None]


def test_sheet_values_match_the_formulas():
    """The sheets of √w are ±√|w|·cos(θ/2) (re) and ±√|w|·sin(θ/2) (im); Im log is arg w; pow and exp are direct."""
    X = np.array([[4.0, 0.0, 1.0], [0.0, 9.0, -2.0], [-1.0, -1.0, 0.5]])
    r, th = np.hypot(X[:, 0], X[:, 1]), np.arctan2(X[:, 1], X[:, 0])
    re = RiemannGraph("sqrt").sheet_values(X)
    np.testing.assert_allclose(re[:, 0], np.sqrt(r) * np.cos(th / 2) - X[:, 2], atol=1e-12)
    np.testing.assert_allclose(re[:, 1], -np.sqrt(r) * np.cos(th / 2) - X[:, 2], atol=1e-12)
    im = RiemannGraph("sqrt", part="im").sheet_values(X)
    ref = np.sqrt(r) * np.sin(th / 2)
    np.testing.assert_allclose(np.sort(im, axis=1),
                               np.sort(np.stack([ref, -ref], axis=1) - X[:, 2:3], axis=1), atol=1e-12)
    np.testing.assert_allclose(RiemannGraph("log").value(X), th - X[:, 2], atol=1e-12)
    np.testing.assert_allclose(RiemannGraph("log", part="re").value(X), np.log(r) - X[:, 2], atol=1e-12)
    w = X[:, 0] + 1j * X[:, 1]
    np.testing.assert_allclose(RiemannGraph("pow", n=3).value(X), (w**3).real - X[:, 2], atol=1e-9)
    np.testing.assert_allclose(RiemannGraph("exp", part="im").value(X), np.exp(w).imag - X[:, 2], atol=1e-12)
    # every sheet of w^(1/3) cubes back to w
    g = RiemannGraph("root", n=3)
    gz = g._g(X)[0]
    np.testing.assert_allclose(gz**3, np.repeat(w[:, None], 3, axis=1), atol=1e-9)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_sheets_are_harmonic_with_exact_gradients(spec, rng):
    """Each sheet of F has zero 3D Laplacian; the gradient of the sheet nearest the level matches differences."""
    fn = _fn(spec)
    X = _off_axis(rng, fn, 60)
    h = 1e-3
    lap = sum(fn.sheet_values(X + h * e) + fn.sheet_values(X - h * e) - 2 * fn.sheet_values(X) for e in np.eye(3))
    assert np.abs(lap / h**2).max() < 1e-3
    G = fn.gradient(X)
    Gfd = np.empty_like(X)
    V0 = fn.sheet_values(X)
    j = np.argmin(np.abs(V0 - fn.level), axis=1)
    for i, e in enumerate(np.eye(3) * 1e-6):
        d = fn.sheet_values(X + e) - fn.sheet_values(X - e)
        Gfd[:, i] = d[np.arange(len(X)), j] / 2e-6
    np.testing.assert_allclose(G, Gfd, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_oscillation_bound_holds_on_every_ball(spec, rng):
    """On B(p, R), every sheet (continued from p) stays within F_k(p) ± M: the certified lower bound c = F_k(p) − M."""
    fn = _fn(spec)
    lo, hi = fn.bounds
    X = rng.uniform(lo, hi, (30, 3))
    R = fn.radius(X)
    M = fn.oscillation(X, R)
    assert (M > 0).all() and np.isfinite(M).all()
    th = np.arctan2(X[:, 1], X[:, 0])
    V0 = fn.sheet_values(X)
    for x, r, m, t, v0 in zip(X, R, M, th, V0):
        Y = _in_ball(rng, x, r, 400)
        VY, _ = _lifted(fn, Y, np.full(len(Y), t))
        assert (np.abs(VY - v0) <= m).all()
    np.testing.assert_allclose(fn.lower_bound(X, R), fn.value(X) - M)


@pytest.mark.parametrize("spec", [("root", 3, "im"), ("sqrt", None, "re"), ("log", None, "re")],
                         ids=["root3-im", "sqrt-re", "log-re"])
def test_skip_balls_across_the_branch_line_hold_no_level(spec, rng):
    """The value-bound skip balls (which may contain the z axis) hold no point of any sheet's level set."""
    fn = _fn(spec)
    lo, hi = fn.bounds
    X = rng.uniform(lo, hi, (400, 3))
    X[:200, :2] *= 1e-3  # near the branch line
    r = fn.skip_radius(X)
    assert (r > 0).sum() > 50
    for x, rad in zip(X[r > 0][:60], r[r > 0][:60]):
        Y = _in_ball(rng, x, rad, 300)
        g = fn.sheet_values(Y) - fn.level
        assert (g > 0).all() or (g < 0).all()


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_hits_agree_with_brute_force(spec):
    """>= 99.5% of rays agree with dense sampling + bisection (hit mask, t within 1e-4 of the diagonal)."""
    fn = _fn(spec)
    origins, directions = _rays(fn)
    hits = HarnackTracer(fn).trace(origins, directions)
    if fn.sheets == 1:  # one sheet (or angle-valued): the shared reference
        ref_t = brute_force_trace(fn, origins, directions, samples=4000).t
        if fn.period is None:  # and the sheet-following reference agrees with it
            np.testing.assert_allclose(_brute_force_sheets(fn, origins, directions), ref_t, atol=1e-9)
    else:
        ref_t = _brute_force_sheets(fn, origins, directions)
    ref_hit = np.isfinite(ref_t)
    assert ref_hit.sum() > 40
    diag = np.linalg.norm(np.ptp(fn.bounds, axis=0))
    ok = hits.hit == ref_hit
    both = hits.hit & ref_hit
    ok[both] &= np.abs(hits.t[both] - ref_t[both]) <= AGREE_TOL * diag
    assert ok.mean() >= AGREE_FRACTION


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_accepted_hits_lie_on_the_level_set(spec):
    """Every accepted hit has a sheet with |F_k − level| <= ε|∇F|; boundary stops only on the helicoid's axis."""
    fn = _fn(spec)
    origins, directions = _rays(fn, size=(20, 15), view=(-50, 35))
    tracer = HarnackTracer(fn)
    hits = tracer.trace(origins, directions)
    lev = hits.reason == REASON_LEVEL
    assert lev.sum() > 10
    assert (hits.kind[hits.hit] == KIND_LEVEL).all()
    P = hits.position[lev]
    gap = np.abs(fn.sheet_values(P) - fn.level)
    if fn.period is not None:
        gap = np.mod(gap, fn.period)
        gap = np.minimum(gap, fn.period - gap)
    gnorm = np.linalg.norm(fn.gradient(P), axis=1)
    assert (gap.min(axis=1) <= tracer.eps_abs * gnorm * (1 + 1e-9)).all()
    bnd = hits.reason == REASON_BOUNDARY
    assert (fn.radius(hits.position[bnd]) < tracer.eps_abs).all()
    if fn.period is None:  # only the helicoid's closure contains the branch line
        assert not bnd.any()
    assert np.all(np.isfinite(hits.t) == hits.hit)


def test_level_moves_the_graph():
    """Tracing level L finds the graph z = f − L: straight down the line x = 1, y = 0, Re √w − z = L at z = 1 − L."""
    for L in (0.0, 0.4):
        fn = RiemannGraph("sqrt", level=L)
        hits = HarnackTracer(fn).trace([[1.0, 0.0, 10.0]], [[0.0, 0.0, -1.0]])
        assert hits.hit[0]
        assert hits.position[0, 2] == pytest.approx(1 - L, abs=1e-5)


def test_bad_riemann_arguments():
    """Unknown names, missing or out-of-range N, bad parts and ranges raise one-line MeshErrors."""
    with pytest.raises(MeshError, match="must be one of"):
        RiemannGraph("tan")
    with pytest.raises(MeshError, match="root:N"):
        RiemannGraph("root")
    with pytest.raises(MeshError, match="root:N"):
        RiemannGraph("root", n=1000)
    with pytest.raises(MeshError, match="pow:N"):
        RiemannGraph("pow", n=10**6)
    with pytest.raises(MeshError, match="takes no N"):
        RiemannGraph("exp", n=2)
    with pytest.raises(MeshError, match="part"):
        RiemannGraph("log", part="abs")
    with pytest.raises(MeshError, match="zrange"):
        RiemannGraph("log", zrange=(1, -1))
    with pytest.raises(MeshError, match="radius"):
        RiemannGraph("exp", radius=0.0)
