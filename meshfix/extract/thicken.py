"""A thin sheet made a thin closed solid that lies within T/2 of it, by construction, and its union with a solid.

The shell is the direct offset shell (:mod:`meshfix.extract.offset_shell`) where that is embedded,
one closed mesh whose union costs about as much as any other mesh of its size, and, on the faces it
leaves (non-manifold, or where it still crosses), the union of convex pieces below, about 20 ms a
face (:func:`shell_solids`).

The shell of thickness T around a sheet S (DESIGN.md §5b) from convex pieces is their union:

- one prism per face: the triangle swept ±T/2 along its unit normal (the convex hull of its six
  offset corners);
- one wedge per edge with two faces: the convex hull of the edge's ends offset ±T/2 along both
  faces' normals, which closes the gap the two prisms leave on the edge's convex side;
- one cap per vertex: the convex hull of the vertex offset ±T/2 along the normals of all its faces,
  which closes what the wedges leave around it.

Where the sheet pinches (a vertex on two fans of faces, a bow-tie), the vertex's cap also holds the
octahedron v ± (T/2)·e_i (e_i the axes): the fans' prisms only touch at v, and the union of solids
that touch at a point is not a clean closed surface.

Each piece is the convex hull of points p + u with p on one face, edge or vertex of S and |u| ≤ T/2,
so each of its points is a convex combination of such points: the sum of a point of that face
(convex) and a vector of length at most T/2. The whole shell therefore lies in S ⊕ ball(T/2):
Hausdorff(shell → S) ≤ T/2, whatever the sheet's curvature, with no sampling. Every point of S is in
a prism, so S lies in the shell (on its boundary where S has a free edge). A vertex-normal offset
surface is cheaper but a bound at its vertices says nothing of its face interiors (DESIGN.md §5b).

Three things keep manifold3d's union of the pieces clean, each paid for in the bound: where
neighbouring faces are coplanar (normals within :data:`COPLANAR`), wedges and caps reach
:data:`LATERAL` · T/2 into the faces, so that they overlap the prisms instead of touching them
along a shared wall (touching prisms pinched: two vertices on one position); the hull of points
that far into faces whose normals differ by θ is within LATERAL · T/2 · θ ≤ :data:`SLACK` · T/2 of
S. The points are rounded to a lattice of :data:`~meshfix.extract.shell_lattice.SNAP` · T (:func:`snap_step`), and the pieces carry
manifold3d's relative precision :data:`PRECISION` (a hull of points has float32's, which moved
points by 6e-6 of T/2). Measured on the generated wings: Hausdorff(output → input) ≤ T/2 · (1 + 1e-9).

The union of the pieces and of the rest of the output is manifold3d's exact boolean (symbolic
perturbation, float64), as for overlapping closed shells (:mod:`meshfix.extract.exact.union`):
each output face records whether it is part of a face of the rest (and which) or of the shell, and
the zero-area slivers where a shell meets a face of the solid go through the degenerate-face
cleanup (:func:`meshfix.extract.exact.degenerate.clean_merged`), which moves no vertex. manifold3d
merges points within its precision (1e-12 of the box at the finest): where a sheet is attached to a
curved solid, the shell's pieces meet the solid's faces in clusters of points that close, and the
merge moves a solid face's corner off its plane (suzanne in ../shared: 9.7e-13 of the diagonal).
Where it moves one more than :data:`meshfix.face_source.ON_PLANE` (and the caller keeps planes: the
exact method), the moved points go back onto the solid's face, edge or vertex they are on
(:func:`_onto_planes`: a point on faces that meet at one vertex is that vertex), where that moves
them less than 1e-9 of the diagonal and flips or crosses no face (golf in ../shared: 7.4e-13 off,
its union 1 s faster); else CGAL's exact boolean (``igl.copyleft.cgal.mesh_boolean``) does the union
instead: its new points are rounded once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from meshfix.defaults import DEFAULT_THICKNESS
from meshfix.errors import MeshError, OptionError
from meshfix.extract.offset_shell import attached_edges, crossings_near, offset_shell, vertex_fans
from meshfix.extract.shell_lattice import snap_points, snap_step
from meshfix.face_source import ON_PLANE, off_plane
from meshfix.geometry import face_areas as _areas

PRECISION = 1e-10
"""manifold3d's relative precision for the shell's pieces (what counts as coplanar or degenerate)."""

LATERAL = 0.05
"""Wedges and caps reach this times T/2 into their faces where the faces are coplanar ..."""

COPLANAR = 2e-6
"""... that is, where their normals differ by at most this angle (radians); elsewhere they do not
(a tiny reach only makes slivers: faces at an angle meet the prisms' walls at that angle)."""

AXES = np.concatenate([np.eye(3), -np.eye(3)])
"""The octahedron's corners, over T/2: a pinch vertex's cap (:func:`shell_points`)."""

SLACK = LATERAL * COPLANAR
"""The reach moves the bound from T/2 to at most T/2 · (1 + SLACK)."""


@dataclass(frozen=True)
class Thickened:
    """Result of :func:`union_with_sheets`.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The solid's faces (those that are part of a face of the rest) first, then the shell's.
    birth : (m,) int64
        The face of the rest each face is part of; -1 for shell faces.
    report : dict
        ``thickness``, ``pieces``, ``shell_faces``, ``faces_from_solid``, ``added_volume``,
        ``cleanup``, ``union`` (``"manifold3d"``; where manifold3d's moved a solid face's corner off
        its plane, ``"manifold3d, new points onto their planes"``, or ``"cgal"`` where that was refused), ``manifold3d_off_plane`` (how far, over the solid's diagonal),
        ``seconds``.
    shell : tuple of (p, 3) float64 and (q, 3) int64
        The shell alone, closed (the certificate's reference adds it to the input).
    """

    V: np.ndarray
    F: np.ndarray
    birth: np.ndarray
    report: dict
    shell: tuple = (np.zeros((0, 3)), np.zeros((0, 3), np.int64))


def check_thickness(thickness):
    """Raise :class:`~meshfix.errors.OptionError` unless ``thickness`` is None, a positive number, or a
    percentage string like ``"0.2%"`` (of the bounding-box diagonal) in (0, 100]."""
    if thickness is None:
        return
    percent = isinstance(thickness, str) and thickness.strip().endswith("%")
    text = thickness.strip().rstrip("%") if isinstance(thickness, str) else thickness
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise OptionError("thickness", f"must be a number or a percentage like 0.2%, got {thickness!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise OptionError("thickness", f"must be > 0, got {thickness!r}")
    if percent and v > 100:
        raise OptionError("thickness", f"a percentage must be at most 100%, got {thickness!r}")


def resolve_thickness(thickness, diagonal: float) -> float:
    """The absolute thickness: ``thickness`` itself, or its percentage of ``diagonal``
    (:data:`meshfix.defaults.DEFAULT_THICKNESS` when None)."""
    thickness = DEFAULT_THICKNESS if thickness is None else thickness
    check_thickness(thickness)
    if isinstance(thickness, str) and thickness.strip().endswith("%"):
        return float(thickness.strip().rstrip("%")) * diagonal / 100.0
    return float(thickness)


def shell_points(V, F, thickness: float, *, only=None) -> list[np.ndarray]:
    """The point sets whose convex hulls make the shell: prisms, then wedges, then caps.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The sheet: faces of positive area (a zero-area face has no normal).
    thickness : float
    only : (m,) bool, optional
        The prisms of these faces alone, and the wedges and caps of the edges and vertices they
        touch (where the direct shell, :mod:`meshfix.extract.offset_shell`, covers the rest); None
        for all.

    Returns
    -------
    list of (k, 3) float64
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    h = thickness / 2.0
    P = V[F]  # (m, 3, 3)
    N = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    N /= np.maximum(np.linalg.norm(N, axis=1), 1e-300)[:, None]
    H = h * N  # (m, 3)
    q = snap_step(thickness)
    only = np.ones(len(F), bool) if only is None else np.asarray(only, bool)
    prisms = snap_points(np.concatenate([P[only] + H[only, None], P[only] - H[only, None]], axis=1), q)  # (k, 6, 3)
    out = list(prisms)
    # wedges: each undirected edge with exactly two faces
    E = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)  # (3m, 2)
    face_of = np.repeat(np.arange(len(F)), 3)
    order = np.lexsort((E[:, 1], E[:, 0]))
    Es = E[order]
    same = (Es[1:] == Es[:-1]).all(axis=1)
    runs = np.r_[True, ~same]  # the first half-edge of each edge
    start = np.flatnonzero(runs)
    count = np.diff(np.r_[start, len(Es)])
    for i in start[count == 2]:
        e, fs = Es[i], face_of[order[i : i + 2]]
        if not only[fs].any():
            continue
        ends = V[e]  # (2, 3)
        depth = _lateral(h, N[fs])
        pts = []
        for f in fs:
            far = V[np.setdiff1d(F[f], e)[0]]  # the face's corner off the edge
            pts += [ends + H[f], ends - H[f]]
            if depth > 0:
                inner = ends + _toward(ends, far, depth)  # (2, 3) just inside the face
                pts += [inner + H[f], inner - H[f]]
        out.append(snap_points(np.concatenate(pts), q))
    # caps: each vertex with the normals of all its faces; where the sheet pinches (two fans on one
    # vertex, a bow-tie) the fans' prisms only touch there, so its cap also holds the vertex's
    # octahedron of radius T/2 along the axes, a volume around it that overlaps each of them
    pinch = vertex_fans(F, len(V)) > 1  # (n,) bool
    vf = np.argsort(F.ravel(), kind="stable")
    verts = F.ravel()[vf]
    vstart = np.flatnonzero(np.r_[True, verts[1:] != verts[:-1]])
    for lo, hi in zip(vstart, np.r_[vstart[1:], len(verts)]):
        if hi - lo < 2:
            continue  # one face: its prism's corner is the cap
        fs = vf[lo:hi] // 3
        if not only[fs].any():
            continue
        x = V[verts[lo]][None]
        depth = _lateral(h, N[fs])
        pts = []
        for f in fs:
            pts += [x + H[f], x - H[f]]
            if depth > 0:
                others = V[F[f][F[f] != verts[lo]]]  # (2, 3)
                inner = x + _toward(np.repeat(x, 2, axis=0), others, depth)
                pts += [inner + H[f], inner - H[f]]
        if pinch[verts[lo]]:
            pts += [x + h * AXES]
        out.append(snap_points(np.concatenate(pts), q))
    return out


def _lateral(h: float, N) -> float:
    """How far into its faces a wedge or cap reaches, given its faces' unit normals N (k, 3):
    :data:`LATERAL` · h where they are coplanar (:data:`COPLANAR`), else 0."""
    theta = 0.0
    for i in range(len(N)):
        theta = max(theta, float(np.arccos(np.clip(N[i + 1:] @ N[i], -1.0, 1.0)).max(initial=0.0)))
    return LATERAL * h if theta <= COPLANAR else 0.0


def _toward(P, Q, depth: float) -> np.ndarray:
    """(k, 3) steps of length ``depth`` from the points P towards Q (at most a quarter of the way)."""
    D = Q - P
    L = np.linalg.norm(D, axis=1, keepdims=True)
    return D * np.minimum(0.25, depth / np.maximum(L, 1e-300))


def shell_manifolds(V, F, thickness: float, *, only=None) -> list:
    """The convex pieces of the shell as manifold3d solids (the flat ones, of zero volume, left out);
    ``only`` as in :func:`shell_points`."""
    import manifold3d

    # a hull of points has float32's relative precision, which let the union merge and move points by
    # ~1e-7 of the box (6e-6 of T/2 on the cambered wing)
    finest = PRECISION
    pieces = []
    for pts in shell_points(V, F, thickness, only=only):
        m = manifold3d.Manifold.hull_points(np.ascontiguousarray(pts))
        if not m.is_empty():
            pieces.append(m.with_precision(finest) if finest else m)
    return pieces


def shell_solids(V, F, thickness: float, *, direct: bool = True, plan=None, attached=None) -> tuple[list, dict]:
    """The shell of the sheet (V, F) as manifold3d solids to union: the direct shell
    (:func:`meshfix.extract.offset_shell.offset_shell`, or ``plan``, its result when already computed)
    where it is embedded, and the convex pieces of the faces it leaves (all faces with ``direct=False``);
    ``attached`` as in :func:`~meshfix.extract.offset_shell.offset_shell`.

    Returns
    -------
    solids : list of manifold3d.Manifold
    report : dict
        ``pieces``, ``direct`` (the offset shell's report, or None), ``direct_shell_faces``.
    """
    import manifold3d

    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    fallback = np.ones(len(F), bool)
    solids, note = [], None
    if direct and len(F):
        plan = offset_shell(V, F, thickness, attached=attached) if plan is None else plan
        note, fallback = plan.report, plan.fallback
        if len(plan.F):
            mesh = manifold3d.Mesh64(plan.V, np.ascontiguousarray(plan.F, np.uint64))
            solid = _manifold_or_none(manifold3d, mesh)
            if solid is None:  # not expected of a closed oriented mesh: the pieces then cover it all
                fallback = np.ones(len(F), bool)
                note = dict(note, refused="manifold3d did not accept the direct shell")
            else:
                # the pieces' precision: at manifold3d's finest, the direct shell's union with the
                # pieces left crossings where their walls are nearly coplanar (greek_helmet: 5)
                solids.append(solid.with_precision(PRECISION))
    keep = _areas(V, F) > 0 if len(F) else np.zeros(0, bool)
    pieces = shell_manifolds(V, F[keep], thickness, only=fallback[keep]) if (fallback & keep).any() else []
    report = {"pieces": len(pieces), "direct": note,
              "direct_shell_faces": sum(int(s.num_tri()) for s in solids)}
    return solids + pieces, report


def _manifold_or_none(manifold3d, mesh):
    """manifold3d's solid of ``mesh``, or None where it refuses it."""
    error = getattr(manifold3d, "ManifoldError", ())  # 4.x raises where 3.x returns a status
    try:
        solid = manifold3d.Manifold(mesh)
    except error:
        return None
    return solid if solid.status() == manifold3d.Error.NoError else None


def thicken(V, F, thickness: float, *, direct: bool = True):
    """The shell of thickness ``thickness`` around the sheet (V, F), as one closed mesh.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    thickness : float
        Absolute.
    direct : bool
        The direct shell where it is embedded (:func:`shell_solids`); False for the convex pieces alone.

    Returns
    -------
    VS : (p, 3) float64
    FS : (q, 3) int64

    Example
    -------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> VS, FS = thicken(V, F, 0.1)
    >>> len(VS), len(FS)
    (9, 14)
    """
    import manifold3d

    solids, _ = shell_solids(V, F, thickness, direct=direct)
    if not solids:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    shell = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add) if len(solids) > 1 else solids[0]
    out = shell.to_mesh64()
    return (np.ascontiguousarray(np.asarray(out.vert_properties, np.float64)[:, :3]),
            np.asarray(out.tri_verts, np.int64).reshape(-1, 3))


def union_with_sheets(V, F, birth, VS, FS, thickness: float, *, direct: bool = True, plan=None,
                      keep_planes: bool = False) -> Thickened:
    """The union of the closed solid (V, F) and the shell of thickness ``thickness`` around the sheet (VS, FS).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Closed and manifold3d-valid, or empty (the sheets alone).
    birth : (m,) int64
        Carried to the output faces that are part of a face of (V, F).
    VS : (p, 3) float64
    FS : (q, 3) int64
        The sheet (faces of zero area get no piece; the direct shell keeps them).
    thickness : float
        Absolute.
    direct : bool
        As in :func:`thicken`.
    plan : meshfix.extract.offset_shell.OffsetShell, optional
        The direct shell of (VS, FS), when the caller computed it (to estimate the union's time), with
        ``attached=attached_edges(VS, FS, V, F)``; else it is built so (the walls on the sheet's edges
        that are edges of (V, F) bulge into it, so that the union fuses them).
    keep_planes : bool
        Where manifold3d's union moves a corner of a face of (V, F) more than
        :data:`meshfix.face_source.ON_PLANE` of the diagonal off that face's plane, the moved points go
        back onto it (:func:`_onto_planes`), or CGAL's boolean does the union instead (the exact
        method, whose faces are the input's and carry its attributes).

    Returns
    -------
    Thickened

    Raises
    ------
    MeshError
        When manifold3d does not accept (V, F) or its union fails.
    """
    import manifold3d

    from meshfix.extract.exact.degenerate import clean_merged

    t = time.perf_counter()
    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    birth = np.asarray(birth, np.int64)
    attached = attached_edges(VS, FS, V, F) if direct and plan is None else None
    pieces, shell_note = shell_solids(VS, FS, thickness, direct=direct, plan=plan, attached=attached)
    first_id = int(manifold3d.Manifold.reserve_ids(2))
    solids = []
    if len(F):
        mesh = manifold3d.Mesh64(V, np.ascontiguousarray(F, np.uint64), run_index=np.array([0, 3 * len(F)], np.uint64),
                                 run_original_id=np.array([first_id], np.uint32),
                                 face_id=np.arange(len(F), dtype=np.uint64))
        error = getattr(manifold3d, "ManifoldError", ())  # 4.x raises where 3.x returns a status
        try:
            solid = manifold3d.Manifold(mesh)
        except error as exc:
            raise MeshError(f"the solid is not a manifold3d manifold ({exc}), so the sheets "
                            "cannot be unioned with it") from None
        if solid.status() != manifold3d.Error.NoError:
            raise MeshError(f"the solid is not a manifold3d manifold ({solid.status()}), so the sheets "
                            "cannot be unioned with it")
        solids.append(solid)
    shell = manifold3d.Manifold.batch_boolean(pieces, manifold3d.OpType.Add) if pieces else None
    shell_mesh = (np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    if shell is not None:
        # a fresh id for the shell: its faces then name no face of the solid
        shell = shell.as_original()
        solids.append(shell)
        sm = shell.to_mesh64()
        shell_mesh = (np.ascontiguousarray(np.asarray(sm.vert_properties, np.float64)[:, :3]),
                      np.asarray(sm.tri_verts, np.int64).reshape(-1, 3))
    if not solids:
        raise MeshError("nothing to union: no solid and no sheet of positive area")
    volume_before = solids[0].volume() if len(F) else 0.0
    union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add) if len(solids) > 1 else solids[0]
    if union.status() != manifold3d.Error.NoError:
        raise MeshError(f"manifold3d's union of the solid and the sheets' shell failed ({union.status()})")
    out = union.to_mesh64()
    VO = np.ascontiguousarray(np.asarray(out.vert_properties, np.float64)[:, :3])
    FO = np.asarray(out.tri_verts, np.int64).reshape(-1, 3)
    src = _sources(out, first_id, len(FO))  # (q,) face of (V, F), or -1
    via = "manifold3d"
    moved = _off_planes(V, F, VO, FO, src) if len(F) and shell is not None else 0.0
    if keep_planes and moved > ON_PLANE:
        # manifold3d merged points within its precision and moved a solid face's corner off its plane
        # (issue 21): the new points put back on their faces' planes where that moves no face across
        # another, else CGAL's arrangement does the union, its new points rounded once
        placed = _onto_planes(V, F, VO, FO, src)
        if placed is not None:
            VO, via = placed, "manifold3d, new points onto their planes"
        else:
            VO, FO, src = _cgal_union(V, F, *shell_mesh)
            via = "cgal"
    # the slivers where the shell meets the solid's faces: moved by no vertex, merged again
    tag = np.where(src >= 0, src, len(F))  # carry which face of (V, F), or the shell
    FO, mult, tag, cleanup = clean_merged(VO, FO, np.ones(len(FO), np.int64), tag)
    if int(mult.max(initial=1)) > 1:
        FO, tag = np.repeat(FO, mult, axis=0), np.repeat(tag, mult)
    from_solid = tag < len(F)
    births = np.where(from_solid, birth[np.minimum(tag, max(len(F) - 1, 0))] if len(F) else -1, -1)
    order = np.argsort(~from_solid, kind="stable")
    FO, births = FO[order], births[order]
    used = np.bincount(FO.ravel(), minlength=len(VO)) > 0
    new = np.cumsum(used) - 1
    VO, FO = VO[used], new[FO]
    report = {"thickness": float(thickness), **shell_note, "shell_faces": int((births < 0).sum()),
              "faces_from_solid": int(from_solid.sum()),
              "added_volume": float(union.volume() - volume_before),
              "cleanup": cleanup, "union": via, "manifold3d_off_plane": moved, "seconds": time.perf_counter() - t}
    return Thickened(V=VO, F=FO, birth=births, report=report, shell=shell_mesh)


def _off_planes(V, F, VO, FO, src) -> float:
    """The largest distance of a corner of a face of the union from the plane of the solid's face it is
    part of (``src``, -1 for none), over the solid's diagonal."""
    mine = np.flatnonzero(src >= 0)
    if not len(mine):
        return 0.0
    used = np.unique(F)
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    off = float(np.nanmax(off_plane(V, F, VO, FO[mine], src[mine]), initial=0.0))
    return off / diag if diag > 0 else 0.0


def _onto_planes(V, F, VO, FO, src, *, rounds: int = 3, reach: float = 1e-9):
    """VO with the union's new points that lie off the planes of the solid's faces they are on moved
    onto them (onto the line or point where they are on several), or None where that does not hold.

    Only points that are no input vertex move (a corner bit-identical to its source face's is on it):
    onto its face's plane, or, on an edge of the solid, onto the line through the edge's input
    vertices, or, on faces that share one vertex only, onto that vertex. None when a move is over
    ``reach`` of the diagonal or onto another point, when a face on a moved point flips or becomes a
    crossing (the exact test, on the faces near them), or when, after ``rounds``, a corner is still
    more than :data:`~meshfix.face_source.ON_PLANE` off its plane.
    """
    mine = np.flatnonzero(src >= 0)
    used = np.unique(F)
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    if not len(mine) or diag <= 0:
        return None
    X = V[F[src[mine]]]  # (k, 3, 3) each face's source triangle
    n = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    offset = np.einsum("kx,kx->k", n, X[:, 0])  # (k,) the plane n·x = offset
    corner = FO[mine].ravel()  # (3k,) output vertex of each corner
    by_vertex = np.argsort(corner, kind="stable")  # the corners, grouped by output vertex
    start = np.searchsorted(corner[by_vertex], np.arange(len(VO) + 1))
    inputs = {tuple(x) for x in V[used].tolist()}
    W = VO.copy()
    touched = np.zeros(len(VO), bool)
    for _ in range(rounds):
        off = off_plane(V, F, W, FO[mine], src[mine])
        if float(np.nanmax(off, initial=0.0)) <= ON_PLANE * diag:
            break
        far = np.unique(FO[mine[off > ON_PLANE * diag]].ravel())
        far = far[[tuple(x) not in inputs for x in W[far].tolist()]]
        if not len(far):
            return None
        for v in far.tolist():
            rows = by_vertex[start[v]:start[v + 1]] // 3  # the faces (into mine) on v
            faces, first = np.unique(src[mine[rows]], return_index=True)
            if len(faces) == 1:  # inside one face: onto its plane
                k = rows[first[0]]
                to = W[v] + (offset[k] - n[k] @ W[v]) * n[k]
            else:  # on an edge of the solid: onto the line through its two input vertices; on faces
                # that share one vertex only, that vertex (closed faces of an embedded solid meet in
                # their common vertices and edges alone)
                common = np.intersect1d(F[faces[0]], F[faces[1]])
                for f in faces[2:]:
                    common = np.intersect1d(common, F[f])
                if len(common) == 1:  # faces that meet at one vertex only: that vertex
                    to = V[common[0]]
                elif len(common) == 2:
                    A, B = V[common[0]], V[common[1]]
                    D = B - A
                    t = ((W[v] - A) @ D) / (D @ D)
                    to = A + t * D if t <= 0.5 else B - (1.0 - t) * D  # from the nearer end
                else:
                    return None
            if float(np.linalg.norm(to - W[v])) > reach * diag:
                return None
            W[v] = to
        touched[far] = True
    else:
        off = off_plane(V, F, W, FO[mine], src[mine])
        if float(np.nanmax(off, initial=0.0)) > ON_PLANE * diag:
            return None
    moved = np.flatnonzero(touched & (W != VO).any(axis=1))
    if not len(moved):
        return W
    if len(np.unique(W, axis=0)) < len(W):  # a point moved onto another one
        return None
    near = np.flatnonzero(np.isin(FO, moved).any(axis=1))
    before = np.cross(VO[FO[near, 1]] - VO[FO[near, 0]], VO[FO[near, 2]] - VO[FO[near, 0]])
    after = np.cross(W[FO[near, 1]] - W[FO[near, 0]], W[FO[near, 2]] - W[FO[near, 0]])
    if (np.einsum("kx,kx->k", before, after) <= 0).any():
        return None
    return None if len(crossings_near(W, FO, moved)) else W


def _cgal_union(V, F, VS, FS):
    """The union of the solid (V, F) and the closed shell (VS, FS) by libigl's CGAL boolean: its
    vertices, faces and each face's face of (V, F), or -1 (the shell's)."""
    import igl.copyleft.cgal

    VO, FO, J = igl.copyleft.cgal.mesh_boolean(V, np.ascontiguousarray(F, np.int64), np.ascontiguousarray(VS, np.float64),
                                               np.ascontiguousarray(FS, np.int64), "union")
    J = np.asarray(J, np.int64)
    return np.asarray(VO, np.float64), np.asarray(FO, np.int64), np.where(J < len(F), J, -1)


def _sources(out, solid_id: int, m: int) -> np.ndarray:
    """The face of the solid each of the ``m`` output faces is part of (``face_id`` in the solid's run),
    or -1 for the shell's faces."""
    face_id = np.asarray(out.face_id, np.int64).reshape(-1)
    runs = np.asarray(out.run_index, np.int64).reshape(-1)
    ids = np.asarray(out.run_original_id, np.int64).reshape(-1)
    tri = runs // 3 if len(runs) and runs[-1] == 3 * m else runs  # run_index counts corners
    src = np.full(m, -1, np.int64)
    for k, oid in enumerate(ids.tolist()):
        if oid == solid_id:
            lo, hi = int(tri[k]), int(tri[k + 1])
            src[lo:hi] = face_id[lo:hi]
    return src
