"""The certified step lengths of the tracers: Harnack, Lipschitz and Taylor steps (DESIGN.md §2).

Each step formula exists once, here. The compiled ones are called (and, where marked
``inline="always"``, inlined) by the ray marches of :mod:`meshfix.trace.march_kernel` and
:mod:`meshfix.trace.far_field`; the numpy ones by :mod:`meshfix.trace.harnack`,
:mod:`meshfix.trace.riemann` and :mod:`meshfix.extract.active`. numba caches a compiled step
with the file that inlines it: after editing this file delete the callers' ``__pycache__``.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.jit import njit

FOUR_PI = 4.0 * np.pi

STEP_MARGIN = 1.0 - 1e-6
"""The Lipschitz and Taylor steps are shortened by this factor, a margin against rounding."""


def harnack_fraction_3d(a):
    """The 3D Harnack step as a fraction of the ball radius: s = |a + 2 − √(a² + 8a)| / 2.

    Parameters
    ----------
    a : float or (k,) float64
        ``(f(x) − c) / (f* − c)`` with c a lower bound of the harmonic f on the ball, a > 0.

    Returns
    -------
    s : float or (k,) float64
        In [0, 1): f cannot reach f* within distance s·R of x (Gillespie et al. 2024, eq. 9).

    Example
    -------
    >>> float(harnack_fraction_3d(1.0))
    0.0
    """
    return 0.5 * np.abs(a + 2.0 - np.sqrt(a * a + 8.0 * a))


harnack_fraction_3d_jit = njit(cache=True, inline="always")(harnack_fraction_3d)
""":func:`harnack_fraction_3d` compiled for scalars, inlined into the callers' loops."""


def harnack_step(a, dim: int) -> np.ndarray:
    """Largest safe step as a fraction s = ρ/R of the ball radius.

    Parameters
    ----------
    a : (k,) float64
        ``(f(x) - c) / (f* - c)`` with c a lower bound on the ball; a > 0.
    dim : {2, 3, 4}

    Returns
    -------
    s : (k,) float64
        In [0, 1): f cannot reach f* within distance ``s·R`` of x.

    Example
    -------
    >>> float(harnack_step(np.array([1.0]), 3)[0])
    0.0
    """
    a = np.asarray(a, dtype=np.float64)
    if dim == 2:
        return np.abs(a - 1.0) / (a + 1.0)
    if dim == 3:
        return harnack_fraction_3d(a)
    if dim == 4:
        u = np.cbrt(3.0 * np.sqrt(3.0 * a**3 + 81.0 * a**2) + 27.0 * a)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.abs(u / 3.0 - a / np.where(u > 0, u, 1.0) - 1.0)
        return np.where(u > 0, s, 0.0)
    raise MeshError(f"dim must be 2, 3 or 4, got {dim}")


@njit(cache=True)
def harnack_radius_within(R, val, eps, shift):  # pragma: no cover - compiled
    """Harnack radius for every value within eps of val (:mod:`meshfix.trace.far_field`); 0 if one is a target."""
    lo, hi = val - eps, val + eps
    if not (lo > 0.0 and hi < FOUR_PI and R > 0.0):
        return 0.0
    return R * min(harnack_fraction_3d_jit((lo + shift) / shift), harnack_fraction_3d_jit((hi + shift) / (FOUR_PI + shift)))


@njit(cache=True)
def lipschitz_step_far(R, gap_lo, g0n, f0, q):  # pragma: no cover - compiled
    """fR̃ at the root of fR̃·(G0ₙ/(1 − f)² + F0/(1 − fq)³) = gap_lo, from below (:mod:`meshfix.trace.far_field`)."""
    if not (R > 0.0 and gap_lo > 0.0 and g0n + f0 > 0.0):
        return 0.0
    lo, hi = 0.0, 1.0 - 1e-9
    for _ in range(60):
        f = 0.5 * (lo + hi)
        L = g0n / ((1.0 - f) * (1.0 - f)) + f0 / (1.0 - f * q) ** 3
        if f * R * L <= gap_lo:
            lo = f
        else:
            hi = f
        if hi - lo <= 1e-4 * hi:
            break
    return STEP_MARGIN * lo * R


@njit(cache=True)
def taylor_step_far(R, lo, hi, s_lo, s_hi, h0n, hf, q):  # pragma: no cover - compiled
    """First τ where (lo + s_lo·τ − Mτ²/2) or (hi − s_hi·τ − Mτ²/2) reaches 0, capped at fR̃, best
    over f = 1/8..7/8, M = H0ₙ/(1 − f)³ + HF/(1 − fq)⁴ (:mod:`meshfix.trace.far_field`)."""
    if not (R > 0.0 and h0n + hf > 0.0 and lo > 0.0 and hi > 0.0):
        return 0.0
    best = 0.0
    for i in range(1, 8):
        f = i / 8.0
        M = h0n / (1.0 - f) ** 3 + hf / (1.0 - f * q) ** 4
        q1, q2 = np.sqrt(s_lo * s_lo + 2.0 * M * lo), np.sqrt(s_hi * s_hi + 2.0 * M * hi)
        t1 = (s_lo + q1) / M if s_lo > 0.0 else 2.0 * lo / (q1 - s_lo)
        t2 = (q2 - s_hi) / M if s_hi < 0.0 else 2.0 * hi / (q2 + s_hi)
        best = max(best, min(f * R, t1, t2))
    return STEP_MARGIN * best


@njit(cache=True, error_model="numpy")
def taylor_step(R, val, s, h0):  # pragma: no cover - compiled
    """Largest certified step from the value, the slope s along the ray and H0 (:mod:`meshfix.trace.march_kernel`).

    On B(x, fR) the second derivative along the ray is at most M = H0/(1 − f)³,
    so val + s·τ ∓ M·τ²/2 bounds the value; the step is the first τ where the
    bounds reach 0 or 4π, capped at fR, maximized over a few f.
    """
    # taylor_step_far with no far field: M + 0.0 and the same guards, so the same value bit for bit
    return taylor_step_far(R, val, FOUR_PI - val, s, s, h0, 0.0, 0.0)


@njit(cache=True, inline="always")
def lipschitz_step(R, gap, g0):
    """max over f in [0, 1) of min(fR, gap·(1 − f)²/G0), shortened by STEP_MARGIN (:mod:`meshfix.trace.march_kernel`)."""
    if not (R > 0.0 and g0 > 0.0 and gap > 0.0):
        return 0.0
    q = gap / (g0 * R)
    if q < 1e-6:  # the root below loses digits; its series f = q − 2q² + … is exact enough
        f = q * (1.0 - 2.0 * q)
    else:
        f = (2.0 * q + 1.0 - np.sqrt(4.0 * q + 1.0)) / (2.0 * q)
    f = min(f, 1.0 - 1e-9)
    return STEP_MARGIN * min(f * R, gap * (1.0 - f) ** 2 / g0)
