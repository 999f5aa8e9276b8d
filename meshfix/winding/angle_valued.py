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
it is not; see :mod:`meshfix.trace.march_kernel`). On a ball B(x, r),
d_e(y) ≥ d_e(x) − r, so Σ_e |m_e|·min(L_e/g², 2/g) with g = d_e(x) − r bounds
|∇Ω| over the ball. :meth:`Boundary.ball_bounds` sums it over the edges as
rewritten by :mod:`meshfix.winding.cracks`, where opposite collinear edges
(T-junction cracks) cancel and only thin sliver loops remain.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from meshfix._validate import as_points, as_vertices
from meshfix.errors import MeshError
from meshfix.jit import made, njit, prange
from meshfix.winding.cracks import SlopeChain, slope_chain
from meshfix.winding.edge_terms import (
    biot_savart_term,
    chains_angle,
    cmul,
    cone_factor,
    mod_4pi,
    own_angle,
    rescale,
)
from meshfix.winding.kernels import (
    CHUNK,
    PRODUCT_BLOCK,
    biot_savart,
    cone_triangles,
    phase,
    segment_distances,
    slope_sum,
)
from meshfix.winding.singular import edge_components

PARALLEL_MIN_WORK = 1_000_000
"""Kernel work (points times boundary edges) below which Ω and ∇Ω run their one-thread kernels.

The serial kernels share the parallel ones' loop body, so the figures are the same bit for bit; on
small batches they skip waking the thread team (:mod:`meshfix.extract.threads`) and, on a first run,
the ``parallel=True`` compile (about 5 s of the exact repair's first run went to those two kernels)."""

NUMPY_MAX_WORK = 65_536
"""Work below which Ω and ∇Ω run in numpy (:func:`_cone_solid_angle_numpy`,
:func:`_biot_savart_numpy`: the same figures bit for bit).

Ten to thirty times slower than the serial kernel (0.3 µs per point and edge against 0.01-0.03), but it
compiles nothing: a repair of a small input (the torus example: 60 batches, all below this, 0.07 s
in all) then skips the serial kernel's first-run compile of about 2 s. Once an earlier call made the
serial kernel in this process, it serves these batches too (the exact method's hole fills on teapot:
233 numpy batches, 0.67 s profiled)."""

NUMPY_BLOCK = NUMPY_MAX_WORK
"""Cone factors (points times edges) per chunk of the numpy Ω."""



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
        work = len(Q) * self.n_edges
        if work < NUMPY_MAX_WORK and not made(_cone_solid_angle_serial):
            return _cone_solid_angle_numpy(Q, self._soa, self.m)
        kernel = _cone_solid_angle if work >= PARALLEL_MIN_WORK else _cone_solid_angle_serial
        return kernel(Q, self._soa, self.m)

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
        return _gradient(Q, _edge_rows(self.A, self.B), self.m)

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
    return _gradient(Q, _edge_rows(V[E[:, 0]], V[E[:, 1]]), m)


def _gradient(Q, S, m):
    """Biot–Savart ∇Ω, on one thread below :data:`PARALLEL_MIN_WORK` (the same figures either way)."""
    work = len(Q) * S.shape[1]
    if work < NUMPY_MAX_WORK and not made(_biot_savart_serial):
        return _biot_savart_numpy(Q, S, m)
    kernel = _biot_savart if work >= PARALLEL_MIN_WORK else _biot_savart_serial
    return kernel(Q, S, m)


def _biot_savart_numpy(Q, S, m):
    """:func:`_biot_savart` in numpy for small batches (no compile): the kernel's terms, summed in
    edge order (a cumulative sum), so the same figures bit for bit."""
    out = np.zeros((len(Q), 3))
    k = S.shape[1]
    rows = max(1, NUMPY_BLOCK // max(k, 1))
    for lo in range(0, len(Q), rows):
        x0, x1, x2 = (Q[lo:lo + rows, j, None] for j in range(3))  # (q, 1) each
        terms = biot_savart_term(S[0] - x0, S[1] - x1, S[2] - x2, S[3] - x0, S[4] - x1, S[5] - x2, m)  # (q, k) each
        for j, t in enumerate(terms):
            # 0.0 + the running sum: the kernel's start, which turns an all-zero -0.0 into 0.0
            out[lo:lo + rows, j] = 0.0 + np.cumsum(t, axis=1)[:, -1] if k else 0.0
    return out


def _edge_rows(A, B):
    """(6, k) float64 rows A, B of the edges (k, 3) each: the layout of the kernels' ``S``."""
    return np.ascontiguousarray(np.vstack([np.asarray(A, np.float64).T, np.asarray(B, np.float64).T]))




@njit(cache=True, fastmath=False, inline="always")
def _cone_rows(Q, S, m, out, lo, hi):  # pragma: no cover - compiled
    """Ω_C mod 4π at rows lo:hi of Q into ``out``: the one loop body of both kernels below."""
    D, X, U, W = np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1])
    for i in range(lo, hi):
        own = cone_triangles(Q[i, 0], Q[i, 1], Q[i, 2], S, m, D, X, U, W)
        out[i] = phase(D, X, U, W, m, own)


