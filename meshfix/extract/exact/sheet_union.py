"""An exact result with its thin sheets thickened and unioned in, or dropped (``--sheets``).

:func:`~meshfix.extract.exact.surface.exact_surface` leaves the thin sheets outside the solid out of
its faces (:mod:`~meshfix.extract.exact.thin_sheets`); :func:`apply_sheets` then unions the shell of
each (:mod:`meshfix.extract.thicken`) with the solid, keeps the faces' order the certificate relies
on (kept input faces, fills, then the shells), and says in the report what was found and what became
of it. The certificate compares the result's inside with w > 1/2 of the input with its sheets
replaced by their shells (:func:`sheet_reference`): the input's own w does not see a flat sheet, and
under a folded one it is above 1/2 where no solid is meant; the shell is what was added.
"""

from __future__ import annotations

import numpy as np

from meshfix.defaults import DEFAULT_SHEETS
from meshfix.errors import MeshError
from meshfix.extract.exact.budget import QUICK_SHEET_FACES, Deadline, ExactTimeout, run_native
from meshfix.extract.exact.thin_sheets import double_sided_faces
from meshfix.extract.offset_shell import attached_edges, offset_shell
from meshfix.extract.thicken import resolve_thickness, union_with_sheets
from meshfix.geometry import face_areas as _areas


SHELL_SECONDS_PER_FACE = 0.02
"""Estimated seconds of the shell's union (:func:`~meshfix.extract.thicken.union_with_sheets`) per
sheet face left to the convex pieces, measured on a loaded 2-core machine (load 10–19) with every
face in pieces: nonmanifold_hole_tiny 755 faces in 12–27 s, bathtub's 1,834 sheet faces and its
solid in 67 s, many_small_holes_tiny 3,524 in 92 s."""

DIRECT_SECONDS_PER_FACE = 1e-4
"""Estimated seconds of the union per sheet face in the direct shell
(:mod:`~meshfix.extract.offset_shell`: two offset triangles and its walls, one closed mesh);
measured (load 7–10): face_scan_open's 51,712 faces in 1.0 s, rangemap_lato000's 86,766 (and 16
pieces) in 3.7 s. Building and testing the direct shell comes first, not estimated (4.4 s and 5.0 s
there)."""


