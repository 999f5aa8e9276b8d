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
    m = len(F)
    if m == 0:
        return 0, np.zeros(0, np.int64)
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edges
    key = np.minimum(D[:, 0], D[:, 1]) * n_vertices + np.maximum(D[:, 0], D[:, 1])
    order = np.argsort(key, kind="stable")
    ks = key[order]
    _, start, count = np.unique(ks, return_index=True, return_counts=True)
    two = start[count == 2]
    fa, fb = order[two] // 3, order[two + 1] // 3
    A = scipy.sparse.coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m))
    n, patch = scipy.sparse.csgraph.connected_components(A, directed=False)
    return int(n), patch.astype(np.int64)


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

