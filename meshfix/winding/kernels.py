"""The compiled kernels of the angle-valued winding number: cone factors, phase, distances, slopes.

Ω_C, the solid angle of a boundary's cones (:mod:`meshfix.winding.angle_valued`, DESIGN.md §3), mod 4π is
twice the argument of a product of one complex factor per edge (Van Oosterom and Strackee 1983);
its gradient is the Biot–Savart integral over the edges. Each kernel here exists once and is
inlined (``inline="always"``) by the parallel loops of :mod:`meshfix.winding.angle_valued`,
:mod:`meshfix.winding.edge_tree`, :mod:`meshfix.trace.far_field` and
:mod:`meshfix.trace.march_kernel`, which compile it with their own fastmath flags.

The per-edge arithmetic (a cone factor, a Biot–Savart term, the complex products of the phase,
mod 4π) is written once, elementwise, in :mod:`meshfix.winding.edge_terms`, which numpy calls on
arrays for small batches; this module compiles those same functions for its loops
(:func:`_compiled`: ``select`` becomes ``a if c else b``), so both paths give the same figures
bit for bit.

Edge rows ``S`` are :attr:`meshfix.winding.angle_valued.Boundary._soa`: (11, k) float64, rows A (3), B (3),
Z (3, the cone apex), L (edge length), 1/L². numba caches a kernel with its caller's file: after
editing this file or :mod:`meshfix.winding.edge_terms` delete the ``__pycache__`` of the callers.
"""

from __future__ import annotations

import types

import numpy as np

from meshfix.jit import njit
from meshfix.winding import edge_terms

CHUNK = 256
"""Points per task of the parallel kernels (each task allocates its scratch once)."""

PRODUCT_BLOCK = 256
"""Edges per block of the phase product; each of its 4 chains is rescaled after a block."""


def _compiled(fn, calls):
    """``fn`` of :mod:`meshfix.winding.edge_terms` compiled into each caller's loop
    (``inline="always"``): the same code object, with the functions it calls bound to their
    compiled versions in ``calls``. So its arithmetic is written once, and inlining it fires no
    compile of its own (:class:`meshfix.kernels.count_compiles`)."""
    scope = dict(fn.__globals__)
    scope.update(calls)
    twin = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__, fn.__closure__)
    twin.__module__, twin.__qualname__, twin.__doc__ = fn.__module__, fn.__qualname__, fn.__doc__
    out = njit(cache=True, inline="always")(twin)
    calls[fn.__name__] = out
    return out


@njit(cache=True, inline="always")
def _select(c, a, b):  # pragma: no cover - compiled
    """:func:`meshfix.winding.edge_terms.select` on scalars."""
    return a if c else b


_CALLS = {"select": _select}
factor_ok = _compiled(edge_terms.factor_ok, _CALLS)
cone_factor = _compiled(edge_terms.cone_factor, _CALLS)
own_angle = _compiled(edge_terms.own_angle, _CALLS)
cmul = _compiled(edge_terms.cmul, _CALLS)
rescale = _compiled(edge_terms.rescale, _CALLS)
chains_angle = _compiled(edge_terms.chains_angle, _CALLS)
mod_4pi = _compiled(edge_terms.mod_4pi, _CALLS)
biot_savart_term = _compiled(edge_terms.biot_savart_term, _CALLS)


@njit(cache=True, inline="always")
def segment_d2(x0, x1, x2, ax, ay, az, bx, by, bz, inv_l2):  # pragma: no cover - compiled
    """Squared distance from x to the segment from a to b (1/|b − a|² given)."""
    a0, a1, a2 = ax - x0, ay - x1, az - x2
    e0, e1, e2 = bx - ax, by - ay, bz - az
    u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * inv_l2))
    p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
    return p0 * p0 + p1 * p1 + p2 * p2


