"""Repair a broken triangle mesh into a certified watertight, manifold, outward solid.

The pipeline (DESIGN.md §4–§5, issue 4):

1. orient the faces consistently and outward (:func:`meshfix.winding.orient.orient`);
2. extract the level set w = 1/2 of the generalized winding number on a grid of
   ``resolution`` cells along the longest side, either densely with libigl
   marching cubes (``method="mc"``, the baseline) or sparsely with exact
   crossings (``method="harnack"``, :func:`meshfix.extract.sparse.extract_sparse`);
3. optionally decimate (pymeshlab quadric collapse, topology preserved);
4. certify the result (:func:`meshfix.extract.certify.certify`).

Nested shells and overlaps become their union w > 1/2; every input component
is accounted for in ``report["components"]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from meshfix._validate import as_mesh
from meshfix.errors import MeshError, OptionError
from meshfix.extract.certify import certify, face_components
from meshfix.extract.grid import check_extent, check_resolution, make_grid
from meshfix.winding import edge_components, singular_edges, winding_number
from meshfix.winding.orient import orient

METHODS = ("auto", "exact", "harnack", "mc")
"""``auto``: exact where it certifies, else harnack; ``exact``: the input's own triangles plus
hole fills (DESIGN.md §7); ``harnack``: sparse certified grid extraction; ``mc``: dense marching cubes."""

DEFAULT_METHOD = "auto"
DEFAULT_RESOLUTION = 256

ON_SURFACE_CELLS = 2.0
"""An input face lies on the output when an output vertex is within this many cells of it."""

COMPONENT_SAMPLES = 64
"""Face centroids sampled per input component to say what became of it."""


def check_options(*, resolution, method, target_faces) -> None:
    """Raise :class:`~meshfix.errors.OptionError` unless :func:`repair` accepts these options.

    The one place of these rules: :func:`repair` calls it, and so does
    ``meshfix.batch.run_batch`` before any file runs.
    """
    if method not in METHODS:
        raise OptionError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    check_resolution(resolution)
    if target_faces is not None and (int(target_faces) != target_faces or target_faces < 4):
        raise OptionError("target_faces", f"must be an integer >= 4, got {target_faces!r}")


@dataclass(frozen=True)
class Repair:
    """A repaired mesh and the record of how it was made.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Closed, oriented outward.
    report : dict
        JSON-serializable: ``input``, ``orientation``, ``grid``, ``extraction``,
        ``output``, ``components``, ``certificate``, ``timings``, ``method``.
    """

    V: np.ndarray
    F: np.ndarray
    report: dict

    @property
    def certified(self) -> bool:
        """True when every check of the certificate passed."""
        return bool(self.report["certificate"]["ok"])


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
        :data:`meshfix.extract.exact.pipeline.DEFAULT_FILL`); the grid methods ignore it.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    Repair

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
    check_options(resolution=resolution, method=method, target_faces=target_faces)
    V, F = as_mesh(V, F)
    check_extent(V[_used_vertices(F, len(V))] if len(F) else V)
    if method in ("exact", "auto"):
        return _repair_exact_or_fallback(V, F, resolution=resolution, method=method,
                                         target_faces=target_faces, fill=fill, progress=progress)
    return _repair_grid(V, F, resolution=resolution, method=method, target_faces=target_faces,
                        progress=progress)


def _repair_grid(V, F, *, resolution, method, target_faces, progress, oriented=None) -> Repair:
    """The grid methods (``harnack``, ``mc``) on a validated mesh; ``oriented`` is
    :func:`orient_input`'s result when the caller has it already (auto's fallback)."""
    timings: dict[str, float] = {}
    t_all = time.perf_counter()

    o, report_input, timings["orient"] = orient_input(V, F, progress=progress) if oriented is None else oriented
    Fo, n_loops = o.F, report_input["holes"]
    used = _used_vertices(Fo, len(V))
    grid = make_grid(V[used], resolution)

    t = time.perf_counter()
    if method == "mc":
        from meshfix.extract.mc import marching_cubes_dense

        VO, FO, stats = marching_cubes_dense(V, Fo, grid, progress=progress)
    else:
        from meshfix.extract.budget import check_sparse_budget
        from meshfix.extract.sparse import extract_sparse

        check_sparse_budget(V, Fo, grid)
        VO, FO, stats = extract_sparse(V, Fo, grid, progress=progress)
    timings["extract"] = time.perf_counter() - t
    for k, v in stats.pop("timings", {}).items():
        timings[f"extract.{k}"] = v

    VO, FO = _compact(VO, FO)
    t = time.perf_counter()
    # before any decimation: its vertices are no longer a cell apart
    components = _component_fates(V, Fo, VO, FO, grid.h)
    timings["components"] = time.perf_counter() - t
    decimated = None
    if target_faces is not None and len(FO) > target_faces:
        t = time.perf_counter()
        _tick(progress, "decimate", 0)
        before = len(FO)
        VO, FO = decimate(VO, FO, int(target_faces))
        decimated = {"target_faces": int(target_faces), "faces_before": int(before),
                     "faces_after": len(FO)}
        _tick(progress, "decimate", 1)
        timings["decimate"] = time.perf_counter() - t

    t = time.perf_counter()
    _tick(progress, "certify", 0)
    cert = certify(VO, FO)
    _tick(progress, "certify", 1)
    timings["certify"] = time.perf_counter() - t

    timings["total"] = time.perf_counter() - t_all + (0.0 if oriented is None else timings["orient"])

    shells = cert["checks"]["components"].get("shells", 0)
    report = {
        "method": method,
        "input": report_input,
        "orientation": o.report,
        "grid": {"resolution": grid.resolution, "h": grid.h, "shape": grid.shape.tolist(),
                 "origin": grid.origin.tolist()},
        "extraction": stats,
        "output": {"faces": len(FO), "vertices": len(VO), "shells": int(shells),
                   "holes_filled": int(n_loops) if cert["ok"] else 0, "decimation": decimated},
        "components": components,
        "certificate": cert,
        "timings": timings,
    }
    return Repair(V=VO, F=FO, report=report)


def _used_vertices(F, n):
    """``np.unique(F)`` by a count, not a sort (which took 2.4 s at 4.4M faces)."""
    return np.flatnonzero(np.bincount(F.ravel(), minlength=n))


def orient_input(V, F, *, progress=None):
    """The first step of every method: orient (V, F) and describe the input.

    Returns
    -------
    o : meshfix.winding.orient.Orientation
        ``o.F`` is the oriented faces.
    report_input : dict
        ``faces``, ``vertices``, ``boundary_edges``, ``holes`` (boundary loops after orienting).
    seconds : float
        Time spent orienting.
    """
    t = time.perf_counter()
    _tick(progress, "orient", 0)
    o = orient(V, F)
    _tick(progress, "orient", 1)
    seconds = time.perf_counter() - t
    if len(o.F) == 0:
        raise MeshError(f"nothing to repair: all {len(F)} faces are degenerate (a repeated corner)")
    E, _ = singular_edges(o.F)
    n_loops, _ = edge_components(E)
    report_input = {"faces": len(F), "vertices": len(V), "boundary_edges": len(E), "holes": int(n_loops)}
    return o, report_input, seconds


def _repair_exact_or_fallback(V, F, *, resolution, method, target_faces, fill, progress) -> Repair:
    """``exact`` (an error when it cannot produce a mesh), or ``auto`` (harnack when exact does not certify).

    ``auto`` gives the exact attempt the grid's estimated time
    (:func:`meshfix.extract.exact.budget.grid_seconds`) and goes to the grid when it runs over, or
    when the crossing test's estimate says its arrangement would; ``exact`` has no time limit. Either
    way the native calls run where Ctrl-C ends them (:func:`meshfix.extract.exact.budget.run_native`).
    """
    from meshfix.extract.exact.budget import GRID_MIN_SECONDS, Deadline, grid_seconds
    from meshfix.extract.exact.pipeline import DEFAULT_FILL, FILLS
    from meshfix.extract.exact.repair import repair_exact

    fill = DEFAULT_FILL if fill is None else fill
    if fill not in FILLS:
        raise OptionError("fill", f"must be one of {', '.join(FILLS)}, got {fill!r}")
    t = time.perf_counter()
    oriented = orient_input(V, F, progress=progress)  # once, for exact and for the fallback
    budget = None if method == "exact" else max(GRID_MIN_SECONDS, grid_seconds(V, oriented[0].F, resolution))
    r, reason = repair_exact(V, F, fill=fill, target_faces=target_faces, progress=progress, oriented=oriented,
                             deadline=Deadline.after(budget))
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
    g = _repair_grid(V, F, resolution=resolution, method="harnack", target_faces=target_faces, progress=progress,
                     oriented=oriented)
    report = dict(g.report, method="auto", chosen="harnack",
                  fallback={"from": "exact", "to": "harnack", "reason": reason, "exact_seconds": spent,
                            "exact_budget_seconds": budget})
    report["timings"] = dict(g.report["timings"], exact_attempt=spent,
                             total=g.report["timings"]["total"] + spent)
    return Repair(V=g.V, F=g.F, report=report)


def decimate(V, F, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about ``target_faces`` faces, preserving topology (pymeshlab)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target_faces), preservetopology=True,
                                                preservenormal=True, optimalplacement=True,
                                                autoclean=True)
    m = ms.current_mesh()
    return _compact(np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64))


def _compact(V, F):
    """Drop unreferenced vertices, keeping the order of the rest."""
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) == 0:
        return np.zeros((0, 3)), F
    V = np.ascontiguousarray(V, np.float64)
    # a count and a prefix sum, not a sort: the new index of a used vertex is its rank among them
    used = np.bincount(F.ravel(), minlength=len(V)) > 0  # (n,) bool
    if used.all():
        return V, np.ascontiguousarray(F)
    new = np.cumsum(used) - 1
    return V[used], new[F]


def _component_fates(V, Fo, VO, FO, h: float) -> list[dict]:
    """For each connected component of the oriented input: does it lie on the output, inside it, or neither."""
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


def fate_records(faces, on_surface, inside) -> list[dict]:
    """One record per input component: its faces, the shares of it on the output surface and
    inside the output solid, and its fate ("on surface", "inside union", "partly inside union"
    or "lost"), by majority."""
    out = []
    for c, (n, on, ins) in enumerate(zip(faces, on_surface, inside)):
        if on >= 0.5:
            fate = "on surface"
        elif on + ins >= 0.5:
            fate = "inside union" if ins > on else "partly inside union"
        else:
            fate = "lost"
        out.append({"component": c, "faces": int(n), "on_surface": round(float(on), 3),
                    "inside": round(float(ins), 3), "fate": fate})
    return out


def _tick(progress, stage: str, done: float, total: float = 1.0) -> None:
    if progress is not None:
        progress(stage, done, total)