@njit(parallel=True, cache=True, fastmath=False)
def _cone_solid_angle(Q, S, m):  # pragma: no cover - compiled
    """Ω_C mod 4π, in [0, 4π), for the (11, k) edge rows S of Boundary._soa."""
    k = Q.shape[0]
    out = np.zeros(k)
    for c in prange((k + CHUNK - 1) // CHUNK):
        _cone_rows(Q, S, m, out, c * CHUNK, min(k, (c + 1) * CHUNK))
    return out


@njit(cache=True, fastmath=False)
def _cone_solid_angle_serial(Q, S, m):  # pragma: no cover - compiled
    """:func:`_cone_solid_angle` on one thread, for mid-sized batches (no parallel compile, no team
    wake-up)."""
    out = np.zeros(Q.shape[0])
    _cone_rows(Q, S, m, out, 0, Q.shape[0])
    return out


def _cone_solid_angle_numpy(Q, S, m):
    """:func:`_cone_solid_angle` in numpy, for small batches: no compile on a first run, no team
    wake-up. The kernels' operations in their order (the factors elementwise, the product in the
    same four chains rescaled at the same edges, the own angles summed in edge order), so the
    figures are the same bit for bit. Rows of Q in chunks of about :data:`NUMPY_BLOCK` factors."""
    k = S.shape[1]
    out = np.zeros(len(Q))
    rows = max(1, NUMPY_BLOCK // max(k, 1))
    for lo in range(0, len(Q), rows):
        x0, x1, x2 = (Q[lo:lo + rows, j, None] for j in range(3))  # (q, 1) each
        det, xr, U, W, ok = cone_factor(S[0] - x0, S[1] - x1, S[2] - x2, S[3] - x0, S[4] - x1, S[5] - x2,
                                        S[6] - x0, S[7] - x1, S[8] - x2, m)  # (q, k) each
        angle = _product_angle(U, W)
        if not ok.all():
            own = np.where(ok, 0.0, own_angle(det, xr, m))
            angle = angle + np.cumsum(own, axis=1)[:, -1]  # summed in edge order, as the kernel does
        out[lo:lo + rows] = mod_4pi(angle)
    return out


def _product_angle(U, W):
    """2·arg Π_e (U_e + i·W_e) per row of (q, k) U, W: :func:`meshfix.winding.kernels.product_angle`
    vectorized over the rows, with its four chains and rescaling."""
    q, k = U.shape
    r, i = np.ones((q, 4)), np.zeros((q, 4))  # the four chains side by side
    for start in range(0, k, PRODUCT_BLOCK):
        stop = min(k, start + PRODUCT_BLOCK)
        e = start
        while e + 4 <= stop:  # four independent chains
            r, i = cmul(r, i, U[:, e:e + 4], W[:, e:e + 4])
            e += 4
        while e < stop:
            r[:, 0], i[:, 0] = cmul(r[:, 0], i[:, 0], U[:, e], W[:, e])
            e += 1
        r, i = rescale(r, i)
    return chains_angle(*(c for j in range(4) for c in (r[:, j], i[:, j])))


@njit(parallel=True, cache=True, fastmath=False)
def _ball_bounds(Q, r, S, m, T, SL):  # pragma: no cover - compiled
    k = Q.shape[0]
    om = np.zeros(k)
    dist = np.zeros(k)
    slope = np.zeros(k)
    for c in prange((k + CHUNK - 1) // CHUNK):
        D, X, U, W = np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1]), np.empty(S.shape[1])
        d2, G = np.empty(S.shape[1]), np.empty(max(T.shape[1], SL.shape[1]))
        for i in range(c * CHUNK, min(k, (c + 1) * CHUNK)):
            x0, x1, x2 = Q[i, 0], Q[i, 1], Q[i, 2]
            own = cone_triangles(x0, x1, x2, S, m, D, X, U, W)
            om[i] = phase(D, X, U, W, m, own)
            dist[i] = np.sqrt(segment_distances(x0, x1, x2, S, 0, S.shape[1], d2, 0))
            slope[i] = slope_sum(x0, x1, x2, r[i], T, 0, T.shape[1], SL, 0, SL.shape[1], G)
    return om, dist, slope


@njit(cache=True, fastmath=False, inline="always")
def _biot_savart_row(Q, S, m, out, i):  # pragma: no cover - compiled
    g0, g1, g2 = biot_savart(Q[i, 0], Q[i, 1], Q[i, 2], S, m, 0, S.shape[1], 0.0, 0.0, 0.0)
    out[i, 0] = g0
    out[i, 1] = g1
    out[i, 2] = g2


@njit(parallel=True, cache=True, fastmath=False)
def _biot_savart(Q, S, m):  # pragma: no cover - compiled
    """∇Ω at each row of Q over the edges of S (rows A, B at least), :func:`~meshfix.winding.kernels.biot_savart`."""
    out = np.zeros((Q.shape[0], 3))
    for i in prange(Q.shape[0]):
        _biot_savart_row(Q, S, m, out, i)
    return out


@njit(cache=True, fastmath=False)
def _biot_savart_serial(Q, S, m):  # pragma: no cover - compiled
    """:func:`_biot_savart` on one thread, for small batches."""
    out = np.zeros((Q.shape[0], 3))
    for i in range(Q.shape[0]):
        _biot_savart_row(Q, S, m, out, i)
    return out


@njit(parallel=True, cache=True)
def _area_bound(Q, r, centers, radii, areas):  # pragma: no cover - compiled
    out = np.zeros(Q.shape[0])
    for i in prange(Q.shape[0]):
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
