"""Needle and cap removal on a closed extracted mesh, keeping every vertex where it was.

Moving each marching-cubes vertex to the exact crossing on its grid edge
(:mod:`meshfix.extract.level_crossings`) makes needles where crossings fall near a
grid corner: two vertices on edges that meet at that corner lie a tiny
distance apart, and every triangle using both has a tiny angle (on the holey
bunny at N = 128, 1.2% of the triangles had an angle under 1°, against
0.025% for marching cubes; 95% of them had an edge shorter than h/20, the rest
were caps). SnapMC (Raman and Wenger 2008) avoids them by snapping such
crossings onto the grid corner before the table lookup; that moves the vertex
off the level set by up to the snap distance. Here the needles are removed
afterwards instead, by the two local operations that keep each surviving vertex
at its exact position (on the input surface or the level set):

- **half-edge collapse** of a needle's shortest edge a→b (b stays where it
  is), only if the edge is shorter than ``COLLAPSE_MAX_EDGE``·h, the link
  condition holds (the one-rings of a and b share exactly the two opposite
  vertices, so the result stays a closed 2-manifold), no moved face turns by
  more than ``MAX_TURN_DEGREES`` or degenerates, and every moved face ends
  with a larger smallest angle than the needle's, except faces that still
  have an edge shorter than ``COLLAPSE_MAX_EDGE``·h (a cluster of crossings
  around one corner takes several collapses; such faces are candidates of
  the next pass);
- **edge flip** of a cap's longest edge, only if the new edge is not already
  in the mesh, both new faces keep the side of the old pair, the tetrahedron
  spanned by the four vertices is thinner than ``FLIP_MAX_HEIGHT``·h (so the
  surface moves by less than that) and the smallest angle of the pair grows.

A collapse removes two faces and a flip raises the smallest angle of its
pair, and at most ``ROUNDS`` passes run. Both operations run on a half-edge
table of the closed mesh in one compiled pass, worst needle first; vertices
whose fan is not a single disc (none on certified outputs) are left alone.
Measured on the holey bunny at N = 128: the 2720 faces under 2° (1361 under 1°)
go with 2107 collapses and 35 flips, 3.7% fewer faces, in 0.1–0.2 s (marching
cubes leaves 0.025% under 1°). A wider net (5°) removed more small angles but
moved Chamfer distances up by ~1% on the shared meshes; at 2° they stay within
0.2% of the raw extraction's.
The certificate (:mod:`meshfix.extract.certify`) is checked on the result as
before.
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit

NEEDLE_DEGREES = 2.0
"""Faces whose smallest angle is below this are collapsed or flipped when possible."""

COLLAPSE_MAX_EDGE = 0.25
"""Only edges shorter than this fraction of the cell size are collapsed."""

MAX_TURN_DEGREES = 60.0
"""A collapse is refused when it turns a moved face's normal by more than this."""

FLIP_MAX_HEIGHT = 0.02
"""A flip is refused when the four vertices span a tetrahedron thicker than this fraction of h."""

ROUNDS = 4
"""Most passes over the remaining needles (each pass sees the faces the previous one changed)."""

MAX_RING = 64
"""Fans longer than this are left alone (an implementation bound; MC fans have at most ~12)."""


