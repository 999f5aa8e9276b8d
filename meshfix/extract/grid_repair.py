"""``meshfix.repair(..., method="harnack" | "mc")``: a grid extraction of w = 1/2, certified.

The grid methods (DESIGN.md §4–§5, issue 4):

1. orient the faces consistently and outward (:func:`meshfix.winding.orient.orient_input`);
2. extract the level set w = 1/2 of the generalized winding number on a grid of
   ``resolution`` cells along the longest side, either densely with libigl
   marching cubes (``method="mc"``, the baseline) or sparsely with exact
   crossings (``method="harnack"``, :func:`meshfix.extract.sparse.extract_sparse`);
3. certify the result (:func:`meshfix.extract.certify.certify`);
4. optionally decimate in certified stages (:func:`meshfix.decimate.decimate_certified`).

Overlaps and inner parts become their union w > 1/2, a cavity (a shell nested against its
parent's orientation) stays (DESIGN.md §5); every input component is accounted for in
``report["components"]``. When an open input's level set bulges past the padded box, the
padding grows (``report["extraction"]["grid_grown"]``).
"""

from __future__ import annotations

import time

import numpy as np

from meshfix.decimate import decimate_step
from meshfix.errors import MeshError
from meshfix.extract.certify import certify
from meshfix.defaults import DEFAULT_SHEETS
from meshfix.extract.grid import MAX_PAD_CELLS, PAD_CELLS, LevelSetEscapes, make_grid
from meshfix.extract.grid_sheets import add_sheets, split_sheets_for_grid
from meshfix.face_source import source_report, untraced
from meshfix.progress import tick
from meshfix.result import Repair, fate_records, make_report
from meshfix.topology import compact, face_components, used_vertices
from meshfix.winding import winding_number
from meshfix.winding.orient import orient_input

ON_SURFACE_CELLS = 2.0
"""An input face lies on the output when an output vertex is within this many cells of it."""

NOT_CARRIED = ("the grid methods extract a new surface (the level set w = 1/2): no output face lies on an "
               "input face, so no attribute (UV, normal, colour, material) is carried")
"""``report["output"]["face_source"]["reason"]`` of the grid methods."""

COMPONENT_SAMPLES = 64
"""Face centroids sampled per input component to say what became of it."""


def repair_grid(V, F, *, resolution, method, target_faces=None, progress=None, oriented=None,
                sheets: str = DEFAULT_SHEETS, thickness=None) -> Repair:
    """A grid method (``harnack`` or ``mc``) on a validated mesh, certified.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    resolution : int
    method : {"harnack", "mc"}
    target_faces : int, optional
    progress : callable, optional
    oriented : tuple, optional
        :func:`~meshfix.winding.orient.orient_input`'s result when the caller has it already
        (auto's fallback); its time is then counted in ``timings["total"]`` here too.
    sheets : {"thicken", "drop"}
    thickness : float or str, optional
        Thin sheets are left out of the field and thickened after extraction, or dropped
        (:mod:`meshfix.extract.grid_sheets`).

    Returns
    -------
    Repair
    """
    timings: dict[str, float] = {}
    t_all = time.perf_counter()

    o, report_input, timings["orient"] = orient_input(V, F, progress=progress) if oriented is None else oriented
    Fo, n_loops = o.F, report_input["holes"]
    used = used_vertices(Fo, len(V))
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    solid, sheet, sheet_note = split_sheets_for_grid(V, F, Fo)
    if len(solid) == 0 and sheets != "thicken":
        sheet = sheet[:0]  # nothing but sheets, dropped: the grid sees them as before (w > 1/2 is empty)
    else:
        Fo = solid
    t = time.perf_counter()
    if len(Fo) == 0:  # nothing but sheets: their shells are the output
        grid = make_grid(V[used], resolution, pad=PAD_CELLS)
        VO, FO, stats = np.zeros((0, 3)), np.zeros((0, 3), np.int64), {"sheets_only": True, "grid_grown": []}
    else:
        grid, VO, FO, stats = _extract_fitting(V, Fo, V[used], resolution, method, progress)
    timings["extract"] = time.perf_counter() - t
    for k, v in stats.pop("timings", {}).items():
        timings[f"extract.{k}"] = v

    VO, FO = compact(VO, FO)
    t = time.perf_counter()
    VO, FO, sheet_note, cert = add_sheets(VO, FO, V, sheet, sheet_note, diagonal=diag, sheets=sheets,
                                          thickness=thickness)
    timings["thin_sheets"] = sheet_note["seconds"] + time.perf_counter() - t
    if sheets == "thicken" and len(FO) == 0 and len(sheet) and sheet_note["action"] == "dropped":
        # all sheets, and their shells did not certify: the grid sees them as faces, as with
        # sheets="drop", rather than returning an uncertified union or nothing
        t = time.perf_counter()
        Fo = o.F
        grid, VO, FO, stats = _extract_fitting(V, Fo, V[used], resolution, method, progress)
        VO, FO = compact(VO, FO)
        sheet_note = dict(sheet_note, reason=f"{sheet_note['reason']}; the grid extracted the input with "
                          "its sheets")
        timings["extract"] += time.perf_counter() - t
        for k, v in stats.pop("timings", {}).items():
            timings[f"extract.{k}"] = timings.get(f"extract.{k}", 0.0) + v
    t = time.perf_counter()
    # before any decimation: its vertices are no longer a cell apart
    components = grid_component_fates(V, Fo, VO, FO, grid.h)
    timings["components"] = time.perf_counter() - t
    t = time.perf_counter()
    tick(progress, "certify", 0)
    cert = cert or certify(VO, FO)
    tick(progress, "certify", 1)
    timings["certify"] = time.perf_counter() - t
    VO, FO, cert, decimated = decimate_step(VO, FO, cert, target_faces, timings, progress)

    timings["total"] = time.perf_counter() - t_all + (0.0 if oriented is None else timings["orient"])

    shells = cert["checks"]["components"].get("shells", 0)
    face_source, corner_bary = untraced(len(FO))
    report = make_report(
        method=method,
        input=report_input,
        orientation=o.report,
        grid={"resolution": grid.resolution, "h": grid.h, "shape": grid.shape.tolist(),
              "origin": grid.origin.tolist()},
        extraction=stats,
        output={"faces": len(FO), "vertices": len(VO), "shells": int(shells),
                "holes_filled": int(n_loops) if cert["ok"] else 0, "decimation": decimated,
                "face_source": source_report(V, F, VO, FO, face_source, corner_bary, reason=NOT_CARRIED)},
        components=components,
        thin_sheets=sheet_note,
        certificate=cert,
        timings=timings,
    )
    return Repair(V=VO, F=FO, report=report, face_source=face_source, corner_bary=corner_bary)


