"""Issue 21's acceptance on a real self-intersecting mesh, end to end through files: a linear
attribute (an affine function of position) written per vertex to a PLY, carried by ``meshfix repair``
through the split faces of the arrangement, read back from the written PLY, is that affine function
at every output corner to 1e-12."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix.attributes import read_attributes
from meshfix.cli import main
from meshfix.io import read_mesh
from tests.conftest import shared_mesh

A = np.array([[0.3, -0.2, 0.1], [0.05, 0.25, -0.15], [-0.1, 0.1, 0.2]])
"""Colour = A @ (p - lo) / size + b: an affine map of the box into (0, 1)."""
B = np.array([0.2, 0.3, 0.25])


def _affine(P, lo, size):
    return ((P - lo) / size) @ A.T + B


def _write_ply(path, V, F, color, scalar):
    vdtype = [(n, "<f8") for n in ("x", "y", "z", "red", "green", "blue", "height")]
    vert = np.empty(len(V), dtype=vdtype)
    for k, n in enumerate("xyz"):
        vert[n] = V[:, k]
    for k, n in enumerate(("red", "green", "blue")):
        vert[n] = color[:, k]
    vert["height"] = scalar
    faces = np.empty(len(F), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    faces["n"], faces["v"] = 3, F
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(V)}"]
    header += [f"property double {n}" for n, _ in vdtype]
    header += [f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    path.write_bytes(("\n".join(header) + "\n").encode() + vert.tobytes() + faces.tobytes())


@pytest.mark.shared
@pytest.mark.slow
def test_self_intersect_linear_attribute_end_to_end(tmp_path):
    src = read_mesh(shared_mesh("broken/self_intersectA_manifold.obj"))
    V, F = src.V, src.F
    lo = V.min(axis=0)
    size = float(np.linalg.norm(V.max(axis=0) - lo))
    color = _affine(V, lo, size)
    height = V @ np.array([0.7, -1.3, 2.1]) + 0.5  # a float property, not bounded to [0, 1]
    inp = tmp_path / "selfint.ply"
    _write_ply(inp, V, F, color, height)
    out = tmp_path / "fixed.ply"
    assert main(["repair", str(inp), "-o", str(out), "--method", "exact", "--report", str(tmp_path / "r.json"),
                 "-q"]) == 0
    report = json.loads((tmp_path / "r.json").read_text())["attributes"]
    assert report["interpolated"] > 0 and report["fill"]["faces"] == 0  # split faces, no hole
    assert report["dropped"] == [] and {"color", "height"} <= set(report["carried"])

    mesh = read_mesh(out)
    got = read_attributes(out, mesh)
    P = mesh.V[mesh.F]  # (m, 3, 3) every output corner
    err_color = np.abs(got.color[..., :3] - _affine(P, lo, size)).max()
    err_height = np.abs(got.corner_properties["height"] - (P @ np.array([0.7, -1.3, 2.1]) + 0.5)).max()
    assert err_color <= 1e-12, err_color
    assert err_height <= 1e-12 * np.abs(height).max(), err_height
