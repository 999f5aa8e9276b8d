"""Hybrid tracing of the w = 1/2 surface of broken meshes (DESIGN.md §3)."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.io import read_mesh
from meshfix.trace import (
    KIND_FACE,
    KIND_FILL,
    REASON_CULLED,
    REASON_LEVEL,
    MeshTracer,
    trace_mesh,
)
from meshfix.trace.baselines import brute_force_mesh
from meshfix.trace.camera import orbit_camera
from meshfix.trace.embree import FaceScene
from tests.conftest import shared_files, shared_mesh

AGREE_FRACTION = 0.995
AGREE_TOL = 1e-4  # of the bounding-box diagonal


def _camera_rays(V, size=(16, 12), view=(30, 20), shrink=0.7):
    lo, hi = V.min(axis=0), V.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return orbit_camera(np.stack([c - shrink * r, c + shrink * r]), size=size, view=view).rays()


def _agreement(V, hits, t_ref):
    diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    ref_hit = np.isfinite(t_ref)
    ok = hits.hit == ref_hit
    both = hits.hit & ref_hit
    ok[both] &= np.abs(hits.t[both] - t_ref[both]) <= AGREE_TOL * diag
    return ok.mean()


@pytest.mark.parametrize("name", ["sphere", "cube", "torus"])
@pytest.mark.parametrize("scale,offset", [(1.0, 0.0), (1e-3, 0.0), (1e3, 5e3)])
def test_closed_meshes_equal_plain_embree(name, scale, offset):
    """On a closed clean mesh trace_mesh is the plain first face hit: same mask, depth within 1e-6."""
    V, F = {"sphere": synthetic.icosphere(3), "cube": synthetic.cube(), "torus": synthetic.torus()}[name]
    V = V * scale + offset
    origins, directions = _camera_rays(V, size=(24, 18))
    hits = trace_mesh(V, F, origins, directions)
    t, face = FaceScene(V, F).first_hit(origins, directions)
    assert hits.hit.sum() > 50
    assert np.array_equal(hits.hit, face >= 0)
    assert np.abs(hits.t[hits.hit] - t[hits.hit]).max() <= 1e-6 * scale
    assert (hits.kind[hits.hit] == KIND_FACE).all()
    # normals point out of the solid, i.e. towards the camera for these outside views
    assert (np.einsum("ij,ij->i", hits.normal[hits.hit], directions[hits.hit]) < 0).all()


def test_holey_sphere_matches_brute_force(holey_sphere):
    """With holes, hits match the brute-force first crossing of w = 1/2, and fills are found."""
    V, F = holey_sphere
    origins, directions = _camera_rays(V, size=(20, 15), view=(10, 40))
    hits = trace_mesh(V, F, origins, directions)
    t_ref = brute_force_mesh(V, F, origins, directions, samples=1500)
    assert (hits.kind == KIND_FILL).sum() > 5
    assert _agreement(V, hits, t_ref) >= AGREE_FRACTION
    # fill hits lie on the 1/2 level set: |Ω − 2π| small relative to |∇Ω|
    fill = hits.kind == KIND_FILL
    tracer = MeshTracer(V, F)
    val = np.mod(tracer.fill.value(hits.position[fill]) - 2 * np.pi, 4 * np.pi)
    gap = np.minimum(val, 4 * np.pi - val)
    g = np.linalg.norm(tracer.fill.gradient(hits.position[fill]), axis=1)
    lev = hits.reason[fill] == REASON_LEVEL
    assert (gap[lev] <= tracer.eps_abs * g[lev] * (1 + 1e-9)).all()


@pytest.mark.parametrize("case", ["soup", "doubled", "overlap", "inner", "flipped_oriented"])
def test_defective_inputs_match_brute_force(case, request):
    """Soups, duplicated faces, overlaps (union) and inner shells give the w > 1/2 surface."""
    fixture = {"soup": "sphere_soup", "doubled": "doubled_sphere", "overlap": "overlapping_spheres",
               "inner": "inner_shell", "flipped_oriented": "flipped_patch"}[case]
    V, F = request.getfixturevalue(fixture)
    if case == "flipped_oriented":
        from meshfix.winding.orient import orient

        F = orient(V, F).F
    origins, directions = _camera_rays(V)
    hits = trace_mesh(V, F, origins, directions)
    t_ref = brute_force_mesh(V, F, origins, directions, samples=1200)
    assert hits.hit.sum() > 30
    assert _agreement(V, hits, t_ref) >= AGREE_FRACTION


def test_doubled_faces_are_crossed_with_multiplicity_two(doubled_sphere, sphere):
    """w = 2 inside a doubled sphere: its outer surface is still where w crosses 1/2."""
    V, F = doubled_sphere
    origins, directions = _camera_rays(V)
    a = trace_mesh(V, F, origins, directions)
    b = trace_mesh(*sphere, origins, directions)
    assert np.array_equal(a.hit, b.hit)
    np.testing.assert_allclose(a.t[a.hit], b.t[b.hit], atol=1e-9)


def test_inner_shell_is_passed_through_from_inside(inner_shell):
    """From between the shells (w = 1) looking in, the inner shell (w 1 → 2) is passed; the outer one is hit."""
    V, F = inner_shell
    origins = np.array([[0.75, 0, 0]] * 2)
    directions = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    hits = trace_mesh(V, F, origins, directions)
    # leftwards: through the inner sphere (x from 0.5 to −0.5) to the outer one at x ≈ −1
    assert hits.t[0] == pytest.approx(1.75, abs=0.02)
    assert hits.t[1] == pytest.approx(0.25, abs=0.02)
    assert (hits.kind == KIND_FACE).all()


def test_inverted_mesh_has_no_half_level_until_oriented(inverted_sphere, sphere):
    """A raw inverted sphere has w = −1 inside, so no ray meets w = 1/2; after orient() it is the sphere."""
    V, F = inverted_sphere
    origins, directions = _camera_rays(V)
    raw = trace_mesh(V, F, origins, directions)
    assert not raw.hit.any()
    from meshfix.winding.orient import orient

    fixed = trace_mesh(V, orient(V, F).F, origins, directions)
    ref = trace_mesh(*sphere, origins, directions)
    assert fixed.hit.sum() > 30 and np.array_equal(fixed.hit, ref.hit)


def test_rays_missing_the_bounds_are_culled(holey_sphere):
    """Rays that miss the mesh's box take no step and report REASON_CULLED."""
    V, F = holey_sphere
    origins = np.array([[5.0, 5, 5], [0, 0, 3]])
    directions = np.array([[1.0, 0, 0], [0, 0, -1]])
    hits = trace_mesh(V, F, origins, directions)
    assert hits.reason[0] == REASON_CULLED and hits.steps[0] == 0 and hits.hit[1]


