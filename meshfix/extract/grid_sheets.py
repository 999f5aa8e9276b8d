"""Thin sheets for the grid methods: found face by face, left out of the field, thickened after extraction.

The grid extracts w = 1/2 of the oriented input, which does not see a flat sheet and closes a
cambered one across its camber (DESIGN.md §5b). The sheet faces
(:func:`~meshfix.extract.exact.thin_sheets.find_sheet_faces`) are taken out of the faces the grid
sees; with ``sheets="thicken"`` their shells (:mod:`meshfix.extract.thicken`) are unioned with the
extracted surface by manifold3d, and the certificate then runs on the union.
"""

from __future__ import annotations

import time

import numpy as np

from meshfix.defaults import DEFAULT_SHEETS
from meshfix.errors import MeshError
from meshfix.extract.exact.thin_sheets import double_sided_faces, find_sheet_faces
from meshfix.extract.thicken import resolve_thickness, union_with_sheets


def split_sheets_for_grid(V, F_raw, Fo):
    """The oriented faces the grid should see, and the sheet faces left out of them.

    Returns
    -------
    solid : (m1, 3) int64
    sheet : (m2, 3) int64
    note : dict
        ``report["thin_sheets"]`` so far: ``found``, ``action`` (None), ``seconds``.
    """
    t = time.perf_counter()
    found = find_sheet_faces(V, Fo)
    report = dict(found.report)
    report["double_sided_faces"] = double_sided_faces(V, F_raw, Fo[found.outside])
    note = {"found": report, "action": None, "seconds": time.perf_counter() - t}
    return Fo[~found.outside], Fo[found.outside], note


def add_sheets(VO, FO, V, sheet, note: dict, *, diagonal: float, sheets: str = DEFAULT_SHEETS, thickness=None):
    """Union the shells of ``sheet`` (faces on V) with the extracted surface (VO, FO), or drop them.

    ``diagonal`` is the input's bounding-box diagonal, which a percentage ``thickness`` refers to.

    The union is certified here: where it fails (manifold3d's union of a resampled surface and many
    shells can leave slivers), the extracted surface is returned alone, certified by the caller, and
    ``note["action"]`` is ``"dropped"`` with the reason; the grid methods have no other method to
    fall back to. An uncertified union is never returned, not even when the grid extracted nothing
    (an input that is all sheets): the caller then extracts again with the sheets in the field
    (:func:`meshfix.extract.grid_repair.repair_grid`).

    Returns
    -------
    VO : (p, 3) float64
    FO : (q, 3) int64
    note : dict
        ``note`` with ``action`` and, when thickened, ``thickness`` and the union's record.
    certificate : dict or None
        The union's certificate, when thickened.
    """
    from meshfix.extract.certify import certify

    if len(sheet) == 0:
        return VO, FO, note, None
    if sheets == "drop":
        return VO, FO, dict(note, action="dropped"), None
    T = resolve_thickness(thickness, diagonal)
    try:
        u = union_with_sheets(VO, FO, np.arange(len(FO)), V, sheet, T)
    except MeshError as exc:
        return VO, FO, dict(note, action="dropped", reason=str(exc)), None
    cert = certify(u.V, u.F)
    if not cert["ok"]:
        why = f"the union with the shells did not certify ({', '.join(cert['failed'])})"
        return VO, FO, dict(note, action="dropped", reason=why), None
    return u.V, u.F, dict(note, action="thickened", thickness=T, shell=u.report), cert