@njit(cache=True, inline="always")
def cone_factors(x0, x1, x2, S, m, lo, hi, D, X, U, W, o):  # pragma: no cover - compiled
    """The factors of the cone triangles of edges ``lo:hi`` of S at x, written from row ``o`` on
    (edge e into ``o + e − lo``): D, X get (y_e, x_e) with Ω_tri(a_e, b_e, z_e) = 2·atan2(y_e, x_e)
    (Van Oosterom and Strackee 1983); U + i·W gets (x_e + i·m_e·y_e) scaled by the positive
    1/(|x_e| + |y_e|), which keeps its argument, or 1 where that edge takes its own atan2
    (|m_e| ≠ 1, or |x_e| + |y_e| below FACTOR_MIN or inf). An elementwise loop, which LLVM
    vectorizes. Returns the number of edges left to their own atan2 (:func:`own_angles`)."""
    Ax, Ay, Az, Bx, By, Bz, Zx, Zy, Zz = S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7], S[8]
    own = 0
    for e in range(lo, hi):
        j = o + e - lo
        D[j], X[j], U[j], W[j], ok = cone_factor(Ax[e] - x0, Ay[e] - x1, Az[e] - x2, Bx[e] - x0, By[e] - x1,
                                                 Bz[e] - x2, Zx[e] - x0, Zy[e] - x1, Zz[e] - x2, m[e])
        own += 0 if ok else 1
    return own


@njit(cache=True, inline="always")
def own_angles(D, X, m, lo, hi, o):  # pragma: no cover - compiled
    """Σ m_e·2·atan2(y_e, x_e) over the edges ``lo:hi`` that :func:`cone_factors` (same ``o``)
    left out of the product."""
    extra = 0.0
    for e in range(lo, hi):
        j = o + e - lo
        if not factor_ok(m[e], abs(X[j]) + abs(D[j])):
            extra += own_angle(D[j], X[j], m[e])
    return extra


@njit(cache=True, inline="always")
def product_angle(U, W, k):  # pragma: no cover - compiled
    """2·arg Π_{e < k} (U_e + i·W_e), in (−2π, 2π]. Each normalized factor has modulus in
    [1/√2, 1], so a chain of PRODUCT_BLOCK/4 of them stays above 2^-32 before it is rescaled."""
    r0, i0, r1, i1, r2, i2, r3, i3 = 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0
    for start in range(0, k, PRODUCT_BLOCK):
        stop = min(k, start + PRODUCT_BLOCK)
        e = start
        while e + 4 <= stop:  # four independent chains
            r0, i0 = cmul(r0, i0, U[e], W[e])
            r1, i1 = cmul(r1, i1, U[e + 1], W[e + 1])
            r2, i2 = cmul(r2, i2, U[e + 2], W[e + 2])
            r3, i3 = cmul(r3, i3, U[e + 3], W[e + 3])
            e += 4
        while e < stop:
            r0, i0 = cmul(r0, i0, U[e], W[e])
            e += 1
        r0, i0 = rescale(r0, i0)
        r1, i1 = rescale(r1, i1)
        r2, i2 = rescale(r2, i2)
        r3, i3 = rescale(r3, i3)
    return chains_angle(r0, i0, r1, i1, r2, i2, r3, i3)


@njit(cache=True, inline="always")
def cone_triangles(x0, x1, x2, S, m, D, X, U, W):  # pragma: no cover - compiled
    """:func:`cone_factors` over every edge of S."""
    return cone_factors(x0, x1, x2, S, m, 0, S.shape[1], D, X, U, W, 0)


@njit(cache=True, inline="always")
def phase(D, X, U, W, m, own):  # pragma: no cover - compiled
    """Ω_C mod 4π from :func:`cone_triangles`: twice the argument of Π_e (U_e + i·W_e), plus the
    ``own`` edges' m_e·2·atan2(y_e, x_e)."""
    k = D.shape[0]
    extra = own_angles(D, X, m, 0, k, 0) if own else 0.0
    return mod_4pi(product_angle(U, W, k) + extra)


@njit(cache=True, inline="always")
def segment_distances(x0, x1, x2, S, lo, hi, d2, o):  # pragma: no cover - compiled
    """Squared distance from x to the edges (segments) ``lo:hi`` of S into ``d2[o + e − lo]``
    (elementwise); returns their minimum."""
    Ax, Ay, Az, Bx, By, Bz, inv_l2 = S[0], S[1], S[2], S[3], S[4], S[5], S[10]
    best = np.inf
    for e in range(lo, hi):
        q = segment_d2(x0, x1, x2, Ax[e], Ay[e], Az[e], Bx[e], By[e], Bz[e], inv_l2[e])
        d2[o + e - lo] = q
        best = min(best, q)
    return best


