"""Memory budgets: refuse, before any work, an extraction that would not fit.

The dense baseline's need is exact (:func:`meshfix.extract.mc.dense_bytes`); the
sparse extraction's is estimated from the input's area, since it visits about
``SPARSE_CELLS_PER_AREA · area / h²`` cells that faces overlap (1.45 measured on
the bunny at N = 64, 128 and 256, where duplicated faces count twice so the
estimate errs high) at about ``SPARSE_BYTES_PER_CELL`` each (peak RSS growth
per active cell, same runs).
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.extract.grid import Grid
from meshfix.geometry import total_area

SPARSE_CELLS_PER_AREA = 1.5
SPARSE_BYTES_PER_CELL = 1024
SPARSE_MAX_BYTES = 8 * 2**30
"""The sparse extraction refuses inputs whose estimate exceeds this."""


def sparse_bytes(V, F, grid: Grid) -> int:
    """Estimated peak memory of the sparse extraction of (V, F) on ``grid``.

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.grid import make_grid
    >>> V, F = synthetic.icosphere(3)
    >>> sparse_bytes(V, F, make_grid(V, 64)) < 2**30
    True
    """
    area = total_area(np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64))
    cells = SPARSE_CELLS_PER_AREA * area / grid.h**2 + grid.shape.sum()
    return int(cells * SPARSE_BYTES_PER_CELL)


def check_sparse_budget(V, F, grid: Grid) -> None:
    """Raise :class:`~meshfix.errors.MeshError` when the sparse extraction would exceed its budget."""
    need = sparse_bytes(V, F, grid)
    if need > SPARSE_MAX_BYTES:
        fit = int(grid.resolution * (SPARSE_MAX_BYTES / need) ** 0.5)
        raise MeshError(
            f"the sparse extraction at resolution {grid.resolution} needs about {need / 2**30:.0f} GiB "
            f"(limit {SPARSE_MAX_BYTES / 2**30:.0f} GiB); use a resolution of at most about {fit}"
        )
