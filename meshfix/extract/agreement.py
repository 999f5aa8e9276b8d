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

**Screening by the faces that differ.** The winding number is a sum over faces, and a face's term
depends only on its corners. Let D be the output's faces minus the input's (as oriented triangles
with bit-identical corners, counted with multiplicity; an input face missing from the output enters
reversed), so w_out = w_in + w_D exactly. The output is closed, so w_out is an integer k off its
surface; if |w_D(q)| < 1/2 then w_in(q) = k − w_D(q) is on the same side of 1/2 as k: q cannot
disagree. Two screens use this, each with the margin :data:`SCREEN` < 1/2:

1. a bound: a face f subtends |Ω_f(q)| ≤ area(f) / dist(q, f)², so D's faces, grouped in balls
   (centre c, radius r, area A), give |w_D(q)| ≤ Σ A / (4π (|q − c| − r)²); a sample whose bound is
   below the margin is proven to agree, with no winding number computed;
2. at the samples left, w_D exactly (van Oosterom–Strackee over D's faces); those where it
   reaches the margin are classified by w_in (as unscreened) and
   w_out = w_in + w_D. When the samples left times D's faces exceed :data:`DIRECT_PAIRS` per
   sample, those samples are classified as unscreened instead (both winding numbers). Where the
   bound proves almost none of a first probe of the samples to agree (D's faces all over the box),
   it is not computed for the rest: w_D, exact at every sample, drops the same samples.

Unscreened, a sample is classified by libigl's fast winding number, or by its exact sum where the
faces and the faces times the points are few (:data:`EXACT_MAX_FACES`, :data:`EXACT_PAIRS`):
cheaper there, and exact.

So the screened check counts the disagreeing samples the unscreened one counts, except samples
that only the fast approximation would make disagree (they are proven to agree): on every mesh of
../shared/meshes/broken that the exact method repairs, and in tests/extract/test_agreement.py
(a fill on the sheet, a balloon), the counts are equal. The exact method keeps the input's faces,
so D is its fills and the faces it split (a few hundred faces near the holes): on
casting_inverted (10k faces, none changed) the check went from 0.22 s to 0.01 s, on camelhead
from 0.25 s to 0.18 s (load 4–7).

**Ray crossings and cones, where many faces differ** (above :data:`RAY_MIN_DIFFER`: a union of
overlapping shells splits most faces, a flipped or sheet-thickened input changes many, and the
bound then proves little). The output is closed, so w_out is the signed count of its faces crossed
by the ray from q upward, an integer decided by consistent float predicates
(:mod:`meshfix.winding.ray_count`), with no sum over faces. The input is closed the same way by
cones over its singular edges (:func:`capped_chain`): w_in = n − w_C, n that chain's crossing
count and w_C the winding number of the cones alone, summed exactly (a face per singular edge, far
fewer than the faces: none at all for a closed input, whose w_in is n). Both sides are then those
of exact sums at every sample (where, unscreened, large meshes took the fast approximation); where a
ray test is exactly 0 (a point over an edge's line) both winding numbers are computed there as
unscreened. On the ten meshes of ../shared that issue 16 lists as slow (twelve checks) the counts
are those of the check before (the screen; unscreened above 20k faces that differ), as on all 33
checks that take this path over the 42 real meshes (broken, wild; suzanne_open_selfint's 11
disagreeing samples included), and tests/extract/test_agreement.py compares them with the
unscreened check on a fill, a balloon and a lost shell. Timed against the screen alone in the same
run (best of 5, load 4–5): boolean_parts_overlap (3.9k faces in, 4.6k differing, a closed input: no
sum at all) 0.74 s to 0.016 s, thingi10k_1004825 0.096 s to 0.012 s, t10k_74450's thickened sheets
0.33 s to 0.05 s, many_small_holes_tiny 0.12 s to 0.07 s, face_scan_open (207k faces, before
unscreened and by the fast approximation) 0.50 s to 0.31 s; slower on two, where libigl's exact sum
over D was cheaper than the one over the cones: alphablend_planes_sheets' first check 0.10 s to
0.14 s, nonmanifold_hole_tiny 0.025 s to 0.039 s.
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit

SAMPLES = 16384
"""Points drawn in the bounding box (about 6e-5 of its volume each)."""

MAX_DISAGREEMENT = 1e-3
"""The check fails when more than this share of the points off the band disagree."""

BAND = 2e-3
"""Points closer than this fraction of the bounding box's diagonal to either surface are not counted."""

FILL_BAND = 0.2
"""Points closer to a fill face than this times the square root of its area are not counted."""

SEED = 20240616

SCREEN = 0.25
"""A sample is classified only where the bound on |w_D| (the faces that differ), then |w_D| itself,
reaches this; below 1/2 it cannot disagree (module docstring)."""

BALL_CELLS = 32
"""D's faces are grouped into balls by the cell of their centroid, on a grid of this many cells
along the longest side of D's box."""

COARSE = 4
"""Cells per side of a coarse ball (of BALL_CELLS cells)."""

DESCEND = 0.02
"""A coarse ball whose term exceeds this share of the screen's limit is bounded by its cells."""

SCREEN_PROBE = 1024
"""Samples the bound is tried on first (:func:`_screened`)."""

SCREEN_SKIP = 0.9
"""When the bound proves at most 1 − this share of the probe's samples to agree, the exact w_D
decides every sample without it (:func:`_screened`)."""

NUMPY_MAX_BALLS = 256
"""Up to this many balls (cells of D's faces) the screen's bound runs in numpy, a loop over the balls
vectorized over the samples, with the compiled loop's figures: a small repair then loads no kernel
(loading the first one sets numba's target up, a third of a second; issue 19)."""

DIRECT_PAIRS = 500
"""When the samples left after the bound times D's faces exceed this many per sample (and
:data:`EXACT_PAIRS` in all), they are classified directly by both winding numbers (the exact w_D
would cost more)."""

EXACT_PAIRS = 3e7
"""Up to this many faces times points, and :data:`EXACT_MAX_FACES` faces, a winding number here is
libigl's exact sum, not its fast one: 1–8 ns a pair (0.01–0.25 s), where the fast one cost more on
small meshes of large triangles (0.36 s on 620 faces at 16384 points, 0.84 s on 1358: few of its
tree's expansions apply), at load 7–9 on 2 cores. Exact is also the better answer."""

RAY_MIN_DIFFER = 100
"""Above this many faces that differ, both insides come from ray crossings (:func:`_by_rays`)
instead of the screen."""

EXACT_MAX_FACES = 2500
"""libigl's exact sum also costs per face, whatever the points: 1 µs a face at 620 faces, 7 at 6320,
12 at 69k (0.8 s for 16 points on the bunny, where the fast one took 0.15 s)."""


def winding_agreement(V, F, V_in, F_in, fills_from: int | None = None, *, samples: int = SAMPLES,
                      seed: int = SEED, band: float = BAND, max_share: float = MAX_DISAGREEMENT,
                      screen: bool = True) -> dict:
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
    screen : bool
        Classify by the winding numbers only the samples where the faces that differ from the
        input's can change the answer (module docstring); False classifies every sample.

    Returns
    -------
    check : dict
        ``{"ok", "run": True, "samples", "disagreeing", "share", "max_share",
        "output_inside_input_outside", "output_outside_input_inside", "band", "fill_band"}``:
        ``share`` is the disagreeing points off the bands over all the points (the share of the
        bounding box's volume that is wrong, estimated); ``faces_differing`` (the faces of D, or
        None unscreened), ``classified`` (samples whose inside was computed by a winding sum; the
        others are proven to agree, or counted along rays) and ``inside_by`` (``"screen"``,
        ``"rays"`` or, unscreened, ``"sums"``).

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> winding_agreement(V, F, V, F)["disagreeing"]
    0
    """
    Q, inside_out, inside_in, differ, D, look, how = _disagreement(V, F, V_in, F_in, fills_from, samples,
                                                                   seed, band, screen)
    a = int((inside_out[differ] & ~inside_in[differ]).sum())
    b = len(differ) - a
    share = (a + b) / samples
    return {"ok": bool(share <= max_share), "run": True, "samples": int(samples),
            "disagreeing": a + b, "share": float(share), "max_share": float(max_share),
            "output_inside_input_outside": a, "output_outside_input_inside": b, "band": float(band),
            "fill_band": FILL_BAND if fills_from is not None and fills_from < len(F) else None,
            "faces_differing": None if D is None else len(D[1]), "classified": len(look), "inside_by": how}


def disagreeing_points(V, F, V_in, F_in, fills_from: int | None = None, *, samples: int = SAMPLES,
                       seed: int = SEED, band: float = BAND, screen: bool = True) -> np.ndarray:
    """The sampled points that :func:`winding_agreement` counts as disagreeing.

    Returns
    -------
    Q : (k, 3) float64
        Points off the bands where the closed output's inside and the input's w > 1/2 differ.
    """
    Q, _, _, differ, _, _, _ = _disagreement(V, F, V_in, F_in, fills_from, samples, seed, band, screen)
    return Q[differ]


def _disagreement(V, F, V_in, F_in, fills_from, samples, seed, band, screen):
    """The samples Q, the two insides, the indices of the disagreeing points off the bands, the
    faces that differ (P, D) or None, the indices of the samples classified, and how the insides were
    found (``"rays"``, ``"screen"`` or ``"sums"``)."""
    import igl

    from meshfix.winding import winding_number

    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    V_in = np.ascontiguousarray(V_in, np.float64)
    F_in = np.ascontiguousarray(F_in, np.int64)
    used, used_in = V[_used(F, len(V))], V_in[_used(F_in, len(V_in))]
    lo = np.minimum(used.min(axis=0), used_in.min(axis=0))
    hi = np.maximum(used.max(axis=0), used_in.max(axis=0))
    diag = float(np.linalg.norm(hi - lo))
    rng = np.random.default_rng(seed)
    Q = lo + rng.random((samples, 3)) * (hi - lo)
    D = face_difference(V, F, V_in, F_in) if screen else None
    inside_out = np.zeros(samples, bool)
    inside_in = np.zeros(samples, bool)
    how = "rays" if D is not None and len(D[1]) > RAY_MIN_DIFFER else "screen" if D is not None else "sums"
    if how == "rays":
        look = _by_rays(V, F, V_in, F_in, Q, inside_out, inside_in)
    elif D is None:
        look = np.arange(samples)
        inside_out[:] = _winding(V, F, Q) > 0.5
        inside_in[:] = _winding(V_in, F_in, Q) > 0.5
    else:
        look = _screened(*D, Q) if len(D[1]) else np.zeros(0, np.int64)
        if len(look) * len(D[1]) > max(DIRECT_PAIRS * samples, EXACT_PAIRS):  # the samples left, as unscreened
            inside_out[look] = _winding(V, F, Q[look]) > 0.5
            inside_in[look] = _winding(V_in, F_in, Q[look]) > 0.5
        elif len(look):
            w_D = winding_number(*D, Q[look], method="exact")
            look, w_D = look[np.abs(w_D) >= SCREEN], w_D[np.abs(w_D) >= SCREEN]
            if len(look):
                w_in = _winding(V_in, F_in, Q[look])
                inside_in[look] = w_in > 0.5
                inside_out[look] = w_in + w_D > 0.5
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
    return Q, inside_out, inside_in, differ, D, look, how


def _by_rays(V, F, V_in, F_in, Q, inside_out, inside_in) -> np.ndarray:
    """Fill both insides at the samples Q by ray crossings and the input's cones (module docstring);
    the indices of the samples where a winding sum was computed (the cones', or where a ray test was
    exactly 0, both meshes')."""
    from meshfix.winding import winding_number
    from meshfix.winding.ray_count import ray_winding

    k_out, unsure = ray_winding(V, F, Q)
    P, G, weight, C = capped_chain(V_in, F_in)
    n_in, unsure_in = ray_winding(P, G, Q, weight=weight)
    inside_out[:] = k_out > 0
    sure = np.flatnonzero(~(unsure | unsure_in))
    if len(C):  # w_in = n − w_C
        inside_in[sure] = n_in[sure] - winding_number(P, C, Q[sure], method="exact") > 0.5
    else:  # a closed input: w_in = n
        inside_in[:] = n_in > 0
    odd = np.flatnonzero(unsure | unsure_in)  # a ray test was exactly 0: both winding sums decide
    if len(odd):
        inside_out[odd] = _winding(V, F, Q[odd]) > 0.5
        inside_in[odd] = _winding(V_in, F_in, Q[odd]) > 0.5
    return sure if len(C) else odd


def capped_chain(V, F):
    """(V, F) closed by cones over its singular edges: the chain, and the cones alone.

    Each component of the singular edges (:func:`meshfix.winding.singular_edges`, a→b of net
    multiplicity m ≥ 1) gets an apex z at the mean of its edges' corners, and each edge the cone
    face (b, a, z), m times; their boundaries cancel the faces' (the spokes cancel in a component,
    which is a cycle), so w_F = w_(F ∪ C) − w_C, and w_(F ∪ C) is an integer off its faces.

    Returns
    -------
    P : (n + c, 3) float64
        V and the c apexes.
    G : (m + k, 3) int64
        F, then the k cone faces.
    weight : (m + k,) int64
        1 for F's faces, each cone face's multiplicity.
    C : (j, 3) int64
        The cone faces, each repeated by its multiplicity (a soup on P whose winding number is w_C).
    """
    from meshfix.winding import singular_edges
    from meshfix.winding.singular import edge_components

    E, mult = singular_edges(F) if len(F) else (np.zeros((0, 2), np.int64), np.zeros(0, np.int64))
    count, comp = edge_components(E, len(V))
    ends = np.concatenate([comp, comp])
    pts = np.concatenate([V[E[:, 0]], V[E[:, 1]]])
    Z = np.stack([np.bincount(ends, weights=pts[:, k], minlength=count) for k in range(3)], axis=1)
    Z = Z / np.maximum(np.bincount(ends, minlength=count), 1)[:, None] if count else np.zeros((0, 3))
    cones = np.column_stack([E[:, 1], E[:, 0], len(V) + comp]).astype(np.int64)
    P = np.vstack([V, Z])
    G = np.vstack([F, cones])
    weight = np.concatenate([np.ones(len(F), np.int64), mult.astype(np.int64)])
    return P, G, weight, np.repeat(cones, mult, axis=0)


def _winding(V, F, Q) -> np.ndarray:
    """w of (V, F) at Q: exact up to :data:`EXACT_PAIRS` faces times points and :data:`EXACT_MAX_FACES`
    faces, fast above."""
    from meshfix.winding import winding_number

    exact = len(F) <= EXACT_MAX_FACES and len(F) * len(Q) <= EXACT_PAIRS
    return winding_number(V, F, Q, method="exact" if exact else "fast")


def _screened(P, D, Q) -> np.ndarray:
    """Indices of the samples Q whose bound on |w_D| reaches :data:`SCREEN` (:func:`_screen`), or of
    every sample when the bound proves almost none of the first :data:`SCREEN_PROBE` to agree (D's
    faces all over the box) and the exact w_D at every sample is within :data:`EXACT_PAIRS`: the
    exact w_D then drops the same samples (each has |w_D| below its bound) for less than the bound
    costs (on thingi10k_52863, 266 faces in D, the bound took as long as w_D)."""
    probe = min(len(Q), SCREEN_PROBE)
    head = _screen(P, D, Q[:probe], SCREEN)
    if head.mean() >= SCREEN_SKIP and len(D) * len(Q) <= max(DIRECT_PAIRS * len(Q), EXACT_PAIRS):
        return np.arange(len(Q))
    return np.flatnonzero(np.concatenate([head, _screen(P, D, Q[probe:], SCREEN)]))


def _screen(P, D, Q, limit: float) -> np.ndarray:
    """(k,) bool: where the bound on |w_D| at Q reaches ``limit`` (the module docstring's screen 1).

    The bound is Σ A / (4π (|q − c| − r)²) over balls (c, r) holding D's faces of area A (inf inside
    a ball), from two levels of balls: the faces grouped by the cell of their centroid on a grid of
    :data:`BALL_CELLS` cells, and those cells by :data:`COARSE` of them along each axis; a coarse
    ball's own term is used when it is small, its cells' terms otherwise (each a valid bound on
    its faces).
    """
    T = P[D]  # (d, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1) / (4.0 * np.pi)
    lo, hi = T.min(axis=(0, 1)), T.max(axis=(0, 1))
    size = float((hi - lo).max()) / BALL_CELLS or 1.0
    cell = np.minimum(np.floor((T.mean(axis=1) - lo) / size).astype(np.int64), BALL_CELLS - 1)
    coarse = cell // COARSE
    nc = -(-BALL_CELLS // COARSE)
    ckey = (coarse[:, 0] * nc + coarse[:, 1]) * nc + coarse[:, 2]
    fkey = ckey * BALL_CELLS**3 + (cell[:, 0] * BALL_CELLS + cell[:, 1]) * BALL_CELLS + cell[:, 2]
    fine_keys, fine = np.unique(fkey, return_inverse=True)
    coarse_keys, of_fine = np.unique(fine_keys // BALL_CELLS**3, return_inverse=True)  # sorted: contiguous
    fc, fr, fa = _balls(T, area, fine.ravel(), len(fine_keys))
    cc, cr, ca = _balls(T, area, of_fine.ravel()[fine.ravel()], len(coarse_keys))
    cptr = np.searchsorted(of_fine.ravel(), np.arange(len(coarse_keys) + 1))
    screen = _screen_numpy if len(fine_keys) <= NUMPY_MAX_BALLS else _screen_kernel
    return screen(np.ascontiguousarray(Q), cc, cr, ca, cptr, fc, fr, fa, float(limit))


def _balls(T, area, ball, nb):
    """Centre (box centre of the corners), radius (largest corner distance, rounded up) and area of
    the faces of each ball."""
    bl = np.full((nb, 3), np.inf)
    bh = np.full((nb, 3), -np.inf)
    np.minimum.at(bl, ball, T.min(axis=1))
    np.maximum.at(bh, ball, T.max(axis=1))
    c = 0.5 * (bl + bh)
    r = np.zeros(nb)
    # every corner is within r of c, so every face (a convex hull of corners) is
    np.maximum.at(r, np.repeat(ball, 3), np.linalg.norm(T.reshape(-1, 3) - c[np.repeat(ball, 3)], axis=1))
    return c, r * (1.0 + 1e-9) + 1e-300, np.bincount(ball, weights=area, minlength=nb)


def _screen_numpy(Q, cc, cr, ca, cptr, fc, fr, fa, limit):
    """:func:`_screen_kernel`'s bound, ball by ball over all the samples at once: the same terms
    added in the same order (a sample's sum only grows, so adding past the limit, where the loop
    stops, changes no answer)."""
    x, y, z = (np.ascontiguousarray(Q[:, k]) for k in range(3))
    tot = np.zeros(len(Q))
    for b in range(len(cr)):
        t = _ball_terms(x, y, z, cc[b], cr[b], ca[b])
        hot = np.flatnonzero(t > DESCEND * limit)
        if len(hot):
            hx, hy, hz = x[hot], y[hot], z[hot]
            fine = np.zeros(len(hot))
            for k in range(cptr[b], cptr[b + 1]):
                fine += _ball_terms(hx, hy, hz, fc[k], fr[k], fa[k])
            t[hot] = fine
        tot += t
    return tot >= limit


def _ball_terms(x, y, z, c, r, a):
    """a / (|q - c| - r)² at the points (x, y, z), inf where that distance is not positive."""
    # the same operations as sqrt((x - c0)² + (y - c1)² + (z - c2)²) - r, in place
    d = x - c[0]
    d *= d
    t = y - c[1]
    t *= t
    d += t
    np.subtract(z, c[2], out=t)
    t *= t
    d += t
    np.sqrt(d, out=d)
    d -= r
    np.multiply(d, d, out=t)
    with np.errstate(divide="ignore"):
        np.divide(a, t, out=t)
    t[d <= 0.0] = np.inf
    return t


@njit(cache=True)
def _screen_kernel(Q, cc, cr, ca, cptr, fc, fr, fa, limit):  # pragma: no cover - compiled
    out = np.zeros(len(Q), np.bool_)
    for i in range(len(Q)):
        x, y, z = Q[i, 0], Q[i, 1], Q[i, 2]
        tot = 0.0
        for b in range(len(cr)):
            d = np.sqrt((x - cc[b, 0]) ** 2 + (y - cc[b, 1]) ** 2 + (z - cc[b, 2]) ** 2) - cr[b]
            t = ca[b] / (d * d) if d > 0.0 else np.inf
            if t > DESCEND * limit:
                t = 0.0
                for k in range(cptr[b], cptr[b + 1]):
                    d = np.sqrt((x - fc[k, 0]) ** 2 + (y - fc[k, 1]) ** 2 + (z - fc[k, 2]) ** 2) - fr[k]
                    if d <= 0.0:
                        t = np.inf
                        break
                    t += fa[k] / (d * d)
            tot += t
            if tot >= limit:
                break
        out[i] = tot >= limit
    return out


def _used(F, n: int) -> np.ndarray:
    return np.bincount(F.ravel(), minlength=n) > 0


def face_difference(V, F, V_in, F_in):
    """The faces of (V, F) minus those of (V_in, F_in), as a soup (P, D) whose winding number is
    w_(V, F) − w_(V_in, F_in) exactly.

    Faces are compared as oriented triangles by their corner positions, bit for bit (a rotation of
    the corners is the same triangle), with multiplicity: a face in F more often than in F_in enters
    D as often as it is extra, one in F_in more often enters reversed (its term negated).

    Returns
    -------
    P : (p, 3) float64
    D : (d, 3) int64
    """
    from meshfix.extract.contacts import position_groups

    F, F_in = F.reshape(-1, 3), F_in.reshape(-1, 3)
    P, inv, _ = position_groups(np.concatenate([V, V_in]) + 0.0)  # -0.0 and 0.0: one position
    T = np.concatenate([inv[F], inv[len(V) + F_in]])
    side = np.concatenate([np.ones(len(F), np.int64), -np.ones(len(F_in), np.int64)])
    T = _rotate_smallest_first(T)
    if len(P) ** 3 < 2**62:
        key, inverse = _int_keys(T, len(P))
    else:  # pragma: no cover - over two million positions
        key, inverse = np.unique(T, axis=0, return_inverse=True)
        inverse = inverse.ravel()
    net = np.rint(np.bincount(inverse, weights=side, minlength=len(key))).astype(np.int64)
    first = np.zeros(len(key), np.int64)
    first[inverse] = np.arange(len(T))  # one face of each class (they are the same triangle)
    extra = np.flatnonzero(net)
    rows = T[first[np.repeat(extra, np.abs(net[extra]))]]
    flip = np.repeat(net[extra] < 0, np.abs(net[extra]))
    rows[flip] = rows[flip][:, ::-1]
    return P, np.ascontiguousarray(rows)


def _rotate_smallest_first(T):
    """Each row rotated (the cyclic order kept) so that its smallest entry comes first."""
    k = np.argmin(T, axis=1)
    idx = (k[:, None] + np.arange(3)) % 3
    return np.take_along_axis(T, idx, axis=1)


def _int_keys(T, n: int):
    """(classes, inverse) of the rows of T (entries below n, n³ < 2^62) through one int64 key each."""
    key = (T[:, 0] * n + T[:, 1]) * n + T[:, 2]
    uniq, inverse = np.unique(key, return_inverse=True)
    return uniq, inverse.ravel()
