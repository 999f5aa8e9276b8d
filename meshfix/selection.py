"""Selective repair: which holes to fill and which components to keep (issue 22).

A *hole* is a boundary loop of the oriented input (:func:`meshfix.pipeline.orient_input`:
welded, duplicates merged, consistently oriented), walked by
:func:`meshfix.extract.exact.holes.hole_loops`. Its **id** is its rank when the loops are sorted
by their smallest vertex index (then by length and vertex sequence), each loop written from that
vertex: the same input file gives the same ids in ``meshfix info --holes`` and in the repair.

A hole is filled unless it is over a limit (``max_hole_edges``, ``max_hole_diameter``,
``max_hole_area``) or not among ``fill_holes``; only the exact method can leave one open
(the grid methods extract a closed level set). Components (edge-connected parts of the oriented
input) are dropped before the repair by ``keep``; every dropped one is listed in the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from meshfix.errors import OptionError

KEEP_RULES = ("all", "largest", "min-faces", "min-diameter")
"""``all`` (the default) keeps every component; ``largest`` the one of largest area; ``min-faces N``
those with at least N faces; ``min-diameter D`` those whose bounding-box diagonal is at least D."""

EXACT_AREA_LOOP = 400
"""Loops up to this many edges get the area of their minimum-area triangulation as ``fill_area``;
longer ones the norm of their vector area, the area of a flat fill and a lower bound for any fill."""

HULL_LOOP = 2048
"""Loops longer than this measure their diameter on their convex hull's vertices."""


@dataclass(frozen=True)
class Limit:
    """A bound that is absolute (``percent`` False) or a percentage of a reference size."""

    value: float
    percent: bool = False

    def bound(self, reference: float) -> float:
        return self.value * reference / 100.0 if self.percent else self.value

    def __str__(self) -> str:
        return f"{self.value:g}%" if self.percent else f"{self.value:g}"


@dataclass(frozen=True)
class Selection:
    """The validated options of selective repair (:func:`check_selection`).

    Attributes
    ----------
    max_edges : int or None
    max_diameter, max_area : Limit or None
        Percentages of the input's bounding-box diagonal and of its surface area.
    ids : tuple of int or None
        ``fill_holes``: only these holes are filled.
    keep : str
        One of :data:`KEEP_RULES`.
    keep_value : int, Limit or None
        N of ``min-faces``, D of ``min-diameter`` (a percentage of the input's diagonal).
    """

    max_edges: int | None = None
    max_diameter: Limit | None = None
    max_area: Limit | None = None
    ids: tuple[int, ...] | None = None
    keep: str = "all"
    keep_value: int | Limit | None = None

    @property
    def limits_holes(self) -> bool:
        """Whether some hole may be left open (so only the exact method applies)."""
        return (self.max_edges is not None or self.max_diameter is not None or self.max_area is not None
                or self.ids is not None)

    @property
    def active(self) -> bool:
        return self.limits_holes or self.keep != "all"

    def as_dict(self) -> dict:
        """JSON-serializable, for reports and batch settings."""
        return {"max_hole_edges": self.max_edges,
                "max_hole_diameter": None if self.max_diameter is None else str(self.max_diameter),
                "max_hole_area": None if self.max_area is None else str(self.max_area),
                "fill_holes": None if self.ids is None else list(self.ids),
                "keep": self.keep if self.keep_value is None else f"{self.keep} {self.keep_value}"}


def check_selection(*, max_hole_edges=None, max_hole_diameter=None, max_hole_area=None, fill_holes=None,
                    keep="all") -> Selection:
    """Validate the selective-repair options; raise :class:`~meshfix.errors.OptionError` for a bad one.

    Parameters
    ----------
    max_hole_edges : int, optional
        Holes with more boundary edges stay open.
    max_hole_diameter, max_hole_area : float or str, optional
        A number, or a string like ``"10%"`` (of the bounding-box diagonal, of the surface area).
    fill_holes : iterable of int or str, optional
        Hole ids (``meshfix info --holes``), or a string ``"0,3,4"``; only these are filled.
    keep : str or tuple
        ``"all"``, ``"largest"``, ``("min-faces", N)``, ``("min-diameter", D)`` (or ``"min-faces N"``).

    Returns
    -------
    Selection
    """
    max_edges = None
    if max_hole_edges is not None:
        max_edges = _count("max_hole_edges", max_hole_edges)
    ids = None
    if fill_holes is not None:
        items = fill_holes.replace(",", " ").split() if isinstance(fill_holes, str) else list(fill_holes)
        ids = tuple(sorted({_count("fill_holes", i, what="hole ids") for i in items}))
    rule, value = _keep(keep)
    return Selection(max_edges=max_edges, max_diameter=_limit("max_hole_diameter", max_hole_diameter),
                     max_area=_limit("max_hole_area", max_hole_area), ids=ids, keep=rule, keep_value=value)


