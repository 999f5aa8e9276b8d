"""The direct offset shell of a thin sheet (meshfix.extract.offset_shell, issue 16): where it is embedded
it replaces the convex pieces; where it folds, crosses itself or the sheet is not manifold, the pieces
cover those faces, and the result still certifies within T/2 of the input."""

from __future__ import annotations

import igl
import numpy as np
import pytest

import meshfix
from meshfix import synthetic
from meshfix.extract.offset_shell import offset_shell, vertex_fans
from meshfix.extract.shell_lattice import SNAP
from meshfix.extract.thicken import thicken
from meshfix.geometry import face_areas


def _grid(n, m):
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = (i * (m + 1) + j).ravel()
    return np.r_[np.c_[a, a + m + 1, a + m + 2], np.c_[a, a + m + 2, a + 1]]


def spherical_cap(n=16, opening=np.pi / 4, radius=1.0, center=(0.0, 0.0, 0.0)):
    """A cap of the sphere up to polar angle ``opening``: n rings of 4n faces, a fan at the pole."""
    th, ph = np.meshgrid(np.linspace(0, opening, n + 1)[1:], np.linspace(0, 2 * np.pi, 4 * n + 1)[:-1],
                         indexing="ij")
    P = np.c_[(np.sin(th) * np.cos(ph)).ravel(), (np.sin(th) * np.sin(ph)).ravel(), np.cos(th).ravel()]
    V = radius * np.r_[[[0.0, 0, 1]], P] + center
    m = 4 * n
    k = np.arange(m)
    F = [np.c_[np.zeros(m, np.int64), 1 + k, 1 + (k + 1) % m]]
    for r in range(n - 1):
        a, b = 1 + r * m + k, 1 + r * m + (k + 1) % m
        F += [np.c_[a, a + m, b + m], np.c_[a, b + m, b]]
    return V, np.concatenate(F)


def folded_sheet(n=8, angle=np.radians(30)):
    """Two n x n panels meeting along the y axis at an interior angle ``angle``: on the inner side the
    offsets of the two panels cross (curvature radius 0 at the crease, below T/2)."""
    x, y = np.linspace(-1, 1, 2 * n + 1), np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    tilt = np.pi / 2 - angle / 2
    V = np.c_[X.ravel() * np.cos(tilt), Y.ravel(), np.abs(X.ravel()) * np.sin(tilt)]
    return V, _grid(2 * n, n)


def book(n=6, pages=3):
    """``pages`` flat n x n panels on one spine (the z axis): every spine edge is on ``pages`` faces."""
    z, r = np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1)[1:]
    V, F, count = [np.c_[np.zeros(n + 1), np.zeros(n + 1), z]], [], n + 1
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    for p in range(pages):
        a = 2 * np.pi * p / pages + 0.3
        R, Z = np.meshgrid(r, z, indexing="ij")
        V.append(np.c_[(R * np.cos(a)).ravel(), (R * np.sin(a)).ravel(), Z.ravel()])
        idx = np.r_[np.arange(n + 1), count + np.arange(n * (n + 1))].reshape(n + 1, n + 1)
        c = [idx[i, j].ravel(), idx[i + 1, j].ravel(), idx[i + 1, j + 1].ravel(), idx[i, j + 1].ravel()]
        F.append(np.r_[np.c_[c[0], c[1], c[2]], np.c_[c[0], c[2], c[3]]])
        count += n * (n + 1)
    return np.concatenate(V), np.concatenate(F)


def _samples(V, F, n, rng):
    a = face_areas(V, F)
    f = rng.choice(len(F), n, p=a / a.sum())
    r = rng.random((n, 2))
    r[r.sum(axis=1) > 1] = 1 - r[r.sum(axis=1) > 1]
    P = V[F[f]]
    return P[:, 0] + r[:, :1] * (P[:, 1] - P[:, 0]) + r[:, 1:] * (P[:, 2] - P[:, 0])


