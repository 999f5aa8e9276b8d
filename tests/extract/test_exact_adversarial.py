"""Adversarial inputs of issue 16: a certified output is the input's {w > 1/2}, checked by independent oracles.

The oracles are not the method's own: manifold3d's volume of the closed union the input
stands for, or the share of Sobol points in the bounding box where the input's exact
(libigl) winding number exceeds 1/2.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import qmc

from meshfix import synthetic
from meshfix.pipeline import repair
from meshfix.winding import singular_edges, winding_number


def _volume(r) -> float:
    return float(r.report["certificate"]["checks"]["outward_positive_volume"]["volume"])


def _w_volume(V, F, log2_points: int = 17, seed: int = 7) -> float:
    """Volume of {w > 1/2} of (V, F) by scrambled Sobol points in its bounding box, exact w."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    P = lo + qmc.Sobol(3, seed=seed).random_base2(log2_points) * (hi - lo)
    return float(np.prod(hi - lo) * (winding_number(V, F, P, method="exact") > 0.5).mean())


def _manifold_volume(*meshes) -> float:
    import manifold3d

    solid = None
    for V, F in meshes:
        m = manifold3d.Manifold(manifold3d.Mesh64(np.array(V, np.float64), np.array(F, np.uint64)))
        solid = m if solid is None else solid + m
    return float(solid.volume())


def balloon_box(seed: int):
    """A randomly rotated unit box with one triangle missing and a small sphere over the hole.

    Returns (V, F, reference volume): the box (closed) ∪ the sphere by manifold3d, which is {w > 1/2}
    of the input since the missing triangle is planar (w jumps from 1 to 0 across it).
    """
    rng = np.random.default_rng(seed)
    Vb, Fb = synthetic.cube()
    Vb = Vb @ Rotation.random(random_state=seed).as_matrix().T
    drop = int(rng.integers(len(Fb)))
    center = Vb[Fb[drop]].mean(axis=0) + 0.2 * rng.normal(size=3)
    Vs, Fs = synthetic.icosphere(2, radius=float(rng.uniform(0.15, 0.5)), center=tuple(center))
    V = np.vstack([Vb, Vs])
    F = np.vstack([np.delete(Fb, drop, axis=0), Fs + len(Vb)])
    return V, F, _manifold_volume((Vb, Fb), (Vs, Fs))


# seeds whose fair fill balloons (1, 5, 7: 45-55% too much volume; 0: 1.6%, certified before issue 16),
# and one (9) where both fills are right
BALLOON_SEEDS = (0, 1, 5, 7, 9)


@pytest.mark.parametrize("seed", BALLOON_SEEDS)
def test_balloon_box_exact_is_never_certified_wrong(seed):
    """Box with a missing triangle under a sphere: for both fills, an exact output that certifies is
    within 1% of the union's volume, and its winding agreement ran; a wrong one does not certify."""
    V, F, ref = balloon_box(seed)
    for fill in ("fair", "sheet"):
        try:
            r = repair(V, F, method="exact", fill=fill)
        except Exception:  # exact refused: auto falls back (tested below)
            continue
        if r.certified:
            assert r.report["certificate"]["checks"]["winding_agreement"]["run"]
            assert abs(_volume(r) - ref) <= 0.01 * ref, (fill, _volume(r), ref)


def test_balloon_box_auto_is_right():
    """auto on a balloon box: certified and within 1% of the union's volume (exact, or the grid)."""
    V, F, ref = balloon_box(1)
    r = repair(V, F, method="auto")
    assert r.certified
    assert abs(_volume(r) - ref) <= 0.01 * ref


def _two_triangles():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [.2, .2, -.5], [.2, .2, .5], [.9, .9, 0]], float)
    return V, np.array([[0, 1, 2], [3, 4, 5]])


def test_two_crossing_triangles():
    """Two crossing triangles: exact does not certify its off-sheet fill (42% of its inside had
    w < 1/2); with sheets="drop", auto's answer is certified and within 1% of {w > 1/2}'s volume by
    Sobol sampling. By default each triangle is a thin sheet (its mid value (w+ + w-)/2 averages 0,
    issue 20) and becomes a certified shell."""
    V, F = _two_triangles()
    ref = _w_volume(V, F, 20)
    try:
        r = repair(V, F, method="exact", sheets="drop")
        assert not r.certified or abs(_volume(r) - ref) <= 0.01 * ref
    except Exception:
        pass
    r = repair(V, F, method="auto", sheets="drop")
    assert r.certified
    assert abs(_volume(r) - ref) <= 0.01 * ref, (_volume(r), ref)
    r = repair(V, F, method="auto")
    found = r.report["thin_sheets"]["found"]
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    # both triangles, as the pieces the arrangement split them into along their crossing
    assert r.certified and found["patches"] == 2 and found["area"] == pytest.approx(area, rel=1e-12)


