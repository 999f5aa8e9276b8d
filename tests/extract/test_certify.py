"""The certificate: each check fails on the defect it names."""

from __future__ import annotations

import json

import numpy as np

from meshfix import synthetic
from meshfix.extract.certify import CHECKS, certify


def test_closed_sphere_passes(sphere):
    """A closed outward sphere passes every check, and the certificate is JSON."""
    c = certify(*sphere)
    assert c["ok"] and c["failed"] == [] and set(c["checks"]) == set(CHECKS)
    assert c["checks"]["components"]["shells"] == 1
    json.dumps(c)


def test_open_mesh_fails_edges(open_cube):
    """A cube missing a side fails the edge check and manifold3d."""
    c = certify(*open_cube)
    assert "edges_two_faces_opposite" in c["failed"] and "manifold3d" in c["failed"]


def test_inverted_fails_volume(inverted_sphere):
    """An inverted sphere fails the outward / positive volume check only."""
    assert certify(*inverted_sphere)["failed"] == ["outward_positive_volume"]


def test_flipped_patch_fails_edges(flipped_patch):
    """Inconsistent orientation is caught as edges used twice in the same direction."""
    c = certify(*flipped_patch)
    assert c["checks"]["edges_two_faces_opposite"]["edges_same_direction"] > 0


def test_degenerate_face_fails(sphere):
    """A zero-area face (collinear corners) is reported degenerate."""
    V, F = sphere
    V = np.concatenate([V, [V[F[0, 0]] * 0.5 + V[F[0, 1]] * 0.5]])
    a, b, c = F[0]
    m = len(V) - 1
    F2 = np.concatenate([F[1:], [[a, m, c], [m, b, c], [a, b, m]]])  # last one is flat
    cert = certify(V, F2)
    assert "no_degenerate_faces" in cert["failed"]


def test_two_shells_counted():
    """Two disjoint spheres are two shells."""
    V, F = synthetic.concatenate(synthetic.icosphere(2), synthetic.icosphere(2, center=(3, 0, 0)))
    c = certify(V, F)
    assert c["ok"] and c["checks"]["components"]["shells"] == 2


def test_empty_fails():
    """An empty mesh fails, naming every check."""
    c = certify(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    assert not c["ok"] and c["failed"] == list(CHECKS)
