"""Watertight extraction of the winding number's 1/2 level set, and its certificate.

- :mod:`~meshfix.extract.grid`: the lattice both methods share;
- :mod:`~meshfix.extract.mc`: the dense libigl marching-cubes baseline;
- :mod:`~meshfix.extract.sparse`: the certified sparse extraction with exact crossings,
  built from :mod:`~meshfix.extract.active`, :mod:`~meshfix.extract.corner_labels` and
  :mod:`~meshfix.extract.level_crossings`;
- :mod:`~meshfix.extract.certify`: the checks every output must pass;
- :mod:`~meshfix.extract.metrics`: Chamfer and Hausdorff distances.
"""
