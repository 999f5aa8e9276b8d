"""The compare plot: legends outside the data, tick labels that do not overlap."""

import itertools

import numpy as np
import pytest

from meshfix.cli.compare import figure


def _result(seed, n_res):
    """A made-up compare result: harnack and mc at n_res resolutions, one exact row."""
    rng = np.random.default_rng(seed)
    rows = []
    for method, scale in (("harnack", 1.0), ("mc", 3.0)):
        for n in 2 ** np.arange(4, 4 + n_res):
            e = scale * rng.uniform(0.5, 2) / n
            rows.append({"resolution": int(n), "method": method, "faces": int(rng.uniform(1, 3) * n * n),
                         "chamfer": e, "hausdorff": 4 * e, "seconds": 1e-3 * n ** 1.5 * rng.uniform(0.5, 2),
                         "certified": True})
    rows.append({"resolution": None, "method": "exact", "faces": 5000, "chamfer": 2e-4, "hausdorff": 1e-3,
                 "seconds": 0.8, "certified": True})
    rows.append({"resolution": 999, "method": "mc", "error": "too big"})
    return {"input": "x.obj", "distances_against": "input", "rows": rows}


def _overlap(a, b):
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("seed, n_res", [(0, 2), (1, 4), (2, 7)])
def test_legends_are_outside_the_data_and_ticks_do_not_overlap(seed, n_res):
    """Each panel's legend box is disjoint from its axes' box (so from every data point and line, drawn in
    display coordinates), lies inside the figure, and no two tick labels of one axis overlap."""
    import matplotlib.pyplot as plt

    fig = figure(_result(seed, n_res))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    fbox = fig.bbox
    for ax in fig.axes:
        legend = ax.get_legend()
        assert legend is not None
        lbox = legend.get_window_extent(renderer)
        abox = ax.get_window_extent(renderer)
        assert not _overlap(lbox, abox)
        assert fbox.x0 <= lbox.x0 and lbox.x1 <= fbox.x1 and fbox.y0 <= lbox.y0
        for line in ax.get_lines():
            xy = ax.transData.transform(line.get_xydata())
            inside = (lbox.x0 <= xy[:, 0]) & (xy[:, 0] <= lbox.x1) & (lbox.y0 <= xy[:, 1]) & (xy[:, 1] <= lbox.y1)
            assert not inside.any()
        for axis in (ax.xaxis, ax.yaxis):
            labels = [t for t in axis.get_ticklabels(which="both") if t.get_visible() and t.get_text()]
            lo, hi = (ax.get_xlim() if axis is ax.xaxis else ax.get_ylim())
            boxes = [t.get_window_extent(renderer) for t in labels
                     if min(lo, hi) <= (t.get_position()[0] if axis is ax.xaxis else t.get_position()[1]) <= max(lo, hi)]
            assert len(boxes) >= 2
            for a, b in itertools.combinations(boxes, 2):
                assert not _overlap(a, b)
    plt.close(fig)
