"""Compiled per-ray Harnack tracing of the solid angle (the hot path of trace_mesh and repair).

The same algorithm as :meth:`meshfix.trace.HarnackTracer.trace` (DESIGN.md
§2–§3: area-bound skips, angle-valued 3D Harnack steps with c = −4πk,
overstepping with fallback, gradient termination with the gradient computed
only where the Harnack bound |∇Ω| <= 3(val + 4πk)/R allows termination), but
as one numba loop per ray. The numpy wavefront pays about a millisecond of
interpreter overhead per iteration, which dominates on the long tails of
rays that converge slowly near hole rims.
"""

from __future__ import annotations

import numba
import numpy as np

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi

# reason codes, as in meshfix.trace.harnack
_LEVEL, _BOUNDARY, _TMAX, _MAX_STEPS = 0, 1, 3, 5


@numba.njit(cache=True, inline="always")
def _s3(a):
    return 0.5 * abs(a + 2.0 - np.sqrt(a * a + 8.0 * a))


@numba.njit(cache=True)
def _value_radius(x0, x1, x2, P, ia, ib, Zc, comp, m, lv, lz):
    for v in range(P.shape[0]):
        a0, a1, a2 = P[v, 0] - x0, P[v, 1] - x1, P[v, 2] - x2
        lv[v] = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    for c in range(Zc.shape[0]):
        a0, a1, a2 = Zc[c, 0] - x0, Zc[c, 1] - x1, Zc[c, 2] - x2
        lz[c] = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    s = 0.0
    d2min = np.inf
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
        s += m[e] * 2.0 * np.arctan2(det, la * lb * lc + ab * lc + bc * la + ca * lb)
        e0, e1, e2 = b0 - a0, b1 - a1, b2 - a2
        ee = e0 * e0 + e1 * e1 + e2 * e2
        u = 0.0
        if ee > 0.0:
            u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) / ee))
        p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
        d2min = min(d2min, p0 * p0 + p1 * p1 + p2 * p2)
    return s, np.sqrt(d2min)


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


def _march_py(origins, directions, T0, T1, P, ia, ib, Zc, comp, m, centers, radii, areas, target,
              eps, skip_min, safety, max_steps, overstep, gradient_termination):  # pragma: no cover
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
            if rho < need:
                evaluated = True
                om, R = _value_radius(x0, x1, x2, P, ia, ib, Zc, comp, m, lv, lz)
                val = (om - TWO_PI) % FOUR_PI
                s = min(_s3((val + shift) / shift), _s3((val + shift) / (FOUR_PI + shift)))
                rho = max(rho, R * s)
                gap = min(val, FOUR_PI - val)
            if spec and rho < 0.75 * rprev:
                spec = False  # the speculative ball does not cover back: evaluate at t
                continue
            t = te
            if evaluated:
                stop = False
                if gradient_termination:
                    cap = eps * 3.0 * (val + shift) / R * (1.0 + 1e-6) if R > 0.0 else np.inf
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
            rprev = rho
            spec = overstep
        steps[i] = n
    return t_hit, reason, steps


_march_par = numba.njit(parallel=True, cache=True)(_march_py)
_march_ser = numba.njit(parallel=False, cache=True)(_march_py)
PARALLEL_MIN = 64
"""Fewer rays than this are marched on one thread."""


def march_fill(fn, origins, directions, t0, t1, *, eps, skip_min, safety, max_steps, overstep, gradient_termination,
               rng_seed=0):
    """Trace rays (k,) on [t0, t1] to Ω ≡ 2π (mod 4π) of a FillSolidAngle ``fn``.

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
        fn._P, fn._ia, fn._ib, fn._Zc, fn._comp, np.ascontiguousarray(b.m, dtype=np.float64),
        np.ascontiguousarray(b.centers), np.ascontiguousarray(b.radii), np.ascontiguousarray(b.areas),
        fn.skip_target, float(eps), float(skip_min), float(safety), int(max_steps), bool(overstep),
        bool(gradient_termination),
    )
    out_t, out_r, out_s = np.empty_like(t), np.empty_like(reason), np.empty_like(steps)
    out_t[perm], out_r[perm], out_s[perm] = t, reason, steps
    return out_t, out_r, out_s
