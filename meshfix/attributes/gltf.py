"""glTF/GLB attributes through trimesh (``process=False``): ``TEXCOORD_0``, ``NORMAL``, ``COLOR_0``
and the materials (base colour factor and texture, normal and emissive textures), read per corner in
the face order of :func:`meshfix.io.read_mesh` (trimesh's scene nodes in its order, with their
transforms: the primitives of one mesh in file order, sibling nodes in reverse), and written back as
one mesh with one primitive per run of faces with the same material, in face order, so that reading
the file gives the faces in the order they were written.
"""

from __future__ import annotations

import io as _bytes_io
import json
import struct
from pathlib import Path

import numpy as np

from meshfix.attributes.corners import split_vertices
from meshfix.attributes.model import Attributes, Material, nonfinite_rows

TEXTURE_SLOTS = {"baseColorTexture": "map_Kd", "normalTexture": "norm", "emissiveTexture": "map_Ke",
                 "metallicRoughnessTexture": "map_Pm"}
"""glTF texture -> the ``.mtl`` slot it is kept under."""


def read_gltf_attributes(p: Path, fmt: str) -> tuple[Attributes, np.ndarray]:
    """The attributes of a glTF/GLB file, and the position of every corner (to match them with the mesh)."""
    import trimesh

    loaded = trimesh.load(str(p), file_type=fmt, process=False, force="scene")
    parts = []
    mat_index: dict[int, int] = {}
    materials: list[Material] = []
    dropped: list[dict] = []
    for node in loaded.graph.nodes_geometry:
        transform, name = loaded.graph[node]
        geom = loaded.geometry[name]
        if not (isinstance(geom, trimesh.Trimesh) and len(geom.faces)):
            continue
        F = np.asarray(geom.faces, dtype=np.int64)
        V = np.asarray(geom.vertices, dtype=np.float64) @ transform[:3, :3].T + transform[:3, 3]
        part = {"corners": V[F], "m": len(F)}
        visual = geom.visual
        uv = getattr(visual, "uv", None)
        if uv is not None and len(uv) == len(geom.vertices):
            part["uv"] = np.asarray(uv, dtype=np.float64)[:, :2][F]
        if "vertex_normals" in geom._cache.cache:  # the file's NORMAL (trimesh computes them otherwise)
            N = np.asarray(geom.vertex_normals, dtype=np.float64)
            if not np.array_equal(transform[:3, :3], np.eye(3)):
                N = N @ np.linalg.inv(transform[:3, :3])  # normals go by the inverse transpose
                N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
            part["normal"] = N[F]
        colors, per, count = None, F, len(geom.vertices)
        if getattr(visual, "kind", None) == "vertex":
            colors = visual.vertex_colors
        elif getattr(visual, "kind", None) == "face":
            colors, per, count = visual.face_colors, np.repeat(np.arange(len(F))[:, None], 3, axis=1), len(F)
        elif "color" in getattr(visual, "vertex_attributes", {}):
            colors = visual.vertex_attributes["color"]
        if colors is not None and len(colors) == count:
            c = np.asarray(colors)
            c = c.astype(np.float64) / 255.0 if np.issubdtype(c.dtype, np.integer) else c.astype(np.float64)
            if c.shape[1] == 3:
                c = np.concatenate([c, np.ones((len(c), 1))], axis=1)
            part["color"] = c[per]
        mat = getattr(visual, "material", None)
        if mat is not None:
            if id(mat) not in mat_index:
                mat_index[id(mat)] = len(materials)
                materials.append(_material(mat, len(materials)))
            part["material"] = mat_index[id(mat)]
        parts.append(part)
    m = sum(q["m"] for q in parts)
    corners = np.concatenate([q["corners"] for q in parts]) if parts else np.zeros((0, 3, 3))
    arrays = {}
    for name, width in (("uv", 2), ("normal", 3), ("color", 4)):
        if any(name in q for q in parts):
            arrays[name] = np.concatenate([q.get(name, np.full((q["m"], 3, width), np.nan)) for q in parts])
            finite_or_missing = np.isfinite(arrays[name]) | np.isnan(arrays[name]).all(axis=(1, 2))[:, None, None]
            if not finite_or_missing.all():
                bad = nonfinite_rows(arrays[name][~finite_or_missing.all(axis=(1, 2))])
                dropped.append({"attribute": name, "reason": f"{bad} faces have NaN or inf values"})
                del arrays[name]
    material = None
    if materials:
        material = np.concatenate([np.full(q["m"], q.get("material", -1), dtype=np.int64) for q in parts])
    attrs = Attributes(m, **arrays, material=material, materials=materials, dropped=dropped, source=str(p))
    return attrs, corners


