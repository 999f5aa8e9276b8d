"""Sparse extraction: active cells, scanline labels and exact crossings against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract import active as act
from meshfix.extract.certify import certify
from meshfix.extract.grid import make_grid
from meshfix.extract.mc import dense_bytes, marching_cubes_dense
from meshfix.extract.sparse import extract_sparse
from meshfix.winding import boundary, singular_edges, winding_number
from meshfix.winding.orient import orient
from tests.winding.test_fill_cracks import cracked_sphere


def _mesh(name):
    V, F = {
        "holey": synthetic.with_holes(*synthetic.icosphere(3)),
        "open_cube": (lambda V, F: (V, F[~(V[F][:, :, 2] == 0.5).all(axis=1)]))(*synthetic.cube()),
        "overlap": synthetic.overlapping_spheres(subdivisions=2),
        "torus_holes": synthetic.with_holes(*synthetic.torus(), n_holes=2, radius=0.3),
        "cracked": cracked_sphere(),  # 2 holes and ~60 T-junction cracks
        "cracked_slivers": cracked_sphere(offset=1e-6),
        "many_holes": synthetic.with_holes(*synthetic.icosphere(3), n_holes=12, radius=0.15),
    }[name]
    return V, orient(V, F).F


def test_grid_contains_mesh_with_padding():
    """The grid covers the bbox with >= 2 empty cells on every side, h = longest side / N."""
    V, _ = synthetic.torus()
    g = make_grid(V, 40)
    assert g.h == pytest.approx((V.max(0) - V.min(0)).max() / 40)
    assert (g.origin < V.min(0) - 2 * g.h).all()
    assert (g.origin + g.shape * g.h > V.max(0) + 2 * g.h).all()
    ijk = np.array([[1, 2, 3], [4, 0, 7]])
    assert np.array_equal(g.cell_ijk(g.cell_index(ijk)), ijk)
    assert np.array_equal(g.corner_ijk(g.corner_index(ijk)), ijk)


def test_face_cells_match_brute_force():
    """The column walk finds exactly the cells the triangle-box test accepts over the whole bbox."""
    V, F = synthetic.icosphere(1)
    V = V @ np.array([[0.9, 0.3, 0.1], [-0.2, 1.1, 0.2], [0.1, -0.3, 0.8]])  # skewed, big faces
    g = make_grid(V, 12)
    face, cell = act.face_cells(V, F, g)
    got = set(zip(face.tolist(), cell.tolist()))
    T = np.ascontiguousarray(V[F])
    e = 0.5 * g.h * (1 + act.BOX_INFLATE)
    want = set()
    for c in range(g.n_cells):
        ctr = g.origin + (g.cell_ijk(c) + 0.5) * g.h
        for t in range(len(F)):
            if act._tri_box(T, t, ctr[0], ctr[1], ctr[2], e):
                want.add((t, c))
    assert got == want


@pytest.mark.parametrize("name", ["holey", "open_cube", "torus_holes", "cracked", "cracked_slivers"])
def test_fill_certificate_against_sampling(name):
    """No cell the certificate clears holds a point where the fill surface passes (Ω ≡ 2π): checked
    by sampling Ω on a fine lattice in every cleared cell next to an uncleared one and looking for
    a change of side of 2π without crossing 0 (mod 4π)."""
    _check_fill_certificate(*_mesh(name))


@pytest.mark.parametrize("name", ["torus_holes", "many_holes"])
def test_far_field_certificate_against_sampling(name, monkeypatch):
    """With the near/far pass forced on every level (exact near clusters, certified far dipoles),
    the certificate still clears no cell the fill passes through, the pass does clear blocks, and
    the extraction stays certified with labels equal to libigl's exact winding number."""
    monkeypatch.setattr(act, "FAR_FIELD_MAX_NEAR", 2.0)
    V, F = _mesh(name)
    stats = _check_fill_certificate(V, F)
    assert stats["far_field_levels"] == stats["levels"] and stats["cleared_far_field"] > 0
    g = make_grid(V, 20)
    from meshfix.extract import sparse

    captured = {}
    real = sparse.scanline_labels

    def spy(V_, F_, grid, corners, *args):
        W, st_ = real(V_, F_, grid, corners, *args)
        captured.update(W=W, corners=corners)
        return W, st_

    monkeypatch.setattr(sparse, "scanline_labels", spy)
    VS, FS, st = extract_sparse(V, F, g)
    assert certify(VS, FS)["ok"]
    assert st["fill_certificate"]["cleared_far_field"] > 0
    exact = winding_number(V, F, g.corner_position(g.corner_ijk(captured["corners"])), method="exact")
    assert np.array_equal(captured["W"] > 0.5, exact > 0.5)


