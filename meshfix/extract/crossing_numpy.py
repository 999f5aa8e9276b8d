"""The numpy pair loop of :mod:`meshfix.extract.crossing_filter`: candidate pairs and the cheap proofs.

The compiled loop (:mod:`meshfix.extract.crossing_kernels`) is about 15 times faster per pair, but
loading numba and its cached kernels costs about 0.6 s of CPU in a fresh process, more than this
loop takes on a 70k-face mesh (the stanford bunny: 0.2 s, against 1.85 s for the former numpy loop
that tested every pair with every proof). ``meshfix info`` of such a mesh then never imports numba
(issue 19). The pairs and the proofs are the compiled loop's, so both decide the same faces (tests
compare them); only the order of the work differs:

**Candidate pairs** (:func:`candidate_pairs`). The grid of the filter (the same cells, the same
boxes left to the every-box test) with each cell's entries ordered by the boxes' lowest
coordinate along the sweep axis (the compiled loop's): the pairs (x, x + d) of entries d apart in a
cell, for d = 1, 2, ... as long as any entry has a partner that far whose box starts, along that
axis, before its own ends (a sweep: once one does not, no later one does). A pair counts once, in
the lowest cell the two boxes share: there, along each axis, one of the two boxes has its lowest
cell (a bit per axis and entry, :func:`candidate_pairs`).

**Proofs**, cheapest first, each only on the pairs the ones before left: a face's unshared corners
strictly on one side of the other's plane, from the minors computed once per face (
:func:`plane_apart`, either way round); an axis plane between them (:func:`axis_plane_apart`,
comparisons, then lines in that plane by orient2d). What they leave (1 pair in 170 on the bunny)
goes back to the filter's full test.

The arrays are kept as contiguous columns (one per coordinate), gathered per pair: a (k, 3) row
gather and a reduction over an axis of length 3 cost several times more in numpy.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.crossing_kernels import ERR_BOUND, certain_sign, orient2_det

PAIRS = 1 << 16
"""Candidate pairs per batch of proofs (their temporaries stay in cache)."""


def columns(a: np.ndarray) -> list:
    """The columns of a (m, 3) or (m, 3, 3) array as contiguous arrays: ``[a[:, k] for k]``, or
    ``[[a[:, i, k] for k] for i]``."""
    if a.ndim == 2:
        return [np.ascontiguousarray(a[:, k]) for k in range(a.shape[1])]
    return [columns(a[:, i]) for i in range(a.shape[1])]


def candidate_pairs(lo, hi, c0, c1, small, dims, axis=0):
    """Batches (a, b) of the pairs of faces in ``small`` whose closed boxes overlap, each pair once,
    a < b.

    Parameters
    ----------
    lo, hi : (m, 3) float64
        Face boxes.
    c0, c1 : (m, 3) int64
        Each box's lowest and highest grid cell.
    small : (s,) int64
        The faces to pair (their boxes span few cells).
    dims : (3,) int64
        Cells per axis.
    axis : int
        The axis each cell is swept along (``crossing_kernels.sweep_axis``).

    Yields
    ------
    a, b : (k,) int64
        At least :data:`PAIRS` pairs per batch, but for the last.
    """
    batch, count = [], 0
    for a, b in _cell_pairs(lo, hi, c0, c1, small, dims, axis):
        batch.append((a, b))
        count += len(a)
        if count >= PAIRS:
            yield _joined(batch)
            batch, count = [], 0
    if count:
        yield _joined(batch)


def _joined(batch):
    return np.concatenate([a for a, _ in batch]), np.concatenate([b for _, b in batch])


def _cell_pairs(lo, hi, c0, c1, small, dims, axis):
    """(a, b) pairs (:func:`candidate_pairs`) as found, for one offset d after another."""
    byx = small[np.argsort(lo[small, axis], kind="stable")]
    n = (c1 - c0 + 1)[byx]  # (s, 3) cells per axis
    count = n.prod(axis=1)
    face = np.repeat(byx, count)  # (e,) one entry per cell a box covers
    k = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)  # index within the box
    n = np.repeat(n, count, axis=0)
    here = [c0[face, 0] + k // (n[:, 1] * n[:, 2]), c0[face, 1] + (k // n[:, 2]) % n[:, 1],
            c0[face, 2] + k % n[:, 2]]
    cell = (here[0] * dims[1] + here[1]) * dims[2] + here[2]
    order = np.argsort(cell, kind="stable")  # by cell, and by lowest coordinate along the sweep within a cell
    cell, face = cell[order], face[order]
    e = len(cell)
    start = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    last = np.repeat(np.r_[start[1:], e], np.diff(np.r_[start, e])) - 1  # (e,) last entry of its cell
    Elo = [np.ascontiguousarray(lo[face, q]) for q in range(3)]
    Ehi = [np.ascontiguousarray(hi[face, q]) for q in range(3)]
    # bit q: this entry's cell is its box's lowest along axis q; a pair's lowest common cell is where
    # the two entries' bits make all three
    low = np.zeros(e, np.uint8)
    for q in range(3):
        low |= (c0[face, q] == here[q][order]).astype(np.uint8) << q
    x = np.flatnonzero(last > np.arange(e))
    d = 1
    while len(x):
        # the lowest coordinate ascends in a cell: the later boxes start later
        x = x[Elo[axis][x + d] <= Ehi[axis][x]]
        y = x + d
        ok = (low[x] | low[y]) == 7
        for q in ((axis + 1) % 3, (axis + 2) % 3):
            ok &= (Elo[q][x] <= Ehi[q][y]) & (Elo[q][y] <= Ehi[q][x])
        if ok.any():
            a, b = face[x[ok]], face[y[ok]]
            yield np.minimum(a, b), np.maximum(a, b)
        d += 1
        x = x[last[x] >= x + d]


def shared(FC, f, g) -> list:
    """Three (k,) bool: whether corner i of face g is a corner of face f, by index (``FC`` the
    columns of F)."""
    Ff = [FC[q][f] for q in range(3)]
    out = []
    for i in range(3):
        gi = FC[i][g]
        out.append((gi == Ff[0]) | (gi == Ff[1]) | (gi == Ff[2]))
    return out


def plane_apart(TC, NC, MC, f, g, skip) -> np.ndarray:
    """(k,) bool: whether the corners of face g not shared with face f (``skip``, from :func:`shared`)
    are strictly on one side of f's plane, at least one of them.

    ``crossing_filter._plane_apart`` in columns: orient(f's corners, p) = (p − f_0) · N_f with its
    error bound from M_f (:func:`meshfix.extract.crossing_kernels.side_det`, the same operations in
    the same order). ``TC`` (the corners, ``TC[i][q]``), ``NC``, ``MC``: columns.
    """
    P = [TC[0][q][f] for q in range(3)]
    n = [NC[q][f] for q in range(3)]
    m = [MC[q][f] for q in range(3)]
    pos = neg = None
    for i in range(3):
        w = [TC[i][q][g] - P[q] for q in range(3)]
        d = w[0] * n[0]
        d += w[1] * n[1]
        d += w[2] * n[2]
        for q in range(3):
            np.abs(w[q], out=w[q])
            w[q] *= m[q]
        bound = w[0]
        bound += w[1]
        bound += w[2]
        bound *= ERR_BOUND
        p = (d > bound) | skip[i]
        np.negative(bound, out=bound)
        s = (d < bound) | skip[i]
        pos = p if pos is None else pos & p
        neg = s if neg is None else neg & s
    return (pos | neg) & ~(skip[0] & skip[1] & skip[2])


def axis_plane_apart(TC, FC, a, b) -> np.ndarray:
    """(k,) bool: whether faces a and b are apart along an axis plane x_u = t, by exact comparisons
    of their corners (``TC`` the columns of the corners, ``TC[i][u]``): what
    ``crossing_kernels._axis_plane_apart`` decides (its docstring has the proof), in columns."""
    out = np.zeros(len(a), np.bool_)
    A = [[TC[i][u][a] for u in range(3)] for i in range(3)]  # A[i][u]: corner i, coordinate u
    B = [[TC[i][u][b] for u in range(3)] for i in range(3)]
    Fa, Fb = [FC[i][a] for i in range(3)], [FC[i][b] for i in range(3)]
    at_b = [(Fa[i] == Fb[0]) | (Fa[i] == Fb[1]) | (Fa[i] == Fb[2]) for i in range(3)]  # a's corner i in b
    for u in range(3):
        amax = np.maximum(np.maximum(A[0][u], A[1][u]), A[2][u])
        amin = np.minimum(np.minimum(A[0][u], A[1][u]), A[2][u])
        bmax = np.maximum(np.maximum(B[0][u], B[1][u]), B[2][u])
        bmin = np.minimum(np.minimum(B[0][u], B[1][u]), B[2][u])
        first = amax <= bmin
        second = ~first & (bmax <= amin)
        out |= (first & (amax < bmin)) | (second & (bmax < amin))
        r = np.flatnonzero(((first & (amax == bmin)) | (second & (bmax == amin))) & ~out)  # touching
        if len(r) == 0:
            continue
        t = np.where(first[r], amax[r], bmax[r])
        on_a = [A[i][u][r] == t for i in range(3)]
        on_b = [B[i][u][r] == t for i in range(3)]
        empty = np.zeros(len(r), np.bool_)
        point = np.ones(len(r), np.bool_)
        P = [t, t, t]
        for w in range(3):
            if w == u:
                continue
            lo = np.maximum(_extreme(np.minimum, on_a, [A[i][w][r] for i in range(3)], np.inf),
                            _extreme(np.minimum, on_b, [B[i][w][r] for i in range(3)], np.inf))
            hi = np.minimum(_extreme(np.maximum, on_a, [A[i][w][r] for i in range(3)], -np.inf),
                            _extreme(np.maximum, on_b, [B[i][w][r] for i in range(3)], -np.inf))
            empty |= lo > hi
            point &= ~(lo < hi)
            P[w] = lo
        at = np.zeros(len(r), np.bool_)
        for i in range(3):
            at |= (A[i][0][r] == P[0]) & (A[i][1][r] == P[1]) & (A[i][2][r] == P[2]) & at_b[i][r]
        done = empty | (point & at)
        rest = np.flatnonzero(~done)
        if len(rest):
            done[rest] = _hulls_apart(A, B, Fa, Fb, r[rest], t[rest], u)
        out[r] |= done
    return out


def _hulls_apart(A, B, Fa, Fb, r, t, u) -> np.ndarray:
    """(k,) bool: ``crossing_kernels._hulls_apart`` (its docstring has the proof) for the pairs r,
    each touching its axis plane x_u = t (A, B: the corners' columns, ``A[i][u]``; Fa, Fb: the
    indices' columns), in columns, with the same float operations."""
    v, w = (u + 1) % 3, (u + 2) % 3
    out = np.zeros(len(r), np.bool_)
    for X, Y, FX, FY in ((A, B, Fa, Fb), (B, A, Fb, Fa)):
        Xv, Xw = [X[i][v][r] for i in range(3)], [X[i][w][r] for i in range(3)]
        Yv, Yw = [Y[i][v][r] for i in range(3)], [Y[i][w][r] for i in range(3)]
        Xon, Yon = [X[i][u][r] == t for i in range(3)], [Y[i][u][r] == t for i in range(3)]
        FXr, FYr = [FX[i][r] for i in range(3)], [FY[i][r] for i in range(3)]
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            third = certain_sign(*orient2_det(Xv[i], Xw[i], Xv[j], Xw[j], Xv[k], Xw[k]))
            ok = Xon[i] & Xon[j] & ~(Xon[k] & (third == 0))
            s = np.where(Xon[k], -third, 0)  # the side the other face must be on; 0: either, as one
            for q in range(3):
                check = Yon[q] & (FYr[q] != FXr[i]) & (FYr[q] != FXr[j])
                o = certain_sign(*orient2_det(Xv[i], Xw[i], Xv[j], Xw[j], Yv[q], Yw[q]))
                ok &= ~(check & ((o == 0) | ((s != 0) & (o != s))))
                s = np.where(check, o, s)
            out |= ok
    return out


def _extreme(op, on, x, none):
    """op (np.minimum or np.maximum) over the three x[i] where on[i], ``none`` where none is."""
    return op(op(np.where(on[0], x[0], none), np.where(on[1], x[1], none)), np.where(on[2], x[2], none))
