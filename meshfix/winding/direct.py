"""The exact winding number of a few points: the sum of the faces' solid angles, one face at a time.

``igl.winding_number`` (the exact method of :func:`meshfix.winding.gwn.winding_number`) builds a
hierarchy of the faces on every call, about 3 µs per face (60 ms at 20k faces), and then answers each
point fast. The straddle labels of a closed input ask it for two points a patch
(:mod:`meshfix.extract.exact.patch_labels`), where summing the van Oosterom–Strackee solid angle of
every face at every point costs far less: 0.1-0.3 µs per point and face in numpy, about 0.01 µs
compiled (:func:`cheaper` says which costs less). Both are the exact sum (no far-field
expansion); the figures agree with libigl's to rounding (1e-12).

Van Oosterom and Strackee 1983: with a, b, c the corners relative to the point,
Ω = 2 atan2(a·(b×c), |a||b||c| + (a·b)|c| + (b·c)|a| + (c·a)|b|), and w = ΣΩ / 4π.
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import made, njit, prange

NUMPY_MAX_POINTS = 8
"""Points up to which the numpy sum (0.15-0.25 µs per point and face) costs less than libigl's
hierarchy (about 3 µs per face), on a mesh that does not run compiled."""

COMPILED_MAX_POINTS = 64
"""Points up to which the compiled sum (0.01-0.03 µs per point and face) costs less than libigl's
hierarchy."""

COMPILED_MIN_FACES = 10_000
"""From this many faces up the sum runs compiled (the exact repair of such an input compiles its
kernels anyway: :data:`meshfix.extract.crossing_filter.COMPILED_MIN_FACES`); below it, only once the
kernel is made in this process."""

BLOCK = 4096
"""Faces per task of the compiled sum; the partial sums are added in block order, so the figures do
not depend on the number of threads."""


PARALLEL_MIN_WORK = 1_000_000
"""Points times faces below which the compiled sum runs on one thread (waking the thread team costs
more than the sum there); both give the same figures bit for bit."""


def cheaper(n_faces: int, n_points: int) -> bool:
    """Whether :func:`direct_winding_number` costs less than ``igl.winding_number`` for this many
    faces and points."""
    return n_points <= (COMPILED_MAX_POINTS if _compiled(n_faces) else NUMPY_MAX_POINTS)


def _compiled(n_faces: int) -> bool:
    return n_faces >= COMPILED_MIN_FACES or made(_solid_angle_sums_serial)


def direct_winding_number(V, F, Q) -> np.ndarray:
    """Generalized winding number of (V, F) at Q, by summing every face's solid angle.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    Q : (k, 3) float64

    Returns
    -------
    W : (k,) float64

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> direct_winding_number(V, F, np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])).round(12)
    array([1., 0.])
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    Q = np.ascontiguousarray(Q, np.float64).reshape(-1, 3)
    if len(Q) == 0 or len(F) == 0:
        return np.zeros(len(Q))
    if not _compiled(len(F)):
        return _sums_numpy(V, F, Q)
    kernel = _solid_angle_sums if len(Q) * len(F) >= PARALLEL_MIN_WORK else _solid_angle_sums_serial
    partial = kernel(V, F, Q, BLOCK)  # (blocks, k)
    return partial.sum(axis=0) / (4.0 * np.pi)


def _sums_numpy(V, F, Q) -> np.ndarray:
    """(k,) w at Q in numpy, a few points at a time (at most about 64k point-face pairs per step)."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]  # (m, 3) each
    step = max(1, 65_536 // len(F))
    out = np.empty(len(Q))
    for s in range(0, len(Q), step):
        q = Q[s : s + step, None, :]  # (j, 1, 3)
        a, b, c = A[None] - q, B[None] - q, C[None] - q  # (j, m, 3)
        la, lb, lc = (np.sqrt(np.einsum("jmd,jmd->jm", x, x)) for x in (a, b, c))
        det = np.einsum("jmd,jmd->jm", a, np.cross(b, c))
        div = (la * lb * lc + np.einsum("jmd,jmd->jm", a, b) * lc + np.einsum("jmd,jmd->jm", b, c) * la
               + np.einsum("jmd,jmd->jm", c, a) * lb)
        out[s : s + step] = 2.0 * np.arctan2(det, div).sum(axis=1)
    return out / (4.0 * np.pi)


@njit(cache=True, parallel=True)
def _solid_angle_sums(V, F, Q, block):  # pragma: no cover - compiled
    """(blocks, k) sums of the solid angles of faces ``block*i : block*(i+1)`` at each point."""
    m, k = F.shape[0], Q.shape[0]
    nb = (m + block - 1) // block
    out = np.zeros((nb, k))
    for t in prange(nb * k):
        out[t // k, t % k] = _block_sum(V, F, Q, block, t // k, t % k)
    return out


@njit(cache=True)
def _solid_angle_sums_serial(V, F, Q, block):  # pragma: no cover - compiled
    """:func:`_solid_angle_sums` on one thread."""
    m, k = F.shape[0], Q.shape[0]
    nb = (m + block - 1) // block
    out = np.zeros((nb, k))
    for t in range(nb * k):
        out[t // k, t % k] = _block_sum(V, F, Q, block, t // k, t % k)
    return out


@njit(cache=True, inline="always")
def _block_sum(V, F, Q, block, i, j):  # pragma: no cover - compiled
    """The sum of the solid angles of faces ``block*i : block*(i+1)`` at point j."""
    m = F.shape[0]
    qx, qy, qz = Q[j, 0], Q[j, 1], Q[j, 2]
    s = 0.0
    for f in range(i * block, min(m, (i + 1) * block)):
        ia, ib, ic = F[f, 0], F[f, 1], F[f, 2]
        ax, ay, az = V[ia, 0] - qx, V[ia, 1] - qy, V[ia, 2] - qz
        bx, by, bz = V[ib, 0] - qx, V[ib, 1] - qy, V[ib, 2] - qz
        cx, cy, cz = V[ic, 0] - qx, V[ic, 1] - qy, V[ic, 2] - qz
        la = np.sqrt(ax * ax + ay * ay + az * az)
        lb = np.sqrt(bx * bx + by * by + bz * bz)
        lc = np.sqrt(cx * cx + cy * cy + cz * cz)
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        div = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (bx * cx + by * cy + bz * cz) * la
               + (cx * ax + cy * ay + cz * az) * lb)
        s += 2.0 * np.arctan2(det, div)
    return s
