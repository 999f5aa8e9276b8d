"""The local fallback (issue 16 §4): only the regions the exact method cannot certify are resampled on a grid."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.intersections import crossing_pairs
from meshfix.pipeline import repair


def _triangles(V, F) -> set:
    """Each face as the set of its corners' coordinates, bit for bit."""
    return {tuple(sorted(map(tuple, V[f].tolist()))) for f in F}


def _kept_exactly(V, F, r) -> float:
    """Share of the input's triangles that are in the output, bit-identical."""
    return len(_triangles(V, F) & _triangles(r.V, r.F)) / len(F)


def _band_hole(subdivisions=3):
    """A sphere missing an equatorial band (|z| <= 0.12): exact fills its two loops with two disks
    that cross each other (tests/extract/test_exact.py); with the second pass's fill against fill
    mend taken away (:func:`no_fill_fill_mend`), exact alone does not certify."""
    V, F = synthetic.icosphere(subdivisions)
    return V, F[np.abs(V[F].mean(axis=1)[:, 2]) > 0.12]


@pytest.fixture
def no_fill_fill_mend(monkeypatch):
    """The second pass as it was before fills crossing only each other were arranged (issue 16):
    the band hole's crossing disks then fail the certificate, for the local fallback to mend."""
    import meshfix.extract.exact.repair as er

    real = er._second_pass_applies
    monkeypatch.setattr(er, "_second_pass_applies",
                        lambda res, cert: (False, 0, 0) if real(res, cert)[2] else real(res, cert))


def _check_local(r, V, F, *, regions=1):
    assert r.certified, r.report["certificate"]["failed"]
    fb = r.report["fallback"]
    assert r.report["chosen"] == "exact" and fb["to"] == "local", fb
    assert len(fb["regions"]) == regions
    for g in fb["regions"]:
        assert g["faces_replaced"] > 0 and g["reason"] and g["resolution"] >= 4
    cert = r.report["certificate"]["checks"]
    assert cert["no_crossings"]["crossing_pairs"] == 0 and cert["winding_agreement"]["run"]
    # the certificate as reported is the mesh as written
    assert certify(r.V, r.F, reference=(V, F, r.report["output"]["kept_faces"]))["ok"]
    assert len(crossing_pairs(r.V, r.F)) == 0
    # the faces outside the regions keep their source face (bit for bit), the patches have none
    src = r.face_source
    assert len(src) == len(r.F) and r.corner_bary.shape == (len(r.F), 3, 3)
    mine = src >= 0
    assert mine.sum() >= r.report["kept"]["faces"]
    np.testing.assert_array_equal(np.sort(r.V[r.F[mine]], axis=1), np.sort(V[F[src[mine]]], axis=1))
    assert np.isnan(r.corner_bary[~mine]).all()


def test_band_hole_is_mended_locally(no_fill_fill_mend):
    """The band hole under auto: the two crossing disks are one region, resampled on a local grid
    and stitched to the two rims; every input triangle stays bit-identical, the output is certified
    (no crossing, inside agrees with w > 1/2), and the report names the region and why."""
    V, F = _band_hole()
    r = repair(V, F, method="auto", resolution=64)
    _check_local(r, V, F)
    assert _kept_exactly(V, F, r) >= 0.95
    assert r.report["fallback"]["regions"][0]["reason"] == ["crossings"]
    assert r.report["fallback"]["regions"][0]["loops"] == 2
    # the solid is the grid method's, within the grid's own error
    g = repair(V, F, method="harnack", resolution=64)
    assert r.report["certificate"]["checks"]["outward_positive_volume"]["volume"] == pytest.approx(
        g.report["certificate"]["checks"]["outward_positive_volume"]["volume"], rel=0.02)


def _ballooned_fill(monkeypatch, drop):
    """Make exact's fills leave the sheet: their interior vertices move by ``drop``, so the fill
    crosses the far side of the solid and its inside disagrees with w > 1/2. An honest failure:
    the certificate sees it on the mesh as written."""
    import meshfix.extract.exact.surface as ep

    real = ep.fill_loops

    def balloon(*args, **kwargs):
        fills = real(*args, **kwargs)
        V = fills.V.copy()
        V[fills.interior] += drop
        return dataclasses.replace(fills, V=V)

    monkeypatch.setattr(ep, "fill_loops", balloon)


def test_a_bad_fill_is_replaced_and_the_rest_kept(monkeypatch):
    """A sphere with one hole whose fill is pushed through the far side: exact fails its
    certificate (crossings, winding agreement); auto replaces that fill's region only, keeps >= 95%
    of the input's triangles bit-identical, certifies, and names the region."""
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[0, 0, 1.0]], 0.45)
    _ballooned_fill(monkeypatch, np.array([0.0, 0.0, -2.5]))
    exact = repair(V, F, method="exact")
    assert not exact.certified
    assert {"no_crossings", "winding_agreement"} <= set(exact.report["certificate"]["failed"])
    r = repair(V, F, method="auto", resolution=64)
    _check_local(r, V, F)
    assert _kept_exactly(V, F, r) >= 0.95
    reason = set(r.report["fallback"]["regions"][0]["reason"])
    assert reason & {"crossings", "winding"}
    assert "certificate failed" in r.report["fallback"]["reason"]


def test_no_local_repair_that_does_not_certify(monkeypatch, no_fill_fill_mend):
    """When no local attempt certifies, auto falls back to the grid for the whole mesh, as before,
    and says why the local attempts failed."""
    import meshfix.extract.local_fallback as lf

    def failing(V, F, **kw):
        cert = certify(V, F, **kw)
        return dict(cert, ok=False, failed=["stand-in"])

    monkeypatch.setattr(lf, "certify", failing)
    V, F = _band_hole()
    r = repair(V, F, method="auto", resolution=32)
    assert r.certified and r.report["chosen"] == "harnack"
    tried = r.report["fallback"]["local_attempts"]
    assert tried and all("failed" in t for t in tried)


def test_band_stitches_two_loops_into_an_annulus():
    """The band between two closed curves (12 and 17 vertices) is a manifold annulus: each loop
    edge once in its direction, each curve edge once against it, every inner edge twice opposite,
    and loop + curve faces in all."""
    from meshfix.extract.local_fallback import band

    t = np.linspace(0, 2 * np.pi, 13)[:-1]
    s = np.linspace(0, 2 * np.pi, 18)[:-1] + 0.1
    VO = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    VG = np.c_[0.6 * np.cos(s), 0.6 * np.sin(s), 0.05 + np.zeros_like(s)]
    loop, curve = np.arange(12), np.arange(17)
    T = band(VO, loop, VG, curve, 12)
    assert len(T) == 12 + 17
    D = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    half = {tuple(e) for e in D.tolist()}
    assert len(half) == len(D)  # no half-edge twice
    free = [e for e in half if e[::-1] not in half]
    want = {(a, b) for a, b in zip(loop, np.roll(loop, -1))}
    want |= {(b + 12, a + 12) for a, b in zip(curve, np.roll(curve, -1))}
    assert set(free) == want
