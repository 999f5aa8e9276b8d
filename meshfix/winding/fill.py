"""The angle-valued winding number: solid angle mod 4π from the boundary alone.

Fan every singular edge a→b (multiplicity m) to one apex z per boundary
component. The cone C has ∂C = ∂M, so M − C is closed and

    Ω_M(x) ≡ Σ_{∂M} m · Ω_tri(a, b, z)   (mod 4π),

at O(|∂M|) per point instead of O(|F|). Its gradient is the Biot–Savart line
integral over ∂M, where the apex cancels. See DESIGN.md §1.

**Ω mod 4π as a phase.** With Ω_tri(a, b, z) = 2·atan2(y_e, x_e) (Van
Oosterom and Strackee 1983), Σ_e m_e·2·atan2(y_e, x_e) mod 4π is twice the
argument of Π_e (x_e + i·y_e)^{m_e}, so the kernels call atan2 once per point
instead of once per edge. Per point, one elementwise loop over the edges
(which LLVM vectorizes) computes every factor x_e + i·m_e·y_e for m_e = ±1 and
divides it by the positive |x_e| + |y_e|, which keeps its argument and puts
its modulus in [1/√2, 1]; a second loop multiplies them in four independent
chains, rescaled (again by positive reals) every ``PRODUCT_BLOCK`` edges so
they never underflow. Edges with |m_e| ≠ 1 keep their own atan2. The result
agrees with the per-edge sum to ~1e-14 mod 4π; measured 7× faster than one atan2 per
edge (thingi10k 52863: 160 edges, 1 or 2 threads).

**Slope bound.** For a straight edge e of length L_e and a point y at distance
d = d_e(y) from the segment, its Biot–Savart term obeys

    |∇Ω_e(y)| ≤ |m_e| ∫_e sinθ dl / |p − y|² ≤ |m_e|·min(L_e/d², 2/d)

(sinθ ≤ 1 and |p − y| ≥ d give L/d²; the integral over the whole line is 2/h
when the foot of y on the line is in the segment, h = d, and at most 1/d when
it is not; see :mod:`meshfix.trace.fill_kernel`). On a ball B(x, r),
d_e(y) ≥ d_e(x) − r, so Σ_e |m_e|·min(L_e/g², 2/g) with g = d_e(x) − r bounds
|∇Ω| over the ball. :meth:`Boundary.ball_bounds` sums it over the edges as
rewritten by :mod:`meshfix.winding.cracks`, where opposite collinear edges
(T-junction cracks) cancel and only thin sliver loops remain.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from meshfix._validate import as_points, as_vertices
from meshfix.errors import MeshError
from meshfix.winding.cracks import SlopeChain, slope_chain
from meshfix.winding.singular import edge_components

FOUR_PI = 4.0 * np.pi


@dataclass(frozen=True)
class Boundary:
    """Singular edges of a soup with their cone apexes, ready for queries.

    Attributes
    ----------
    A, B : (k, 3) float64
        Start and end of each singular edge.
    m : (k,) float64
        Net multiplicity of each edge (as float for the kernels).
    Z : (k, 3) float64
        Cone apex of the edge's component (the component's vertex centroid).
    component : (k,) int64
        Component of the singular-edge graph each edge belongs to.
    centers, radii : (c, 3), (c,) float64
        A bounding sphere of each component's cone.
    areas : (c,) float64
        Area of each component's cone, counted with multiplicity.
    """

    A: np.ndarray
    B: np.ndarray
    m: np.ndarray
    Z: np.ndarray
    component: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    areas: np.ndarray

    @property
    def n_edges(self) -> int:
        return len(self.A)

    @property
    def n_loops(self) -> int:
        return len(self.centers)

    def solid_angle(self, Q) -> np.ndarray:
        """Ω_C mod 4π at Q, in [0, 4π); see :func:`fill_solid_angle`."""
        Q = as_points(Q)
        return _cone_solid_angle(Q, self._soa, self.m)

    def ball_bounds(self, Q, r=0.0) -> BallBounds:
        """Ω mod 4π at the centres Q, their distance to ∂M and a bound on |∇Ω| over B(Q, r).

        One compiled call gives all three (module docstring, "Slope bound").

        Parameters
        ----------
        Q : (k, 3) float64
            Ball centres.
        r : float or (k,) float64
            Ball radii.

        Returns
        -------
        BallBounds
            ``slope`` is inf where a ball reaches an edge.

        Example
        -------
        >>> from meshfix import synthetic
        >>> from meshfix.winding import singular_edges
        >>> V, F = synthetic.with_holes(*synthetic.icosphere(2))
        >>> bb = boundary(V, *singular_edges(F)).ball_bounds([[0.0, 0.0, 0.0]], 0.1)
        >>> bool(bb.distance[0] > 0.1 and bb.slope[0] < np.inf)
        True
        """
        Q = as_points(Q)
        r = np.ascontiguousarray(np.broadcast_to(np.asarray(r, dtype=np.float64), (len(Q),)))
        if self.n_edges == 0:  # a closed mesh: Ω ≡ 0 and nothing bends it
            return BallBounds(omega=np.zeros(len(Q)), distance=np.full(len(Q), np.inf), slope=np.zeros(len(Q)))
        chain = self._slope_chain
        om, dist, slope = _ball_bounds(Q, r, self._soa, self.m, chain.segments, chain.slivers)
        return BallBounds(omega=om, distance=dist, slope=slope)

    def gradient(self, Q) -> np.ndarray:
        """∇Ω at Q by Biot–Savart; see :func:`fill_solid_angle_gradient`."""
        Q = as_points(Q)
        return _biot_savart(Q, self.A, self.B, self.m)

    def area_bound(self, Q, r=0.0) -> np.ndarray:
        """Upper bound on |Ω_C| over the ball B(x, r): Σ_i A_i / (|x − c_i| − r_i − r)².

        Wherever it is below 2π no fill surface passes (DESIGN.md §3). It is
        inf where a ball touches a cone's bounding sphere.
        """
        Q = as_points(Q)
        r = np.broadcast_to(np.asarray(r, dtype=np.float64), (len(Q),))
        return _area_bound(Q, np.ascontiguousarray(r), self.centers, self.radii, self.areas)

    @cached_property
    def clusters(self):
        """The edges grouped into clusters with a bounding-sphere tree, for certified far-field
        bounds (:func:`meshfix.winding.edge_tree.edge_clusters`); built on first use."""
        from meshfix.winding.edge_tree import edge_clusters

        return edge_clusters(self)

    @cached_property
    def _slope_chain(self) -> SlopeChain:
        """The edges with opposite collinear ones cancelled, for the slope bound (:mod:`meshfix.winding.cracks`)."""
        return slope_chain(self.A, self.B, self.m)

    @cached_property
    def _soa(self) -> np.ndarray:
        """(11, k) rows A, B, Z (x, y, z each), L, 1/L² (0 for a zero-length edge): the kernels' layout."""
        L = np.linalg.norm(self.B - self.A, axis=1)
        inv_l2 = np.divide(1.0, L * L, out=np.zeros_like(L), where=L > 0)
        return np.ascontiguousarray(np.concatenate([self.A.T, self.B.T, self.Z.T, [L, inv_l2]]), dtype=np.float64)


