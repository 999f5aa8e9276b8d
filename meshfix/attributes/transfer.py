"""Carrying attributes from the input's faces to a repaired mesh, through its face map.

A repaired face either comes from an input face (kept whole, or a piece of a split face) or was
added to fill a hole. Given, for every output face, its source face (``face_source``, -1 for an
added face) and the barycentric coordinates of its corners in that source face (``corner_bary``):

- a kept face whose corners are exactly its source's corners (coordinates 0 or 1) copies their
  attributes bit for bit; a piece of a split face interpolates them barycentrically (normals are
  then normalized);
- a face whose orientation was flipped (its corners wind the other way in the source face) gets
  its normals negated;
- the added faces of one patch (connected over edges) take the material and face properties of the
  majority of the kept faces around it; colours and other corner properties are interpolated
  harmonically (uniform-weight Laplace equation over the patch, the values at the vertices it shares
  with kept faces fixed); normals are the output geometry's (area-weighted normals of the added
  faces), blended into the kept faces' normals along the loop where those shade smoothly into the
  fill (within :data:`SMOOTH_ANGLE` of its own normal; a crease, such as a flat-shaded box's side
  against its filled bottom, keeps the fill's own): the difference between the kept and the fill's
  normal at each loop vertex is interpolated harmonically over the patch and added; UVs are interpolated the same way only when all the kept faces around the patch lie in
  one UV chart of the input (a component of faces joined over edges whose two corners have identical
  UVs on both sides) and give each vertex of the loop one UV (no seam crosses it); else the
  patch is left unmapped (NaN UVs) and counted.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from meshfix.attributes.model import Attributes
from meshfix.errors import MeshError


SMOOTH_ANGLE = 60.0
"""Degrees: a kept corner's normal within this angle of the fill's own normal at a loop vertex shades
smoothly into the fill, which blends into it; farther, the loop is a crease and the fill keeps its own."""


class Transfer(NamedTuple):
    """What :func:`transfer_attributes` returns."""

    attributes: Attributes
    """For the output faces."""
    report: dict
    """``carried``, ``kept`` (faces copied bit for bit), ``interpolated`` (pieces of split faces),
    ``flipped``, ``fill`` (``faces``, ``patches``, ``uv_mapped``, ``uv_unmapped`` faces,
    ``color_unset`` corners) and ``dropped`` (``{"attribute", "reason"}``)."""


def transfer_attributes(V_in, F_in, attrs: Attributes, V_out, F_out, face_source, corner_bary) -> Transfer:
    """The attributes of a repaired mesh, from its input's attributes and its face map.

    Parameters
    ----------
    V_in : (n, 3) float64
    F_in : (m_in, 3) int64
        The input mesh, as :func:`meshfix.io.read_mesh` returned it.
    attrs : Attributes
        The input's attributes (for the ``m_in`` faces of ``F_in``).
    V_out : (n', 3) float64
    F_out : (m, 3) int64
        The repaired mesh.
    face_source : (m,) int64 or None
        The input face each output face comes from, -1 for an added face (None: no map, nothing
        is carried).
    corner_bary : (m, 3, 3) float64 or None
        Row ``j`` of face ``f``: the barycentric coordinates of output corner ``j`` in the corners
        of source face ``face_source[f]`` (NaN rows for added faces).

    Returns
    -------
    Transfer
        ``(attributes, report)``.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.cube()
    >>> uv = np.random.default_rng(0).random((len(F), 3, 2))
    >>> bary = np.broadcast_to(np.eye(3), (len(F), 3, 3))
    >>> out, report = transfer_attributes(V, F, Attributes(len(F), uv=uv), V, F, np.arange(len(F)), bary)
    >>> bool(np.array_equal(out.uv, uv)), report["kept"]
    (True, 12)
    """
    V_in = np.asarray(V_in, dtype=np.float64)
    F_in = np.asarray(F_in, dtype=np.int64)
    V_out = np.asarray(V_out, dtype=np.float64)
    F_out = np.asarray(F_out, dtype=np.int64)
    m = len(F_out)
    if attrs.n_faces != len(F_in):
        raise MeshError(f"attrs describe {attrs.n_faces} faces but F_in has {len(F_in)}")
    report = {"carried": [], "kept": 0, "interpolated": 0, "flipped": 0,
              "fill": {"faces": 0, "patches": 0, "uv_mapped": 0, "uv_unmapped": 0, "color_unset": 0},
              "dropped": []}
    if face_source is None:
        return _none(attrs, m, report, "the repair gives no face map")
    src, bary = _check_map(face_source, corner_bary, m, len(F_in))
    kept = src >= 0  # (m,) bool
    if attrs.empty:
        return Transfer(Attributes(m), report)
    if not kept.any():
        return _none(attrs, m, report, "no output face comes from an input face (a grid method makes "
                                       "new faces only)")

    onehot = (bary == 1.0).sum(axis=2) == 1
    onehot &= (bary == 0.0).sum(axis=2) == 2
    copy = kept & onehot.all(axis=1)  # (m,) corners are the source's own
    interp = kept & ~copy
    perm = np.argmax(bary, axis=2)  # (m, 3) source corner of each output corner, where copied
    flipped = kept & _flipped(V_in, F_in, V_out, F_out, src, bary)
    fill = ~kept
    report.update(kept=int(copy.sum()), interpolated=int(interp.sum()), flipped=int(flipped.sum()))

    def corners(A: np.ndarray) -> np.ndarray:
        out = np.full((m, 3, A.shape[-1]), np.nan)
        out[copy] = A[src[copy][:, None], perm[copy]]
        out[interp] = np.einsum("fji,fiw->fjw", bary[interp], A[src[interp]])
        return out

    geometry = _Patches(V_out, F_out, fill)
    report["fill"].update(faces=int(fill.sum()), patches=geometry.n_patches)
    out: dict = {"corner_properties": {}, "face_properties": {}}
    if attrs.normal is not None:
        N = corners(attrs.normal)
        N[interp] /= np.linalg.norm(N[interp], axis=2, keepdims=True)
        N[flipped] *= -1.0
        N[fill] = geometry.blended_normals(N, kept)
        out["normal"] = N
    if attrs.color is not None:
        C = corners(attrs.color)
        C[fill] = geometry.harmonic(C, kept)[0]
        report["fill"]["color_unset"] = int(np.isnan(C[fill]).any(axis=2).sum())
        out["color"] = C
    for name, values in attrs.corner_properties.items():
        P = corners(values[..., None])
        P[fill] = geometry.harmonic(P, kept)[0]
        out["corner_properties"][name] = P[..., 0]
    if attrs.uv is not None:
        UV = corners(attrs.uv)
        chart = uv_charts(F_in, attrs.uv)[np.where(kept, src, 0)]
        chart[~kept] = -1
        mapped = geometry.harmonic_by_chart(UV, kept, chart)
        UV[fill] = mapped
        ok = np.isfinite(mapped).all(axis=(1, 2))
        report["fill"].update(uv_mapped=int(ok.sum()), uv_unmapped=int((~ok).sum()))
        out["uv"] = UV
    if attrs.material is not None:
        mat = np.full(m, -1, dtype=np.int64)
        mat[kept] = attrs.material[src[kept]]
        mat[fill] = geometry.majority(mat, missing=-1)
        out["material"] = mat
        out["materials"] = attrs.materials
    for name, values in attrs.face_properties.items():
        P = np.full(m, np.nan)
        P[kept] = values[src[kept]]
        P[fill] = geometry.majority(P, missing=np.nan)
        out["face_properties"][name] = P
    result = Attributes(m, **out, source=attrs.source)
    report["carried"] = result.names()
    return Transfer(result, report)


def _none(attrs: Attributes, m: int, report: dict, reason: str) -> Transfer:
    report["dropped"] = [{"attribute": n, "reason": reason} for n in attrs.names()]
    return Transfer(Attributes(m, dropped=report["dropped"], source=attrs.source), report)


def _check_map(face_source, corner_bary, m: int, m_in: int) -> tuple[np.ndarray, np.ndarray]:
    src = np.asarray(face_source)
    if src.shape != (m,) or not np.issubdtype(src.dtype, np.integer):
        raise MeshError(f"face_source must be an integer array of shape ({m},), got {src.dtype} {src.shape}")
    src = src.astype(np.int64)
    if m and (src.min() < -1 or src.max() >= m_in):
        raise MeshError(f"face_source must hold input faces in [-1, {m_in}), got {src.min()}..{src.max()}")
    bary = np.asarray(corner_bary, dtype=np.float64) if corner_bary is not None else None
    if bary is None or bary.shape != (m, 3, 3):
        shown = None if bary is None else bary.shape
        raise MeshError(f"corner_bary must have shape ({m}, 3, 3), got {shown}")
    return src, bary


def _flipped(V_in, F_in, V_out, F_out, src, bary) -> np.ndarray:
    """(m,) bool: the output face winds against its source face.

    The signed area of an output face over its source's is det(bary): exact for corners given as
    barycentric coordinates. Where that is 0 or not finite, the face normals decide.
    """
    det = np.zeros(len(src))
    k = src >= 0
    with np.errstate(invalid="ignore"):
        det[k] = np.linalg.det(bary[k]) if k.any() else det[k]
    unsure = k & ~(np.isfinite(det) & (det != 0.0))
    if unsure.any():
        P = V_out[F_out[unsure]]
        Q = V_in[F_in[src[unsure]]]
        n_out = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        n_src = np.cross(Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0])
        det[unsure] = np.einsum("ij,ij->i", n_out, n_src)
    return np.nan_to_num(det) < 0


def _edge_pairs(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of half-edges (``3 * face + corner``, the edge from that corner to the next) on one
    undirected edge; an edge of k faces gives k - 1 pairs, which join all of them."""
    he = F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2)  # (3m, 2)
    key = np.sort(he, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    same = np.flatnonzero((ks[1:] == ks[:-1]).all(axis=1) & (ks[1:, 0] != ks[1:, 1]))
    return order[same], order[same + 1]


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) component labels of the graph on n nodes with edges (a, b)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    return connected_components(g, directed=False)[1]


