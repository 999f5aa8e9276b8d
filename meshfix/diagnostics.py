"""Diagnostics of a triangle mesh: what is broken, counted so each number can be checked.

Every count is over the faces as given (after welding, when the mesh was read
with welding on). Edges are undirected vertex pairs; an edge's *uses* are the
face sides that run along it, so a face side from a vertex to itself (in a
degenerate face) is not an edge.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from meshfix._validate import as_mesh, mesh_arrays
from meshfix.extract.certify import DEGENERATE_AREA
from meshfix.extract.contacts import contact_edges
from meshfix.mesh import Mesh
from meshfix.topology import vertex_components



@dataclass(frozen=True)
class Diagnostics:
    """The defects of one mesh; :meth:`to_dict` gives the JSON of ``meshfix info --json``.

    Attributes
    ----------
    faces : int
        Triangles as read (polygons already fan-triangulated).
    vertices : int
        Vertices (after welding, if the mesh was welded).
    welded_vertices : int
        Vertices merged on reading because their coordinates were bit-identical.
    components : int
        Groups of faces connected through shared vertices.
    boundary_edges : int
        Edges used by exactly one face.
    boundary_loops : int
        Connected components of the graph of boundary edges.
    nonmanifold_edges : int
        Edges used by three or more faces, other than contact edges.
    nonmanifold_vertices : int
        Vertices whose faces form more than one fan, i.e. are not connected to
        each other through edges at that vertex (pinch points, like libigl's
        ``is_vertex_manifold``; vertices on non-manifold edges are not counted
        for that reason alone), other than contact vertices.
    contact_edges : int
        Edges where a solid touches itself: 2k faces (k >= 2) that alternate in direction
        around the edge at distinct angles (:func:`meshfix.extract.contacts.contact_edges`),
        as two cubes sharing an edge. A valid solid; a file that welds by position (every
        STL) shows it as a non-manifold edge.
    contact_vertices : int
        Vertices where a solid touches itself at a point: more than one fan, every edge at
        the vertex used by two faces (each fan closed), as two cubes sharing a corner. That the
        fans' cones do not overlap is not checked here.
    duplicate_faces : int
        Extra copies of a vertex triple, in any order (k copies count k − 1).
    degenerate_faces : int
        Faces with a repeated vertex index, or of area at most
        :data:`meshfix.extract.certify.DEGENERATE_AREA` times the squared bbox
        diagonal (collinear corners), the certificate's own test.
    misoriented_edges : int
        Edges with exactly two faces that traverse them in the same direction.
    watertight : bool
        Every edge is used by exactly two faces or is a contact edge, there is at least one
        edge, and no face is degenerate (a zero-area face closes nothing).
    winding_consistent : bool
        On every edge used by two or more faces the directions pair up (as many
        a→b as b→a), so the only singular edges are boundary edges.
    signed_volume : float or None
        Σ det(a, b, c)/6 over the faces, i.e. ∫ w dx, reported only when the mesh
        is closed as a cycle: no singular edges (DESIGN.md §1), so it does not
        depend on the origin. None otherwise, and None when it overflows float64.
    bbox : ((3,), (3,)) floats
        Min and max corners.
    crossing_pairs : int or None
        Pairs of faces that intersect beyond the vertices and edges they share, by the exact
        test the certificate uses (a float filter, then CGAL's exact predicates:
        :func:`meshfix.extract.intersections.crossing_pairs`); exact copies of a face are
        counted in ``duplicate_faces`` instead. None when skipped.
    crossing_faces : int or None
        Faces in at least one crossing pair.
    """

    faces: int
    vertices: int
    welded_vertices: int
    components: int
    boundary_edges: int
    boundary_loops: int
    nonmanifold_edges: int
    nonmanifold_vertices: int
    contact_edges: int
    contact_vertices: int
    duplicate_faces: int
    degenerate_faces: int
    misoriented_edges: int
    watertight: bool
    winding_consistent: bool
    signed_volume: float | None
    bbox: tuple
    crossing_pairs: int | None
    crossing_faces: int | None

    def to_dict(self) -> dict:
        """Plain JSON-ready values (strict JSON: no NaN or infinity), with ``bbox`` as
        ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``."""
        d = asdict(self)
        d["bbox"] = [list(map(float, c)) for c in self.bbox]
        return d


def diagnose(mesh_or_V, F=None, *, self_intersections: bool = True) -> Diagnostics:
    """Count the defects of a triangle mesh.

    Parameters
    ----------
    mesh_or_V : Mesh, trimesh.Trimesh, (V, F) or (n, 3) float64
        A :class:`meshfix.mesh.Mesh` (its ``welded_vertices`` is reported), a
        ``trimesh.Trimesh`` or ``(V, F)`` pair, or the vertex array ``V`` together with ``F``.
    F : (m, 3) int64, optional
        Faces, when ``mesh_or_V`` is an array.
    self_intersections : bool
        Find the crossing pairs (the slowest step: about 0.3 s at 70k faces). When False
        their counts are None.

    Returns
    -------
    Diagnostics

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> d = diagnose(V, F[2:])            # one side removed
    >>> d.boundary_edges, d.boundary_loops, d.watertight
    (4, 1, False)
    """
    if isinstance(mesh_or_V, Mesh):
        V, F, welded = mesh_or_V.V, mesh_or_V.F, mesh_or_V.welded_vertices
    else:
        V, F = mesh_arrays(mesh_or_V, F)
        welded = 0
    n, m = len(V), len(F)

    # a power of two keeps the arithmetic exact and far from overflow at any coordinate scale
    scale = 2.0 ** -np.frexp(np.abs(V).max(initial=0.0))[1] if n else 1.0
    Vs = V * scale  # (n, 3), |Vs| < 1
    a, b, c = Vs[F[:, 0]], Vs[F[:, 1]], Vs[F[:, 2]]  # (m, 3) each
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)  # (m,) in scaled units
    diag = float(np.linalg.norm(Vs.max(axis=0) - Vs.min(axis=0))) if n else 0.0
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])  # (m,)
    degenerate |= area <= DEGENERATE_AREA * diag * diag
    S = np.ascontiguousarray(np.sort(F, axis=1))  # (m, 3) vertex triples in any order
    if n < 2**21:  # one int64 per triple, in order: a hashed unique, twice as fast as over the bytes
        duplicates = m - len(np.unique((S[:, 0] * n + S[:, 1]) * n + S[:, 2]))
    else:
        duplicates = m - len(np.unique(S.view(np.dtype((np.void, 24))).ravel()))

    sides = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) directed face sides
    proper = sides[:, 0] != sides[:, 1]
    sides = sides[proper]
    lo, hi = sides.min(axis=1), sides.max(axis=1)
    _, edge_of_side, uses = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
    edge_of_side = edge_of_side.ravel()
    forward = np.bincount(edge_of_side, weights=sides[:, 0] < sides[:, 1], minlength=len(uses))

    boundary = uses == 1
    E_boundary = np.stack([lo, hi], 1)[_first_side(edge_of_side, len(uses))][boundary]
    n_loops = len(np.unique(vertex_components(E_boundary, n)[E_boundary[:, 0]]))
    misoriented = int(((uses == 2) & ((forward == 0) | (forward == 2))).sum())
    paired = (uses < 2) | (2 * forward == uses)
    closed = bool((2 * forward == uses).all())  # no singular edge: every edge's net multiplicity is 0
    E_multi, clean = contact_edges(V, F) if (uses >= 3).any() else (np.zeros((0, 2), np.int64), np.zeros(0, bool))
    pinched = _nonmanifold_vertices(F, n, sides, edge_of_side, proper)  # (n,) bool
    if pinched.any():  # a contact vertex: every edge at it has two faces (its fans are closed)
        odd = np.zeros(n, bool)
        odd[np.stack([lo, hi], 1)[uses[edge_of_side] != 2].ravel()] = True
        contact_vertices = pinched & ~odd
    else:
        contact_vertices = pinched

    volume = None
    if closed:
        with np.errstate(over="ignore", invalid="ignore"):
            volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0 * np.float64(1 / scale) ** 3)
        if not np.isfinite(volume):
            volume = None
    lo_corner, hi_corner = V.min(axis=0), V.max(axis=0)
    return Diagnostics(
        faces=m,
        vertices=n,
        welded_vertices=int(welded),
        components=_face_components(F, n),
        boundary_edges=int(boundary.sum()),
        boundary_loops=int(n_loops),
        nonmanifold_edges=int((uses >= 3).sum()) - int(clean.sum()),
        nonmanifold_vertices=int((pinched & ~contact_vertices).sum()),
        contact_edges=int(clean.sum()),
        contact_vertices=int(contact_vertices.sum()),
        duplicate_faces=int(duplicates),
        degenerate_faces=int(degenerate.sum()),
        misoriented_edges=misoriented,
        watertight=bool(len(uses) > 0 and (uses == 2).sum() + clean.sum() == len(uses) and not degenerate.any()),
        winding_consistent=bool(paired.all()),
        signed_volume=volume,
        bbox=(tuple(map(float, lo_corner)), tuple(map(float, hi_corner))),
        **_crossings(V, F, self_intersections),
    )


def _crossings(V, F, run: bool) -> dict:
    """``crossing_pairs`` and ``crossing_faces`` of (V, F), or None for both when not ``run``."""
    if not run:
        return {"crossing_pairs": None, "crossing_faces": None}
    from meshfix.extract.intersections import crossing_pairs

    # the exact test wants faces with three distinct corners; a face with a repeated corner is
    # counted as degenerate, not as a crossing
    proper = np.flatnonzero((F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0]))
    pairs = crossing_pairs(V, F[proper])
    return {"crossing_pairs": len(pairs), "crossing_faces": len(np.unique(pairs))}


def _first_side(edge_of_side: np.ndarray, n_edges: int) -> np.ndarray:
    """(n_edges,) index of one face side along each edge."""
    first = np.empty(n_edges, dtype=np.int64)
    first[edge_of_side[::-1]] = np.arange(len(edge_of_side))[::-1]
    return first


def _face_components(F: np.ndarray, n: int) -> int:
    # faces sharing a vertex are linked through that vertex: label vertices, count used labels
    label = vertex_components(np.stack([np.repeat(F[:, 0], 2), F[:, 1:].ravel()], axis=1), n)
    return len(np.unique(label[F[:, 0]]))


def _nonmanifold_vertices(F, n, sides, edge_of_side, proper) -> np.ndarray:
    """(n,) bool: vertices whose corners fall into more than one fan.

    A corner is a (face, vertex) slot. Two corners at the same vertex are in
    the same fan when their faces share an edge at that vertex.
    """
    m = len(F)
    side_index = np.flatnonzero(proper)  # which of the 3m slots each side is
    tail = side_index  # corner 3f+i is the side's start vertex
    head = 3 * (side_index // 3) + (side_index % 3 + 1) % 3  # corner of its end vertex
    first = _first_side(edge_of_side, edge_of_side.max() + 1 if len(edge_of_side) else 0)
    ref = first[edge_of_side]  # a reference side of the same edge
    same = sides[:, 0] == sides[ref, 0]
    ref_tail, ref_head = tail[ref], head[ref]
    a = np.concatenate([tail, head])
    b = np.concatenate([np.where(same, ref_tail, ref_head), np.where(same, ref_head, ref_tail)])
    # corners of one vertex inside a degenerate face are one fan
    for i, j in ((0, 1), (1, 2), (2, 0)):
        rep = np.flatnonzero(F[:, i] == F[:, j])
        a = np.concatenate([a, 3 * rep + i])
        b = np.concatenate([b, 3 * rep + j])
    fan = vertex_components(np.stack([a, b], axis=1), 3 * m)
    vertex = F.ravel()  # (3m,) vertex of each corner
    pairs = np.unique(vertex * (3 * m) + fan)  # distinct (vertex, fan) pairs
    fans_per_vertex = np.bincount(pairs // (3 * m), minlength=n)
    return fans_per_vertex > 1
