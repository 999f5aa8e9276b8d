"""The small, immutable triangle mesh that flows through meshfix."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from meshfix._validate import as_mesh


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh as read from a file.

    Attributes
    ----------
    V : (n, 3) float64
        Vertex positions.
    F : (m, 3) int64
        Triangles as indices into ``V``. Degenerate faces are kept: they are
        counted by the diagnostics, never dropped silently.
    name : str
        A short name, by default the file stem.
    source_format : str
        Lower-case format it was read from (``"obj"``, ``"stl"``, ...), or
        ``"array"`` for meshes built in memory.
    path : str or None
        The resolved path it was read from, so that writers can refuse to
        overwrite it.
    welded_vertices : int
        How many vertices were merged because their coordinates were
        bit-identical (0 when welding was off).
    polygons_triangulated : int
        How many faces with more than three corners were fan-triangulated.
    """

    V: np.ndarray
    F: np.ndarray
    name: str = "mesh"
    source_format: str = "array"
    path: str | None = None
    welded_vertices: int = 0
    polygons_triangulated: int = 0
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        V, F = as_mesh(self.V, self.F)
        V.setflags(write=False)
        F.setflags(write=False)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "F", F)

    @classmethod
    def from_arrays(cls, V, F, name: str = "mesh") -> Mesh:
        """Build a mesh from arrays, validating them."""
        return cls(V=V, F=F, name=name)

    @property
    def bbox(self) -> np.ndarray:
        """(2, 3) float64: the min and max corners."""
        return np.stack([self.V.min(axis=0), self.V.max(axis=0)])

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal."""
        lo, hi = self.bbox
        return float(np.linalg.norm(hi - lo))
