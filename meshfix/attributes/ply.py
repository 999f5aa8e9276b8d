"""PLY attributes: vertex and face properties, ASCII or binary, read per corner in the face order of
:func:`meshfix.io.read_mesh`, and written back as a binary PLY with one vertex per distinct
(position, corner values).

Vertex properties become per-corner values: ``red``/``green``/``blue``/``alpha`` the colour (8-bit
values / 255), ``nx``/``ny``/``nz`` the normal, ``s``/``t`` (or ``u``/``v``, ``texture_u``/
``texture_v``) the UV, and any other scalar a corner property. A face ``texcoord`` list gives
per-corner UVs too; other scalar face properties become face properties.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshfix.attributes.corners import fan, split_vertices
from meshfix.attributes.model import Attributes, nonfinite_rows

COLOR_NAMES = (("red", "green", "blue", "alpha"), ("r", "g", "b", "a"),
               ("diffuse_red", "diffuse_green", "diffuse_blue", "diffuse_alpha"))
NORMAL_NAMES = ("nx", "ny", "nz")
UV_NAMES = (("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))
POSITION_NAMES = ("x", "y", "z")
INDEX_NAMES = ("vertex_indices", "vertex_index")


def _columns(data) -> dict[str, np.ndarray]:
    """Property name -> its values, from trimesh's ASCII (dict) or binary (structured array) parse."""
    if isinstance(data, dict):
        return {k: (v.ravel() if isinstance(v, np.ndarray) and v.dtype != object and v.ndim == 2
                    and v.shape[1] == 1 else v) for k, v in data.items()}
    out = {}
    for name in data.dtype.names or ():
        col = data[name]
        out[name] = col["f1"] if col.dtype.names and "f1" in col.dtype.names else col
    return out


def _scale(col: np.ndarray) -> np.ndarray:
    """A colour channel in [0, 1]: integer channels are divided by their type's maximum."""
    if np.issubdtype(col.dtype, np.integer):
        return col.astype(np.float64) / float(np.iinfo(col.dtype).max)
    return col.astype(np.float64)


def read_ply_attributes(p: Path) -> tuple[Attributes, np.ndarray]:
    """The attributes of a PLY file, and the position of every corner (to match them with the mesh)."""
    from trimesh.exchange import ply

    with open(p, "rb") as fh:
        elements, is_ascii, _ = ply._parse_header(fh)
        (ply._ply_ascii if is_ascii else ply._ply_binary)(elements, fh)
    vcols = _columns(elements["vertex"]["data"])
    fcols = _columns(elements["face"]["data"]) if "face" in elements else {}
    index_name = next(n for n in INDEX_NAMES if n in fcols)
    polys = fcols.pop(index_name)
    F, poly_of, corner_of = _fan_all(polys)  # (m, 3) vertices, (m,) polygon, (m, 3) corner in it
    m = len(F)
    dropped: list[dict] = []
    V = np.stack([np.asarray(vcols.pop(k), dtype=np.float64) for k in POSITION_NAMES], axis=1)

    def take(names, width):
        if not all(n in vcols for n in names[:width]):
            return None
        table = np.stack([np.asarray(vcols.pop(n)) for n in names[:width]], axis=1)
        return table

    color = None
    for names in COLOR_NAMES:
        if all(n in vcols for n in names[:3]):
            chans = [_scale(vcols.pop(n)) for n in names[:3]]
            chans.append(_scale(vcols.pop(names[3])) if names[3] in vcols else np.ones(len(V)))
            color = _checked(np.stack(chans, axis=1), "color", "vertex colours", dropped)
            color = None if color is None else color[F]
            break
    normal = take(NORMAL_NAMES, 3)
    if normal is not None:
        normal = _checked(normal.astype(np.float64), "normal", "vertex normals", dropped)
        normal = None if normal is None else normal[F]
    uv = None
    for names in UV_NAMES:
        table = take(names, 2)
        if table is not None:
            table = _checked(table.astype(np.float64), "uv", "vertex texture coordinates", dropped)
            uv = None if table is None else table[F]
            break
    if uv is None and "texcoord" in fcols:
        uv = _face_texcoords(fcols.pop("texcoord"), polys, poly_of, corner_of, dropped)
    corner_props, face_props = {}, {}
    for name, col in vcols.items():
        if isinstance(col, np.ndarray) and col.dtype != object and col.ndim == 1:
            corner_props[name] = col.astype(np.float64)[F]
        else:
            dropped.append({"attribute": name, "reason": "a list property of vertices is not carried"})
    for name, col in fcols.items():
        if isinstance(col, np.ndarray) and col.dtype != object and col.ndim == 1:
            face_props[name] = col.astype(np.float64)[poly_of]
        else:
            dropped.append({"attribute": name, "reason": "a list property of faces is not carried"})
    attrs = Attributes(m, uv=uv, normal=normal, color=color, corner_properties=corner_props,
                       face_properties=face_props, dropped=dropped, source=str(p))
    return attrs, V[F]