def _check_fill_certificate(V, F):
    g = make_grid(V, 16)
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    fills, stats = act.fill_cells(b, g)
    flagged = np.zeros(g.n_cells, bool)
    flagged[fills] = True
    # sample every cell on a 5³ lattice; the fill passes between two neighbouring samples when
    # Ω - 2π changes sign between them by less than π (not across the cut at 0 ≡ 4π)
    s = np.linspace(0.0, 1.0, 5)
    off = np.stack(np.meshgrid(s, s, s, indexing="ij"), -1).reshape(-1, 3)
    cells = np.arange(g.n_cells)
    P = (g.origin + (g.cell_ijk(cells)[:, None, :] + off[None]) * g.h).reshape(-1, 3)
    om = b.solid_angle(P).reshape(len(cells), 5, 5, 5) - 2 * np.pi
    crosses = np.zeros(len(cells), bool)
    for ax in (1, 2, 3):
        a = np.take(om, range(4), axis=ax)
        c = np.take(om, range(1, 5), axis=ax)
        hit = (np.sign(a) != np.sign(c)) & (np.abs(a - c) < np.pi)
        crosses |= hit.reshape(len(cells), -1).any(axis=1)
    assert crosses.sum() > 10
    assert flagged[crosses].all()
    return stats


@pytest.mark.parametrize("name", ["holey", "open_cube", "overlap", "torus_holes", "cracked", "cracked_slivers"])
def test_scanline_labels_match_exact_winding(name):
    """Every corner label from scanline counting equals w > 1/2 from libigl's exact sum."""
    V, F = _mesh(name)
    g = make_grid(V, 20)
    from meshfix.extract import sparse

    captured = {}
    real = sparse.scanline_labels

    def spy(V_, F_, grid, corners, *args):
        W, st = real(V_, F_, grid, corners, *args)
        captured.update(W=W, corners=corners)
        return W, st

    sparse.scanline_labels = spy
    try:
        extract_sparse(V, F, g)
    finally:
        sparse.scanline_labels = real
    Q = g.corner_position(g.corner_ijk(captured["corners"]))
    exact = winding_number(V, F, Q, method="exact")
    assert np.array_equal(captured["W"] > 0.5, exact > 0.5)


@pytest.mark.parametrize("name", ["holey", "open_cube", "overlap", "torus_holes", "cracked", "cracked_slivers"])
def test_same_topology_as_dense_mc(name):
    """Before needle removal, sparse output has the same number of faces as dense marching cubes on
    the same grid (same labels wherever the surface is); after it, the same shells and Euler
    characteristic (collapses and flips keep the topology). All three are certified."""
    V, F = _mesh(name)
    g = make_grid(V, 24)
    VS, FS, stats = extract_sparse(V, F, g, needles=False)
    VD, FD, _ = marching_cubes_dense(V, F, g)
    VN, FN, nstats = extract_sparse(V, F, g)
    cd, cn = certify(VD, FD), certify(VN, FN)
    assert certify(VS, FS)["ok"] and cd["ok"] and cn["ok"]
    assert len(FS) == len(FD)
    assert stats["active_cells"] < g.n_cells
    assert cn["checks"]["components"]["shells"] == cd["checks"]["components"]["shells"]
    assert len(np.unique(FN)) - len(FN) // 2 == len(np.unique(FD)) - len(FD) // 2  # χ = V − F/2
    assert len(FN) == len(FS) - 2 * nstats["needles"]["collapses"]


def test_fill_vertices_on_fill_surface():
    """Vertices off the input faces sit on the fill: Ω = 2π to 1e-9 (apart from ambiguous edges)."""
    import igl

    V, F = _mesh("holey")
    g = make_grid(V, 32)
    VS, _, stats = extract_sparse(V, F, g)
    d = np.sqrt(igl.point_mesh_squared_distance(VS, V, F)[0])
    off = d > 2e-3 * g.h
    E, m = singular_edges(F)
    err = np.abs(boundary(V, E, m).solid_angle(VS[off]) - 2 * np.pi)
    assert off.sum() > 50
    assert (err > 1e-9).sum() <= stats["ambiguous_edges"]


@pytest.mark.slow
def test_no_dense_allocation():
    """Peak memory of the sparse extraction grows like the surface: doubling N multiplies it by
    well under 8 (the volume's factor), and at N = 192 it is a fraction of the dense grid's arrays."""
    import tracemalloc

    V, F = synthetic.with_holes(*synthetic.icosphere(4), n_holes=3, radius=0.1)
    peaks = []
    for n in (96, 192):
        g = make_grid(V, n)
        tracemalloc.start()
        extract_sparse(V, F, g)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] / peaks[0] < 5.5
    assert peaks[1] < dense_bytes(g) / 2


def test_corner_points_equal_corner_position():
    """Grid.corner_points(index) is bitwise corner_position(corner_ijk(index)), for any corner."""
    V, _ = synthetic.torus()
    g = make_grid(V * 7.3 + 1e3, 37)
    idx = np.random.default_rng(0).integers(0, g.n_corners, 5000)
    idx[:2] = [0, g.n_corners - 1]
    np.testing.assert_array_equal(g.corner_points(idx), g.corner_position(g.corner_ijk(idx)))
    assert g.corner_points(np.zeros(0, np.int64)).shape == (0, 3)