@dataclass(frozen=True)
class BallBounds:
    """What :meth:`Boundary.ball_bounds` knows about balls B(Q, r).

    Attributes
    ----------
    omega : (k,) float64
        Ω mod 4π at the centres, in [0, 4π).
    distance : (k,) float64
        Distance from each centre to the nearest singular edge (segment).
    slope : (k,) float64
        An upper bound on |∇Ω| over the ball: Σ_e |m_e|·min(L_e/g², 2/g), g = d_e(Q) − r, over
        the edges with cracks cancelled (:mod:`meshfix.winding.cracks`); inf where the ball
        reaches ∂M.
    """

    omega: np.ndarray
    distance: np.ndarray
    slope: np.ndarray


def boundary(V, E, m=None) -> Boundary:
    """Build the cone construction for singular edges ``E`` of a mesh on ``V``.

    Parameters
    ----------
    V : (n, 3) float64
    E : (k, 2) int64
        Singular edges, e.g. from :func:`meshfix.winding.singular_edges`.
    m : (k,) int64, optional
        Their multiplicities (default 1).
    """
    V = as_vertices(V)
    E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
    if len(E) and (E.min() < 0 or E.max() >= len(V)):
        raise MeshError(f"E has vertex indices outside [0, {len(V)})")
    m = np.ones(len(E)) if m is None else np.asarray(m, dtype=np.float64).reshape(-1)
    if m.shape != (len(E),):
        raise MeshError(f"m must have shape ({len(E)},), got {m.shape}")
    count, comp = edge_components(E, len(V))
    A, B = V[E[:, 0]], V[E[:, 1]]  # (k, 3) each
    centers = np.zeros((count, 3))
    radii = np.zeros(count)
    areas = np.zeros(count)
    Z = np.zeros_like(A)
    for c in range(count):
        sel = comp == c
        pts = np.concatenate([A[sel], B[sel]])
        z = pts.mean(axis=0)
        Z[sel] = z
        centers[c] = z
        radii[c] = np.linalg.norm(pts - z, axis=1).max()
        areas[c] = (m[sel] * 0.5 * np.linalg.norm(np.cross(A[sel] - z, B[sel] - z), axis=1)).sum()
    return Boundary(A=A, B=B, m=m, Z=Z, component=comp, centers=centers, radii=radii, areas=areas)


