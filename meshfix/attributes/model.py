"""What a mesh carries besides its geometry: per-corner UVs, normals, colours, per-face materials.

The attributes are stored per *corner* (face ``f``, corner ``j``), never per vertex, so that a
UV or normal seam survives the welding of positions: two faces that share a vertex may give it
different UVs. Face ``f`` here is face ``f`` of the ``F`` that :func:`meshfix.io.read_mesh`
returns for the same file (polygons fan-triangulated in file order).

A missing value is NaN: a face without ``vt`` in an OBJ file, or a fill face whose UVs could not
be mapped, has NaN UV rows. A face without a material has material index -1.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from meshfix.errors import MeshfixWarning

CORNER_WIDTHS = {"uv": 2, "normal": 3, "color": 4}
"""The per-corner arrays of :class:`Attributes` and their widths: ``uv`` (m, 3, 2), ``normal``
(m, 3, 3), ``color`` (m, 3, 4) RGBA in [0, 1]."""


class AttributeWarning(MeshfixWarning):
    """Attribute data that could not be used (a bad ``vt`` index, a missing ``.mtl`` or texture,
    NaN UVs): the attribute is dropped, the geometry is read as usual."""


@dataclass(frozen=True, eq=False)
class Material:
    """One material, as a file names it.

    Attributes
    ----------
    name : str
    params : dict
        Its other settings as text, keyword -> value (``{"Kd": "0.8 0.8 0.8", "Ns": "10"}``),
        in file order; glTF's ``baseColorFactor`` is kept as ``"Kd"`` and ``"d"``.
    textures : dict
        Texture slot (``"map_Kd"``, ``"map_Bump"``, ...) -> the image file's absolute path.
    texture_options : dict
        Texture slot -> the options written before its path (``"-s 2 2 1"``), when any.
    images : dict
        Texture slot -> encoded image bytes (PNG or JPEG), for a texture embedded in the file
        (GLB) rather than named by a path.
    """

    name: str
    params: dict = field(default_factory=dict)
    textures: dict = field(default_factory=dict)
    texture_options: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Attributes:
    """The attributes of an ``m``-face mesh, apart from its geometry.

    Attributes
    ----------
    n_faces : int
        ``m``, the faces the arrays describe.
    uv : (m, 3, 2) float64 or None
    normal : (m, 3, 3) float64 or None
    color : (m, 3, 4) float64 or None
        RGBA in [0, 1] (an 8-bit colour ``c`` is ``c / 255``).
    material : (m,) int64 or None
        Index into ``materials``, -1 for none.
    materials : tuple of Material
    corner_properties : dict
        Other per-corner scalars, name -> (m, 3) float64 (PLY vertex properties).
    face_properties : dict
        Other per-face scalars, name -> (m,) float64 (PLY face properties).
    dropped : tuple of dict
        ``{"attribute": ..., "reason": ...}`` for each attribute the file had but that could
        not be used.
    source : str or None
        The file they were read from.
    files : tuple of str
        The other files they were read from (an OBJ's ``.mtl`` libraries and textures), which a
        writer must not overwrite.
    """

    n_faces: int
    uv: np.ndarray | None = None
    normal: np.ndarray | None = None
    color: np.ndarray | None = None
    material: np.ndarray | None = None
    materials: tuple = ()
    corner_properties: dict = field(default_factory=dict)
    face_properties: dict = field(default_factory=dict)
    dropped: tuple = ()
    source: str | None = None
    files: tuple = ()

    def __post_init__(self):
        m = int(self.n_faces)
        object.__setattr__(self, "n_faces", m)
        for name, width in CORNER_WIDTHS.items():
            a = getattr(self, name)
            if a is not None:
                a = np.asarray(a, dtype=np.float64)
                if a.shape != (m, 3, width):
                    raise ValueError(f"{name} must have shape ({m}, 3, {width}), got {a.shape}")
                object.__setattr__(self, name, a)
        if self.material is not None:
            mat = np.asarray(self.material, dtype=np.int64)
            if mat.shape != (m,):
                raise ValueError(f"material must have shape ({m},), got {mat.shape}")
            if len(mat) and (mat.min() < -1 or mat.max() >= len(self.materials)):
                raise ValueError(f"material indices must be in [-1, {len(self.materials)}), "
                                 f"got {mat.min()}..{mat.max()}")
            object.__setattr__(self, "material", mat)
        object.__setattr__(self, "materials", tuple(self.materials))
        for name, shape in (("corner_properties", (m, 3)), ("face_properties", (m,))):
            props = {k: np.asarray(v, dtype=np.float64) for k, v in getattr(self, name).items()}
            for key, value in props.items():
                if value.shape != shape:
                    raise ValueError(f"property {key!r} must have shape {shape}, got {value.shape}")
            object.__setattr__(self, name, props)
        object.__setattr__(self, "dropped", tuple(self.dropped))
        object.__setattr__(self, "files", tuple(str(f) for f in self.files))

    @property
    def empty(self) -> bool:
        """True when it carries nothing (no array, no material)."""
        return not self.names()

    def names(self) -> list[str]:
        """The attributes it carries: ``uv``, ``normal``, ``color``, ``material`` and the
        property names."""
        out = [n for n in (*CORNER_WIDTHS, "material") if getattr(self, n) is not None]
        return out + list(self.corner_properties) + list(self.face_properties)

    def summary(self) -> dict:
        """What it carries, for ``meshfix info``: per attribute the faces that have it, and the
        distinct values (UVs, normals, colours), the materials with their textures, the
        properties, and what was dropped. JSON-serializable."""
        out: dict = {}
        for name in CORNER_WIDTHS:
            a = getattr(self, name)
            if a is not None:
                ok = np.isfinite(a).all(axis=(1, 2))
                flat = a[ok].reshape(-1, a.shape[-1]) + 0.0
                out[name] = {"faces": int(ok.sum()), "distinct": int(len(np.unique(flat, axis=0)))}
        if self.material is not None:
            counts = np.bincount(self.material + 1, minlength=len(self.materials) + 1)
            out["materials"] = [{"name": m.name, "faces": int(counts[i + 1]),
                                 "textures": {**m.textures, **{k: "(embedded)" for k in m.images}}}
                                for i, m in enumerate(self.materials)]
            out["faces_without_material"] = int(counts[0])
        if self.corner_properties:
            out["corner_properties"] = sorted(self.corner_properties)
        if self.face_properties:
            out["face_properties"] = sorted(self.face_properties)
        out["dropped"] = [dict(d) for d in self.dropped]
        return out

    def with_dropped(self, attribute: str, reason: str, *, warn: bool = True, where: str = "") -> Attributes:
        """A copy without ``attribute`` (an array name, ``"material"``, ``"textures"`` or a
        property), with the reason recorded in ``dropped`` and, with ``warn``, given as an
        :class:`AttributeWarning`."""
        if warn:
            warnings.warn(f"{where}{': ' if where else ''}{attribute} dropped: {reason}",
                          AttributeWarning, stacklevel=3)
        changes: dict = {"dropped": (*self.dropped, {"attribute": attribute, "reason": reason})}
        if attribute in CORNER_WIDTHS:
            changes[attribute] = None
        elif attribute == "material":
            changes.update(material=None, materials=())
        elif attribute in self.corner_properties:
            changes["corner_properties"] = {k: v for k, v in self.corner_properties.items() if k != attribute}
        elif attribute in self.face_properties:
            changes["face_properties"] = {k: v for k, v in self.face_properties.items() if k != attribute}
        return replace(self, **changes)


def nonfinite_rows(values) -> int:
    """How many rows of a table of attribute values (``vt`` lines, PLY vertices) hold NaN or inf."""
    a = np.asarray(values, dtype=np.float64)
    return int((~np.isfinite(a)).reshape(len(a), -1).any(axis=1).sum()) if a.size else 0
