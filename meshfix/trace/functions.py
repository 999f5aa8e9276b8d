"""Harmonic functions to trace, each with its ball radius R and lower bound c.

Gillespie, Yang, Botsch, Crane, "Ray Tracing Harmonic Functions" (SIGGRAPH
2024), §5: the solid angle of curves (angle-valued, period 4π), spherical
harmonics, dipole sums over oriented points (Barill et al. 2018), and the
gyroid as a slice of a 4D harmonic function. Every class follows
:class:`meshfix.trace.harnack.HarmonicFunction`.

The distance to the singular edges (the ball radius of the solid angle) is
the *exact* point–segment distance, computed by brute force in the same numba
loop as Ω and ∇Ω: that loop already costs origins(|∂M|) per point, so a k-d tree
would not change the cost and would only loosen the bound.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np

from meshfix._validate import as_points
from meshfix.errors import MeshError
from meshfix.trace.march_kernel import area_skip, fill_gradient, fill_points
from meshfix.winding import Boundary, boundary
from meshfix.jit import stamp_callees

FOUR_PI = 4.0 * np.pi
AREA_BOUND_MARGIN = 0.99
"""The area-bound skip keeps the bound below 0.99·2π, a margin against rounding."""
SPH_DOMAIN = 1.25
"""Spherical harmonics are harmonic everywhere; the ball radius is at most R = 1.25·r - |x|."""
SPH_NEAR = 0.05
"""Near the origin the ball radius is |x| + 0.05·r instead (see SphericalHarmonic.radius)."""
DIPOLE_RADIUS_FRACTION = 0.25
"""Dipole sums use R = ¼ of the distance to the nearest point (DESIGN.md §2)."""
SPH_FIT_TOL = 1e-10
"""Largest residual accepted when fitting r^l·Y_lm's monomial coefficients."""
SPH_MAX_DEGREE = 16
"""Highest degree l of a spherical harmonic. Its (l+1)(l+2)/2 monomials set the cost of a step
(the fit to SPH_FIT_TOL still holds at l = 24, not at 30), and above about l = 8 the loose bound
c makes many rays near the nodal surfaces run out of steps: l = 16 is where a render stops
being worth its time (800x600 with sph:24 took 15 min at 200 steps)."""
EVAL_CHUNK = 1 << 21
"""Spherical harmonics are evaluated in chunks of points so that a (monomials, points) array
holds at most this many entries (16 MB), whatever the degree and the number of rays."""


