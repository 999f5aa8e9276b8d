"""Harnack tracing against brute-force references (Gillespie et al. 2024)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.trace import (
    KIND_LEVEL,
    REASON_BOUNDARY,
    REASON_LEVEL,
    REASON_MAX_STEPS,
    DipoleSum,
    FillSolidAngle,
    Gyroid,
    HarnackTracer,
    SphericalHarmonic,
    harnack_step,
    harnack_trace,
    polygon_solid_angle,
)
from meshfix.trace.baselines import brute_force_trace
from meshfix.trace.camera import orbit_camera
from meshfix.trace.harnack import harnack_step_bisect
from meshfix.winding import boundary, singular_edges

AGREE_FRACTION = 0.995
AGREE_TOL = 1e-4  # of the scene diagonal


def _holey_fill(scale=1.0, offset=(0.0, 0.0, 0.0)):
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0], [0, 0, 1]], 0.4)
    V = V * scale + np.asarray(offset)
    return FillSolidAngle(boundary(V, *singular_edges(F)))


def _trefoil_loop():
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    return np.stack([np.cos(th), np.sin(th), 0.4 * np.sin(3 * th)], 1)


FUNCTIONS = {
    "fill": _holey_fill,
    "polygon": lambda: polygon_solid_angle([_trefoil_loop()]),
    "sph": lambda: SphericalHarmonic(3, 1),
    "dipole": lambda: DipoleSum(*(lambda s: (s.triangles_center, s.face_normals, s.area_faces))(
        trimesh.creation.icosphere(2))),
    "gyroid": lambda: Gyroid(half_size=np.pi),
}


def _agreement(fn, hits, ref):
    diag = np.linalg.norm(np.ptp(fn.bounds, axis=0))
    ok = hits.hit == ref.hit
    both = hits.hit & ref.hit
    ok[both] &= np.abs(hits.t[both] - ref.t[both]) <= AGREE_TOL * diag
    return ok.mean()


def _rays(fn, size=(24, 18), view=(35, 25)):
    # a camera that frames the scene tightly so most rays meet the level set's box
    lo, hi = fn.bounds
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return orbit_camera(np.stack([c - 0.6 * r, c + 0.6 * r]), size=size, view=view).rays()


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_step_formulas_match_bisection(dim):
    """The closed-form steps solve a(1+s) = (1-s)^(d-1) (below) or a(1-s) = (1+s)^(d-1) (above)."""
    a = np.array([1e-3, 0.05, 0.3, 0.7, 0.99, 1.01, 1.5, 3.0, 20.0, 1e3])
    s = harnack_step(a, dim)
    ref = np.array([harnack_step_bisect(x, dim) for x in a])
    np.testing.assert_allclose(s, ref, rtol=1e-9, atol=1e-12)
    assert harnack_step(np.array([1.0]), dim)[0] == 0.0


def test_3d_step_is_certified_by_poisson_kernel():
    """The 3D step is tight: the extremal positive harmonic function (Poisson kernel) reaches f* exactly at ρ."""
    R, f_star = 1.0, 0.25
    # P(y) = R(R² − |y|²)/|y − ξ|³ is positive harmonic on B(0, R), with P(0) = 1/R... scaled to f(0) = 1
    xi = np.array([R, 0.0, 0.0])
    def P(y):
        return R * (R**2 - np.sum(y**2, -1)) / np.linalg.norm(y - xi, axis=-1) ** 3
    rho = R * harnack_step(np.array([1.0 / f_star]), 3)[0]  # a = f(0)/f* with c = 0
    # moving away from ξ decreases P fastest: the level is reached exactly at distance ρ
    assert P(np.array([-rho, 0, 0])) == pytest.approx(f_star * P(np.zeros(3)), rel=1e-9)
    t = np.linspace(0, rho, 50)[:-1]
    dirs = np.random.default_rng(0).normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    vals = P(t[:, None, None] * dirs[None])
    assert (vals > f_star * P(np.zeros(3))).all()


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_hits_agree_with_brute_force(name):
    """>= 99.5% of rays agree with dense sampling + bisection (hit mask, t within 1e-4 of the diagonal)."""
    fn = FUNCTIONS[name]()
    origins, directions = _rays(fn)
    hits = harnack_trace(fn, origins, directions)
    ref = brute_force_trace(fn, origins, directions, samples=4000)
    assert ref.hit.sum() > 40  # the scene is actually seen
    assert _agreement(fn, hits, ref) >= AGREE_FRACTION


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_accepted_hits_lie_on_the_level_set(name):
    """Every accepted hit has |f − f*| <= ε|∇f| (level), or ball radius < ε (boundary curve)."""
    fn = FUNCTIONS[name]()
    origins, directions = _rays(fn, size=(16, 12))
    tracer = HarnackTracer(fn)
    hits = tracer.trace(origins, directions)
    lev = hits.reason == REASON_LEVEL
    assert lev.sum() > 10
    assert (hits.kind[hits.hit] == KIND_LEVEL).all()
    f = fn.value(hits.position[lev])
    gap = np.abs(f - tracer.level)
    if fn.period is not None:
        gap = np.mod(f - tracer.level, fn.period)
        gap = np.minimum(gap, fn.period - gap)
    gnorm = np.linalg.norm(fn.gradient(hits.position[lev]), axis=1)
    assert (gap <= tracer.eps_abs * gnorm * (1 + 1e-9)).all()
    bnd = hits.reason == REASON_BOUNDARY
    assert (fn.radius(hits.position[bnd]) < tracer.eps_abs).all()
    assert np.all(np.isfinite(hits.t) == hits.hit)


@pytest.mark.parametrize("safety", [1.0, 2.0, 4.0])
def test_solid_angle_safety_factor_against_brute_force(safety):
    """c = −4πk: k >= 1 agrees with brute force, with and without the Lipschitz step.

    Larger k only costs steps: strictly for the Harnack-only march, and never
    fewer with the Lipschitz step (which does not depend on k) added.
    """
    fn = FUNCTIONS["polygon"]()
    origins, directions = _rays(fn)
    ref = brute_force_trace(fn, origins, directions, samples=4000)
    for lipschitz in (True, False):
        hits = harnack_trace(fn, origins, directions, safety=safety, max_steps=20000, lipschitz=lipschitz)
        assert _agreement(fn, hits, ref) >= AGREE_FRACTION
        if safety > 1:
            base = harnack_trace(fn, origins, directions, safety=1.0, max_steps=20000, lipschitz=lipschitz)
            if lipschitz:
                assert hits.steps.sum() >= base.steps.sum()
            else:
                assert hits.steps.sum() > base.steps.sum()


def test_overstepping_keeps_hits_and_saves_steps():
    """Overstepping commits only certified points: same hits, fewer evaluations."""
    fn = FUNCTIONS["fill"]()
    origins, directions = _rays(fn)
    a = harnack_trace(fn, origins, directions, overstep=True, max_steps=20000)
    b = harnack_trace(fn, origins, directions, overstep=False, max_steps=20000)
    assert np.array_equal(a.hit, b.hit)
    np.testing.assert_allclose(a.t[a.hit], b.t[b.hit], atol=1e-5)
    assert a.steps.sum() < b.steps.sum()


def test_running_out_of_steps_is_a_reported_miss():
    """A ray with too few iterations is a miss with REASON_MAX_STEPS, not a hit."""
    fn = FUNCTIONS["fill"]()
    origins, directions = _rays(fn)
    hits = harnack_trace(fn, origins, directions, max_steps=2)
    ms = hits.reason == REASON_MAX_STEPS
    assert ms.any()
    assert np.isinf(hits.t[ms]).all() and (hits.kind[ms] == -1).all()


def test_value_termination():
    """With value termination, |f − f*| < ε at every level hit."""
    fn = SphericalHarmonic(2, 0, level=0.1)
    origins, directions = _rays(fn, size=(12, 9))
    tracer = HarnackTracer(fn, termination="value")
    hits = tracer.trace(origins, directions)
    lev = hits.reason == REASON_LEVEL
    assert lev.sum() > 10
    assert (np.abs(fn.value(hits.position[lev]) - 0.1) < tracer.eps_abs).all()


@pytest.mark.parametrize("scale,offset", [(1e-3, (0, 0, 0)), (1.0, (1e4, -2e4, 5e3)), (1e4, (0, 0, 0))])
def test_fill_hits_scale_with_the_scene(scale, offset):
    """Scaling and moving the scene scales and moves the hits (t relative to the diagonal)."""
    base = _holey_fill()
    origins, directions = _rays(base, size=(12, 9))
    h0 = harnack_trace(base, origins, directions)
    fn = _holey_fill(scale, offset)
    h1 = harnack_trace(fn, origins * scale + np.asarray(offset), directions)
    assert h0.hit.sum() > 5
    assert np.array_equal(h0.hit, h1.hit)
    np.testing.assert_allclose(h1.t[h1.hit] / scale, h0.t[h0.hit], atol=1e-4)


def test_tmax_limits_the_search():
    """Hits beyond tmax are misses; tmax may be per ray."""
    fn = FUNCTIONS["fill"]()
    origins, directions = _rays(fn, size=(12, 9))
    full = harnack_trace(fn, origins, directions)
    j = np.flatnonzero(full.hit)
    tmax = np.full(len(origins), np.inf)
    tmax[j[::2]] = full.t[j[::2]] * 0.99
    cut = harnack_trace(fn, origins, directions, tmax=tmax)
    assert not cut.hit[j[::2]].any()
    np.testing.assert_allclose(cut.t[j[1::2]], full.t[j[1::2]])


def test_bad_input():
    """Mismatched rays, zero directions, bad options and non-functions raise MeshError."""
    fn = FUNCTIONS["sph"]()
    with pytest.raises(MeshError, match="same shape"):
        harnack_trace(fn, np.zeros((3, 3)), np.ones((2, 3)))
    with pytest.raises(MeshError, match="zero-length"):
        harnack_trace(fn, np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(MeshError, match="termination"):
        harnack_trace(fn, np.zeros((1, 3)), np.ones((1, 3)), termination="nope")
    with pytest.raises(MeshError, match="not a harmonic function"):
        harnack_trace(object(), np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(MeshError, match="tmax"):
        harnack_trace(fn, np.zeros((1, 3)), np.ones((1, 3)), tmax=-1.0)


@pytest.mark.parametrize("overstep", [True, False])
def test_compiled_fill_march_equals_the_wavefront(overstep):
    """The numba per-ray loop for the solid angle, with every edge summed, is the same algorithm:
    identical t, steps, reasons; with the tree's certificates (the default) the same hits within ε."""
    fn = FUNCTIONS["polygon"]()
    origins, directions = _rays(fn, size=(16, 12))
    a = HarnackTracer(fn, compiled=True, overstep=overstep, far_field=False).trace(origins, directions)
    b = HarnackTracer(fn, compiled=False, overstep=overstep).trace(origins, directions)
    assert a.hit.sum() > 10
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.reason, b.reason)
    tracer = HarnackTracer(fn, compiled=True, overstep=overstep)
    c = tracer.trace(origins, directions)
    np.testing.assert_array_equal(c.reason, b.reason)
    # both stop within ε of the level along the ray's approach, so their t differ by a few ε at most
    assert np.abs(c.t[c.hit] - b.t[b.hit]).max() <= 10 * tracer.eps_abs
