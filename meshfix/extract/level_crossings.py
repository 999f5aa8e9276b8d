"""Exact crossings of w = 1/2 along the sign-changing grid edges (DESIGN.md §4, step 3).

Along an axis-aligned grid edge, w changes by ±1 at each face it crosses (the
sign is the face's orientation against the edge) and continuously elsewhere.
Writing K(t) = floor(w(t) − 1/2), the corner value and the ordered face
crossings decide where K passes from −1 to 0:

- on an edge that a certificate clears of fill surfaces, w never crosses a
  half-integer continuously, so K changes only at faces and no winding-number
  query is needed at all;
- elsewhere the continuous part of w is the lift of Ω mod 4π (which faces do
  not disturb), sampled along the edge; a sign change between two samples is
  a fill crossing, bracketed and then refined on Ω.

Face crossings are computed in float64 by exact 2-D orientation tests in the
plane across the edge's axis. An edge whose crossings do not reproduce the
label at its far end (it grazes an edge or vertex of the mesh) is reported as
ambiguous and keeps marching cubes' interpolated position.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.threads import solid_angle
from meshfix.jit import njit

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi

FILL_SAMPLES = 9
"""Points per edge (ends included) at which Ω is sampled to lift it along a fill edge."""

FILL_SAMPLES_RETRY = 129
"""Points per edge for the fill edges whose coarse lift was not trusted."""

W_TOL = 1e-12
"""A fill crossing is accepted where |w - 1/2| is below this."""

BISECT_ITERS = 30
"""Most regula-falsi steps on a fill bracket (it usually stops at 1e-12 of a cell after ~8)."""

MAX_LIFT_STEP = np.pi
"""A lift whose samples differ by more than this is not trusted (the edge passes near ∂M)."""


@njit(cache=True)
def _edge_hits(P0, axis, h, rank, cell_ptr, cell_faces, T, off, t_out, s_out, write):  # pragma: no cover
    """Face crossings of the segments P0 + t·h·e_axis, t ∈ [0, 1]; two passes (count, write)."""
    k = P0.shape[0]
    counts = np.zeros(k, np.int64)
    grazing = np.zeros(k, np.bool_)
    for v in range(k):
        d = axis[v]
        u = (d + 1) % 3
        w = (d + 2) % 3
        qu, qv, qd = P0[v, u], P0[v, w], P0[v, d]
        r = rank[v]
        n = 0
        for e in range(cell_ptr[r], cell_ptr[r + 1]):
            f = cell_faces[e]
            au, av, ad = T[f, 0, u], T[f, 0, w], T[f, 0, d]
            bu, bv, bd = T[f, 1, u], T[f, 1, w], T[f, 1, d]
            cu, cv, cd = T[f, 2, u], T[f, 2, w], T[f, 2, d]
            s0 = (bu - qu) * (cv - qv) - (bv - qv) * (cu - qu)  # weight of a
            s1 = (cu - qu) * (av - qv) - (cv - qv) * (au - qu)  # weight of b
            s2 = (au - qu) * (bv - qv) - (av - qv) * (bu - qu)  # weight of c
            tot = s0 + s1 + s2
            if tot == 0.0:
                continue  # the face is parallel to the edge: it is never crossed
            if (s0 < 0.0 or s1 < 0.0 or s2 < 0.0) and (s0 > 0.0 or s1 > 0.0 or s2 > 0.0):
                continue
            x = (s0 * ad + s1 * bd + s2 * cd) / tot
            t = (x - qd) / h
            if t < 0.0 or t > 1.0:
                continue
            if s0 == 0.0 or s1 == 0.0 or s2 == 0.0 or t == 0.0 or t == 1.0:
                grazing[v] = True
            if write:
                t_out[off[v] + n] = t
                # moving along +axis through a face whose normal points +axis leaves the inside
                s_out[off[v] + n] = -1 if tot > 0.0 else 1
            n += 1
        counts[v] = n
    return counts, grazing


def edge_hits(P0, axis, h, rank, cell_ptr, cell_faces, T):
    """Face crossings along each edge, as CSR ``(off, t, s, grazing)``.

    Parameters
    ----------
    P0 : (k, 3) float64
        Start corner of each edge (its lower end along ``axis``).
    axis : (k,) int64
    h : float
        Edge length.
    rank : (k,) int64
        Row of an active cell adjacent to the edge in the cell→face CSR.
    cell_ptr, cell_faces : int64 arrays
        Faces overlapping each active cell.
    T : (m, 3, 3) float64
        Triangle corners.

    Returns
    -------
    off : (k+1,) int64
    t : (p,) float64
        Crossing parameters in [0, 1], sorted within each edge.
    s : (p,) int64
        Jump of w at each crossing (+1 entering, −1 leaving).
    grazing : (k,) bool
        The edge touches a face's edge or vertex, or crosses at a corner.
    """
    counts, _ = _edge_hits(P0, axis, h, rank, cell_ptr, cell_faces, T,
                           np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64), False)
    off = np.zeros(len(P0) + 1, np.int64)
    np.cumsum(counts, out=off[1:])
    t = np.empty(off[-1])
    s = np.empty(off[-1], np.int64)
    _, grazing = _edge_hits(P0, axis, h, rank, cell_ptr, cell_faces, T, off, t, s, True)
    _sort_segments(off, t, s)
    return off, t, s, grazing


@njit(cache=True)
def _sort_segments(off, t, s):  # pragma: no cover - compiled
    for v in range(len(off) - 1):
        a, b = off[v], off[v + 1]
        if b - a > 1:
            order = np.argsort(t[a:b], kind="mergesort")
            t[a:b] = t[a:b][order]
            s[a:b] = s[a:b][order]


@njit(cache=True)
def face_straddle(off, t, s, w0, w1):  # pragma: no cover - compiled
    """On fill-free edges: the first face crossing where floor(w − 1/2) passes between −1 and 0.

    Returns (k,) float64 t, or −1 where the crossings do not reproduce the far label.
    """
    k = len(w0)
    out = -np.ones(k)
    for v in range(k):
        K = np.floor(w0[v] - 0.5)
        first = -1.0
        for e in range(off[v], off[v + 1]):
            K2 = K + s[e]
            if first < 0.0 and (K < 0.0) != (K2 < 0.0):
                first = t[e]
            K = K2
        if K == np.floor(w1[v] - 0.5) and first >= 0.0:
            out[v] = first
    return out


@njit(cache=True)
def fill_brackets(off, t, s, w0, w1, ns, Om, max_step):  # pragma: no cover - compiled
    """On fill edges: locate the first crossing of w = 1/2 from Ω samples and face jumps.

    The samples of edge v are ``ns`` uniform points followed by its face crossings;
    ``Om[v]`` holds Ω mod 4π at them in that order. An edge whose lift changes by more
    than ``max_step`` between samples is left unresolved (to be sampled finer).

    Returns
    -------
    mode : (k,) int64
        0: face crossing at ``t_lo``; 1: fill crossing in [t_lo, t_hi]; −1: unresolved.
    t_lo, t_hi, om_lo, lift_lo, base : (k,) float64
        The bracket, Ω and its lift at t_lo, and ``base`` with w = base + lift/4π on it.
    """
    k = len(w0)
    mode = -np.ones(k, np.int64)
    t_lo = np.zeros(k)
    t_hi = np.zeros(k)
    om_lo = np.zeros(k)
    lift_lo = np.zeros(k)
    base = np.zeros(k)
    for v in range(k):
        nf = off[v + 1] - off[v]
        n = ns + nf
        ts = np.empty(n)
        jump = np.zeros(n, np.int64)
        for i in range(ns):
            ts[i] = i / (ns - 1.0)
        for i in range(nf):
            ts[ns + i] = t[off[v] + i]
            jump[ns + i] = s[off[v] + i]
        om = np.empty(n)
        for i in range(n):
            om[i] = Om_get(Om, v, i, ns, off)
        order = np.argsort(ts, kind="mergesort")
        lift = np.empty(n)
        prev_om = om[order[0]]
        lift[0] = prev_om
        bad = False
        for q in range(1, n):
            cur = om[order[q]]
            d = cur - prev_om
            d -= FOUR_PI * np.floor((d + TWO_PI) / FOUR_PI)
            if abs(d) > max_step:
                bad = True
            lift[q] = lift[q - 1] + d
            prev_om = cur
        if bad:
            continue
        # walk the events: g_left / g_right of w − 1/2 at each, in order
        w_start = w0[v]
        cum = 0.0
        found = False
        g_prev = w_start - 0.5
        for q in range(n):
            i = order[q]
            wc = w_start + (lift[q] - lift[0]) / FOUR_PI + cum
            g_left = wc - 0.5
            if q > 0 and (g_prev < 0.0) != (g_left < 0.0) and not found:
                mode[v] = 1
                t_lo[v] = ts[order[q - 1]]
                t_hi[v] = ts[i]
                om_lo[v] = om[order[q - 1]]
                lift_lo[v] = lift[q - 1]
                base[v] = w_start - lift[0] / FOUR_PI + cum
                found = True
            cum += jump[i]
            g_right = g_left + jump[i]
            if (g_left < 0.0) != (g_right < 0.0) and not found:
                mode[v] = 0
                t_lo[v] = ts[i]
                found = True
            g_prev = g_right
        w_end = w_start + (lift[n - 1] - lift[0]) / FOUR_PI + cum
        if abs(w_end - w1[v]) > 0.25:
            mode[v] = -1
    return mode, t_lo, t_hi, om_lo, lift_lo, base


@njit(cache=True)
def Om_get(Om, v, i, ns, off):  # pragma: no cover - compiled
    """Ω sample i of edge v in the flat array laid out as ns·v + off[v] + i."""
    return Om[ns * v + off[v] + i]


def fill_sample_points(P0, axis, h, off, t, ns=FILL_SAMPLES):
    """(Σ (ns + crossings), 3) sample positions, laid out as :func:`Om_get` reads them."""
    k = len(P0)
    counts = ns + np.diff(off)
    start = np.zeros(k + 1, np.int64)
    np.cumsum(counts, out=start[1:])
    tt = np.empty(start[-1])
    owner = np.repeat(np.arange(k), counts)
    local = np.arange(start[-1]) - start[owner]
    uniform = local < ns
    tt[uniform] = local[uniform] / (ns - 1.0)
    tt[~uniform] = t[off[owner[~uniform]] + local[~uniform] - ns]
    X = P0[owner].copy()
    X[np.arange(len(X)), axis[owner]] += h * tt
    return X


def bisect_fill(boundary, P0, axis, h, t_lo, t_hi, om_lo, lift_lo, base, *, iters=BISECT_ITERS):
    """Refine fill brackets where w = base + lift(Ω)/4π crosses 1/2; returns (k,) t.

    Illinois regula falsi on the bracket: it keeps the sign change and converges
    superlinearly; an edge stops when |w − 1/2| < :data:`W_TOL` or after ``iters`` steps.
    Every value is the exact Ω of :meth:`Boundary.solid_angle`; at ``t_lo`` it is ``om_lo``
    itself (the bracket's sample, at the same point), so w there needs no new query.
    (Steering the first steps by the near/far Ω of :mod:`meshfix.winding.edge_tree`, with each
    sign certified against its remainder, saved under 2% of the queries on spot with 50 hole
    centres at N = 256: the first regula-falsi step already lands within the remainder of the
    root.)
    """
    t_lo, t_hi = t_lo.copy(), t_hi.copy()
    om_ref, lift_ref = om_lo.copy(), lift_lo.copy()

    def g(t, idx):
        X = P0[idx].copy()
        X[np.arange(len(idx)), axis[idx]] += h * t
        d = solid_angle(boundary, X) - om_ref[idx]
        d -= FOUR_PI * np.floor((d + TWO_PI) / FOUR_PI)
        return base[idx] + (lift_ref[idx] + d) / FOUR_PI - 0.5

    all_idx = np.arange(len(P0))
    g_lo, g_hi = base + lift_ref / FOUR_PI - 0.5, g(t_hi, all_idx)
    side = np.zeros(len(P0), np.int64)
    t = 0.5 * (t_lo + t_hi)
    live = np.flatnonzero(t_hi > t_lo)
    for _ in range(iters):
        if not len(live):
            break
        a, b, ga, gb = t_lo[live], t_hi[live], g_lo[live], g_hi[live]
        denom = gb - ga
        tm = np.where(denom != 0, (a * gb - b * ga) / np.where(denom == 0, 1, denom), 0.5 * (a + b))
        tm = np.clip(tm, a, b)
        gm = g(tm, live)
        t[live] = tm
        left = (gm < 0) == (ga < 0)  # the root is in [tm, b]
        sd = side[live]
        gb = np.where(left & (sd == 1), 0.5 * gb, gb)  # Illinois: damp the end that stays
        ga = np.where(~left & (sd == -1), 0.5 * ga, ga)
        t_lo[live] = np.where(left, tm, a)
        t_hi[live] = np.where(left, b, tm)
        g_lo[live] = np.where(left, gm, ga)
        g_hi[live] = np.where(left, gb, gm)
        side[live] = np.where(left, 1, -1)
        live = live[(np.abs(gm) >= W_TOL) & (t_hi[live] - t_lo[live] > 1e-15)]
    return t
