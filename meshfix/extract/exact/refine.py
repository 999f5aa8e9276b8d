"""Refine a fill patch to a target edge length: edge splits, Delaunay flips, smoothing.

Liepa 2003 §3.2 refines a hole's triangulation to the density of the mesh
around it; this is the edge-based variant the prototype of DESIGN.md §7 used:

1. split every interior edge longer than ``SPLIT_RATIO`` × the target (graded: the
   target grows with the distance from the loop, ``GRADING``), and every
   chord (an interior edge between two loop vertices, so that no fill triangle
   has all three corners on the loop);
2. flip interior edges towards Delaunay (opposite angles summing over π);
3. repeat until nothing splits, then move the interior vertices by Laplacian
   smoothing (the loop stays put), flipping again in between.

The loop vertices are the first ``n_loop`` rows of the patch and never move;
loop edges are never split, so the patch still shares the loop's vertices.
"""

from __future__ import annotations

import math

import numpy as np

SPLIT_RATIO = 4.0 / 3.0
"""Interior edges longer than this times the target length are split."""

SMOOTH_ITERATIONS = 30
"""Laplacian (umbrella) smoothing steps on the interior vertices."""

GRADING = 0.5
"""Away from the loop, an edge may be this fraction of its distance from the loop long (the loop's
edge length where that is longer): a fill is as fine as its loop only near the loop, so a large hole
adds O(k log k) faces for a loop of k edges, not O(k²)."""

MAX_ROUNDS = 10
"""Split-and-flip rounds before refinement stops (a flip can bring back an edge just split; a few
such edges must not keep it going)."""


class _Patch:
    """A small triangle patch with a half-edge map, edited in place."""

    def __init__(self, X, T, n_loop):
        self.X = [tuple(map(float, x)) for x in X]  # plain floats: 3-vectors are too small for numpy
        self.T = [list(map(int, t)) for t in T]
        self.n_loop = int(n_loop)
        self.he = {}
        for f, t in enumerate(self.T):
            for j in range(3):
                self.he[(t[j], t[(j + 1) % 3])] = f

    def _set(self, f, t):
        old = self.T[f]
        if old is not None:
            for j in range(3):
                if self.he.get((old[j], old[(j + 1) % 3])) == f:
                    del self.he[(old[j], old[(j + 1) % 3])]
        self.T[f] = t
        for j in range(3):
            self.he[(t[j], t[(j + 1) % 3])] = f

    def _new(self, t):
        self.T.append(None)
        self._set(len(self.T) - 1, t)

    @staticmethod
    def _third(t, a, b):
        for v in t:
            if v != a and v != b:
                return v
        raise AssertionError

    def interior_edges(self):
        return [(a, b) for (a, b) in self.he if a < b and (b, a) in self.he]

    def split(self, a, b):
        f1, f2 = self.he[(a, b)], self.he[(b, a)]
        c = self._third(self.T[f1], a, b)
        d = self._third(self.T[f2], a, b)
        x = len(self.X)
        pa, pb = self.X[a], self.X[b]
        self.X.append((0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1]), 0.5 * (pa[2] + pb[2])))
        self._set(f1, [a, x, c])
        self._new([x, b, c])
        self._set(f2, [b, x, d])
        self._new([x, a, d])
        return (f1, f2, len(self.T) - 2, len(self.T) - 1)

    def try_flip(self, a, b) -> bool:
        return self._flip(a, b) is not None

    def _flip(self, a, b):
        """Flip the interior edge a-b when that is Delaunay and does not fold; the opposite corners
        (c, d) when it flipped, else None."""
        f1, f2 = self.he[(a, b)], self.he[(b, a)]
        c = self._third(self.T[f1], a, b)
        d = self._third(self.T[f2], a, b)
        if c == d or (c, d) in self.he or (d, c) in self.he:
            return None
        if c < self.n_loop and d < self.n_loop:
            return None  # a chord between loop vertices would only be split again
        Xa, Xb, Xc, Xd = self.X[a], self.X[b], self.X[c], self.X[d]
        if _angle(Xc, Xa, Xb) + _angle(Xd, Xa, Xb) <= math.pi + 1e-9:
            return None
        # the new triangles must not fold over each other
        n1 = _cross(_sub(Xd, Xa), _sub(Xc, Xa))
        n2 = _cross(_sub(Xb, Xd), _sub(Xc, Xd))
        if _dot(n1, n2) <= 0:
            return None
        del self.he[(a, b)]
        del self.he[(b, a)]
        self._set(f1, [a, d, c])
        self._set(f2, [d, b, c])
        return c, d

    def flip_all(self, edges=None, budget_per_edge: int = 4):
        """Lawson flips from a stack of edges (all interior ones by default); a flip pushes its four
        outer edges. In 3D the Delaunay criterion can cycle, so the number of checks is capped."""
        stack = self.interior_edges() if edges is None else list(edges)
        budget = budget_per_edge * max(len(stack), 1)
        while stack and budget > 0:
            a, b = stack.pop()
            budget -= 1
            if (a, b) not in self.he or (b, a) not in self.he:
                continue
            cd = self._flip(a, b)
            if cd is not None:
                c, d = cd
                stack.extend(((a, d), (d, b), (b, c), (c, a)))

    def edges_of(self, faces):
        out = []
        for f in faces:
            t = self.T[f]
            out.extend((t[j], t[(j + 1) % 3]) for j in range(3))
        return out

    def arrays(self):
        return np.asarray(self.X), np.asarray([t for t in self.T if t is not None], np.int64)


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _dot(u, v) -> float:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _angle(p, a, b) -> float:
    """The angle at p of the triangle (p, a, b)."""
    ux, uy, uz = a[0] - p[0], a[1] - p[1], a[2] - p[2]
    vx, vy, vz = b[0] - p[0], b[1] - p[1], b[2] - p[2]
    # the same operations as atan2(|u × v|, u · v) through _sub, _cross and _dot, inlined
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ux * vx + uy * vy + uz * vz)