@njit(cache=True, inline="always")
def edge_distances(x0, x1, x2, S, d2):  # pragma: no cover - compiled
    """Squared distance from x to each edge (segment) of S into d2 (elementwise)."""
    segment_distances(x0, x1, x2, S, 0, S.shape[1], d2, 0)


@njit(cache=True, inline="always")
def segment_slopes(x0, x1, x2, r, T, lo, hi, G):  # pragma: no cover - compiled
    """|m|·min(L/g², 2/g), g = d − r, for the segments ``lo:hi`` of a SlopeChain into
    ``G[e − lo]`` (elementwise; inf where the ball reaches a segment)."""
    Ax, Ay, Az, Bx, By, Bz, L, inv_l2, am = T[0], T[1], T[2], T[3], T[4], T[5], T[6], T[7], T[8]
    for e in range(lo, hi):
        g = np.sqrt(segment_d2(x0, x1, x2, Ax[e], Ay[e], Az[e], Bx[e], By[e], Bz[e], inv_l2[e])) - r
        # L/g² is the smaller of the two while L <= 2g; a ball reaching the segment gets no bound
        t = L[e] / (g * g) if L[e] <= 2.0 * g else 2.0 / g
        G[e - lo] = am[e] * t if g > 0.0 else np.inf


@njit(cache=True, inline="always")
def sliver_slopes(x0, x1, x2, r, SL, lo, hi, H):  # pragma: no cover - compiled
    """2|m|A/g³ + 2|m|δ/g², g = d − δ − r, for the slivers ``lo:hi`` of a SlopeChain into
    ``H[e − lo]`` (elementwise)."""
    Ax, Ay, Az, Bx, By, Bz, inv_l2, delta = SL[0], SL[1], SL[2], SL[3], SL[4], SL[5], SL[6], SL[7]
    w, wc = SL[8], SL[9]
    for e in range(lo, hi):
        g = np.sqrt(segment_d2(x0, x1, x2, Ax[e], Ay[e], Az[e], Bx[e], By[e], Bz[e], inv_l2[e])) - delta[e] - r
        H[e - lo] = (w[e] / g + wc[e]) / (g * g) if g > 0.0 else np.inf


@njit(cache=True, inline="always")
def slope_sum(x0, x1, x2, r, T, t_lo, t_hi, SL, s_lo, s_hi, G):  # pragma: no cover - compiled
    """The slope bound of the segments ``t_lo:t_hi`` and slivers ``s_lo:s_hi`` of a SlopeChain on
    B(x, r) (module docstring, "Slope bound"), with G as scratch."""
    segment_slopes(x0, x1, x2, r, T, t_lo, t_hi, G)
    total = 0.0
    for e in range(t_hi - t_lo):
        total += G[e]
    if s_hi > s_lo:
        sliver_slopes(x0, x1, x2, r, SL, s_lo, s_hi, G)
        for e in range(s_hi - s_lo):
            total += G[e]
    return total


@njit(cache=True, inline="always")
def biot_savart(x0, x1, x2, S, m, lo, hi, g0, g1, g2):  # pragma: no cover - compiled
    """(g0, g1, g2) plus ∇Ω at x by Biot–Savart over the edges ``lo:hi`` of S, added in edge order.

    For the edge from a to b with multiplicity m, v = a − x, w = b − x: the term is
    m·(|v| + |w|)/(|v||w|(|v||w| + v·w))·(v × w), 0 where the denominator vanishes (x on the
    edge). Passing the running sums keeps one summation order across several edge ranges.
    """
    for e in range(lo, hi):
        t0, t1, t2 = biot_savart_term(S[0, e] - x0, S[1, e] - x1, S[2, e] - x2, S[3, e] - x0, S[4, e] - x1,
                                      S[5, e] - x2, m[e])
        g0 += t0
        g1 += t1
        g2 += t2
    return g0, g1, g2
