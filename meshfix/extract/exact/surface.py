"""The exact surface of an oriented mesh: its own triangles where they bound w > 1/2, plus hole fills.

Not certified and not a repair by itself: :func:`meshfix.extract.exact.repair.repair_exact` (the
exact method) orients the input, calls :func:`exact_surface`, decimates and certifies.

DESIGN.md §7: arrange the crossing faces exactly, label manifold patches by
whether w straddles 1/2 across them, keep and orient those that do, split the
kept non-manifold edges into sheets, and fill the hole loops that remain. Thin
sheets (patches with both sides outside the solid, DESIGN.md §5b) are neither
kept nor filled; they are handed on in ``ExactResult.thin_sheets``
(:mod:`~meshfix.extract.exact.sheet_union` thickens them). The caller
certifies the result (:func:`meshfix.extract.exact.repair.repair_exact`); a step that cannot go
on raises :class:`ExactError` with the reason, which ``auto`` puts in
``report["fallback"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from meshfix.defaults import DEFAULT_FILL, DEFAULT_SHEETS, FILLS  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError, OptionError
from meshfix.extract.exact.arrangement import arrange
from meshfix.extract.exact.budget import QUICK_FACES, run_native
from meshfix.extract.exact.degenerate import clean_arrangement, clean_merged, resolve_degenerate
from meshfix.extract.exact.hole_fill import fill_loops
from meshfix.extract.exact.holes import hole_loops, split_open, without_open_edges
from meshfix.extract.exact.manifold_split import (
    cancelling_faces,
    nonmanifold_edge_count,
    split_sheets,
    unpaired_edge_count,
)
from meshfix.extract.exact.patch_labels import closed_labels, label_faces
from meshfix.extract.exact.sheet_projection import sheet_boundary
from meshfix.extract.exact.thin_sheets import SheetFaces, find_sheets, patch_sheets
from meshfix.extract.intersections import Disjoint, crossing_pairs
from meshfix.geometry import face_areas as _areas
from meshfix.progress import tick as _tick
from meshfix.winding.singular import singular_edges


SECOND_PASS_ROUNDS = 6
"""At most this many unions in :func:`second_pass`: the first, then one more while the rounded
result has crossing faces (the Fokker triplane's slivers needed four)."""


class ExactError(MeshError):
    """The exact method cannot produce a mesh for this input; ``stage`` names the step."""

    def __init__(self, stage: str, message: str):
        super().__init__(f"{stage}: {message}")
        self.stage = stage


@dataclass(frozen=True)
class ExactResult:
    """Result of :func:`exact_surface`.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The kept faces first (``report["kept"]["faces"]`` of them), then the fills.
    report : dict
        ``arrangement``, ``labels``, ``sheets``, ``kept``, ``added``, ``timings``.
    kept_input : (m_in,) bool
        Which faces of the input F have a part among the kept faces.
    birth : (m,) int64
        The input face each output face is part of; -1 for fill faces.
    provisional : (m,) bool or None
        Faces that :func:`second_pass` may trim where others cross them: mixed patches kept whole,
        fills whose loop's disk could not be put on the sheet, and fills whose sheet runs on
        through other closed parts.
    fill_interior : (k,) int64
        Indices into V of the fills' interior vertices.
    disjoint : meshfix.extract.intersections.Disjoint or None
        The kept faces' corners, when the arrangement's exact test found no crossing pair at all:
        then the kept faces are input faces with the input's coordinates, welded, and no two of
        them cross (the test covered every pair). The certificate reuses it for the kept faces'
        mutual pairs after checking it against the mesh as written. None when anything was remeshed
        (CGAL's new vertices are rounded to float64, which can make rounded faces cross).
    """

    V: np.ndarray
    F: np.ndarray
    report: dict
    kept_input: np.ndarray
    birth: np.ndarray
    fill_interior: np.ndarray
    disjoint: Disjoint | None = None
    provisional: np.ndarray | None = None
    thin_sheets: SheetFaces | None = None
    """The thin sheets outside the solid (:mod:`~meshfix.extract.exact.thin_sheets`),
    left out of the faces above; None when the path that ran does not look for them."""


def exact_surface(V, F, *, fill: str = DEFAULT_FILL, progress=None, crossings=None, leave_open=None,
                 deadline=None, sheets: str = DEFAULT_SHEETS) -> ExactResult:
    """Keep the faces of (V, F) that bound w > 1/2, exactly, and fill what they leave open.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented (:func:`meshfix.winding.orient.orient`), welded, no repeated corner.
    fill : {"sheet", "fair"}
    progress : callable, optional
        ``progress(stage, done, total)``.
    crossings : (k, 2) int64, optional
        The crossing pairs of (V, F), when the caller has them.
    leave_open : list of (int, (k, 3) float64), optional
        Input holes to leave open, by id and corner positions
        (:func:`~meshfix.extract.exact.holes.split_open`); ``report["left_open"]`` lists those found.
    deadline : meshfix.extract.exact.budget.Deadline, optional
        Checked before the arrangement (against its estimated cost) and after each stage.
    sheets : {"thicken", "drop"}
        Thin sheets outside the solid are left out of the kept faces and of the fills' sheet either
        way (``result.thin_sheets``); with ``"thicken"`` an input that is nothing but sheets gives a
        result with no face, for the caller to thicken, instead of an error.

    Returns
    -------
    ExactResult

    Raises
    ------
    ExactError
        When a step cannot go on (an edge that cannot be paired, a loop that cannot be filled).
    meshfix.extract.exact.budget.ExactTimeout
        When ``deadline`` passes.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> r = exact_surface(V, F[2:])  # two triangles gone: a 4-vertex loop, filled with a centre vertex
    >>> len(r.F), r.report["kept"]["faces"]
    (14, 10)
    """
    if fill not in FILLS:
        raise OptionError("fill", f"must be one of {', '.join(FILLS)}, got {fill!r}")
    timings: dict[str, float] = {}
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    in_area = float(_areas(V, F).sum())

    t = time.perf_counter()
    _tick(progress, "arrangement", 0)
    # degenerate faces go before the arrangement (CGAL gets none) and again after it (its rounded slivers)
    clean = resolve_degenerate(V, F)
    if len(clean.F) == 0:
        raise ExactError("cleanup", f"all {len(F)} faces have zero area: the input bounds no solid")
    arr = arrange(V, clean.F, pairs=None if clean.changed else crossings, deadline=deadline)
    arr = clean_arrangement(arr, clean.birth, settled=clean.settled, small_faces=clean.report["small_faces"])
    cleanup = {"input": clean.report, "arrangement": arr.report["degenerate"]}
    _tick(progress, "arrangement", 1)
    timings["arrangement"] = time.perf_counter() - t

    t = time.perf_counter()
    _tick(progress, "labels", 0)
    # the labels' winding numbers are native too (libigl's exact w on large arrangements); thin sheets
    # (DESIGN.md §5b) are neither kept nor filled, and their borders span no fill: both in one child,
    # where they share the fast winding number's tree
    lab, found = run_native(_labels_and_sheets, arr.V, arr.F, arr.mult, arr.cancelled, deadline=deadline,
                            stage="labels", quick=len(arr.F) <= QUICK_FACES)
    if leave_open:  # holes left open on purpose: the open surface is the answer, not a sheet to thicken
        found = replace(found, outside=np.zeros_like(found.outside), double=found.double[:0],
                        report=dict(found.report, patches=0, faces=0, area=0.0, double_sided_faces=0))
    lab = replace(lab, keep=lab.keep & ~found.outside)
    thin = SheetFaces(V=arr.V, F=np.concatenate([arr.F[found.outside], found.double]),
                      birth=np.r_[arr.birth[found.outside], np.full(len(found.double), -1, np.int64)],
                      report=found.report, mult=np.r_[arr.mult[found.outside], np.zeros(len(found.double), np.int64)])
    Fk = arr.F[lab.keep]
    Fk = np.where(lab.flip[lab.keep][:, None], Fk[:, ::-1], Fk)
    _tick(progress, "labels", 1)
    timings["labels"] = time.perf_counter() - t
    if deadline is not None:
        deadline.check("labels")
    if len(Fk) == 0 and found.found and sheets == "thicken":
        return _sheets_only(V, F, thin, lab.report, arr.report, timings)
    if len(Fk) == 0:
        raise ExactError("labels", "no input face bounds the solid w > 1/2")
    if not (clean.settled and arr.report["faces_remeshed"] == 0):
        # else every face is one of a settled cleanup's faces, which the same exact test found of
        # nonzero area (geometry.zero_area_faces), on the same corner positions
        _check_kept_areas(arr.V, Fk)

    t = time.perf_counter()
    try:
        Vs, Fs, sheets = split_sheets(arr.V, Fk)
    except MeshError as exc:
        raise ExactError("sheets", str(exc)) from None
    timings["sheets"] = time.perf_counter() - t

    t = time.perf_counter()
    _tick(progress, "fill", 0)
    try:
        loops = hole_loops(Fs)
    except MeshError as exc:
        raise ExactError("holes", str(exc)) from None
    loops, left_open = split_open(Vs, loops, leave_open)
    Fa, ma = arr.F[~found.outside], arr.mult[~found.outside]
    E, m = singular_edges(Fa if int(ma.max(initial=1)) == 1 else np.repeat(Fa, ma, axis=0))
    if loops and len(E) == 0:
        raise ExactError("fill", f"the kept faces leave {len(loops)} loops open, but the input has no "
                                   "boundary, so no w = 1/2 sheet spans them")
    if left_open:  # the sheet of the input with its open holes capped
        E, m = without_open_edges(arr.V, E, m, [P for i, P in leave_open if i in set(left_open)])
    try:
        fills = fill_loops(Vs, Fs, loops, sheet_boundary(arr.V, E, m) if len(E) else None, mode=fill)
    except MeshError as exc:
        raise ExactError("fill", str(exc)) from None
    _tick(progress, "fill", 1)
    timings["fill"] = time.perf_counter() - t
    if deadline is not None:
        deadline.check("fill")

    t = time.perf_counter()
    crossed = _crossed_dropped(fills, Fs, arr.F, replace(lab, keep=lab.keep | found.outside))
    timings["crossed_dropped"] = time.perf_counter() - t
    Fs = np.concatenate([Fs, arr.F[crossed]])
    keep_idx = np.concatenate([np.flatnonzero(lab.keep), crossed])
    from_crossed = np.arange(len(keep_idx)) >= int(lab.keep.sum())
    VO = fills.V
    fill_F = fills.F
    prov = fills.provisional if fills.provisional is not None else np.zeros(len(fill_F), bool)
    # a fin (a kept face with a free edge) is filled by its own reverse: the two coincide with opposite
    # orientations and cancel (multiplicity 0); a fill on the rim of a kept non-manifold edge meets the
    # faces there, which are paired by angle and split into sheets, as before filling
    closing = None
    gone = cancelling_faces(np.concatenate([Fs, fill_F])) if len(fill_F) else np.zeros(len(Fs), bool)
    if gone.any():
        k_ok, f_ok = ~gone[: len(Fs)], ~gone[len(Fs) :]
        Fs, keep_idx, from_crossed = Fs[k_ok], keep_idx[k_ok], from_crossed[k_ok]
        fill_F, prov = fill_F[f_ok], prov[f_ok]
        closing = {"cancelled_kept_faces": int((~k_ok).sum()), "cancelled_fill_faces": int((~f_ok).sum())}
    if len(fill_F) and nonmanifold_edge_count(np.concatenate([Fs, fill_F])):
        V2, F2, split = split_sheets(VO, np.concatenate([Fs, fill_F]))
        # kept only where it mends: faces around an edge that do not alternate would be cut loose
        if unpaired_edge_count(F2) < unpaired_edge_count(np.concatenate([Fs, fill_F])):
            VO, Fs, fill_F = V2, F2[: len(Fs)], F2[len(Fs) :]
            closing = dict(closing or {"cancelled_kept_faces": 0, "cancelled_fill_faces": 0}, **split)
    FO = np.concatenate([Fs, fill_F]) if len(fill_F) else Fs
    kept_area = float(_areas(VO, Fs).sum())
    report = {
        "arrangement": arr.report,
        "cleanup": cleanup,
        "labels": lab.report,
        "sheets": dict(sheets, after_fill=closing),
        "kept": {"faces": len(Fs), "area": kept_area,
                 "share_of_input_area": kept_area / in_area if in_area > 0 else 0.0,
                 "input_faces_kept": len(np.unique(arr.birth[keep_idx])),
                 "mixed_patches": len(lab.mixed) + len(np.unique(lab.patch[crossed])),
                 "dropped_faces_crossed_by_fills": len(crossed)},
        "added": {"fill": fill, "loops": len(loops), **fills.report, "faces": len(fill_F)},
        "timings": timings,
    }
    if leave_open:
        report["left_open"] = left_open
    kept_input = np.zeros(len(F), bool)
    kept_input[arr.birth[keep_idx]] = True
    proof = None
    unchanged = not _did(cleanup["arrangement"]) and not (closing and closing["cancelled_kept_faces"])
    if arr.report["crossing_pairs"] == 0 and arr.report["faces_remeshed"] == 0 and unchanged:
        proof = Disjoint(corners=arr.V[Fk])
    birth = np.concatenate([arr.birth[keep_idx], np.full(len(fill_F), -1, np.int64)])
    mixed_kept = np.isin(lab.patch[keep_idx], lab.mixed) | from_crossed
    return ExactResult(V=VO, F=FO, report=report, kept_input=kept_input, birth=birth,
                       fill_interior=fills.interior, disjoint=proof,
                       provisional=np.concatenate([mixed_kept, prov]), thin_sheets=thin)


def _labels_and_sheets(V, F, mult, cancelled):
    """:func:`~meshfix.extract.exact.patch_labels.label_faces` and
    :func:`~meshfix.extract.exact.thin_sheets.find_sheets` of the arrangement (V, F, mult).

    With no singular edge (a closed input, or closed parts that touch) and no cancelled face, w is
    an integer on each side of each patch, and one pair of samples per patch gives both its label and
    its mid value (:func:`~meshfix.extract.exact.patch_labels.closed_labels`)."""
    closed = closed_labels(V, F, mult) if len(cancelled) == 0 else None
    if closed is not None:
        lab = closed.labels
        return lab, patch_sheets(V, F, lab.patch, (closed.front + closed.back) / 2)
    lab = label_faces(V, F, mult)
    return lab, find_sheets(V, F, mult, lab.patch, lab.n_patches, cancelled=cancelled)


def _sheets_only(V, F, thin, labels: dict, arrangement: dict, timings: dict) -> ExactResult:
    """The result of an input whose faces are all thin sheets: no face, the sheets to thicken."""
    empty = np.zeros((0, 3), np.int64)
    report = {"arrangement": arrangement, "cleanup": None, "labels": labels,
              "sheets": {"nonmanifold_edges": 0, "split_vertices": 0},
              "kept": {"faces": 0, "area": 0.0, "share_of_input_area": 0.0, "input_faces_kept": 0,
                       "mixed_patches": 0, "dropped_faces_crossed_by_fills": 0},
              "added": {"fill": None, "loops": 0, "faces": 0, "interior_vertices": 0, "area": 0.0,
                        "largest": None, "min_angle_deg": None},
              "timings": timings}
    return ExactResult(V=np.zeros((0, 3)), F=empty, report=report, kept_input=np.zeros(len(F), bool),
                       birth=np.zeros(0, np.int64), fill_interior=np.zeros(0, np.int64), thin_sheets=thin)


def _crossed_dropped(fills, F_kept, F_arr, lab) -> np.ndarray:
    """Dropped arrangement faces of the patches that a fill crosses, when adding them keeps the mesh closed.

    A dropped patch that a fill crosses is mixed although its samples agreed (they all fell on one
    side of the fill): part of it bounds the solid. Its faces are added whole, provisional, and
    :func:`second_pass` trims them; only whole patches whose addition leaves every edge balanced are
    added (a closed part poking out of a hole), so the loops stay the ones filled.

    Returns
    -------
    faces : (k,) int64
        Indices into ``F_arr``.
    """
    dropped = np.flatnonzero(~lab.keep)
    none = np.zeros(0, np.int64)
    if len(fills.F) == 0 or len(dropped) == 0:
        return none
    sub = np.concatenate([fills.F, F_arr[dropped]])
    used = np.unique(sub)
    local = np.zeros(len(fills.V), np.int64)
    local[used] = np.arange(len(used))
    P = crossing_pairs(fills.V[used], local[sub])
    nf = len(fills.F)
    P = P[(P < nf).any(axis=1) & (P >= nf).any(axis=1)]
    if len(P) == 0:
        return none
    hit = np.unique(lab.patch[dropped[P.max(axis=1) - nf]])
    faces = np.flatnonzero(np.isin(lab.patch, hit) & ~lab.keep)
    closed_before = len(singular_edges(np.concatenate([F_kept, fills.F]))[0]) == 0
    closed_after = len(singular_edges(np.concatenate([F_kept, fills.F, F_arr[faces]]))[0]) == 0
    return faces if closed_before and closed_after else none


def _did(cleanup: dict) -> bool:
    """Whether a degenerate-face cleanup changed any face."""
    return any(cleanup[k] for k in ("merged_vertices", "repeated_corner_faces", "caps_split"))


def _check_kept_areas(V, Fk) -> None:
    """Fail early when kept faces are degenerate by the certificate's own measure (zero area, decided
    exactly: :func:`meshfix.extract.certify.degenerate_faces`), which the fills cannot change. Nothing
    later removes a kept face but the second arrangement pass, which runs only when crossings are all
    that failed."""
    from meshfix.extract.certify import degenerate_faces

    tiny = int(degenerate_faces(V, Fk).sum())
    if tiny:
        raise ExactError("labels", f"{tiny} kept faces have zero area, which the certificate fails")


def exact_union(V, F, *, progress=None, deadline=None, quick: bool = False) -> ExactResult:
    """The closed-input path: libigl's exact boolean union of (V, F) with itself (w > 0).

    For a closed, outward input w is an integer and w > 1/2 is w >= 1, which is what
    ``igl.copyleft.cgal.mesh_boolean(..., "union")`` extracts, from the same CGAL arrangement,
    with its cells labelled by winding number. Where coplanar overlaps are triangulated
    differently on their two faces, the per-patch vote of :func:`exact_surface` sees a jump of 2
    across a face of multiplicity 1 and cannot decide; libigl's cell extraction can.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented and closed (no singular edge).
    deadline : meshfix.extract.exact.budget.Deadline, optional
        The CGAL call runs where Ctrl-C or this deadline can end it ...
    quick : bool
        ... or here, when the caller estimates it under
        :data:`~meshfix.extract.exact.budget.QUICK_SECONDS`.

    Returns
    -------
    ExactResult
    """
    import igl.copyleft.cgal

    t = time.perf_counter()
    _tick(progress, "arrangement", 0)
    VO, FO, J = run_native(igl.copyleft.cgal.mesh_boolean, np.ascontiguousarray(V, np.float64),
                           np.ascontiguousarray(F, np.int64), np.zeros((0, 3)), np.zeros((0, 3), np.int64), "union",
                           deadline=deadline, stage="union", quick=quick)
    _tick(progress, "arrangement", 1)
    VO, FO, J = np.asarray(VO, np.float64), np.asarray(FO, np.int64), np.asarray(J, np.int64)
    # CGAL's rounded slivers, as after the arrangement; the union's faces are closed, and stay so
    FO, mult, J, cleanup = clean_merged(VO, FO, np.ones(len(FO), np.int64), J)
    FO, J = (np.repeat(FO, mult, axis=0), np.repeat(J, mult)) if int(mult.max(initial=1)) > 1 else (FO, J)
    # where the union touches itself along an edge (shells that touch, a fill against a sheet), as the
    # labelled path does with its kept faces
    sheets = {"nonmanifold_edges": 0, "split_vertices": 0}
    if nonmanifold_edge_count(FO):
        V2, F2, split = split_sheets(VO, FO)
        if unpaired_edge_count(F2) < unpaired_edge_count(FO):  # only where it mends, as after filling
            VO, FO, sheets = V2, F2, split
    return union_result(V, F, VO, FO, np.where(J < len(F), J, -1),
                        {"via": "igl.copyleft.cgal.mesh_boolean union", "faces_out": len(FO)},
                        "libigl cell winding numbers", time.perf_counter() - t, cleanup=cleanup, sheets=sheets)


def union_result(V, F, VO, FO, birth, arrangement: dict, labels: str, seconds: float, *, cleanup=None,
                 sheets=None) -> ExactResult:
    """The :class:`ExactResult` of a union (VO, FO) of the closed input (V, F): no fill.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    VO : (p, 3) float64
    FO : (q, 3) int64
    birth : (q,) int64
        The input face each output face is part of; -1 for none.
    arrangement : dict
        ``report["arrangement"]``.
    labels : str
        How the cells were chosen, for ``report["labels"]["via"]``.
    seconds : float
        ``report["timings"]["union"]``.
    cleanup, sheets : dict, optional
        What the degenerate-face cleanup and the sheet split did to the union's output.
    """
    kept_input = np.zeros(len(F), bool)
    kept_input[birth[birth >= 0]] = True
    in_area = float(_areas(V, F).sum())
    kept_area = float(_areas(VO, FO).sum()) if len(FO) else 0.0
    report = {
        "arrangement": arrangement,
        "cleanup": {"input": None, "arrangement": cleanup},
        "labels": {"via": labels},
        "sheets": sheets if sheets is not None else {"nonmanifold_edges": None, "split_vertices": None},
        "kept": {"faces": len(FO), "area": kept_area,
                 "share_of_input_area": kept_area / in_area if in_area > 0 else 0.0,
                 "input_faces_kept": int(kept_input.sum()), "mixed_patches": 0},
        "added": {"fill": None, "loops": 0, "faces": 0, "interior_vertices": 0, "area": 0.0,
                  "largest": None, "min_angle_deg": None},
        "timings": {"union": seconds},
    }
    return ExactResult(V=VO, F=FO, report=report, kept_input=kept_input, birth=birth,
                       fill_interior=np.zeros(0, np.int64))


def second_pass(res: ExactResult, V_in, F_in, reason: str, *, progress=None, deadline=None) -> ExactResult:
    """Arrange the kept faces and their fills again, and keep the solid they enclose.

    Fills that cross kept faces or each other (a fill through a part that pokes out of its hole,
    two fills that meet), and mixed patches kept whole (a fill surface cuts through them), leave
    (V, F) closed but self-intersecting. Its winding number is then an integer, and w >= 1 is the
    solid: libigl's exact boolean union (:func:`exact_union`) splits every face along the crossing
    curves and keeps the cells' boundary, so each output face is still part of a kept input face or
    of a fill. Its fills are no longer on the w = 1/2 sheet where the boolean cut them. Where the
    rounding of the union's new vertices leaves crossing slivers, the union runs again on its own
    output, up to :data:`SECOND_PASS_ROUNDS` unions in all (``report["second_pass"]["rounds"]``).
    The result's ``disjoint`` is the last round's crossing test, when it found no pair, for the
    certificate to reuse.

    Parameters
    ----------
    res : ExactResult
        From :func:`exact_surface`; ``res.F`` must be closed (no singular edge).
    V_in : (n, 3) float64
    F_in : (m_in, 3) int64
        The input ``exact_surface`` ran on, for ``kept_input`` and the share of its area kept.
    reason : str
        Why the pass runs, for the report.

    Returns
    -------
    ExactResult
        With ``report["second_pass"]``; ``kept`` and ``added`` recounted on the new faces.
    """
    t = time.perf_counter()
    u = exact_union(res.V, res.F, progress=progress, deadline=deadline)
    if len(u.F) == 0:  # fills that cancel the kept faces they lie on (a sheet and its own loop's disk)
        raise ExactError("second pass", "the union of the kept faces and their fills is empty")
    src = np.where(u.birth >= 0, u.birth, len(res.F))  # faces of res.F, or new
    rounds = 1
    # CGAL's new vertices are rounded to float64, which can make slivers of the union cross (a few
    # pairs, all near its crossing curves); the union of the rounded union arranges them again,
    # and the crossings left shrink with each round
    crossing = len(crossing_pairs(u.V, u.F))
    while crossing and rounds < SECOND_PASS_ROUNDS:
        u = exact_union(u.V, u.F, progress=progress, deadline=deadline)
        src = np.r_[src, len(res.F)][np.where(u.birth >= 0, u.birth, len(src))]
        rounds += 1
        crossing = len(crossing_pairs(u.V, u.F))
    birth = np.r_[res.birth, -1][src]
    kept = birth >= 0
    kept_input = np.zeros(len(F_in), bool)
    kept_input[birth[kept]] = True
    # the fills' interior vertices that survive keep their coordinates exactly
    old = res.V[res.fill_interior]
    key_old = {tuple(x) for x in old.tolist()}
    fill_interior = np.asarray([i for i, x in enumerate(u.V.tolist()) if tuple(x) in key_old], np.int64)
    area = _areas(u.V, u.F) if len(u.F) else np.zeros(0)
    report = dict(res.report)
    k = dict(report["kept"])
    in_area = float(_areas(V_in, F_in).sum())
    k.update(faces=int(kept.sum()), area=float(area[kept].sum()),
             share_of_input_area=float(area[kept].sum()) / in_area if in_area > 0 else 0.0,
             input_faces_kept=int(kept_input.sum()))
    a = dict(report["added"])
    a.update(faces=int((~kept).sum()), area=float(area[~kept].sum()), interior_vertices=len(fill_interior))
    report.update(kept=k, added=a, second_pass={"reason": reason, "faces_in": len(res.F), "faces_out": len(u.F),
                                                "rounds": rounds,
                                                "seconds": time.perf_counter() - t})
    report["timings"] = dict(res.report.get("timings", {}), second_pass=time.perf_counter() - t)
    # the kept faces first, as ExactResult promises
    order = np.argsort(~kept, kind="stable")
    # the test above covered every pair of the faces as returned: the certificate reuses it
    proof = None if crossing else Disjoint(corners=u.V[u.F[order]])
    return ExactResult(V=u.V, F=u.F[order], report=report, kept_input=kept_input, birth=birth[order],
                       fill_interior=fill_interior, disjoint=proof, thin_sheets=res.thin_sheets)