def refine_patch(X, T, n_loop: int, target: float, *, smooth: int = SMOOTH_ITERATIONS):
    """Refine the patch (X, T) whose first ``n_loop`` vertices are its fixed loop.

    Parameters
    ----------
    X : (k, 3) float64
    T : (t, 3) int64
        A triangulation of the loop (no interior vertex yet, or some).
    n_loop : int
    target : float
        Edge length to refine to (the loop's mean edge length).
    smooth : int
        Laplacian smoothing steps.

    Returns
    -------
    X : (k', 3) float64
        The loop vertices first, unchanged, then the new interior vertices.
    T : (t', 3) int64
    """
    p = _Patch(X, T, n_loop)
    loop = np.asarray(X[:n_loop], np.float64)
    for _ in range(MAX_ROUNDS):
        cand = []
        edges = p.interior_edges()
        if not edges:
            break
        E = np.asarray(edges, np.int64)
        P = np.asarray(p.X)
        L = np.linalg.norm(P[E[:, 0]] - P[E[:, 1]], axis=1)
        mid = 0.5 * (P[E[:, 0]] + P[E[:, 1]])
        limit = SPLIT_RATIO * np.maximum(target, GRADING * _distance_to(loop, mid))
        for (a, b), length, lim in zip(edges, L.tolist(), limit.tolist()):
            if length > lim or (a < n_loop and b < n_loop):
                cand.append((length, a, b))
        if not cand:
            break
        cand.sort(reverse=True)
        touched = []
        for _, a, b in cand:
            if (a, b) in p.he and (b, a) in p.he:
                touched.extend(p.split(a, b))
        p.flip_all(p.edges_of(set(touched)))
    X, T = p.arrays()
    if len(X) > n_loop and smooth:
        X = laplacian_smooth(X, T, n_loop, smooth)
        p = _Patch(X, T, n_loop)
        p.flip_all()
        X, T = p.arrays()
        X = laplacian_smooth(X, T, n_loop, smooth)
    return X, T


def _distance_to(points, Q) -> np.ndarray:
    """(q,) distance from each row of Q to the nearest of ``points``.

    The nearest point comes from a k-d tree (O(q log k): a loop of a thousand corners refined to
    tens of thousands of edges took a minute by the q × k table); the distance is then computed
    from the coordinates as the table did, so the limits it gives are the same numbers. Small
    inputs (q × k up to :data:`TABLE_PAIRS`) keep the table, which spares a small repair the import
    of scipy.spatial (0.1-0.3 s)."""
    if len(Q) == 0:
        return np.zeros(0)
    if len(Q) * len(points) <= TABLE_PAIRS:
        d = Q[:, None, :] - points[None, :, :]  # (q, k, 3)
        nearest = np.argmin((d * d).sum(axis=2), axis=1)
    else:
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(points).query(Q)
    return np.sqrt(((Q - points[nearest]) ** 2).sum(axis=1))


TABLE_PAIRS = 1_000_000
"""Up to this many (query, corner) pairs :func:`_distance_to` finds the nearest corner by a table."""


def flip_patch(X, T, free) -> np.ndarray:
    """Delaunay flips of the triangles T on X; only edges between two vertices of ``free`` or with one move.

    Edges on the patch border (one triangle) never flip, and a flip never folds. Returns the new T.
    """
    used = np.unique(T)
    local = -np.ones(len(X), np.int64)
    # the patch's own numbering: the fixed vertices first, as _Patch expects
    is_free = np.zeros(len(X), bool)
    is_free[free] = True
    fixed = used[~is_free[used]]
    order = np.concatenate([fixed, used[is_free[used]]])
    local[order] = np.arange(len(order))
    p = _Patch(X[order], local[T], len(fixed))
    p.flip_all()
    _, Tl = p.arrays()
    return order[Tl]


def laplacian_smooth(X, T, n_fixed, iterations: int, *, free=None) -> np.ndarray:
    """Move each vertex after the first ``n_fixed`` (or those in ``free``) to the mean of its neighbours."""
    import scipy.sparse

    k = len(X)
    E = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(k, k)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = scipy.sparse.diags(1.0 / np.maximum(deg, 1)) @ A
    X = X.copy()
    free = np.arange(n_fixed, k) if free is None else np.asarray(free, np.int64)
    Wf = W[free]
    for _ in range(iterations):
        X[free] = Wf @ X
    return X