def apply_sheets(res, V, F_raw, Fo, *, sheets: str = DEFAULT_SHEETS, thickness=None, deadline=None):
    """Thicken (or drop) the thin sheets of an exact result.

    Parameters
    ----------
    res : meshfix.extract.exact.surface.ExactResult
    V : (n, 3) float64
    F_raw : (m_raw, 3) int64
        The input as given (its reversed twins say which sheets were double-sided).
    Fo : (m, 3) int64
        The oriented input the result was made from.
    sheets : {"thicken", "drop"}
    thickness : float or str, optional
        Absolute, or a percentage of the input's bounding-box diagonal (default
        :data:`meshfix.defaults.DEFAULT_THICKNESS`).
    deadline : meshfix.extract.exact.budget.Deadline, optional
        The exact attempt's budget: the union does not start when its estimate
        (:func:`union_seconds`, once the direct shell is known) exceeds the time left, and runs
        where the deadline or Ctrl-C ends it.

    Raises
    ------
    meshfix.extract.exact.budget.ExactTimeout
        When the union would run, or runs, over the deadline.

    Returns
    -------
    res : ExactResult
        Unchanged unless sheets were thickened.
    reference : tuple or None
        ``(V_ref, F_ref)`` to compare the result's inside with (the input with its sheets replaced by
        the shells, or taken out when dropped or when thickening them failed), or None for the input
        alone (no sheet).
    report : dict
        ``report["thin_sheets"]``: ``found`` (patches, faces, area, double-sided faces, sheets inside
        the solid), ``action`` ("thickened", "dropped" or None) and, when thickened, the shell's
        ``thickness`` and union record.
    """
    thin = res.thin_sheets
    if thin is None:
        return res, None, {"found": None, "action": None, "reason": "the closed-input union does not look for sheets"}
    found = dict(thin.report)
    births = thin.birth[thin.birth >= 0]
    found["double_sided_faces"] = int(found.get("double_sided_faces", 0)) + double_sided_faces(V, F_raw, Fo[births])
    note = {"found": found, "action": None}
    if not len(thin.F):
        return res, None, note
    # the result has no sheet unless thickened: it is {w > 1/2} of the input with their faces taken out
    without = sheet_reference(V, Fo, np.zeros((0, 3)), np.zeros((0, 3), np.int64), sheet=thin)
    if sheets == "drop":
        note["action"] = "dropped"
        return res, without, note
    used = np.unique(Fo)
    T = resolve_thickness(thickness, float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0))))
    n_kept = int(res.report["kept"]["faces"])
    deadline = deadline or Deadline()
    quick = len(thin.F) <= QUICK_SHEET_FACES
    try:  # the direct shell first (seconds: 5 s on face_scan_open's 51,712 faces), to estimate the union
        plan = run_native(offset_shell, thin.V, thin.F, T, attached=attached_edges(thin.V, thin.F, res.V, res.F),
                          deadline=deadline, stage="thin sheets", quick=quick)
    except ExactTimeout:
        raise
    except MeshError as exc:
        note.update(action="failed", reason=str(exc))
        return res, without, note
    n_pieces = int(plan.fallback.sum())
    deadline.check_estimate("thin sheets", union_seconds(len(thin.F), n_pieces),
                            f"the shell union of {len(thin.F)} sheet faces ({n_pieces} of them in convex pieces)")
    try:
        u = run_native(union_with_sheets, res.V, res.F, np.arange(len(res.F)), thin.V, thin.F, T, plan=plan,
                       keep_planes=True, deadline=deadline, stage="thin sheets", quick=quick)
    except ExactTimeout:
        raise
    except MeshError as exc:
        note.update(action="failed", reason=str(exc))
        return res, without, note
    src = u.birth  # (q,) face of res.F each output face is part of, or -1 (the shell)
    kind = np.where(src < 0, 2, np.where(src < n_kept, 0, 1))  # kept, fill, shell
    order = np.argsort(kind, kind="stable")
    FO, src, kind = u.F[order], src[order], kind[order]
    birth = np.where(src >= 0, np.r_[res.birth, -1][np.where(src >= 0, src, len(res.birth))], -1)
    kept_input = np.zeros(len(res.kept_input), bool)
    kept_input[birth[(kind == 0) & (birth >= 0)]] = True
    area = _areas(u.V, FO) if len(FO) else np.zeros(0)
    report = dict(res.report)
    k = dict(report["kept"])
    k.update(faces=int((kind == 0).sum()), area=float(area[kind == 0].sum()),
             input_faces_kept=int(kept_input.sum()))
    in_area = float(_areas(V, Fo).sum())
    k["share_of_input_area"] = k["area"] / in_area if in_area > 0 else 0.0
    report["kept"] = k
    # the fills' interior vertices that survive the union keep their coordinates exactly
    old = {tuple(x) for x in res.V[res.fill_interior].tolist()}
    fill_interior = np.asarray([i for i, x in enumerate(u.V.tolist()) if tuple(x) in old], np.int64)
    note.update(action="thickened", thickness=T, shell={k2: v for k2, v in u.report.items() if k2 != "thickness"},
                shell_area=float(area[kind == 2].sum()))
    from dataclasses import replace

    out = replace(res, V=u.V, F=FO, report=report, kept_input=kept_input, birth=birth,
                  fill_interior=fill_interior, disjoint=None, provisional=None)
    return out, sheet_reference(V, Fo, *u.shell, sheet=thin), note


def union_seconds(faces: int, pieces: int) -> float:
    """Estimated seconds of the shell's union for ``faces`` sheet faces, ``pieces`` of them left to the
    convex pieces (:data:`SHELL_SECONDS_PER_FACE`, :data:`DIRECT_SECONDS_PER_FACE`)."""
    return SHELL_SECONDS_PER_FACE * pieces + DIRECT_SECONDS_PER_FACE * (faces - pieces)


def sheet_reference(V, Fo, VT, FT, *, sheet=None):
    """The input with its thin sheets replaced by their closed shell (VT, FT), as one mesh whose
    w > 1/2 the thickened result should be.

    w of the shell is 1 inside it and 0 outside. The sheet's own faces are taken out of the input's w
    (added reversed, as many times as the input has them): a sheet is not a face of the solid, and a
    folded or cupped one has w above 1/2 under its folds (a scan with overhangs), where the result,
    rightly, has no solid. A flat sheet's w stays within ±1/2 and changes nothing off its shell.

    Parameters
    ----------
    V : (n, 3) float64
    Fo : (m, 3) int64
        The oriented input.
    VT : (p, 3) float64
    FT : (q, 3) int64
        The shell, closed.
    sheet : meshfix.extract.exact.thin_sheets.SheetFaces, optional
        The sheets the shell was made of (their faces are parts of faces of Fo); None leaves the
        input's w whole.

    Returns
    -------
    V_ref : (n', 3) float64
    F_ref : (m', 3) int64
    """
    parts_V, parts_F, n = [V, VT], [Fo, FT + len(V)], len(V) + len(VT)
    if sheet is not None and len(sheet.F):
        mult = np.ones(len(sheet.F), np.int64) if sheet.mult is None else np.asarray(sheet.mult, np.int64)
        Fs = np.repeat(sheet.F[:, ::-1], np.maximum(mult, 0), axis=0)  # (k, 3) reversed: minus their w
        parts_V.append(sheet.V)
        parts_F.append(Fs + n)
    return np.concatenate(parts_V), np.concatenate(parts_F)
