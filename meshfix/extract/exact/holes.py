"""Hole loops: the singular edges of the kept faces, walked into closed vertex cycles.

An edge a→b with net multiplicity k is walked k times. Each vertex of the
singular-edge graph has as many edges in as out (the boundary of a face set is
a cycle), so walking unused out-edges always closes up; where several loops
meet at a vertex the walk takes them one after another, and the cycle is then
cut at its repeated vertices into simple loops.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.winding.singular import singular_edges


def hole_loops(F) -> list[np.ndarray]:
    """Simple closed loops of the singular edges of F, in the direction the faces use them.

    Parameters
    ----------
    F : (m, 3) int64

    Returns
    -------
    loops : list of (k,) int64
        Vertex cycles v0 → v1 → ... → v(k-1) → v0; each edge vi → vi+1 is used by the
        faces (net) in that direction, so a fill must use it backwards.

    Raises
    ------
    MeshError
        When the singular edges are not a union of cycles.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> [len(loop) for loop in hole_loops(F[2:])]
    [4]
    """
    if len(F) == 0:
        return []
    E, mult = singular_edges(F)
    if len(E) == 0:
        return []
    E = np.repeat(E, mult, axis=0)
    order = np.argsort(E[:, 0], kind="stable")
    E = E[order]
    starts = {}
    heads = E[:, 0]
    uniq, first, cnt = np.unique(heads, return_index=True, return_counts=True)
    out_edges = {int(v): list(range(s, s + c)) for v, s, c in zip(uniq, first, cnt, strict=True)}
    for v, lst in out_edges.items():
        starts[v] = lst
    indeg = np.bincount(E[:, 1], minlength=int(E.max()) + 1)
    outdeg = np.bincount(E[:, 0], minlength=int(E.max()) + 1)
    if (indeg != outdeg).any():
        raise MeshError("the hole boundary is not a union of cycles (unbalanced vertex)")
    used = np.zeros(len(E), bool)
    loops: list[np.ndarray] = []
    for e0 in range(len(E)):
        if used[e0]:
            continue
        cycle = []
        e = e0
        while not used[e]:
            used[e] = True
            a, b = int(E[e, 0]), int(E[e, 1])
            cycle.append(a)
            nxt = [x for x in starts.get(b, []) if not used[x]]
            if not nxt:
                break
            e = nxt[0]
        loops.extend(_simple(np.asarray(cycle, np.int64)))
    return loops


def _simple(cycle: np.ndarray) -> list[np.ndarray]:
    """Cut a closed walk at its repeated vertices into simple cycles."""
    out = []
    stack: list[int] = []
    pos: dict[int, int] = {}
    for v in [*cycle.tolist(), int(cycle[0])]:
        if v in pos:
            i = pos[v]
            loop = stack[i:]
            if len(loop) >= 2:
                out.append(np.asarray(loop, np.int64))
            for u in loop[1:]:
                del pos[u]
            del stack[i + 1 :]
        else:
            pos[v] = len(stack)
            stack.append(v)
    return [c for c in out if len(c) >= 2]


def split_open(V, loops, leave_open) -> tuple[list[np.ndarray], list[int]]:
    """The loops to fill, and the ids of those to leave open: the selection hook before the fill stage.

    Parameters
    ----------
    V : (n, 3) float64
        The vertices ``loops`` index.
    loops : list of (k,) int64
        From :func:`hole_loops`.
    leave_open : list of (int, (k, 3) float64) or None
        (id, corner positions) of input holes to leave open. A loop is left open when it runs
        through exactly those positions; any other loop (one the arrangement or the labels made) is
        filled.

    Returns
    -------
    fill : list of (k,) int64
    left_open : list of int
        Ids of the holes found among ``loops`` and left open, ascending.
    """
    if not leave_open:
        return loops, []
    wanted = {_key(P): i for i, P in leave_open}
    fill, left = [], []
    for loop in loops:
        i = wanted.get(_key(V[loop]))
        if i is None:
            fill.append(loop)
        else:
            left.append(i)
    return fill, sorted(left)


def _key(P) -> tuple:
    """A loop's corners as a sorted tuple of coordinate triples (exact, order-free)."""
    return tuple(sorted(map(tuple, np.asarray(P, np.float64).tolist())))


def without_open_edges(V, E, m, open_loops) -> tuple[np.ndarray, np.ndarray]:
    """The singular edges (E, m) without those of the holes left open.

    The fills' w = 1/2 sheet is then that of the input with its open holes capped (the cone
    construction over the remaining loops only): a terrain's outer border left open does not
    bend the sheet that its inner holes are filled on.

    Parameters
    ----------
    V : (n, 3) float64
        The vertices E indexes.
    E : (k, 2) int64
    m : (k,) int64
    open_loops : list of (j, 3) float64
        Corner positions of each hole left open.

    Returns
    -------
    E, m
        The edges whose two corners are not consecutive on an open loop (both unchanged when that
        would leave none).
    """
    if not open_loops or len(E) == 0:
        return E, m
    gone = set()
    for P in open_loops:
        rows = list(map(tuple, np.asarray(P, np.float64).tolist()))
        gone.update(frozenset(e) for e in zip(rows, rows[1:] + rows[:1], strict=True))
    ends = V[E].tolist()  # (k, 2, 3)
    keep = np.array([frozenset(map(tuple, pair)) not in gone for pair in ends], bool)
    return (E[keep], m[keep]) if keep.any() else (E, m)