def _material(mat, k: int) -> Material:
    """A trimesh material as a :class:`Material`: colour factors as ``Kd``/``d``, textures as PNG bytes."""
    out = Material(getattr(mat, "name", None) or f"material_{k}")
    factor = getattr(mat, "baseColorFactor", None)
    if factor is None:
        factor = getattr(mat, "diffuse", None)
    if factor is not None:
        f = np.asarray(factor)
        f = f / 255.0 if np.issubdtype(f.dtype, np.integer) else f
        out.params["Kd"] = " ".join(repr(float(x)) for x in f[:3])
        if len(f) > 3:
            out.params["d"] = repr(float(f[3]))
    for key, value in (("metallicFactor", "Pm"), ("roughnessFactor", "Pr")):
        if getattr(mat, key, None) is not None:
            out.params[value] = repr(float(getattr(mat, key)))
    images = {slot: getattr(mat, key, None) for key, slot in TEXTURE_SLOTS.items()}
    if images["map_Kd"] is None and getattr(mat, "image", None) is not None:  # a SimpleMaterial
        images["map_Kd"] = mat.image
    for slot, image in images.items():
        if image is not None:
            buf = _bytes_io.BytesIO()
            image.save(buf, format="PNG")
            out.images[slot] = buf.getvalue()
    return out


def gltf_bytes(V: np.ndarray, F: np.ndarray, attrs: Attributes, fmt: str, dropped: list) -> bytes:
    """A GLB (or self-contained glTF) of the mesh with its attributes.

    One mesh with one primitive per run of consecutive faces with the same material, in face order
    (:func:`_one_mesh`), vertices split where their corners differ. NaN UVs and normals (unmapped fill
    faces) are written as 0. A texture whose file is gone is left out and recorded in ``dropped``.
    """
    import trimesh
    from trimesh.exchange.gltf import export_glb, export_gltf

    m = len(F)
    mat = attrs.material if attrs.material is not None else np.full(m, -1, dtype=np.int64)
    built = [_pbr(x, dropped) for x in attrs.materials]
    cuts = np.flatnonzero(np.diff(mat)) + 1
    scene = trimesh.Scene()
    for k, (a, b) in enumerate(zip([0, *cuts.tolist()], [*cuts.tolist(), m])):
        arrays = [np.nan_to_num(getattr(attrs, n)[a:b], nan=0.0) for n in ("uv", "normal", "color")
                  if getattr(attrs, n) is not None]
        origin, Fk, values = split_vertices(F[a:b], arrays)
        vals = dict(zip([n for n in ("uv", "normal", "color") if getattr(attrs, n) is not None], values))
        kwargs = {}
        if "normal" in vals:
            kwargs["vertex_normals"] = vals["normal"]
        mesh = trimesh.Trimesh(vertices=np.asarray(V, dtype=np.float64)[origin], faces=Fk, process=False, **kwargs)
        colors = None
        if "color" in vals:
            colors = np.clip(np.round(vals["color"] * 255.0), 0, 255).astype(np.uint8)
        material = built[mat[a]] if mat[a] >= 0 else None
        if material is not None or "uv" in vals:
            mesh.visual = trimesh.visual.TextureVisuals(uv=vals.get("uv"), material=material)
            if colors is not None:
                mesh.visual.vertex_attributes["color"] = colors
        elif colors is not None:
            mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colors)
        if "normal" in vals:
            mesh.vertex_normals = vals["normal"]  # the visual's setter may have cleared the cache
        scene.add_geometry(mesh, geom_name=f"part_{k:05d}", node_name=f"part_{k:05d}")
    include_normals = attrs.normal is not None
    if fmt == "gltf":
        text = export_gltf(scene, embed_buffers=True, include_normals=include_normals,
                           unitize_normals=False)["model.gltf"]
        return json.dumps(_one_mesh(json.loads(text))).encode()
    return _glb_with_json(export_glb(scene, include_normals=include_normals, unitize_normals=False), _one_mesh)


