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

**Ω mod 4π as a phase.** Σ_e m_e·2·atan2(y_e, x_e) mod 4π is twice the argument
of Π_e (x_e + i·y_e)^{m_e}, so the edge loop multiplies complex numbers (two
independent products, renormalized by powers of two so they never underflow)
and calls atan2 once per point instead of once per edge. Edges with |m_e| ≠ 1
keep their own atan2.
"""

from __future__ import annotations

import numba
import numpy as np

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi

# reason codes, as in meshfix.trace.harnack
_LEVEL, _BOUNDARY, _TMAX, _MAX_STEPS = 0, 1, 3, 5

LIPSCHITZ_MARGIN = 1.0 - 1e-6
"""The Lipschitz step is shortened by this factor, a margin against rounding."""
GRADIENT_BOUND_MARGIN = 1.0 + 1e-6
"""Slack on the bounds |∇Ω(x)| <= G0 and <= 3(val + 4πk)/R when they skip the gradient."""
_BIG, _TINY = 2.0**200, 2.0**-200  # rescaling of the phase products (exact: powers of two)


@numba.njit(cache=True, inline="always")
def _s3(a):
    return 0.5 * abs(a + 2.0 - np.sqrt(a * a + 8.0 * a))


@numba.njit(cache=True)
def _value_radius(x0, x1, x2, P, ia, ib, Zc, comp, m, Le, ie, lv, lz):
    """Ω mod 4π in (−2π, 2π] (plus 2π·k for |m| ≠ 1), the distance R to the curves, and G0.

    ``Le``, ``ie`` are the edge lengths and 1/L² (0 for a zero-length edge);
    ``lv``, ``lz`` are scratch (corner and apex distances, kept for _gradient_norm).
    """
    for v in range(P.shape[0]):
        a0, a1, a2 = P[v, 0] - x0, P[v, 1] - x1, P[v, 2] - x2
        lv[v] = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    for c in range(Zc.shape[0]):
        a0, a1, a2 = Zc[c, 0] - x0, Zc[c, 1] - x1, Zc[c, 2] - x2
        lz[c] = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    # two independent phase products (even and odd edges) halve the dependency chain
    ur, ui, vr, vi = 1.0, 0.0, 1.0, 0.0
    extra = 0.0
    d2min = np.inf
    g0 = 0.0
    for e in range(ia.shape[0]):
        p, q, c = ia[e], ib[e], comp[e]
        a0, a1, a2 = P[p, 0] - x0, P[p, 1] - x1, P[p, 2] - x2
        b0, b1, b2 = P[q, 0] - x0, P[q, 1] - x1, P[q, 2] - x2
        c0, c1, c2 = Zc[c, 0] - x0, Zc[c, 1] - x1, Zc[c, 2] - x2
        la, lb, lc = lv[p], lv[q], lz[c]
        det = (a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1 + (a0 * b1 - a1 * b0) * c2
        ab = a0 * b0 + a1 * b1 + a2 * b2
        bc = b0 * c0 + b1 * c1 + b2 * c2
        ca = c0 * a0 + c1 * a1 + c2 * a2
        xr = la * lb * lc + ab * lc + bc * la + ca * lb
        me = m[e]
        if me == 1.0 or me == -1.0:
            yi = det * me
            if xr != 0.0 or yi != 0.0:  # atan2(0, 0) = 0: a factor 1
                if e & 1:
                    vr, vi = vr * xr - vi * yi, vr * yi + vi * xr
                    t = abs(vr) + abs(vi)
                    if t < _TINY:
                        vr, vi = vr * _BIG, vi * _BIG
                    elif t > _BIG:
                        vr, vi = vr * _TINY, vi * _TINY
                else:
                    ur, ui = ur * xr - ui * yi, ur * yi + ui * xr
                    t = abs(ur) + abs(ui)
                    if t < _TINY:
                        ur, ui = ur * _BIG, ui * _BIG
                    elif t > _BIG:
                        ur, ui = ur * _TINY, ui * _TINY
        else:
            extra += me * 2.0 * np.arctan2(det, xr)
        e0, e1, e2 = b0 - a0, b1 - a1, b2 - a2
        u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * ie[e]))
        p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
        d2 = p0 * p0 + p1 * p1 + p2 * p2
        d2min = min(d2min, d2)
        # Biot–Savart bound |m|·min(L/d², 2/d); L/d² is the smaller while L² <= 4d²
        L = Le[e]
        g0 += abs(me) * (L / d2 if L * L <= 4.0 * d2 else 2.0 / np.sqrt(d2))
    om = 2.0 * np.arctan2(ur * vi + ui * vr, ur * vr - ui * vi) + extra
    return om, np.sqrt(d2min), g0


@numba.njit(cache=True, inline="always")
def _lipschitz_step(R, gap, g0):
    """max over f in [0, 1) of min(fR, gap·(1 − f)²/G0), shortened by LIPSCHITZ_MARGIN (module docstring)."""
    if not (R > 0.0 and g0 > 0.0 and gap > 0.0):
        return 0.0
    q = gap / (g0 * R)
    if q < 1e-6:  # the root below loses digits; its series f = q − 2q² + … is exact enough
        f = q * (1.0 - 2.0 * q)
    else:
        f = (2.0 * q + 1.0 - np.sqrt(4.0 * q + 1.0)) / (2.0 * q)
    f = min(f, 1.0 - 1e-9)
    return LIPSCHITZ_MARGIN * min(f * R, gap * (1.0 - f) ** 2 / g0)


@numba.njit(cache=True)
def _gradient_norm(x0, x1, x2, P, ia, ib, m, lv):
    """|∇Ω| by Biot–Savart; reuses the corner distances ``lv`` of the last _value_radius."""
    g0 = g1 = g2 = 0.0
    for e in range(ia.shape[0]):
        p, q = ia[e], ib[e]
        v0, v1, v2 = P[p, 0] - x0, P[p, 1] - x1, P[p, 2] - x2
        w0, w1, w2 = P[q, 0] - x0, P[q, 1] - x1, P[q, 2] - x2
        a, b = lv[p], lv[q]
        den = a * b * (a * b + v0 * w0 + v1 * w1 + v2 * w2)
        if den <= 0.0:
            continue
        k = m[e] * (a + b) / den
        g0 += k * (v1 * w2 - v2 * w1)
        g1 += k * (v2 * w0 - v0 * w2)
        g2 += k * (v0 * w1 - v1 * w0)
    return np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)


@numba.njit(cache=True)
def _skip(x0, x1, x2, centers, radii, areas, target):
    """Largest r with Σ A_i / (|x − c_i| − r_i − r)² < target (0 if the point itself fails)."""
    nc = centers.shape[0]
    gmin = np.inf
    s = 0.0
    for c in range(nc):
        d0, d1, d2 = x0 - centers[c, 0], x1 - centers[c, 1], x2 - centers[c, 2]
        g = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[c]
        if g <= 0.0:
            return 0.0
        gmin = min(gmin, g)
        s += areas[c] / (g * g)
    if s >= target:
        return 0.0
    lo, hi = 0.0, gmin
    for _ in range(40):
        r = 0.5 * (lo + hi)
        s = 0.0
        for c in range(nc):
            d0, d1, d2 = x0 - centers[c, 0], x1 - centers[c, 1], x2 - centers[c, 2]
            g = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[c] - r
            s += areas[c] / (g * g)
        if s < target:
            lo = r
        else:
            hi = r
        if hi - lo <= 1e-3 * hi:
            break
    return lo


def _march_py(origins, directions, T0, T1, P, ia, ib, Zc, comp, m, Le, ie, centers, radii, areas, target,
              eps, skip_min, safety, max_steps, overstep, gradient_termination, lipschitz):  # pragma: no cover
    k = origins.shape[0]
    t_hit = np.full(k, np.inf)
    reason = np.full(k, _TMAX, dtype=np.int64)
    steps = np.zeros(k, dtype=np.int64)
    shift = FOUR_PI * safety
    for i in numba.prange(k):
        lv = np.empty(P.shape[0])
        lz = np.empty(Zc.shape[0])
        t = T0[i]
        if not t <= T1[i]:
            continue
        rprev = 0.0
        spec = False
        n = 0
        while True:
            if n >= max_steps:
                reason[i] = _MAX_STEPS
                break
            te = t + 0.75 * rprev if spec else t
            x0 = origins[i, 0] + te * directions[i, 0]
            x1 = origins[i, 1] + te * directions[i, 1]
            x2 = origins[i, 2] + te * directions[i, 2]
            n += 1
            rho = _skip(x0, x1, x2, centers, radii, areas, target)
            need = max(skip_min, 0.75 * rprev) if spec else skip_min
            evaluated = False
            gap = np.inf
            R = np.inf
            val = 0.0
            g0 = np.inf
            if rho < need:
                evaluated = True
                om, R, g0 = _value_radius(x0, x1, x2, P, ia, ib, Zc, comp, m, Le, ie, lv, lz)
                val = (om - TWO_PI) % FOUR_PI
                s = min(_s3((val + shift) / shift), _s3((val + shift) / (FOUR_PI + shift)))
                rho = max(rho, R * s)
                gap = min(val, FOUR_PI - val)
                if lipschitz:
                    rho = max(rho, _lipschitz_step(R, gap, g0))
            if spec and rho < 0.75 * rprev:
                spec = False  # the speculative ball does not cover back: evaluate at t
                continue
            t = te
            if evaluated:
                stop = False
                if gradient_termination:
                    # |∇Ω(x)| <= 3(val + 4πk)/R (Harnack) and <= G0 (Biot–Savart): below either, no stop
                    bound = 3.0 * (val + shift) / R
                    if lipschitz:
                        bound = min(bound, g0)
                    cap = eps * bound * GRADIENT_BOUND_MARGIN if R > 0.0 else np.inf
                    if gap <= cap:
                        stop = gap <= eps * _gradient_norm(x0, x1, x2, P, ia, ib, m, lv)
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
            # Lipschitz radii shrink geometrically towards a level, where a speculation would
            # mostly be rejected: speculate only while the steps shrink by less than 0.75
            spec = overstep and (not lipschitz or rho >= 0.75 * rprev)
            rprev = rho
        steps[i] = n
    return t_hit, reason, steps


_march_par = numba.njit(parallel=True, cache=True)(_march_py)
_march_ser = numba.njit(parallel=False, cache=True)(_march_py)
PARALLEL_MIN = 64
"""Fewer rays than this are marched on one thread."""


def march_fill(fn, origins, directions, t0, t1, *, eps, skip_min, safety, max_steps, overstep, gradient_termination,
               lipschitz=True, rng_seed=0):
    """Trace rays (k,) on [t0, t1] to Ω ≡ 2π (mod 4π) of a FillSolidAngle ``fn``.

    ``lipschitz=False`` gives the Harnack-only march (area-bound skips and Harnack steps).

    Returns
    -------
    t : (k,) float64 (inf = no hit), reason : (k,) int64, steps : (k,) int64
    """
    b = fn.boundary
    k = len(origins)
    if b.n_edges == 0 or k == 0:
        return np.full(k, np.inf), np.full(k, _TMAX, dtype=np.int64), np.zeros(k, dtype=np.int64)
    # expensive rays cluster in space (near hole rims); shuffling balances the threads' chunks
    perm = np.random.default_rng(rng_seed).permutation(k)
    run = _march_par if k >= PARALLEL_MIN else _march_ser
    t, reason, steps = run(
        np.ascontiguousarray(origins[perm]), np.ascontiguousarray(directions[perm]),
        np.ascontiguousarray(t0[perm], dtype=np.float64), np.ascontiguousarray(t1[perm], dtype=np.float64),
        fn._P, fn._ia, fn._ib, fn._Zc, fn._comp, fn._m, fn._L, fn._inv_L2,
        np.ascontiguousarray(b.centers), np.ascontiguousarray(b.radii), np.ascontiguousarray(b.areas),
        fn.skip_target, float(eps), float(skip_min), float(safety), int(max_steps), bool(overstep),
        bool(gradient_termination), bool(lipschitz),
    )
    out_t, out_r, out_s = np.empty_like(t), np.empty_like(reason), np.empty_like(steps)
    out_t[perm], out_r[perm], out_s[perm] = t, reason, steps
    return out_t, out_r, out_s


def _points_py(Q, P, ia, ib, Zc, comp, m, Le, ie):  # pragma: no cover - compiled
    """Per point: Ω (mod 4π up to 4π·integer), R, the Lipschitz radius and G0, as the march computes them."""
    k = Q.shape[0]
    om = np.zeros(k)
    R = np.zeros(k)
    r = np.zeros(k)
    g = np.zeros(k)
    for i in numba.prange(k):
        lv = np.empty(P.shape[0])
        lz = np.empty(Zc.shape[0])
        o, d, g0 = _value_radius(Q[i, 0], Q[i, 1], Q[i, 2], P, ia, ib, Zc, comp, m, Le, ie, lv, lz)
        val = (o - TWO_PI) % FOUR_PI
        om[i], R[i], g[i] = o, d, g0
        r[i] = _lipschitz_step(d, min(val, FOUR_PI - val), g0)
    return om, R, r, g


_points_par = numba.njit(parallel=True, cache=True)(_points_py)
_points_ser = numba.njit(parallel=False, cache=True)(_points_py)


def fill_points(fn, X):
    """Ω (k,), the distance R (k,), the Lipschitz radius (k,) and G0 >= |∇Ω| (k,) at points X (k, 3).

    The same numbers as the compiled march (bit for bit); Ω is reduced mod 4π
    by the caller. ``fn`` is a FillSolidAngle with at least one edge.
    """
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 3)
    run = _points_par if len(X) >= 1024 else _points_ser
    return run(X, fn._P, fn._ia, fn._ib, fn._Zc, fn._comp, fn._m, fn._L, fn._inv_L2)