def _count(name: str, x, *, what: str = "an integer") -> int:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise OptionError(name, f"must be {what} >= 0, got {x!r}") from None
    if not math.isfinite(v) or v < 0 or v != int(v):
        raise OptionError(name, f"must be {what} >= 0, got {x!r}")
    return int(v)


def _limit(name: str, x) -> Limit | None:
    if x is None:
        return None
    percent = isinstance(x, str) and x.strip().endswith("%")
    text = x.strip().rstrip("%") if isinstance(x, str) else x
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise OptionError(name, f"must be a number or a percentage like 10%, got {x!r}") from None
    if not math.isfinite(v) or v < 0:
        raise OptionError(name, f"must be >= 0, got {x!r}")
    if percent and v > 100:
        raise OptionError(name, f"a percentage must be at most 100%, got {x!r}")
    return Limit(v, percent)


def _keep(keep) -> tuple[str, int | Limit | None]:
    parts = keep.replace("=", " ").split() if isinstance(keep, str) else list(keep)
    if not parts or parts[0] not in KEEP_RULES:
        raise OptionError("keep", f"must be one of all, largest, min-faces N, min-diameter D; got {keep!r}")
    rule = parts[0]
    if rule in ("all", "largest"):
        if len(parts) != 1:
            raise OptionError("keep", f"{rule} takes no value, got {keep!r}")
        return rule, None
    if len(parts) != 2:
        raise OptionError("keep", f"{rule} needs one value, e.g. {rule} 10, got {keep!r}")
    if rule == "min-faces":
        return rule, _count("keep", parts[1], what="a face count")
    return rule, _limit("keep", parts[1])


@dataclass(frozen=True)
class Hole:
    """One boundary loop of the oriented input.

    Attributes
    ----------
    id : int
    loop : (k,) int64
        Vertex indices into the input V, starting at the smallest, in the direction the
        oriented faces use the edges.
    stats : dict
        ``edges``, ``perimeter``, ``diameter``, ``planarity`` (the loop's largest distance from
        its best-fit plane over its diameter: 0 is planar), ``fill_area`` and ``fill_area_kind``.
    """

    id: int
    loop: np.ndarray
    stats: dict

    def as_dict(self) -> dict:
        return {"id": self.id, "vertex": int(self.loop[0]), **self.stats}


def find_holes(V, F) -> list[Hole]:
    """The holes of an oriented mesh (V, F), with their ids and measures.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented (:func:`meshfix.winding.orient.orient`).

    Returns
    -------
    list of Hole
        In id order.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> [(h.id, h.stats["edges"]) for h in find_holes(V, F[2:])]
    [(0, 4)]
    """
    from meshfix.extract.exact.holes import hole_loops

    loops = []
    for loop in hole_loops(F):
        s = int(np.argmin(loop))
        loops.append(np.roll(loop, -s))
    loops.sort(key=lambda c: (int(c[0]), len(c), c.tolist()))
    return [Hole(id=i, loop=c, stats=loop_stats(V[c])) for i, c in enumerate(loops)]


def loop_stats(P) -> dict:
    """Measures of one closed loop P[0] → ... → P[k-1] → P[0], (k, 3) float64."""
    P = np.asarray(P, np.float64)
    k = len(P)
    perimeter = float(np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).sum())
    diameter = _diameter(P)
    c = P.mean(axis=0)
    if k >= 3:
        normal = np.linalg.svd(P - c, full_matrices=False)[2][-1]
        off = float(np.abs((P - c) @ normal).max())
    else:
        off = 0.0
    area, kind = _fill_area(P)
    return {"edges": int(k), "perimeter": perimeter, "diameter": diameter,
            "planarity": off / diameter if diameter > 0 else 0.0, "fill_area": area, "fill_area_kind": kind}


