"""Which arrangement faces bound the solid w > 1/2: straddle labels, by patch.

Across a face of multiplicity m the winding number jumps by m (DESIGN.md §1);
the face bounds {w > 1/2} iff w on its two sides straddles 1/2, and it is then
oriented with the w > 1/2 side behind. w is the same on every face of a
*patch* (faces joined across edges used by exactly two faces), so a patch is
labelled as a whole, by a vote of its largest faces, weighted by area: the
arrangement makes slivers whose float normals point anywhere (DESIGN.md §7).
A patch whose votes disagree is *mixed* (a fill surface cuts through it). It
is kept when any of its samples straddle 1/2, and the second arrangement pass
(:func:`meshfix.extract.exact.surface.second_pass`) trims it where the fills
cross it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from meshfix.geometry import cross, half_norm
from meshfix.winding import direct
from meshfix.winding.gwn import winding_number

SAMPLES_PER_PATCH = 7
"""Largest faces of each patch whose two sides are sampled."""

OFFSET = 1e-3
"""Samples sit this far off the face centroid, times the face's own size sqrt(2·area)."""

JUMP_TOLERANCE = 0.25
"""A sample is valid when w behind minus w in front is within this of the face's multiplicity."""

MIXED_SHARE = 0.2
"""A patch is mixed when the votes against its label carry more than this share of the sampled area."""

EXACT_BUDGET = 5e5
"""Use libigl's exact winding number while faces times queries stays below this, the fast one above
(its error, ~3e-3, is far below the 1/2 the labels tell apart; the exact sum costs ~0.3 s at 69k faces)."""


@dataclass(frozen=True)
class Labels:
    """Result of :func:`label_faces`.

    Attributes
    ----------
    keep : (m,) bool
        The face bounds w > 1/2.
    flip : (m,) bool
        Kept faces to reverse so that w > 1/2 is behind.
    patch : (m,) int64
        Patch of each face.
    n_patches : int
    mixed : (p,) int64
        Patches whose samples disagree.
    report : dict
    """

    keep: np.ndarray
    flip: np.ndarray
    patch: np.ndarray
    n_patches: int
    mixed: np.ndarray
    report: dict


def manifold_patches(F, n_vertices: int) -> tuple[int, np.ndarray]:
    """Faces joined across edges with exactly two faces.

    Parameters
    ----------
    F : (m, 3) int64
    n_vertices : int

    Returns
    -------
    count : int
    patch : (m,) int64
    """
    n, patch, _ = _patches_and_balance(F, n_vertices, None)
    return n, patch


def _patches_and_balance(F, n_vertices: int, mult) -> tuple[int, np.ndarray, bool]:
    """:func:`manifold_patches`, and whether every edge's net directed multiplicity (faces counted
    ``mult`` times) is zero, from one sort of the half-edges; the balance is False when ``mult`` is None."""
    m = len(F)
    if m == 0:
        return 0, np.zeros(0, np.int64), mult is not None
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edges
    up = D[:, 0] < D[:, 1]  # (3m,)
    key = np.where(up, D[:, 0], D[:, 1]) * n_vertices + np.where(up, D[:, 1], D[:, 0])
    order = np.argsort(key)  # the order within an edge's run does not matter: unstable is faster
    ks = key[order]
    start = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])  # where each edge's run starts
    count = np.diff(np.r_[start, len(ks)])
    balanced = False
    if mult is not None:
        sign = 2 * up.astype(np.int64) - 1  # (3m,) +1 for lo -> hi
        if int(mult.max(initial=1)) > 1:
            sign *= np.repeat(mult, 3)
        balanced = not np.add.reduceat(sign[order], start).any()
    two = start[count == 2]
    fa, fb = order[two] // 3, order[two + 1] // 3
    A = scipy.sparse.coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m))
    n, patch = scipy.sparse.csgraph.connected_components(A, directed=False)
    return int(n), patch.astype(np.int64), balanced