def _distance(V, F, Q):
    return np.sqrt(igl.point_mesh_squared_distance(Q, V, F)[0])


def _within_half(r, V, F, T, rng):
    """Hausdorff(output -> input) <= T/2 (1 + 2 SNAP) (the lattice's rounding; measured up to
    1 + 9e-10), on the output's vertices and samples, and every sample of the sheet inside the output
    or within T/2 of it."""
    Q = np.concatenate([r.V, _samples(r.V, r.F, 4000, rng)])
    assert _distance(V, F, Q).max() <= T / 2 * (1 + 2 * SNAP)
    S = _samples(V, F, 4000, rng)
    inside = igl.fast_winding_number(r.V, r.F, S) > 0.5
    assert (inside | (_distance(r.V, r.F, S) <= T / 2 * (1 + 2 * SNAP))).all()


@pytest.mark.parametrize("center", [(0.0, 0.0, 0.0), (1e3, -2e3, 5e2)])
def test_curved_open_patch_is_its_direct_shell_within_auto(center):
    """A spherical cap (1,984 faces, an open sheet): ``auto`` stays exact (no fallback), certified
    with the no-crossing test; no face needs a convex piece; the output is within T/2 of the sheet
    both ways; its volume is the cap's area times T (1%)."""
    V, F = spherical_cap(center=center)
    r = meshfix.repair(V, F, thickness="1%")
    assert r.report["fallback"] is None and r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["no_crossings"]["ok"]
    note = r.report["thin_sheets"]
    assert note["action"] == "thickened"
    assert note["shell"]["direct"]["fallback_faces"] == 0 and note["shell"]["pieces"] == 0
    T = note["thickness"]
    _within_half(r, V, F, T, np.random.default_rng(16))
    P = r.V[r.F]
    volume = np.einsum("ij,ij->i", P[:, 0] - center, np.cross(P[:, 1] - center, P[:, 2] - center)).sum() / 6
    assert abs(volume - face_areas(V, F).sum() * T) <= 0.01 * face_areas(V, F).sum() * T


def test_offset_shell_vertices_within_half_thickness():
    """Every vertex of the direct shell is within T/2 (1 + 2 SNAP) of the sheet (so, by convexity,
    every point of its faces is), and it is closed: each edge on two faces, run both ways."""
    V, F = spherical_cap(n=8, opening=np.pi / 3)
    T = 0.05
    s = offset_shell(V, F, T)
    assert not s.fallback.any()
    assert _distance(V, F, s.V).max() <= T / 2 * (1 + 2 * SNAP) + 1e-15
    H = np.stack([s.F, np.roll(s.F, -1, axis=1)], axis=2).reshape(-1, 2)
    keys = {tuple(h) for h in H.tolist()}
    assert len(keys) == len(H) and all((b, a) in keys for a, b in keys)


def test_fold_tighter_than_half_thickness_falls_back_to_pieces():
    """Two panels at 30 degrees: on the inner side their offsets cross, so the faces near the crease
    get convex pieces (``crossing``); the rest stays direct, and the result certifies within T/2."""
    V, F = folded_sheet()
    r = meshfix.repair(V, F, method="exact", thickness="5%")
    assert r.certified, r.report["certificate"]["failed"]
    shell = r.report["thin_sheets"]["shell"]
    assert shell["direct"]["fallback_why"].get("crossing", 0) > 0 and shell["pieces"] > 0
    assert 0 < shell["direct"]["direct_faces"] < len(F)
    _within_half(r, V, F, r.report["thin_sheets"]["thickness"], np.random.default_rng(17))
    # the shell alone, direct and pieces together, crosses nowhere
    from meshfix.extract.intersections import crossing_pairs

    assert len(crossing_pairs(*thicken(V, F, r.report["thin_sheets"]["thickness"]))) == 0