def fill_solid_angle(V, E, m, Q) -> np.ndarray:
    """Solid angle of a mesh mod 4π, computed from its singular edges alone.

    Parameters
    ----------
    V : (n, 3) float64
    E : (k, 2) int64
        Singular edges (:func:`meshfix.winding.singular_edges`).
    m : (k,) int64
        Their net multiplicities.
    Q : (q, 3) float64

    Returns
    -------
    Omega : (q,) float64
        In [0, 4π); equals 4π·w mod 4π for the real winding number w. The fill
        surfaces are its level set Ω ≡ 2π.

    Example
    -------
    >>> import trimesh
    >>> from meshfix.winding import singular_edges
    >>> s = trimesh.creation.icosphere()
    >>> E, m = singular_edges(s.faces[1:])          # one face removed
    >>> float(fill_solid_angle(s.vertices, E, m, [[0, 0, 0]])[0]) / (4 * 3.141592653589793)
    0.9...
    """
    return boundary(V, E, m).solid_angle(Q)


def fill_solid_angle_gradient(V, E, m, Q) -> np.ndarray:
    """Gradient of the solid angle, by the Biot–Savart integral over the singular edges.

    Parameters
    ----------
    V, E, m, Q
        As for :func:`fill_solid_angle`.

    Returns
    -------
    G : (q, 3) float64
        ∇Ω; it is the gradient of 4π·w away from the mesh.
    """
    V = as_vertices(V)
    E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
    m = np.asarray(m, dtype=np.float64).reshape(-1)
    Q = as_points(Q)
    return _biot_savart(Q, V[E[:, 0]], V[E[:, 1]], m)


# --- kernels ----------------------------------------------------------------


PRODUCT_BLOCK = 256
"""Edges per block of the phase product; each of its 4 chains is rescaled after a block."""

_FACTOR_MIN = 2.0**-1000
"""Factors with |x| + |y| below this take their own atan2 (1/(|x| + |y|) would overflow)."""


@numba.njit(cache=True, inline="always")
def _cone_factors(x0, x1, x2, S, m, lo, hi, D, X, U, W, o):  # pragma: no cover - compiled
    """The factors of the cone triangles of edges ``lo:hi`` of S at x, written from row ``o`` on
    (edge e into ``o + e − lo``): D, X get (y_e, x_e) with Ω_tri(a_e, b_e, z_e) = 2·atan2(y_e, x_e)
    (Van Oosterom and Strackee 1983); U + i·W gets (x_e + i·m_e·y_e) scaled by the positive
    1/(|x_e| + |y_e|), which keeps its argument, or 1 where that edge takes its own atan2
    (|m_e| ≠ 1, or |x_e| + |y_e| below _FACTOR_MIN or inf). An elementwise loop, which LLVM
    vectorizes. Returns the number of edges left to their own atan2 (:func:`_own_angles`)."""
    Ax, Ay, Az, Bx, By, Bz, Zx, Zy, Zz = S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7], S[8]
    own = 0
    for e in range(lo, hi):
        j = o + e - lo
        a0, a1, a2 = Ax[e] - x0, Ay[e] - x1, Az[e] - x2
        b0, b1, b2 = Bx[e] - x0, By[e] - x1, Bz[e] - x2
        c0, c1, c2 = Zx[e] - x0, Zy[e] - x1, Zz[e] - x2
        la = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        lb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        lc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        ab = a0 * b0 + a1 * b1 + a2 * b2
        bc = b0 * c0 + b1 * c1 + b2 * c2
        ca = c0 * a0 + c1 * a1 + c2 * a2
        xr = la * lb * lc + ab * lc + bc * la + ca * lb
        D[j] = det
        X[j] = xr
        t = abs(xr) + abs(det)
        ok = (m[e] == 1.0 or m[e] == -1.0) and _FACTOR_MIN < t < np.inf
        s = 1.0 / t if ok else 0.0
        U[j] = xr * s if ok else 1.0
        W[j] = det * m[e] * s if ok else 0.0
        own += 0 if ok else 1
    return own


