"""Reading the attributes of a mesh file, matched face for face with :func:`meshfix.io.read_mesh`."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from meshfix.attributes.gltf import read_gltf_attributes
from meshfix.attributes.model import AttributeWarning, Attributes
from meshfix.attributes.obj import obj_carries_attributes, read_obj_attributes
from meshfix.attributes.ply import read_ply_attributes
from meshfix.mesh import Mesh

ATTRIBUTE_FORMATS = ("obj", "ply", "glb", "gltf")
"""Formats whose attributes meshfix reads and writes (OFF, STL and 3MF carry geometry only)."""


def read_attributes(path, mesh: Mesh) -> Attributes:
    """The per-corner and per-face attributes of a mesh file.

    Parameters
    ----------
    path : str or Path
        The file ``mesh`` was read from.
    mesh : Mesh
        ``read_mesh(path)`` (welded or not): face ``f`` of the result describes ``mesh.F[f]``.

    Returns
    -------
    Attributes
        Empty for formats without attributes (OFF, STL, 3MF). Attribute data that cannot be
        used is dropped, recorded in ``Attributes.dropped`` and given as an
        :class:`~meshfix.attributes.AttributeWarning`; the geometry is never affected.

    Example
    -------
    >>> mesh = read_mesh("textured.obj")  # doctest: +SKIP
    >>> attrs = read_attributes("textured.obj", mesh)  # doctest: +SKIP
    >>> attrs.uv.shape == (len(mesh.F), 3, 2)  # doctest: +SKIP
    True
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    m = len(mesh.F)
    if fmt not in ATTRIBUTE_FORMATS or (fmt == "obj" and not obj_carries_attributes(p)):
        return Attributes(m, source=str(p))
    try:
        if fmt == "obj":
            attrs, corners = read_obj_attributes(p)
        elif fmt == "ply":
            attrs, corners = read_ply_attributes(p)
        else:
            attrs, corners = read_gltf_attributes(p, fmt)
    except Exception as exc:  # geometry was read already: a reader that fails on the rest drops it all
        return _nothing(p, m, f"cannot read them ({type(exc).__name__}: {exc})")
    if attrs.n_faces != m or not np.array_equal(corners + 0.0, mesh.V[mesh.F]):
        return _nothing(p, m, "their faces do not match the mesh's (was it read from this file?)")
    for d in attrs.dropped:
        warnings.warn(f"{p}: {d['attribute']} dropped: {d['reason']}", AttributeWarning, stacklevel=2)
    return attrs


def _nothing(p: Path, m: int, reason: str) -> Attributes:
    warnings.warn(f"{p}: attributes dropped: {reason}", AttributeWarning, stacklevel=3)
    return Attributes(m, dropped=[{"attribute": "all", "reason": reason}], source=str(p))