def label_faces(V, F, mult, *, samples: int = SAMPLES_PER_PATCH, offset: float = OFFSET) -> Labels:
    """Straddle labels of the faces of an arrangement, decided per patch.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Merged faces (no two on the same vertex set).
    mult : (m,) int64
        Their multiplicities (>= 1); w is that of the faces counted with them.
    samples : int
        Largest faces sampled per patch.
    offset : float
        Sample offset relative to each face's size.

    Returns
    -------
    Labels
    """
    m = len(F)
    n_p, patch = manifold_patches(F, len(V))
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    N = np.cross(b - a, c - a)  # (m, 3)
    area2 = np.linalg.norm(N, axis=1)
    # the largest faces of each patch: sort by (patch, -area), take the first k of each run
    order = np.lexsort((-area2, patch))
    starts = np.searchsorted(patch[order], np.arange(n_p + 1))
    rank = np.arange(m) - np.repeat(starts[:-1], np.diff(starts))
    pick = order[(rank < samples) & (area2[order] > 0)]  # (s,) sampled faces
    unit = N[pick] / area2[pick, None]
    eps = (offset * np.sqrt(area2[pick]))[:, None]
    X = (a[pick] + b[pick] + c[pick]) / 3.0
    Q = np.concatenate([X + eps * unit, X - eps * unit])  # front, then behind
    Fm = np.repeat(F, mult, axis=0) if int(mult.max(initial=1)) > 1 else F
    method = "exact" if len(Fm) * len(Q) < EXACT_BUDGET else "fast"
    w = winding_number(V, Fm, Q, method=method)
    w_front, w_back = w[: len(pick)], w[len(pick) :]
    valid = np.abs(w_back - w_front - mult[pick]) < JUMP_TOLERANCE
    fwd = valid & (w_back > 0.5) & (w_front < 0.5)
    rev = valid & (w_front > 0.5) & (w_back < 0.5)
    drop = valid & ~fwd & ~rev
    wt = area2[pick]
    pp = patch[pick]
    v_fwd = np.bincount(pp, weights=wt * fwd, minlength=n_p)
    v_rev = np.bincount(pp, weights=wt * rev, minlength=n_p)
    v_drop = np.bincount(pp, weights=wt * drop, minlength=n_p)
    votes = np.stack([v_drop, v_fwd, v_rev], axis=1).astype(np.float64)  # (p, 3); int64 when nothing was sampled
    total = votes.sum(axis=1)
    winner = np.argmax(votes, axis=1)
    against = total - votes[np.arange(n_p), winner]
    unsampled = total <= 0
    mixed = np.flatnonzero(~unsampled & (against > MIXED_SHARE * total))
    # a patch with no valid sample (all slivers, or samples too close to other faces) is decided
    # by its faces' centroid w alone: kept when w there is near 1/2 (the mean of its two sides)
    if unsampled.any():
        lost = np.flatnonzero(unsampled[patch])
        Xc = (a[lost] + b[lost] + c[lost]) / 3.0
        uc = N[lost] / np.maximum(area2[lost], 1e-300)[:, None]
        size = np.sqrt(np.maximum(area2[lost], 0.0))[:, None]
        Qc = np.concatenate([Xc + offset * size * uc, Xc - offset * size * uc])
        wc = winding_number(V, Fm, Qc, method="fast" if len(Fm) * len(Qc) >= EXACT_BUDGET else "exact")
        f_front, f_back = wc[: len(lost)], wc[len(lost) :]
        pl = patch[lost]
        for k, arr in ((1, (f_back > 0.5) & (f_front < 0.5)), (2, (f_front > 0.5) & (f_back < 0.5))):
            votes[:, k] += np.bincount(pl, weights=arr.astype(float), minlength=n_p) * unsampled
        votes[:, 0] += np.bincount(pl, minlength=n_p) * unsampled * 1e-9
        winner = np.argmax(votes, axis=1)
    # a mixed patch that some samples see straddle 1/2 is kept, with their orientation: part of it
    # bounds the solid, and the fill surface that cuts it off meets it in the second arrangement pass
    # (meshfix.extract.exact.surface.second_pass), which trims the rest
    mixed_drop = mixed[(winner[mixed] == 0) & (votes[mixed, 1:].max(axis=1) > 0)]
    winner[mixed_drop] = 1 + np.argmax(votes[mixed_drop, 1:], axis=1)
    keep = winner[patch] > 0
    flip = winner[patch] == 2
    report = {"patches": int(n_p), "sampled_faces": len(pick), "invalid_samples": int((~valid).sum()),
              "kept_patches": int((winner > 0).sum()), "flipped_patches": int((winner == 2).sum()),
              "mixed_patches": len(mixed), "mixed_kept_against_vote": len(mixed_drop),
              "unsampled_patches": int(unsampled.sum()),
              "winding_method": method}
    return Labels(keep=keep, flip=flip, patch=patch, n_patches=n_p, mixed=mixed, report=report)



CLOSED_MAX_OFFSET = 1e-6
"""The one sample per patch of :func:`closed_labels` sits at most this fraction of the diagonal off its face."""


@dataclass(frozen=True)
class ClosedLabels:
    """Result of :func:`closed_labels`.

    Attributes
    ----------
    labels : Labels
    front, back : (p,) float64
        w just in front of and just behind each patch (integers, to rounding).
    """

    labels: Labels
    front: np.ndarray
    back: np.ndarray