@numba.njit(cache=True, inline="always")
def _own_angles(D, X, m, lo, hi, o):  # pragma: no cover - compiled
    """Σ m_e·2·atan2(y_e, x_e) over the edges ``lo:hi`` that :func:`_cone_factors` (same ``o``)
    left out of the product."""
    extra = 0.0
    for e in range(lo, hi):
        j = o + e - lo
        t = abs(X[j]) + abs(D[j])
        if not ((m[e] == 1.0 or m[e] == -1.0) and _FACTOR_MIN < t < np.inf):
            extra += m[e] * 2.0 * np.arctan2(D[j], X[j])  # atan2(0, 0) = 0: nothing
    return extra


@numba.njit(cache=True, inline="always")
def _product_angle(U, W, k):  # pragma: no cover - compiled
    """2·arg Π_{e < k} (U_e + i·W_e), in (−2π, 2π]. Each normalized factor has modulus in
    [1/√2, 1], so a chain of PRODUCT_BLOCK/4 of them stays above 2^-32 before it is rescaled."""
    r0, i0, r1, i1, r2, i2, r3, i3 = 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0
    for start in range(0, k, PRODUCT_BLOCK):
        stop = min(k, start + PRODUCT_BLOCK)
        e = start
        while e + 4 <= stop:  # four independent chains
            r0, i0 = r0 * U[e] - i0 * W[e], r0 * W[e] + i0 * U[e]
            r1, i1 = r1 * U[e + 1] - i1 * W[e + 1], r1 * W[e + 1] + i1 * U[e + 1]
            r2, i2 = r2 * U[e + 2] - i2 * W[e + 2], r2 * W[e + 2] + i2 * U[e + 2]
            r3, i3 = r3 * U[e + 3] - i3 * W[e + 3], r3 * W[e + 3] + i3 * U[e + 3]
            e += 4
        while e < stop:
            r0, i0 = r0 * U[e] - i0 * W[e], r0 * W[e] + i0 * U[e]
            e += 1
        # rescaling by a positive real keeps the argument
        s0, s1 = 1.0 / (abs(r0) + abs(i0)), 1.0 / (abs(r1) + abs(i1))
        s2, s3 = 1.0 / (abs(r2) + abs(i2)), 1.0 / (abs(r3) + abs(i3))
        r0, i0, r1, i1, r2, i2, r3, i3 = r0 * s0, i0 * s0, r1 * s1, i1 * s1, r2 * s2, i2 * s2, r3 * s3, i3 * s3
    ar, ai = r0 * r1 - i0 * i1, r0 * i1 + i0 * r1
    br, bi = r2 * r3 - i2 * i3, r2 * i3 + i2 * r3
    return 2.0 * np.arctan2(ar * bi + ai * br, ar * br - ai * bi)


@numba.njit(cache=True, inline="always")
def _triangles(x0, x1, x2, S, m, D, X, U, W):  # pragma: no cover - compiled
    """:func:`_cone_factors` over every edge of S."""
    return _cone_factors(x0, x1, x2, S, m, 0, S.shape[1], D, X, U, W, 0)


@numba.njit(cache=True, inline="always")
def _mod_4pi(x):  # pragma: no cover - compiled
    """x mod 4π in [0, 4π): a tiny negative x would round to 4π itself."""
    y = x % FOUR_PI
    return 0.0 if y >= FOUR_PI else y


@numba.njit(cache=True, inline="always")
def _phase(D, X, U, W, m, own):  # pragma: no cover - compiled
    """Ω_C mod 4π from :func:`_triangles`: twice the argument of Π_e (U_e + i·W_e), plus the
    ``own`` edges' m_e·2·atan2(y_e, x_e)."""
    k = D.shape[0]
    extra = _own_angles(D, X, m, 0, k, 0) if own else 0.0
    return _mod_4pi(_product_angle(U, W, k) + extra)


