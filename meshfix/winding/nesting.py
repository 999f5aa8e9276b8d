"""Orientation of closed shells by nesting: a cavity stays a cavity (DESIGN.md §5).

A closed shell nested inside another with the opposite orientation is a cavity, and
the input says so. So the outermost shells are turned outward (by the sign of their
volume), and a nested shell keeps its orientation relative to the shell around it:
it is flipped exactly when that parent is. An inner shell oriented like its parent
is an inner part (the union w > 1/2 absorbs it); one oriented against it is a
cavity (w = 0 inside it), and stays.

Shell p is nested in shell q when every one of p's sample points (face centroids)
is inside q (|w_q| > 1/2) and q encloses more volume than p; its parent is the
smallest such q. Two shells that overlap without one holding the other are both
outermost, so each is turned outward and their union is kept.
"""

from __future__ import annotations

import numpy as np

from meshfix.winding.gwn import winding_number

NEST_SAMPLES = 8
"""Face centroids per shell tested for being inside another shell."""

CHUNK = 1024
"""Shells per block of the bounding-box containment test (a CHUNK x k boolean matrix)."""


def nested_flips(V, F, label, vol) -> tuple[np.ndarray, np.ndarray]:
    """Which closed shells to flip so that outermost shells face outward and nesting is kept.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The faces of the closed shells, each shell consistently oriented.
    label : (m,) int64
        Shell of each face, 0..k-1.
    vol : (k,) float64
        Signed volume of each shell.

    Returns
    -------
    flip : (k,) bool
    parent : (k,) int64
        The shell each shell is nested in, or -1 for an outermost one.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.concatenate(synthetic.icosphere(2), synthetic.invert(*synthetic.icosphere(2, radius=0.5)))
    >>> label = (np.arange(len(F)) >= len(F) // 2).astype(np.int64)
    >>> nested_flips(V, F, label, np.array([4.1, -0.5]))  # a hollow ball: nothing flips
    (array([False, False]), array([-1,  0]))
    """
    k = len(vol)
    vol = np.asarray(vol, np.float64)
    parent = -np.ones(k, np.int64)
    if k > 1:
        parent = _parents(V, F, label, vol)
    flip = np.zeros(k, bool)
    for p in np.argsort(-np.abs(vol), kind="stable"):  # a parent encloses more: it comes first
        flip[p] = vol[p] < 0 if parent[p] < 0 else flip[parent[p]]
    return flip, parent


def _parents(V, F, label, vol) -> np.ndarray:
    """(k,) the smallest shell holding all of each shell's sample points, or -1."""
    k = len(vol)
    order = np.argsort(label, kind="stable")
    starts = np.searchsorted(label[order], np.arange(k + 1))
    T = V[F]  # (m, 3, 3)
    lo = np.full((k, 3), np.inf)
    hi = np.full((k, 3), -np.inf)
    np.minimum.at(lo, label, T.min(axis=1))
    np.maximum.at(hi, label, T.max(axis=1))
    size = np.abs(vol)
    # candidates: q's box holds p's box and q encloses more volume (necessary for p inside q)
    cand = []
    for s in range(0, k, CHUNK):
        inside = np.all((lo[None, :] <= lo[s : s + CHUNK, None]) & (hi[s : s + CHUNK, None] <= hi[None, :]), axis=2)
        inside &= size[None, :] > size[s : s + CHUNK, None]
        p, q = np.nonzero(inside)
        cand.append(np.stack([p + s, q], 1))
    cand = np.concatenate(cand)  # (c, 2) pairs (p, q)
    parent = -np.ones(k, np.int64)
    if len(cand) == 0:
        return parent
    samples = {}
    for p in np.unique(cand[:, 0]):
        faces = order[starts[p] : starts[p + 1]]
        pick = faces[np.linspace(0, len(faces) - 1, min(NEST_SAMPLES, len(faces))).round().astype(np.int64)]
        samples[p] = T[pick].mean(axis=1)
    best = np.full(k, np.inf)
    for q in np.unique(cand[:, 1]):
        kids = cand[cand[:, 1] == q, 0]
        X = np.concatenate([samples[p] for p in kids])
        owner = np.repeat(kids, [len(samples[p]) for p in kids])
        w = np.abs(winding_number(V, F[order[starts[q] : starts[q + 1]]], X, method="fast"))
        held = np.bincount(owner, weights=w > 0.5, minlength=k) == np.bincount(owner, minlength=k)
        for p in kids[held[kids]]:
            if size[q] < best[p]:
                best[p], parent[p] = size[q], q
    return parent
