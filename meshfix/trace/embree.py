"""Ray–face hits through Embree (embreex): the only module that imports it.

Embree works in float32. Every hit is refined in float64 on the triangle it
reports (ray–plane intersection), and the scene is recentred at the mesh's
box centre so that meshes far from the origin keep their precision.

Faces that coincide (the same three welded vertices) are merged into one with
a net signed multiplicity, so that a ray crossing a duplicated face sees the
full jump of the winding number (2 for a doubled face, 0 for a face paired
with its reverse, which is dropped).
"""

from __future__ import annotations

import numba
import numpy as np

from meshfix._validate import as_mesh
from meshfix.errors import MeshError
from meshfix.io import weld_vertices

CONTINUE_EPSILON = 2e-6
"""Multi-hit restarts this far (relative to the scene scale) past the last hit.

It must exceed float32 rounding of the restarted origin (about 6e-8 of the
coordinates); surfaces closer together than this are merged.
"""


def _embree():
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "meshfix face tracing needs Embree's Python bindings: pip install embreex"
        ) from exc
    return rtcore_scene, TriangleMesh


def weld_positions(V, F):
    """Merge bit-identical vertex positions; returns (V', F') with F' indexing V'."""
    Vu, Fu, _ = weld_vertices(V, F)
    return Vu, Fu


def merge_coincident_faces(F):
    """Merge faces with the same vertex set into one face with a net signed multiplicity.

    Parameters
    ----------
    F : (m, 3) int64
        Welded faces.

    Returns
    -------
    Fu : (u, 3) int64
        One face per vertex set, oriented so that its multiplicity is positive.
    mult : (u,) int64
        Net count (same orientation minus reversed), >= 1; sets whose copies
        cancel are dropped.
    """
    F = np.asarray(F, dtype=np.int64)
    keep = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
    F = F[keep]
    S = np.sort(F, axis=1)  # (m, 3)
    # the orientation is kept iff (F0, F1, F2) is an even permutation of the sorted triple:
    # the rotations that start at the smallest index, i.e. the successor of the minimum is S1
    r = np.argmin(F, axis=1)
    sign = np.where(F[np.arange(len(F)), (r + 1) % 3] == S[:, 1], 1, -1)
    n = int(S[:, 2].max()) + 1 if len(S) else 1
    if n <= 2**21:  # n³ < 2⁶³: one int64 key per face sorts far faster than rows
        rows = (S[:, 0] * n + S[:, 1]) * n + S[:, 2]
    else:
        rows = np.ascontiguousarray(S).view(np.dtype((np.void, 3 * S.itemsize))).ravel()
    _, first, inv = np.unique(rows, return_index=True, return_inverse=True)
    keys = S[first]
    net = np.bincount(inv.reshape(-1), weights=sign, minlength=len(keys)).astype(np.int64)
    nz = net != 0
    Fu = keys[nz]
    Fu = np.where((net[nz] > 0)[:, None], Fu, Fu[:, [0, 2, 1]])
    return Fu, np.abs(net[nz])


