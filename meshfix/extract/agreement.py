"""Does an output's inside agree with the input's w > 1/2? A sampled check for the certificate.

The exact method (DESIGN.md §7) keeps input triangles and adds fills; a fill
that balloons away from the w = 1/2 sheet (a faired fill on a loop that is not a
disk of the sheet), or a fill spanning the wrong branch, gives a closed, manifold,
crossing-free solid that is still not {w > 1/2}. The other checks cannot see
that; this one samples it: seeded points in the bounding box of input and output,
minus a thin band around both surfaces (where the fast winding number and the
float coordinates of the fills are not to be trusted, and where the two surfaces
may differ by rounding), classified by the output's winding number and by the
input's. The share of points where they disagree estimates the share of the
sampled volume that is wrong.

Fills are piecewise linear at the loop's own edge length, with their vertices on
the curved w = 1/2 sheet, so between their vertices they are off it by up to
about κh²/8 (the sheet's curvature κ, edge length h): points closer to a fill
face than ``FILL_BAND`` of its size (the square root of its area: a sliver's long edge
says nothing of how far it may be off the sheet) are not counted either. A fill that
leaves the sheet by more than that (a balloon, a fill over the wrong branch) is
what the check is for.
"""

from __future__ import annotations

import numpy as np

SAMPLES = 16384
"""Points drawn in the bounding box (about 6e-5 of its volume each)."""

MAX_DISAGREEMENT = 1e-3
"""The check fails when more than this share of the points off the band disagree."""

BAND = 2e-3
"""Points closer than this fraction of the bounding box's diagonal to either surface are not counted."""

FILL_BAND = 0.2
"""Points closer to a fill face than this times the square root of its area are not counted."""

SEED = 20240616


def winding_agreement(V, F, V_in, F_in, fills_from: int | None = None, *, samples: int = SAMPLES,
                      seed: int = SEED, band: float = BAND, max_share: float = MAX_DISAGREEMENT) -> dict:
    """Compare the inside of the closed output (V, F) with w > 1/2 of the input (V_in, F_in).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The output, closed (its winding number is an integer off its surface).
    V_in : (n_in, 3) float64
    F_in : (m_in, 3) int64
        The input as the method saw it (oriented).
    fills_from : int, optional
        ``F[fills_from:]`` are fills, not input triangles (the exact method puts them last).
    samples : int
    seed : int
    band : float
        Fraction of the diagonal around either surface where points are not counted.
    max_share : float

    Returns
    -------
    check : dict
        ``{"ok", "run": True, "samples", "disagreeing", "share", "max_share",
        "output_inside_input_outside", "output_outside_input_inside", "band", "fill_band"}``:
        ``share`` is the disagreeing points off the bands over all the points (the share of the
        bounding box's volume that is wrong, estimated).

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> winding_agreement(V, F, V, F)["disagreeing"]
    0
    """
    Q, inside_out, inside_in, differ = _disagreement(V, F, V_in, F_in, fills_from, samples, seed, band)
    a = int((inside_out[differ] & ~inside_in[differ]).sum())
    b = len(differ) - a
    share = (a + b) / samples
    return {"ok": bool(share <= max_share), "run": True, "samples": int(samples),
            "disagreeing": a + b, "share": float(share), "max_share": float(max_share),
            "output_inside_input_outside": a, "output_outside_input_inside": b, "band": float(band),
            "fill_band": FILL_BAND if fills_from is not None and fills_from < len(F) else None}


def disagreeing_points(V, F, V_in, F_in, fills_from: int | None = None, *, samples: int = SAMPLES,
                       seed: int = SEED, band: float = BAND) -> np.ndarray:
    """The sampled points that :func:`winding_agreement` counts as disagreeing.

    Returns
    -------
    Q : (k, 3) float64
        Points off the bands where the closed output's inside and the input's w > 1/2 differ.
    """
    Q, _, _, differ = _disagreement(V, F, V_in, F_in, fills_from, samples, seed, band)
    return Q[differ]


def _disagreement(V, F, V_in, F_in, fills_from, samples, seed, band):
    """The samples Q, the two insides, and the indices of the disagreeing points off the bands."""
    import igl

    from meshfix.winding import winding_number

    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    V_in = np.ascontiguousarray(V_in, np.float64)
    F_in = np.ascontiguousarray(F_in, np.int64)
    lo = np.minimum(V[np.unique(F)].min(axis=0), V_in[np.unique(F_in)].min(axis=0))
    hi = np.maximum(V[np.unique(F)].max(axis=0), V_in[np.unique(F_in)].max(axis=0))
    diag = float(np.linalg.norm(hi - lo))
    rng = np.random.default_rng(seed)
    Q = lo + rng.random((samples, 3)) * (hi - lo)
    inside_out = winding_number(V, F, Q) > 0.5
    inside_in = winding_number(V_in, F_in, Q) > 0.5
    # only the points that disagree need their distances to the surfaces (the costly part)
    differ = np.flatnonzero(inside_out != inside_in)
    h2 = (band * diag) ** 2
    if len(differ):
        d_out = np.asarray(igl.point_mesh_squared_distance(Q[differ], V, F)[0]).ravel()
        d_in = np.asarray(igl.point_mesh_squared_distance(Q[differ], V_in, F_in)[0]).ravel()
        differ = differ[(d_out > h2) & (d_in > h2)]
    fills = F[fills_from:] if fills_from is not None else F[:0]
    if len(fills) and len(differ):
        d_fill, nearest, _ = igl.point_mesh_squared_distance(Q[differ], V, fills)
        P = V[fills]
        size = np.sqrt(0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1))
        differ = differ[np.sqrt(np.asarray(d_fill).ravel()) > FILL_BAND * size[np.asarray(nearest).ravel()]]
    return Q, inside_out, inside_in, differ
