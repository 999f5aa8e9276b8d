"""Compiled per-ray tracing of the solid angle's fills (the hot path of trace_mesh and repair).

The same algorithm as :meth:`meshfix.trace.HarnackTracer.trace` (DESIGN.md
§2–§3: area-bound skips, angle-valued 3D Harnack steps with c = −4πk,
overstepping with fallback, gradient termination with the gradient computed
only where a bound on |∇Ω| allows termination), but as one numba loop per
ray. The numpy wavefront pays about a millisecond of interpreter overhead per
iteration, which dominates on the long tails of rays near hole rims.

**The Lipschitz step** (``lipschitz=True``). Harnack's step with c = −4π is at
most about 0.094·R (R = distance to the curves ∂M), and about R·gap/(12π) near
the level, so rays that pass a hole rim crawl. A second certified radius comes
from bounding |∇Ω| (Biot–Savart). For a straight edge e from p₁ to p₂ and a
point y off its line at distance h from the line, with θ the angle between the
edge and p − y,

    |∇Ω_e(y)| ≤ |m_e| ∫_e sinθ dl / |p − y|² = |m_e| (cos α₁ − cos α₂) / h,

where α₁, α₂ are the angles at the two ends. Two bounds follow, both in terms
of d = d_e(y), the distance from y to the *segment*:

- sinθ ≤ 1 and |p − y| ≥ d give ``L_e / d²``;
- if the foot of y on the line lies in the segment, h = d and
  (cos α₁ − cos α₂)/h ≤ 2/d; if it lies outside (say before p₁, at distance
  l₁ = d cos φ along the line, h = d sin φ), the integral is at most the one
  over the half-line beyond p₁, (1 − cos φ)/(d sin φ) = tan(φ/2)/d ≤ 1/d.
  So ``2 / d`` holds in every case.

Hence |∇Ω(y)| ≤ Σ_e |m_e|·min(L_e/d_e(y)², 2/d_e(y)). On a ball B(x, fR) with
0 ≤ f < 1 and R = min_e d_e(x), every d_e(y) ≥ d_e(x) − fR ≥ (1 − f)·d_e(x), so

    sup_B |∇Ω| ≤ G_f := G₀ / (1 − f)²,   G₀ = Σ_e |m_e|·min(L_e/d_e(x)², 2/d_e(x))

(the 2/d term only needs 1/(1 − f)). The ball does not meet ∂M, so Ω mod 4π
is smooth on it, and along the segment from x to any y in the ball it changes
by at most G_f·|y − x|. The targets are val = 0 and 4π with
gap = min(val, 4π − val); no target is in B(x, r) while r·G_f < gap. The best
radius r(f) = min(fR, gap·(1 − f)²/G₀) is where fR = gap·(1 − f)²/G₀: with
q = gap/(G₀R), f = (2q + 1 − √(4q + 1))/(2q) (the root in [0, 1)). Near a
straight rim at distance δ, G₀ ≈ π/δ, so the step is 0.38·δ at gap = π and
0.5·δ at gap = 2π, against Harnack's ≤ 0.094·δ. G₀ is summed
in the same edge loop as Ω and R. It also bounds |∇Ω(x)| itself, so it
skips gradient evaluations where the termination test cannot pass. The step
is the largest of the certified radii: area-bound skip, Harnack, Lipschitz.
With it, overstepping speculates only while the radii shrink by less than
0.75 per step: towards a level they shrink geometrically, and speculations
there were mostly rejected (each rejection costs an evaluation). Speculated
points are still kept only when certified, so this changes the cost only.

**The second-order (Taylor) step.** Near a level the Lipschitz step is about
gap/G₀ while the level is gap/|s| away along the ray (s = ∇Ω·d, the slope), so
rays that approach a fill at a slant converge only linearly. Differentiating
the Biot–Savart integrand once more, ∂(r/|r|³)/∂y = −(I − 3r̂r̂ᵀ)/|r|³ has
norm 2/|r|³, so ‖∇²Ω_e(y)‖ ≤ 2|m_e| ∫_e dl/|p − y|³, and the integral is at
most L_e/d³ and at most 2/d² (foot inside: ∫ dl/(d² + l²)^{3/2} over the
line is 2/d²; outside, the half-line gives 1/(d²(1 + cos φ)) ≤ 1/d²). With
H₀ = Σ_e 2|m_e|·min(L_e/d_e³, 2/d_e²), summed in the same pass as G₀,
|d²Ω/dt²| ≤ M_f = H₀/(1 − f)³ on B(x, fR), so for 0 ≤ τ ≤ fR

    val + s·τ − M_f·τ²/2  ≤  val(τ)  ≤  val + s·τ + M_f·τ²/2,

and no level is reached before the first root of either bound against 0 or
4π (taken in its cancellation-free form, capped at fR, best of f = 1/8..7/8).
It converges quadratically onto a level. The step is one-sided: it certifies
[t, t + τ] along the ray, not a ball. So a speculated point is checked with
the step backwards (slope −s), and the gradient for it is computed only where
Ω is within TAYLOR_GAP of a level; there it also serves the termination test.
The tracer takes the largest of the certified steps: area-bound skip,
Harnack, Lipschitz, Taylor.

**Ω mod 4π, and one evaluation.** Ω comes from :mod:`meshfix.winding.angle_valued`'s
kernels (the phase product over the cone triangles, one atan2 per point, over
the structure-of-arrays rows of ``Boundary._soa``), which LLVM vectorizes.
The tracer adds one more vectorized pass over the squared distances to the
edges for R, G₀ and H₀ (:func:`_value_bounds`), and its own Biot–Savart
gradient (:func:`_edge_gradient`).

**The tree path** (``far_field=True``; the default ``"auto"`` takes it from
``TREE_MIN_LOOPS`` loops on). Each of the sums above
costs O(|∂M|) per step. With many holes the march instead takes every step's
certificates from the bounding-sphere tree over clusters of edges
(:mod:`meshfix.trace.far_field`): the area-bound skip over a cut of the tree,
then Ω̃ known to ±ε (near clusters exact, far subtrees by dipole plus
quadrupole with a certified remainder), a distance bound R̃ ≤ R and slope and
curvature bounds valid on B(x, fR̃), from which the Harnack, Lipschitz and
Taylor steps are derived with the gap shrunk by ε (and the slope by ε_g). A
step costs O(log L + near edges). Where ε itself blocks a certificate the tree
is evaluated again closer (smaller per-node remainder); only where the shrunk
gap is within reach of the termination test (or R̃ < ε) does the march
evaluate exactly, with the same code as the exact path; so every hit passes
|Ω − 2π| ≤ ε|∇Ω| with the exact Ω and ∇Ω, and every step in between is
certified, so none passes a level (the first hit is still the first).
``far_field=False`` sums every edge at every step, bit for bit as
:meth:`meshfix.trace.HarnackTracer.trace`'s numpy wavefront.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from meshfix.trace.far_field import (
    EPS_MARGIN,
    EXACT_GAP_RATIO,
    FAR_FRACTION,
    FAR_REMAINDER_MAX,
    FAR_REMAINDER_MIN,
    REFINE_FACTOR,
    REFINE_SHARE,
    REFINE_TRIES,
    empty_tree_arrays,
    near_far_point,
    near_gradient,
    skip_radius,
    slope_terms,
    tree_arrays,
    tree_scratch,
    tree_skip,
)
from meshfix.trace.steps import (
    STEP_MARGIN,
    harnack_fraction_3d_jit,
    harnack_radius_within,
    lipschitz_step,
    lipschitz_step_far,
    taylor_step,
    taylor_step_far,
)
from meshfix.winding.kernels import biot_savart, cone_triangles, edge_distances, phase
from meshfix.jit import stamp_callees

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi

TREE_MIN_LOOPS = 8
"""``far_field="auto"`` uses the tree from this many boundary loops on. Measured (bench_trace part 4,
low load): 36 loops (spot, 50 hole centres) 1.4x faster with the tree, 400 loops 4.7x; 5 loops (the
bunny) up to 20% slower, since a shallow tree's traversal costs more than the few edges it saves."""

