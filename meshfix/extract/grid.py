"""The extraction grid: a regular lattice of cubic cells over a padded bounding box.

Corners are numbered x fastest, ``c = i + j·(nx+1) + k·(nx+1)·(ny+1)``, which is
the order ``igl.marching_cubes`` expects for a dense grid; cells are numbered the
same way with ``nx, ny``. Both the dense baseline and the sparse extraction use
the same grid, so their outputs are directly comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.defaults import MAX_RESOLUTION  # noqa: F401 - defined there for the CLI
from meshfix.errors import MeshError, OptionError
from meshfix.jit import njit


EXTENT_RANGE = (1e-100, 1e100)
"""Accepted longest side of the bounding box: cell areas and volumes must neither underflow
nor overflow float64, which bounds the scale far beyond any real mesh."""

PRECISION_STEPS = 1024
"""A cell must hold at least this many float64 steps of its coordinates, or crossings on its
edges are not resolvable: the mesh is then too small for its distance from the origin."""

PAD_CELLS = 2
"""Empty cells added on every side, so the outermost corners are outside the shape."""

MAX_PAD_CELLS = 4096
"""The most padding a grid grows to (:func:`meshfix.pipeline.repair`) when the level set of an open
input bulges beyond the bounding box (a fill across a hole whose rim is not planar)."""


class LevelSetEscapes(MeshError):
    """The level set w = 1/2 reaches the grid's outer corners: the grid cannot close it.

    Attributes
    ----------
    corners : int
        Outermost corners of the grid labelled inside (w > 1/2).
    pad : int
        The padding of the grid, in cells.
    """

    def __init__(self, corners: int, pad: int):
        self.corners, self.pad = int(corners), int(pad)
        super().__init__(f"the level set w = 1/2 reaches the edge of the grid ({self.corners} outermost "
                         f"corners inside, {self.pad} cells of padding): a fill across a hole bulges "
                         "beyond the bounding box")


def escaped_corners(grid: "Grid", corners, S, iso: float = 0.5) -> int:
    """How many of the corners (linear indices) lie on the grid's outer faces with ``S > iso``."""
    ijk = grid.corner_ijk(corners)
    outer = (ijk == 0).any(axis=1) | (ijk == grid.shape).any(axis=1)
    return int((outer & (np.asarray(S) > iso)).sum())

ORIGIN_JITTER = np.array([0.3183098861837907, 0.2718281828459045, 0.1414213562373095])
"""Fraction of a cell the lattice is shifted by, so that axis-aligned input faces
(cubes, CAD parts) do not pass exactly through grid corners."""

# the 8 corners of a cell in igl.marching_cubes order, as (di, dj, dk)
CELL_CORNERS = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    dtype=np.int64,
)