def closed_labels(V, F, mult, *, offset: float = OFFSET, max_offset: float = CLOSED_MAX_OFFSET) -> ClosedLabels | None:
    """Straddle labels of an arrangement with no singular edge, from one pair of samples per patch.

    When every edge's net directed multiplicity is zero (each edge used as often one way as the
    other, faces counted ``mult`` times), w is an integer everywhere off the faces, constant on each
    cell of their complement. Arrangement faces meet only along shared edges and at shared
    vertices (up to the rounding of CGAL's new vertices, which the certificate's exact crossing test
    on the output covers), and the two faces of a patch edge (an edge with exactly two faces) are then oriented
    alike with equal multiplicity, so the space just in front of a patch is one connected region off
    every other face (other faces touch it at vertices at most), and so is the space behind it: w is
    one integer in front of all of a patch's faces and that plus their multiplicity behind them.
    Whatever encloses the patch (an outer shell, a cavity's solid, a coincident copy) is in those two
    integers, which are taken from the whole mesh (:func:`meshfix.winding.gwn.winding_number`: exact,
    for a few points the direct sum of solid angles; the fast method, error ~3e-3, for many patches
    on many faces, as :func:`label_faces` does). So the centroid of each patch's largest
    face, offset both ways, labels all its faces, as :func:`label_faces`'s vote of seven faces would,
    and no patch is mixed. The same two values give the patch's mid value (w⁺ + w⁻)/2 for the
    thin-sheet search (:func:`~meshfix.extract.exact.thin_sheets.patch_sheets`): the integer in front
    plus half the multiplicity, which the search's own samples would only approximate.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Merged faces (no two on the same vertex set), conforming (no two cross or touch beyond what
        they share).
    mult : (m,) int64
        Their multiplicities (>= 1).
    offset : float
        Sample offset relative to the face's size ...
    max_offset : float
        ... and at most this fraction of the faces' bounding-box diagonal.

    Returns
    -------
    ClosedLabels or None
        None when some edge's net multiplicity is not zero, or a patch has no face of positive area,
        or a sample pair is not valid (the jump across the face is not its multiplicity, or w is not
        near an integer: another face within the offset); :func:`label_faces` then decides.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> c = closed_labels(V, F, np.ones(len(F), np.int64))
    >>> bool(c.labels.keep.all()), (c.front.round(6) + 0.0).tolist(), (c.back.round(6) + 0.0).tolist()
    (True, [0.0], [1.0])
    """
    m = len(F)
    mult = np.asarray(mult, np.int64)
    n_p, patch, balanced = _patches_and_balance(F, len(V), mult)
    if not balanced or m == 0:
        return None
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    N = np.stack(cross(*(b - a).T, *(c - a).T), axis=1)  # (m, 3)
    area2 = 2.0 * half_norm(*N.T)
    if n_p == 1:
        pick = np.array([np.argmax(area2)])
    else:
        order = np.lexsort((-area2, patch))
        pick = order[np.searchsorted(patch[order], np.arange(n_p))]  # (p,) the largest face of each patch
    if not (area2[pick] > 0).all():
        return None
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    unit = N[pick] / area2[pick, None]
    eps = np.minimum(offset * np.sqrt(area2[pick]), max_offset * diag)[:, None]
    X = (a[pick] + b[pick] + c[pick]) / 3.0
    Q = np.concatenate([X + eps * unit, X - eps * unit])  # front, then behind
    Fm = np.repeat(F, mult, axis=0) if int(mult.max(initial=1)) > 1 else F
    # exact where label_faces would be, and wherever the direct sum is the cheapest (a few patches)
    method = "exact" if len(Fm) * len(Q) < EXACT_BUDGET or direct.cheaper(len(Fm), len(Q)) else "fast"
    w = winding_number(V, Fm, Q, method=method)
    front, back = w[:n_p], w[n_p:]
    whole = (np.abs(front - np.round(front)) < JUMP_TOLERANCE) & (np.abs(back - np.round(back)) < JUMP_TOLERANCE)
    if not (whole & (np.abs(back - front - mult[pick]) < JUMP_TOLERANCE)).all():
        return None
    fwd = (back > 0.5) & (front < 0.5)
    rev = (front > 0.5) & (back < 0.5)
    winner = np.where(fwd, 1, np.where(rev, 2, 0))  # (p,)
    report = {"patches": int(n_p), "sampled_faces": int(n_p), "invalid_samples": 0,
              "kept_patches": int((winner > 0).sum()), "flipped_patches": int((winner == 2).sum()),
              "mixed_patches": 0, "mixed_kept_against_vote": 0, "unsampled_patches": 0,
              "winding_method": method, "via": "one sample per patch (no singular edge: w is an integer)"}
    labels = Labels(keep=winner[patch] > 0, flip=winner[patch] == 2, patch=patch, n_patches=n_p,
                    mixed=np.zeros(0, np.int64), report=report)
    return ClosedLabels(labels=labels, front=front, back=back)
