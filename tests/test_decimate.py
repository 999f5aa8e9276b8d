"""Decimation in certified stages (meshfix.decimate, issue 17 point 1)."""

from __future__ import annotations

import pytest

from meshfix import synthetic
from meshfix.decimate import decimate, decimate_certified
from meshfix.extract.certify import certify
from meshfix.pipeline import repair
from tests.conftest import shared_mesh


def _nested_close():
    """A hollow ball (outer radius 2, cavity radius 1) holding a ball of radius 0.97: the cavity
    wall and the inner ball are 0.03 apart, so a coarse collapse of either cuts into the other."""
    return synthetic.concatenate(synthetic.icosphere(4, radius=2.0),
                                 synthetic.invert(*synthetic.icosphere(4, radius=1.0)),
                                 synthetic.icosphere(4, radius=0.97))


@pytest.mark.parametrize("target", [300])
def test_close_shells_certify_where_one_collapse_crosses(target):
    """Invariant: the result of decimate_certified certifies whenever its input does, and has no
    more faces than the input. Precondition (so the back-off is exercised): one plain collapse to
    the target makes crossing faces."""
    V, F = _nested_close()
    assert certify(V, F)["ok"]
    V1, F1 = decimate(V, F, target)
    assert "no_crossings" in certify(V1, F1)["failed"]
    d = decimate_certified(V, F, target)
    assert certify(d.V, d.F)["ok"] and d.certificate["ok"]
    assert target < len(d.F) < len(F)
    assert d.report["faces_after"] == len(d.F) and not d.report["reached"]
    assert any(not s["ok"] for s in d.report["stages"]) and any(s["ok"] for s in d.report["stages"])


def test_torus_below_its_fewest_faces():
    """A torus cannot go to 5 faces keeping its genus; the stages stop at a certified mesh
    with fewer faces than the input and say the target was not reached."""
    V, F = synthetic.torus()
    d = decimate_certified(V, F, 5)
    assert certify(d.V, d.F)["ok"]
    assert len(d.F) < 100 and not d.report["reached"]


def test_reached_when_one_stage_certifies():
    """A sphere decimates to the target in one certified stage."""
    V, F = synthetic.icosphere(4)
    d = decimate_certified(V, F, 500)
    assert d.certificate["ok"] and len(d.F) <= 500 and d.report["reached"]
    assert len(d.report["stages"]) == 1


def test_uncertified_input_is_returned_unchanged():
    """Decimation never makes a certificate pass: an open mesh comes back as it is."""
    V, F = synthetic.icosphere(3)
    d = decimate_certified(V, F[1:], 100)
    assert not d.certificate["ok"] and len(d.F) == len(F) - 1 and d.report["stages"] == []


def test_repair_reports_faces_reached():
    """repair(target_faces=...) certifies and its report gives the target and the faces reached."""
    V, F = _nested_close()
    r = repair(V, F, method="exact", target_faces=300)
    dec = r.report["output"]["decimation"]
    assert r.certified and dec["target_faces"] == 300 and dec["faces_after"] == len(r.F) == r.report["output"]["faces"]


@pytest.mark.slow
def test_spheres_soup_readme_example():
    """The README's example: spheres_soup at N=128 decimated to 20,000 faces certifies
    (it failed with 3 degenerate faces and 29 crossing pairs)."""
    from pathlib import Path

    from meshfix.io import read_mesh

    path = Path(__file__).resolve().parents[1] / "examples" / "spheres_soup.stl"
    m = read_mesh(path)
    r = repair(m.V, m.F, method="harnack", resolution=128, target_faces=20000)
    assert r.certified and len(r.F) <= 25000


@pytest.mark.slow
@pytest.mark.parametrize("name,target", [("broken/stanford_bunny_res1_holes.obj", 20000), ("broken/teapot.obj", 500),
                                         ("broken/casting_inverted.off", 500)])
def test_shared_broken_decimated_certify(name, target):
    """A representative part of the sweep (13 broken meshes x 20,000 / 5,000 / 500, run by
    benchmarks/decimation_sweep.py): the decimated default repair certifies."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh(name))
    r = repair(m.V, m.F, target_faces=target)
    dec = r.report["output"]["decimation"]
    assert r.certified and dec["faces_after"] == len(r.F) < dec["faces_before"]