def remove_needles(V, F, h: float, *, degrees: float = NEEDLE_DEGREES,
                   max_edge: float = COLLAPSE_MAX_EDGE, max_turn: float = MAX_TURN_DEGREES,
                   flip_height: float = FLIP_MAX_HEIGHT, rounds: int = ROUNDS):
    """Collapse needles and flip caps of a closed triangle mesh without moving any vertex.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        A closed, consistently oriented 2-manifold (each edge used by two faces in
        opposite directions); any other input is returned unchanged.
    h : float
        The grid's cell size: the scale of ``max_edge`` and ``flip_height``.
    degrees, max_edge, max_turn, flip_height, rounds
        See the module constants.

    Returns
    -------
    VO : (p, 3) float64
        The surviving vertices, a subset of the rows of V in their order.
    FO : (q, 3) int64
    stats : dict
        ``collapses``, ``flips``, and the faces under ``degrees`` before and after.

    Example
    -------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1e-3, 1e-3, 1e-3]], float)
    >>> F = np.array([[0, 2, 1], [0, 1, 4], [1, 3, 4], [0, 4, 3], [0, 3, 2], [1, 2, 3]])
    >>> VO, FO, st = remove_needles(V, F, 1.0)
    >>> len(FO), st["collapses"]
    (4, 1)
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    stats = {"collapses": 0, "flips": 0, "needles_before": 0, "needles_after": 0, "skipped": ""}
    if len(F) < 6:
        stats["skipped"] = "too few faces"
        return V, F, stats
    opp = _twins(F, len(V))
    if opp is None:
        stats["skipped"] = "not a closed oriented 2-manifold"
        return V, F, stats
    F = F.copy()
    cos_turn = float(np.cos(np.radians(max_turn)))
    min_angle = float(np.radians(degrees))
    alive = np.ones(len(F), bool)
    vhe = np.full(len(V), -1, np.int64)
    vhe[F.reshape(-1)] = np.arange(3 * len(F))  # one outgoing half-edge of each vertex
    frozen = _fans(opp, vhe, np.bincount(F.reshape(-1), minlength=len(V)))
    ang = _needle_angles(V, F, min_angle)  # (m,) radians where under ~min_angle, else inf
    stats["needles_before"] = int((ang < min_angle).sum())
    for _ in range(int(rounds)):
        cand = np.flatnonzero(alive & (ang < min_angle))
        if not len(cand):
            break
        cand = cand[np.argsort(ang[cand], kind="stable")]
        n_col, n_flip = _pass(V, F, opp, vhe, alive, frozen, cand, min_angle, float(max_edge) * h, cos_turn,
                              float(flip_height) * h, int(alive.sum()))
        stats["collapses"] += int(n_col)
        stats["flips"] += int(n_flip)
        if n_col + n_flip == 0:
            break
        ang = _needle_angles(V, F, min_angle)
    ang = _needle_angles(V, F[alive], min_angle)
    stats["needles_after"] = int((ang < min_angle).sum())
    F = F[alive]
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    new = np.cumsum(used) - 1
    return V[used], new[F], stats


@njit(cache=True)
def _min_angles(V, F):  # pragma: no cover - compiled
    """(m,) float64 smallest angle of each face, in radians."""
    out = np.empty(F.shape[0])
    for f in range(F.shape[0]):
        out[f] = _tri(V, F[f, 0], F[f, 1], F[f, 2])[0]
    return out


@njit(cache=True)
def _needle_angles(V, F, min_angle):  # pragma: no cover - compiled
    """(m,) float64: each face's smallest angle (as :func:`_min_angles`, bit for bit) where it may be
    under ``min_angle``, +inf where it certainly is not.

    With L1, L2 the two longest edges and s = |cross|, the smallest angle θ (between them) has
    sin θ = s / (L1 L2) ≤ θ; a face with s² ≥ (1.01 min_angle)² L1² L2² is therefore no needle
    (the 1% margin dwarfs the rounding), with no arctan spent on it.
    """
    out = np.empty(F.shape[0])
    c2 = (1.01 * min_angle) ** 2
    for f in range(F.shape[0]):
        p, q, r = F[f, 0], F[f, 1], F[f, 2]
        ux, uy, uz = V[q, 0] - V[p, 0], V[q, 1] - V[p, 1], V[q, 2] - V[p, 2]
        vx, vy, vz = V[r, 0] - V[p, 0], V[r, 1] - V[p, 1], V[r, 2] - V[p, 2]
        wx, wy, wz = V[r, 0] - V[q, 0], V[r, 1] - V[q, 1], V[r, 2] - V[q, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        a, b, c = ux * ux + uy * uy + uz * uz, vx * vx + vy * vy + vz * vz, wx * wx + wy * wy + wz * wz
        longest2 = a * b * c / min(a, min(b, c)) if min(a, min(b, c)) > 0 else 0.0
        if nx * nx + ny * ny + nz * nz >= c2 * longest2 and longest2 > 0:
            out[f] = np.inf
        else:
            out[f] = _tri(V, p, q, r)[0]
    return out


def _twins(F, n):
    """(3m,) int64 twin of each half-edge 3f + j (F[f, j] → F[f, j+1]), or None when some edge is
    not used exactly twice in opposite directions."""
    opp = _twins_compiled(np.ascontiguousarray(F, np.int64), int(n))
    return None if len(opp) == 1 else opp  # a 1-entry array is the compiled pairing's None


def _twins_reference(F, n):
    """:func:`_twins` by one sort of all half-edge keys (the reference the compiled pairing matches)."""
    src = F.reshape(-1)  # (3m,) origin of half-edge 3f + j
    dst = F[:, [1, 2, 0]].reshape(-1)
    lo, hi = np.minimum(src, dst), np.maximum(src, dst)
    key = lo * np.int64(n) + hi
    order = np.argsort(key, kind="stable")
    k = key[order]
    if len(k) % 2 or not (k[0::2] == k[1::2]).all() or (len(k) > 2 and (k[2::2] == k[1:-1:2]).any()):
        return None
    a, b = order[0::2], order[1::2]
    if not (src[a] == dst[b]).all():
        return None  # two faces use the edge in the same direction
    opp = np.empty(len(src), np.int64)
    opp[a], opp[b] = b, a
    return opp


@njit(cache=True)
def _twins_compiled(F, n):  # pragma: no cover - compiled
    """:func:`_twins_reference` without the global sort: half-edges bucketed by their smaller
    vertex (a counting sort), each bucket sorted by (larger vertex, half-edge), then paired in
    order, exactly as the reference pairs its stably sorted keys. A one-entry array means None."""
    m3 = 3 * F.shape[0]
    src = F.reshape(-1)
    ptr = np.zeros(n + 1, np.int64)
    for h in range(m3):
        d = F[h // 3, (h % 3 + 1) % 3]
        ptr[min(src[h], d) + 1] += 1
    for v in range(n):
        ptr[v + 1] += ptr[v]
    fill = ptr[:-1].copy()
    hk = np.empty(m3, np.int64)  # larger vertex
    hh = np.empty(m3, np.int64)  # half-edge
    for h in range(m3):  # increasing h: each bucket starts sorted by half-edge
        d = F[h // 3, (h % 3 + 1) % 3]
        lo = min(src[h], d)
        hk[fill[lo]] = max(src[h], d)
        hh[fill[lo]] = h
        fill[lo] += 1
    opp = np.empty(m3, np.int64)
    bad = np.full(1, -2, np.int64)
    if m3 == 0:
        return opp
    for v in range(n):
        s, e = ptr[v], ptr[v + 1]
        for i in range(s + 1, e):  # stable insertion sort by larger vertex
            x, y = hk[i], hh[i]
            k = i - 1
            while k >= s and hk[k] > x:
                hk[k + 1], hh[k + 1] = hk[k], hh[k]
                k -= 1
            hk[k + 1], hh[k + 1] = x, y
        if (e - s) % 2:
            return bad
        for i in range(s, e, 2):
            if hk[i] != hk[i + 1] or (i + 2 < e and hk[i + 2] == hk[i + 1]):
                return bad
            a, b = hh[i], hh[i + 1]
            if src[a] != F[b // 3, (b % 3 + 1) % 3]:
                return bad  # two faces use the edge in the same direction
            opp[a], opp[b] = b, a
    return opp


@njit(cache=True)
def _tri(V, p, q, r):  # pragma: no cover - compiled
    """Smallest angle of triangle (p, q, r) and its normal (cross product)."""
    ux, uy, uz = V[q, 0] - V[p, 0], V[q, 1] - V[p, 1], V[q, 2] - V[p, 2]
    vx, vy, vz = V[r, 0] - V[p, 0], V[r, 1] - V[p, 1], V[r, 2] - V[p, 2]
    wx, wy, wz = V[r, 0] - V[q, 0], V[r, 1] - V[q, 1], V[r, 2] - V[q, 2]
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    s = np.sqrt(nx * nx + ny * ny + nz * nz)  # |cross| is the same at every corner
    a0 = np.arctan2(s, ux * vx + uy * vy + uz * vz)
    a1 = np.arctan2(s, -(ux * wx + uy * wy + uz * wz))
    a2 = np.arctan2(s, vx * wx + vy * wy + vz * wz)
    return min(a0, min(a1, a2)), nx, ny, nz


@njit(cache=True)
def _org(F, he):  # pragma: no cover - compiled
    return F[he // 3, he % 3]


@njit(cache=True)
def _dst(F, he):  # pragma: no cover - compiled
    return F[he // 3, (he % 3 + 1) % 3]


@njit(cache=True)
def _nxt(he):  # pragma: no cover - compiled
    return he - he % 3 + (he % 3 + 1) % 3


@njit(cache=True)
def _prv(he):  # pragma: no cover - compiled
    return he - he % 3 + (he % 3 + 2) % 3


@njit(cache=True)
def _ring(he0, opp, out):  # pragma: no cover - compiled
    """Outgoing half-edges around the origin of he0 into ``out``; their count, or −1 if too long."""
    n = 0
    he = he0
    while True:
        if n >= out.shape[0]:
            return -1
        out[n] = he
        n += 1
        he = opp[_prv(he)]
        if he == he0:
            return n


@njit(cache=True)
def _collapse_score(V, F, opp, h, ring_a, na, ring_b, nb, cos_turn, max_edge):  # pragma: no cover - compiled
    """Smallest angle of the faces moved by collapsing a = org(h) into b = dst(h), or −1 if refused.

    Moved faces that keep an edge shorter than ``max_edge`` (a cluster of crossings around one
    grid corner takes several collapses) do not count, as long as they do not degenerate."""
    a = _org(F, h)
    b = _dst(F, h)
    f1 = h // 3
    f2 = opp[h] // 3
    # link condition: the rings of a and b share exactly the two opposite vertices
    common = 0
    for i in range(na):
        x = _dst(F, ring_a[i])
        for j in range(nb):
            if _dst(F, ring_b[j]) == x:
                common += 1
                break
    if common != 2:
        return -1.0
    worst = np.inf
    for i in range(na):
        he = ring_a[i]
        g = he // 3
        if g == f1 or g == f2:
            continue
        p, q, r = F[g, 0], F[g, 1], F[g, 2]
        _, ox, oy, oz = _tri(V, p, q, r)
        p = b if p == a else p
        q = b if q == a else q
        r = b if r == a else r
        ang, nx, ny, nz = _tri(V, p, q, r)
        dot = ox * nx + oy * ny + oz * nz
        ln = np.sqrt((ox * ox + oy * oy + oz * oz) * (nx * nx + ny * ny + nz * nz))
        if not (ln > 0.0) or dot <= cos_turn * ln:
            return -1.0
        if _shortest(V, p, q, r) >= max_edge:
            worst = min(worst, ang)
    return worst


@njit(cache=True)
def _shortest(V, p, q, r):  # pragma: no cover - compiled
    s = np.inf
    for u, v in ((p, q), (q, r), (r, p)):
        dx, dy, dz = V[v, 0] - V[u, 0], V[v, 1] - V[u, 1], V[v, 2] - V[u, 2]
        s = min(s, dx * dx + dy * dy + dz * dz)
    return np.sqrt(s)


@njit(cache=True)
def _collapse(F, opp, vhe, alive, h, ring_a, na):  # pragma: no cover - compiled
    """Collapse a = org(h) into b = dst(h): faces of h and its twin go, twins are re-paired."""
    a = _org(F, h)
    b = _dst(F, h)
    t = opp[h]
    f1, f2 = h // 3, t // 3
    c = _dst(F, _nxt(h))
    d = _dst(F, _nxt(t))
    x, y = opp[_nxt(h)], opp[_prv(h)]  # c→b and a→c
    u, w = opp[_nxt(t)], opp[_prv(t)]  # d→a and b→d
    for i in range(na):
        he = ring_a[i]
        g = he // 3
        if g != f1 and g != f2:
            F[g, he % 3] = b
    opp[x], opp[y] = y, x
    opp[u], opp[w] = w, u
    vhe[b], vhe[c], vhe[d] = y, x, u
    vhe[a] = -1
    alive[f1] = False
    alive[f2] = False


@njit(cache=True)
def _try_flip(V, F, opp, vhe, frozen, h, max_height, ring):  # pragma: no cover - compiled
    """Flip the edge of half-edge h if that raises the pair's smallest angle; True if flipped."""
    t = opp[h]
    f1, f2 = h // 3, t // 3
    a, b = _org(F, h), _dst(F, h)
    c, d = _dst(F, _nxt(h)), _dst(F, _nxt(t))
    if c == d or frozen[a] or frozen[b] or frozen[c] or frozen[d]:
        return False
    n = _ring(vhe[c], opp, ring)
    if n < 0:
        return False
    for i in range(n):
        if _dst(F, ring[i]) == d:
            return False  # the new edge exists already
    na = _ring(vhe[a], opp, ring)
    nb = _ring(vhe[b], opp, ring)
    if na <= 3 or nb <= 3:
        return False
    o1, m1x, m1y, m1z = _tri(V, a, b, c)
    o2, m2x, m2y, m2z = _tri(V, b, a, d)
    n1, p1x, p1y, p1z = _tri(V, c, a, d)
    n2, p2x, p2y, p2z = _tri(V, d, b, c)
    if min(n1, n2) <= min(o1, o2):
        return False
    sx, sy, sz = m1x + m2x, m1y + m2y, m1z + m2z
    if p1x * sx + p1y * sy + p1z * sz <= 0.0 or p2x * sx + p2y * sy + p2z * sz <= 0.0:
        return False
    # thickness of the tetrahedron abcd: |det| / the largest |cross| of its faces
    ex, ey, ez = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
    fx, fy, fz = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
    gx, gy, gz = V[d, 0] - V[a, 0], V[d, 1] - V[a, 1], V[d, 2] - V[a, 2]
    det = abs(ex * (fy * gz - fz * gy) - ey * (fx * gz - fz * gx) + ez * (fx * gy - fy * gx))
    big = max(max(m1x * m1x + m1y * m1y + m1z * m1z, m2x * m2x + m2y * m2y + m2z * m2z),
              max(p1x * p1x + p1y * p1y + p1z * p1z, p2x * p2x + p2y * p2y + p2z * p2z))
    big = np.sqrt(big)
    if not (big > 0.0) or det > max_height * big:
        return False
    o_bc, o_ca = opp[_nxt(h)], opp[_prv(h)]
    o_ad, o_db = opp[_nxt(t)], opp[_prv(t)]
    F[f1, 0], F[f1, 1], F[f1, 2] = c, a, d
    F[f2, 0], F[f2, 1], F[f2, 2] = d, b, c
    e1, e2 = 3 * f1, 3 * f2
    for he, tw in ((e1, o_ca), (e1 + 1, o_ad), (e2, o_db), (e2 + 1, o_bc)):
        opp[he] = tw
        opp[tw] = he
    opp[e1 + 2] = e2 + 2
    opp[e2 + 2] = e1 + 2
    vhe[a], vhe[b], vhe[c], vhe[d] = e1 + 1, e2 + 1, e1, e2
    return True