# reason codes, as in meshfix.trace.harnack
_LEVEL, _BOUNDARY, _TMAX, _MAX_STEPS = 0, 1, 3, 5

LIPSCHITZ_MARGIN = STEP_MARGIN
"""The Lipschitz and Taylor steps are shortened by this factor (:data:`meshfix.trace.steps.STEP_MARGIN`)."""
GRADIENT_BOUND_MARGIN = 1.0 + 1e-6
"""Slack on the bounds |∇Ω(x)| <= G0 and <= 3(val + 4πk)/R when they skip the gradient."""
TAYLOR_GAP = np.pi
"""The gradient (for the second-order step) is computed where Ω is within this of a level."""


# --- one evaluation: Ω from meshfix.winding's kernels, then the tracer's bounds -----------

_FAST = {"reassoc", "contract"}  # sums in any order, fused multiply-adds; no assumption about inf/NaN
_L_ROW = 9  # the edge lengths in Boundary._soa (rows A, B, Z, L, 1/L²)


@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _slope_sums(d2, L, am):  # pragma: no cover - compiled
    """G0 = Σ|m|·min(L/d², 2/d) >= |∇Ω| and H0 = Σ 2|m|·min(L/d³, 2/d²) >= ‖∇²Ω‖ (module
    docstring; :func:`meshfix.trace.far_field.slope_terms`), from the squared distances d2 to
    each edge. Branch-free, so that LLVM vectorizes it."""
    g0 = 0.0
    h0 = 0.0
    for e in range(d2.shape[0]):
        g, h = slope_terms(d2[e], L[e], am[e])
        g0 += g
        h0 += h
    return g0, h0


