"""Hyperspherical harmonics: harmonic homogeneous polynomials in 4D, sliced at a fixed fourth coordinate.

The 4D analogue of r^l·Y_lm (Gillespie, Yang, Botsch, Crane, "Ray Tracing
Harmonic Functions", SIGGRAPH 2024, traces them as 3D slices with the 4D
Harnack step, as :class:`meshfix.trace.functions.Gyroid` is).

Construction
------------
In complex coordinates z₁ = x + iy, z₂ = z + iw, write ζ₁ = z₁ (or its
conjugate when m₁ < 0), ζ₂ likewise for m₂, a = |m₁|, b = |m₂|, s = |z₁|²,
t = |z₂|². The 4D Laplacian is 4(∂²/∂z₁∂z̄₁ + ∂²/∂z₂∂z̄₂), and for
φ = ζ₁^a ζ₂^b (holomorphic or antiholomorphic in each variable)

    Δ(φ s^i t^j) = 4φ [i(a + i) s^(i−1) t^j + j(b + j) s^i t^(j−1)].

So h = φ·Σ_{i=0..k} c_i s^i t^(k−i) with c₀ = 1 and
c_{i+1} = −c_i (k − i)(b + k − i) / ((i + 1)(a + i + 1)) is harmonic, homogeneous
of degree l = a + b + 2k (the Jacobi-polynomial harmonics of the Hopf
coordinates). Its real part (the imaginary part for the "negative" orders,
m₁ < 0, or m₁ = 0 and m₂ < 0, as for real spherical harmonics) is the real
hyperspherical harmonic H_{l,m₁,m₂}; over all (m₁, m₂) with |m₁| + |m₂| <= l
and l − |m₁| − |m₂| even they span the (l + 1)² harmonics of degree l.

The bound
---------
|h|² on the unit 3-sphere (s + t = 1) is the polynomial
P(s) = s^a (1 − s)^b q(s, 1 − s)² of degree l in s. On [0, 1], Markov's
inequality gives |P'| <= 2l²·max P, so sampling P at N evenly spaced points
with spacing δ bounds max P <= max_samples P / (1 − δ·l²). With H the square
root of that, |h| <= H·|x|^l, and on the 4D ball B((x, w), R) (maximum
principle) h >= c = −H·(|(x, w)| + R)^l.
"""

from __future__ import annotations

import math

import numpy as np

from meshfix._validate import as_points
from meshfix.errors import MeshError
from meshfix.trace.functions import ball_interval

HSPH_MAX_DEGREE = 16
"""Highest degree l accepted: as for spherical harmonics, the bound c loosens like (1.25)^l, and
above about l = 8 many rays run out of steps near the nodal surfaces."""
HSPH_DOMAIN = 1.25
"""The ball radius is at most R = 1.25·ρ - |(x, w)|, with ρ = |(radius, w)| the largest 4D norm on the
slice's rendered ball (as for spherical harmonics, where w = 0), so that every point of it gets a ball."""
HSPH_NEAR = 0.05
"""Near the origin the ball radius is |(x, w)| + 0.05·radius instead."""
HSPH_SLICE = 0.3
"""Default fourth coordinate w of the slice, in units of the radius."""
HSPH_MAX_SLICE = 100.0
"""Largest |w| of a slice, in units of the radius: there h is about w^l and varies over the ball by
a factor of 1/w², so its level sets there drown in rounding long before float64 overflows."""
BOUND_SAMPLES_PER_L2 = 20
"""Samples per l² for the bound on |h| over the 3-sphere (Markov factor 1/(1 - 1/20))."""


def hopf_coefficients(l: int, a: int, b: int) -> np.ndarray:  # noqa: E741
    """c (k+1,) float64: the radial polynomial of H_{l,±a,±b}, k = (l − a − b)/2 (see the module docstring)."""
    k = (l - a - b) // 2
    c = np.empty(k + 1)
    c[0] = 1.0
    for i in range(k):
        c[i + 1] = -c[i] * (k - i) * (b + k - i) / ((i + 1) * (a + i + 1))
    return c