class FillSolidAngle:
    """The solid angle Ω of a set of closed curves mod 4π: level 2π gives the fill surfaces.

    For a mesh, the curves are its singular edges ∂M (DESIGN.md §1); the
    level set Ω ≡ 2π (mod 4π) spans its holes.

    Parameters
    ----------
    b : meshfix.winding.Boundary
        From :func:`meshfix.winding.boundary`.
    bounds : (2, 3) float64, optional
        Box used for clipping rays and as the scale of ε (default: the box of
        the curves, which contains every fill since fills lie in the convex
        hulls of their loops).

    Example
    -------
    >>> import trimesh
    >>> from meshfix.winding import boundary, singular_edges
    >>> s = trimesh.creation.icosphere()
    >>> E, m = singular_edges(s.faces[1:])
    >>> fn = FillSolidAngle(boundary(s.vertices, E, m))
    >>> float(fn.value([[0, 0, 0]])[0]) / (4 * np.pi)
    0.9...
    """

    dim = 3
    period = FOUR_PI
    level = 2.0 * np.pi
    skip_target = AREA_BOUND_MARGIN * 2.0 * np.pi

    def __init__(self, b: Boundary, *, bounds=None):
        if not isinstance(b, Boundary):
            raise MeshError(f"FillSolidAngle needs a meshfix.winding.Boundary, got {type(b).__name__}")
        self.boundary = b
        if b.n_edges:
            P = np.concatenate([b.A, b.B])
            box = np.stack([P.min(axis=0), P.max(axis=0)])
        else:
            box = np.zeros((2, 3))
        self.curve_bounds = box
        self.bounds = box if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        # the compiled kernels' layout of the edges (meshfix.winding.angle_valued)
        self._soa = b._soa
        self._m = np.ascontiguousarray(b.m, dtype=np.float64)
        self._abs_m = np.abs(self._m)

    def value_radius(self, X):
        """Ω mod 4π (k,) and the exact distance to the curves (k,), without the gradient."""
        X = as_points(X, "X")
        if self.boundary.n_edges == 0:
            return np.zeros(len(X)), np.full(len(X), np.inf)
        om, R, _r, _g, _h, _rt = fill_points(self, X)
        return np.mod(om, FOUR_PI), R

    def evaluate(self, X):
        """Ω mod 4π (k,), ∇Ω (k, 3) and the exact distance to the curves (k,)."""
        f, R = self.value_radius(X)
        return f, self.gradient(X), R

    def value(self, X):
        return self.value_radius(X)[0]

    def gradient(self, X):
        """∇Ω (k, 3) by the Biot–Savart integral over the curves."""
        X = as_points(X, "X")
        if self.boundary.n_edges == 0:
            return np.zeros((len(X), 3))
        return fill_gradient(self, X)

    def radius(self, X):
        return self.value_radius(X)[1]

    def lower_bound(self, X, R):
        return np.full(len(X), -FOUR_PI)

    def lipschitz_radius(self, X):
        """Radius (k,) of a ball around each point that no fill enters, by a Biot–Savart bound on |∇Ω|.

        See :mod:`meshfix.trace.march_kernel` for the derivation. Also returns
        G0 (k,), the bound on |∇Ω| at the points themselves that it rests on:
        |∇Ω| <= G0/(1 − f)² on B(X, f·R) for 0 <= f < 1.
        """
        X = as_points(X, "X")
        if self.boundary.n_edges == 0:
            return np.full(len(X), np.inf), np.zeros(len(X))
        _om, _R, r, g, _h, _rt = fill_points(self, X)
        return r, g

    def taylor_radius(self, X, D):
        """Length (k,) of a certified step from X along unit directions D, by the second-order bound.

        On B(X, fR), |d²Ω/dt²| <= H0/(1 − f)³ (Biot–Savart, see
        :mod:`meshfix.trace.march_kernel`), so Ω(t) stays between
        Ω(0) + s·t ∓ H0·t²/(2(1 − f)³), s = ∇Ω·D, and cannot reach a level before
        the returned length. It is one-sided (it certifies [0, r] along D only)
        and 0 where Ω is not within TAYLOR_GAP of a level.
        """
        X = as_points(X, "X")
        if self.boundary.n_edges == 0:
            return np.full(len(X), np.inf)
        return fill_points(self, X, D)[5]

    def skip_radius(self, X):
        """Radius (k,) of a ball around each point that no fill enters, by the area bound of §3."""
        X = as_points(X, "X")
        b = self.boundary
        if b.n_edges == 0:
            return np.full(len(X), np.inf)
        return _area_skip(X, b.centers, b.radii, b.areas, self.skip_target)


    def segment_clear(self, origins, directions, t0, t1):
        """(k,) bool: True where the area bound of §3 clears the whole segment [t0, t1].

        Every point y of the segment is at least as far from a loop's center c_i as
        the segment's closest point, so Σ A_i / (dist(segment, c_i) − r_i)² < 2π
        bounds |Ω_C(y)| below 2π all along it: no fill crosses it, and the ray needs
        no step at all. One O(loops) test replaces the skip steps of most rays.
        """
        b = self.boundary
        if b.n_edges == 0:
            return np.ones(len(origins), dtype=bool)
        return _segment_clear(np.ascontiguousarray(origins, dtype=np.float64),
                              np.ascontiguousarray(directions, dtype=np.float64),
                              np.ascontiguousarray(t0, dtype=np.float64),
                              np.ascontiguousarray(t1, dtype=np.float64),
                              b.centers, b.radii, b.areas, self.skip_target)


