"""Thin sheets (issue 20): meshfix's certified shells against CGAL's alpha wrap and |sdf| marching cubes.

Cases: the generated box with a flat, a cambered and a double-sided wing, and the sheet-bearing meshes of
../shared/meshes (those where :func:`meshfix.extract.exact.thin_sheets.find_sheets` finds sheets). For each
method: time, faces, coverage (the share of 2000 samples on the input that are inside the output or
within T/2 of it, T the default thickness, 0.2% of the diagonal), Hausdorff from the output to the input
(over T/2), and whether meshfix's certificate passes on it.

Baselines: CGAL 6.0.1's alpha wrap (the ``cgal`` package, alpha = diagonal/50, offset = T/2), and
marching cubes (libigl) of the unsigned distance at level T/2 on a 96³ grid (mesh2sdf's method, without
the package). Run: ``python benchmarks/bench_sheets.py``. Writes benchmarks/results/bench_sheets.json and .md.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import igl
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks._results import stamp, stamp_line  # noqa: E402

import meshfix  # noqa: E402
from meshfix import synthetic  # noqa: E402
from meshfix.extract.certify import certify  # noqa: E402
from meshfix.geometry import face_areas  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"
MESHES = ["wild/alphablend_planes_sheets.ply", "broken/office_chair.obj",
          "wild/t10k_130976_fokker_triplane_holes_nmv.stl", "wild/bathtub_modelnet_nonmanifold_degen.obj"]
OUT = Path(__file__).resolve().parent / "results"


def samples(V, F, n, rng):
    a = face_areas(V, F)
    f = rng.choice(len(F), n, p=a / a.sum())
    r = rng.random((n, 2))
    r[r.sum(1) > 1] = 1 - r[r.sum(1) > 1]
    P = V[F[f]]
    return P[:, 0] + r[:, :1] * (P[:, 1] - P[:, 0]) + r[:, 1:] * (P[:, 2] - P[:, 0])


def alpha_wrap(V, F, alpha, offset):
    import tempfile

    from CGAL.CGAL_Alpha_wrap_3 import alpha_wrap_3
    from CGAL.CGAL_Kernel import Point_3
    from CGAL.CGAL_Polyhedron_3 import Polyhedron_3

    from meshfix.io import read_mesh

    pts = [Point_3(*map(float, x)) for x in V]
    faces = [[int(i) for i in f] for f in F]
    out = Polyhedron_3()
    alpha_wrap_3(pts, faces, alpha, offset, out)
    with tempfile.TemporaryDirectory() as d:
        out.write_to_file(f"{d}/wrap.off")
        m = read_mesh(f"{d}/wrap.off")
    return m.V, m.F


def udf_mc(V, F, level, n=96):
    lo, hi = V.min(0) - 3 * level, V.max(0) + 3 * level
    ax = [np.linspace(lo[i], hi[i], n) for i in range(3)]
    gx, gy, gz = np.meshgrid(*ax, indexing="ij")
    GV = np.stack([gx.ravel(order="F"), gy.ravel(order="F"), gz.ravel(order="F")], 1)
    d2, _, _ = igl.point_mesh_squared_distance(GV, V, F)
    VO, FO, _ = igl.marching_cubes(np.sqrt(d2) - level, GV, n, n, n, 0.0)
    return VO, FO[:, ::-1].copy()


def measure(name, method, run, V, F, T, rng):
    t = time.perf_counter()
    try:
        VO, FO = run()
    except Exception as exc:  # noqa: BLE001 - a baseline that fails is a result
        return {"case": name, "method": method, "error": f"{type(exc).__name__}: {exc}"[:200]}
    sec = time.perf_counter() - t
    if len(FO) == 0:
        return {"case": name, "method": method, "seconds": sec, "faces": 0}
    S = samples(V, F, 2000, rng)
    inside = igl.fast_winding_number(VO, FO, S) > 0.5
    d = np.sqrt(igl.point_mesh_squared_distance(S, VO, FO)[0])
    Q = np.concatenate([VO, samples(VO, FO, 2000, rng)])
    hd = float(np.sqrt(igl.point_mesh_squared_distance(Q, V, F)[0]).max())
    return {"case": name, "method": method, "seconds": round(sec, 3), "faces": len(FO),
            "coverage": float((inside | (d <= T / 2 + 1e-9)).mean()), "hausdorff_over_half_T": hd / (T / 2),
            "certified": bool(certify(VO, FO)["ok"])}


def main():
    from meshfix.io import read_mesh

    cases = []
    for kind, (camber, double) in {"box+flat wing": (0.0, False), "box+cambered wing": (0.08, False),
                                    "box+double-sided wing": (0.0, True)}.items():
        V, F, _ = synthetic.box_with_wing(camber, double_sided=double)
        cases.append((kind, V, F))
    for rel in MESHES:
        if (SHARED / rel).exists():
            m = read_mesh(SHARED / rel)
            cases.append((rel, m.V, m.F))
    rows = []
    rng = np.random.default_rng(0)
    for name, V, F in cases:
        diag = float(np.linalg.norm(V.max(0) - V.min(0)))
        T = 0.002 * diag

        def ours():
            r = meshfix.repair(V, F)
            ours.note = r.report["thin_sheets"]
            ours.chosen = r.report["chosen"]
            return r.V, r.F

        row = measure(name, "meshfix (auto, thicken)", ours, V, F, T, rng)
        row["method"] = f"meshfix (auto: {getattr(ours, 'chosen', '?')}, thicken)"
        row["sheets"] = getattr(ours, "note", None) and {k: ours.note["found"][k] for k in ("patches", "faces")}
        rows.append(row)
        rows.append(measure(name, "CGAL alpha wrap", lambda: alpha_wrap(V, F, diag / 50, T / 2), V, F, T, rng))
        rows.append(measure(name, "abs(sdf) marching cubes 96^3", lambda: udf_mc(V, F, T / 2), V, F, T, rng))
        print(json.dumps(rows[-3:]), flush=True)
    result = stamp({"rows": rows})
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_sheets.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = ["# bench_sheets: thin sheets, meshfix vs CGAL alpha wrap vs abs(sdf) marching cubes", "",
             stamp_line(result), "",
             "T = 0.2% of the diagonal; coverage = share of 2000 input samples inside the output or within T/2; "
             "Hausdorff from the output to the input over T/2 (hole fills count: they are not on the input); certified = "
             "meshfix's certificate on the output. meshfix's Hausdorff of 1 is the shells' bound by construction; "
             "the marching cubes' grid (96 cells) is coarser than T, so it misses most of the sheets.", "",
             "| case | method | s | faces | coverage | Hausdorff / (T/2) | certified |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | {r['method']} | error: {r['error']} | | | | |")
        elif r.get("faces"):
            lines.append(f"| {r['case']} | {r['method']} | {r['seconds']:.2f} | {r['faces']} | {r['coverage']:.3f} | "
                         f"{r['hausdorff_over_half_T']:.3g} | {'yes' if r['certified'] else 'no'} |")
        else:
            lines.append(f"| {r['case']} | {r['method']} | {r['seconds']:.2f} | 0 | | | |")
    (OUT / "bench_sheets.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
