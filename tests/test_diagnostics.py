"""meshfix.diagnostics: each count against a known answer or an independent computation."""

from __future__ import annotations

import json
import math
from collections import Counter

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.diagnostics import Diagnostics, diagnose
from meshfix.extract.certify import DEGENERATE_AREA
from meshfix.io import read_mesh
from meshfix.mesh import Mesh
from tests.conftest import shared_files, shared_mesh

KEYS = [
    "faces", "vertices", "welded_vertices", "components", "boundary_edges", "boundary_loops",
    "nonmanifold_edges", "nonmanifold_vertices", "contact_edges", "contact_vertices",
    "duplicate_faces", "degenerate_faces",
    "misoriented_edges", "watertight", "winding_consistent", "signed_volume", "bbox",
    "crossing_pairs", "crossing_faces",
]  # fmt: skip


def _python_area(V, f) -> float:
    a, b, c = (V[i] for i in f)
    u = [b[k] - a[k] for k in range(3)]
    v = [c[k] - a[k] for k in range(3)]
    n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    return 0.5 * math.sqrt(sum(x * x for x in n))


def _python_counts(V, F) -> dict:
    """Edge and face counts by plain Python dictionaries, independent of the numpy code."""
    V = V.tolist()
    lo = [min(p[k] for p in V) for k in range(3)]
    hi = [max(p[k] for p in V) for k in range(3)]
    diag2 = sum((hi[k] - lo[k]) ** 2 for k in range(3))
    degenerate = sum(len(set(f)) < 3 or _python_area(V, f) <= DEGENERATE_AREA * diag2 for f in F.tolist())
    directed = Counter()
    for f in F.tolist():
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a != b:
                directed[a, b] += 1
    undirected = Counter()
    for (a, b), c in directed.items():
        undirected[min(a, b), max(a, b)] += c
    misoriented = sum(
        1 for (a, b), c in undirected.items() if c == 2 and (directed[a, b] == 2 or directed[b, a] == 2)
    )
    paired = all(directed[a, b] == directed[b, a] for (a, b), c in undirected.items() if c >= 2)
    return {
        "boundary_edges": sum(c == 1 for c in undirected.values()),
        "nonmanifold_edges": sum(c >= 3 for c in undirected.values()),
        "misoriented_edges": misoriented,
        "duplicate_faces": len(F) - len({tuple(sorted(f)) for f in F.tolist()}),
        "degenerate_faces": degenerate,
        "winding_consistent": paired,
        "watertight": bool(undirected) and all(c == 2 for c in undirected.values()) and not degenerate,
    }


def test_to_dict_has_exactly_the_issue_keys(cube):
    """The JSON keys are exactly those of issue 2 §4, and the dict is JSON-serialisable."""
    d = diagnose(*cube).to_dict()
    assert list(d) == KEYS
    assert json.loads(json.dumps(d)) == d


def test_closed_cube(cube):
    """A closed cube: watertight, consistent, volume 1, nothing broken, no self-intersection."""
    d = diagnose(*cube)
    assert (d.faces, d.vertices, d.components) == (12, 8, 1)
    assert d.watertight and d.winding_consistent
    assert d.signed_volume == pytest.approx(1.0)
    assert d.boundary_edges == d.boundary_loops == d.nonmanifold_edges == 0
    assert d.crossing_pairs == d.crossing_faces == 0
    assert d.bbox == ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))


def test_open_cube(open_cube):
    """One side removed: 4 boundary edges in 1 loop; not closed so no volume."""
    d = diagnose(*open_cube)
    assert (d.boundary_edges, d.boundary_loops) == (4, 1)
    assert not d.watertight and d.winding_consistent
    assert d.signed_volume is None


def test_holey_sphere_loops_match_libigl(holey_sphere):
    """Boundary loops equal igl.boundary_loop_all; boundary edges equal the loops' total length."""
    import igl

    V, F = holey_sphere
    d = diagnose(V, F)
    loops = igl.boundary_loop_all(F)
    assert d.boundary_loops == len(loops) == 2
    assert d.boundary_edges == sum(len(lp) for lp in loops)


def test_soup_is_all_boundary(sphere_soup):
    """An unwelded soup of m faces: m components, 3m boundary edges in m loops."""
    V, F = sphere_soup
    d = diagnose(V, F)
    m = len(F)
    assert (d.components, d.boundary_edges, d.boundary_loops) == (m, 3 * m, m)


def test_welded_count_comes_from_the_mesh(tmp_path, sphere):
    """diagnose(Mesh) reports the vertices welded on reading."""
    from meshfix.io import write_mesh

    path = write_mesh(tmp_path / "s.stl", sphere)
    d = diagnose(read_mesh(path))
    assert d.welded_vertices == 3 * len(sphere[1]) - len(sphere[0])
    assert d.watertight