class HypersphericalHarmonic:
    """The real hyperspherical harmonic H_{l,m₁,m₂}(x, y, z, w) on the slice w = const, in the ball |x| <= radius.

    Harmonic in R⁴, so the tracer takes the 4D Harnack step. See the module
    docstring for the construction and for the bound c = −H·(|(x, w)| + R)^l.

    Parameters
    ----------
    l, m1, m2 : int
        Degree l >= 0 and orders with |m₁| + |m₂| <= l and l − |m₁| − |m₂| even.
    w : float, optional
        The slice's fourth coordinate (default 0.3·radius).
    radius : float
        Radius of the rendered ball.
    level : float
        Target level (0: the nodal surfaces).

    Example
    -------
    >>> f = HypersphericalHarmonic(2, 0, 0, w=0.0)      # |z₂|² − |z₁|² = z² − x² − y² on w = 0
    >>> f.value([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).tolist()
    [-1.0, 1.0]
    """

    dim = 4
    period = None

    def __init__(self, l: int, m1: int, m2: int, *, w: float | None = None, radius: float = 1.0,  # noqa: E741
                 level: float = 0.0):
        ints = all(int(v) == v for v in (l, m1, m2))
        if not ints or l < 0 or abs(m1) + abs(m2) > l or (l - abs(m1) - abs(m2)) % 2:
            raise MeshError("hyperspherical harmonic needs integers l >= 0 and m1, m2 with |m1| + |m2| <= l "
                            f"and l - |m1| - |m2| even, got l={l}, m1={m1}, m2={m2}")
        if l > HSPH_MAX_DEGREE:
            raise MeshError(f"hyperspherical harmonic degree l={l} is above the limit {HSPH_MAX_DEGREE}")
        if not (math.isfinite(radius) and radius > 0):
            raise MeshError(f"radius must be > 0, got {radius}")
        w = HSPH_SLICE * radius if w is None else float(w)
        if not math.isfinite(w) or not math.isfinite(level):
            raise MeshError("w and level must be finite")
        if abs(w) > HSPH_MAX_SLICE * radius:
            raise MeshError(f"hyperspherical harmonic slice w={w:g} is beyond ±{HSPH_MAX_SLICE:g} times the "
                            f"radius {radius:g}")
        self.l, self.m1, self.m2 = int(l), int(m1), int(m2)
        self.a, self.b = abs(self.m1), abs(self.m2)
        self.w, self.r, self.level = w, float(radius), float(level)
        self._domain = HSPH_DOMAIN * math.hypot(self.r, self.w)  # > |(x, w)| on the whole rendered ball
        self.imag = self.m1 < 0 or (self.m1 == 0 and self.m2 < 0)
        self._c = hopf_coefficients(self.l, self.a, self.b)
        self.bounds = np.array([[-radius] * 3, [radius] * 3], dtype=np.float64)
        self.sphere_max = self._sphere_bound()

    def __repr__(self) -> str:
        return f"HypersphericalHarmonic({self.l}, {self.m1}, {self.m2}, w={self.w:g})"

    def _sphere_bound(self) -> float:
        """H >= max |h| on the unit 3-sphere, by sampling |h|² and Markov's inequality."""
        n = BOUND_SAMPLES_PER_L2 * max(self.l, 1) ** 2 + 2
        s = np.linspace(0.0, 1.0, n)
        q = self._radial(s, 1.0 - s)[0]
        P = s**self.a * (1 - s) ** self.b * q * q
        delta = 1.0 / (n - 1)
        return math.sqrt(P.max() / (1.0 - delta * self.l**2))

    def _parts(self, X):
        """ζ₁, ζ₂ (k,) complex, s, t (k,) for points X (k, 3) on the slice."""
        z1 = X[:, 0] + 1j * (X[:, 1] if self.m1 >= 0 else -X[:, 1])
        z2 = X[:, 2] + 1j * (self.w if self.m2 >= 0 else -self.w)
        s = X[:, 0] ** 2 + X[:, 1] ** 2
        t = X[:, 2] ** 2 + self.w**2
        return z1, z2, s, t

    def _radial(self, s, t):
        """q = Σ c_i s^i t^(k−i) and its partial derivatives q_s, q_t, each (k,)."""
        k = len(self._c) - 1
        q = np.zeros_like(s)
        qs = np.zeros_like(s)
        qt = np.zeros_like(s)
        for i, ci in enumerate(self._c):
            q += ci * s**i * t ** (k - i)
            if i:
                qs += ci * i * s ** (i - 1) * t ** (k - i)
            if k - i:
                qt += ci * (k - i) * s**i * t ** (k - i - 1)
        return q, qs, qt

    def _take(self, v):
        return v.imag if self.imag else v.real

    def value(self, X):
        X = as_points(X, "X")
        z1, z2, s, t = self._parts(X)
        q = self._radial(s, t)[0]
        return self._take(z1**self.a * z2**self.b * q)

    def value4(self, X4):
        """h at 4D points (k, 4), for tests of harmonicity off the slice."""
        X4 = np.asarray(X4, dtype=np.float64).reshape(-1, 4)
        z1 = X4[:, 0] + 1j * (X4[:, 1] if self.m1 >= 0 else -X4[:, 1])
        z2 = X4[:, 2] + 1j * (X4[:, 3] if self.m2 >= 0 else -X4[:, 3])
        q = self._radial(np.abs(z1) ** 2, np.abs(z2) ** 2)[0]
        return self._take(z1**self.a * z2**self.b * q)

    def gradient(self, X):
        """∂h/∂x, ∂h/∂y, ∂h/∂z (k, 3) on the slice."""
        X = as_points(X, "X")
        z1, z2, s, t = self._parts(X)
        q, qs, qt = self._radial(s, t)
        a, b = self.a, self.b
        p1 = z1**a
        p2 = z2**b
        d1 = a * z1 ** (a - 1) * p2 if a else np.zeros_like(z1)  # dφ/dζ₁
        d2 = b * z2 ** (b - 1) * p1 if b else np.zeros_like(z2)
        phi = p1 * p2
        sy = 1j if self.m1 >= 0 else -1j  # dζ₁/dy
        G = np.empty((len(X), 3))
        G[:, 0] = self._take(d1 * q + phi * qs * 2 * X[:, 0])
        G[:, 1] = self._take(sy * d1 * q + phi * qs * 2 * X[:, 1])
        G[:, 2] = self._take(d2 * q + phi * qt * 2 * X[:, 2])
        return G

    def _norm4(self, X):
        X = as_points(X, "X")
        return np.sqrt(np.einsum("ij,ij->i", X, X) + self.w**2)

    def radius(self, X):
        rx = self._norm4(X)
        return np.minimum(self._domain - rx, rx + HSPH_NEAR * self.r)

    def lower_bound(self, X, R):
        # the 4D ball B((x, w), R) lies in B(0, |(x, w)| + R), where |h| <= H·(|(x, w)| + R)^l
        return -self.sphere_max * (self._norm4(X) + np.asarray(R)) ** self.l

    def interval(self, origins, directions):
        """Entry and exit of the rays through the ball |x| <= radius (unit directions)."""
        return ball_interval(origins, directions, self.r)
