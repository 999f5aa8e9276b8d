"""Inside and outside: the generalized winding number and its angle-valued view."""

from meshfix.winding.angle_valued import (
    BallBounds,
    Boundary,
    boundary,
    fill_solid_angle,
    fill_solid_angle_gradient,
)
from meshfix.winding.gwn import winding_number
from meshfix.winding.singular import edge_components, singular_edges

__all__ = [
    "BallBounds",
    "Boundary",
    "boundary",
    "edge_components",
    "fill_solid_angle",
    "fill_solid_angle_gradient",
    "singular_edges",
    "winding_number",
]
