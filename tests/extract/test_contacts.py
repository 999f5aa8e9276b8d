"""A solid touching itself along an edge or at a vertex (meshfix.extract.contacts, issue 17 point 4):
the output keeps the coincident vertices apart, the certificate names the contact, info reports it
as a contact (not as broken), and a write to STL warns."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.diagnostics import diagnose
from meshfix.extract.certify import certify
from meshfix.extract.contacts import coincident_check, contact_edges
from meshfix.io import TopologyLostWarning, read_mesh, write_mesh
from meshfix.pipeline import repair

TOUCHING = {"edge": (1.0, 1.0, 0.0), "vertex": (1.0, 1.0, 1.0)}
"""Where the second unit cube sits: sharing one edge, or one corner, with the first."""


def _two_cubes(kind):
    return synthetic.concatenate(synthetic.cube(), synthetic.cube(center=TOUCHING[kind]))


def _welded(V, F):
    P, inv = np.unique(V, axis=0, return_inverse=True)
    return P, inv.ravel()[F]


@pytest.mark.parametrize("kind", ["edge", "vertex"])
@pytest.mark.parametrize("method", ["auto", "exact"])
def test_repair_names_the_contact(kind, method):
    """Invariant: a certified output whose distinct vertices share positions says so in
    certificate.checks.coincident_vertices, with the kind of contact; the vertices stay apart."""
    r = repair(*_two_cubes(kind), method=method)
    c = r.report["certificate"]["checks"]["coincident_vertices"]
    assert r.certified and c["ok"] and c["kind"] == kind
    assert c["groups"] == (2 if kind == "edge" else 1) and c["vertices"] == 2 * c["groups"]
    assert len(np.unique(r.V, axis=0)) == len(r.V) - c["groups"]
    assert (c["edge_contacts"], c["vertex_contacts"]) == ((1, 0) if kind == "edge" else (0, 1))


def test_separate_vertices_no_contact(cube):
    """A mesh without shared positions has no contact, and the entry says so."""
    c = certify(*cube)["checks"]["coincident_vertices"]
    assert c["ok"] and c["groups"] == 0 and c["kind"] == "none"


def test_face_contact_is_not_clean():
    """Two cubes sharing a whole face, vertices kept apart: every face of each is manifold, but the
    welded surface has coincident faces at equal angles around the shared edges (an inner wall,
    not a solid's boundary): the check fails, so the certificate does."""
    V, F = synthetic.concatenate(synthetic.cube(), synthetic.cube(center=(1, 0, 0)))
    c = coincident_check(V, F)
    assert not c["ok"] and c["unclean_edges"] > 0
    assert "coincident_vertices" in certify(V, F)["failed"]


def test_fin_and_overlap_not_clean():
    """Three faces on an edge (odd) and four that do not alternate in direction are not clean."""
    V = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    fin = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    same_way = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4], [1, 0, 5]])  # +, +, -, - around the edge
    alternating = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]])
    for F, want in ((fin, False), (same_way, False), (alternating, True)):
        E, clean = contact_edges(V, F)
        assert E.tolist() == [[0, 1]] and bool(clean[0]) is want


@pytest.mark.parametrize("kind", ["edge", "vertex"])
@pytest.mark.parametrize("fmt", ["ply", "stl"])
def test_info_reports_contact_not_broken(tmp_path, kind, fmt):
    """Written and read back (reading welds bit-identical vertices), the file is watertight with a
    contact edge or vertex, and no non-manifold edge or vertex."""
    r = repair(*_two_cubes(kind))
    path = tmp_path / f"out.{fmt}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TopologyLostWarning)
        write_mesh(path, (r.V, r.F), certified=True)
    d = diagnose(read_mesh(path))
    assert d.watertight and d.nonmanifold_edges == d.nonmanifold_vertices == 0
    assert (d.contact_edges, d.contact_vertices) == ((1, 0) if kind == "edge" else (0, 1))


def test_diagnose_welded_contact_matches_certificate():
    """info on the welded mesh and the certificate on the unwelded one count the same contacts."""
    V, F = _two_cubes("edge")
    d = diagnose(*_welded(V, F))
    c = certify(V, F)["checks"]["coincident_vertices"]
    assert d.contact_edges == c["edge_contacts"] == 1


def test_stl_write_warns_ply_does_not(tmp_path):
    """STL has no topology, so writing coincident vertices to it warns; PLY keeps them apart silently."""
    r = repair(*_two_cubes("edge"))
    with pytest.warns(TopologyLostWarning, match="edge contact"):
        write_mesh(tmp_path / "a.stl", (r.V, r.F))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_mesh(tmp_path / "a.ply", (r.V, r.F))
        write_mesh(tmp_path / "b.stl", synthetic.cube())  # nothing coincident: no warning


def test_cli_stl_warning_line(tmp_path, capsys):
    """meshfix repair to .stl prints one warning line on stderr and exits 0."""
    src = tmp_path / "cubes.obj"
    write_mesh(src, _two_cubes("vertex"))
    code = main(["repair", str(src), "-o", str(tmp_path / "o.stl"), "-q", "--no-weld"])
    err = capsys.readouterr().err
    assert code == 0 and err.count("meshfix: warning:") == 1 and "vertex contact" in err