@njit(cache=True)
def _fans(opp, vhe, deg):  # pragma: no cover - compiled
    """Vertices whose fan is not one disc through all their faces (or is too long)."""
    ring = np.empty(MAX_RING, np.int64)
    frozen = np.zeros(vhe.shape[0], np.bool_)
    for v in range(vhe.shape[0]):
        if vhe[v] >= 0 and _ring(vhe[v], opp, ring) != deg[v]:
            frozen[v] = True
    return frozen


@njit(cache=True)
def _pass(V, F, opp, vhe, alive, frozen, cand, min_angle, max_edge, cos_turn, max_height, live):  # pragma: no cover
    """One pass over the needle faces ``cand`` (worst first); returns (collapses, flips)."""
    ring_a = np.empty(MAX_RING, np.int64)
    ring_b = np.empty(MAX_RING, np.int64)
    scratch = np.empty(MAX_RING, np.int64)
    n_col = 0
    n_flip = 0
    for f in cand:
        if not alive[f] or live <= 4:
            continue
        cur = _tri(V, F[f, 0], F[f, 1], F[f, 2])[0]
        if cur >= min_angle:
            continue
        # its shortest and longest edges, as half-edges of f
        hs, hl = 3 * f, 3 * f
        ls, ll = np.inf, -1.0
        for j in range(3):
            p, q = F[f, j], F[f, (j + 1) % 3]
            dx, dy, dz = V[q, 0] - V[p, 0], V[q, 1] - V[p, 1], V[q, 2] - V[p, 2]
            L = dx * dx + dy * dy + dz * dz
            if L < ls:
                ls, hs = L, 3 * f + j
            if L > ll:
                ll, hl = L, 3 * f + j
        if np.sqrt(ls) < max_edge and not (frozen[_org(F, hs)] or frozen[_dst(F, hs)]):
            na = _ring(hs, opp, ring_a)
            nb = _ring(opp[hs], opp, ring_b)
            if na > 0 and nb > 0:
                s_ab = _collapse_score(V, F, opp, hs, ring_a, na, ring_b, nb, cos_turn, max_edge)
                s_ba = _collapse_score(V, F, opp, opp[hs], ring_b, nb, ring_a, na, cos_turn, max_edge)
                if max(s_ab, s_ba) > cur:
                    if s_ab >= s_ba:
                        _collapse(F, opp, vhe, alive, hs, ring_a, na)
                    else:
                        _collapse(F, opp, vhe, alive, opp[hs], ring_b, nb)
                    live -= 2
                    n_col += 1
                    continue
        if _try_flip(V, F, opp, vhe, frozen, hl, max_height, scratch):
            n_flip += 1
    return n_col, n_flip