@dataclass(frozen=True)
class Grid:
    """A lattice of ``shape`` cubic cells of side ``h`` whose first corner is ``origin``.

    Attributes
    ----------
    origin : (3,) float64
    h : float
        Cell size: the longest side of the input's bounding box over ``resolution``.
    shape : (3,) int64
        Cells along x, y, z (corners are ``shape + 1``).
    resolution : int
        The requested number of cells along the longest side (before padding).
    """

    origin: np.ndarray
    h: float
    shape: np.ndarray
    resolution: int

    @property
    def corner_shape(self) -> np.ndarray:
        return self.shape + 1

    @property
    def n_corners(self) -> int:
        return int(np.prod(self.corner_shape))

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    def corner_index(self, ijk) -> np.ndarray:
        """Linear index of integer corner coordinates ``ijk`` (k, 3) int64."""
        ijk = np.asarray(ijk, dtype=np.int64)
        cx, cy, _ = self.corner_shape
        return ijk[..., 0] + cx * (ijk[..., 1] + cy * ijk[..., 2])

    def corner_ijk(self, index) -> np.ndarray:
        """Integer corner coordinates (k, 3) int64 of linear corner indices."""
        index = np.asarray(index, dtype=np.int64)
        cx, cy, _ = self.corner_shape
        return np.stack([index % cx, (index // cx) % cy, index // (cx * cy)], axis=-1)

    def cell_index(self, ijk) -> np.ndarray:
        ijk = np.asarray(ijk, dtype=np.int64)
        nx, ny, _ = self.shape
        return ijk[..., 0] + nx * (ijk[..., 1] + ny * ijk[..., 2])

    def cell_ijk(self, index) -> np.ndarray:
        index = np.asarray(index, dtype=np.int64)
        nx, ny, _ = self.shape
        return np.stack([index % nx, (index // nx) % ny, index // (nx * ny)], axis=-1)

    def corner_position(self, ijk) -> np.ndarray:
        """(k, 3) float64 positions of integer corner coordinates."""
        return self.origin + self.h * np.asarray(ijk, dtype=np.float64)

    def corner_points(self, index) -> np.ndarray:
        """(k, 3) float64 positions of linear corner indices: ``corner_position(corner_ijk(index))``
        in one compiled pass, with the same rounding."""
        index = np.ascontiguousarray(index, dtype=np.int64).reshape(-1)
        cx, cy, _ = (int(c) for c in self.corner_shape)
        return _corner_points(index, cx, cy, np.asarray(self.origin, dtype=np.float64), float(self.h))

    def cell_corners(self, cells) -> np.ndarray:
        """(k, 8) int64 linear corner indices of cells, in igl.marching_cubes order."""
        ijk = self.cell_ijk(cells)  # (k, 3)
        return self.corner_index(ijk[:, None, :] + CELL_CORNERS[None, :, :])


@njit(cache=True)
def _corner_points(index, cx, cy, origin, h):  # pragma: no cover - compiled
    out = np.empty((index.shape[0], 3))
    for n in range(index.shape[0]):
        c = index[n]
        out[n, 0] = origin[0] + h * float(c % cx)
        out[n, 1] = origin[1] + h * float((c // cx) % cy)
        out[n, 2] = origin[2] + h * float(c // (cx * cy))
    return out


def check_resolution(resolution) -> None:
    """Raise :class:`~meshfix.errors.OptionError` unless ``resolution`` is an integer in 4..MAX_RESOLUTION."""
    try:
        ok = not isinstance(resolution, bool) and int(resolution) == resolution
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or not 4 <= resolution <= MAX_RESOLUTION:
        raise OptionError("resolution", f"must be an integer from 4 to {MAX_RESOLUTION}, got {resolution!r}")


def check_extent(V) -> None:
    """Raise :class:`~meshfix.errors.MeshError` unless the longest side of the bounding box of
    ``V`` (n, 3) is within :data:`EXTENT_RANGE`, where areas and volumes stay in float64."""
    longest = float((V.max(axis=0) - V.min(axis=0)).max()) if len(V) else 0.0
    if not longest > 0:
        raise MeshError("the mesh has zero extent: all vertices coincide")
    if not EXTENT_RANGE[0] <= longest <= EXTENT_RANGE[1]:
        raise MeshError(f"the mesh's size {longest:.3g} is outside {EXTENT_RANGE[0]:g}..{EXTENT_RANGE[1]:g}: "
                        "scale it first")


def make_grid(V, resolution: int, *, pad: int = PAD_CELLS) -> Grid:
    """The grid with ``resolution`` cells along the longest side of the bounding box of ``V``.

    Parameters
    ----------
    V : (n, 3) float64
    resolution : int
        At least 4.
    pad : int
        Empty cells added on every side (:data:`PAD_CELLS`).

    Example
    -------
    >>> g = make_grid(np.array([[0.0, 0, 0], [1, 2, 1]]), 32)
    >>> g.h, g.shape.tolist()
    (0.0625, [21, 37, 21])
    """
    check_resolution(resolution)
    resolution = int(resolution)
    lo, hi = V.min(axis=0), V.max(axis=0)
    extent = hi - lo
    longest = float(extent.max())
    check_extent(V)
    h = longest / resolution
    step = float(np.spacing(np.abs(np.concatenate([lo, hi])).max()))
    if h < PRECISION_STEPS * step:
        raise MeshError(f"the mesh (size {longest:.3g}) is too small for its distance from the origin "
                        f"({np.abs(np.concatenate([lo, hi])).max():.3g}): float64 resolves only {step:.3g} there, "
                        f"and a cell at resolution {resolution} is {h:.3g}; move it toward the origin or lower "
                        "the resolution")
    origin = lo - (pad + ORIGIN_JITTER) * h
    shape = np.ceil((hi - origin) / h).astype(np.int64) + pad
    return Grid(origin=origin, h=h, shape=shape, resolution=resolution)
