"""Harnack tracing: ray-trace a level set of a harmonic function with certified steps.

Gillespie, Yang, Botsch, Crane, "Ray Tracing Harmonic Functions", SIGGRAPH 2024.
For f harmonic and f > c on the ball B(x, R), Harnack's inequality bounds how
fast f can approach a target level f*; the largest step that cannot skip the
level is a closed-form function of ``a = (f(x) - c) / (f* - c)`` (DESIGN.md §2).
Angle-valued functions (the solid angle, period 4π) aim at the nearest level
above and below and take the smaller step.

The tracer is a wavefront in numpy over a batch of rays: each iteration
evaluates the function once at every active ray, so a function only has to
offer batched ``value``/``gradient``/``radius`` (see :class:`HarmonicFunction`);
the functions in :mod:`meshfix.trace.functions` do that with numba kernels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from meshfix._validate import as_points
from meshfix.defaults import DEFAULT_EPSILON, DEFAULT_MAX_STEPS  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError
from meshfix.trace.steps import harnack_step
from meshfix.jit import stamp_callees

OVERSTEP = 0.75
"""Keinert-style overstepping: speculate ``t + OVERSTEP * r_prev`` and keep it when certified."""

# kind: what a ray hit
KIND_MISS = -1
KIND_FACE = 0
KIND_FILL = 1
"""A level-set hit (for a mesh: a point on a fill surface, not on a face)."""
KIND_LEVEL = KIND_FILL

# reason: why a ray stopped
REASON_LEVEL = 0
"""Terminated on the level set (|f - f*| < ε|∇f|, or < ε with value termination)."""
REASON_BOUNDARY = 1
"""The ball radius fell below ε: the ray met the singular set (the boundary curve)."""
REASON_FACE = 2
"""A mesh face where w straddles 1/2 (trace_mesh only)."""
REASON_TMAX = 3
"""Left the domain or reached tmax without a hit: a miss."""
REASON_CULLED = 4
"""Missed the bounds of everything that can be hit: a miss, no step taken."""
REASON_MAX_STEPS = 5
"""Ran out of iterations: reported as a miss."""
REASONS = {
    REASON_LEVEL: "level",
    REASON_BOUNDARY: "boundary",
    REASON_FACE: "face",
    REASON_TMAX: "tmax",
    REASON_CULLED: "culled",
    REASON_MAX_STEPS: "max_steps",
}
TERMINATIONS = ("gradient", "value")
SKIP_MIN = 1e-3
"""Cheap-bound skips (``fn.skip_radius``) shorter than this fraction of the diagonal also evaluate f."""


@runtime_checkable
class HarmonicFunction(Protocol):
    """What the tracer needs from a harmonic function.

    Attributes
    ----------
    dim : int
        2, 3 or 4: the dimension in which the function is harmonic (a 3D
        slice of a 4D harmonic function uses the 4D step).
    period : float or None
        For angle-valued functions (4π for a solid angle), the period of the
        level sets ``level + k·period``; None for real-valued ones.
    level : float
        The default target level.
    bounds : (2, 3) float64
        A box containing every point of the level set that can be hit; rays
        are clipped to it.

    Methods
    -------
    value(X) -> (k,) float64
    gradient(X) -> (k, 3) float64
    radius(X) -> (k,) float64
        A lower bound on the distance to the singularities (or to the edge of
        the domain of harmonicity); <= 0 outside the domain.
    lower_bound(X, R) -> (k,) float64
        A lower bound c of f on B(X, R) (real-valued functions only; angle-
        valued ones use c = -period·safety).
    safe_radius(f, R, X, level, safety) -> ((k,) float64, (k,) float64), optional
        The certified step ρ and the gap to the nearest level, in place of the
        step from ``lower_bound`` or ``period`` (for functions with several
        sheets, :class:`meshfix.trace.riemann.RiemannGraph`).
    """

    dim: int
    period: float | None
    level: float
    bounds: np.ndarray

    def value(self, X: np.ndarray) -> np.ndarray: ...

    def gradient(self, X: np.ndarray) -> np.ndarray: ...

    def radius(self, X: np.ndarray) -> np.ndarray: ...

    def lower_bound(self, X: np.ndarray, R: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Hits:
    """First hits of a batch of rays.

    Attributes
    ----------
    t : (k,) float64
        Distance along each (unit) direction; ``inf`` for a miss.
    position : (k, 3) float64
        Hit points (NaN for misses).
    normal : (k, 3) float64
        Unit normals: the face normal for face hits, the normalized gradient
        for level-set hits (NaN for misses).
    steps : (k,) int64
        Function evaluations spent on each ray.
    kind : (k,) int64
        ``KIND_FACE``, ``KIND_FILL`` or ``KIND_MISS``.
    reason : (k,) int64
        Why the ray stopped, one of the ``REASON_*`` codes (see ``REASONS``).
    """

    t: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    steps: np.ndarray
    kind: np.ndarray
    reason: np.ndarray

    @classmethod
    def misses(cls, k: int, culled=None) -> Hits:
        """k rays that hit nothing yet (reason tmax, or culled where ``culled``), to be filled in."""
        reason = np.full(k, REASON_TMAX, dtype=np.int64)
        if culled is not None:
            reason[culled] = REASON_CULLED
        return cls(t=np.full(k, np.inf), position=np.full((k, 3), np.nan), normal=np.full((k, 3), np.nan),
                   steps=np.zeros(k, dtype=np.int64), kind=np.full(k, KIND_MISS, dtype=np.int64), reason=reason)

    @property
    def hit(self) -> np.ndarray:
        """(k,) bool: rays that hit something."""
        return np.isfinite(self.t)

    def __len__(self) -> int:
        return len(self.t)

    def summary(self) -> dict:
        """Fractions of hits and fills, and mean/max steps, as plain numbers."""
        k = max(len(self.t), 1)
        return {
            "rays": len(self.t),
            "hit_fraction": float(self.hit.sum() / k),
            "fill_fraction": float((self.kind == KIND_FILL).sum() / k),
            "face_fraction": float((self.kind == KIND_FACE).sum() / k),
            "mean_steps": float(self.steps.mean()) if len(self.t) else 0.0,
            "max_steps": int(self.steps.max()) if len(self.t) else 0,
            "max_steps_misses": int((self.reason == REASON_MAX_STEPS).sum()),
        }


# --- step formulas (DESIGN.md §2) ------------------------------------------------


def harnack_step_bisect(a: float, dim: int, *, iters: int = 200) -> float:
    """Reference step for any dimension: solve a(1+s) = (1-s)^(d-1) (a < 1) or a(1-s) = (1+s)^(d-1).

    Used to test :func:`harnack_step`; slow (scalar bisection).
    """
    if a < 1.0:
        def g(s):
            return a * (1 + s) - (1 - s) ** (dim - 1)
    else:
        def g(s):
            return a * (1 - s) - (1 + s) ** (dim - 1)
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if (g(mid) < 0) == (g(lo) < 0):
            lo = mid
        else:
            hi = mid
    return lo


def _safe_radius(fn, f, R, X, level, safety):
    """Certified step ρ (k,) at points with values f and ball radii R, plus the level gap."""
    if hasattr(fn, "safe_radius"):
        # functions with several sheets or a lower bound relative to f(x) derive their own
        # Harnack step (meshfix.trace.riemann)
        return fn.safe_radius(f, R, X, level, safety)
    if fn.period is not None:
        P = float(fn.period)
        val = np.mod(f - level, P)  # in [0, P): targets 0 (below) and P (above)
        shift = P * safety
        s_lo = harnack_step((val + shift) / shift, fn.dim)
        s_hi = harnack_step((val + shift) / (P + shift), fn.dim)
        rho = R * np.minimum(s_lo, s_hi)
        gap = np.minimum(val, P - val)
        return rho, gap
    c = np.asarray(fn.lower_bound(X, R), dtype=np.float64) * safety
    gap = np.abs(f - level)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (f - c) / (level - c)
        s = harnack_step(np.where(a > 0, a, 1.0), fn.dim)
    # the level is out of reach on the ball when f* <= c: step the whole radius
    rho = np.where(level <= c, R, R * s)
    return rho, gap


def clip_to_box(origins, directions, lo, hi):
    """Entry and exit distances (k,) of rays through the box [lo, hi] (t0 > t1 for a miss)."""
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    lo = np.ascontiguousarray(lo, dtype=np.float64).reshape(3)
    hi = np.ascontiguousarray(hi, dtype=np.float64).reshape(3)
    return _clip(origins, directions, lo, hi)


@numba.njit(cache=True)
def _clip(origins, directions, lo, hi):  # pragma: no cover - compiled
    k = origins.shape[0]
    t0 = np.empty(k)
    t1 = np.empty(k)
    for i in range(k):
        a, b = 0.0, np.inf
        for j in range(3):
            d = directions[i, j]
            if d != 0.0:
                ta = (lo[j] - origins[i, j]) / d
                tb = (hi[j] - origins[i, j]) / d
                a = max(a, min(ta, tb))
                b = min(b, max(ta, tb))
            elif not (lo[j] <= origins[i, j] <= hi[j]):
                b = -np.inf  # parallel to the slab and outside it
        t0[i], t1[i] = a, b
    return t0, t1


def as_rays(origins, directions):
    """Validate a batch of rays; returns origins (k, 3) and unit directions (k, 3)."""
    origins = as_points(origins, "origins")
    directions = as_points(directions, "directions")
    if origins.shape != directions.shape:
        raise MeshError(f"origins and directions must have the same shape, got {origins.shape} and {directions.shape}")
    n = np.linalg.norm(directions, axis=1)
    if len(n) and n.min() == 0.0:
        raise MeshError(f"directions has {int((n == 0).sum())} zero-length rows")
    return origins, directions / n[:, None]


def as_tmax(tmax, k):
    T = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (k,)).copy()
    if np.isnan(T).any() or (T < 0).any():
        raise MeshError("tmax must be >= 0 (inf for unbounded rays)")
    return T


class HarnackTracer:
    """Trace rays to a level set of a harmonic function (set up once, trace many batches).

    Parameters
    ----------
    fn : HarmonicFunction
        See :class:`HarmonicFunction`.
    level : float, optional
        Target level f* (default ``fn.level``); for angle-valued functions the
        levels ``level + k·period`` are all targets.
    epsilon : float
        Termination tolerance, relative to the diagonal of ``fn.bounds``.
    max_steps : int
        Iterations per ray; a ray that runs out is a miss (``REASON_MAX_STEPS``).
    overstep : bool
        Speculate ``t + 0.75·r_prev`` and keep the point only when its safe
        radius covers the skipped interval (Keinert et al. 2014).
    termination : {"gradient", "value"}
        Stop when ``|f - f*| < ε|∇f|`` (a distance estimate) or when ``|f - f*| < ε``.
    safety : float
        For angle-valued functions the lower bound is c = -period·safety (the
        paper proves safety 1 only for one simple curve over a convex set);
        for real-valued ones it scales ``fn.lower_bound``.
    lipschitz : bool
        For :class:`~meshfix.trace.functions.FillSolidAngle` at its level 2π,
        also step by the Biot–Savart bounds on |∇Ω| (a ball) and on |∇²Ω|
        (a second-order step along the ray) and take the largest of the
        certified steps (:mod:`meshfix.trace.march_kernel`); False gives the
        Harnack-only march.
    compiled : bool
        For :class:`~meshfix.trace.functions.FillSolidAngle`, run the same
        algorithm as one numba loop per ray (:mod:`meshfix.trace.march_kernel`)
        instead of the numpy wavefront.
    far_field : bool or "auto"
        For the compiled solid-angle march: take each step's certificates from
        the tree over the singular edges (:mod:`meshfix.trace.far_field`; a
        step costs O(log L + near edges) for L clusters of edges) and sum every
        edge only where a step may end; False sums every edge at every step;
        "auto" (the default) uses the tree from
        :data:`meshfix.trace.march_kernel.TREE_MIN_LOOPS` loops on.
        Hits pass the same exact test either way.

    Example
    -------
    >>> from meshfix.trace.functions import SphericalHarmonic
    >>> tracer = HarnackTracer(SphericalHarmonic(2, 0))
    >>> hits = tracer.trace([[0.1, 0.2, -3.0]], [[0, 0, 1]])
    >>> bool(hits.hit[0])
    True
    """

    def __init__(self, fn, *, level=None, epsilon=DEFAULT_EPSILON, max_steps=DEFAULT_MAX_STEPS,
                 overstep=True, termination="gradient", safety=1.0, lipschitz=True, compiled=True,
                 far_field="auto"):
        for attr in ("dim", "period", "value", "gradient", "radius", "bounds"):
            if not hasattr(fn, attr):
                raise MeshError(f"fn is not a harmonic function: it has no {attr!r}")
        if fn.dim not in (2, 3, 4):
            raise MeshError(f"fn.dim must be 2, 3 or 4, got {fn.dim}")
        if termination not in TERMINATIONS:
            raise MeshError(f"termination must be one of {TERMINATIONS}, got {termination!r}")
        if not (epsilon > 0):
            raise MeshError(f"epsilon must be > 0, got {epsilon}")
        if not (safety > 0):
            raise MeshError(f"safety must be > 0, got {safety}")
        if int(max_steps) < 1:
            raise MeshError(f"max_steps must be >= 1, got {max_steps}")
        self.fn = fn
        self.level = float(fn.level if level is None else level)
        lo, hi = np.asarray(fn.bounds, dtype=np.float64)
        self.scale = float(np.linalg.norm(hi - lo)) or 1.0
        self.epsilon = float(epsilon)
        self.eps_abs = self.epsilon * self.scale
        self.skip_min = SKIP_MIN * self.scale
        self.max_steps = int(max_steps)
        self.overstep = bool(overstep)
        self.termination = termination
        self.safety = float(safety)
        self.compiled = bool(compiled)
        self.lipschitz = bool(lipschitz)
        if far_field == "auto":
            from meshfix.trace.march_kernel import TREE_MIN_LOOPS

            n_loops = self.fn.boundary.n_loops if hasattr(self.fn, "boundary") else 0
            far_field = n_loops >= TREE_MIN_LOOPS
        self.far_field = bool(far_field)
        self._tree = None  # the far field's arrays, built on the first compiled fill march

    def _evaluate(self, X):
        fn = self.fn
        if hasattr(fn, "evaluate"):
            return fn.evaluate(X)
        return fn.value(X), fn.gradient(X), fn.radius(X)

    def _gradient_cap(self, f, R, X):
        """Largest gap (k,) at which the termination test can still pass, from a Harnack gradient bound."""
        if self.termination == "value":
            return np.full(len(f), self.eps_abs)
        fn = self.fn
        if fn.period is not None:
            u = np.mod(f - self.level, fn.period) + fn.period * self.safety
        else:
            u = f - np.asarray(fn.lower_bound(X, R), dtype=np.float64) * self.safety
        with np.errstate(divide="ignore", invalid="ignore"):
            cap = self.eps_abs * fn.dim * np.abs(u) / R
        # a tiny safety margin against rounding; never skip where R is not positive
        return np.where(R > 0, cap * (1 + 1e-6), np.inf)

    def trace(self, origins, directions, *, tmax=np.inf, tmin=0.0, progress=None) -> Hits:
        """Trace a batch of rays.

        Parameters
        ----------
        origins, directions : (k, 3) float64
            Directions need not be unit length; ``t`` is measured in units of
            the normalized direction.
        tmax : float or (k,) float64
            Search each ray on [tmin, tmax] only.
        tmin : float or (k,) float64
        progress : callable, optional
            ``progress(stage, done, total)`` with done = finished rays.

        Returns
        -------
        Hits
        """
        origins, directions = as_rays(origins, directions)
        k = len(origins)
        T1 = as_tmax(tmax, k)
        T0 = as_tmax(tmin, k)
        lo, hi = np.asarray(self.fn.bounds, dtype=np.float64)
        pad = 4 * self.eps_abs
        b0, b1 = clip_to_box(origins, directions, lo - pad, hi + pad)
        if hasattr(self.fn, "interval"):
            i0, i1 = self.fn.interval(origins, directions)
            b0, b1 = np.maximum(b0, i0), np.minimum(b1, i1)
        return self.trace_segments(origins, directions, np.maximum(T0, b0), np.minimum(T1, b1), progress=progress)

    def trace_segments(self, origins, directions, t0, t1, *, progress=None) -> Hits:
        """Trace rays on given segments [t0, t1], with no validation and no clipping.

        For callers that have already validated and clipped their rays (as
        :class:`~meshfix.trace.mesh_trace.MeshTracer` does on every round);
        :meth:`trace` is this after :func:`as_rays` and the clip to ``fn.bounds``.

        Parameters
        ----------
        origins, directions : (k, 3) float64
            Directions of unit length.
        t0, t1 : (k,) float64
            Rays with ``t0 > t1`` (or NaN) are culled.
        """
        t = np.asarray(t0, dtype=np.float64)
        tend = np.asarray(t1, dtype=np.float64)
        culled = ~(t <= tend)
        if hasattr(self.fn, "segment_clear") and not culled.all():
            live = np.flatnonzero(~culled)
            culled[live[self.fn.segment_clear(origins[live], directions[live], t[live], tend[live])]] = True
        if self.compiled and self._is_fill():
            return self._march_compiled(origins, directions, t, tend, culled=culled, progress=progress)
        return self._march(origins, directions, t, tend, culled=culled, progress=progress)

    def _is_fill(self):
        from meshfix.trace.functions import FillSolidAngle

        return isinstance(self.fn, FillSolidAngle) and self.level == self.fn.level

    def _march_compiled(self, origins, directions, t, tend, *, culled, progress=None) -> Hits:
        """The same march as :meth:`_march`, as one numba loop per ray (solid angle only)."""
        from meshfix.trace.march_kernel import march_fill

        k = len(origins)
        idx = np.flatnonzero(~culled)
        if self.far_field and self._tree is None and self.fn.boundary.n_edges:
            from meshfix.trace.far_field import tree_arrays

            self._tree = tree_arrays(self.fn.boundary.clusters)  # once per tracer, not per batch
        fm = march_fill(self.fn, origins[idx], directions[idx], t[idx], tend[idx], eps=self.eps_abs,
                        skip_min=self.skip_min, safety=self.safety, max_steps=self.max_steps,
                        overstep=self.overstep, gradient_termination=self.termination == "gradient",
                        lipschitz=self.lipschitz, far_field=self.far_field, tree=self._tree)
        t_hit = np.full(k, np.inf)
        reason = np.full(k, REASON_CULLED, dtype=np.int64)
        steps = np.zeros(k, dtype=np.int64)
        t_hit[idx], reason[idx], steps[idx] = fm.t, fm.reason, fm.steps
        hit = np.isfinite(t_hit)
        pos = np.full((k, 3), np.nan)
        nrm = np.full((k, 3), np.nan)
        if hit.any():
            pos[hit] = origins[hit] + t_hit[hit, None] * directions[hit]
            G = self.fn.gradient(pos[hit])
            with np.errstate(invalid="ignore", divide="ignore"):
                nrm[hit] = G / np.linalg.norm(G, axis=1)[:, None]
        kind = np.where(hit, KIND_LEVEL, KIND_MISS).astype(np.int64)
        if progress is not None:
            progress("trace", k, k)
        return Hits(t=t_hit, position=pos, normal=nrm, steps=steps, kind=kind, reason=reason)

    def _march(self, origins, directions, t, tend, *, culled, progress=None) -> Hits:
        from meshfix.trace.march_kernel import TAYLOR_GAP

        fn, eps = self.fn, self.eps_abs
        k = len(origins)
        result = Hits.misses(k, culled)
        t_hit, pos, nrm = result.t, result.position, result.normal
        steps, kind, reason = result.steps, result.kind, result.reason
        idx = np.flatnonzero(~culled)  # active rays
        tc = t[idx].copy()  # committed t
        rprev = np.zeros(len(idx))
        spec = np.zeros(len(idx), dtype=bool)  # this iteration evaluates a speculative point
        has_skip = hasattr(fn, "skip_radius")
        lazy = hasattr(fn, "value_radius")
        lip = self.lipschitz and self._is_fill()
        done_count = k - len(idx)
        it = 0
        while len(idx):
            it += 1
            if it > self.max_steps:
                reason[idx] = REASON_MAX_STEPS
                break
            te = tc + np.where(spec, OVERSTEP * rprev, 0.0)
            X = origins[idx] + te[:, None] * directions[idx]
            steps[idx] += 1
            m = len(idx)
            rho, gap = np.zeros(m), np.full(m, np.inf)
            G, R = np.zeros((m, 3)), np.full(m, np.inf)
            ev = np.ones(m, dtype=bool)
            if has_skip:
                # a ball certified level-free by a cheaper bound (the area bound of §3):
                # where it is big enough, step by it without evaluating the function
                rho = fn.skip_radius(X)
                ev = rho < np.maximum(self.skip_min, np.where(spec, OVERSTEP * rprev, 0.0))
            if ev.any():
                Xe = X[ev]
                if lazy:
                    f, R[ev] = fn.value_radius(Xe)
                else:
                    f, G[ev], R[ev] = self._evaluate(Xe)
                r_ev, gap[ev] = _safe_radius(fn, f, R[ev], Xe, self.level, self.safety)
                rho[ev] = np.maximum(r_ev, rho[ev])
                if lip:  # the Biot–Savart radius, certified on its own: keep the larger
                    rho[ev] = np.maximum(rho[ev], fn.lipschitz_radius(Xe)[0])
                if lazy:
                    # |∇f| <= d·(f − c)/R for f − c > 0 harmonic on B(x, R): the gradient
                    # is needed only where that bound could meet the termination test
                    ge = np.flatnonzero(ev)
                    need = gap[ev] <= self._gradient_cap(f, R[ev], Xe)
                    if need.any():
                        G[ge[need]] = fn.gradient(Xe[need])
            back = rho.copy()  # the radii so far are balls: they certify backwards too
            if lip:
                # the one-sided second-order step (as in march_kernel): forwards for the step,
                # backwards to check a speculation
                near = np.flatnonzero(gap < TAYLOR_GAP)
                if len(near):
                    Dn = directions[idx[near]]
                    back[near] = np.where(spec[near], np.maximum(rho[near], fn.taylor_radius(X[near], -Dn)),
                                          rho[near])
                    rho[near] = np.maximum(rho[near], fn.taylor_radius(X[near], Dn))
            # a speculative point is kept only if its certificate covers back to the committed point
            reject = spec & (back < OVERSTEP * rprev)
            keep = ~reject
            tc = np.where(keep, te, tc)
            gnorm = np.linalg.norm(G, axis=1)
            tol = eps * gnorm if self.termination == "gradient" else eps
            at_level = keep & (gap <= tol)
            at_sing = keep & ~at_level & (R < eps)
            stop = at_level | at_sing
            # advance the rays that go on
            go = keep & ~stop
            tnext = np.where(go, tc + rho, tc)
            out = go & (tnext > tend[idx])
            if stop.any():
                if lazy:  # normals of hits (the termination test never needs more)
                    G[stop] = fn.gradient(X[stop])
                    gnorm[stop] = np.linalg.norm(G[stop], axis=1)
                j = idx[stop]
                t_hit[j] = tc[stop]
                pos[j] = X[stop]
                with np.errstate(invalid="ignore", divide="ignore"):
                    nrm[j] = G[stop] / gnorm[stop, None]
                kind[j] = KIND_LEVEL
                reason[j] = np.where(at_level[stop], REASON_LEVEL, REASON_BOUNDARY)
            alive = ~(stop | out)
            spec = go & self.overstep if self.overstep else np.zeros_like(go)
            if lip:  # as in march_kernel: speculate only while the steps shrink by less than 0.75
                spec &= rho >= OVERSTEP * rprev
            rprev = np.where(go, rho, rprev)
            # after a rejected speculation, evaluate at the committed point next
            spec = np.where(reject, False, spec)
            tc = np.where(go, tnext, tc)
            idx, tc, rprev, spec = idx[alive], tc[alive], rprev[alive], spec[alive]
            if progress is not None:
                done_count = k - len(idx)
                progress("trace", done_count, k)
        return result


def harnack_trace(fn, origins, directions, *, level=None, tmax=np.inf, tmin=0.0,
                  epsilon=DEFAULT_EPSILON, max_steps=DEFAULT_MAX_STEPS, overstep=True,
                  termination="gradient", safety=1.0, lipschitz=True, far_field="auto", progress=None) -> Hits:
    """Trace rays to a level set of a harmonic function, in one call.

    Builds a :class:`HarnackTracer` and calls :meth:`HarnackTracer.trace`;
    see there for the parameters (Gillespie et al. 2024).

    Example
    -------
    >>> import trimesh
    >>> from meshfix.winding import boundary, singular_edges
    >>> from meshfix.trace import FillSolidAngle
    >>> s = trimesh.creation.icosphere()
    >>> E, m = singular_edges(s.faces[1:])
    >>> fn = FillSolidAngle(boundary(s.vertices, E, m))
    >>> c = s.vertices[s.faces[0]].mean(axis=0)          # the hole's centre
    >>> hits = harnack_trace(fn, [2 * c], [-c])
    >>> bool(hits.hit[0])
    True
    """
    tracer = HarnackTracer(fn, level=level, epsilon=epsilon, max_steps=max_steps,
                           overstep=overstep, termination=termination, safety=safety, lipschitz=lipschitz,
                           far_field=far_field)
    return tracer.trace(origins, directions, tmax=tmax, tmin=tmin, progress=progress)


stamp_callees(globals())  # their on-disk caches go stale with the kernels they call in other files