def polygon_solid_angle(loops, *, bounds=None) -> FillSolidAngle:
    """The solid angle of closed polygons or of a balanced curve network.

    Parameters
    ----------
    loops : list of (n_i, 3) float64, or a tuple (P, E)
        Either closed polygons (the last corner connects back to the first),
        or points P (n, 3) with directed edges E (k, 2) int64 in which every
        vertex has as many edges in as out (a sum of closed cycles).

    Returns
    -------
    FillSolidAngle
        Its level set 2π (mod 4π) is a surface spanning the curves.

    Example
    -------
    >>> square = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    >>> fn = polygon_solid_angle([square])
    >>> Omega = fn.value([[0.5, 0.5, -1e-9]])          # at the square's centre: the level 2π
    >>> round(float(Omega[0] / np.pi), 6)
    2.0
    """
    if isinstance(loops, tuple) and len(loops) == 2:
        P = as_points(loops[0], "P", allow_empty=False)
        E = np.asarray(loops[1], dtype=np.int64).reshape(-1, 2)
    else:
        Ps, Es, off = [], [], 0
        for i, corners in enumerate(loops):
            corners = as_points(corners, f"loop {i}")
            n = len(corners)
            if n < 3:
                raise MeshError(f"loop {i} has {n} corners; a polygon needs at least 3")
            Ps.append(corners)
            Es.append(off + np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1))
            off += n
        if not Ps:
            raise MeshError("no loops given")
        P, E = np.concatenate(Ps), np.concatenate(Es)
    if len(E) == 0:
        raise MeshError("the curve network has no edges")
    if E.min() < 0 or E.max() >= len(P):
        raise MeshError(f"edges index vertices outside [0, {len(P)})")
    deg = np.bincount(E[:, 0], minlength=len(P)) - np.bincount(E[:, 1], minlength=len(P))
    if np.any(deg != 0):
        raise MeshError(
            f"the curve network is not closed: {int((deg != 0).sum())} vertices have unequal "
            "numbers of incoming and outgoing edges"
        )
    return FillSolidAngle(boundary(P, E), bounds=bounds)


def read_loops(path):
    """Read closed curves for :func:`polygon_solid_angle`.

    OBJ: each ``f`` is a closed polygon and each ``l`` a polyline of directed
    edges (the whole network must be closed). Any other file: blocks of
    ``x y z`` lines, one closed polygon per block, blocks separated by blank
    lines; ``#`` starts a comment.

    Returns
    -------
    (P, E) : (n, 3) float64, (k, 2) int64
    """
    from pathlib import Path

    from meshfix.io import check_regular_file

    p = Path(path)
    check_regular_file(p, "file of loops")
    try:
        text = p.read_text()
    except UnicodeDecodeError:
        raise MeshError(f"{p}: not a text file of loops") from None
    P, E = [], []
    if p.suffix.lower() == ".obj":
        for lineno, line in enumerate(text.splitlines(), 1):
            tok = line.split("#")[0].split()
            if not tok:
                continue
            try:
                if tok[0] == "v":
                    P.append([float(x) for x in tok[1:4]])
                elif tok[0] in ("f", "l"):
                    idx = [int(s.split("/")[0]) for s in tok[1:]]
                    idx = [i - 1 if i > 0 else len(P) + i for i in idx]
                    pairs = list(itertools.pairwise(idx))
                    if tok[0] == "f":
                        pairs.append((idx[-1], idx[0]))
                    E.extend(pairs)
            except (ValueError, IndexError):
                raise MeshError(f"{p}:{lineno}: cannot parse {line.strip()!r}") from None
    else:
        block: list[int] = []
        lines = [*text.splitlines(), ""]
        for lineno, line in enumerate(lines, 1):
            tok = line.split("#")[0].split()
            if not tok:
                if len(block) >= 3:
                    E.extend(zip(block, block[1:] + block[:1]))
                elif block:
                    raise MeshError(f"{p}:{lineno}: a loop needs at least 3 points, got {len(block)}")
                block = []
                continue
            try:
                P.append([float(x) for x in tok[:3]])
            except ValueError:
                raise MeshError(f"{p}:{lineno}: cannot parse {line.strip()!r}") from None
            if len(tok) < 3:
                raise MeshError(f"{p}:{lineno}: expected 'x y z', got {line.strip()!r}")
            block.append(len(P) - 1)
    if not E:
        raise MeshError(f"{p}: no loops found")
    return np.asarray(P, dtype=np.float64), np.asarray(E, dtype=np.int64)