def test_flipped_patch(flipped_patch):
    """Flipping a patch makes every edge on its rim misoriented; the mesh stays watertight."""
    V, F = flipped_patch
    sphere_F = synthetic.icosphere(3)[1]
    flipped = (F != sphere_F).any(axis=1)  # flip_patch reverses rows in place
    rim = _python_counts(V, F[flipped])["boundary_edges"]  # edges used once inside the patch
    d = diagnose(V, F)
    assert rim > 0
    assert d.misoriented_edges == rim
    assert d.watertight and not d.winding_consistent
    assert d.signed_volume is None


def test_inverted_sphere_has_negative_volume(sphere, inverted_sphere):
    """Reversing every face negates the signed volume and keeps it consistent."""
    v = diagnose(*sphere).signed_volume
    d = diagnose(*inverted_sphere)
    assert d.winding_consistent and d.watertight
    assert d.signed_volume == pytest.approx(-v)
    assert 0.95 * 4 / 3 * np.pi < v < 4 / 3 * np.pi


def test_doubled_sphere(sphere, doubled_sphere):
    """Every face twice: m duplicates, every edge non-manifold, closed as a cycle with twice the volume."""
    d = diagnose(*doubled_sphere)
    m = len(sphere[1])
    assert d.duplicate_faces == m
    assert d.nonmanifold_edges == 3 * m // 2
    assert not d.watertight and d.winding_consistent
    assert d.signed_volume == pytest.approx(2 * diagnose(*sphere).signed_volume)


def test_duplicates_in_any_order():
    """Rotated and reversed copies of a face are duplicates; k copies count k − 1."""
    V = np.eye(3)
    d = diagnose(V, [[0, 1, 2], [1, 2, 0], [2, 1, 0], [0, 1, 2]])
    assert d.duplicate_faces == 3


def test_bowtie_vertex_and_nonmanifold_edge():
    """Two triangles touching at one vertex: one non-manifold vertex; three faces on an edge: one non-manifold edge."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 1]], float)
    bowtie = diagnose(V, [[0, 1, 2], [0, 3, 4]])
    assert bowtie.nonmanifold_vertices == 1
    assert bowtie.components == 1
    fin = diagnose(V, [[0, 1, 2], [1, 0, 4], [0, 1, 5]])
    assert fin.nonmanifold_edges == 1
    assert fin.nonmanifold_vertices == 0


def test_degenerate_faces_counted_not_dropped():
    """A face with a repeated index is counted; its zero-length side is not an edge."""
    V = np.eye(3)
    d = diagnose(V, [[0, 1, 2], [0, 0, 1]])
    assert d.degenerate_faces == 1
    assert d.faces == 2
    assert d.boundary_edges == 2  # 1-2 and 2-0; edge 0-1 is used by both faces


def test_overlapping_spheres_self_intersect(overlapping_spheres, sphere):
    """Two overlapping spheres have crossing pairs, the certificate's own count; one sphere has none."""
    from meshfix.extract.intersections import crossing_pairs

    d = diagnose(*overlapping_spheres)
    pairs = crossing_pairs(*overlapping_spheres)
    assert d.crossing_pairs == len(pairs) > 0 and d.crossing_faces == len(np.unique(pairs))
    assert diagnose(*sphere).crossing_pairs == 0
    assert diagnose(*sphere, self_intersections=False).crossing_pairs is None


def test_crossings_are_the_certificates():
    """Invariant: info's crossing pairs are the certificate's, on meshes with and without them
    (overlapping spheres; a closed box with a fan of needle slivers inside one side, which cross
    nothing)."""
    from meshfix.extract.certify import certify

    V, F = synthetic.cube()
    a, b, c = F[0]
    q = 0.5 * (V[a] + V[b]) + 1e-7 * (V[c] - 0.5 * (V[a] + V[b]))  # just inside face 0, by edge ab
    p = len(V)
    slivers = (np.vstack([V, q]), np.vstack([F[1:], [[a, b, p], [b, c, p], [c, a, p]]]))
    for V, F in (slivers, synthetic.overlapping_spheres(subdivisions=2), synthetic.icosphere(2)):
        cert = certify(V, F)["checks"]["no_crossings"]
        assert diagnose(V, F).crossing_pairs == cert["crossing_pairs"]
    assert diagnose(*slivers).crossing_pairs == 0 and diagnose(*slivers).watertight


def test_diagnostics_is_frozen(cube):
    """Diagnostics is immutable."""
    d = diagnose(*cube)
    assert isinstance(d, Diagnostics)
    with pytest.raises(AttributeError):
        d.faces = 0


@pytest.mark.parametrize("seed", range(3))
def test_random_soups_match_python_counts(seed):
    """On random small face sets (duplicates, degenerates, fins) numpy counts equal plain Python ones."""
    rng = np.random.default_rng(seed)
    V = rng.random((12, 3))
    F = rng.integers(0, 12, (60, 3))
    d = diagnose(V, F, self_intersections=False).to_dict()
    # a clean contact (alternating faces around an edge) is counted apart from the non-manifold edges
    d["nonmanifold_edges"] += d["contact_edges"]
    ref = _python_counts(V, F)
    if d["contact_edges"]:
        ref["watertight"] = False  # the reference knows no contacts; a random soup is not closed anyway
    for key, value in ref.items():
        assert d[key] == value, key


