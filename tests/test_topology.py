"""meshfix.topology: connected components of edge graphs in numpy."""

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph

from meshfix.topology import vertex_components


@pytest.mark.parametrize("n, k", [(1, 0), (7, 3), (500, 300), (500, 499), (20_000, 19_000)])
def test_vertex_components_match_scipy(rng, n, k):
    """The same partition as scipy's connected components, each vertex labelled by the smallest
    vertex of its component, on random graphs, a long shuffled path and with self-loops."""
    graphs = [rng.integers(0, n, (k, 2))]
    if n > 1:
        p = rng.permutation(n)
        graphs.append(np.stack([p[:-1], p[1:]], axis=1))  # one component, many hooking passes
    graphs.append(np.repeat(rng.integers(0, n, (max(k, 1), 1)), 2, axis=1))  # self-loops only
    for E in graphs:
        label = vertex_components(E, n)
        A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
        count, ref = scipy.sparse.csgraph.connected_components(A, directed=False)
        smallest = np.full(count, n)
        np.minimum.at(smallest, ref, np.arange(n))
        assert np.array_equal(label, smallest[ref])


def test_vertex_components_no_edges():
    assert vertex_components(np.zeros((0, 2), np.int64), 3).tolist() == [0, 1, 2]