def _extract_fitting(V, Fo, corners, resolution, method, progress):
    """:func:`_extract` on a grid around ``corners`` (the used vertices), its padding grown until
    the level set fits: an open input's level set can bulge beyond the box.

    Returns
    -------
    grid, VO, FO, stats
        ``stats["grid_grown"]`` lists the paddings that were too small.
    """
    pad, grown = PAD_CELLS, []
    while True:
        grid = make_grid(corners, resolution, pad=pad)
        try:
            VO, FO, stats = _extract(V, Fo, grid, method, progress)
            stats["grid_grown"] = grown
            return grid, VO, FO, stats
        except LevelSetEscapes as exc:
            grown.append({"pad": pad, "escaped_corners": exc.corners})
            if pad >= MAX_PAD_CELLS:
                raise MeshError(f"the {method} method cannot close this mesh: {exc}") from None
            pad = min(4 * pad, MAX_PAD_CELLS)


def _extract(V, Fo, grid, method, progress):
    """The level set w = 1/2 on ``grid``, by marching cubes or the sparse extraction."""
    if method == "mc":
        from meshfix.extract.mc import marching_cubes_dense

        return marching_cubes_dense(V, Fo, grid, progress=progress)
    from meshfix.extract.budget import check_sparse_budget
    from meshfix.extract.sparse import extract_sparse

    check_sparse_budget(V, Fo, grid)
    return extract_sparse(V, Fo, grid, progress=progress)


def grid_component_fates(V, Fo, VO, FO, h: float) -> list[dict]:
    """For each connected component of the oriented input: does it lie on the output, inside it, or neither.

    A grid output shares no face with the input, so "on the output" is measured: a sampled
    centroid is on it when an output vertex lies within :data:`ON_SURFACE_CELLS` cells. The exact
    method keeps input faces themselves and counts them instead
    (``meshfix.extract.exact.repair._component_fates``): two measures, each exact for what its
    method knows, which is why there are two.

    Parameters
    ----------
    V : (n, 3) float64
    Fo : (m, 3) int64
        The oriented input.
    VO : (p, 3) float64
    FO : (q, 3) int64
        The output, before any decimation (its vertices at most a cell apart).
    h : float
        The grid's cell size.

    Returns
    -------
    list of dict
        :func:`meshfix.result.fate_records`.
    """
    count, label = face_components(Fo, len(V))
    if count == 0:
        return []
    order = np.argsort(label, kind="stable")
    starts = np.searchsorted(label[order], np.arange(count + 1))
    picks, owner = [], []
    for c in range(count):
        faces = order[starts[c] : starts[c + 1]]
        k = min(COMPONENT_SAMPLES, len(faces))
        sel = faces[np.linspace(0, len(faces) - 1, k).round().astype(np.int64)]
        picks.append(sel)
        owner.append(np.full(len(sel), c))
    picks, owner = np.concatenate(picks), np.concatenate(owner)
    X = V[Fo[picks]].mean(axis=1)  # (s, 3) sampled centroids
    inside = np.zeros(len(X), bool)
    if len(FO):
        from scipy.spatial import cKDTree

        # output vertices are at most a cell apart, so the nearest one stands for the surface
        # a sliding-midpoint tree builds twice as fast as the median one, same exact distances
        d, _ = cKDTree(VO, leafsize=64, balanced_tree=False, compact_nodes=False).query(X)
        on = d <= ON_SURFACE_CELLS * h
        off = np.flatnonzero(~on)
        if len(off):
            inside[off] = winding_number(VO, FO, X[off], method="fast") > 0.5
    else:
        on = np.zeros(len(X), bool)
    n = np.bincount(owner, minlength=count)
    f_on = np.bincount(owner, weights=on, minlength=count) / n
    f_in = np.bincount(owner, weights=inside & ~on, minlength=count) / n
    return fate_records(np.diff(starts), f_on, f_in)
