"""Quadric edge collapse of a repaired mesh to a face budget, keeping its topology (pymeshlab)."""

from __future__ import annotations

import numpy as np

from meshfix.topology import compact


def decimate(V, F, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about ``target_faces`` faces, preserving topology (pymeshlab)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target_faces), preservetopology=True,
                                                preservenormal=True, optimalplacement=True,
                                                autoclean=True)
    m = ms.current_mesh()
    return compact(np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64))