def _one_mesh(gl: dict) -> dict:
    """trimesh's export of the parts (one root node and one mesh of one primitive each) as one node
    with one mesh whose primitives are the parts, in order.

    A reader lists the primitives of a mesh in their order; trimesh lists sibling nodes in reverse,
    so the parts as nodes came back in another order. Anything else in the scene is left as it is.
    """
    nodes, meshes = gl.get("nodes", []), gl.get("meshes", [])
    roots = gl.get("scenes", [{}])[gl.get("scene", 0)].get("nodes", [])
    plain = (len(roots) == len(nodes) == len(meshes) > 1 and sorted(roots) == list(range(len(nodes)))
             and all(set(n) == {"name", "mesh"} for n in nodes)
             and all(len(mesh.get("primitives", [])) == 1 for mesh in meshes))
    if not plain:
        return gl
    gl["meshes"] = [{"name": "mesh", "primitives": [meshes[nodes[r]["mesh"]]["primitives"][0] for r in roots]}]
    gl["nodes"] = [{"name": "mesh", "mesh": 0}]
    gl["scenes"][gl.get("scene", 0)]["nodes"] = [0]
    return gl


def _glb_with_json(data: bytes, edit) -> bytes:
    """The GLB ``data`` with its JSON chunk replaced by ``edit(json)`` (padded with spaces, as the
    format asks), its binary chunk unchanged."""
    magic, version, _ = struct.unpack_from("<4sII", data, 0)
    size, kind = struct.unpack_from("<I4s", data, 12)
    if magic != b"glTF" or kind != b"JSON":
        return data
    text = json.dumps(edit(json.loads(data[20:20 + size]))).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + size:]
    head = struct.pack("<4sII", magic, version, 12 + 8 + len(text) + len(rest))
    return head + struct.pack("<I4s", len(text), b"JSON") + text + rest


def _pbr(mat: Material, dropped: list):
    """A trimesh PBR material for ``mat``: ``Kd``/``d`` as base colour factor, its textures as images."""
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    kwargs: dict = {"name": mat.name}
    if "Kd" in mat.params:
        try:
            rgb = [float(x) for x in mat.params["Kd"].split()[:3]]
            alpha = float(mat.params.get("d", "1").split()[0])
            kwargs["baseColorFactor"] = [*rgb, alpha]
        except ValueError:
            dropped.append({"attribute": "material", "reason": f"material {mat.name!r}: bad Kd {mat.params['Kd']!r}"})
    for key, value in (("Pm", "metallicFactor"), ("Pr", "roughnessFactor")):
        try:
            if key in mat.params:
                kwargs[value] = float(mat.params[key].split()[0])
        except ValueError:
            pass
    for gl, slot in TEXTURE_SLOTS.items():
        image = None
        if slot in mat.images:
            image = Image.open(_bytes_io.BytesIO(mat.images[slot]))
        elif slot in mat.textures or slot.lower() in {k.lower() for k in mat.textures}:
            path = next(v for k, v in mat.textures.items() if k.lower() == slot.lower())
            try:
                image = Image.open(path)
                image.load()
            except (OSError, ValueError) as exc:
                dropped.append({"attribute": "texture", "reason": f"{slot} of material {mat.name!r}: "
                                f"cannot read {path} ({exc})"})
        if image is not None:
            kwargs[gl] = image
    return PBRMaterial(**kwargs)
