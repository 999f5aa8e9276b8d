"""``meshfix.repair``: check the options, then dispatch to a repair method.

Each method lives beside its extraction and returns a :class:`~meshfix.result.Repair` whose
report follows one schema (:data:`meshfix.result.REPORT_KEYS`):

* ``exact`` and the exact half of ``auto``: :func:`meshfix.extract.exact.repair.repair_exact`
  (the input's own triangles plus hole fills, DESIGN.md §7);
* ``harnack``, ``mc`` and ``auto``'s fallback: :func:`meshfix.extract.grid_repair.repair_grid`
  (the level set w = 1/2 on a grid, DESIGN.md §4–§5).

This module holds only the rules of the options (:func:`check_options`) and the choice between
the methods.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from meshfix._validate import mesh_arrays
from meshfix.decimate import decimate
from meshfix.defaults import DEFAULT_METHOD, DEFAULT_RESOLUTION, DEFAULT_SHEETS, METHODS  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError, OptionError
from meshfix.extract.grid import check_extent, check_resolution
from meshfix.extract.grid_repair import COMPONENT_SAMPLES, ON_SURFACE_CELLS, repair_grid
from meshfix.result import Repair, fate_records, make_report
from meshfix.selection import Selection, check_selection
from meshfix.topology import used_vertices
from meshfix.winding.orient import orient_input

__all__ = ["COMPONENT_SAMPLES", "DEFAULT_METHOD", "DEFAULT_RESOLUTION", "METHODS", "ON_SURFACE_CELLS",
           "Repair", "check_options", "decimate", "fate_records", "orient_input", "repair"]

GRID_METHODS = ("harnack", "mc")
"""The methods that extract a closed level set on a grid: they fill every hole."""


def check_options(*, resolution, method, target_faces, fill=None, max_hole_edges=None,
                  max_hole_diameter=None, max_hole_area=None, fill_holes=None, keep="all", sheets=None,
                  thickness=None) -> Selection:
    """Raise :class:`~meshfix.errors.OptionError` unless :func:`repair` accepts these options.

    The one place of these rules, for every method (``fill`` is refused when unknown even where
    the method that runs does not use it): :func:`repair` calls it, and so do the command line
    and ``meshfix.batch.run_batch`` before any file runs. Hole ids that the input does not have are
    refused by :func:`repair` once it has found the input's holes, before any other work.

    Returns
    -------
    meshfix.selection.Selection
        The validated hole and component options.
    """
    from meshfix.defaults import FILLS

    if method not in METHODS:
        raise OptionError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    check_resolution(resolution)
    if target_faces is not None and not _whole_number_at_least(target_faces, 4):
        raise OptionError("target_faces", f"must be an integer >= 4, got {target_faces!r}")
    if fill is not None and fill not in FILLS:
        raise OptionError("fill", f"must be one of {', '.join(FILLS)}, got {fill!r}")
    check_sheet_options(sheets, thickness)
    sel = check_selection(max_hole_edges=max_hole_edges, max_hole_diameter=max_hole_diameter,
                          max_hole_area=max_hole_area, fill_holes=fill_holes, keep=keep)
    if sel.limits_holes and method in GRID_METHODS:
        raise OptionError("method", f"{method} extracts a closed level set and cannot leave a hole open; hole "
                                    "limits need --method exact (or auto, which then means exact)")
    if sel.limits_holes and target_faces is not None:
        raise OptionError("target_faces", "cannot be combined with hole limits: decimation moves the corners of "
                                          "the holes left open, which stay as in the input")
    return sel


def check_sheet_options(sheets, thickness) -> None:
    """Raise :class:`~meshfix.errors.OptionError` unless ``sheets`` is None or one of
    :data:`meshfix.defaults.SHEETS` and ``thickness`` is None, a positive number or a percentage."""
    from meshfix.defaults import SHEETS
    from meshfix.extract.thicken import check_thickness

    if sheets is not None and sheets not in SHEETS:
        raise OptionError("sheets", f"must be one of {', '.join(SHEETS)}, got {sheets!r}")
    check_thickness(thickness)
    if thickness is not None and sheets == "drop":
        raise OptionError("thickness", "applies to --sheets thicken only; --sheets drop adds no shell")


def _whole_number_at_least(x, lo: int) -> bool:
    """``x`` is a finite whole number >= ``lo`` (NaN, inf and 2.5 are not; nor is a string)."""
    try:
        return bool(np.isfinite(x)) and float(x) == int(x) and x >= lo
    except (TypeError, ValueError, OverflowError):
        return False

    def __iter__(self):
        """``V, F = repair(...)``: the repaired arrays, as trimesh and libigl pass meshes."""
        return iter((self.V, self.F))

def repair(mesh_or_V, F=None, *, resolution: int = DEFAULT_RESOLUTION, method: str = DEFAULT_METHOD,
           target_faces: int | None = None, fill: str | None = None, max_hole_edges: int | None = None,
           max_hole_diameter=None, max_hole_area=None, fill_holes=None, keep="all", sheets: str = DEFAULT_SHEETS,
           thickness=None, progress=None) -> Repair:
    """Repair a mesh into a watertight manifold lying on the input surface where it exists.

    Parameters
    ----------
    mesh_or_V : Mesh, trimesh.Trimesh, (V, F) or (n, 3) float64
        The mesh, as :func:`meshfix.diagnose` takes it: a :class:`meshfix.Mesh`, a
        ``trimesh.Trimesh``, a ``(V, F)`` pair, or the vertex array ``V`` with ``F``.
        Any triangle soup: holes, flipped or duplicated faces, overlaps, inner shells.
    F : (m, 3) int64, optional
        Faces, when ``mesh_or_V`` is the vertex array.
    resolution : int
        Grid cells along the longest side of the bounding box.
    method : {"auto", "exact", "harnack", "mc"}
        ``"exact"``: keep the input's own triangles where they bound w > 1/2, exactly
        arranged, and fill the holes (:mod:`meshfix.extract.exact`; no grid).
        ``"auto"``: exact where it certifies, otherwise harnack, with the reason in
        ``report["fallback"]``.
        ``"harnack"``: sparse certified extraction with exact crossings (O(N²)).
        ``"mc"``: dense libigl winding numbers + marching cubes (O(N³), the baseline).
    target_faces : int, optional
        Decimate the result to about this many faces, keeping its topology, and certify again.
    fill : {"sheet", "fair"}, optional
        Hole fills of the exact method (default
        :data:`meshfix.extract.exact.surface.DEFAULT_FILL`); the grid methods do not fill
        holes with patches, but an unknown value is refused by every method.
    max_hole_edges : int, optional
        Leave open the holes with more boundary edges (issue 22; :mod:`meshfix.selection`).
    max_hole_diameter, max_hole_area : float or str, optional
        Leave open the holes wider or with a larger fill area than this: a number, or a string
        like ``"10%"`` of the bounding-box diagonal or of the surface area.
    fill_holes : iterable of int or str, optional
        Fill only these holes (ids of :func:`meshfix.selection.find_holes`, as ``meshfix info --holes``
        lists them); the others stay open.
    keep : str or tuple
        ``"all"`` (default), ``"largest"``, ``("min-faces", N)`` or ``("min-diameter", D)``: the input
        components to repair; the others are listed in ``report["selection"]["components_dropped"]``.
        Hole limits need the exact method (``auto`` then means exact, without the harnack fallback),
        and a result with holes left open carries the open certificate
        (:func:`meshfix.extract.certify_open.certify_open`).
    sheets : {"thicken", "drop"}
        Thin sheets (an open wing, a leaf, a panel stored twice facing both ways: w < 1/2 on both
        sides, so w = 1/2 does not see them; DESIGN.md §5b): ``"thicken"`` (default) makes each a
        closed shell of thickness ``thickness`` that lies within ``thickness / 2`` of it by
        construction, unioned with the solid; ``"drop"`` leaves them out. ``report["thin_sheets"]``
        says what was found and what became of it.
    thickness : float or str, optional
        The shells' thickness: absolute, or a string like ``"0.2%"`` of the bounding-box diagonal
        (the default, :data:`meshfix.defaults.DEFAULT_THICKNESS`).
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Repair
        Its report has every key of :data:`meshfix.result.REPORT_KEYS` (``None`` where a part
        does not apply to the method); ``certified`` is true only when every check of the
        certificate ran and passed. ``face_source`` ((m,) int64) gives, for each output face, the
        row of ``F`` it is part of (-1 for hole fills, and for every face of the grid methods),
        and ``corner_bary`` ((m, 3, 3) float64) the barycentric coordinates of its corners in that
        face, exactly 0/1 at the input's own corners (:mod:`meshfix.face_source`), to carry UVs,
        normals or colours over.

    References
    ----------
    Jacobson, Kavan, Sorkine-Hornung, "Robust inside-outside segmentation using
    generalized winding numbers", SIGGRAPH 2013. Gillespie, Yang, Botsch, Crane,
    "Ray tracing harmonic functions", SIGGRAPH 2024.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.with_holes(*synthetic.icosphere(3))
    >>> r = repair(V, F, resolution=32, method="mc")
    >>> r.certified
    True
    >>> V2, F2 = r                        # a Repair unpacks as its arrays
    """
    sel = check_options(resolution=resolution, method=method, target_faces=target_faces, fill=fill,
                        max_hole_edges=max_hole_edges, max_hole_diameter=max_hole_diameter,
                        max_hole_area=max_hole_area, fill_holes=fill_holes, keep=keep, sheets=sheets,
                        thickness=thickness)
    sheet_options = {"sheets": sheets, "thickness": thickness}
    V, F = mesh_arrays(mesh_or_V, F)
    check_extent(V[used_vertices(F, len(V))] if len(F) else V)
    if sel.active:
        return _repair_selected(V, F, sel, resolution=resolution, method=method, target_faces=target_faces,
                                fill=fill, progress=progress, **sheet_options)
    if method in ("exact", "auto"):
        return _repair_exact_or_fallback(V, F, resolution=resolution, method=method,
                                         target_faces=target_faces, fill=fill, progress=progress, **sheet_options)
    return repair_grid(V, F, resolution=resolution, method=method, target_faces=target_faces,
                       progress=progress, **sheet_options)


def _repair_selected(V, F, sel, *, resolution, method, target_faces, fill, progress, **sheet_options) -> Repair:
    """Issue 22: drop components by ``sel.keep``, choose the holes left open, then repair; with hole
    limits only by the exact method (the grid methods fill every hole)."""
    from meshfix.selection import apply_plan, plan_selection, settled_report

    oriented = orient_input(V, F, progress=progress)
    plan = plan_selection(V, oriented[0].F, sel)
    oriented = apply_plan(oriented, plan)
    if method in ("exact", "auto"):
        r = _repair_exact_or_fallback(V, F, resolution=resolution, method=method, target_faces=target_faces,
                                      fill=fill, progress=progress, oriented=oriented,
                                      leave_open=[(i, V[loop]) for i, loop in plan.open_loops()],
                                      exact_only=sel.limits_holes, **sheet_options)
    else:
        r = repair_grid(V, F, resolution=resolution, method=method, target_faces=target_faces,
                        progress=progress, oriented=oriented, **sheet_options)
    r.report["selection"] = settled_report(plan, r.report["output"].get("holes_left_open", []))
    return r


def _repair_exact_or_fallback(V, F, *, resolution, method, target_faces, fill, progress, oriented=None,
                              leave_open=None, exact_only=False, sheets=DEFAULT_SHEETS, thickness=None) -> Repair:
    """``exact`` (an error when it cannot produce a mesh), or ``auto`` (harnack when exact does not certify).

    ``oriented`` is :func:`orient_input`'s result when the caller has it; ``leave_open`` the input holes
    to leave open (:func:`meshfix.extract.exact.repair.repair_exact`); ``exact_only`` makes ``auto``
    mean exact (hole limits: harnack cannot leave a hole open).

    ``auto`` gives the exact attempt the grid's estimated time
    (:func:`meshfix.extract.exact.budget.grid_seconds`) and goes to the grid when it runs over, or
    when the crossing test's estimate says its arrangement would; ``exact`` has no time limit. Either
    way the native calls run where Ctrl-C ends them (:func:`meshfix.extract.exact.budget.run_native`).
    """
    from meshfix.extract.exact.budget import GRID_MIN_SECONDS, Deadline, compile_seconds, grid_seconds
    from meshfix.extract.exact.surface import DEFAULT_FILL
    from meshfix.extract.exact.repair import repair_exact

    fill = DEFAULT_FILL if fill is None else fill
    t = time.perf_counter()
    if oriented is None:
        oriented = orient_input(V, F, progress=progress)  # once, for exact and for the fallback
    bounded = method == "auto" and not exact_only  # with no fallback, exact runs to its end
    budget = max(GRID_MIN_SECONDS, grid_seconds(V, oriented[0].F, resolution)) if bounded else None
    compiled = compile_seconds()  # kernels compiled during the attempt do not count against its budget
    r, reason = repair_exact(V, F, fill=fill, target_faces=target_faces, progress=progress, oriented=oriented,
                             leave_open=leave_open, deadline=Deadline.after(budget), sheets=sheets,
                             thickness=thickness)
    if r is not None:
        r = replace(r, report=make_report(**r.report))
    if method == "exact" or exact_only:
        if r is None:
            why = "" if method == "exact" else (" (hole limits need the exact method: the grid methods "
                                                "cannot leave a hole open)")
            raise MeshError(f"the exact method cannot repair this mesh: {reason}{why}")
        if method == "auto":
            r.report.update(method="auto", chosen="exact", fallback=None)
        return r
    if r is not None and r.certified:
        r.report["method"] = "auto"
        r.report["chosen"] = "exact"
        r.report["fallback"] = None
        return r
    local_tried = None
    if r is not None:  # only the regions that fail go to the grid (issue 16 §4)
        from meshfix.extract.local_fallback import repair_local

        local, local_tried = repair_local(V, oriented[0].F, r, reason, resolution=resolution,
                                          target_faces=target_faces, progress=progress, seconds=budget,
                                          F_input=F)
        if local is not None:
            return local
    spent = time.perf_counter() - t - oriented[2]  # the exact attempt; the orientation is the grid's too
    try:
        g = repair_grid(V, F, resolution=resolution, method="harnack", target_faces=target_faces,
                        progress=progress, oriented=oriented, sheets=sheets, thickness=thickness)
    except MeshError as exc:  # say why exact was not enough, not only why the fallback cannot run
        raise MeshError(f"the exact method cannot repair this mesh ({reason}), and the grid method it "
                        f"falls back to cannot either: {exc}") from None
    report = dict(g.report, method="auto", chosen="harnack",
                  fallback={"from": "exact", "to": "harnack", "reason": reason, "exact_seconds": spent,
                            "exact_budget_seconds": budget,
                            "exact_compile_seconds": compile_seconds() - compiled, "local_attempts": local_tried})
    report["timings"] = dict(g.report["timings"], exact_attempt=spent,
                             total=g.report["timings"]["total"] + spent)
    return replace(g, report=report)
