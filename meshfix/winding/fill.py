"""The angle-valued winding number: solid angle mod 4π from the boundary alone.

Fan every singular edge a→b (multiplicity m) to one apex z per boundary
component. The cone C has ∂C = ∂M, so M − C is closed and

    Ω_M(x) ≡ Σ_{∂M} m · Ω_tri(a, b, z)   (mod 4π),

at O(|∂M|) per point instead of O(|F|). Its gradient is the Biot–Savart line
integral over ∂M, where the apex cancels. See DESIGN.md §1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from meshfix._validate import as_points, as_vertices
from meshfix.errors import MeshError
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
        return _cone_solid_angle(Q, self.A, self.B, self.Z, self.m) % FOUR_PI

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


@numba.njit(parallel=True, cache=True, fastmath=False)
def _cone_solid_angle(Q, A, B, Z, m):  # pragma: no cover - compiled
    out = np.zeros(Q.shape[0])
    for i in numba.prange(Q.shape[0]):
        x0, x1, x2 = Q[i, 0], Q[i, 1], Q[i, 2]
        s = 0.0
        for e in range(A.shape[0]):
            a0, a1, a2 = A[e, 0] - x0, A[e, 1] - x1, A[e, 2] - x2
            b0, b1, b2 = B[e, 0] - x0, B[e, 1] - x1, B[e, 2] - x2
            c0, c1, c2 = Z[e, 0] - x0, Z[e, 1] - x1, Z[e, 2] - x2
            la = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            lb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            lc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
            ab = a0 * b0 + a1 * b1 + a2 * b2
            bc = b0 * c0 + b1 * c1 + b2 * c2
            ca = c0 * a0 + c1 * a1 + c2 * a2
            s += m[e] * 2.0 * np.arctan2(det, la * lb * lc + ab * lc + bc * la + ca * lb)
        out[i] = s
    return out


@numba.njit(parallel=True, cache=True, fastmath=False)
def _biot_savart(Q, A, B, m):  # pragma: no cover - compiled
    out = np.zeros((Q.shape[0], 3))
    for i in numba.prange(Q.shape[0]):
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
    return out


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
