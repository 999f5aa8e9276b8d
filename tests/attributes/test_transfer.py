"""transfer_attributes on hand-built face maps: copies are bit for bit, split pieces interpolate
exactly, flipped faces negate normals, fill patches take the majority material and harmonic
colours, and UVs only from one chart."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import repair, synthetic
from meshfix.attributes import Attributes, Material, transfer_attributes, uv_charts
from meshfix.attributes.transfer import SMOOTH_ANGLE
from meshfix.errors import MeshError

EYE = np.eye(3)


def affine(P, rng, width):
    """A random affine function of position, (..., 3) -> (..., width)."""
    A, b = rng.normal(size=(3, width)), rng.normal(size=width)
    return P @ A + b, (A, b)


def identity_map(m):
    return np.arange(m), np.broadcast_to(EYE, (m, 3, 3)).copy()


def grid(n=8, kept_ring=2, hole=None):
    """A flat n x n vertex grid in [0, 1]^2 (z = 0) with every cell split on the same diagonal;
    the faces within ``kept_ring`` cells of the border are the input, the rest a fill patch (or
    the cells (i, j) where ``hole(i, j)``)."""
    x = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(n * n)], axis=1)
    F, inner = [], []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            ring = min(i, j, n - 2 - i, n - 2 - j) < kept_ring if hole is None else not hole(i, j)
            F += [[a, b, c], [a, c, d]]
            inner += [not ring, not ring]
    F = np.array(F, dtype=np.int64)
    fill = np.array(inner)
    src = np.full(len(F), -1)
    src[~fill] = np.arange(int((~fill).sum()))
    bary = np.full((len(F), 3, 3), np.nan)
    bary[~fill] = EYE
    return V, F, fill, src, bary


def test_identity_copies_bit_for_bit_in_any_face_order(rng):
    """Output faces in another order, each with its corners rotated, copy their source corners'
    UVs, normals and colours bit for bit (coordinates exactly 0 or 1)."""
    V, F = synthetic.cube()
    m = len(F)
    attrs = Attributes(m, uv=rng.random((m, 3, 2)), normal=rng.normal(size=(m, 3, 3)),
                       color=rng.random((m, 3, 4)), material=rng.integers(0, 2, m),
                       materials=[Material("a"), Material("b")])
    order = rng.permutation(m)
    shift = rng.integers(0, 3, m)
    rot = (np.arange(3)[None, :] + shift[:, None]) % 3  # (m, 3) source corner of each output corner
    F_out = F[order][np.arange(m)[:, None], rot]
    bary = EYE[rot]
    out, report = transfer_attributes(V, F, attrs, V, F_out, order, bary)
    for name in ("uv", "normal", "color"):
        expect = getattr(attrs, name)[order][np.arange(m)[:, None], rot]
        assert getattr(out, name).tobytes() == expect.tobytes()
    np.testing.assert_array_equal(out.material, attrs.material[order])
    assert report["kept"] == m and report["interpolated"] == report["flipped"] == 0


def test_split_face_interpolates_an_affine_colour_exactly(rng):
    """Face 0 split into three pieces at a random interior point: the pieces' corner colours match
    the affine function of their positions to 1e-12, the other faces copy bit for bit."""
    V, F = synthetic.cube(size=3.0, center=(1e2, -50.0, 7.0))
    m = len(F)
    color, coeffs = affine(V[F], rng, 4)
    attrs = Attributes(m, color=color)
    w = rng.dirichlet(np.ones(3))
    c = w @ V[F[0]]
    V_out = np.vstack([V, c])
    ci = len(V)
    a, b, d = F[0]
    F_out = np.vstack([[[a, b, ci], [b, d, ci], [d, a, ci]], F[1:]])
    src = np.r_[0, 0, 0, np.arange(1, m)]
    bary = np.broadcast_to(EYE, (len(F_out), 3, 3)).copy()
    bary[0] = [EYE[0], EYE[1], w]
    bary[1] = [EYE[1], EYE[2], w]
    bary[2] = [EYE[2], EYE[0], w]
    out, report = transfer_attributes(V, F, attrs, V_out, F_out, src, bary)
    A, b = coeffs
    expect = V_out[F_out].reshape(-1, 3) @ A + b
    assert np.abs(out.color.reshape(-1, 4) - expect).max() <= 1e-12 * np.abs(expect).max()
    assert out.color[3:].tobytes() == color[1:].tobytes()
    assert report["interpolated"] == 3 and report["kept"] == m - 1


def test_flipped_faces_negate_their_normals(rng):
    """Faces whose corners were reversed (coordinates a reversed identity) get the negated normals
    of the matching source corners; their UVs are copied unchanged; the rest are untouched."""
    V, F = synthetic.cube()
    m = len(F)
    attrs = Attributes(m, uv=rng.random((m, 3, 2)), normal=rng.normal(size=(m, 3, 3)))
    flip = np.zeros(m, dtype=bool)
    flip[[1, 4, 7]] = True
    F_out = np.where(flip[:, None], F[:, ::-1], F)
    src, bary = identity_map(m)
    bary[flip] = EYE[::-1]
    out, report = transfer_attributes(V, F, attrs, V, F_out, src, bary)
    np.testing.assert_array_equal(out.normal[flip], -attrs.normal[flip][:, ::-1])
    np.testing.assert_array_equal(out.normal[~flip], attrs.normal[~flip])
    np.testing.assert_array_equal(out.uv[flip], attrs.uv[flip][:, ::-1])
    assert report["flipped"] == 3 and report["kept"] == m


def test_flip_by_geometry_when_coordinates_are_degenerate(rng):
    """A piece with degenerate coordinates (det 0) is judged by its normal against the source's."""
    V, F = synthetic.cube()
    m = len(F)
    attrs = Attributes(m, normal=np.repeat(np.eye(3)[[0]], 3 * m, axis=0).reshape(m, 3, 3))
    src, bary = identity_map(m)
    bary[0] = [EYE[0], EYE[0], EYE[1]]  # collapsed in the source; its own geometry is reversed
    F_out = F.copy()
    F_out[0] = F[0, ::-1]
    out, report = transfer_attributes(V, F, attrs, V, F_out, src, bary)
    assert report["flipped"] == 1
    assert np.all(out.normal[0][:, 0] == -1.0) and np.all(out.normal[1:][..., 0] == 1.0)


