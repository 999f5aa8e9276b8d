"""Generated attribute-carrying files for the attribute tests: a cube whose six sides each have
their own UV square (so every cube edge is a UV seam), flat normals and two materials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from meshfix import synthetic


def cube_parts(rng: np.random.Generator):
    """V (8, 3), F (12, 3), per-corner uv (12, 3, 2) with a seam on every cube edge, per-corner
    flat normals (12, 3, 3), per-face material (12,) in {0, 1}."""
    V, F = synthetic.cube()
    P = V[F]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    side = np.unique(np.round(n, 6), axis=0, return_inverse=True)[1].ravel()  # (12,) 6 sides
    origin = rng.random((6, 2))  # each side's own square in UV space
    uv = origin[side][:, None, :] + 0.1 * (P @ rng.random((3, 2)))  # linear in position per side
    normal = np.repeat(n[:, None, :], 3, axis=1)
    material = (side >= 3).astype(np.int64)
    return V, F, uv, normal, material


def write_textured_obj(folder: Path, rng: np.random.Generator, *, texture: bool = True) -> dict:
    """An OBJ + .mtl + PNG in ``folder``; returns the arrays it encodes and the paths."""
    V, F, uv, normal, material = cube_parts(rng)
    vt_table, vt_idx = np.unique(uv.reshape(-1, 2), axis=0, return_inverse=True)
    vn_table, vn_idx = np.unique(normal.reshape(-1, 3), axis=0, return_inverse=True)
    vt_idx, vn_idx = vt_idx.reshape(-1, 3), vn_idx.reshape(-1, 3)
    lines = ["mtllib cube.mtl"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
    lines += [f"vt {u!r} {v!r}" for u, v in vt_table.tolist()]
    lines += [f"vn {x!r} {y!r} {z!r}" for x, y, z in vn_table.tolist()]
    names = ["red", "wood"]
    current = None
    for f in range(len(F)):
        if material[f] != current:
            current = material[f]
            lines.append(f"usemtl {names[current]}")
        lines.append("f " + " ".join(f"{F[f, j] + 1}/{vt_idx[f, j] + 1}/{vn_idx[f, j] + 1}" for j in range(3)))
    obj = folder / "cube.obj"
    obj.write_text("\n".join(lines) + "\n")
    mtl = ["newmtl red", "Kd 0.8 0.1 0.1", "Ns 10", "", "newmtl wood", "Kd 1 1 1"]
    tex = folder / "textures" / "wood.png"
    if texture:
        tex.parent.mkdir(exist_ok=True)
        Image.fromarray((rng.random((8, 8, 3)) * 255).astype(np.uint8)).save(tex)
    mtl.append("map_Kd textures/wood.png")
    (folder / "cube.mtl").write_text("\n".join(mtl) + "\n")
    return {"path": obj, "V": V, "F": F, "uv": uv, "normal": normal, "material": material,
            "names": names, "texture": tex}


def write_color_ply(path: Path, rng: np.random.Generator, *, binary: bool) -> dict:
    """A PLY sphere with 8-bit RGBA vertex colours, float normals, a float 'quality' and a face
    'flags' property; returns the arrays it encodes."""
    V, F = synthetic.icosphere(1)
    V = V.astype(np.float32).astype(np.float64)
    color = rng.integers(0, 256, (len(V), 4)).astype(np.uint8)
    N = (V / np.linalg.norm(V, axis=1, keepdims=True)).astype(np.float32)
    quality = rng.random(len(V)).astype(np.float32)
    flags = rng.integers(0, 100, len(F)).astype(np.int32)
    vdtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
              ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1"), ("quality", "<f4")]
    vert = np.empty(len(V), dtype=vdtype)
    for k, n in enumerate("xyz"):
        vert[n] = V[:, k]
    for k, n in enumerate(("nx", "ny", "nz")):
        vert[n] = N[:, k]
    for k, n in enumerate(("red", "green", "blue", "alpha")):
        vert[n] = color[:, k]
    vert["quality"] = quality
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0", f"element vertex {len(V)}"]
    header += [f"property {'uchar' if t == 'u1' else 'float'} {n}" for n, t in vdtype]
    header += [f"element face {len(F)}", "property list uchar int vertex_indices", "property int flags",
               "end_header"]
    head = ("\n".join(header) + "\n").encode()
    if binary:
        faces = np.empty(len(F), dtype=[("n", "u1"), ("v", "<i4", (3,)), ("flags", "<i4")])
        faces["n"], faces["v"], faces["flags"] = 3, F, flags
        path.write_bytes(head + vert.tobytes() + faces.tobytes())
    else:
        rows = [" ".join(str(x) for x in r) for r in vert.tolist()]
        rows += [f"3 {a} {b} {c} {g}" for (a, b, c), g in zip(F.tolist(), flags.tolist())]
        path.write_bytes(head + ("\n".join(rows) + "\n").encode())
    return {"path": path, "V": V, "F": F, "color": color, "normal": N.astype(np.float64),
            "quality": quality.astype(np.float64), "flags": flags.astype(np.float64)}


def write_textured_glb(path: Path, rng: np.random.Generator) -> dict:
    """A GLB cube (seams split into 24 vertices) with float32 UVs, normals and a base colour texture."""
    import trimesh

    V, F, uv, normal, _ = cube_parts(rng)
    uv = uv.astype(np.float32).astype(np.float64)
    Vc = V[F].reshape(-1, 3)
    Fc = np.arange(len(Vc)).reshape(-1, 3)
    image = Image.fromarray((rng.random((8, 8, 3)) * 255).astype(np.uint8))
    mat = trimesh.visual.material.PBRMaterial(name="skin", baseColorTexture=image)
    tm = trimesh.Trimesh(Vc, Fc, process=False, vertex_normals=normal.reshape(-1, 3),
                         visual=trimesh.visual.TextureVisuals(uv=uv.reshape(-1, 2), material=mat))
    path.write_bytes(tm.export(file_type="glb", include_normals=True))
    return {"path": path, "uv": uv, "image": np.asarray(image)}


def write_two_material_glb(path: Path, rng: np.random.Generator, *, one_mesh: bool) -> dict:
    """The seamed cube of :func:`cube_parts` as a GLB with float32 UVs and normals and two materials
    (a colour, a texture), its faces in runs of alternating materials: one node per run (as trimesh
    exports a scene), or, ``one_mesh``, one mesh with a primitive per run (as Blender exports)."""
    import json
    import struct

    import trimesh

    V, F, uv, normal, material = cube_parts(rng)
    uv = uv.astype(np.float32).astype(np.float64)
    image = Image.fromarray((rng.random((8, 8, 3)) * 255).astype(np.uint8))
    mats = [trimesh.visual.material.PBRMaterial(name="red", baseColorFactor=[0.8, 0.1, 0.1, 1.0]),
            trimesh.visual.material.PBRMaterial(name="wood", baseColorTexture=image)]
    runs = np.split(np.arange(len(F)), [3, 5, 9])  # four runs, materials 0, 1, 0, 1
    scene = trimesh.Scene()
    for k, fs in enumerate(runs):
        Vc = V[F[fs]].reshape(-1, 3)
        tm = trimesh.Trimesh(Vc, np.arange(len(Vc)).reshape(-1, 3), process=False,
                             vertex_normals=normal[fs].reshape(-1, 3),
                             visual=trimesh.visual.TextureVisuals(uv=uv[fs].reshape(-1, 2), material=mats[k % 2]))
        scene.add_geometry(tm, geom_name=f"run{k}", node_name=f"run{k}")
    data = scene.export(file_type="glb", include_normals=True)
    if one_mesh:  # the nodes' meshes as the primitives of one mesh, in order
        size = struct.unpack_from("<I", data, 12)[0]
        gl = json.loads(data[20:20 + size])
        gl["meshes"] = [{"name": "cube", "primitives": [gl["meshes"][n["mesh"]]["primitives"][0] for n in gl["nodes"]]}]
        gl["nodes"], gl["scenes"] = [{"name": "cube", "mesh": 0}], [{"nodes": [0]}]
        text = json.dumps(gl).encode()
        text += b" " * (-len(text) % 4)
        rest = data[20 + size:]
        data = struct.pack("<4sII", b"glTF", 2, 20 + len(text) + len(rest)) + struct.pack("<I4s", len(text), b"JSON") + text + rest
    path.write_bytes(data)
    order = np.concatenate(runs)
    return {"path": path, "V": V, "F": F[order], "uv": uv[order], "normal": normal[order],
            "material": np.array([k % 2 for k, fs in enumerate(runs) for _ in fs])}