def test_non_manifold_spine_gets_pieces():
    """Three panels on one spine: the spine's faces are not manifold, so they get convex pieces and
    the pages the direct shell; certified, within T/2."""
    V, F = book()
    E, count = np.unique(np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0, return_counts=True)
    assert count.max() == 3 and (vertex_fans(F, len(V))[np.unique(E[count == 3])] == 3).all()
    r = meshfix.repair(V, F, method="exact", thickness="2%")
    assert r.certified, r.report["certificate"]["failed"]
    direct = r.report["thin_sheets"]["shell"]["direct"]
    assert direct["fallback_why"]["non_manifold"] > 0 and direct["direct_faces"] > 0
    _within_half(r, V, F, r.report["thin_sheets"]["thickness"], np.random.default_rng(18))


def test_bow_tie_sheet_is_joined_at_its_pinch():
    """Two triangles on one vertex (a bow-tie): two fans there; their prisms only touch at it, so its
    cap holds an octahedron and the shell is one closed solid, certified."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [-1, 0, 0.2], [-0.5, -1, 0.2]])
    F = np.array([[0, 1, 2], [0, 3, 4]])
    assert vertex_fans(F, len(V)).tolist() == [2, 1, 1, 1, 1]
    r = meshfix.repair(V, F, method="exact", thickness="2%")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["components"].get("shells", 1) == 1


def bent_sheet(radius=0.05, n_bend=12, n_flat=8, width=6):
    """An L-shaped sheet: a flat panel, a 90 degree bend of the given radius, a second panel (y the
    extrusion direction)."""
    flat = np.linspace(-1, 0, n_flat + 1)
    a = np.linspace(0, np.pi / 2, n_bend + 1)[1:]
    prof = np.r_[np.c_[flat, np.zeros_like(flat)],
                 np.c_[radius * np.sin(a), radius * (1 - np.cos(a))],
                 np.c_[np.full(n_flat, radius), radius + np.linspace(0, 1, n_flat + 1)[1:]]]
    y = np.linspace(0, 1, width + 1)
    V = np.c_[np.repeat(prof[:, 0], width + 1), np.tile(y, len(prof)), np.repeat(prof[:, 1], width + 1)]
    return V, _grid(len(prof) - 1, width)


def test_bend_tighter_than_half_thickness_is_thinned_there():
    """A 90 degree bend of radius 0.05 with T/2 = 0.06: the inner offset folds; the offset is thinned
    at the bend's vertices (no convex piece), and the result certifies within T/2."""
    V, F = bent_sheet()
    r = meshfix.repair(V, F, method="exact", thickness=0.12)
    assert r.certified, r.report["certificate"]["failed"]
    direct = r.report["thin_sheets"]["shell"]["direct"]
    assert direct["fallback_faces"] == 0 and direct["thinned_vertices"] > 0 and direct["min_scale"] < 1
    _within_half(r, V, F, 0.12, np.random.default_rng(19))


def _strip_on(V, row, up):
    """A strip of 2 (k - 1) triangles standing on the vertices ``row`` (sharing them), its far side
    ``row`` moved by ``up`` (k, 3)."""
    k, n = len(row), len(V)
    ring = np.r_[row, n + np.arange(k)]
    strip = [f for i in range(k - 1) for f in ([i, i + 1, k + i + 1], [i, k + i + 1, k + i])]
    return np.vstack([V, V[row] + up]), ring[np.array(strip)]


def box_with_ridge_fin():
    """A subdivided box (192 faces) with a fin on its ridge y = z = 0.5 (8 faces on its 5 vertices
    there), bisecting the ridge's outer angle: the flat wall through the ridge, perpendicular to the
    fin, met the box along the ridge alone (manifold3d's union fused them all the same)."""
    V, F = synthetic.subdivided_box()
    row = np.flatnonzero((np.abs(V[:, 2] - 0.5) < 1e-12) & (np.abs(V[:, 1] - 0.5) < 1e-12))
    row = row[np.argsort(V[row, 0])]
    V2, S = _strip_on(V, row, np.tile([0.0, 0.2, 0.2], (len(row), 1)))
    return V2, np.vstack([F, S]), S


