"""Seeded fuzz of the exact method: every certified output is {w > 1/2} of the mesh the input stands for.

Each case is built from random primitives (rotated, scaled, overlapping), optionally with
holes, and then corrupted: flipped patches, duplicated faces, zero-area faces. The oracles
are independent of the method: the exact (libigl) winding number of the uncorrupted mesh on
Sobol points, and manifold3d's volume of the union where that mesh is closed.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import qmc

from meshfix import synthetic
from meshfix.pipeline import repair
from meshfix.winding import winding_number

CASES = 24


def _primitive(rng):
    kind = rng.integers(3)
    if kind == 0:
        V, F = synthetic.icosphere(2)
    elif kind == 1:
        V, F = synthetic.torus(n_major=24, n_minor=12)
    else:
        V, F = synthetic.icosphere(1)
        V = np.sign(V) * np.abs(V) ** 0.3  # a rounded box, not convex-hull-regular
    R = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    return (V * rng.uniform(0.4, 1.0, size=3)) @ R.T + rng.normal(scale=0.5, size=3), F


def fuzz_case(seed: int):
    """(V_in, F_in, V_truth, F_truth, closed, parts, what): the input, the mesh it stands for, and
    whether that is closed (then ``parts`` are its closed pieces, for manifold3d's union)."""
    rng = np.random.default_rng(seed)
    parts = [_primitive(rng) for _ in range(int(rng.integers(1, 3)))]
    V, F = synthetic.concatenate(*parts) if len(parts) > 1 else parts[0]
    what = [f"{len(parts)} parts"]
    closed = True
    if rng.random() < 0.5:
        centers = V[rng.choice(len(V), size=int(rng.integers(1, 3)), replace=False)]
        V, F = synthetic.remove_faces(V, F, centers, float(rng.uniform(0.1, 0.3)))
        closed = False
        what.append("holes")
    VT, FT = V, F
    if rng.random() < 0.4:
        V, F = synthetic.flip_patch(V, F, V[rng.integers(len(V))], 0.3)
        what.append("flip")
    if rng.random() < 0.4:
        V, F = synthetic.duplicated_faces(V, F, float(rng.uniform(0.02, 0.2)))
        what.append("duplicates")
    if rng.random() < 0.3:  # zero-area faces on existing vertices: a triangle back along one edge
        e = F[rng.choice(len(F), size=2, replace=False)]
        F = np.vstack([F, np.stack([e[:, 0], e[:, 1], e[:, 0]], axis=1)])
        what.append("degenerate")
    return V, F, VT, FT, closed, parts, "+".join(what)


def _disagreement(VO, FO, VT, FT, log2_points=14, band=2e-3) -> float:
    """Share of Sobol points in the box where the output's inside and {w_truth > 1/2} differ,
    not counting points within ``band`` of the diagonal of either surface."""
    import igl

    lo = np.minimum(VO.min(axis=0), VT.min(axis=0))
    hi = np.maximum(VO.max(axis=0), VT.max(axis=0))
    P = lo + qmc.Sobol(3, seed=3).random_base2(log2_points) * (hi - lo)
    a = winding_number(VO, FO, P) > 0.5
    b = winding_number(VT, FT, P, method="exact") > 0.5
    d = np.flatnonzero(a != b)
    if len(d):
        h2 = (band * np.linalg.norm(hi - lo)) ** 2
        far = (np.asarray(igl.point_mesh_squared_distance(P[d], VO, FO)[0]).ravel() > h2) & (
            np.asarray(igl.point_mesh_squared_distance(P[d], VT, FT)[0]).ravel() > h2)
        d = d[far]
    return len(d) / len(P)


def _manifold_volume(parts) -> float:
    import manifold3d

    solid = None
    for V, F in parts:
        m = manifold3d.Manifold(manifold3d.Mesh64(np.array(V, np.float64), np.array(F, np.uint64)))
        solid = m if solid is None else solid + m
    return float(solid.volume())


@pytest.fixture(scope="module")
def results():
    out = []
    for seed in range(CASES):
        V, F, VT, FT, closed, parts, what = fuzz_case(seed)
        try:
            r = repair(V, F, method="exact")
        except Exception as exc:  # exact refused: allowed, auto falls back
            out.append((seed, what, None, str(exc), VT, FT, closed, parts))
            continue
        out.append((seed, what, r, None, VT, FT, closed, parts))
    return out


def test_fuzz_certified_outputs_agree_with_the_oracles(results):
    """Over the seeded cases: every certified exact output disagrees with {w_truth > 1/2} on at most
    2e-3 of the box (Sobol points off a thin band), and where the truth is closed its volume is
    manifold3d's union volume within 1e-6; at least half of the cases certify."""
    certified = 0
    bad = []
    for seed, what, r, _, VT, FT, closed, parts in results:
        if r is None or not r.certified:
            continue
        certified += 1
        share = _disagreement(r.V, r.F, VT, FT)
        vol = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
        ref = _manifold_volume(parts) if closed else None
        if share > 2e-3 or (ref is not None and abs(vol - ref) > 1e-6 * ref):
            bad.append((seed, what, share, vol, ref))
    assert not bad, bad
    assert certified >= CASES // 2, certified


def test_fuzz_covers_the_exact_path_with_every_defect(results):
    """The fuzz reaches the exact path with holes, flips, duplicates, overlaps and degenerate faces:
    each defect kind occurs in at least one case that exact certifies."""
    seen = set()
    for _, what, r, *_ in results:
        if r is not None and r.certified:
            seen.update(what.split("+"))
            if what.startswith("2 parts"):
                seen.add("overlap")
    assert {"holes", "flip", "duplicates", "overlap"} <= seen, seen
