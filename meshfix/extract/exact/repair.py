"""The exact method, ``meshfix.repair(..., method="exact")``: the exact surface, certified, with the
grid method's report.

:func:`repair_exact` runs :func:`~meshfix.extract.exact.surface.exact_surface`
on the oriented input, optionally decimates, certifies, and builds the same
report as the grid method (input, orientation, output, components and their
fates, certificate, timings) plus what was kept of the input and what was
added. It never raises for a mesh the exact surface cannot be built for: it returns the
reason instead, which ``method="auto"`` records when it falls back. A closed input
whose crossings include coplanar overlaps goes through libigl's exact boolean union
first (:func:`~meshfix.extract.exact.surface.exact_union`), and the labelled path
when the union refuses it; a closed input whose labelled patches fail goes through the union too.
"""

from __future__ import annotations

import time

import numpy as np

from meshfix.decimate import decimate_step
from meshfix.extract.certify import certify
from meshfix.extract.certify_open import certify_open
from meshfix.extract.exact.budget import (
    QUICK_SECONDS,
    QUICK_UNION_FACES,
    Deadline,
    ExactTimeout,
    arrangement_seconds,
    run_native,
)
from meshfix.extract.exact.surface import (
    DEFAULT_FILL,
    DEFAULT_SHEETS,
    ExactError,
    exact_surface,
    exact_union,
    second_pass,
)
from meshfix.extract.exact.sheet_union import apply_sheets, sheet_reference
from meshfix.face_source import contained_sources, corner_barycentrics, in_source_order, source_report
from meshfix.progress import tick as _tick
from meshfix.result import Repair, fate_records
from meshfix.topology import face_components
from meshfix.winding import singular_edges, winding_number
from meshfix.winding.gwn import reuse_trees
from meshfix.winding.orient import orient_input


def repair_exact(V, F, *, fill: str = DEFAULT_FILL, target_faces: int | None = None, progress=None,
                 oriented=None, leave_open=None, deadline=None, sheets: str = DEFAULT_SHEETS, thickness=None):
    """Exact repair of a validated mesh, certified.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    fill : {"sheet", "fair"}
    target_faces : int, optional
    progress : callable, optional
    oriented : tuple, optional
        :func:`meshfix.winding.orient.orient_input`'s result, when the caller has it.
    leave_open : list of (int, (k, 3) float64), optional
        Input holes to leave open, by id and corner positions (issue 22); when any is left open the
        result gets the open certificate (:func:`meshfix.extract.certify_open.certify_open`).
    deadline : meshfix.extract.exact.budget.Deadline, optional
        The attempt's budget (``auto``: the grid's estimated time): native calls run where it, or
        Ctrl-C, ends them, and a step whose estimated cost exceeds the time left does not start.
    sheets : {"thicken", "drop"}
    thickness : float or str, optional
        Thin sheets (issue 20, :mod:`~meshfix.extract.exact.sheet_union`): thickened into shells of
        this thickness and unioned with the solid, or dropped.

    Returns
    -------
    repair : meshfix.result.Repair or None
        None when the pipeline could not produce a mesh.
    reason : str or None
        Why not, or which certificate checks failed; None when certified.
    """

    with reuse_trees():  # the same faces' fast winding number tree, built once (labels, sheets, agreement)
        return _repair_exact(V, F, fill, target_faces, progress, oriented, leave_open, deadline, sheets, thickness)