def _diameter(P) -> float:
    Q = P
    if len(P) > HULL_LOOP:
        from scipy.spatial import ConvexHull, QhullError

        try:
            Q = P[ConvexHull(P).vertices]
        except QhullError:  # flat: the hull of the loop in its plane
            c = P.mean(axis=0)
            _, _, Vt = np.linalg.svd(P - c, full_matrices=False)
            try:
                Q = P[ConvexHull((P - c) @ Vt[:2].T).vertices]
            except QhullError:  # collinear
                t = (P - c) @ Vt[0]
                Q = P[[int(np.argmin(t)), int(np.argmax(t))]]
    best = 0.0
    for s in range(0, len(Q), 512):
        d = np.linalg.norm(Q[s:s + 512, None, :] - Q[None, :, :], axis=2)
        best = max(best, float(d.max(initial=0.0)))
    return best


def _fill_area(P) -> tuple[float, str]:
    k = len(P)
    if 3 <= k <= EXACT_AREA_LOOP:
        from meshfix.errors import MeshError
        from meshfix.extract.exact.triangulate import min_area_triangulation

        try:
            T = min_area_triangulation(P)
        except MeshError:
            pass
        else:
            a = 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1)
            return float(a.sum()), "min_area_triangulation"
    vec = 0.5 * np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)
    return float(np.linalg.norm(vec)), "vector_area"


def surface_scale(V, F) -> tuple[float, float]:
    """The references of the percentages: the bounding-box diagonal of F's vertices, and F's area."""
    used = np.unique(F)
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0))) if len(used) else 0.0
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    return diag, float(area)


@dataclass(frozen=True)
class Plan:
    """What the repair will do with the input's holes and components (:func:`plan_selection`).

    Attributes
    ----------
    F : (m', 3) int64
        The oriented faces of the components kept.
    holes : list of Hole
        All holes of the oriented input.
    fill : list of int
        Ids of the holes to fill.
    open : list of int
        Ids of the holes to leave open (over a limit or not named), in kept components.
    report : dict
        ``holes`` (each hole with its ``action``) and ``components_dropped``.
    faces : (m',) int64
        The row of the oriented input of each face of ``F`` (for the map to the input faces).
    """

    F: np.ndarray
    holes: list
    fill: list
    open: list
    report: dict
    faces: np.ndarray

    def open_loops(self) -> list[tuple[int, np.ndarray]]:
        """(id, loop) of each hole to leave open."""
        by_id = {h.id: h for h in self.holes}
        return [(i, by_id[i].loop) for i in self.open]


def plan_selection(V, Fo, sel: Selection) -> Plan:
    """Drop components by ``sel.keep`` and sort the holes into filled and left open.

    Parameters
    ----------
    V : (n, 3) float64
    Fo : (m, 3) int64
        The oriented input.
    sel : Selection

    Returns
    -------
    Plan

    Raises
    ------
    OptionError
        When ``fill_holes`` names a hole the input does not have.
    """
    from meshfix.topology import face_components

    holes = find_holes(V, Fo) if sel.limits_holes else []
    if sel.ids is not None:
        unknown = [i for i in sel.ids if i >= len(holes)]
        if unknown:
            raise OptionError("fill_holes", f"no hole with id {', '.join(map(str, unknown))}: the input has "
                                            f"{len(holes)} holes (ids 0..{len(holes) - 1}; see meshfix info --holes)")
    diag, area = surface_scale(V, Fo)
    count, label = face_components(Fo, len(V))
    keep = _kept_components(V, Fo, label, count, sel, diag)
    dropped = []
    for c in np.flatnonzero(~keep):
        faces = np.flatnonzero(label == c)
        used = np.unique(Fo[faces])
        dropped.append({"component": int(c), "faces": len(faces), "smallest_vertex": int(used[0]),
                        "area": _area(V, Fo[faces]),
                        "diameter": float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))})
    if not keep.any():
        raise OptionError("keep", f"{sel.as_dict()['keep']} drops all {count} components")
    vertex_kept = np.zeros(len(V), bool)
    vertex_kept[Fo[keep[label]]] = True
    records, fill, left = [], [], []
    for h in holes:
        s = h.stats
        bounds = (("edges", sel.max_edges, s["edges"]),
                  ("diameter", None if sel.max_diameter is None else sel.max_diameter.bound(diag), s["diameter"]),
                  ("area", None if sel.max_area is None else sel.max_area.bound(area), s["fill_area"]))
        over = [name for name, lim, x in bounds if lim is not None and x > lim]
        if not vertex_kept[h.loop[0]]:
            action = "dropped with its component"
        elif over or (sel.ids is not None and h.id not in sel.ids):
            action = "left open"
            left.append(h.id)
        else:
            action = "filled"
            fill.append(h.id)
        records.append({**h.as_dict(), "action": action, "over": over})
    report = {"options": sel.as_dict(), "reference": {"diagonal": diag, "area": area},
              "holes": records, "components_dropped": dropped}
    faces = np.flatnonzero(keep[label])
    return Plan(F=Fo[faces], holes=holes, fill=fill, open=left, report=report, faces=faces)