def uv_charts(F: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(m,) int64 UV chart of each face: faces joined over edges whose two corners have identical
    (bit for bit) UVs on both sides; -1 for faces without UVs.

    Example
    -------
    >>> F = np.array([[0, 1, 2], [2, 1, 3], [2, 3, 4]])
    >>> uv = np.array([[[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 0], [1, 1]], [[5, 5], [6, 6], [5, 6]]], float)
    >>> uv_charts(F, uv).tolist()
    [0, 0, 1]
    """
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    has = np.isfinite(uv).all(axis=(1, 2))
    a, b = _edge_pairs(F)
    fa, ja, fb, jb = a // 3, a % 3, b // 3, b % 3
    ua0, ua1 = uv[fa, ja], uv[fa, (ja + 1) % 3]
    ub0, ub1 = uv[fb, jb], uv[fb, (jb + 1) % 3]
    same_dir = F[fa, ja] == F[fb, jb]  # the two faces list the edge the same way round
    ub_start = np.where(same_dir[:, None], ub0, ub1)
    ub_end = np.where(same_dir[:, None], ub1, ub0)
    join = (ua0 == ub_start).all(axis=1) & (ua1 == ub_end).all(axis=1) & has[fa] & has[fb]
    labels = _components(m, fa[join], fb[join]).astype(np.int64)
    labels[~has] = -1
    return labels


class _Patches:
    """The added faces of a repaired mesh grouped into patches (connected over edges), with the
    kept faces around each and the vertices they share with them."""

    def __init__(self, V: np.ndarray, F: np.ndarray, fill: np.ndarray):
        self.V, self.F, self.fill = V, F, fill
        m = len(F)
        a, b = _edge_pairs(F)
        fa, fb = a // 3, b // 3
        both = fill[fa] & fill[fb]
        labels = _components(m, fa[both], fb[both])
        ids = np.unique(labels[fill])
        self.patch = np.full(m, -1, dtype=np.int64)
        self.patch[fill] = np.searchsorted(ids, labels[fill])
        self.n_patches = len(ids)
        # loop edges: one side added, the other kept -> (patch, kept face) per edge
        cross = fill[fa] != fill[fb]
        f_fill = np.where(fill[fa], fa, fb)[cross]
        f_kept = np.where(fill[fa], fb, fa)[cross]
        self.loop_patch, self.loop_kept = self.patch[f_fill], f_kept

    def normals(self) -> np.ndarray:
        """(k, 3, 3) per-corner normals of the added faces: the area-weighted normals of the added
        faces at each vertex (a face's own normal where they cancel)."""
        from meshfix.geometry import vertex_normals

        Ff = self.F[self.fill]
        P = self.V[Ff]  # (k, 3, 3)
        n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])  # (k, 3), twice the area
        N = vertex_normals(self.V, Ff)[Ff]
        own = np.broadcast_to(n[:, None, :], N.shape)
        N = np.where((N != 0).any(axis=2, keepdims=True), N, own)
        with np.errstate(invalid="ignore", divide="ignore"):
            N = N / np.linalg.norm(N, axis=2, keepdims=True)
        return N

    def blended_normals(self, N: np.ndarray, kept: np.ndarray) -> np.ndarray:
        """(k, 3, 3) unit normals at the corners of the added faces: :meth:`normals`, plus the harmonic
        interpolation over each patch of the difference, at its loop vertices, between the kept
        corners' unit normals (``N`` (m, 3, 3), ``kept`` (m,) bool) and the fill's own (0 where the two
        are more than :data:`SMOOTH_ANGLE` apart), normalized: the kept normals on the loop (their
        mean where they differ), the geometry's where the fill continues the surface smoothly."""
        own = self.normals()  # (k, 3, 3)
        at = np.full((len(self.V), 3), np.nan)
        at[self.F[self.fill].ravel()] = own.reshape(-1, 3)  # the fill's own normal at each of its vertices
        Nk = N[kept]
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = Nk / np.linalg.norm(Nk, axis=2, keepdims=True)
        g = at[self.F[kept]]  # (kk, 3, 3), NaN off the fill
        smooth = np.einsum("kjx,kjx->kj", unit, g) >= np.cos(np.radians(SMOOTH_ANGLE))  # NaN: False
        D = np.full(N.shape, np.nan)
        D[kept] = np.where(np.isfinite(unit).all(axis=2, keepdims=True),
                           np.where(smooth[..., None], unit - g, 0.0), np.nan)
        H, _ = self.harmonic(D, kept)
        out = own + np.nan_to_num(H)
        with np.errstate(invalid="ignore", divide="ignore"):
            out /= np.linalg.norm(out, axis=2, keepdims=True)
        return np.where(np.isfinite(out).all(axis=2, keepdims=True), out, own)

    def harmonic(self, A: np.ndarray, kept: np.ndarray, faces: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(k, 3, w) values at the corners of the added faces (or of ``faces`` among them): at a
        vertex a kept face touches, the mean of its kept corners' values (``kept`` (m,) bool
        selects which kept faces count); inside, the harmonic interpolation of those; NaN where no
        value reaches. And (n,) bool: the vertices where those kept corners disagree (a seam)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.linalg import spsolve

        sel = self.fill if faces is None else faces
        w = A.shape[-1]
        n = len(self.V)
        Fk = self.F[kept]
        Ak = A[kept].reshape(-1, w)
        ok = np.isfinite(Ak).all(axis=1)
        total = np.zeros((n, w))
        count = np.zeros(n)
        np.add.at(total, Fk.ravel()[ok], Ak[ok])
        np.add.at(count, Fk.ravel()[ok], 1.0)
        Fs = self.F[sel]
        verts = np.unique(Fs)
        fixed = count[verts] > 0
        lo = np.full((n, w), np.inf)
        hi = np.full((n, w), -np.inf)
        np.minimum.at(lo, Fk.ravel()[ok], Ak[ok])
        np.maximum.at(hi, Fk.ravel()[ok], Ak[ok])
        vf = verts[fixed]
        disagree = np.zeros(n, dtype=bool)
        disagree[vf] = (lo[vf] != hi[vf]).any(axis=1)
        value = np.full((n, w), np.nan)
        # where the kept corners agree, their value exactly (a mean would round it)
        value[vf] = np.where(lo[vf] == hi[vf], lo[vf], total[vf] / count[vf, None])
        free = verts[~fixed]
        if len(free):
            E = np.unique(np.sort(Fs[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
            E = E[E[:, 0] != E[:, 1]]
            local = np.full(n, -1)
            local[free] = np.arange(len(free))
            # free vertices connected to no fixed one would make the system singular: leave them NaN
            is_free = local >= 0
            ff = is_free[E[:, 0]] & is_free[E[:, 1]]
            comp = _components(len(free), local[E[ff, 0]], local[E[ff, 1]])
            reach = np.zeros(comp.max() + 1, dtype=bool)
            fb = is_free[E[:, 0]] != is_free[E[:, 1]]
            fv = np.where(is_free[E[fb, 0]], E[fb, 0], E[fb, 1])
            reach[comp[local[fv]]] = True
            solve = reach[comp]  # (len(free),)
            idx = np.full(len(free), -1)
            idx[solve] = np.arange(int(solve.sum()))
            k = int(solve.sum())
            if k:
                # uniform Laplacian rows of the solved vertices: deg * x_i - sum_j x_j = 0
                rows, cols, vals = [], [], []
                rhs = np.zeros((k, w))
                deg = np.zeros(k)
                for s, t in ((0, 1), (1, 0)):
                    vi, vj = E[:, s], E[:, t]
                    li = np.where(is_free[vi], idx[np.maximum(local[vi], 0)], -1)
                    use = li >= 0
                    np.add.at(deg, li[use], 1.0)
                    lj = np.where(is_free[vj], idx[np.maximum(local[vj], 0)], -1)
                    inner = use & (lj >= 0)
                    rows.append(li[inner])
                    cols.append(lj[inner])
                    vals.append(-np.ones(int(inner.sum())))
                    outer = use & ~is_free[vj]
                    np.add.at(rhs, li[outer], value[vj[outer]])
                rows.append(np.arange(k))
                cols.append(np.arange(k))
                vals.append(deg)
                L = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(k, k)).tocsc()
                x = spsolve(L, rhs)
                value[free[solve]] = x.reshape(k, w)
        return value[Fs], disagree

    def harmonic_by_chart(self, A: np.ndarray, kept: np.ndarray, chart: np.ndarray) -> np.ndarray:
        """(k, 3, w) values at the corners of the added faces, patch by patch, from the kept faces
        of its one chart (``chart`` (m,) int64 per output face); NaN for a patch whose kept
        neighbours lie in several charts, or in none, or whose loop crosses a seam of its chart
        (a vertex with two UVs)."""
        out = np.full((int(self.fill.sum()), 3, A.shape[-1]), np.nan)
        rank = np.cumsum(self.fill) - 1  # output face -> row of ``out``
        # the chart of each patch: the one of all its loop's kept faces, else -1
        c = chart[self.loop_kept]
        lo = np.full(self.n_patches, np.iinfo(np.int64).max)
        hi = np.full(self.n_patches, -1)
        np.minimum.at(lo, self.loop_patch, c)
        np.maximum.at(hi, self.loop_patch, c)
        patch_chart = np.where((lo == hi) & (hi >= 0), hi, -1)
        face_chart = np.full(len(self.F), -1)
        face_chart[self.fill] = patch_chart[self.patch[self.fill]]
        for ch in np.unique(patch_chart[patch_chart >= 0]):
            faces = face_chart == ch  # the patches of this chart, solved together
            values, disagree = self.harmonic(A, kept & (chart == ch), faces)
            seam = np.zeros(self.n_patches, dtype=bool)
            seam[self.patch[faces][disagree[self.F[faces]].any(axis=1)]] = True
            ok = ~seam[self.patch[faces]]
            out[rank[faces][ok]] = values[ok]
        return out

    def majority(self, values: np.ndarray, *, missing) -> np.ndarray:
        """(k,) per added face: the most common value of the kept faces around its patch (counted
        per loop edge; the smallest among ties; values equal to ``missing`` count only when there is
        nothing else), ``missing`` for a patch with none."""
        per_patch = np.full(self.n_patches, missing, dtype=values.dtype)
        v = values[self.loop_kept]
        real = ~_is_missing(v, missing)
        pairs = np.stack([self.loop_patch[real].astype(np.float64), v[real].astype(np.float64)], axis=1)
        if len(pairs):
            rows, count = np.unique(pairs, axis=0, return_counts=True)
            patch, value = rows[:, 0], rows[:, 1]
            order = np.lexsort((value, -count, patch))  # per patch: most counted, then smallest
            first = order[np.r_[True, patch[order][1:] != patch[order][:-1]]]
            per_patch[patch[first].astype(np.int64)] = value[first].astype(values.dtype)
        return per_patch[self.patch[self.fill]]


def _is_missing(x: np.ndarray, missing) -> np.ndarray:
    return np.isnan(x) if isinstance(missing, float) and np.isnan(missing) else x == missing