def _repair_exact(V, F, fill, target_faces, progress, oriented, leave_open, deadline, sheets, thickness):
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    o, report_input, timings["orient"] = orient_input(V, F, progress=progress) if oriented is None else oriented
    Fo, closed = o.F, report_input["boundary_edges"] == 0
    t = time.perf_counter()
    union_note = {"applied": False, "reason": "the input has boundary edges"}
    deadline = deadline or Deadline()
    try:
        res, pairs, cert = (_union_first(V, Fo, timings, progress, union_note, deadline) if closed
                            else (None, None, None))
        if res is not None:
            first = None
        else:
            res, first, cert = _labelled(V, Fo, closed, fill, timings, progress, t, pairs, deadline, leave_open,
                                         sheets)
    except ExactTimeout as exc:
        return None, str(exc)
    if res is None:
        return None, first
    t = time.perf_counter()
    bare = res  # the result without the shells
    try:
        res, sheet_ref, sheet_note = apply_sheets(res, V, F, Fo, sheets=sheets, thickness=thickness,
                                                  deadline=deadline)
        if sheet_ref is not None:
            cert = None  # certified again, against the input with its sheets thickened or taken out
    except ExactTimeout as exc:
        # the shells' union would run over the budget: the solid without them, where it certifies, as
        # where their union does not certify (below), rather than the grid's remesh of everything
        if res.report.get("left_open") or not len(res.F):
            return None, str(exc)
        res, sheet_ref, sheet_note = apply_sheets(res, V, F, Fo, sheets="drop")
        cert = _certify_compact(res, sheet_ref)
        if not cert["ok"]:
            return None, str(exc)
        sheet_note = dict(sheet_note, reason=f"not thickened: {exc}")
    timings["thin_sheets"] = time.perf_counter() - t
    if sheet_note["action"] == "thickened" and not res.report.get("left_open"):
        # where the union with the shells does not certify (manifold3d's union of many shells with the
        # solid can leave slivers and crossings) and the result without them does, the sheets are
        # dropped, as the grid methods do (report["thin_sheets"] says why)
        t = time.perf_counter()
        cert = _certify_compact(res, sheet_ref)
        if not cert["ok"] and len(bare.F):
            drop_ref = sheet_reference(V, Fo, np.zeros((0, 3)), np.zeros((0, 3), np.int64), sheet=bare.thin_sheets)
            bare_cert = _certify_compact(bare, drop_ref)
            if bare_cert["ok"]:
                sheet_note = dict(sheet_note, action="dropped", reason="the union with the shells did not "
                                  f"certify ({', '.join(cert['failed'])})")
                res, sheet_ref, cert = bare, drop_ref, bare_cert
        timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - t
    if first is not None:  # the closed-input path ran
        res.report["kept"]["first_attempt"] = first
    for k, v in res.report.pop("timings").items():
        timings[f"exact.{k}"] = v
    VO, FO = res.V, res.F
    fill_vertices = res.fill_interior
    VO, FO, fill_vertices = _compact_tracked(VO, FO, fill_vertices)
    n_kept = res.report["kept"]["faces"]
    t = time.perf_counter()
    components = _component_fates(V, Fo, res.kept_input, VO, FO)
    timings["components"] = time.perf_counter() - t
    t = time.perf_counter()
    _tick(progress, "certify", 0)
    # the kept faces come first in FO (their order survives compaction)
    left_open = res.report.get("left_open")
    if left_open:  # holes left open on purpose (hole limits refuse decimation)
        held = dict(leave_open)
        cert = certify_open(VO, FO, [(i, held[i]) for i in left_open], disjoint=res.disjoint)
        timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - t
    elif cert is None:
        # the inside is compared with the input's w > 1/2 (decimation, after this, certifies again)
        cert = certify(VO, FO, disjoint=res.disjoint, reference=(*(sheet_ref or (V, Fo)), n_kept))
        timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - t
    _tick(progress, "certify", 1)
    source = np.where(res.birth >= 0, o.source[np.maximum(res.birth, 0)], -1)  # into the input F
    F_before = FO
    VO, FO, cert, decimated = decimate_step(VO, FO, cert, target_faces, timings, progress)
    t = time.perf_counter()
    if FO is not F_before:  # decimated: a face keeps its source where it still lies in it
        source = contained_sources(V, F, VO, FO, source[source >= 0])
    bary = corner_barycentrics(V, F, VO, FO, source)
    FO, source, bary = in_source_order(FO, source, bary)  # a repair that changes nothing keeps F as it was
    traced = source_report(V, F, VO, FO, source, bary)
    timings["face_source"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_all
    shells = cert["checks"]["components"].get("shells", 0)
    added = res.report["added"]
    report = {
        "method": "exact",
        "input": report_input,
        "orientation": o.report,
        "grid": None,
        "extraction": {**{k: res.report[k] for k in ("arrangement", "labels", "sheets")}, "shells_union": union_note},
        "cleanup": res.report.get("cleanup"),
        "second_pass": res.report.get("second_pass"),
        "kept": res.report["kept"],
        "added": added,
        "output": {"faces": len(FO), "vertices": len(VO), "shells": int(shells),
                   "holes_filled": int(added["loops"]) if cert["ok"] else 0, "decimation": decimated,
                   "kept_faces": int(n_kept) if decimated is None else None,
                   "fill_faces": int(added["faces"]) if decimated is None else None,
                   "face_source": traced},
        "components": components,
        "thin_sheets": sheet_note,
        "certificate": cert,
        "timings": timings,
    }
    if left_open is not None:
        report["output"]["holes_left_open"] = left_open
    r = Repair(V=VO, F=FO, report=report, face_source=source, corner_bary=bary)
    reason = None if cert["ok"] else "certificate failed: " + ", ".join(cert["failed"])
    return r, reason


def _union_first(V, Fo, timings, progress, shells, deadline):
    """A closed input: manifold3d's union of its shells (:func:`_shells_first`), or, with coplanar
    crossings, libigl's exact union, when it succeeds and certifies.

    For a closed input both paths give the union of its own triangles split along the crossing
    curves (the same faces on self_intersectA, where the labelled path is 15% faster). The union
    is the one that copes with coplanar overlaps triangulated differently, where the labelled
    path would run first only to fail (thingi10k_1004825), so a closed input whose crossing
    pairs include a possibly coplanar one takes it first.

    Returns
    -------
    res : ExactResult or None
    P : (k, 2) int64
        The input's crossing pairs, which the labelled path's arrangement then reuses.
    cert : dict or None
        The certificate of ``res``, when already computed.

    ``shells`` (a dict) is updated with whether manifold3d's union applied, and why not.
    """
    from meshfix.extract.crossing_filter import coplanar_pairs
    from meshfix.extract.intersections import crossing_pairs

    res, cert = _shells_first(V, Fo, timings, progress, shells, deadline)
    if res is not None:
        return res, None, cert
    t = time.perf_counter()
    P = crossing_pairs(V, Fo)
    timings["exact.crossing_test"] = time.perf_counter() - t
    if len(P) == 0 or not coplanar_pairs(V, Fo, P).any():
        return None, P, None  # the labels keep the input and drop what is inside, or split it along the curves
    deadline.check_estimate("union", arrangement_seconds(len(P)),
                            f"libigl's exact union of {len(P)} crossing pairs")
    t = time.perf_counter()
    try:
        res = exact_union(V, Fo, progress=progress, deadline=deadline,
                          quick=arrangement_seconds(len(P)) < QUICK_SECONDS)
    except RuntimeError:  # "Mesh boolean failed"
        timings["exact.union_refused"] = time.perf_counter() - t
        return None, P, None
    res.report["timings"]["union"] = time.perf_counter() - t
    tc = time.perf_counter()
    cert = _certify_compact(res, (V, Fo))
    if not cert["ok"]:
        timings["exact.union_uncertified"] = time.perf_counter() - t
        return None, P, None
    timings["certify"] = time.perf_counter() - tc
    res.report["arrangement"]["crossing_pairs"] = len(P)
    return res, P, cert  # repair_exact writes the result as certified here (compacted, the same input)


def _shells_first(V, Fo, timings, progress, shells, deadline):
    """Closed shells that cross only one another: manifold3d's union (:mod:`~meshfix.extract.exact.union`),
    when it applies and certifies (crossings included).

    Returns
    -------
    res : ExactResult or None
    cert : dict or None
        Its certificate.
    """
    from meshfix.extract.exact.union import shells_union

    t = time.perf_counter()
    _tick(progress, "union", 0)  # the worker's own ticks do not reach this process
    # quick for few faces (:data:`QUICK_UNION_FACES`), or one shell (the union returns at once);
    # otherwise not by its faces: manifold3d's union costs by the crossings, found only inside it
    quick = len(Fo) <= QUICK_UNION_FACES or face_components(Fo, len(V))[0] < 2
    res, why = run_native(shells_union, V, Fo, deadline=deadline, stage="shells union", quick=quick)
    _tick(progress, "union", 1)
    if res is None:
        shells["reason"] = why
        timings["exact.shells_union"] = time.perf_counter() - t
        return None, None
    tc = time.perf_counter()
    cert = _certify_compact(res, (V, Fo))
    if not cert["ok"]:
        shells["reason"] = "manifold3d's union did not certify: " + ", ".join(cert["failed"])
        timings["exact.shells_union"] = time.perf_counter() - t
        return None, None
    timings["certify"] = time.perf_counter() - tc
    shells.update(applied=True, reason=None)
    return res, cert


def _labelled(V, Fo, closed, fill, timings, progress, t, pairs, deadline, leave_open=None, sheets=DEFAULT_SHEETS):
    """The labelled path (with the union after it for a closed input it cannot do); ``pairs`` are
    the input's crossing pairs when :func:`_union_first` computed them.

    Returns
    -------
    res : ExactResult or None
    first : str or None
        Why the labelled result was not used (closed inputs), or, when ``res`` is None, why exact
        cannot repair this mesh.
    cert : dict or None
        The certificate of ``res``, when already computed.
    """
    try:
        res = exact_surface(V, Fo, fill=fill, progress=progress, crossings=pairs, leave_open=leave_open,
                           deadline=deadline, sheets=sheets)
    except ExactError as exc:
        if not closed:
            return None, str(exc), None
        timings["exact.first_attempt"] = time.perf_counter() - t
        return exact_union(V, Fo, progress=progress, deadline=deadline), str(exc), None
    if res.report.get("left_open") or len(res.F) == 0:
        return res, None, None  # open on purpose: repair_exact certifies it open; or sheets alone
    tc = time.perf_counter()
    # the labelled solid leaves the thin sheets out (they are thickened or dropped after it): it is
    # compared with the input's w with their faces taken out, as the dropped result is
    reference = _without_sheets(V, Fo, res.thin_sheets)
    cert = _certify_compact(res, reference)
    timings["certify"] = time.perf_counter() - tc
    if not cert["ok"] and closed:
        timings["exact.first_attempt"] = time.perf_counter() - t
        return exact_union(V, Fo, progress=progress, deadline=deadline), "labelled patches did not certify", None
    applies, marked, crossing_fills = _second_pass_applies(res, cert) if not cert["ok"] else (False, 0, 0)
    if applies:
        # kept faces and fills close up, but provisional ones cross: arrange them again
        why = (f"crossing faces, each pair with a provisional face ({int(res.provisional.sum())} provisional, "
               f"{marked} fills crossing kept faces")
        why += f", {crossing_fills} crossing only other fills)" if crossing_fills else ")"
        try:
            again = second_pass(res, V, Fo, why, progress=progress, deadline=deadline)
        except ExactError:
            return res, None, cert  # nothing the pass could mend: the certificate says what failed
        if not marked and not crossing_fills:
            return again, None, None
        # fills taken for provisional because they cross kept faces or one another: the pass is kept
        # where it certifies
        tc = time.perf_counter()
        cert2 = _certify_compact(again, reference)
        timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - tc
        if cert2["ok"]:
            return again, None, cert2
    return res, None, cert


def _without_sheets(V, Fo, thin):
    """The oriented input (V, Fo) with the thin sheets ``thin`` taken out of its w
    (:func:`~meshfix.extract.exact.sheet_union.sheet_reference` with no shell); (V, Fo) when there are none."""
    if thin is None or not len(thin.F):
        return V, Fo
    return sheet_reference(V, Fo, np.zeros((0, 3)), np.zeros((0, 3), np.int64), sheet=thin)


def _second_pass_applies(res, cert) -> tuple[bool, int, int]:
    """Whether :func:`~meshfix.extract.exact.surface.second_pass` can mend what ``cert`` failed, how
    many fill faces it had to count as provisional beyond ``res.provisional`` because they cross kept
    faces, and how many because they cross only other fills (with either, its result is used only
    where it certifies).

    Only crossings (and unclean contacts at coincident vertices with them) are mended, on a closed
    mesh, and only where every crossing pair has a fill or a provisional face (a fill off the sheet
    or a mixed patch kept whole, :func:`_off_sheet`). Two kept faces that cross are not mended.
    Fills that cross only each other are not both on the w = 1/2 sheet (a level set does not cross
    itself): a planar fill, or a band-shaped hole filled as two disks. Arranged, the first gives the
    solid and certifies; the second does not (the union's inside misses the band, which the
    certificate's winding agreement finds), so the pass is kept only where it certifies.
    """
    from meshfix.extract.intersections import crossing_pairs

    # an unclean contact at coincident vertices is faces meeting where they should cross: the same mend
    failed = set(cert["failed"])
    if "no_crossings" not in failed or not failed <= {"no_crossings", "coincident_vertices"}:
        return False, 0, 0
    if res.provisional is None:
        return False, 0, 0
    if len(singular_edges(res.F)[0]):
        return False, 0, 0
    P = crossing_pairs(res.V, res.F)
    if not len(P):
        return False, 0, 0
    if res.provisional[P].any(axis=1).all():
        return True, 0, 0
    off = _off_sheet(res, P)
    marked = int((off & ~res.provisional).sum())
    rest = P[~off[P].any(axis=1)]
    if not len(rest):
        return True, marked, 0
    nk = int(res.report["kept"]["faces"])
    if (rest < nk).any():  # two kept faces cross
        return False, marked, 0
    return True, marked, len(np.unique(rest))


def _off_sheet(res, P) -> np.ndarray:
    """(m,) bool: ``res.provisional``, plus every fill that crosses a kept face or, in turn, a fill
    already counted (pairs ``P``).

    A fill is on the w = 1/2 sheet, which does not cross the kept faces (they bound the solid); one
    that crosses a kept face is off the sheet there, as a provisional fill is, and so is one that
    crosses such a fill. Fills on the sheet that cross only each other stay as they were.
    """
    from meshfix.topology import face_components

    off = res.provisional.copy()
    nk = int(res.report["kept"]["faces"])
    if nk >= len(res.F) or not len(P):
        return off
    is_fill = np.arange(len(res.F)) >= nk
    _, label = face_components(res.F[nk:], len(res.V))
    off[:nk] |= True  # kept faces start the spread; only fills are added to what is returned
    while True:
        hit = P[off[P].any(axis=1)]
        fills = np.unique(label[hit[is_fill[hit] & ~off[hit]] - nk])
        if not len(fills):
            break
        off[nk:] |= np.isin(label, fills)
    off[:nk] = res.provisional[:nk]
    return off


def _certify_compact(res, reference) -> dict:
    """The certificate of ``res`` as :func:`repair_exact` writes it (compacted: the same geometry),
    its inside compared with w > 1/2 of ``reference`` = (V, F), the oriented input."""
    VO, FO, _ = _compact_tracked(res.V, res.F, res.fill_interior)
    return certify(VO, FO, disjoint=res.disjoint, reference=(*reference, res.report["kept"]["faces"]))


def _compact_tracked(V, F, tracked):
    """Drop unreferenced vertices; also renumber the vertex indices ``tracked``."""
    used = np.bincount(F.ravel(), minlength=len(V)) > 0
    new = np.cumsum(used) - 1
    return V[used], new[F], new[tracked[used[tracked]]]


def _component_fates(V, Fo, kept_input, VO, FO) -> list[dict]:
    """For each component of the oriented input: kept on the output, inside it, or lost."""
    count, label = face_components(Fo, len(V))
    if count == 0:
        return []
    n = np.bincount(label, minlength=count)
    kept = np.bincount(label, weights=kept_input, minlength=count) / n
    inside = np.zeros(count)
    rest = np.flatnonzero(~kept_input)
    if len(rest) and len(FO):
        # a few dropped faces per component are enough to say where they went
        order = rest[np.argsort(label[rest], kind="stable")]
        lab = label[order]
        first = np.searchsorted(lab, np.arange(count))
        rank = np.arange(len(order)) - first[lab]
        pick = order[rank < 64]
        X = V[Fo[pick]].mean(axis=1)
        w = winding_number(VO, FO, X, method="fast")
        inside = np.bincount(label[pick], weights=w > 0.5, minlength=count) / np.maximum(
            np.bincount(label[pick], minlength=count), 1) * (1 - kept)
    return fate_records(n, kept, inside)