@numba.njit(cache=True, inline="always")
def _segment_distances(x0, x1, x2, S, lo, hi, d2, o):  # pragma: no cover - compiled
    """Squared distance from x to the edges (segments) ``lo:hi`` of S into ``d2[o + e − lo]``
    (elementwise); returns their minimum."""
    Ax, Ay, Az, Bx, By, Bz, inv_l2 = S[0], S[1], S[2], S[3], S[4], S[5], S[10]
    best = np.inf
    for e in range(lo, hi):
        a0, a1, a2 = Ax[e] - x0, Ay[e] - x1, Az[e] - x2
        e0, e1, e2 = Bx[e] - Ax[e], By[e] - Ay[e], Bz[e] - Az[e]
        u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * inv_l2[e]))
        p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
        q = p0 * p0 + p1 * p1 + p2 * p2
        d2[o + e - lo] = q
        best = min(best, q)
    return best


@numba.njit(cache=True, inline="always")
def _distances(x0, x1, x2, S, d2):  # pragma: no cover - compiled
    """Squared distance from x to each edge (segment) of S into d2 (elementwise)."""
    _segment_distances(x0, x1, x2, S, 0, S.shape[1], d2, 0)


@numba.njit(cache=True, inline="always")
def _segment_slopes(x0, x1, x2, r, T, lo, hi, G):  # pragma: no cover - compiled
    """|m|·min(L/g², 2/g), g = d − r, for the segments ``lo:hi`` of a SlopeChain into
    ``G[e − lo]`` (elementwise; inf where the ball reaches a segment)."""
    Ax, Ay, Az, Bx, By, Bz, L, inv_l2, am = T[0], T[1], T[2], T[3], T[4], T[5], T[6], T[7], T[8]
    for e in range(lo, hi):
        a0, a1, a2 = Ax[e] - x0, Ay[e] - x1, Az[e] - x2
        e0, e1, e2 = Bx[e] - Ax[e], By[e] - Ay[e], Bz[e] - Az[e]
        u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * inv_l2[e]))
        p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
        g = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2) - r
        # L/g² is the smaller of the two while L <= 2g; a ball reaching the segment gets no bound
        t = L[e] / (g * g) if L[e] <= 2.0 * g else 2.0 / g
        G[e - lo] = am[e] * t if g > 0.0 else np.inf


@numba.njit(cache=True, inline="always")
def _sliver_slopes(x0, x1, x2, r, SL, lo, hi, H):  # pragma: no cover - compiled
    """2|m|A/g³ + 2|m|δ/g², g = d − δ − r, for the slivers ``lo:hi`` of a SlopeChain into
    ``H[e − lo]`` (elementwise)."""
    Ax, Ay, Az, Bx, By, Bz, inv_l2, delta = SL[0], SL[1], SL[2], SL[3], SL[4], SL[5], SL[6], SL[7]
    w, wc = SL[8], SL[9]
    for e in range(lo, hi):
        a0, a1, a2 = Ax[e] - x0, Ay[e] - x1, Az[e] - x2
        e0, e1, e2 = Bx[e] - Ax[e], By[e] - Ay[e], Bz[e] - Az[e]
        u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * inv_l2[e]))
        p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
        g = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2) - delta[e] - r
        H[e - lo] = (w[e] / g + wc[e]) / (g * g) if g > 0.0 else np.inf


@numba.njit(cache=True, inline="always")
def _slope_sum(x0, x1, x2, r, T, t_lo, t_hi, SL, s_lo, s_hi, G):  # pragma: no cover - compiled
    """The slope bound of the segments ``t_lo:t_hi`` and slivers ``s_lo:s_hi`` of a SlopeChain on
    B(x, r) (module docstring, "Slope bound"), with G as scratch."""
    _segment_slopes(x0, x1, x2, r, T, t_lo, t_hi, G)
    total = 0.0
    for e in range(t_hi - t_lo):
        total += G[e]
    if s_hi > s_lo:
        _sliver_slopes(x0, x1, x2, r, SL, s_lo, s_hi, G)
        for e in range(s_hi - s_lo):
            total += G[e]
    return total


CHUNK = 256
"""Points per task of the parallel kernels (each task allocates its scratch once)."""


