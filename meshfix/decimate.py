"""Decimation that keeps the certificate: quadric collapse in certified stages.

pymeshlab's quadric edge collapse keeps the topology but not the embedding: a
collapse can fold a face onto a neighbour (a degenerate face) or push it through
another part of the surface (a crossing pair), and a certified mesh comes back
uncertified (spheres_soup at 20,000 faces: 3 degenerate faces, 29 crossing pairs).
:func:`decimate_certified` therefore decimates in stages and certifies each one.
A stage that fails is retried with a smaller step from the last certified mesh
(the face count halfway, geometrically, between the two); a stage that certifies
becomes the new start. It stops at the target, or when the step left is below
:data:`MIN_STEP` of the faces, and returns the last certified stage, so the
result certifies whenever its input did: at worst it is the input itself.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from meshfix.extract.certify import certify, degenerate_faces

MIN_STEP = 0.05
"""Stop backing off when a stage would remove fewer than this fraction of the faces."""

MAX_STAGES = 16
"""At most this many decimation attempts (certified or not) per call."""

MAX_LOCKED = 0.5
"""Lock at most this fraction of a stage's faces before backing off instead."""

LOCALIZED = {"no_degenerate_faces", "no_crossings"}
"""Failed checks that name faces, which a stage can lock and run again."""


@dataclass(frozen=True)
class Decimation:
    """A decimated mesh, its certificate, and how it was reached.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    certificate : dict
        :func:`meshfix.extract.certify.certify` of (V, F).
    report : dict
        JSON-serializable: ``target_faces``, ``faces_before``, ``faces_after``,
        ``reached`` (faces_after <= target_faces), ``stages`` (one record per
        attempt: ``faces`` asked, ``faces_out`` got, ``ok``, ``failed`` checks).
    """

    V: np.ndarray
    F: np.ndarray
    certificate: dict
    report: dict


def decimate(V, F, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about ``target_faces`` faces, preserving topology (pymeshlab).

    Not certified: see :func:`decimate_certified`. ``autoclean`` drops the unreferenced
    vertices, so the result is compact.
    """
    return _collapse(V, F, target_faces, None)


def _collapse(V, F, target_faces: int, locked) -> tuple[np.ndarray, np.ndarray]:
    """:func:`decimate`, with the faces where ``locked`` (m,) bool is True kept as they are."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    if locked is None:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    else:
        free = (~np.asarray(locked, bool)).astype(np.float64)
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32), f_scalar_array=free))
        ms.compute_selection_by_condition_per_face(condselect="fq > 0.5")
        # with a selection the target counts the selected faces: they go down by the same ratio
        target_faces = max(1, int(target_faces * free.sum() / len(F)))
    # the planar quadrics keep collapses from folding a face over (spheres_soup at 20,000 faces:
    # 29 crossing pairs and 3 degenerate faces without them, none with them)
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target_faces), preservetopology=True,
                                                preservenormal=True, optimalplacement=True,
                                                planarquadric=True, autoclean=True,
                                                selected=locked is not None)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64)


def bad_faces(V, F) -> np.ndarray:
    """Indices of the faces of (V, F) that fail the certificate's face checks: degenerate ones
    (:func:`~meshfix.extract.certify.degenerate_faces`: zero area, or a repeated corner) and the faces of
    crossing pairs (:func:`~meshfix.extract.intersections.crossing_pairs`).

    Returns
    -------
    (k,) int64, sorted
    """
    from meshfix.extract.intersections import crossing_pairs

    bad = degenerate_faces(V, F)
    bad[crossing_pairs(V, F).ravel()] = True
    return np.flatnonzero(bad)


def _lock_near(V, F, locked, Vb, Fb, bad) -> np.ndarray:
    """Grow ``locked`` (faces of (V, F)) by the faces with a vertex near a bad face of (Vb, Fb).

    A bad face of the decimated mesh came from collapses within about its own size of it; the
    faces of the undecimated mesh with a vertex within its longest edge of one of its corners
    are locked, so that those collapses do not happen again.
    """
    from scipy.spatial import cKDTree

    T = Vb[Fb[bad]]  # (k, 3, 3)
    reach = np.linalg.norm(T - np.roll(T, 1, axis=1), axis=2).max(axis=1)  # (k,) longest edge
    tree = cKDTree(V)
    near = np.zeros(len(V), bool)
    for c in range(3):
        for hits in tree.query_ball_point(T[:, c], reach):
            near[hits] = True
    return locked | near[F].any(axis=1)


