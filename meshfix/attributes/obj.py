"""OBJ attributes: ``vt``, ``vn``, vertex colours (``v x y z r g b``), ``usemtl`` and the ``.mtl``
files of ``mtllib``, read per corner in the face order of :func:`meshfix.io.read_mesh`, and written
back with the ``.mtl`` beside the OBJ."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from meshfix.attributes.corners import split_vertices, unique_rows
from meshfix.attributes.model import Attributes, Material, nonfinite_rows

TEXTURE_KEYS = ("map_ka", "map_kd", "map_ks", "map_ke", "map_ns", "map_d", "map_bump", "bump", "disp",
                "decal", "refl", "norm", "map_pr", "map_pm", "map_ps", "map_kn")
"""``.mtl`` keywords (lower case) whose value is an image file."""
_OPTION_ARGS = {"-blendu": 1, "-blendv": 1, "-boost": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3,
                "-texres": 1, "-clamp": 1, "-bm": 1, "-imfchan": 1, "-type": 1, "-cc": 1}


class _Index:
    """One OBJ index table (``vt`` or ``vn``): resolves face references and remembers the first bad one."""

    def __init__(self, what: str):
        self.what = what
        self.count = 0
        self.bad: str | None = None

    def resolve(self, token: str, lineno: int) -> int:
        """0-based index of ``token`` (-1 for none; -2 for a bad one, recorded)."""
        if not token:
            return -1
        try:
            i = int(token)
        except ValueError:
            return self._fail(f"line {lineno}: bad {self.what} index {token!r}")
        if i > 0:
            return i - 1  # forward references are allowed; checked against the count at the end
        if i == 0 or self.count + i < 0:
            return self._fail(f"line {lineno}: {self.what} index {i} refers to no {self.what} line")
        return self.count + i

    def _fail(self, message: str) -> int:
        if self.bad is None:
            self.bad = message
        return -2


_ATTRIBUTE_KEYS = (b"vt", b"vn", b"usemtl", b"/")
"""Bytes without which an OBJ has no ``vt``, ``vn`` or ``usemtl`` line and no ``v/t/n`` reference."""
_ATTRIBUTE_RECORD = re.compile(
    rb"^[ \t]*(?:(?:vt|vn|usemtl)(?:[ \t]|$)|f[ \t][^\n]*/|v(?:[ \t]+[^ \t\n]+){6}[ \t]*$)", re.M)
"""A line that gives an OBJ an attribute: ``vt``, ``vn``, ``usemtl``, a face with ``/`` (``vt``/``vn``
references, kept or dropped) or ``v x y z r g b`` (a vertex colour)."""
_COLOUR_RECORD = re.compile(rb"^[ \t]*v(?:[ \t]+[^ \t\n]+){6}[ \t]*$", re.M)
_PLAIN_BYTES = b"\t\n" + bytes(range(0x20, 0x7F))
"""Bytes for which ``str.split`` splits as at spaces and tabs (no CR, form feed or non-ASCII)."""


def obj_carries_attributes(p: Path) -> bool:
    """False when the OBJ at ``p`` has no line :func:`read_obj_attributes` would make an attribute of
    (only ``v x y z`` positions, plain ``f`` indices, comments, groups, ``mtllib``): it reads as
    empty :class:`Attributes`, so there is nothing to read line by line (a second of Python on a
    70k-face file). True for anything else, and for a file with bytes this scan does not judge."""
    data = p.read_bytes()
    if data.translate(None, _PLAIN_BYTES):
        return True
    if any(key in data for key in _ATTRIBUTE_KEYS):
        return bool(_ATTRIBUTE_RECORD.search(data))
    return bool(_COLOUR_RECORD.search(data))


def read_obj_attributes(p: Path) -> tuple[Attributes, np.ndarray]:
    """The attributes of an OBJ file, and the position of every corner (to match them with the mesh).

    Returns
    -------
    Attributes
        Per corner of the fan-triangulated faces in file order; faces without ``vt`` (or ``vn``)
        have NaN rows.
    corners : (m, 3, 3) float64
        The position of each corner, as the file gives it.
    """
    where = str(p)
    verts: list = []
    colors: list = []
    uvs: list = []
    normals: list = []
    tri_v: list = []
    tri_t: list = []
    tri_n: list = []
    face_mat: list = []
    vt, vn = _Index("vt"), _Index("vn")
    names: dict[str, int] = {}
    current = -1
    mtllibs: list[str] = []
    with open(p, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split()
            if not parts:
                continue
            key = parts[0]
            if key == "v":
                verts.append(parts[1:4])
                colors.append(parts[4:7] if len(parts) == 7 else None)
            elif key == "vt":
                uvs.append((parts[1:] + ["0", "0"])[:2])
                vt.count += 1
            elif key == "vn":
                normals.append(parts[1:4])
                vn.count += 1
            elif key == "f":
                pv, pt, pn = [], [], []
                for tok in parts[1:]:
                    s = tok.split("/")
                    i = int(s[0])
                    pv.append(i - 1 if i > 0 else len(verts) + i)
                    pt.append(vt.resolve(s[1] if len(s) > 1 else "", lineno))
                    pn.append(vn.resolve(s[2] if len(s) > 2 else "", lineno))
                for a, b in ((0, i) for i in range(1, len(pv) - 1)):
                    tri_v.append((pv[a], pv[b], pv[b + 1]))
                    tri_t.append((pt[a], pt[b], pt[b + 1]))
                    tri_n.append((pn[a], pn[b], pn[b + 1]))
                    face_mat.append(current)
            elif key == "usemtl":
                name = line.split(None, 1)[1].strip() if len(parts) > 1 else ""
                current = names.setdefault(name, len(names))
            elif key == "mtllib" and len(parts) > 1:
                mtllibs.append(line.split(None, 1)[1].strip())
    m = len(tri_v)
    F = np.array(tri_v, dtype=np.int64).reshape(m, 3)
    V = np.array(verts, dtype=np.float64).reshape(-1, 3)
    dropped: list[dict] = []
    uv = _gather(uvs, np.array(tri_t, dtype=np.int64).reshape(m, 3), vt, 2, "uv", dropped)
    normal = _gather(normals, np.array(tri_n, dtype=np.int64).reshape(m, 3), vn, 3, "normal", dropped)
    color = None
    if any(c is not None for c in colors):
        table = np.array([c if c is not None else ["nan"] * 3 for c in colors], dtype=np.float64)
        if np.nanmax(table, initial=0.0) > 1.0:  # 0-255 colours
            table = table / 255.0
        table = np.concatenate([table, np.ones((len(table), 1))], axis=1)
        color = table[F]
    material, materials, files = None, (), []
    if names:
        material = np.array(face_mat, dtype=np.int64)
        materials = _materials(p, list(names), mtllibs, dropped, files)
        files += [t for mat in materials for t in mat.textures.values()]
    attrs = Attributes(m, uv=uv, normal=normal, color=color, material=material, materials=materials,
                       dropped=dropped, source=where, files=files)
    return attrs, V[F]


def _gather(table: list, idx: np.ndarray, index: _Index, width: int, name: str, dropped: list):
    """Per-corner values from an OBJ table, or None (with the reason in ``dropped``) when a face
    refers past it or the table holds a non-number."""
    if not table:
        if index.bad is None and (idx >= 0).any():
            index.bad = f"faces refer to {index.what} lines but the file has none"
        if index.bad is not None:
            dropped.append({"attribute": name, "reason": index.bad})
        return None
    if index.bad is None and idx.max(initial=-1) >= len(table):
        line = int(np.argmax((idx >= len(table)).any(axis=1)))
        index.bad = (f"face {line} refers to {index.what} {int(idx.max()) + 1} but the file has only "
                     f"{len(table)} {index.what} lines")
    if index.bad is not None:
        dropped.append({"attribute": name, "reason": index.bad})
        return None
    try:
        values = np.array(table, dtype=np.float64).reshape(-1, width)
    except ValueError:
        dropped.append({"attribute": name, "reason": f"a {index.what} line holds a non-number"})
        return None
    bad = nonfinite_rows(values)
    if bad:
        dropped.append({"attribute": name, "reason": f"{bad} {index.what} lines hold NaN or inf"})
        return None
    out = np.full((*idx.shape, width), np.nan)
    has = idx >= 0
    out[has] = values[idx[has]]
    return out


def _materials(p: Path, names: list[str], mtllibs: list[str], dropped: list, files: list) -> tuple:
    """The materials named by ``usemtl``, in order of first use, with what the ``.mtl`` files say
    (their paths go into ``files``)."""
    found: dict[str, Material] = {}
    libs = []
    for lib in mtllibs:  # "mtllib a.mtl b.mtl" names two files, unless one file has that name
        libs += [lib] if _find(p.parent, lib) is not None else lib.split()
    for lib in libs:
        path = _find(p.parent, lib)
        if path is not None:
            files.append(str(path))
        if path is None:
            dropped.append({"attribute": "mtl", "reason": f"material library {lib!r} not found beside "
                            f"{p.name}: materials kept by name only"})
            continue
        try:
            found.update(read_mtl(path, dropped))
        except OSError as exc:
            dropped.append({"attribute": "mtl", "reason": f"cannot read {path}: {exc.strerror or exc}"})
    missing = [n for n in names if n not in found]
    if missing and found:
        dropped.append({"attribute": "mtl", "reason": f"{len(missing)} materials used but not defined "
                        f"(first: {missing[0]!r}): kept by name only"})
    return tuple(found.get(n, Material(n)) for n in names)


def _find(folder: Path, name: str) -> Path | None:
    """``name`` (as an OBJ or MTL file writes it, maybe with backslashes) relative to ``folder``."""
    for cand in (name, name.replace("\\", "/")):
        path = Path(cand) if os.path.isabs(cand) else folder / cand
        if path.is_file():
            return path.resolve()
    return None


def read_mtl(path: Path, dropped: list) -> dict[str, Material]:
    """The materials of a ``.mtl`` file; a texture that is not found is dropped and recorded."""
    out: dict[str, Material] = {}
    cur: Material | None = None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            parts = line.split(None, 1)
            if not parts or parts[0].startswith("#"):
                continue
            key, rest = parts[0], (parts[1].strip() if len(parts) > 1 else "")
            if key == "newmtl":
                cur = out[rest] = Material(rest)
            elif cur is None:
                continue
            elif key.lower() in TEXTURE_KEYS:
                options, name = _split_options(rest)
                tex = _find(path.parent, name)
                if tex is None:
                    dropped.append({"attribute": "texture", "reason": f"{key} of material {cur.name!r}: "
                                    f"image {name!r} not found beside {path.name}"})
                    continue
                cur.textures[key] = str(tex)
                if options:
                    cur.texture_options[key] = options
            else:
                cur.params[key] = rest
    return out


def _split_options(rest: str) -> tuple[str, str]:
    """(options, file name) of a texture line such as ``-s 2 2 1 -clamp on wood.png``."""
    tokens = rest.split()
    i = 0
    while i < len(tokens) and tokens[i].lower() in _OPTION_ARGS:
        n = _OPTION_ARGS[tokens[i].lower()]
        j = i + 1
        while j < len(tokens) - 1 and j <= i + n:
            j += 1
        i = j
    return " ".join(tokens[:i]), " ".join(tokens[i:])


def obj_files(path: Path, V: np.ndarray, F: np.ndarray, attrs: Attributes) -> dict[Path, bytes]:
    """The files of an OBJ with its attributes: the OBJ, and its ``.mtl`` (named after it) and the
    textures embedded in the materials, when it has materials. Texture paths are written relative to
    the OBJ's folder when they can be."""
    files: dict[Path, bytes] = {}
    lines = ["# written by meshfix"]
    mtl_name = path.with_suffix(".mtl").name
    if attrs.material is not None and attrs.materials:
        lines.append(f"mtllib {mtl_name}")
        files.update(_mtl_files(path, attrs.materials))
    if attrs.color is not None:
        # OBJ colours are per vertex: split the vertices whose corners carry different colours
        origin, F, (col,) = split_vertices(F, [attrs.color[..., :3]])
        V = V[origin]
        lines += [f"v {x!r} {y!r} {z!r} {r!r} {g!r} {b!r}" for (x, y, z), (r, g, b) in zip(V.tolist(), col.tolist())]
    else:
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    m = len(F)
    refs = [F + 1]  # (m, 3) 1-based v, then vt and vn (0: none)
    for values, key in ((attrs.uv, "vt"), (attrs.normal, "vn")):
        idx = np.zeros((m, 3), dtype=np.int64)
        if values is not None:
            ok = np.isfinite(values).all(axis=(1, 2))  # (m,) faces that have this attribute
            table, index = unique_rows(values[ok].reshape(-1, values.shape[-1]))
            lines += [f"{key} " + " ".join(repr(x) for x in row) for row in table.tolist()]
            idx[ok] = index.reshape(-1, 3) + 1
        refs.append(idx)
    v, t, n = refs
    has_t, has_n = t[:, 0] > 0, n[:, 0] > 0  # (m,)
    faces = np.empty(m, dtype=object)
    for kind, template, cols in ((~has_t & ~has_n, "f %d %d %d", [v]),
                                 (has_t & ~has_n, "f %d/%d %d/%d %d/%d", [v, t]),
                                 (~has_t & has_n, "f %d//%d %d//%d %d//%d", [v, n]),
                                 (has_t & has_n, "f %d/%d/%d %d/%d/%d %d/%d/%d", [v, t, n])):
        if kind.any():
            rows = np.stack([c[kind] for c in cols], axis=2).reshape(int(kind.sum()), -1)
            faces[kind] = [template % tuple(r) for r in rows.tolist()]
    mats = attrs.material if attrs.material is not None and attrs.materials else None
    if mats is None:
        lines += faces.tolist()
    else:
        # a usemtl line where the material changes (faces without one stay under the last)
        named = np.flatnonzero(mats >= 0)
        change = named[np.r_[True, mats[named][1:] != mats[named][:-1]]] if len(named) else named
        start = 0
        for f in change.tolist():
            lines += faces[start:f].tolist()
            lines.append(f"usemtl {attrs.materials[mats[f]].name}")
            start = f
        lines += faces[start:].tolist()
    files[path] = ("\n".join(lines) + "\n").encode()
    return files


def _mtl_files(path: Path, materials) -> dict[Path, bytes]:
    """The ``.mtl`` beside ``path`` and any embedded texture images, written out as files."""
    files: dict[Path, bytes] = {}
    lines = ["# written by meshfix"]
    folder = path.parent.resolve()
    for k, mat in enumerate(materials):
        lines.append(f"newmtl {mat.name}")
        lines += [f"{key} {value}".rstrip() for key, value in mat.params.items()]
        textures = dict(mat.textures)
        for slot, data in mat.images.items():
            ext = ".jpg" if data[:3] == b"\xff\xd8\xff" else ".png"
            image = path.with_name(f"{path.stem}_{k}_{slot}{ext}")
            files[image] = data
            textures[slot] = str(image.resolve())
        for slot, tex in textures.items():
            try:
                shown = os.path.relpath(tex, folder)
            except ValueError:  # another drive (Windows)
                shown = tex
            options = mat.texture_options.get(slot, "")
            lines.append(f"{slot} {options + ' ' if options else ''}{shown}")
        lines.append("")
    files[path.with_suffix(".mtl")] = ("\n".join(lines) + "\n").encode()
    return files