@numba.njit(cache=True, error_model="numpy")  # no division checks: the inlined loops vectorize
def _value_bounds(x0, x1, x2, S, m, am, W):  # pragma: no cover - compiled
    """Ω mod 4π in [0, 4π), the distance R to the curves, G0 and H0 at x.

    Ω is :mod:`meshfix.winding.angle_valued`'s phase product over the cone triangles
    of ``S`` (``Boundary._soa``). ``W`` is per-thread scratch from
    :func:`_scratch`: separate arrays, which LLVM can tell do not overlap (rows
    of one array it cannot, and then it does not vectorize).
    """
    D, X, U, V, d2 = W
    own = cone_triangles(x0, x1, x2, S, m, D, X, U, V)
    om = phase(D, X, U, V, m, own)
    edge_distances(x0, x1, x2, S, d2)
    g0, h0 = _slope_sums(d2, S[_L_ROW], am)
    return om, np.sqrt(d2.min()), g0, h0


@numba.njit(cache=True)
def _scratch(k):  # pragma: no cover - compiled
    return np.empty(k), np.empty(k), np.empty(k), np.empty(k), np.empty(k)


@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _edge_gradient(x0, x1, x2, S, m):  # pragma: no cover - compiled
    """∇Ω (3 floats) by Biot–Savart over the edges of ``S`` (branch-free, vectorized with these flags)."""
    return biot_savart(x0, x1, x2, S, m, 0, S.shape[1], 0.0, 0.0, 0.0)


@numba.njit(cache=True)
def area_skip(x0, x1, x2, centers, radii, areas, target, gb):  # pragma: no cover - compiled
    """Largest r with Σ A_i / (|x − c_i| − r_i − r)² < target (0 if the point itself fails), the
    gaps |x − c_i| − r_i kept in the scratch ``gb`` (at least as long as ``centers``): the
    area-bound skip over every loop's cone, of the march and of ``FillSolidAngle.skip_radius``."""
    nc = centers.shape[0]
    gmin = np.inf
    s = 0.0
    for c in range(nc):
        d0, d1, d2 = x0 - centers[c, 0], x1 - centers[c, 1], x2 - centers[c, 2]
        g = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[c]
        if g <= 0.0:
            return 0.0
        gb[c] = g
        gmin = min(gmin, g)
        s += areas[c] / (g * g)
    if s >= target:
        return 0.0
    return skip_radius(gb, areas, nc, gmin, target)


MARCH_CHUNK = 16
"""Rays per task of the march: scratch is allocated once per chunk (the rays are shuffled, so
chunks cost alike). numba's cache is keyed by this file alone: after editing
:mod:`meshfix.trace.far_field`, :mod:`meshfix.winding.kernels` or :mod:`meshfix.winding.edge_terms`,
whose kernels the march inlines, delete ``__pycache__/march_kernel.*.nb[ic]``."""


