"""singular_edges / edge_components: the oriented boundary ∂M, counted with multiplicity."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from meshfix.diagnostics import diagnose
from meshfix.io import read_mesh
from meshfix.winding import edge_components, singular_edges
from tests.conftest import shared_files, shared_mesh


def _net_python(F) -> dict:
    """Net directed multiplicity of every edge with a nonzero one, by a plain dictionary."""
    net = Counter()
    for f in np.asarray(F).tolist():
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a != b:
                net[a, b] += 1
                net[b, a] -= 1
    return {e: c for e, c in net.items() if c > 0}


def _as_dict(E, m) -> dict:
    return {tuple(e): int(k) for e, k in zip(E.tolist(), m.tolist())}


def test_closed_mesh_has_none(sphere, inverted_sphere):
    """A closed, consistently oriented mesh has no singular edges (either orientation)."""
    assert len(singular_edges(sphere[1])[0]) == 0
    assert len(singular_edges(inverted_sphere[1])[0]) == 0


def test_open_cube_rim_follows_the_faces(open_cube):
    """The 4 rim edges have multiplicity 1 and run the way their one face traverses them."""
    _V, F = open_cube
    E, m = singular_edges(F)
    assert len(E) == 4 and (m == 1).all()
    directed = {(a, b) for f in F.tolist() for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    assert all(tuple(e) in directed for e in E.tolist())


def test_paired_nonmanifold_edges_cancel(doubled_sphere):
    """Every edge of a doubled sphere has four faces but paired orientations: not singular."""
    assert len(singular_edges(doubled_sphere[1])[0]) == 0


def test_duplicated_open_face_has_multiplicity_two():
    """One triangle twice: its three edges with multiplicity 2."""
    E, m = singular_edges([[0, 1, 2], [0, 1, 2]])
    assert _as_dict(E, m) == {(0, 1): 2, (1, 2): 2, (2, 0): 2}


def test_flipped_patch_rim_has_multiplicity_two(flipped_patch):
    """Each misoriented edge on a flipped patch's rim is singular with multiplicity 2."""
    V, F = flipped_patch
    E, m = singular_edges(F)
    assert (m == 2).all()
    assert len(E) == diagnose(V, F, self_intersections=False).misoriented_edges


def test_degenerate_sides_are_not_edges():
    """A face's zero-length side (a→a) is ignored."""
    E, _m = singular_edges([[0, 0, 1]])
    assert len(E) == 0  # sides 0→1 and 1→0 cancel, 0→0 is no edge


@pytest.mark.parametrize("seed", range(3))
def test_random_faces_match_python(seed):
    """On random face sets the multiplicities equal a plain-dictionary count."""
    F = np.random.default_rng(seed).integers(0, 10, (40, 3))
    assert _as_dict(*singular_edges(F)) == _net_python(F)


def test_edge_components(holey_sphere):
    """Two punched holes give two boundary components; no edges give zero."""
    E, _ = singular_edges(holey_sphere[1])
    count, labels = edge_components(E)
    assert count == 2
    assert labels.shape == (len(E),) and set(labels.tolist()) == {0, 1}
    assert edge_components(np.zeros((0, 2), np.int64))[0] == 0


@pytest.mark.shared
@pytest.mark.parametrize("rel", shared_files("broken"))
def test_shared_singular_edges(rel):
    """On every broken shared mesh: multiplicities equal a plain count; consistent meshes' ∂M is their boundary."""
    m = read_mesh(shared_mesh(rel))
    E, mult = singular_edges(m.F)
    assert _as_dict(E, mult) == _net_python(m.F)
    d = diagnose(m, self_intersections=False)
    if d.winding_consistent and d.nonmanifold_edges == 0:
        assert len(E) == d.boundary_edges and (mult == 1).all()
        assert edge_components(E)[0] == d.boundary_loops