def test_fill_patch_takes_majority_material_and_harmonic_colours(rng):
    """A fill patch inside a grid: every fill face gets the material of most kept faces around it;
    an affine colour on the kept faces is reproduced exactly inside (the uniform Laplacian of a
    regular grid is exact on affine functions); a random colour on the loop gives values that are
    the mean of their neighbours inside and stay within the loop's range."""
    V, F, fill, src, bary = grid(9)
    F_in = F[~fill]
    m_in = len(F_in)
    # majority: 'b' on all kept faces but a few around the loop
    mat = np.ones(m_in, dtype=np.int64)
    mat[:5] = 0
    color, _ = affine(V[F_in], rng, 4)
    attrs = Attributes(m_in, color=color, material=mat, materials=[Material("a"), Material("b")],
                       face_properties={"flags": np.where(mat == 1, 7.0, 3.0)})
    out, report = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    assert np.all(out.material[fill] == 1)
    assert np.all(out.face_properties["flags"][fill] == 7.0)
    A = np.linalg.lstsq(np.c_[V[F_in].reshape(-1, 3)[:, :2], np.ones(3 * m_in)], color.reshape(-1, 4), rcond=None)[0]
    expect = np.c_[V[F[fill]].reshape(-1, 3)[:, :2], np.ones(3 * int(fill.sum()))] @ A
    assert np.abs(out.color[fill].reshape(-1, 4) - expect).max() <= 1e-12
    assert report["fill"]["faces"] == int(fill.sum()) and report["fill"]["patches"] == 1
    assert report["fill"]["color_unset"] == 0
    # a random colour per vertex on the loop: the discrete mean-value property inside
    vcol = rng.random((len(V), 4))
    attrs = Attributes(m_in, color=vcol[F_in])
    out, _ = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    value = np.full((len(V), 4), np.nan)
    value[F[fill]] = out.color[fill]
    loop = np.intersect1d(F[fill], F_in)
    inside = np.setdiff1d(F[fill], F_in)
    assert len(inside) > 4
    np.testing.assert_array_equal(value[loop], vcol[loop])
    E = np.unique(np.sort(F[fill][:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1), axis=0)
    for v in inside:
        nbrs = np.r_[E[E[:, 0] == v, 1], E[E[:, 1] == v, 0]]
        np.testing.assert_allclose(value[v], value[nbrs].mean(axis=0), atol=1e-12)
    assert value[inside].min() >= vcol[loop].min() and value[inside].max() <= vcol[loop].max()


def test_fill_normals_keep_their_own_across_a_crease(rng):
    """Kept normals more than SMOOTH_ANGLE from a flat patch's (a crease, as a box's side against its
    filled bottom): the fill faces keep the patch's unit normal at every corner."""
    V, F, fill, src, bary = grid(7)
    F_in = F[~fill]
    tilt = np.radians(rng.uniform(SMOOTH_ANGLE + 5, 180, (len(F_in), 3)))
    turn = rng.uniform(0, 2 * np.pi, (len(F_in), 3))
    normal = np.stack([np.sin(tilt) * np.cos(turn), np.sin(tilt) * np.sin(turn), np.cos(tilt)], axis=-1)
    attrs = Attributes(len(F_in), normal=2.0 * normal)
    out, _ = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    np.testing.assert_allclose(out.normal[fill].reshape(-1, 3), np.tile([0.0, 0.0, 1.0], (3 * int(fill.sum()), 1)),
                               atol=1e-15)


def test_fill_normals_blend_into_smooth_kept_normals():
    """Kept faces shaded as a dome (unit normals (x - 1/2, y - 1/2, 2), within SMOOTH_ANGLE of the flat
    patch's): the fill's corners on the loop take the kept normals, the others turn from the loop's
    towards the patch's own normal, harmonically (the centre, by symmetry, exactly (0, 0, 1)), all of
    unit length."""
    V, F, fill, src, bary = grid(9)
    F_in = F[~fill]
    dome = np.c_[V[:, :2] - 0.5, np.full(len(V), 2.0)]
    dome /= np.linalg.norm(dome, axis=1, keepdims=True)
    out, _ = transfer_attributes(V, F_in, Attributes(len(F_in), normal=dome[F_in]), V, F, src, bary)
    N = out.normal[fill]
    np.testing.assert_allclose(np.linalg.norm(N, axis=2), 1.0, atol=1e-15)
    at = np.full((len(V), 3), np.nan)
    at[F[fill]] = N
    loop = np.intersect1d(F[fill], F_in)
    inside = np.setdiff1d(F[fill], F_in)
    np.testing.assert_allclose(at[loop], dome[loop], atol=1e-15)
    centre = int(np.flatnonzero(np.all(V[:, :2] == 0.5, axis=1))[0])
    np.testing.assert_allclose(at[centre], [0.0, 0.0, 1.0], atol=1e-15)
    assert (at[inside, 2] > dome[loop, 2].min()).all() and (at[inside, 2] < 1.0).sum() > 4


def test_fill_normals_continue_a_smooth_sphere():
    """A smooth-shaded sphere (radial normals) with a hole, repaired: the fill's normals match the kept
    normals on the loop and stay within a few degrees of the sphere's inside (the fill's own, flatter,
    normals are 19 degrees off on average there)."""
    V, F = synthetic.icosphere(3)
    V, F = synthetic.remove_faces(V, F, [[0, 0, 1.0]], 0.45)
    r = repair(V, F, method="exact")
    radial = V / np.linalg.norm(V, axis=1, keepdims=True)
    out, report = transfer_attributes(V, F, Attributes(len(F), normal=radial[F]), r.V, r.F, r.face_source,
                                      r.corner_bary)
    fill = r.face_source < 0
    assert report["fill"]["faces"] == int(fill.sum()) > 50
    P = r.V[r.F[fill]]
    off = np.degrees(np.arccos(np.clip((out.normal[fill] * P / np.linalg.norm(P, axis=2, keepdims=True)).sum(axis=2),
                                       -1.0, 1.0)))
    on_loop = np.isin(r.F[fill], r.F[~fill])
    assert off[on_loop].max() <= 1e-6 and off.mean() < 5.0 and off.max() < 10.0


def test_uvs_fill_a_one_chart_loop_and_not_a_two_chart_one(rng):
    """An affine UV on one chart around the patch is reproduced inside it; when the input's UVs
    have a seam through the grid (two charts around the patch), the fill faces are left with NaN
    UVs and counted as unmapped."""
    V, F, fill, src, bary = grid(9)
    F_in = F[~fill]
    m_in = len(F_in)
    uv, _ = affine(V[F_in], rng, 2)
    attrs = Attributes(m_in, uv=uv)
    assert len(np.unique(uv_charts(F_in, uv))) == 1
    out, report = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    A = np.linalg.lstsq(np.c_[V[F_in].reshape(-1, 3)[:, :2], np.ones(3 * m_in)], uv.reshape(-1, 2), rcond=None)[0]
    expect = np.c_[V[F[fill]].reshape(-1, 3)[:, :2], np.ones(3 * int(fill.sum()))] @ A
    assert np.abs(out.uv[fill].reshape(-1, 2) - expect).max() <= 1e-12
    assert report["fill"]["uv_mapped"] == int(fill.sum()) and report["fill"]["uv_unmapped"] == 0
    # the left half of the input moved in UV space: a seam along x = 0.5 splits it in two charts
    left = V[F_in].mean(axis=1)[:, 0] < 0.5
    uv2 = uv.copy()
    uv2[left] += 10.0
    charts = uv_charts(F_in, uv2)
    assert len(np.unique(charts)) == 2
    out, report = transfer_attributes(V, F_in, Attributes(m_in, uv=uv2), V, F, src, bary)
    assert np.isnan(out.uv[fill]).all() and not np.isnan(out.uv[~fill]).any()
    assert report["fill"]["uv_unmapped"] == int(fill.sum()) and report["fill"]["uv_mapped"] == 0


def test_a_seam_through_the_loop_leaves_the_patch_unmapped(rng):
    """One chart, but one loop vertex has two UVs among the kept faces around it (the chart meets
    itself there): the patch is unmapped rather than given an averaged UV."""
    V, F, fill, src, bary = grid(9)
    F_in = F[~fill]
    uv, _ = affine(V[F_in], rng, 2)
    loop = np.intersect1d(F[fill], F_in)
    for v in loop:  # a corner whose change leaves the chart in one piece
        face = np.flatnonzero((F_in == v).any(axis=1))[0]
        j = np.flatnonzero(F_in[face] == v)[0]
        moved = uv.copy()
        moved[face, j] += 0.25
        if len(np.unique(uv_charts(F_in, moved))) == 1:
            break
    else:
        pytest.fail("no loop corner keeps the chart whole")
    out, report = transfer_attributes(V, F_in, Attributes(len(F_in), uv=moved), V, F, src, bary)
    assert report["fill"]["uv_unmapped"] == int(fill.sum()) and np.isnan(out.uv[fill]).all()


def test_grid_methods_carry_nothing_and_say_why():
    """face_source all -1 (a grid method) drops every attribute, with the reason."""
    V, F = synthetic.cube()
    m = len(F)
    attrs = Attributes(m, uv=np.zeros((m, 3, 2)), material=np.zeros(m, dtype=np.int64), materials=[Material("a")])
    out, report = transfer_attributes(V, F, attrs, V, F, np.full(m, -1), np.full((m, 3, 3), np.nan))
    assert out.empty
    assert [d["attribute"] for d in report["dropped"]] == ["uv", "material"]
    assert "grid method" in report["dropped"][0]["reason"]
    out, report = transfer_attributes(V, F, attrs, V, F, None, None)
    assert out.empty and "no face map" in report["dropped"][0]["reason"]


def test_bad_maps_are_refused(rng):
    V, F = synthetic.cube()
    m = len(F)
    attrs = Attributes(m, uv=np.zeros((m, 3, 2)))
    src, bary = identity_map(m)
    with pytest.raises(MeshError, match="face_source must hold input faces"):
        transfer_attributes(V, F, attrs, V, F, src + 5, bary)
    with pytest.raises(MeshError, match="corner_bary must have shape"):
        transfer_attributes(V, F, attrs, V, F, src, bary[:, :2])
    with pytest.raises(MeshError, match="face_source must be an integer array"):
        transfer_attributes(V, F, attrs, V, F, src[:-1], bary)


def test_two_patches_each_get_their_own_material_and_chart(rng):
    """Two holes, one in a region of material 0 and UV chart A, the other in material 1 and chart
    B: each fill patch takes its own surroundings' material, and its UVs from its own chart's
    affine map, exactly."""
    n = 14
    V, F, fill, src, bary = grid(n, hole=lambda i, j: 3 <= j <= 8 and (3 <= i <= 4 or 8 <= i <= 9))
    F_in = F[~fill]
    m_in = len(F_in)
    right = V[F_in].mean(axis=1)[:, 0] > 0.5  # the second hole's side
    uv_a, _ = affine(V[F_in], rng, 2)
    uv_b, _ = affine(V[F_in], rng, 2)
    uv = np.where(right[:, None, None], uv_b, uv_a)
    attrs = Attributes(m_in, uv=uv, material=right.astype(np.int64), materials=[Material("a"), Material("b")])
    assert len(np.unique(uv_charts(F_in, uv))) == 2
    out, report = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    assert report["fill"]["patches"] == 2 and report["fill"]["uv_mapped"] == int(fill.sum())
    hole_right = V[F].mean(axis=1)[:, 0] > 0.5
    np.testing.assert_array_equal(out.material[fill], hole_right[fill].astype(np.int64))
    for side, uv_side in ((False, uv_a), (True, uv_b)):
        sel = fill & (hole_right == side)
        mask = right == side
        A = np.linalg.lstsq(np.c_[V[F_in[mask]].reshape(-1, 3)[:, :2], np.ones(3 * int(mask.sum()))],
                            uv_side[mask].reshape(-1, 2), rcond=None)[0]
        expect = np.c_[V[F[sel]].reshape(-1, 3)[:, :2], np.ones(3 * int(sel.sum()))] @ A
        assert np.abs(out.uv[sel].reshape(-1, 2) - expect).max() <= 1e-12


def test_majority_ties_go_to_the_smaller_index():
    """A patch whose loop is half material 1, half material 2 takes material 1."""
    V, F, fill, src, bary = grid(6, kept_ring=1)
    F_in = F[~fill]
    left = V[F_in].mean(axis=1)[:, 0] < 0.5
    attrs = Attributes(len(F_in), material=np.where(left, 2, 1), materials=[Material(c) for c in "abc"])
    out, _ = transfer_attributes(V, F_in, attrs, V, F, src, bary)
    edges = lambda faces: {frozenset(e) for f in faces for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}  # noqa: E731
    loop = edges(F[fill].tolist())
    counts = [sum(1 for f, mat in zip(F_in.tolist(), attrs.material) if mat == k and edges([f]) & loop)
              for k in (1, 2)]
    assert counts[0] == counts[1] > 0  # a tie around the loop
    assert np.all(out.material[fill] == 1)