def _march_py(origins, directions, T0, T1, S, m, am, centers, radii, areas, target,
              eps, skip_min, safety, max_steps, overstep, gradient_termination, lipschitz, tree, TA):  # pragma: no cover
    k = origins.shape[0]
    t_hit = np.full(k, np.inf)
    reason = np.full(k, _TMAX, dtype=np.int64)
    steps = np.zeros(k, dtype=np.int64)
    work = np.zeros(k, dtype=np.int64)  # edges summed (near edges of tree steps, all edges of exact ones)
    n_exact = np.zeros(k, dtype=np.int64)
    shift = FOUR_PI * safety
    n_all = S.shape[1]
    for c in numba.prange((k + MARCH_CHUNK - 1) // MARCH_CHUNK):
        # scratch once per chunk of rays (an allocation per ray costs as much as a step)
        W = _scratch(S.shape[1])
        if tree:
            TW = tree_scratch(TA[4].shape[0], TA[5].shape[0], TA[0].shape[1])
        else:
            TW = tree_scratch(centers.shape[0], 1, 1)  # the skip's gaps
        for i in range(c * MARCH_CHUNK, min(k, (c + 1) * MARCH_CHUNK)):
            t = T0[i]
            if not t <= T1[i]:
                continue
            d0, d1, d2 = directions[i, 0], directions[i, 1], directions[i, 2]
            rprev = 0.0
            spec = False
            n = 0
            last_gap = FAR_REMAINDER_MAX / FAR_FRACTION
            while True:
                if n >= max_steps:
                    reason[i] = _MAX_STEPS
                    break
                te = t + 0.75 * rprev if spec else t
                x0 = origins[i, 0] + te * d0
                x1 = origins[i, 1] + te * d1
                x2 = origins[i, 2] + te * d2
                n += 1
                if tree:
                    rho = tree_skip(x0, x1, x2, TA[4], TA[5], TA[6], TA[7], TA[8], target, TW)
                else:
                    rho = area_skip(x0, x1, x2, centers, radii, areas, target, TW[2])
                need = max(skip_min, 0.75 * rprev) if spec else skip_min
                evaluated = False
                exact = False
                gap = np.inf
                R = np.inf
                val = 0.0
                g0 = np.inf
                h0 = 0.0
                gnorm = -1.0  # not computed
                back = rho  # the radii so far are balls: they certify backwards too
                if rho < need:
                    evaluated = True
                    exact = True
                    if tree:
                        # Ω to ±ε from the tree; the step stays certified, and the exact sum is left
                        # to the steps that may end (far_field module docstring)
                        delta = min(FAR_REMAINDER_MAX, max(FAR_REMAINDER_MIN, FAR_FRACTION * last_gap))
                        acc = TW[4]
                        om, Rt, g0n, h0n, nn, ne = 0.0, 0.0, 0.0, 0.0, 0, 0
                        ef, es, vt, gt, gl = 0.0, 0.0, 0.0, 0.0, 0.0
                        for _attempt in range(REFINE_TRIES + 1):
                            om, Rt, g0n, h0n, nn, ne = near_far_point(x0, x1, x2, TA, delta, TW)
                            work[i] += ne
                            ef, es = acc[4] * EPS_MARGIN, acc[5] * EPS_MARGIN
                            vt = (om - TWO_PI) % FOUR_PI
                            gt = min(vt, FOUR_PI - vt)
                            last_gap = gt
                            gl = gt - ef
                            if gradient_termination:
                                bound = 3.0 * (vt + ef + shift) / Rt
                                if lipschitz:
                                    bound = min(bound, g0n + acc[6])
                                cap = eps * bound * GRADIENT_BOUND_MARGIN if Rt > 0.0 else np.inf
                            else:
                                cap = eps
                            if gl > cap and Rt >= eps and gl >= EXACT_GAP_RATIO * ef:
                                exact = False
                                break
                            if not ef > REFINE_SHARE * gt:
                                break  # the level (or the curves) is within reach, not the error: exact
                            delta *= REFINE_FACTOR  # the far field's summed error blocks it: closer
                        if not exact:
                            q = Rt / acc[8] if acc[8] < np.inf else 0.0
                            rho = max(rho, harnack_radius_within(Rt, vt, ef, shift))
                            if lipschitz:
                                rho = max(rho, lipschitz_step_far(Rt, gl, g0n, acc[6], q))
                            back = rho
                            if lipschitz and gt < TAYLOR_GAP:
                                gx, gy, gz = near_gradient(x0, x1, x2, TA, TW[1], nn)
                                work[i] += ne
                                slope = (gx + acc[1]) * d0 + (gy + acc[2]) * d1 + (gz + acc[3]) * d2
                                lo, hi = vt - ef, FOUR_PI - vt - ef
                                if spec:
                                    back = max(rho, taylor_step_far(Rt, lo, hi, -slope - es, -slope + es, h0n, acc[7], q))
                                rho = max(rho, taylor_step_far(Rt, lo, hi, slope - es, slope + es, h0n, acc[7], q))
                    if exact:
                        n_exact[i] += 1
                        work[i] += n_all
                        om, R, g0, h0 = _value_bounds(x0, x1, x2, S, m, am, W)
                        val = (om - TWO_PI) % FOUR_PI
                        s = min(harnack_fraction_3d_jit((val + shift) / shift), harnack_fraction_3d_jit((val + shift) / (FOUR_PI + shift)))
                        rho = max(rho, R * s)
                        gap = min(val, FOUR_PI - val)
                        last_gap = gap
                        if lipschitz:
                            rho = max(rho, lipschitz_step(R, gap, g0))
                        back = rho
                        if lipschitz and gap < TAYLOR_GAP:
                            # the second-order step is one-sided: forwards for the step, backwards
                            # (slope −s) to check a speculation
                            gx, gy, gz = _edge_gradient(x0, x1, x2, S, m)
                            gnorm = np.sqrt(gx * gx + gy * gy + gz * gz)
                            slope = gx * d0 + gy * d1 + gz * d2
                            if spec:
                                back = max(rho, taylor_step(R, val, -slope, h0))
                            rho = max(rho, taylor_step(R, val, slope, h0))
                if spec and back < 0.75 * rprev:
                    spec = False  # the speculative point's certificate does not cover back: evaluate at t
                    continue
                t = te
                if evaluated and exact:  # a tree step certified that neither test below can pass
                    stop = False
                    if gradient_termination:
                        # |∇Ω(x)| <= 3(val + 4πk)/R (Harnack) and <= G0 (Biot–Savart): below either, no stop
                        bound = 3.0 * (val + shift) / R
                        if lipschitz:
                            bound = min(bound, g0)
                        cap = eps * bound * GRADIENT_BOUND_MARGIN if R > 0.0 else np.inf
                        if gap <= cap:
                            if gnorm < 0.0:
                                gx, gy, gz = _edge_gradient(x0, x1, x2, S, m)
                                gnorm = np.sqrt(gx * gx + gy * gy + gz * gz)
                            stop = gap <= eps * gnorm
                    else:
                        stop = gap <= eps
                    if stop:
                        t_hit[i] = t
                        reason[i] = _LEVEL
                        break
                    if R < eps:
                        t_hit[i] = t
                        reason[i] = _BOUNDARY
                        break
                tn = t + rho
                if tn > T1[i]:
                    break
                t = tn
                # certified radii shrink geometrically towards a level, where a speculation would
                # mostly be rejected: speculate only while the steps shrink by less than 0.75
                spec = overstep and (not lipschitz or rho >= 0.75 * rprev)
                rprev = rho
            steps[i] = n
    return t_hit, reason, steps, work, n_exact


_march_par = numba.njit(parallel=True, cache=True)(_march_py)
_march_ser = numba.njit(parallel=False, cache=True)(_march_py)
PARALLEL_MIN = 64
"""Fewer rays than this are marched on one thread."""


class FillMarch(NamedTuple):
    """What :func:`march_fill` returns, per ray (all (k,)).

    ``t`` float64 (inf = no hit), ``reason`` int64, ``steps`` int64 (iterations),
    ``edge_terms`` int64 (edges summed: a tree step's near edges, an exact step's all),
    ``exact_steps`` int64 (steps evaluated over every edge).
    """

    t: np.ndarray
    reason: np.ndarray
    steps: np.ndarray
    edge_terms: np.ndarray
    exact_steps: np.ndarray


def march_fill(fn, origins, directions, t0, t1, *, eps, skip_min, safety, max_steps, overstep, gradient_termination,
               lipschitz=True, far_field="auto", tree=None, rng_seed=0) -> FillMarch:
    """Trace rays (k,) on [t0, t1] to Ω ≡ 2π (mod 4π) of a FillSolidAngle ``fn``.

    ``lipschitz=False`` gives the Harnack-only march (area-bound skips and Harnack steps).
    ``far_field=True`` takes each step's certificates from the cluster tree
    (:mod:`meshfix.trace.far_field`: O(log L + near edges)) and sums every edge only where a
    step may end on the level or at the curves; ``False`` sums every edge at every step;
    ``"auto"`` (the default) uses the tree from ``TREE_MIN_LOOPS`` loops on.
    Both stop only where the exact Ω passes the same test. ``tree`` is
    :func:`meshfix.trace.far_field.tree_arrays` of ``fn.boundary.clusters``, to reuse across
    calls (built here when omitted).

    Returns
    -------
    FillMarch
    """
    b = fn.boundary
    k = len(origins)
    if b.n_edges == 0 or k == 0:
        z = np.zeros(k, dtype=np.int64)
        return FillMarch(np.full(k, np.inf), np.full(k, _TMAX, dtype=np.int64), z, z.copy(), z.copy())
    if far_field == "auto":
        far_field = b.n_loops >= TREE_MIN_LOOPS
    TA = (tree_arrays(b.clusters) if tree is None else tree) if far_field else empty_tree_arrays()
    # expensive rays cluster in space (near hole rims); shuffling balances the threads' chunks
    perm = np.random.default_rng(rng_seed).permutation(k)
    run = _march_par if k >= PARALLEL_MIN else _march_ser
    out = run(
        np.ascontiguousarray(origins[perm]), np.ascontiguousarray(directions[perm]),
        np.ascontiguousarray(t0[perm], dtype=np.float64), np.ascontiguousarray(t1[perm], dtype=np.float64),
        fn._soa, fn._m, fn._abs_m,
        np.ascontiguousarray(b.centers), np.ascontiguousarray(b.radii), np.ascontiguousarray(b.areas),
        fn.skip_target, float(eps), float(skip_min), float(safety), int(max_steps), bool(overstep),
        bool(gradient_termination), bool(lipschitz), bool(far_field), TA,
    )
    res = []
    for a in out:
        r = np.empty_like(a)
        r[perm] = a
        res.append(r)
    return FillMarch(*res)


def _points_py(Q, D, S, m, am):  # pragma: no cover - compiled
    """Per point: Ω (mod 4π up to 4π·integer), R, the Lipschitz radius, G0, H0 and the Taylor
    radius along D (0 where D is zero or the gap is not below TAYLOR_GAP), as the march computes them."""
    k = Q.shape[0]
    om = np.zeros(k)
    R = np.zeros(k)
    r = np.zeros(k)
    g = np.zeros(k)
    h = np.zeros(k)
    rt = np.zeros(k)
    for i in numba.prange(k):
        W = _scratch(S.shape[1])
        o, d, g0, h0 = _value_bounds(Q[i, 0], Q[i, 1], Q[i, 2], S, m, am, W)
        val = (o - TWO_PI) % FOUR_PI
        gap = min(val, FOUR_PI - val)
        om[i], R[i], g[i], h[i] = o, d, g0, h0
        r[i] = lipschitz_step(d, gap, g0)
        if gap < TAYLOR_GAP and (D[i, 0] != 0.0 or D[i, 1] != 0.0 or D[i, 2] != 0.0):
            gx, gy, gz = _edge_gradient(Q[i, 0], Q[i, 1], Q[i, 2], S, m)
            rt[i] = taylor_step(d, val, gx * D[i, 0] + gy * D[i, 1] + gz * D[i, 2], h0)
    return om, R, r, g, h, rt


_points_par = numba.njit(parallel=True, cache=True)(_points_py)
_points_ser = numba.njit(parallel=False, cache=True)(_points_py)


def fill_points(fn, X, D=None):
    """Ω, R, the Lipschitz radius, G0 >= |∇Ω|, H0 >= ‖∇²Ω‖ and the Taylor radius along D, at X (k, 3).

    The same numbers as the compiled march (bit for bit); Ω is reduced mod 4π
    by the caller. ``fn`` is a FillSolidAngle with at least one edge; ``D``
    (k, 3) are unit ray directions (omitted: no Taylor radius, 0).

    Returns
    -------
    om, R, r_lipschitz, G0, H0, r_taylor : (k,) float64 each
    """
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 3)
    D = np.zeros_like(X) if D is None else np.ascontiguousarray(D, dtype=np.float64).reshape(-1, 3)
    run = _points_par if len(X) >= 1024 else _points_ser
    return run(X, D, fn._soa, fn._m, fn._abs_m)


def _gradients_py(Q, S, m):  # pragma: no cover - compiled
    G = np.empty((Q.shape[0], 3))
    for i in numba.prange(Q.shape[0]):
        G[i, 0], G[i, 1], G[i, 2] = _edge_gradient(Q[i, 0], Q[i, 1], Q[i, 2], S, m)
    return G


_gradients_par = numba.njit(parallel=True, cache=True)(_gradients_py)
_gradients_ser = numba.njit(parallel=False, cache=True)(_gradients_py)


def fill_gradient(fn, X):
    """∇Ω (k, 3) at points X (k, 3) by Biot–Savart, as the compiled march computes it."""
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 3)
    run = _gradients_par if len(X) >= 1024 else _gradients_ser
    return run(X, fn._soa, fn._m)


stamp_callees(globals())  # their on-disk caches go stale with the kernels they call in other files
