"""Hybrid tracing of a broken mesh's w = 1/2 surface: faces by Embree, fills by Harnack.

DESIGN.md §3. Along a ray the real winding number w is tracked as its *band*
n = round(w), the integer with w in (n − ½, n + ½):

- Between faces, w is continuous, and as long as Harnack tracing of the fill
  function Ω ≡ 2π (mod 4π) finds no crossing, w stays inside one band.
- Across a face of net multiplicity μ, w jumps by exactly +μ (entering
  against the normal) or −μ, so the band jumps by the same integer.
- At a fill hit, w reaches n − ½ (Ω mod 4π just above 2π) or n + ½.

A face is accepted only where the band goes from <= 0 to >= 1 or back (w
straddles 1/2), a fill only where the level it meets is 1/2. So interior
walls, duplicated faces and inner shells are passed through. The band at the
start of each ray comes from one batched libigl query (``winding_number``)
made exact by the cone lift w = Ω/4π + integer.
"""

from __future__ import annotations

import numpy as np

from meshfix._validate import as_mesh
from meshfix.defaults import MESH_EPSILON
from meshfix.errors import MeshError
from meshfix.trace.embree import CONTINUE_EPSILON, FaceScene
from meshfix.trace.functions import FillSolidAngle
from meshfix.trace.harnack import (
    DEFAULT_MAX_STEPS,
    KIND_FACE,
    KIND_FILL,
    REASON_BOUNDARY,
    REASON_FACE,
    REASON_LEVEL,
    REASON_MAX_STEPS,
    HarnackTracer,
    Hits,
    as_tmax,
    as_rays,
    clip_to_box,
)
from meshfix.winding import boundary, singular_edges, winding_number

MAX_ROUNDS = 512
"""Surfaces (faces, fills, boundary curves) one ray may pass before it is a miss."""
ESCAPE_TRIES = 12
"""Doublings of the step used to leave a fill level that is passed through."""
EXACT_BAND_POINTS = 2
"""Up to this many distinct ray origins, their band comes from the exact winding number."""
FOUR_PI = 4.0 * np.pi


