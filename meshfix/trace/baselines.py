"""Baselines for Harnack tracing: fixed-step ray marching, sphere tracing, and a brute-force reference.

Gillespie et al. 2024 compare Harnack tracing with ray marching (which can
step over thin features) and with sphere tracing given a Lipschitz constant
(which overshoots when the constant is too small and crawls when it is too
large); both are here, with the same interface and result type, so the
benchmark can show where each one misses. :func:`brute_force_trace` samples
densely and bisects at the first crossing: the reference for the tests.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.trace.harnack import (
    DEFAULT_EPSILON,
    KIND_LEVEL,
    KIND_MISS,
    REASON_LEVEL,
    REASON_MAX_STEPS,
    REASON_TMAX,
    Hits,
    as_tmax,
    as_rays,
    clip_to_box,
)

BISECTION_ITERS = 60
"""Bisection steps after a crossing is bracketed (to float64 precision on any scene)."""
MESH_REFINE_SPLITS = 16
"""Parts each bracket is cut into per call of the exact (slow) winding number in
:func:`brute_force_mesh` (libigl's exact w costs about as much for 1 point as for 1000 of a
large mesh: few calls with many points, not one point per ray per call)."""
MESH_REFINE_ROUNDS = 10
"""Rounds of MESH_REFINE_SPLITS parts: 16^10 = 2^40, the bracket of 40 bisections (2^-40 of a
sample spacing)."""


def _interval(fn, origins, directions, tmax):
    lo, hi = np.asarray(fn.bounds, dtype=np.float64)
    t0, t1 = clip_to_box(origins, directions, lo, hi)
    if hasattr(fn, "interval"):
        i0, i1 = fn.interval(origins, directions)
        t0, t1 = np.maximum(t0, i0), np.minimum(t1, i1)
    return t0, np.minimum(t1, tmax)


def _gap(fn, f, level):
    """Signed distance to the level in value units: (k,) (the lift for angle-valued functions)."""
    if fn.period is None:
        return f - level
    return np.mod(f - level, fn.period)


def _crossed(fn, ga, gb):
    """Whether the function crossed the level between two samples with gaps ga, gb."""
    if fn.period is None:
        return np.sign(ga) != np.sign(gb)
    P = fn.period
    d = np.mod(gb - ga + P / 2, P) - P / 2  # the short way round
    lift = ga + d
    return (lift < 0) | (lift >= P)


def _bisect(fn, origins, directions, ta, tb, level):
    ga = _gap(fn, fn.value(origins + ta[:, None] * directions), level)
    for _ in range(BISECTION_ITERS):
        tm = 0.5 * (ta + tb)
        gm = _gap(fn, fn.value(origins + tm[:, None] * directions), level)
        left = _crossed(fn, ga, gm)
        tb = np.where(left, tm, tb)
        ta = np.where(left, ta, tm)
        ga = np.where(left, ga, gm)
    return 0.5 * (ta + tb)


def _hits(fn, origins, directions, t, steps, reason):
    k = len(origins)
    hit = np.isfinite(t)
    pos = np.full((k, 3), np.nan)
    nrm = np.full((k, 3), np.nan)
    if hit.any():
        pos[hit] = origins[hit] + t[hit, None] * directions[hit]
        G = fn.gradient(pos[hit])
        with np.errstate(invalid="ignore", divide="ignore"):
            nrm[hit] = G / np.linalg.norm(G, axis=1)[:, None]
    kind = np.where(hit, KIND_LEVEL, KIND_MISS).astype(np.int64)
    return Hits(t=t, position=pos, normal=nrm, steps=steps, kind=kind, reason=reason)


def _march_fixed(fn, origins, directions, t0, t1, level, step):
    """First bracketed crossing with samples every ``step``: (k,) t or inf, and samples per ray."""
    k = len(origins)
    t = np.full(k, np.inf)
    steps = np.zeros(k, dtype=np.int64)
    idx = np.flatnonzero(t1 >= t0)
    ta = t0[idx].copy()
    ga = _gap(fn, fn.value(origins[idx] + ta[:, None] * directions[idx]), level)
    steps[idx] += 1
    while len(idx):
        tb = np.minimum(ta + step, t1[idx])
        gb = _gap(fn, fn.value(origins[idx] + tb[:, None] * directions[idx]), level)
        steps[idx] += 1
        cross = _crossed(fn, ga, gb)
        if cross.any():
            c = np.flatnonzero(cross)
            t[idx[c]] = _bisect(fn, origins[idx[c]], directions[idx[c]], ta[c], tb[c], level)
        alive = ~cross & (tb < t1[idx])
        idx, ta, ga = idx[alive], tb[alive], gb[alive]
    return t, steps


def brute_force_trace(fn, origins, directions, *, level=None, tmax=np.inf, samples=4000) -> Hits:
    """Reference first crossing: ``samples`` evenly spaced values per ray, then bisection.

    Parameters
    ----------
    fn : HarmonicFunction
    origins, directions : (k, 3) float64
    samples : int
        Samples over each ray's clipped interval; crossings that enter and
        leave between two samples are missed, so use many.

    Returns
    -------
    Hits
    """
    origins, directions = as_rays(origins, directions)
    level = float(fn.level if level is None else level)
    t0, t1 = _interval(fn, origins, directions, as_tmax(tmax, len(origins)))
    span = np.where(t1 > t0, t1 - t0, 0.0)
    k = len(origins)
    t = np.full(k, np.inf)
    S = int(samples)
    live = np.flatnonzero(t1 > t0)
    for chunk in np.array_split(live, max(1, len(live) * S // 2_000_000 + 1)):
        if len(chunk) == 0:
            continue
        ts = t0[chunk, None] + span[chunk, None] * np.linspace(0.0, 1.0, S)[None, :]  # (c, S)
        X = origins[chunk, None, :] + ts[..., None] * directions[chunk, None, :]
        g = _gap(fn, fn.value(X.reshape(-1, 3)), level).reshape(len(chunk), S)
        cross = _crossed(fn, g[:, :-1], g[:, 1:])  # (c, S-1)
        has = cross.any(axis=1)
        first = np.argmax(cross, axis=1)
        c = chunk[has]
        j = first[has]
        rows = np.flatnonzero(has)
        t[c] = _bisect(fn, origins[c], directions[c], ts[rows, j], ts[rows, j + 1], level)
    reason = np.where(np.isfinite(t), REASON_LEVEL, REASON_TMAX).astype(np.int64)
    return _hits(fn, origins, directions, t, np.full(k, S, dtype=np.int64), reason)


def ray_march(fn, origins, directions, *, step, level=None, tmax=np.inf) -> Hits:
    """Fixed-step ray marching: sample every ``step``, bisect at the first sign change.

    Misses any crossing pair (thin sheet, grazing hit) that fits between two samples.
    """
    if not step > 0:
        raise MeshError(f"step must be > 0, got {step}")
    origins, directions = as_rays(origins, directions)
    level = float(fn.level if level is None else level)
    t0, t1 = _interval(fn, origins, directions, as_tmax(tmax, len(origins)))
    t, steps = _march_fixed(fn, origins, directions, t0, t1, level, float(step))
    reason = np.where(np.isfinite(t), REASON_LEVEL, REASON_TMAX).astype(np.int64)
    return _hits(fn, origins, directions, t, steps, reason)


def sphere_trace(fn, origins, directions, *, lipschitz, level=None, tmax=np.inf,
                 epsilon=DEFAULT_EPSILON, max_steps=2000) -> Hits:
    """Sphere tracing with a user-given Lipschitz constant L: step |f − f*| / L.

    Safe only if L bounds |∇f| along the ray; near the singular curves of the
    solid angle no finite L does, so it can step through the level set.
    """
    if not lipschitz > 0:
        raise MeshError(f"lipschitz must be > 0, got {lipschitz}")
    origins, directions = as_rays(origins, directions)
    level = float(fn.level if level is None else level)
    t0, t1 = _interval(fn, origins, directions, as_tmax(tmax, len(origins)))
    lo, hi = np.asarray(fn.bounds, dtype=np.float64)
    eps = epsilon * (float(np.linalg.norm(hi - lo)) or 1.0)
    k = len(origins)
    t = np.full(k, np.inf)
    steps = np.zeros(k, dtype=np.int64)
    reason = np.full(k, REASON_TMAX, dtype=np.int64)
    idx = np.flatnonzero(t1 >= t0)
    tc = t0[idx].copy()
    for _ in range(int(max_steps)):
        if len(idx) == 0:
            break
        g = _gap(fn, fn.value(origins[idx] + tc[:, None] * directions[idx]), level)
        if fn.period is not None:
            g = np.minimum(g, fn.period - g)
        dist = np.abs(g) / lipschitz
        steps[idx] += 1
        stop = dist < eps
        t[idx[stop]] = tc[stop]
        reason[idx[stop]] = REASON_LEVEL
        tc = tc + dist
        alive = ~stop & (tc <= t1[idx])
        idx, tc = idx[alive], tc[alive]
    reason[idx] = REASON_MAX_STEPS
    return _hits(fn, origins, directions, t, steps, reason)


def brute_force_mesh(V, F, origins, directions, *, tmax=np.inf, samples=2000) -> np.ndarray:
    """Reference for :func:`meshfix.trace.trace_mesh`: the first crossing of w = 1/2 along each ray.

    Samples libigl's fast winding number densely over each ray's part inside
    the mesh's box, then bisects the first bracket with the exact one.

    Returns
    -------
    t : (k,) float64
        inf where w never crosses 1/2 (up to the sampling).
    """
    import igl

    from meshfix._validate import as_mesh

    V, F = as_mesh(V, F)
    origins, directions = as_rays(origins, directions)
    lo, hi = V.min(axis=0), V.max(axis=0)
    pad = 1e-3 * np.linalg.norm(hi - lo)
    t0, t1 = clip_to_box(origins, directions, lo - pad, hi + pad)
    t1 = np.minimum(t1, as_tmax(tmax, len(origins)))
    k, S = len(origins), int(samples)
    t = np.full(k, np.inf)
    live = np.flatnonzero(t1 > t0)
    if len(live) == 0:
        return t
    ts = t0[live, None] + (t1 - t0)[live, None] * np.linspace(0, 1, S)[None]  # (c, S)
    X = origins[live, None] + ts[..., None] * directions[live, None]
    w = np.asarray(igl.fast_winding_number(V, F, X.reshape(-1, 3))).reshape(len(live), S)
    inside = w > 0.5
    cross = inside[:, 1:] != inside[:, :-1]
    has = cross.any(axis=1)
    rows = np.flatnonzero(has)
    j = np.argmax(cross, axis=1)[has]
    # fast w is off by ~1e-3, so re-bracket with the exact w on nearby samples
    Oa, Da = origins[live[rows]], directions[live[rows]]
    win = np.clip(j[:, None] + np.arange(-3, 5)[None], 0, S - 1)  # (h, 8) sample indices
    tw = ts[rows[:, None], win]
    we = np.asarray(igl.winding_number(V, F, (Oa[:, None] + tw[..., None] * Da[:, None]).reshape(-1, 3)))
    ie = we.reshape(tw.shape) > 0.5
    ce = ie[:, 1:] != ie[:, :-1]
    jj = np.where(ce.any(axis=1), np.argmax(ce, axis=1), 3)
    r = np.arange(len(rows))
    ta, tb = tw[r, jj], tw[r, jj + 1]
    ina = ie[r, jj]
    # each round: the first of the bracket's MESH_REFINE_SPLITS parts whose end is across 1/2
    f = np.linspace(0.0, 1.0, MESH_REFINE_SPLITS + 1)
    for _ in range(MESH_REFINE_ROUNDS):
        grid = ta[:, None] + f[None] * (tb - ta)[:, None]  # (h, splits + 1); grid[:, 0] on ina's side
        inner = grid[:, 1:-1]
        wm = np.asarray(igl.winding_number(V, F, (Oa[:, None] + inner[..., None] * Da[:, None]).reshape(-1, 3)))
        across = (wm.reshape(inner.shape) > 0.5) != ina[:, None]
        k = np.where(across.any(axis=1), np.argmax(across, axis=1), MESH_REFINE_SPLITS - 1)
        ta, tb = grid[r, k], grid[r, k + 1]
    t[live[rows]] = 0.5 * (ta + tb)
    return t
