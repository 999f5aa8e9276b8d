"""Point files: query points and oriented points."""

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.io import write_mesh
from meshfix.points import read_oriented_points, read_points


def test_query_points_csv_with_header(tmp_path):
    """A header row is skipped and rows come back as (k, 3) float64."""
    p = tmp_path / "q.csv"
    p.write_text("x,y,z\n1,2,3\n4,5,6\n")
    Q = read_points(p)
    assert Q.dtype == np.float64 and Q.tolist() == [[1, 2, 3], [4, 5, 6]]


def test_oriented_points_from_a_mesh_sum_to_its_area(tmp_path):
    """A mesh gives one dipole per face: centroids, normals, and areas summing to the surface area."""
    V, F = synthetic.cube(2.0)
    write_mesh(tmp_path / "c.off", (V, F))
    P, N, A = read_oriented_points(tmp_path / "c.off")
    assert P.shape == N.shape == (12, 3)
    assert A.sum() == pytest.approx(24.0)


@pytest.mark.parametrize("cols", [6, 7])
def test_oriented_points_table(tmp_path, cols):
    """Six columns have no areas; a seventh column is the area."""
    X = np.random.default_rng(0).normal(size=(5, cols))
    np.savetxt(tmp_path / "p.txt", X)
    P, N, A = read_oriented_points(tmp_path / "p.txt")
    assert np.allclose(P, X[:, :3]) and np.allclose(N, X[:, 3:6])
    assert (A is None) == (cols == 6)


@pytest.mark.parametrize(
    "text, fragment",
    [("1 2 3\n", "6 or 7 columns"), ("0 0 0 nan 0 1\n", "NaN or inf"), ("a b c d e f\n", "cannot read")],
)
def test_bad_oriented_points(tmp_path, text, fragment):
    """Bad tables raise one MeshError naming the problem."""
    p = tmp_path / "p.txt"
    p.write_text(text)
    with pytest.raises(MeshError, match=fragment):
        read_oriented_points(p)