def _checked(table: np.ndarray, name: str, what: str, dropped: list):
    bad = nonfinite_rows(table)
    if bad:
        dropped.append({"attribute": name, "reason": f"{bad} {what} hold NaN or inf"})
        return None
    return table


def _fan_all(polys) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fan triangles of every polygon in order: vertices, polygon of each, corners in it."""
    if isinstance(polys, np.ndarray) and polys.dtype != object:
        polys = polys.astype(np.int64).reshape(len(polys), -1)
        k = polys.shape[1]
        t = fan(k)  # (k-2, 3)
        F = polys[:, t].reshape(-1, 3)
        poly_of = np.repeat(np.arange(len(polys)), k - 2)
        return F, poly_of, np.tile(t, (len(polys), 1))
    F, poly_of, corner_of = [], [], []
    for i, poly in enumerate(polys):
        t = fan(len(poly))
        F.append(np.asarray(poly, dtype=np.int64)[t])
        poly_of.append(np.full(len(t), i))
        corner_of.append(t)
    if not F:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
    return np.concatenate(F), np.concatenate(poly_of), np.concatenate(corner_of)


def _face_texcoords(tex, polys, poly_of, corner_of, dropped):
    """Per-corner UVs from a face ``texcoord`` list (two values per polygon corner)."""
    sizes = [len(p) for p in polys]
    lists = [np.asarray(t, dtype=np.float64).ravel() for t in tex]
    if any(len(t) != 2 * k for t, k in zip(lists, sizes)):
        dropped.append({"attribute": "uv", "reason": "a face texcoord list does not give 2 values "
                                                      "per corner"})
        return None
    starts = np.cumsum([0, *sizes[:-1]])
    flat = np.concatenate(lists).reshape(-1, 2) if lists else np.zeros((0, 2))
    if nonfinite_rows(flat):
        dropped.append({"attribute": "uv", "reason": f"{nonfinite_rows(flat)} face texture coordinates "
                                                      "hold NaN or inf"})
        return None
    return flat[starts[poly_of][:, None] + corner_of]


def ply_bytes(V: np.ndarray, F: np.ndarray, attrs: Attributes) -> bytes:
    """A binary little-endian PLY of the mesh with its attributes: positions, normals, UVs and
    properties as ``double``, colours as ``uchar`` when they are all 8-bit values (else ``double``).

    A per-vertex format cannot say "no value": NaN UVs and normals (unmapped fill faces) are
    written as 0, NaN colours as opaque black.
    """
    arrays, names = [], []
    if attrs.normal is not None:
        arrays.append(np.nan_to_num(attrs.normal, nan=0.0))
        names.append(NORMAL_NAMES)
    color8 = None
    if attrs.color is not None:
        col = np.nan_to_num(attrs.color, nan=0.0)
        col[np.isnan(attrs.color[..., 3]), 3] = 1.0
        scaled = col * 255.0
        color8 = bool(np.all((scaled == np.round(scaled)) & (scaled >= 0) & (scaled <= 255)))
        channels = 4 if (col[..., 3] != 1.0).any() else 3
        arrays.append(col[..., :channels])
        names.append(COLOR_NAMES[0][:channels])
    if attrs.uv is not None:
        arrays.append(np.nan_to_num(attrs.uv, nan=0.0))
        names.append(UV_NAMES[0])
    for name, values in attrs.corner_properties.items():
        arrays.append(values[..., None])
        names.append((name,))
    origin, F_new, values = split_vertices(F, arrays)
    P = np.asarray(V, dtype=np.float64)[origin]
    vdtype = [(n, "<f8") for n in POSITION_NAMES]
    for group in names:
        t = "u1" if group and group[0] in COLOR_NAMES[0] and color8 else "<f8"
        vdtype += [(n, t) for n in group]
    vert = np.empty(len(origin), dtype=vdtype)
    for k, n in enumerate(POSITION_NAMES):
        vert[n] = P[:, k]
    for group, vals in zip(names, values):
        scale = 255.0 if group[0] in COLOR_NAMES[0] and color8 else 1.0
        for k, n in enumerate(group):
            vert[n] = np.round(vals[:, k] * scale) if scale != 1.0 else vals[:, k]
    fdtype = [(" count", "u1"), (" vertex_indices", "<i4", (3,))] + [(n, "<f8") for n in attrs.face_properties]
    faces = np.empty(len(F_new), dtype=fdtype)
    faces[" count"] = 3
    faces[" vertex_indices"] = F_new
    for n, vals in attrs.face_properties.items():
        faces[n] = vals
    header = ["ply", "format binary_little_endian 1.0", "comment written by meshfix",
              f"element vertex {len(vert)}"]
    header += [f"property {'uchar' if t == 'u1' else 'double'} {n}" for n, t in vdtype]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header += [f"property double {n}" for n in attrs.face_properties]
    header.append("end_header")
    return ("\n".join(header) + "\n").encode() + vert.tobytes() + faces.tobytes()
