"""Exact repair: keep the input's own triangles wherever they bound the solid w > 1/2.

The pipeline (DESIGN.md §7, issue 10), one concept per module:

- :mod:`~meshfix.extract.exact.arrangement`: exact arrangement of the crossing
  faces, welded, with coincident faces merged into signed multiplicities;
- :mod:`~meshfix.extract.exact.labels`: manifold patches and their straddle labels on w;
- :mod:`~meshfix.extract.exact.sheets`: kept non-manifold edges and vertices split into sheets;
- :mod:`~meshfix.extract.exact.holes`: hole loops of the kept faces;
- :mod:`~meshfix.extract.exact.fill`: fill patches on the w = 1/2 sheet (or faired);
- :mod:`~meshfix.extract.exact.pipeline`: all of it, with a report.
"""

from meshfix.extract.exact.pipeline import FILLS, ExactResult, exact_repair

__all__ = ["FILLS", "ExactResult", "exact_repair"]
