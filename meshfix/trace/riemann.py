"""Riemann surfaces as graphs: the level set F(x, y, z) = f(x, y) − z = level, f = Re or Im of g(x + iy).

Gillespie, Yang, Botsch, Crane, "Ray Tracing Harmonic Functions" (SIGGRAPH
2024) trace the classic pictures of Riemann surfaces (Jahnke, Emde & Lösch's
tables) directly: g is complex-analytic, so f is harmonic in the plane and F
is harmonic in space. Multi-valued g gives several sheets:

- ``log``: Re log w = ln|w| (one sheet), Im log w = arg w (the helicoid;
  angle-valued with period 2π, like the solid angle);
- ``root`` (and ``sqrt`` = ``root:2``): w^(1/n), n sheets;
- ``pow``: w^n, and ``exp``: e^w (one sheet, entire).

The certified step
------------------
F is unbounded, so no constant c bounds it below. On a ball B(p, R) that
avoids the branch line (the z axis, for ``log`` and ``root``), every sheet is
a single-valued harmonic function F_k, and by the Cauchy–Riemann equations
|∇f_k| = |g_k'|, so |∇F_k| = √(1 + |g_k'|²) <= √(1 + G²) with

- ``pow``:  G = n·(|w₀| + R)^(n−1)          (|w| <= |w₀| + R on the disc),
- ``exp``:  G = e^(x₀ + R)                  (Re w <= x₀ + R),
- ``log``:  G = 1 / (|w₀| − R),
- ``root``: G = (|w₀| − R)^(1/n − 1) / n    (|g_k'| = |w|^(1/n − 1)/n on every sheet),

over the disc |w − w₀| <= R that contains the ball's shadow (w₀ = x₀ + iy₀).
The ball is convex, so F_k(q) >= F_k(p) − M with M = R·√(1 + G²): the lower
bound is c_k = F_k(p) − M (and F_k <= F_k(p) + M above). Harnack's step with
a = (F_k(p) − c_k)/(level − c_k) = M / (M ± |F_k(p) − level|) is then
certified for sheet k; a level farther than M from F_k(p) is out of reach and
the step is R. The step taken is the smallest over the sheets (and, for the
helicoid, over the two nearest levels level + 2πj). On the singular ``log``
and ``root``, R = ½·|w₀|.

Near the branch line the balls shrink. There :meth:`RiemannGraph.skip_radius`
certifies a ball that may contain the line, from bounds on the values alone:
on B(p, r), |w| <= |w₀| + r, so every sheet of the root has |f| <= (|w₀| + r)^(1/n)
and ln|w| <= ln(|w₀| + r); with |z − z₀| <= r, the level is out of reach
when those bounds keep F from it.
"""

from __future__ import annotations

import math

import numpy as np

from meshfix._validate import as_points
from meshfix.errors import MeshError
from meshfix.trace.harnack import harnack_step

NAMES = ("log", "sqrt", "root", "pow", "exp")
"""The named analytic functions g."""
PARTS = ("re", "im")
ROOT_MAX = 12
"""Most sheets of ``root:N`` (the cost of a step grows with the sheets)."""
POW_MAX = 16
"""Highest power of ``pow:N``: G grows like N·r^(N-1), and the steps shrink with 1/G."""
SINGULAR_BALL = 0.5
"""On ``log`` and ``root`` the ball radius is R = 0.5·|w₀| (the distance to the branch line, halved)."""
ENTIRE_BALL = 0.5
"""On ``pow`` and ``exp`` (entire) the ball radius is fixed at R = 0.5·radius."""
SKIP_MARGIN = 0.99
"""The value-bound skip near the branch line is shrunk by this factor against rounding."""
TWO_PI = 2.0 * math.pi

_DEFAULTS = {
    # name: (radius of the disc, default z range as a function of the radius)
    "log": 2.0,
    "root": 1.5,
    "pow": 1.0,
    "exp": 2.0,
}


