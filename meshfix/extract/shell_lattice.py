"""The lattice a sheet's shell points are rounded to, shared by its direct shell
(:mod:`meshfix.extract.offset_shell`) and its convex pieces (:mod:`meshfix.extract.thicken`)."""

from __future__ import annotations

import math

import numpy as np

SNAP = 1e-9
"""The shell's points are rounded to a lattice of about this times its thickness (:func:`snap_step`)."""


def snap_step(thickness: float) -> float:
    """The lattice the shell's points are rounded to: the power of two just below
    :data:`SNAP` times the thickness.

    Coplanar neighbours have float normals that differ in their last bits, so the same corner
    offset along each lands a few ulps apart, and manifold3d's union of the two prisms then pinches
    there (two vertices on one position, with an unclean contact). On the lattice the corners are one
    point. Rounding moves a point by at most √3/2 of the step, which the Hausdorff bound absorbs
    (T/2 · (1 + 2·SNAP) at most).
    """
    return 2.0 ** math.floor(math.log2(SNAP * thickness))


def snap_points(P, q: float) -> np.ndarray:
    """P rounded to multiples of q (a power of two: exact in float64 while |P|/q < 2**53)."""
    return np.round(P / q) * q
