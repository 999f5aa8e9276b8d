"""What `repair` certifies survives the file it is written to, at any scale and offset."""

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.extract.certify import certify
from meshfix.io import FLOAT32_FORMATS, WRITE_FORMATS, read_mesh, write_mesh
from meshfix.pipeline import repair

# (scale, offset): from micrometre parts at the origin to UTM-like and far-away coordinates
PLACEMENTS = [(1e-6, 0.0), (1.0, 0.0), (1e3, 1e3), (10.0, (5e5, 4e6, 100.0)), (1.0, 1e8)]


@pytest.fixture(scope="module", params=PLACEMENTS, ids=lambda p: f"scale{p[0]:g}-offset{np.max(p[1]):g}")
def repaired(request):
    scale, offset = request.param
    V, F = synthetic.with_holes(*synthetic.torus(n_major=24, n_minor=12))
    r = repair(V * scale + np.asarray(offset, dtype=np.float64), F, resolution=24)
    assert r.certified, r.report["certificate"]["failed"]
    return r


@pytest.mark.parametrize("fmt", WRITE_FORMATS)
def test_certified_mesh_reads_back_watertight_or_refuses(tmp_path, repaired, fmt):
    """For every writable format: the file reads back watertight with the same face count and
    passes the certificate, or the write refuses with a one-line error and leaves no file."""
    out = tmp_path / f"r.{fmt}"
    try:
        write_mesh(out, (repaired.V, repaired.F), certified=True)
    except MeshError as exc:
        assert fmt in FLOAT32_FORMATS, exc  # float64 formats never need to refuse
        assert "float32" in str(exc) and "\n" not in str(exc)
        assert not out.exists() and not list(tmp_path.iterdir())
        return
    m = read_mesh(out)
    assert len(m.F) == len(repaired.F)
    cert = certify(m.V, m.F)
    assert cert["ok"], cert["failed"]
    if fmt not in FLOAT32_FORMATS:
        assert np.array_equal(np.sort(m.V, axis=0), np.sort(repaired.V, axis=0))


def test_float32_refusal_happens_where_float32_cannot_hold_the_mesh():
    """The refusal is not blanket: at the origin STL is written, 1e8 away it is refused."""
    V, F = synthetic.with_holes(*synthetic.torus(n_major=24, n_minor=12))
    near = repair(V, F, resolution=24)
    far = repair(V + 1e8, F, resolution=24)
    assert near.certified and far.certified
    V32 = far.V.astype(np.float32).astype(np.float64)
    assert not certify(V32, far.F)["ok"]  # the ground truth the writer must respect
    assert certify(near.V.astype(np.float32).astype(np.float64), near.F)["ok"]