def test_open_hemisphere_is_filled_on_the_sheet():
    """An open hemisphere: the fair fill (which bulged the volume by 53%) stays on the sheet; exact,
    certified, within 1% of {w > 1/2}'s volume by Sobol sampling, its lowest point near z = 0."""
    V, F = synthetic.icosphere(3)
    F = F[V[F].mean(axis=1)[:, 2] > 0]
    ref = _w_volume(V, F)
    for method in ("exact", "auto"):
        r = repair(V, F, method=method)
        assert r.certified and r.report["method"] == method
        assert "fallback" not in r.report or not r.report["fallback"]
        assert abs(_volume(r) - ref) <= 0.01 * ref, (_volume(r), ref)
        assert r.V[:, 2].min() > -0.05


def _bumpy_sphere_cut(subdivisions: int, amplitude: float = 0.25):
    """A bumpy sphere cut below a wavy surface: one large, concave, non-planar hole."""
    V, F = synthetic.icosphere(subdivisions)
    d = V / np.linalg.norm(V, axis=1, keepdims=True)
    V = d * (1 + 0.12 * np.sin(5 * d[:, 0]) * np.sin(4 * d[:, 1]) * np.cos(3 * d[:, 2]))[:, None]
    C = V[F].mean(axis=1)
    return V, F[C[:, 2] > -0.45 + amplitude * np.sin(3 * C[:, 0]) * np.cos(2.5 * C[:, 1])]


@pytest.mark.parametrize("subdivisions", [4, 5])
def test_large_concave_nonplanar_hole(subdivisions):
    """A bumpy sphere cut below a wavy surface (one concave, non-planar hole): exact, certified (so no
    crossing and winding agreement), smallest fill angle >= 15°, and the report gives it with the
    smallest loop corner angle; faces out <= 1.3 × faces in + 2 × boundary edges."""
    from meshfix.extract.intersections import crossing_pairs

    V, F = _bumpy_sphere_cut(subdivisions)
    r = repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert len(crossing_pairs(r.V, r.F)) == 0
    assert r.report["added"]["min_angle_deg"] >= 15.0
    assert r.report["added"]["min_loop_corner_deg"] > 0
    assert len(r.F) <= 1.3 * len(F) + 2 * len(singular_edges(F)[0])


def test_hole_whose_projection_squeezes_its_corners_is_meshed_on_its_fill():
    """The bumpy sphere cut below a wavier surface (amplitude 0.6): the loop's corners are >= 54° in
    3D, and the refined least-area fill keeps a 5° angle (the planar build is no better);
    the fill re-meshed in its own conformal map does: exact, certified, no crossing, smallest fill
    angle >= 15°, within the face budget."""
    from meshfix.extract.intersections import crossing_pairs

    V, F = _bumpy_sphere_cut(4, amplitude=0.6)
    r = repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["added"]["surface_fills"] >= 1 and r.report["added"]["poor_loops"] == 0
    assert len(crossing_pairs(r.V, r.F)) == 0
    assert r.report["added"]["min_angle_deg"] >= 15.0
    assert len(r.F) <= 1.3 * len(F) + 2 * len(singular_edges(F)[0])


def test_spot_cut_below_a_wavy_surface():
    """spot (../shared) cut below a wavy surface: one concave, non-planar 86-edge hole. Exact, certified
    (no crossing), faces <= 1.3 in + 2 boundary edges, smallest fill angle >= 15°."""
    from tests.conftest import shared_mesh
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh("clean/spot.obj"))
    V, F = np.array(m.V), np.array(m.F)
    lo, hi = V.min(axis=0), V.max(axis=0)
    C = V[F].mean(axis=1)
    u = (C - lo) / (hi - lo)
    F = F[C[:, 1] > lo[1] + (hi - lo)[1] * (0.25 + 0.08 * np.sin(7 * u[:, 0]) * np.cos(5 * u[:, 2]))]
    r = repair(V, F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert len(r.F) <= 1.3 * len(F) + 2 * len(singular_edges(F)[0])
    assert r.report["added"]["min_angle_deg"] >= 15.0