def _in_threads(k: int, kernel, *args) -> None:
    """Run ``kernel(*args, lo, hi)`` over ``[0, k)`` in CHUNK-point pieces on numba's thread count.

    The kernels are serial and release the GIL (``nogil``): a ``parallel=True`` kernel does the
    same work but its first compile costs seconds more (numba's parfor passes). Each point is
    independent, so the result does not depend on the split.
    """
    pieces = [(lo, min(k, lo + CHUNK)) for lo in range(0, k, CHUNK)]
    threads = min(numba.get_num_threads(), len(pieces))
    if threads <= 1:
        if k:
            kernel(*args, 0, k)
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(threads) as pool:
        for f in [pool.submit(kernel, *args, lo, hi) for lo, hi in pieces]:
            f.result()


def _cone_solid_angle(Q, S, m):
    """Ω_C mod 4π, in [0, 4π), for the (11, k) edge rows S of Boundary._soa."""
    out = np.zeros(Q.shape[0])
    _in_threads(Q.shape[0], _cone_solid_angle_rows, Q, S, m, out)
    return out


@numba.njit(cache=True, nogil=True, fastmath=False)
def _cone_solid_angle_rows(Q, S, m, out, lo, hi):  # pragma: no cover - compiled
    D, X, U, W = np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1])
    for i in range(lo, hi):
        own = _triangles(Q[i, 0], Q[i, 1], Q[i, 2], S, m, D, X, U, W)
        out[i] = _phase(D, X, U, W, m, own)


@numba.njit(parallel=True, cache=True, fastmath=False)
def _ball_bounds(Q, r, S, m, T, SL):  # pragma: no cover - compiled
    k = Q.shape[0]
    om = np.zeros(k)
    dist = np.zeros(k)
    slope = np.zeros(k)
    for c in numba.prange((k + CHUNK - 1) // CHUNK):
        D, X, U, W = np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1])
        d2, G = np.empty(S.shape[1]), np.empty(max(T.shape[1], SL.shape[1]))
        for i in range(c * CHUNK, min(k, (c + 1) * CHUNK)):
            x0, x1, x2 = Q[i, 0], Q[i, 1], Q[i, 2]
            own = _triangles(x0, x1, x2, S, m, D, X, U, W)
            om[i] = _phase(D, X, U, W, m, own)
            dist[i] = np.sqrt(_segment_distances(x0, x1, x2, S, 0, S.shape[1], d2, 0))
            slope[i] = _slope_sum(x0, x1, x2, r[i], T, 0, T.shape[1], SL, 0, SL.shape[1], G)
    return om, dist, slope


def _biot_savart(Q, A, B, m):
    out = np.zeros((Q.shape[0], 3))
    _in_threads(Q.shape[0], _biot_savart_rows, Q, A, B, m, out)
    return out


@numba.njit(cache=True, nogil=True, fastmath=False)
def _biot_savart_rows(Q, A, B, m, out, lo, hi):  # pragma: no cover - compiled
    for i in range(lo, hi):
        x0, x1, x2 = Q[i, 0], Q[i, 1], Q[i, 2]
        g0 = g1 = g2 = 0.0
        for e in range(A.shape[0]):
            v0, v1, v2 = A[e, 0] - x0, A[e, 1] - x1, A[e, 2] - x2
            w0, w1, w2 = B[e, 0] - x0, B[e, 1] - x1, B[e, 2] - x2
            lv = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            lw = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            den = lv * lw * (lv * lw + v0 * w0 + v1 * w1 + v2 * w2)
            if den <= 0.0:
                continue
            k = m[e] * (lv + lw) / den
            g0 += k * (v1 * w2 - v2 * w1)
            g1 += k * (v2 * w0 - v0 * w2)
            g2 += k * (v0 * w1 - v1 * w0)
        out[i, 0] = g0
        out[i, 1] = g1
        out[i, 2] = g2


@numba.njit(parallel=True, cache=True)
def _area_bound(Q, r, centers, radii, areas):  # pragma: no cover - compiled
    out = np.zeros(Q.shape[0])
    for i in numba.prange(Q.shape[0]):
        s = 0.0
        for c in range(centers.shape[0]):
            d0 = Q[i, 0] - centers[c, 0]
            d1 = Q[i, 1] - centers[c, 1]
            d2 = Q[i, 2] - centers[c, 2]
            gap = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[c] - r[i]
            if gap <= 0.0:
                s = np.inf
                break
            s += areas[c] / (gap * gap)
        out[i] = s
    return out
