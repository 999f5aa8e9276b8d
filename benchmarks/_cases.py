"""Benchmark inputs: the shared real meshes and generated broken cases, with their references."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshfix import synthetic
from meshfix.io import read_mesh

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl")

PAIRS = {  # broken -> clean reference in the same frame (../shared/meshes/SOURCES.md)
    "broken/stanford_bunny_res1_holes.obj": "clean/bunny_closed_libigl.off",
    "broken/plane_holes.obj": "clean/plane.obj",
    "broken/cube_no_bottom.obj": "clean/cube.obj",
}


def spot_4_holes():
    """spot.obj with the faces around 4 vertices removed (vertices picked with seed 0): 4 small holes."""
    m = read_mesh(SHARED / "clean" / "spot.obj")
    vid = np.random.default_rng(0).choice(len(m.V), 4, replace=False)
    F = m.F[~np.isin(m.F, vid).any(axis=1)]
    return np.array(m.V), F, (np.array(m.V), np.array(m.F))


def union_of_spheres(offset=0.8, subdivisions=4):
    import manifold3d

    a = manifold3d.Manifold.sphere(1.0, 256)
    u = a + a.translate((offset, 0, 0))
    mesh = u.to_mesh64()
    return np.asarray(mesh.vert_properties)[:, :3].astype(np.float64), np.asarray(mesh.tri_verts, np.int64)


def generated():
    """(name, V, F, reference) for each generated defect."""
    S = synthetic.icosphere(4)
    V, F = S
    out = [
        ("gen/holes", *synthetic.with_holes(V, F, n_holes=3, radius=0.25), S),
        ("gen/soup", *synthetic.soup(V, F), S),
        ("gen/overlap", *synthetic.overlapping_spheres(subdivisions=4), union_of_spheres()),
        ("gen/inner_shell", *synthetic.inner_shell(4), S),
        ("gen/duplicates", *synthetic.duplicated_faces(V, F), S),
        ("gen/flipped_patch", *synthetic.flip_patch(V, F, [0, 0, 1], 0.5), S),
        ("gen/inverted", *synthetic.invert(V, F), S),
        ("gen/double_sided", V, np.concatenate([F, F[:, ::-1]]), S),
    ]
    if (SHARED / "clean" / "spot.obj").exists():
        out.append(("gen/spot_4_holes", *spot_4_holes()))
    return out


def shared(kinds=("broken", "clean")):
    """(name, V, F, reference or None) for every mesh in these folders of ../shared/meshes."""
    out = []
    for kind in kinds:
        d = SHARED / kind
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if p.suffix.lower() not in MESH_SUFFIXES:
                continue  # SOURCES.md, measurements.json
            rel = f"{kind}/{p.name}"
            m = read_mesh(p)
            if rel in PAIRS:
                r = read_mesh(SHARED / PAIRS[rel])
                ref = (np.array(r.V), np.array(r.F))
            elif kind == "clean":
                ref = (np.array(m.V), np.array(m.F))
            else:
                ref = None
            out.append((rel, np.array(m.V), np.array(m.F), ref))
    return out
