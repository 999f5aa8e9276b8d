"""Face measures: normals, areas and signed volumes of triangles, each formula once.

The compiled kernels are linear loops over the faces without numpy's (m, 3) temporaries (seconds
at millions of faces); :func:`face_normal` is inlined into each caller's loop.
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit

def cross(u0, u1, u2, v0, v1, v2):
    """u × v as 3 components, in the order of ``np.cross`` (elementwise: floats or arrays)."""
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


def half_norm(n0, n1, n2):
    """|n|/2: a face's area from twice its vector area n (elementwise)."""
    return 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)


def tet_volume(a0, a1, a2, n0, n1, n2, o):
    """(a − o)·n / 6: the signed volume of the tetrahedron (o, a, b, c), n = (b − a) × (c − a)
    (elementwise; o a (3,) point)."""
    return ((a0 - o[0]) * n0 + (a1 - o[1]) * n1 + (a2 - o[2]) * n2) / 6.0


# the plain functions serve numpy (small inputs, nothing to compile); compiled loops inline these
cross_jit = njit(cache=True, inline="always")(cross)
half_norm_jit = njit(cache=True, inline="always")(half_norm)
tet_volume_jit = njit(cache=True, inline="always")(tet_volume)


@njit(cache=True, inline="always")
def face_normal(V, i, j, k):  # pragma: no cover - compiled
    """(V[j] − V[i]) × (V[k] − V[i]) as 3 floats: twice the vector area of the face (i, j, k).

    The operations in the order of ``np.cross(b - a, c - a)``, so its norm halved is
    :func:`face_areas` bit for bit.
    """
    return cross_jit(V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2],
                     V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2])


def face_areas(V, F) -> np.ndarray:
    """(m,) float64 areas of the faces F (m, 3) int of the vertices V (n, 3) float64.

    Example
    -------
    >>> import numpy as np
    >>> face_areas(np.eye(3), np.array([[0, 1, 2]])).round(4).tolist()
    [0.866]
    """
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


CROSS_ERROR = 16 * float(np.finfo(np.float64).eps)
"""Each component of the float cross product (b − a) × (c − a) is within ``4 eps |b − a| |c − a|``
of the exact one (the two differences, the products and their difference rounded once each);
:func:`zero_area_faces` takes four times that as its filter's bound."""


def zero_area_faces(V, F) -> np.ndarray:
    """(m,) bool: faces of exactly zero area, decided exactly on the float coordinates: a repeated
    corner, or three collinear corners.

    A float filter proves most faces apart (a cross product component beyond its rounding bound,
    :data:`CROSS_ERROR`); the rest, few but for collinear faces, are decided in rational arithmetic.
    A face of tiny but nonzero area is not degenerate: it has an orientation, exactly.

    Example
    -------
    >>> V = np.array([[0, 0, 0], [3, 0, 0], [1, 0, 0], [1, 1e-300, 0]], float)
    >>> zero_area_faces(V, np.array([[0, 1, 2], [0, 1, 3], [0, 0, 1]])).tolist()
    [True, False, True]
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    out = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    u, w = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]  # (m, 3)
    cross = np.cross(u, w)  # (m, 3)
    size = np.sqrt((u * u).sum(axis=1) * (w * w).sum(axis=1))  # (m,)
    # below the normal range the relative bound fails (subnormal products): decide those exactly
    apart = (np.abs(cross) > CROSS_ERROR * size[:, None]).any(axis=1) & (size > 1e-250)
    for f in np.flatnonzero(~apart & ~out).tolist():
        out[f] = collinear(V[F[f]])
    return out


def collinear(P) -> bool:
    """Whether the three points P (3, 3) float64 are exactly collinear: their cross product in rational
    arithmetic (every float is a rational)."""
    from fractions import Fraction

    (a, b, c) = [[Fraction(float(x)) for x in p] for p in P]
    u = [b[i] - a[i] for i in range(3)]
    w = [c[i] - a[i] for i in range(3)]
    return u[1] * w[2] == u[2] * w[1] and u[2] * w[0] == u[0] * w[2] and u[0] * w[1] == u[1] * w[0]



def vertex_normals(V, F) -> np.ndarray:
    """(n, 3) unit area-weighted vertex normals of the faces F: zero at vertices no face uses, or
    where the faces' normals cancel.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(1)
    >>> bool(np.allclose((vertex_normals(V, F) * V).sum(axis=1), 1.0, atol=0.05))  # ~ radial
    True
    """
    Nf = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # twice the area
    N = np.zeros_like(V)
    for j in range(3):
        np.add.at(N, F[:, j], Nf)
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)

COMPILED_MIN_FACES = 10_000
"""From this many faces up :func:`face_measures` runs compiled; below it numpy gives the same
figures (no compile on a first run, and well under 10 ms)."""


def face_measures(V, F, o):
    """(m,) areas and (m,) signed tetrahedron volumes (against the origin o, (3,)) of the faces.

    See :func:`_face_measures`; below :data:`COMPILED_MIN_FACES` faces its operations in numpy.
    """
    if len(F) >= COMPILED_MIN_FACES:
        return _face_measures(V, F, o)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = cross(*(b - a).T, *(c - a).T)
    return half_norm(*n), tet_volume(*a.T, *n, o)


@njit(cache=True)
def _face_measures(V, F, o):  # pragma: no cover - compiled
    """(m,) areas and (m,) signed tetrahedron volumes (against the origin o, (3,)) of the faces.

    With N = (b − a) × (c − a), the area is |N|/2 and the volume is (a − o)·N / 6,
    which equals (a − o)·((b − o) × (c − o)) / 6 since (a − o) is orthogonal to
    (a − o) × anything; so one cross product serves both. An origin near the mesh
    keeps the sum well conditioned.
    """
    m = F.shape[0]
    area = np.empty(m)
    det = np.empty(m)
    for f in range(m):
        a = F[f, 0]
        n0, n1, n2 = face_normal(V, a, F[f, 1], F[f, 2])
        area[f] = half_norm_jit(n0, n1, n2)
        det[f] = tet_volume_jit(V[a, 0], V[a, 1], V[a, 2], n0, n1, n2, o)
    return area, det


@njit(cache=True)
def total_area(V, F):  # pragma: no cover - compiled
    """The sum of the face areas (0.7 s less than numpy's at 4.4M faces)."""
    total = 0.0
    for f in range(F.shape[0]):
        c0, c1, c2 = face_normal(V, F[f, 0], F[f, 1], F[f, 2])
        total += np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    return 0.5 * total