def decimate_certified(V, F, target_faces: int, *, certificate: dict | None = None,
                       min_step: float = MIN_STEP, max_stages: int = MAX_STAGES) -> Decimation:
    """Decimate (V, F) towards ``target_faces`` faces, keeping only stages that certify.

    Each stage collapses the current mesh towards the target and certifies the result. When it
    fails only on degenerate or crossing faces, the faces of the current mesh near them are
    locked (kept as they are) and the stage is run again; when that does not help, the stage
    backs off to the face count halfway (geometrically) between the current one and the failed
    one. A stage that certifies becomes the new current mesh.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        A mesh that certifies (when it does not, it is returned unchanged with its failed
        certificate: decimation never makes a certificate pass).
    target_faces : int
    certificate : dict, optional
        The certificate of (V, F) when the caller has it.
    min_step : float
        Back off no further than a stage removing this fraction of the current faces.
    max_stages : int
        At most this many decimation attempts.

    Returns
    -------
    Decimation
        The last certified stage; ``report["reached"]`` says whether it is at the target.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(4)
    >>> d = decimate_certified(V, F, 500)
    >>> bool(d.certificate["ok"]), len(d.F) <= 500
    (True, True)
    """
    target = int(target_faces)
    cert = certify(V, F) if certificate is None else certificate
    before = len(F)
    stages: list[dict] = []
    goal, locked = target, np.zeros(len(F), bool)
    while cert["ok"] and len(F) > target and len(stages) < max_stages:
        V2, F2 = _collapse(V, F, goal, locked if locked.any() else None)
        c2 = certify(V2, F2)
        stages.append({"faces": int(goal), "faces_out": len(F2), "locked_faces": int(locked.sum()),
                       "ok": bool(c2["ok"]), "failed": list(c2["failed"])})
        if len(F2) >= len(F):
            break  # no collapse left that keeps the topology (or the locks)
        if c2["ok"]:
            V, F, cert = V2, F2, c2
            goal, locked = target, np.zeros(len(F), bool)  # from the new start, the whole way again
            continue
        if set(c2["failed"]) <= LOCALIZED:
            grown = _lock_near(V, F, locked, V2, F2, bad_faces(V2, F2))
            if grown.sum() > locked.sum() and grown.mean() <= MAX_LOCKED:
                locked = grown
                continue
        # back off: halfway (geometrically) between the current faces and what the failed stage reached
        goal = int(np.sqrt(float(len(F)) * max(goal, len(F2))))
        if goal > (1.0 - min_step) * len(F):
            break
    report = {"target_faces": target, "faces_before": int(before), "faces_after": len(F),
              "reached": len(F) <= target, "stages": stages}
    return Decimation(V=V, F=F, certificate=cert, report=report)


def decimate_step(V, F, cert: dict, target_faces: int | None, timings: dict, progress=None):
    """The pipelines' decimation: :func:`decimate_certified` when ``target_faces`` is below the faces.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    cert : dict
        The certificate of (V, F).
    target_faces : int or None
    timings : dict
        Receives ``"decimate"`` (seconds).
    progress : callable, optional
        ``progress("decimate", done, 1)``.

    Returns
    -------
    V, F, certificate, report
        ``report`` is :class:`Decimation`'s (None when nothing was asked); a mesh that does not
        certify is not decimated, and its report says so in ``"skipped"``.
    """
    if target_faces is None or len(F) <= target_faces:
        return V, F, cert, None
    if not cert["ok"]:
        return V, F, cert, {"target_faces": int(target_faces), "faces_before": len(F), "faces_after": len(F),
                            "reached": False, "stages": [], "skipped": "the undecimated mesh does not certify"}
    t = time.perf_counter()
    if progress is not None:
        progress("decimate", 0, 1)
    d = decimate_certified(V, F, int(target_faces), certificate=cert)
    if progress is not None:
        progress("decimate", 1, 1)
    timings["decimate"] = time.perf_counter() - t
    return d.V, d.F, d.certificate, d.report