@pytest.mark.shared
@pytest.mark.parametrize("rel", shared_files("clean") + shared_files("broken"))
def test_shared_counts_match_independent(rel):
    """On every shared mesh each count equals plain Python, libigl or trimesh computed independently."""
    import igl
    import trimesh

    m = read_mesh(shared_mesh(rel))
    d = diagnose(m, self_intersections=False)
    V, F = m.V, m.F
    ref = _python_counts(V, F)
    assert d.nonmanifold_edges + d.contact_edges == ref.pop("nonmanifold_edges")
    if d.contact_edges:
        ref.pop("watertight")  # the reference knows no contacts (checked against trimesh below)
    for key, value in ref.items():
        assert getattr(d, key) == value, key
    used = np.unique(F)
    assert d.components == len(np.unique(igl.vertex_components(F)[used]))
    assert d.faces == len(F) and d.vertices == len(V)
    np.testing.assert_array_equal(d.bbox, [V.min(0), V.max(0)])
    if d.degenerate_faces == 0:
        # libigl's pinch points are the non-manifold and the contact vertices
        assert d.nonmanifold_vertices + d.contact_vertices == int((~igl.is_vertex_manifold(F)[used]).sum())
        tm = trimesh.Trimesh(V, F, process=False)
        assert d.watertight == (tm.is_watertight or (d.contact_edges > 0 and d.nonmanifold_edges == 0
                                                     and d.boundary_edges == 0))
        if d.nonmanifold_edges == 0:
            assert d.winding_consistent == tm.is_winding_consistent
    if d.nonmanifold_edges == 0 and d.nonmanifold_vertices == 0:
        assert d.boundary_loops == len(igl.boundary_loop_all(F))
    if d.signed_volume is not None:
        vol = trimesh.Trimesh(V, F, process=False).volume
        assert d.signed_volume == pytest.approx(vol, rel=1e-9)


@pytest.mark.shared
def test_shared_bunny_holes():
    """The issue's check: broken/stanford_bunny_res1_holes.obj has 223 boundary edges in 5 loops."""
    d = diagnose(read_mesh(shared_mesh("broken/stanford_bunny_res1_holes.obj")))
    assert (d.boundary_edges, d.boundary_loops) == (223, 5)
    assert d.crossing_pairs == d.crossing_faces == 0


@pytest.mark.shared
def test_shared_self_intersections():
    """A known self-intersecting file has some; its clean counterpart of the same kind has none."""
    bad = diagnose(read_mesh(shared_mesh("broken/self_intersectA_manifold.obj")))
    good = diagnose(read_mesh(shared_mesh("clean/spot.obj")))
    assert bad.watertight and bad.crossing_pairs > 0
    assert good.crossing_pairs == 0


def test_mesh_and_arrays_agree(cube):
    """diagnose(Mesh) and diagnose(V, F) give the same counts."""
    assert diagnose(Mesh(*cube)) == diagnose(*cube)


def test_examples_have_their_advertised_defects():
    """The bundled torus has 3 holes and a flipped patch; the spheres STL is a self-intersecting soup."""
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    torus = diagnose(read_mesh(examples / "torus_holes.obj"))
    assert torus.boundary_loops == 3 and torus.misoriented_edges > 0 and torus.components == 1
    assert 1000 <= torus.faces <= 3000
    soup = diagnose(read_mesh(examples / "spheres_soup.stl"))
    assert soup.welded_vertices == 3 * soup.faces - soup.vertices
    assert soup.components == 2 and soup.watertight and soup.crossing_pairs > 0
    assert diagnose(read_mesh(examples / "spheres_soup.stl", weld=False)).components == soup.faces


def test_zero_area_faces_are_degenerate_and_not_watertight():
    """A collinear (zero-area) triangle is degenerate, and a closed-looking mesh made only of
    such faces is not watertight."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    d = diagnose(V, np.array([[0, 1, 2], [0, 2, 1]]), self_intersections=False)
    assert d.degenerate_faces == 2 and not d.watertight


@pytest.mark.parametrize("scale", [1e-300, 1e-6, 1.0, 1e150, 1e300])
def test_json_is_strict_at_any_scale(scale):
    """`to_dict` is strict JSON (no NaN/inf) and raises no numpy warning at extreme scales;
    the volume is reported where float64 holds it."""
    import warnings

    V, F = synthetic.cube()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = diagnose(V * scale, F, self_intersections=False)
    json.dumps(d.to_dict(), allow_nan=False)
    assert d.watertight and d.degenerate_faces == 0
    if scale <= 1e100:
        assert d.signed_volume == pytest.approx(scale**3, rel=1e-12)
    else:
        assert d.signed_volume is None