class MeshTracer:
    """Set up a broken mesh once (Embree scene, singular edges, fill function), trace many batches.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        A triangle soup, oriented (see :func:`meshfix.winding.orient.orient`).
    epsilon : float
        Tolerance relative to the mesh's bounding-box diagonal.
    max_steps : int
        Harnack iterations per ray and segment.
    safety : float
        Safety factor k of the fill function's lower bound c = −4πk.
    lipschitz : bool
        Also step by the certified Biot–Savart bounds on |∇Ω| and |∇²Ω| (much
        faster near hole rims and on slanted fills); False gives the
        Harnack-only march.
    far_field : bool or "auto"
        Take the fill march's certificates from the tree over the singular
        edges, O(log L + near edges) a step on meshes with many holes
        (:mod:`meshfix.trace.far_field`); False sums every edge at every step;
        "auto" (the default) uses the tree from
        :data:`meshfix.trace.march_kernel.TREE_MIN_LOOPS` loops on.
        Fill hits pass the same exact test either way.
    """

    def __init__(self, V, F, *, epsilon=MESH_EPSILON, max_steps=DEFAULT_MAX_STEPS, safety=1.0, lipschitz=True,
                 far_field="auto"):
        V, F = as_mesh(V, F)
        self.V, self.F = V, F
        self.scene = FaceScene(V, F)
        # the scene's welded vertices and merged faces (net multiplicity) have the same
        # singular edges as the welded soup: merging only drops pairs that cancel
        E, m = singular_edges(np.repeat(self.scene.F, self.scene.mult, axis=0))
        self.boundary = boundary(self.scene.V, E, m)
        lo, hi = V.min(axis=0), V.max(axis=0)
        self.bounds = np.stack([lo, hi])
        self.scale = float(np.linalg.norm(hi - lo)) or 1.0
        self.fill = FillSolidAngle(self.boundary, bounds=self.bounds)
        self.tracer = HarnackTracer(self.fill, epsilon=epsilon, max_steps=max_steps, safety=safety,
                                    lipschitz=lipschitz, far_field=far_field)
        self.eps_abs = self.tracer.eps_abs

    def band(self, X, winding=None):
        """Band round(w) (k,) int64 at points X, exact given libigl's fast w to within ±½."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        if len(X) and (X == X[0]).all():
            # one eye point (a pinhole camera): sorting 10⁵ identical rows costs more than the query
            Xu, inv = X[:1], np.zeros(len(X), dtype=np.int64)
        else:
            Xu, inv = np.unique(X, axis=0, return_inverse=True)
            inv = inv.reshape(-1)
        if winding is None:
            # libigl's fast method rebuilds its tree on every call (0.1 s at 69k faces); a few
            # points are cheaper summed exactly in numpy, O(faces) each
            if len(Xu) <= EXACT_BAND_POINTS:
                w = np.array([_winding_exact(self.V, self.F, x) for x in Xu])
            else:
                w = winding_number(self.V, self.F, Xu, method="fast")
        else:
            given = np.asarray(winding, dtype=np.float64).reshape(-1)
            if given.shape != (len(X),):
                raise MeshError(f"winding must have shape ({len(X)},), got {given.shape}")
            w = np.zeros(len(Xu))
            w[inv] = given
        om = self.fill.value(Xu) / FOUR_PI  # in [0, 1)
        exact = om + np.round(w - om)
        return np.round(exact).astype(np.int64)[inv]

    def trace(self, origins, directions, *, tmax=np.inf, winding=None, progress=None) -> Hits:
        """First point of each ray on the 1/2 level set of the real winding number.

        Parameters
        ----------
        origins, directions : (k, 3) float64
            t is measured along the normalized directions.
        tmax : float or (k,) float64
        winding : (k,) float64, optional
            w at the origins if known (e.g. grid labels); saves the libigl query.
        progress : callable, optional
            ``progress("trace", done_rays, total_rays)``.

        Returns
        -------
        Hits
            ``kind`` is ``KIND_FACE`` (an input face), ``KIND_FILL`` (a fill
            surface over a hole) or ``KIND_MISS``; normals point out of the
            region w > 1/2; steps count Harnack evaluations plus face queries.
        """
        origins, directions = as_rays(origins, directions)
        k = len(origins)
        T1 = as_tmax(tmax, k)
        pad = 8 * self.eps_abs
        b0, b1 = clip_to_box(origins, directions, self.bounds[0] - pad, self.bounds[1] + pad)
        tend = np.minimum(T1, b1)
        t = b0.copy()
        culled = t > tend
        result = Hits.misses(k, culled)
        t_hit, pos, nrm = result.t, result.position, result.normal
        steps, kind, reason = result.steps, result.kind, result.reason
        idx = np.flatnonzero(~culled)
        if progress is not None:
            progress("trace", k - len(idx), k)
        if len(idx) == 0:
            return result
        # the band is constant outside the box, so it can be read at the origins
        n = self.band(origins[idx], None if winding is None else np.asarray(winding)[idx])
        t = t[idx]
        tf = np.full(len(idx), np.nan)  # next face hit, NaN = not cast yet
        face = np.full(len(idx), -1, dtype=np.int64)
        step_past = CONTINUE_EPSILON * self.scale
        for _ in range(MAX_ROUNDS):
            if len(idx) == 0:
                break
            need = np.isnan(tf)
            if need.any():
                j = np.flatnonzero(need)
                tf[j], face[j] = self.scene.first_hit(origins[idx[j]], directions[idx[j]], tmin=t[j], tmax=tend[idx[j]])
                steps[idx[j]] += 1
            seg_end = np.minimum(tf, tend[idx])
            h = self.tracer.trace_segments(origins[idx], directions[idx], t, seg_end)
            steps[idx] += h.steps
            done = np.zeros(len(idx), dtype=bool)
            # fill hits: accept at the 1/2 level, otherwise pass through and update the band
            fh = np.flatnonzero(h.hit)
            if len(fh):
                val = np.mod(self.fill.value(h.position[fh]) - np.pi * 2, FOUR_PI)
                below = val < 2 * np.pi  # at level n − ½, else at n + ½
                nb = n[fh]
                at_half = np.where(below, nb == 1, nb == 0)
                if (h.reason[fh] == REASON_BOUNDARY).any():
                    # on the boundary curve itself: a hit when w's band touches 1/2 there
                    bnd = h.reason[fh] == REASON_BOUNDARY
                    at_half = np.where(bnd, (nb == 0) | (nb == 1), at_half)
                acc = fh[at_half]
                g = idx[acc]
                t_hit[g] = h.t[acc]
                pos[g] = h.position[acc]
                nrm[g] = -h.normal[acc]  # ∇Ω points into w > 1/2
                kind[g] = KIND_FILL
                reason[g] = np.where(h.reason[acc] == REASON_BOUNDARY, REASON_BOUNDARY, REASON_LEVEL)
                done[acc] = True
                pas = fh[~at_half]
                if len(pas):
                    t_new, n_new, ev = self._escape(origins[idx[pas]], directions[idx[pas]], h.t[pas], n[pas],
                                                    below[~at_half])
                    t[pas], n[pas] = t_new, n_new
                    steps[idx[pas]] += ev
            # rays that ran out of Harnack steps
            ms = h.reason == REASON_MAX_STEPS
            reason[idx[ms]] = REASON_MAX_STEPS
            done |= ms
            # no fill before the face: cross it
            nf = ~h.hit & ~ms
            at_face = nf & (face >= 0) & (tf <= tend[idx])
            miss = nf & ~at_face
            done |= miss
            fi = np.flatnonzero(at_face)
            if len(fi):
                f = face[fi]
                dn = np.einsum("ij,ij->i", directions[idx[fi]], self.scene.normals[f])
                jump = np.where(dn < 0, 1, -1) * self.scene.mult[f]
                nb, na = n[fi], n[fi] + jump
                straddle = ((nb <= 0) & (na >= 1)) | ((nb >= 1) & (na <= 0))
                acc = fi[straddle]
                g = idx[acc]
                t_hit[g] = tf[acc]
                pos[g] = origins[g] + tf[acc, None] * directions[g]
                # outward of w > 1/2: against the ray when entering, along it when leaving
                nn = self.scene.normals[face[acc]]
                entering = (n[acc] <= 0)
                dd = np.einsum("ij,ij->i", directions[g], nn)
                flip = np.where(entering, dd > 0, dd < 0)
                nrm[g] = np.where(flip[:, None], -nn, nn)
                kind[g] = KIND_FACE
                reason[g] = REASON_FACE
                done[acc] = True
                pas = fi[~straddle]
                n[pas] += jump[~straddle]
                t[pas] = tf[pas] + step_past
                tf[pas] = np.nan
            keep = ~done
            idx, t, n, tf, face = idx[keep], t[keep], n[keep], tf[keep], face[keep]
            if progress is not None:
                progress("trace", k - len(idx), k)
        else:
            reason[idx] = REASON_MAX_STEPS
        return result

    def _escape(self, origins, directions, t, n, below):
        """Step past a fill level that is not 1/2; returns the new t, band and evaluations."""
        eps = self.eps_abs
        ev = np.zeros(len(t), dtype=np.int64)
        h = np.full(len(t), 4.0 * eps)
        tn = t + h
        gap = np.zeros(len(t))
        out = np.zeros(len(t), dtype=bool)
        for _ in range(ESCAPE_TRIES):
            todo = np.flatnonzero(~out)
            if len(todo) == 0:
                break
            X = origins[todo] + tn[todo, None] * directions[todo]
            f, G, _R = self.fill.evaluate(X)
            ev[todo] += 1
            val = np.mod(f - 2 * np.pi, FOUR_PI)
            gap_t = np.minimum(val, FOUR_PI - val)
            ok = gap_t > 2 * eps * np.linalg.norm(G, axis=1)
            gap[todo] = val
            out[todo[ok]] = True
            h[todo[~ok]] *= 2
            tn[todo[~ok]] = t[todo[~ok]] + h[todo[~ok]]
        # crossed level n − ½ if w is now just below it (val near 4π), and so on
        crossed_down = below & (gap > 2 * np.pi)
        crossed_up = ~below & (gap < 2 * np.pi)
        n = n + crossed_up.astype(np.int64) - crossed_down.astype(np.int64)
        return tn, n, ev


def _winding_exact(V, F, x):
    """w(x) (float) of the soup (V, F) by the van Oosterom–Strackee formula (DESIGN.md §1)."""
    a, b, c = (V[F[:, j]] - x for j in range(3))
    la, lb, lc = (np.linalg.norm(u, axis=1) for u in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
           + np.einsum("ij,ij->i", c, a) * lb)
    return float(2.0 * np.arctan2(det, den).sum() / FOUR_PI)


def trace_mesh(V, F, origins, directions, *, tmax=np.inf, epsilon=MESH_EPSILON,
               max_steps=DEFAULT_MAX_STEPS, safety=1.0, lipschitz=True, far_field="auto", winding=None,
               progress=None) -> Hits:
    """First point on the 1/2 level set of the real winding number of (V, F) along each ray.

    Hybrid tracing (DESIGN.md §3, after Gillespie et al. 2024): Embree finds
    the faces, Harnack tracing of Ω ≡ 2π (mod 4π) finds the fill surfaces
    over holes, and the band of w decides which of them bound w > 1/2.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        A triangle soup; holes, duplicated faces, overlapping parts and
        inner shells are all fine. Orient it first if patches are flipped.
    origins, directions : (k, 3) float64
    tmax : float or (k,) float64
    epsilon : float
        Tolerance relative to the bounding-box diagonal of V.
    lipschitz : bool
        Also step by the Biot–Savart bounds (see :class:`MeshTracer`).
    far_field : bool or "auto"
        Certify the fill march's steps from the tree over the singular edges (see :class:`MeshTracer`).
    winding : (k,) float64, optional
        w at the origins, if already known.

    Returns
    -------
    Hits
        ``kind``: ``KIND_FACE``, ``KIND_FILL`` or ``KIND_MISS``.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[0, 0, 1]], 0.3)
    >>> hits = trace_mesh(V, F, [[0, 0, 3.0], [0.5, 0, -3]], [[0, 0, -1], [0, 0, 1]])
    >>> hits.kind.tolist()                       # the hole's fill, then a face
    [1, 0]
    """
    return MeshTracer(V, F, epsilon=epsilon, max_steps=max_steps, safety=safety, lipschitz=lipschitz,
                      far_field=far_field).trace(
        origins, directions, tmax=tmax, winding=winding, progress=progress)