class SphericalHarmonic:
    """The real solid harmonic r^l·Y_lm, traced inside the sphere of radius ``radius``.

    Harmonic everywhere, so the ball can be anything inside B(0, 1.25·r):
    R = min(1.25·r − |x|, |x| + 0.05·r), and |f| <= (|x| + R)^l · max|Y_lm|
    on B(x, R) (maximum principle), which gives c. The second term keeps the
    steps from crawling near the origin, where the nodal set of r^l·Y_lm has
    a critical point of order l.

    Parameters
    ----------
    l, m : int
        Degree l >= 0 and order |m| <= l (m < 0: the sine harmonics).
    radius : float
        Radius of the rendered ball.
    level : float
        Target level (0: the nodal surfaces).

    Example
    -------
    >>> f = SphericalHarmonic(1, 0)          # proportional to z
    >>> (f.value([[0, 0, 0.5]]) > 0).tolist(), (f.value([[0, 0, -0.5]]) < 0).tolist()
    ([True], [True])
    """

    dim = 3
    period = None

    def __init__(self, l: int, m: int, *, radius: float = 1.0, level: float = 0.0):  # noqa: E741
        if int(l) != l or l < 0 or int(m) != m or abs(m) > l:
            raise MeshError(f"spherical harmonic needs integers l >= 0 and |m| <= l, got l={l}, m={m}")
        if l > SPH_MAX_DEGREE:
            raise MeshError(f"spherical harmonic degree l={l} is above the limit {SPH_MAX_DEGREE}")
        if not radius > 0:
            raise MeshError(f"radius must be > 0, got {radius}")
        self.l, self.m, self.r = int(l), int(m), float(radius)
        self.level = float(level)
        self.bounds = np.array([[-radius] * 3, [radius] * 3], dtype=np.float64)
        ymax = math.sqrt((2 * l + 1) / FOUR_PI) * (math.sqrt(2.0) if m else 1.0)
        self._ymax = ymax
        # r^l·Y_lm is a homogeneous polynomial of degree l: fit its monomial coefficients
        # once to scipy's values (exact in exact arithmetic), then evaluate it and its
        # gradient directly, which is far cheaper than scipy plus finite differences
        E = np.array([(a, b, self.l - a - b) for a in range(self.l, -1, -1)
                      for b in range(self.l - a, -1, -1)], dtype=np.int64)  # (q, 3)
        Xf = np.random.default_rng(0).normal(size=(4 * len(E) + 16, 3))
        Xf /= np.linalg.norm(Xf, axis=1)[:, None]
        M = np.prod(Xf[:, None, :] ** E[None], axis=2)  # (s, q)
        y = self.value_scipy(Xf)
        coef = np.linalg.lstsq(M, y, rcond=None)[0]
        if np.abs(M @ coef - y).max() > SPH_FIT_TOL * max(1.0, np.abs(y).max()):
            raise MeshError(f"spherical harmonic l={l} is too high a degree for the polynomial form")
        self._E, self._coef = E, coef

    def _powers(self, X):
        """x^k, y^k, z^k for k = 0..l by repeated products: (l+1, k, 3)."""
        P = np.empty((self.l + 1, len(X), 3))
        P[0] = 1.0
        for k in range(1, self.l + 1):
            P[k] = P[k - 1] * X
        return P

    def _poly(self, P, E, coef):
        mon = P[E[:, 0], :, 0] * P[E[:, 1], :, 1] * P[E[:, 2], :, 2]  # (q, k)
        return coef @ mon

    def _chunks(self, X):
        step = max(1, EVAL_CHUNK // len(self._E))
        return [X[i:i + step] for i in range(0, len(X), step)] if len(X) > step else [X]

    def value(self, X):
        X = as_points(X, "X")
        parts = [self._poly(self._powers(Xc), self._E, self._coef) for Xc in self._chunks(X)]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def value_scipy(self, X):
        """r^l·Y_lm through scipy.special.sph_harm_y (the reference for the polynomial form)."""
        from scipy.special import sph_harm_y

        X = as_points(X, "X")
        r = np.linalg.norm(X, axis=1)
        theta = np.arccos(np.clip(X[:, 2] / np.where(r > 0, r, 1.0), -1.0, 1.0))
        phi = np.arctan2(X[:, 1], X[:, 0])
        Y = sph_harm_y(self.l, abs(self.m), theta, phi)
        if self.m > 0:
            y = math.sqrt(2.0) * (-1) ** self.m * Y.real
        elif self.m < 0:
            y = math.sqrt(2.0) * (-1) ** self.m * Y.imag
        else:
            y = Y.real
        return r**self.l * y

    def gradient(self, X):
        X = as_points(X, "X")
        G = np.empty_like(X)
        start = 0
        for Xc in self._chunks(X):
            P = self._powers(Xc)
            for i in range(3):
                Ei = self._E.copy()
                Ei[:, i] = np.maximum(Ei[:, i] - 1, 0)
                G[start:start + len(Xc), i] = self._poly(P, Ei, self._coef * self._E[:, i])
            start += len(Xc)
        return G

    def radius(self, X):
        # Near the origin r^l·Y is flat (all derivatives up to l vanish), and the
        # global bound would make steps crawl; a ball of radius ~|x| has a bound
        # ~(2|x|)^l that shrinks with it, so the convergence rate stays fixed.
        rx = np.linalg.norm(as_points(X, "X"), axis=1)
        return np.minimum(SPH_DOMAIN * self.r - rx, rx + SPH_NEAR * self.r)

    def lower_bound(self, X, R):
        # B(x, R) lies in B(0, |x| + R), where |f| <= (|x| + R)^l max|Y| (maximum principle)
        rx = np.linalg.norm(as_points(X, "X"), axis=1)
        return -((rx + np.asarray(R)) ** self.l) * self._ymax

    def interval(self, origins, directions):
        """Entry and exit of the rays through the sphere |x| <= radius (unit directions)."""
        return ball_interval(origins, directions, self.r)


def ball_interval(origins, directions, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Where rays with unit ``directions`` enter and leave the ball |x| <= r.

    Returns ``(t0, t1)``, (k,) float64 each: ``t0`` clamped to 0 for origins inside,
    and ``(inf, -inf)`` for rays that miss.
    """
    b = np.einsum("ij,ij->i", origins, directions)
    c = np.einsum("ij,ij->i", origins, origins) - r * r
    disc = b * b - c
    s = np.sqrt(np.maximum(disc, 0.0))
    t0 = np.where(disc >= 0, -b - s, np.inf)
    t1 = np.where(disc >= 0, -b + s, -np.inf)
    return np.maximum(t0, 0.0), t1


class DipoleSum:
    """Winding number of an oriented point cloud: f(x) = Σ a_i n_i·(p_i − x) / (4π|p_i − x|³).

    Barill et al. 2018 ("Fast winding numbers for soups and clouds"); its
    1/2 level set reconstructs a surface from points with normals. The ball
    is R = ¼·min_i |x − p_i| and on it |f| <= Σ a_i / (4π(|x − p_i| − R)²).

    Parameters
    ----------
    P, N : (n, 3) float64
        Points and their (outward) normals.
    A : (n,) float64, optional
        Area weight of each point (default: equal weights summing to the
        area of the points' bounding sphere divided by n... i.e. 4πr²/n).
    level : float

    Example
    -------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere(3)
    >>> f = DipoleSum(s.triangles_center, s.face_normals, s.area_faces)
    >>> f.value([[0, 0, 0], [3, 0, 0]]).round(2).tolist()
    [1.0, 0.0]
    """

    dim = 3
    period = None

    def __init__(self, P, N, A=None, *, level: float = 0.5):
        P = as_points(P, "P", allow_empty=False)
        N = as_points(N, "N")
        if N.shape != P.shape:
            raise MeshError(f"N must have shape {P.shape}, got {N.shape}")
        nn = np.linalg.norm(N, axis=1)
        if nn.min() == 0:
            raise MeshError(f"N has {int((nn == 0).sum())} zero normals")
        N = N / nn[:, None]
        lo, hi = P.min(axis=0), P.max(axis=0)
        if A is None:
            rad = 0.5 * np.linalg.norm(hi - lo)
            A = np.full(len(P), FOUR_PI * rad * rad / len(P))
        A = np.ascontiguousarray(np.asarray(A, dtype=np.float64).reshape(-1))
        if A.shape != (len(P),) or not np.isfinite(A).all() or A.min() < 0:
            raise MeshError(f"A must be {len(P)} finite non-negative areas")
        self.P, self.N, self.A = P, np.ascontiguousarray(N), A
        self.level = float(level)
        pad = 0.05 * np.linalg.norm(hi - lo)
        self.bounds = np.stack([lo - pad, hi + pad])

    def evaluate(self, X):
        X = as_points(X, "X")
        f, G, dmin = _dipole_kernel(X, self.P, self.N, self.A)
        return f, G, DIPOLE_RADIUS_FRACTION * dmin

    def value(self, X):
        return self.evaluate(X)[0]

    def gradient(self, X):
        return self.evaluate(X)[1]

    def radius(self, X):
        return self.evaluate(X)[2]

    def lower_bound(self, X, R):
        X = as_points(X, "X")
        return -_dipole_bound(X, np.ascontiguousarray(R, dtype=np.float64), self.P, self.A)


class Gyroid:
    """The gyroid sin x cos y + sin y cos z + sin z cos x as the w = 0 slice of a 4D harmonic function.

    F(x, w) = g(kx)·cosh(√2·k·w) is harmonic in R⁴ (Δg = −2k²g), so the
    tracer uses the 4D step. |g| <= 3/2, so on a 4D ball of radius R,
    F >= c = −1.5·cosh(√2·k·R). F is entire; R is fixed at ``ball / k``.

    Parameters
    ----------
    frequency : float
        k; one cell has side 2π/k.
    half_size : float
        The rendered box is [−half_size, half_size]³.
    level : float
    ball : float
        Ball radius in units of 1/k (a trade-off between R and how loose c is).

    Example
    -------
    >>> g = Gyroid()
    >>> float(g.value([[0.0, 0.0, 0.0]])[0])
    0.0
    """

    dim = 4
    period = None

    def __init__(self, *, frequency: float = 1.0, half_size: float = 2 * np.pi, level: float = 0.0,
                 ball: float = 1.0):
        if not (frequency > 0 and half_size > 0 and ball > 0):
            raise MeshError("gyroid frequency, half_size and ball must be > 0")
        if abs(level) >= 1.5:
            raise MeshError(f"the gyroid takes values in [-1.5, 1.5]; level {level} is empty")
        self.k, self.level = float(frequency), float(level)
        self.R = float(ball) / self.k
        self.bounds = np.array([[-half_size] * 3, [half_size] * 3], dtype=np.float64)
        self._c = -1.5 * math.cosh(math.sqrt(2.0) * self.k * self.R)

    def value(self, X):
        X = as_points(X, "X") * self.k
        s, c = np.sin(X), np.cos(X)
        return s[:, 0] * c[:, 1] + s[:, 1] * c[:, 2] + s[:, 2] * c[:, 0]

    def gradient(self, X):
        X = as_points(X, "X") * self.k
        s, c = np.sin(X), np.cos(X)
        G = np.stack([
            c[:, 0] * c[:, 1] - s[:, 2] * s[:, 0],
            c[:, 1] * c[:, 2] - s[:, 0] * s[:, 1],
            c[:, 2] * c[:, 0] - s[:, 1] * s[:, 2],
        ], axis=1)
        return self.k * G

    def radius(self, X):
        return np.full(len(X), self.R)

    def lower_bound(self, X, R):
        return np.full(len(X), self._c)


# --- kernels ----------------------------------------------------------------
# Each kernel is compiled twice: threaded for big batches, serial for the
# small ones at the end of a wavefront, where starting threads costs more
# than the work (about 2 ms per call on this shared 2-core machine).

PARALLEL_MIN = 1024
"""Batches smaller than this run the serial kernel."""


def _dual(py):
    par = numba.njit(parallel=True, cache=True)(py)
    ser = numba.njit(parallel=False, cache=True)(py)

    def run(Q, *args):
        return (par if len(Q) >= PARALLEL_MIN else ser)(Q, *args)

    run.__doc__ = py.__doc__
    return run


def _segment_clear_py(Q, D, t0, t1, centers, radii, areas, target):  # pragma: no cover - compiled
    """Per ray: Σ A_i / (dist([t0, t1], c_i) − r_i)² < target."""
    n = Q.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in numba.prange(n):
        dd = D[i, 0] * D[i, 0] + D[i, 1] * D[i, 1] + D[i, 2] * D[i, 2]
        s = 0.0
        for c in range(centers.shape[0]):
            e0 = centers[c, 0] - Q[i, 0]
            e1 = centers[c, 1] - Q[i, 1]
            e2 = centers[c, 2] - Q[i, 2]
            tc = (e0 * D[i, 0] + e1 * D[i, 1] + e2 * D[i, 2]) / dd if dd > 0.0 else t0[i]
            tc = min(max(tc, t0[i]), t1[i])
            d0 = e0 - tc * D[i, 0]
            d1 = e1 - tc * D[i, 1]
            d2 = e2 - tc * D[i, 2]
            g = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[c]
            if g <= 0.0:
                s = np.inf
                break
            s += areas[c] / (g * g)
        out[i] = s < target
    return out


def _area_skip_py(Q, centers, radii, areas, target):  # pragma: no cover - compiled
    """Largest r (found by bisection) with Σ A_i / (|x − c_i| − r_i − r)² < target
    (:func:`meshfix.trace.march_kernel.area_skip`, the march's)."""
    n = Q.shape[0]
    out = np.zeros(n)
    for i in numba.prange(n):
        gb = np.empty(centers.shape[0])
        out[i] = area_skip(Q[i, 0], Q[i, 1], Q[i, 2], centers, radii, areas, target, gb)
    return out


def _dipole_kernel_py(Q, P, N, A):  # pragma: no cover - compiled
    n = Q.shape[0]
    f = np.zeros(n)
    G = np.zeros((n, 3))
    dmin = np.zeros(n)
    inv4pi = 1.0 / (4.0 * np.pi)
    for i in numba.prange(n):
        s = 0.0
        g0 = g1 = g2 = 0.0
        d2min = np.inf
        for j in range(P.shape[0]):
            r0, r1, r2 = P[j, 0] - Q[i, 0], P[j, 1] - Q[i, 1], P[j, 2] - Q[i, 2]
            r2s = r0 * r0 + r1 * r1 + r2 * r2
            d2min = min(d2min, r2s)
            if r2s == 0.0:
                continue
            rl = np.sqrt(r2s)
            inv3 = 1.0 / (r2s * rl)
            nr = N[j, 0] * r0 + N[j, 1] * r1 + N[j, 2] * r2
            s += A[j] * nr * inv3
            # ∇_x [n·r / |r|³] with r = p − x:  −n/|r|³ + 3 (n·r) r / |r|⁵
            k5 = 3.0 * nr * inv3 / r2s
            g0 += A[j] * (-N[j, 0] * inv3 + k5 * r0)
            g1 += A[j] * (-N[j, 1] * inv3 + k5 * r1)
            g2 += A[j] * (-N[j, 2] * inv3 + k5 * r2)
        f[i] = s * inv4pi
        G[i, 0] = g0 * inv4pi
        G[i, 1] = g1 * inv4pi
        G[i, 2] = g2 * inv4pi
        dmin[i] = np.sqrt(d2min)
    return f, G, dmin


def _dipole_bound_py(Q, R, P, A):  # pragma: no cover - compiled
    n = Q.shape[0]
    out = np.zeros(n)
    for i in numba.prange(n):
        s = 0.0
        for j in range(P.shape[0]):
            r0, r1, r2 = P[j, 0] - Q[i, 0], P[j, 1] - Q[i, 1], P[j, 2] - Q[i, 2]
            g = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2) - R[i]
            s += A[j] / (g * g) if g > 0.0 else np.inf
        out[i] = s / (4.0 * np.pi)
    return out


_area_skip = _dual(_area_skip_py)
_segment_clear = _dual(_segment_clear_py)
_dipole_kernel = _dual(_dipole_kernel_py)
_dipole_bound = _dual(_dipole_bound_py)


stamp_callees(globals())  # their on-disk caches go stale with the kernels they call in other files
