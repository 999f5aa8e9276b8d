"""Per-corner and per-face attributes (UVs, normals, colours, materials, PLY properties): read
apart from the geometry, carried through a repair by its face map, and written back.

>>> from meshfix.attributes import carry_attributes, read_attributes, write_attributed  # doctest: +SKIP
>>> mesh = read_mesh("asset.obj"); attrs = read_attributes("asset.obj", mesh)  # doctest: +SKIP
>>> r = repair(mesh)  # doctest: +SKIP
>>> out, report = carry_attributes(mesh, attrs, r)  # doctest: +SKIP
>>> write_attributed("fixed.obj", r.V, r.F, out, certified=r.certified)  # doctest: +SKIP
"""

from meshfix.attributes.carry import carried_files, carry_attributes
from meshfix.attributes.model import AttributeWarning, Attributes, Material
from meshfix.attributes.read import ATTRIBUTE_FORMATS, read_attributes
from meshfix.attributes.transfer import Transfer, transfer_attributes, uv_charts
from meshfix.attributes.write import attributed_files, write_attributed

__all__ = ["ATTRIBUTE_FORMATS", "AttributeWarning", "Attributes", "Material", "Transfer",
           "attributed_files", "carried_files", "carry_attributes", "read_attributes", "transfer_attributes",
           "uv_charts", "write_attributed"]
