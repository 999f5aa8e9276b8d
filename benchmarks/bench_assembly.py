"""Many overlapping closed shells (a CAD assembly): the exact union against the grid, in one run.

The cases: ``--shells`` closed tori (432 faces each), randomly rotated and placed
(:func:`meshfix.synthetic.torus_assembly`, seeded), and 8 randomly rotated icospheres. Per tool: time end to end, method chosen,
certified, faces out, volume and its relative difference to manifold3d's own union volume, and the
output's crossing pairs by the exact test. Issue 16.6 asks: ``auto`` (exact) in at most 1/3 of the
grid's (harnack, N=256) time, volume within 1e-9 of manifold3d's, no crossing. Both tools run once
on a small assembly first, so that loading the compiled kernels counts for neither.

Run: ``python benchmarks/bench_assembly.py``. Writes benchmarks/results/bench_assembly.json and .md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from meshfix import synthetic
from meshfix.extract.certify import face_components
from meshfix.extract.intersections import crossing_pairs
from meshfix.pipeline import repair

RESULTS = Path(__file__).resolve().parent / "results"


def manifold_union_volume(V, F) -> float:
    """manifold3d's union of the components of (V, F), each a closed shell."""
    import manifold3d

    count, label = face_components(F, len(V))
    shells = []
    for c in range(count):
        used, local = np.unique(F[label == c], return_inverse=True)
        shells.append(manifold3d.Manifold(manifold3d.Mesh64(np.ascontiguousarray(V[used]),
                                                            np.ascontiguousarray(local.reshape(-1, 3), np.uint64))))
    return float(manifold3d.Manifold.batch_boolean(shells, manifold3d.OpType.Add).volume())


def rotated_icospheres(k: int = 8, seed: int = 0):
    """``k`` randomly rotated copies of trimesh's icosphere(2) about its centre (issue 16: coincident
    closed shells, every face crossing many; the CGAL arrangement ran for more than 10 minutes)."""
    import trimesh
    from scipy.spatial.transform import Rotation

    s = trimesh.creation.icosphere(2)
    R = Rotation.random(k, random_state=np.random.default_rng(seed)).as_matrix()
    return synthetic.concatenate(*[(np.asarray(s.vertices) @ r.T, np.asarray(s.faces)) for r in R])


def run_case(name, V, F, resolution) -> dict:
    reference = manifold_union_volume(V, F)
    rows = []
    for tool in ("auto", "harnack"):
        load = os.getloadavg()[0]
        t = time.perf_counter()
        r = repair(V, F, resolution=resolution, method=tool)
        seconds = time.perf_counter() - t
        volume = r.report["certificate"]["checks"]["outward_positive_volume"]["volume"]
        rows.append({"tool": tool, "chosen": r.report.get("chosen", r.report["method"]), "seconds": seconds,
                     "certified": r.certified, "faces_out": len(r.F), "volume": volume,
                     "volume_rel_diff": abs(volume - reference) / reference,
                     "crossing_pairs": len(crossing_pairs(r.V, r.F)), "load_1min": load,
                     "timings": r.report["timings"]})
    return {"case": name, "faces": len(F), "input_crossing_pairs": len(crossing_pairs(V, F)),
            "manifold3d_union_volume": reference, "rows": rows,
            "auto_over_grid": rows[0]["seconds"] / rows[1]["seconds"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shells", type=int, default=100)
    ap.add_argument("--spread", type=float, default=6.0, help="side of the cube the tori's centres lie in")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    # load every compiled kernel first, so that neither tool's time includes it
    small = synthetic.torus_assembly(3, spread=1.0, rng=np.random.default_rng(1))
    for method in ("auto", "harnack"):
        repair(*small, method=method, resolution=32)
    cases = [run_case(f"{args.shells} tori", *synthetic.torus_assembly(args.shells, spread=args.spread,
                                                                        rng=np.random.default_rng(args.seed)),
                      args.resolution),
             run_case("8 rotated icospheres", *rotated_icospheres(), args.resolution)]
    out = {"resolution": args.resolution, "spread": args.spread, "seed": args.seed, "cases": cases,
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version()}}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_assembly.json").write_text(json.dumps(out, indent=1))
    lines = [f"# bench_assembly: overlapping closed shells, auto (exact) against the grid (harnack), N = {args.resolution}",
             "", "| case | faces | crossing pairs | tool | chosen | s | certified | faces out | "
             "volume rel. diff to manifold3d | crossings | load |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cases:
        for row in c["rows"]:
            lines.append(f"| {c['case']} | {c['faces']} | {c['input_crossing_pairs']} | {row['tool']} | "
                         f"{row['chosen']} | {row['seconds']:.1f} | {row['certified']} | {row['faces_out']} | "
                         f"{row['volume_rel_diff']:.1e} | {row['crossing_pairs']} | {row['load_1min']:.1f} |")
    lines.append("")
    for c in cases:
        lines.append(f"- {c['case']}: auto / grid time {c['auto_over_grid']:.3f}")
    lines.append("\nIssue 16 asks at most 1/3 on the tori (16.6) and at most 2 on the icospheres (16.8).")
    (RESULTS / "bench_assembly.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