def test_winding_at_origins_can_be_given(holey_sphere, rng):
    """Passing w at the origins (e.g. grid labels) gives the same hits as the libigl query."""
    V, F = holey_sphere
    origins = rng.uniform(-1.2, 1.2, (200, 3))
    directions = rng.normal(size=(200, 3))
    from meshfix.winding import winding_number

    a = trace_mesh(V, F, origins, directions, tmax=0.5)
    b = trace_mesh(V, F, origins, directions, tmax=0.5, winding=winding_number(V, F, origins, method="exact"))
    assert np.array_equal(a.hit, b.hit) and np.array_equal(a.t[a.hit], b.t[b.hit])
    t_ref = brute_force_mesh(V, F, origins, directions, tmax=0.5, samples=800)
    assert _agreement(V, a, t_ref) >= AGREE_FRACTION


@pytest.mark.shared
@pytest.mark.slow
@pytest.mark.parametrize("rel", shared_files("broken"))
def test_shared_broken_meshes_match_brute_force(rel):
    """On the real broken files, hits match the brute-force first crossing of w = 1/2 (few rays)."""
    m = read_mesh(shared_mesh(rel))
    if len(m.F) > 120_000:
        pytest.skip("kept fast: brute force on very large meshes is slow")
    from meshfix.winding.orient import orient

    F = orient(m.V, m.F).F
    origins, directions = _camera_rays(m.V, size=(8, 6), view=(-60, -35), shrink=0.5)
    hits = trace_mesh(m.V, F, origins, directions)
    t_ref = brute_force_mesh(m.V, F, origins, directions, samples=600)
    assert np.isfinite(t_ref).sum() >= 5
    assert _agreement(m.V, hits, t_ref) >= 1 - 1 / len(origins)  # at most one ray of 48 may differ


def test_progress_reports_every_ray_done(holey_sphere):
    """The progress callback ends with done == total rays, and never goes backwards."""
    V, F = holey_sphere
    origins, directions = _camera_rays(V, size=(12, 9))
    calls = []
    trace_mesh(V, F, origins, directions, progress=lambda s, d, t: calls.append((s, d, t)))
    assert calls and calls[-1][1] == calls[-1][2] == len(origins)
    done = [d for _, d, _ in calls]
    assert done == sorted(done)
