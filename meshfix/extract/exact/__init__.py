"""Exact repair: keep the input's own triangles wherever they bound the solid w > 1/2.

The pipeline (DESIGN.md §7, issue 10), one concept per module:

- :mod:`~meshfix.extract.exact.arrangement`: exact arrangement of the crossing
  faces, welded, with coincident faces merged into signed multiplicities;
- :mod:`~meshfix.extract.exact.patch_labels`: manifold patches and their straddle labels on w;
- :mod:`~meshfix.extract.exact.manifold_split`: kept non-manifold edges and vertices split into sheets;
- :mod:`~meshfix.extract.exact.holes`: hole loops of the kept faces;
- :mod:`~meshfix.extract.exact.hole_fill`: fill patches on the w = 1/2 sheet (or faired), with
  :mod:`~meshfix.extract.exact.sheet_projection`, :mod:`~meshfix.extract.exact.fairing` and
  :mod:`~meshfix.extract.exact.annulus`;
- :mod:`~meshfix.extract.exact.surface`: all of it, with a report (uncertified);
- :mod:`~meshfix.extract.exact.repair`: the exact method: the surface, decimated and certified.
"""

from meshfix.extract.exact.surface import FILLS, ExactResult, exact_surface

__all__ = ["FILLS", "ExactResult", "exact_surface"]