def sphere_with_fin():
    """An icosphere (320 faces) with one triangle on one of its edges, standing straight out (its apex
    1.3 times the edge's midpoint): the flat wall was tangent to the sphere along that edge."""
    V, F = synthetic.icosphere(2)
    a, b = F[0, :2]
    V2 = np.vstack([V, 1.3 * (V[a] + V[b]) / 2])
    S = np.array([[b, a, len(V)]])
    return V2, np.vstack([F, S]), S


@pytest.mark.parametrize("case", [box_with_ridge_fin, sphere_with_fin], ids=["box_ridge", "sphere"])
def test_sheet_attached_along_edges_is_fused_to_the_solid(case):
    """A sheet standing on a solid along a row of the solid's edges: the walls of its shell on those
    edges bulge T/2 into the solid, so the union is one shell (with a flat wall through the edges,
    which only touched the solid along them, the sphere's union kept two); certified, within T/2 of
    the input."""
    V, F, S = case()
    r = meshfix.repair(V, F, method="exact", thickness="2%")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["components"]["shells"] == 1
    note = r.report["thin_sheets"]
    assert note["action"] == "thickened" and note["shell"]["direct"]["attached_edges"] == max(1, len(S) // 2)
    T = note["thickness"]
    Q = np.concatenate([r.V, _samples(r.V, r.F, 4000, np.random.default_rng(21))])
    assert _distance(V, F, Q).max() <= T / 2 * (1 + 2 * SNAP)


def test_attached_edges_bulge_and_free_edges_stay_flat():
    """On a square sheet with one edge attached: the wall's middle vertices there move T/2 along the
    outward co-normal, the free edges keep the sheet's own vertices on their walls, and two triangles
    at each end close the shell: closed, oriented, without crossings, its vertices within T/2."""
    from meshfix.extract.intersections import crossing_pairs

    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    T = 0.1
    flat = offset_shell(V, F, T)
    bulged = offset_shell(V, F, T, attached=np.array([[1, 0]]))
    assert bulged.report["attached_edges"] == 1 and not bulged.fallback.any()
    assert len(bulged.F) == len(flat.F) + 4
    new = sorted({tuple(x) for x in bulged.V.tolist()} - {tuple(x) for x in flat.V.tolist()})
    assert np.abs(np.array(new) - [[0.0, -T / 2, 0.0], [1.0, -T / 2, 0.0]]).max() <= T / 2 * 2 * SNAP
    assert {tuple(x) for x in V.tolist()} <= {tuple(x) for x in bulged.V.tolist()}
    assert _distance(V, F, bulged.V).max() <= T / 2 * (1 + 2 * SNAP)
    H = np.stack([bulged.F, np.roll(bulged.F, -1, axis=1)], axis=2).reshape(-1, 2)
    keys = {tuple(h) for h in H.tolist()}
    assert len(keys) == len(H) and all((b, a) in keys for a, b in keys)
    assert len(crossing_pairs(bulged.V, bulged.F)) == 0


def test_crossings_near_finds_every_crossing_on_the_moved_vertices():
    """The retest after a move (crossings_near) finds every crossing pair of the faces on a moved
    vertex, and only crossing pairs, whatever the faces' sizes (a few small faces moved among
    large ones)."""
    from meshfix.extract.intersections import crossing_pairs
    from meshfix.extract.offset_shell import crossings_near

    V, F = synthetic.overlapping_spheres(offset=0.8, subdivisions=3)
    full = {tuple(sorted(p)) for p in crossing_pairs(V, F).tolist()}
    assert full
    second = np.unique(F[len(F) // 2:])
    for moved in (second, second[::7], second[:1]):
        on = np.isin(F, moved).any(axis=1)
        expected = {p for p in full if on[p[0]] or on[p[1]]}
        got = {tuple(sorted(p)) for p in crossings_near(V, F, moved).tolist()}
        assert expected <= got <= full
    assert not len(crossings_near(V, F, np.zeros(0, np.int64)))
