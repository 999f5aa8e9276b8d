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

from meshfix._validate import as_mesh
from meshfix.decimate import decimate
from meshfix.errors import MeshError, OptionError
from meshfix.extract.grid import check_extent, check_resolution
from meshfix.extract.grid_repair import COMPONENT_SAMPLES, ON_SURFACE_CELLS, repair_grid
from meshfix.result import Repair, fate_records, make_report
from meshfix.topology import used_vertices
from meshfix.winding.orient import orient_input

__all__ = ["COMPONENT_SAMPLES", "DEFAULT_METHOD", "DEFAULT_RESOLUTION", "METHODS", "ON_SURFACE_CELLS",
           "Repair", "check_options", "decimate", "fate_records", "orient_input", "repair"]

METHODS = ("auto", "exact", "harnack", "mc")
"""``auto``: exact where it certifies, else harnack; ``exact``: the input's own triangles plus
hole fills (DESIGN.md §7); ``harnack``: sparse certified grid extraction; ``mc``: dense marching cubes."""

DEFAULT_METHOD = "auto"
DEFAULT_RESOLUTION = 256

def check_options(*, resolution, method, target_faces, fill=None) -> None:
    """Raise :class:`~meshfix.errors.OptionError` unless :func:`repair` accepts these options.

    The one place of these rules, for every method (``fill`` is refused when unknown even where
    the method that runs does not use it): :func:`repair` calls it, and so do the command line
    and ``meshfix.batch.run_batch`` before any file runs.
    """
    from meshfix.extract.exact.pipeline import FILLS

    if method not in METHODS:
        raise OptionError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    check_resolution(resolution)
    if target_faces is not None and (int(target_faces) != target_faces or target_faces < 4):
        raise OptionError("target_faces", f"must be an integer >= 4, got {target_faces!r}")
    if fill is not None and fill not in FILLS:
        raise OptionError("fill", f"must be one of {', '.join(FILLS)}, got {fill!r}")


def repair(V, F, *, resolution: int = DEFAULT_RESOLUTION, method: str = DEFAULT_METHOD,
           target_faces: int | None = None, fill: str | None = None, progress=None) -> Repair:
    """Repair (V, F) into a watertight manifold lying on the input surface where it exists.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Any triangle soup: holes, flipped or duplicated faces, overlaps, inner shells.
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
        :data:`meshfix.extract.exact.pipeline.DEFAULT_FILL`); the grid methods do not fill
        holes with patches, but an unknown value is refused by every method.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Repair
        Its report has every key of :data:`meshfix.result.REPORT_KEYS` (``None`` where a part
        does not apply to the method); ``certified`` is true only when every check of the
        certificate ran and passed.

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
    """
    check_options(resolution=resolution, method=method, target_faces=target_faces, fill=fill)
    V, F = as_mesh(V, F)
    check_extent(V[used_vertices(F, len(V))] if len(F) else V)
    if method in ("exact", "auto"):
        return _repair_exact_or_fallback(V, F, resolution=resolution, method=method,
                                         target_faces=target_faces, fill=fill, progress=progress)
    return repair_grid(V, F, resolution=resolution, method=method, target_faces=target_faces,
                       progress=progress)


def _repair_exact_or_fallback(V, F, *, resolution, method, target_faces, fill, progress) -> Repair:
    """``exact`` (an error when it cannot produce a mesh), or ``auto`` (harnack when exact does not certify)."""
    from meshfix.extract.exact.pipeline import DEFAULT_FILL
    from meshfix.extract.exact.repair import repair_exact

    fill = DEFAULT_FILL if fill is None else fill
    t = time.perf_counter()
    oriented = orient_input(V, F, progress=progress)  # once, for exact and for the fallback
    r, reason = repair_exact(V, F, fill=fill, target_faces=target_faces, progress=progress, oriented=oriented)
    if r is not None:
        r = Repair(V=r.V, F=r.F, report=make_report(**r.report))
    if method == "exact":
        if r is None:
            raise MeshError(f"the exact method cannot repair this mesh: {reason}")
        return r
    if r is not None and r.certified:
        r.report["method"] = "auto"
        r.report["chosen"] = "exact"
        r.report["fallback"] = None
        return r
    spent = time.perf_counter() - t - oriented[2]  # the exact attempt; the orientation is the grid's too
    g = repair_grid(V, F, resolution=resolution, method="harnack", target_faces=target_faces, progress=progress,
                    oriented=oriented)
    report = dict(g.report, method="auto", chosen="harnack",
                  fallback={"from": "exact", "to": "harnack", "reason": reason, "exact_seconds": spent})
    report["timings"] = dict(g.report["timings"], exact_attempt=spent,
                             total=g.report["timings"]["total"] + spent)
    return Repair(V=g.V, F=g.F, report=report)