class RiemannGraph:
    """The graph z = f(x, y) − level, f = Re or Im of g(x + iy), as a level set of F = f − z.

    Parameters
    ----------
    name : {"log", "sqrt", "root", "pow", "exp"}
        g: log w, √w, w^(1/n), w^n or e^w.
    n : int, optional
        The root (2..ROOT_MAX) or power (1..POW_MAX); required for ``root`` and ``pow``.
    part : {"re", "im"}
        Which part of g is f (default ``"im"`` for ``log``, the helicoid, else ``"re"``).
    radius : float, optional
        The rendered disc |x + iy| <= radius (default 2 for log and exp, 1.5 for roots, 1 for pow).
    zrange : (float, float), optional
        The rendered heights (default: the range of f over the disc, cut to ±2π for the helicoid,
        ±e^radius for exp and at ln(radius) − 3 below for Re log).
    level : float
        Target level of F (the graph z = f − level). Trace at this level: the steps hold at
        any level, but ``value`` and ``gradient`` (the hit normals) follow the sheet nearest
        this one.

    Attributes
    ----------
    sheets : int
        Number of sheets (n for roots, else 1).
    period : float or None
        2π for Im log (angle-valued), else None.

    Example
    -------
    >>> f = RiemannGraph("sqrt")                  # z = ±Re √(x + iy), two sheets
    >>> f.sheet_values([[4.0, 0.0, 1.0]]).round(6).tolist()
    [[1.0, -3.0]]
    """

    dim = 3

    def __init__(self, name: str, *, n: int | None = None, part: str | None = None,
                 radius: float | None = None, zrange=None, level: float = 0.0):
        name = str(name).lower()
        if name not in NAMES:
            raise MeshError(f"riemann function must be one of {', '.join(NAMES)}, got {name!r}")
        if name == "sqrt":
            if n not in (None, 2):
                raise MeshError(f"sqrt takes no N (it is root:2), got {n}")
            name, n = "root", 2
        if name == "root":
            if n is None or int(n) != n or not 2 <= n <= ROOT_MAX:
                raise MeshError(f"root:N needs an integer N in 2..{ROOT_MAX}, got {n}")
        elif name == "pow":
            if n is None or int(n) != n or not 1 <= n <= POW_MAX:
                raise MeshError(f"pow:N needs an integer N in 1..{POW_MAX}, got {n}")
        elif n is not None:
            raise MeshError(f"{name} takes no N, got {n}")
        part = ("im" if name == "log" else "re") if part is None else str(part).lower()
        if part not in PARTS:
            raise MeshError(f"part must be 're' or 'im', got {part!r}")
        radius = _DEFAULTS[name] if radius is None else float(radius)
        if not (math.isfinite(radius) and radius > 0):
            raise MeshError(f"radius must be > 0, got {radius}")
        if not math.isfinite(level):
            raise MeshError(f"level must be finite, got {level}")
        self.name, self.n, self.part = name, None if n is None else int(n), part
        self.r, self.level = radius, float(level)
        self.singular = name in ("log", "root")
        self.sheets = self.n if name == "root" else 1
        self.period = TWO_PI if (name, part) == ("log", "im") else None
        if zrange is None:
            zrange = self._default_zrange()
        z0, z1 = (float(v) for v in zrange)
        if not (math.isfinite(z0) and math.isfinite(z1) and z0 < z1):
            raise MeshError(f"zrange must be two finite heights, low < high, got {zrange}")
        self.bounds = np.array([[-radius, -radius, z0], [radius, radius, z1]], dtype=np.float64)

    def _default_zrange(self):
        r, L = self.r, self.level
        if self.name == "pow":
            top = r**self.n
        elif self.name == "root":
            top = r ** (1.0 / self.n)
        elif self.name == "exp":
            top = math.exp(r)
        elif self.part == "im":  # the helicoid: two turns
            top = TWO_PI
        else:  # ln|w| <= ln r, and -inf at the axis: cut three units below
            return (math.log(r) - 3.0 - L, math.log(r) - L)
        return (-top - L, top - L)

    def __repr__(self) -> str:
        n = "" if self.n is None else f", n={self.n}"
        return f"RiemannGraph({self.name!r}{n}, part={self.part!r}, radius={self.r:g})"

    # --- values -------------------------------------------------------------

    def _g(self, X):
        """g on every sheet (k, S) complex, g' (k, S) complex, |w| (k,), for points X (k, 3)."""
        w = X[:, 0] + 1j * X[:, 1]  # (k,)
        rho = np.abs(w)
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.name == "pow":
                g = w**self.n
                dg = self.n * w ** (self.n - 1)
            elif self.name == "exp":
                g = np.exp(w)
                dg = g
            elif self.name == "log":
                g = np.log(np.where(rho > 0, w, np.nan))
                dg = 1.0 / w
            else:  # root: the n sheets w^(1/n)·e^(2πik/n)
                n = self.n
                theta = np.angle(w)
                k = np.arange(n)
                g = (rho ** (1.0 / n))[:, None] * np.exp(1j * (theta[:, None] + TWO_PI * k[None]) / n)
                dg = g / (n * w[:, None])
        if g.ndim == 1:
            g, dg = g[:, None], dg[:, None]
        return g, dg, rho

    def sheet_values(self, X):
        """F = f − z on every sheet: (k, S) float64 (S = ``sheets``; sheet j of a root is arg w + 2πj)."""
        X = as_points(X, "X")
        g = self._g(X)[0]
        f = g.real if self.part == "re" else g.imag
        return f - X[:, 2:3]

    def _nearest(self, V):
        """Index (k,) of the sheet whose value is nearest the level."""
        return np.argmin(np.abs(np.nan_to_num(V - self.level, nan=np.inf)), axis=1)

    def value(self, X):
        """F on the sheet nearest ``level`` (k,); for Im log the principal value arg w − z."""
        V = self.sheet_values(X)
        return V[np.arange(len(V)), self._nearest(V)]

    def gradient(self, X):
        """∇F (k, 3) on the sheet nearest ``level``: (Re g', −Im g', −1) or (Im g', Re g', −1)."""
        return self._value_gradient(as_points(X, "X"))[1]

    def _value_gradient(self, X):
        g, dg, _rho = self._g(X)
        V = (g.real if self.part == "re" else g.imag) - X[:, 2:3]
        rows = np.arange(len(X))
        j = self._nearest(V)
        d = dg[rows, j]
        G = np.empty((len(X), 3))
        if self.part == "re":
            G[:, 0], G[:, 1] = d.real, -d.imag
        else:
            G[:, 0], G[:, 1] = d.imag, d.real
        G[:, 2] = -1.0
        return V[rows, j], G

    # --- the ball and the bound ---------------------------------------------

    def radius(self, X):
        """Ball radius R (k,): ½·|w₀| on ``log`` and ``root`` (0 on the branch line), 0.5·radius otherwise."""
        X = as_points(X, "X")
        if self.singular:
            return SINGULAR_BALL * np.hypot(X[:, 0], X[:, 1])
        return np.full(len(X), ENTIRE_BALL * self.r)

    def gradient_bound(self, X, R):
        """G (k,): a bound on |g'| over the disc |w − w₀| <= R, on every sheet (see the module docstring)."""
        X = as_points(X, "X")
        R = np.broadcast_to(np.asarray(R, dtype=np.float64), (len(X),))
        rho = np.hypot(X[:, 0], X[:, 1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.name == "pow":
                return self.n * (rho + R) ** (self.n - 1)
            if self.name == "exp":
                return np.exp(X[:, 0] + R)
            gap = rho - R
            if self.name == "log":
                G = 1.0 / gap
            else:
                G = gap ** (1.0 / self.n - 1.0) / self.n
            return np.where(gap > 0, G, np.inf)

    def oscillation(self, X, R):
        """M (k,): every sheet stays within F_k(p) ± M on B(p, R): M = R·√(1 + G²)."""
        R = np.asarray(R, dtype=np.float64)
        G = self.gradient_bound(X, R)
        with np.errstate(over="ignore", invalid="ignore"):
            return np.where(R > 0, R * np.hypot(1.0, G), 0.0)

    def lower_bound(self, X, R):
        """c (k,) = F(p) − M: a lower bound on B(p, R) of the sheet nearest the level."""
        return self.value(X) - self.oscillation(X, R)

    def safe_radius(self, f, R, X, level, safety):
        """Harnack step ρ (k,) certified on every sheet, and the gap (k,) to the nearest level.

        Parameters
        ----------
        f : (k,) float64
            Unused (the values of all sheets are recomputed at X).
        R : (k,) float64
        X : (k, 3) float64
        level : float
        safety : float
            Scales M (a larger M only shortens the steps).
        """
        R = np.asarray(R, dtype=np.float64)
        V = self.sheet_values(X) - level  # (k, S)
        M = (self.oscillation(X, R) * safety)[:, None]  # (k, 1)
        if self.period is not None:
            val = np.mod(V, self.period)
            D = np.concatenate([val, val - self.period], axis=1)  # the level below, and above
        else:
            D = V
        D = np.nan_to_num(D, nan=0.0)
        A = np.abs(D)
        with np.errstate(divide="ignore", invalid="ignore"):
            # above the level (D > 0): c = F − M, a = M/(M − D); below: a = M/(M + |D|)
            a = np.where(D > 0, M / (M - A), M / (M + A))
            s = harnack_step(np.where(np.isfinite(a) & (a > 0), a, 1.0), self.dim)
        s = np.where(A >= M, 1.0, s)  # the level lies outside F ± M: out of reach on the ball
        s = np.where(M > 0, s, 0.0)
        rho = R * s.min(axis=1)
        return rho, A.min(axis=1)

    def skip_radius(self, X):
        """Radius (k,) of a ball around each point that no sheet's level set enters, from value bounds.

        The ball may contain the branch line. For ``root``: with h = |z₀ + level|,
        r = 0.99·min(h/2, (h/2)^n − |w₀|) keeps (|w₀| + r)^(1/n) + r < h, so
        |f_k − z − (−z₀)| stays below h. For Re log: with h = z₀ + level,
        r = 0.99·min(h/2, e^(h/2) − |w₀|) keeps ln(|w₀| + r) + r < h, so F < level.
        0 elsewhere (the helicoid, and the entire functions, need no skip).
        """
        X = as_points(X, "X")
        out = np.zeros(len(X))
        if self.name == "root":
            h = 0.5 * np.abs(X[:, 2] + self.level)
            far = h**self.n
        elif (self.name, self.part) == ("log", "re"):
            h = 0.5 * (X[:, 2] + self.level)
            with np.errstate(over="ignore"):
                far = np.exp(np.minimum(h, 700.0))
        else:
            return out
        rho = np.hypot(X[:, 0], X[:, 1])
        r = SKIP_MARGIN * np.minimum(h, far - rho)
        return np.where(h > 0, np.maximum(r, 0.0), 0.0)

    def evaluate(self, X):
        """F (k,), ∇F (k, 3) on the sheet nearest the level, and the ball radius R (k,)."""
        X = as_points(X, "X")
        f, G = self._value_gradient(X)
        return f, G, self.radius(X)

    def interval(self, origins, directions):
        """Entry and exit of the rays through the cylinder x² + y² <= radius² (unit directions)."""
        ox, oy = origins[:, 0], origins[:, 1]
        dx, dy = directions[:, 0], directions[:, 1]
        a = dx * dx + dy * dy
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - self.r**2
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = b * b - a * c
            s = np.sqrt(np.maximum(disc, 0.0))
            t0 = np.where(a > 0, (-b - s) / a, np.where(c <= 0, 0.0, np.inf))
            t1 = np.where(a > 0, (-b + s) / a, np.where(c <= 0, np.inf, -np.inf))
        miss = (a > 0) & (disc < 0)
        t0, t1 = np.where(miss, np.inf, t0), np.where(miss, -np.inf, t1)
        return np.maximum(t0, 0.0), t1


def riemann_surface(name: str, *, n: int | None = None, part: str | None = None, **kwargs) -> RiemannGraph:
    """The Riemann surface of a named analytic function as a graph; see :class:`RiemannGraph`.

    Example
    -------
    >>> riemann_surface("log").period == 2 * math.pi          # Im log: the helicoid
    True
    """
    return RiemannGraph(name, n=n, part=part, **kwargs)
