"""The per-edge arithmetic of Ω and ∇Ω, written once for scalars and for numpy arrays.

Each function here is elementwise: called on floats it is the body of the compiled loops of
:mod:`meshfix.winding.kernels`, which wraps it with ``meshfix.jit.njit(inline="always")``, so that it
compiles inside them with their flags; called on numpy arrays (broadcast against each other) it
is the numpy path of small batches (:mod:`meshfix.winding.angle_valued`: no compile on a first
run, issue 19). The same operations in the same order either way, so the two paths give the same
figures bit for bit. This module does not import numba.

The one construct the two do not share is a selection: :func:`select` is ``np.where`` here, and
``a if c else b`` in compiled code (:mod:`meshfix.winding.kernels` compiles these functions with
that one in its place). A division
that a selection guards divides by ``select(c, t, 1.0)``, so that neither path divides by zero.
"""

from __future__ import annotations

import numpy as np

FOUR_PI = 4.0 * np.pi

FACTOR_MIN = 2.0**-1000
"""Factors with |x| + |y| below this take their own atan2 (1/(|x| + |y|) would overflow)."""


def select(c, a, b):
    """``a`` where ``c``, else ``b`` (elementwise)."""
    return np.where(c, a, b)


def factor_ok(m, t):
    """Whether an edge's factor goes into the phase product: |m| = 1 and FACTOR_MIN < |x| + |y| = t < inf."""
    return ((m == 1.0) | (m == -1.0)) & (FACTOR_MIN < t) & (t < np.inf)


def cone_factor(a0, a1, a2, b0, b1, b2, c0, c1, c2, m):
    """The factor of one cone triangle (a, b, c), corners relative to x, multiplicity m.

    Returns (y, x, u, w, ok): Ω_tri(a, b, c) = 2·atan2(y, x) (Van Oosterom and Strackee 1983);
    u + i·w is x + i·m·y scaled by the positive 1/(|x| + |y|), which keeps its argument, or 1
    where the edge takes its own atan2 (not ``ok``, :func:`factor_ok`).
    """
    la = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    lb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    lc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    ab = a0 * b0 + a1 * b1 + a2 * b2
    bc = b0 * c0 + b1 * c1 + b2 * c2
    ca = c0 * a0 + c1 * a1 + c2 * a2
    xr = la * lb * lc + ab * lc + bc * la + ca * lb
    t = abs(xr) + abs(det)
    ok = factor_ok(m, t)
    s = 1.0 / select(ok, t, 1.0)
    return det, xr, select(ok, xr * s, 1.0), select(ok, det * m * s, 0.0), ok


def own_angle(y, x, m):
    """m·2·atan2(y, x): the angle of an edge left out of the product (atan2(0, 0) = 0: nothing)."""
    return m * 2.0 * np.arctan2(y, x)


def cmul(r, i, u, w):
    """(r + i·I)(u + w·I) as (real, imaginary)."""
    return r * u - i * w, r * w + i * u


def rescale(r, i):
    """r + i·I divided by the positive |r| + |i|, which keeps its argument."""
    s = 1.0 / (abs(r) + abs(i))
    return r * s, i * s


def chains_angle(r0, i0, r1, i1, r2, i2, r3, i3):
    """2·arg of the product of the four chains of the phase product, in (−2π, 2π]."""
    ar, ai = cmul(r0, i0, r1, i1)
    br, bi = cmul(r2, i2, r3, i3)
    x, y = cmul(ar, ai, br, bi)
    return 2.0 * np.arctan2(y, x)


def mod_4pi(x):
    """x mod 4π in [0, 4π): a tiny negative x would round to 4π itself."""
    y = x % FOUR_PI
    return select(y >= FOUR_PI, 0.0, y)


def biot_savart_term(v0, v1, v2, w0, w1, w2, m):
    """The Biot–Savart term of ∇Ω of the edge from a to b (multiplicity m), v = a − x, w = b − x.

    m·(|v| + |w|)/(|v||w|(|v||w| + v·w))·(v × w) as 3 components, 0 where the denominator
    vanishes (x on the edge).
    """
    a = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    b = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    den = a * b * (a * b + v0 * w0 + v1 * w1 + v2 * w2)
    pos = den > 0.0
    k = select(pos, m * (a + b) / select(pos, den, 1.0), 0.0)
    return k * (v1 * w2 - v2 * w1), k * (v2 * w0 - v0 * w2), k * (v0 * w1 - v1 * w0)