def _kept_components(V, Fo, label, count, sel: Selection, diag: float) -> np.ndarray:
    """(count,) bool: which components ``sel.keep`` keeps."""
    if sel.keep == "all" or count == 0:
        return np.ones(count, bool)
    if sel.keep == "min-faces":
        return np.bincount(label, minlength=count) >= sel.keep_value
    if sel.keep == "largest":
        a = np.bincount(label, weights=_face_areas(V, Fo), minlength=count)
        keep = np.zeros(count, bool)
        keep[int(np.argmax(a))] = True  # the first of equal areas
        return keep
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    corner_label = np.repeat(label, 3)
    X = V[Fo.ravel()]
    np.minimum.at(lo, corner_label, X)
    np.maximum.at(hi, corner_label, X)
    return np.linalg.norm(hi - lo, axis=1) >= sel.keep_value.bound(diag)


def _face_areas(V, F) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def _area(V, F) -> float:
    return float(_face_areas(V, F).sum())


def apply_plan(oriented, plan: Plan):
    """``orient_input``'s result with only the kept components' faces, and the input report updated.

    Parameters
    ----------
    oriented : tuple
        ``(o, report_input, seconds)`` from :func:`meshfix.pipeline.orient_input`.
    plan : Plan

    Returns
    -------
    tuple
        The same triple, ``o.F`` replaced by ``plan.F`` (and ``o.source`` by its rows); ``report_input`` recounts
        ``boundary_edges`` and ``holes`` on it and adds ``components_dropped``.
    """
    from meshfix.winding import edge_components, singular_edges

    o, report_input, seconds = oriented
    if len(plan.F) == len(o.F):
        return oriented
    E, _ = singular_edges(plan.F)
    n_loops, _ = edge_components(E)
    ri = dict(report_input, boundary_edges=len(E), holes=int(n_loops),
              components_dropped=len(plan.report["components_dropped"]))
    return replace(o, F=plan.F, source=o.source[plan.faces]), ri, seconds


def list_holes(V, F) -> dict:
    """The holes of a mesh as :func:`meshfix.repair` numbers them, for ``meshfix info --holes``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Any mesh; it is oriented first, as the repair does.

    Returns
    -------
    dict
        ``holes``: one record per hole (``id``, ``vertex`` (its smallest vertex index), ``edges``,
        ``perimeter``, ``diameter``, ``planarity``, ``fill_area``, ``fill_area_kind``, and
        ``diameter_percent`` / ``fill_area_percent`` of the references); ``reference``: the
        bounding-box ``diagonal`` and surface ``area`` that percentages are of.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> [h["edges"] for h in list_holes(V, F[2:])["holes"]]
    [4]
    """
    from meshfix._validate import as_mesh
    from meshfix.winding.orient import orient

    V, F = as_mesh(V, F)
    Fo = orient(V, F).F
    diag, area = surface_scale(V, Fo) if len(Fo) else (0.0, 0.0)
    holes = []
    for h in find_holes(V, Fo):
        d = h.as_dict()
        d["diameter_percent"] = 100 * d["diameter"] / diag if diag > 0 else 0.0
        d["fill_area_percent"] = 100 * d["fill_area"] / area if area > 0 else 0.0
        holes.append(d)
    return {"holes": holes, "reference": {"diagonal": diag, "area": area}}


def settled_report(plan: Plan, left_open) -> dict:
    """``plan.report`` after the repair: a hole planned open that the repair did not find among its loops
    (the arrangement cut or merged it) was filled with the other loops, and its ``action`` says so.

    Parameters
    ----------
    plan : Plan
    left_open : list of int
        The ids the repair left open (``report["output"]["holes_left_open"]``).
    """
    done = set(left_open)
    holes = [dict(h, action="filled (its loop changed in the arrangement)")
             if h["action"] == "left open" and h["id"] not in done else h for h in plan.report["holes"]]
    return dict(plan.report, holes=holes)
