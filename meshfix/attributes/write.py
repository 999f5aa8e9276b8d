"""Writing a mesh with its attributes: OBJ (+ ``.mtl`` and embedded textures beside it), PLY, GLB/glTF."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from meshfix.attributes.gltf import gltf_bytes
from meshfix.attributes.model import AttributeWarning, Attributes
from meshfix.attributes.obj import obj_files
from meshfix.attributes.ply import ply_bytes
from meshfix.attributes.read import ATTRIBUTE_FORMATS
from meshfix.errors import MeshError
from meshfix.io import FLOAT32_FORMATS, atomic_write_bytes, check_float32, check_write_format, mesh_bytes


def attributed_files(path, V, F, attrs: Attributes | None, *, certified: bool = False) -> tuple[dict, list]:
    """The files that :func:`write_attributed` writes, path -> bytes, and what could not be written.

    The mesh's own file comes last. For a format without attributes (OFF, STL, 3MF) it is the
    geometry alone, and every attribute is listed as dropped.
    """
    p = Path(path)
    fmt = p.suffix.lower().lstrip(".")
    check_write_format(fmt, p)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    dropped: list[dict] = []
    if attrs is not None and attrs.n_faces != len(F):
        raise MeshError(f"{p}: the attributes describe {attrs.n_faces} faces but the mesh has {len(F)}")
    if attrs is None or attrs.empty or fmt not in ATTRIBUTE_FORMATS:
        if attrs is not None and not attrs.empty:
            dropped += [{"attribute": n, "reason": f".{fmt} files carry no attributes"} for n in attrs.names()]
        return {p: mesh_bytes((V, F), fmt, certified=certified, name=p)}, dropped
    if certified and fmt in FLOAT32_FORMATS:
        check_float32(p, fmt, V, F)
    try:
        if fmt == "obj":
            files = obj_files(p, V, F, attrs)
            files[p] = files.pop(p)  # last
        elif fmt == "ply":
            files = {p: ply_bytes(V, F, attrs)}
        else:
            files = {p: gltf_bytes(V, F, attrs, fmt, dropped)}
    except MeshError:
        raise
    except Exception as exc:  # a third-party exporter failing on odd attribute data: keep the geometry
        reason = f"cannot write them ({type(exc).__name__}: {exc})"
        dropped = [{"attribute": n, "reason": reason} for n in attrs.names()]
        return {p: mesh_bytes((V, F), fmt, certified=certified, name=p)}, dropped
    if fmt == "ply" and attrs.material is not None:
        dropped.append({"attribute": "material", "reason": ".ply files have no materials"})
    if fmt == "obj" and (attrs.corner_properties or attrs.face_properties):
        dropped += [{"attribute": n, "reason": ".obj files keep no extra properties"}
                    for n in (*attrs.corner_properties, *attrs.face_properties)]
    if fmt == "obj" and attrs.color is not None:
        alpha = attrs.color[..., 3]
        if (np.isfinite(alpha) & (alpha != 1.0)).any():
            dropped.append({"attribute": "color alpha", "reason": ".obj vertex colours have no alpha"})
    if fmt in ("glb", "gltf") and (attrs.corner_properties or attrs.face_properties):
        dropped += [{"attribute": n, "reason": f".{fmt} files keep no extra properties"}
                    for n in (*attrs.corner_properties, *attrs.face_properties)]
    return files, dropped


def write_attributed(path, V, F, attrs: Attributes | None, *, certified: bool = False) -> list[dict]:
    """Write a mesh with its attributes, every file atomically; the format comes from the extension.

    Parameters
    ----------
    path : str or Path
        ``.obj`` (its ``.mtl`` is written beside it, named after it, with texture paths relative
        to its folder when they can be; textures embedded in the materials are written beside it
        as PNG), ``.ply`` or ``.glb``/``.gltf``; other formats get the geometry alone.
    V : (n, 3) float64
    F : (m, 3) int64
    attrs : Attributes or None
        For the ``m`` faces of ``F``.
    certified : bool
        As in :func:`meshfix.io.write_mesh`: a float32 format (GLB) must keep the mesh certified.

    Returns
    -------
    list of dict
        ``{"attribute", "reason"}`` for what the format could not hold (also given as an
        :class:`~meshfix.attributes.AttributeWarning`).

    Raises
    ------
    MeshError
        For an unknown extension, a missing output folder, or attributes for another face count.
    """
    p = Path(path)
    if not p.parent.exists():
        raise MeshError(f"{p.parent}: output folder does not exist")
    files, dropped = attributed_files(p, V, F, attrs, certified=certified)
    for target, data in files.items():
        atomic_write_bytes(target, data)
    for d in dropped:
        warnings.warn(f"{p}: {d['attribute']} not written: {d['reason']}", AttributeWarning, stacklevel=2)
    return dropped