class FaceScene:
    """Embree scene of a triangle soup, with float64 refinement and multiplicities.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Attributes
    ----------
    V, F : welded vertices and merged faces actually in the scene
    mult : (u,) int64
        Net multiplicity of each face of ``F``.
    normals : (u, 3) float64
        Unit normals of ``F`` (zero for degenerate faces).
    scale : float
        Diagonal of the box of V.

    Example
    -------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere()
    >>> scene = FaceScene(s.vertices, s.faces)
    >>> t, face = scene.first_hit([[0, 0, -3.0]], [[0, 0, 1.0]])
    >>> round(float(t[0]), 6)
    2.0
    """

    def __init__(self, V, F):
        rtcore_scene, TriangleMesh = _embree()
        V, F = as_mesh(V, F)
        Vw, Fw = weld_positions(V, F)
        Fu, mult = merge_coincident_faces(Fw)
        self.V, self.F, self.mult = Vw, Fu, mult
        lo, hi = Vw.min(axis=0), Vw.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.scale = float(np.linalg.norm(hi - lo)) or 1.0
        T = Vw[Fu]  # (u, 3, 3)
        N = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        nn = np.linalg.norm(N, axis=1)
        self.normals = N / np.where(nn > 0, nn, 1.0)[:, None]
        self._P0 = T[:, 0]
        self._scene = None
        if len(Fu):
            self._scene = rtcore_scene.EmbreeScene()
            # indexed, not a (u, 3, 3) soup: embreex copies element by element, and this is half the copies
            TriangleMesh(self._scene, np.ascontiguousarray((Vw - self.center).astype(np.float32)),
                         np.ascontiguousarray(Fu, dtype=np.int64))

    def first_hit(self, origins, directions, *, tmin=0.0, tmax=np.inf):
        """Nearest face hit in (tmin, tmax] along each ray.

        Parameters
        ----------
        origins, directions : (k, 3) float64
            Directions should be unit length (t is in units of them).
        tmin, tmax : float or (k,) float64

        Returns
        -------
        t : (k,) float64
            Refined float64 distance; inf for no hit.
        face : (k,) int64
            Index into ``self.F``; -1 for no hit.
        """
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        k = len(origins)
        tmin = np.broadcast_to(np.asarray(tmin, dtype=np.float64), (k,))
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (k,))
        t = np.full(k, np.inf)
        face = np.full(k, -1, dtype=np.int64)
        if self._scene is None or k == 0:
            return t, face
        todo = np.flatnonzero(tmax > tmin)
        start = tmin.copy()
        for _ in range(8):  # re-cast the rare rays whose refined hit fell behind tmin
            if len(todo) == 0:
                break
            O32, D32, dist = _cast_rays(origins, directions, todo, start, tmax, self.center, self.scale)
            res = self._scene.run(O32, D32, dists=dist, output=1)
            prim = np.asarray(res["primID"], dtype=np.int64)
            tfar = np.asarray(res["tfar"], dtype=np.float64)
            redo = _refine_hits(origins, directions, todo, start, tmin, tmax, prim, tfar, self._P0, self.normals,
                                self.scale, CONTINUE_EPSILON * self.scale, t, face)
            todo = redo[start[redo] < tmax[redo]]
        return t, face

    def all_hits(self, origins, directions, *, tmax=np.inf, max_hits=256):
        """Every face hit along each ray, nearest first.

        Returns
        -------
        ray : (h,) int64
            Ray of each hit.
        t : (h,) float64
        face : (h,) int64
            Sorted by (ray, t).
        """
        origins = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        k = len(origins)
        tmax = np.broadcast_to(np.asarray(tmax, dtype=np.float64), (k,))
        rays, ts, faces = [], [], []
        idx = np.arange(k)
        tcur = np.zeros(k)
        for _ in range(max_hits):
            if len(idx) == 0:
                break
            t, f = self.first_hit(origins[idx], directions[idx], tmin=tcur, tmax=tmax[idx])
            hit = f >= 0
            rays.append(idx[hit])
            ts.append(t[hit])
            faces.append(f[hit])
            idx = idx[hit]
            tcur = t[hit] + CONTINUE_EPSILON * self.scale
        else:
            if len(idx):
                raise MeshError(f"{len(idx)} rays crossed more than max_hits={max_hits} faces")
        ray = np.concatenate(rays) if rays else np.zeros(0, np.int64)
        t = np.concatenate(ts) if ts else np.zeros(0)
        face = np.concatenate(faces) if faces else np.zeros(0, np.int64)
        order = np.lexsort((t, ray))
        return ray[order], t[order], face[order]


@numba.njit(cache=True)
def _cast_rays(origins, directions, todo, start, tmax, center, scale):  # pragma: no cover - compiled
    """float32 restart points (recentred), directions and search distances of the rays ``todo``."""
    k = len(todo)
    O32 = np.empty((k, 3), dtype=np.float32)
    D32 = np.empty((k, 3), dtype=np.float32)
    dist = np.empty(k, dtype=np.float32)
    for r in range(k):
        i = todo[r]
        for j in range(3):
            O32[r, j] = origins[i, j] + start[i] * directions[i, j] - center[j]  # float64 restart point
            D32[r, j] = directions[i, j]
        span = tmax[i] - start[i]
        dist[r] = span * (1 + 1e-6) + 1e-6 * scale if np.isfinite(span) else 1e37
    return O32, D32, dist


@numba.njit(cache=True)
def _refine_hits(origins, directions, todo, start, tmin, tmax, prim, tfar, P0, normals, scale, step,
                 t, face):  # pragma: no cover - compiled
    """Refine Embree's float32 hits in float64 on their triangles; fill ``t``/``face``, return rays to re-cast.

    The refined t is the ray–plane intersection, kept unless it disagrees with
    Embree's by more than 1e-3 (of the scale and of t): then the float32 one
    is kept. Hits that land at or before tmin are stepped past and re-cast.
    """
    redo = np.empty(len(todo), dtype=np.int64)
    nr = 0
    for r in range(len(todo)):
        p = prim[r]
        if p < 0:
            continue
        i = todo[r]
        tf32 = start[i] + tfar[r]
        dn = 0.0
        num = 0.0
        for j in range(3):
            dn += directions[i, j] * normals[p, j]
            num += (P0[p, j] - origins[i, j]) * normals[p, j]
        t64 = num / dn if abs(dn) > 1e-12 else tf32
        if not abs(t64 - tf32) <= 1e-3 * scale + 1e-3 * abs(tf32):
            t64 = tf32
        if t64 <= tmin[i]:
            start[i] = max(start[i], tf32) + step
            redo[nr] = i
            nr += 1
        elif t64 <= tmax[i]:
            t[i] = t64
            face[i] = p
    return redo[:nr]
