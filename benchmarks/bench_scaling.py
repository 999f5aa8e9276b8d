"""Time and memory of the sparse extraction against N (64 to 512): does it grow like N²?

Case: spot with 4 holes (benchmarks/_cases.py), plus the holey Stanford bunny.
For each N: meshfix's repair time (total and extraction alone), active cells,
output faces and the traced peak memory of the extraction (tracemalloc, in a
separate run); libigl dense marching cubes at N = 64, 128, 256 in the same run
as the baseline (N = 512 dense would need about 5.5 GiB, over this machine's
per-job budget). The log-log slope is a least-squares fit of log(time) on log(N).

Run: ``python benchmarks/bench_scaling.py [--spot-only]`` (``--spot-only`` skips the bunny);
writes benchmarks/results/bench_scaling.json / .md. For the end-to-end N = 256 comparison
alone, ``python benchmarks/bench_repair.py --speed``.
"""

from __future__ import annotations

import json
import sys
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cases import SHARED, spot_4_holes

from meshfix import synthetic
from meshfix.extract.grid import make_grid
from meshfix.extract.mc import dense_bytes
from meshfix.extract.sparse import extract_sparse
from meshfix.io import read_mesh
from meshfix.repair import repair
from meshfix.winding.orient import orient

RESULTS = Path(__file__).resolve().parent / "results"
SPARSE_N = (64, 96, 128, 192, 256, 384, 512)
DENSE_N = (64, 128, 256)


def slope(ns, ts):
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def run_case(name, V, F):
    rows = []
    for n in SPARSE_N:
        r = repair(V, F, resolution=n, method="harnack")
        e = r.report["extraction"]
        Fo = orient(V, F).F
        g = make_grid(V[np.unique(Fo)], n)
        tracemalloc.start()
        extract_sparse(V, Fo, g)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        row = {"case": name, "method": "harnack", "resolution": n,
               "seconds": r.report["timings"]["total"], "extract_seconds": r.report["timings"]["extract"],
               "faces": len(r.F), "certified": r.certified, "active_cells": e["active_cells"],
               "fill_cells": e["fill_cells"], "dense_cells": e["dense_cells"],
               "peak_bytes": int(peak), "dense_bytes_estimate": int(dense_bytes(g))}
        rows.append(row)
        print(json.dumps(row), flush=True)
    for n in DENSE_N:
        r = repair(V, F, resolution=n, method="mc")
        row = {"case": name, "method": "mc", "resolution": n, "seconds": r.report["timings"]["total"],
               "extract_seconds": r.report["timings"]["extract"], "faces": len(r.F), "certified": r.certified}
        rows.append(row)
        print(json.dumps(row), flush=True)
    h = [r for r in rows if r["method"] == "harnack"]
    d = [r for r in rows if r["method"] == "mc"]
    fit = {
        "slope_total_64_512": slope([r["resolution"] for r in h], [r["seconds"] for r in h]),
        "slope_extract_64_512": slope([r["resolution"] for r in h], [r["extract_seconds"] for r in h]),
        "slope_extract_128_512": slope([r["resolution"] for r in h if r["resolution"] >= 128],
                                       [r["extract_seconds"] for r in h if r["resolution"] >= 128]),
        "slope_active_cells": slope([r["resolution"] for r in h], [r["active_cells"] for r in h]),
        "slope_peak_memory": slope([r["resolution"] for r in h], [r["peak_bytes"] for r in h]),
        "slope_mc_extract": slope([r["resolution"] for r in d], [r["extract_seconds"] for r in d]),
    }
    at = {r["resolution"]: r for r in h}
    ratios = {f"N={r['resolution']}": {
        "extract_mc_over_meshfix": r["extract_seconds"] / at[r["resolution"]]["extract_seconds"],
        "total_mc_over_meshfix": r["seconds"] / at[r["resolution"]]["seconds"]} for r in d}
    return rows, fit, ratios


def main():
    repair(*synthetic.with_holes(*synthetic.icosphere(2)), resolution=16)  # warm numba caches
    cases = [("spot_4_holes", *spot_4_holes()[:2])]
    bunny = SHARED / "broken" / "stanford_bunny_res1_holes.obj"
    if bunny.exists() and "--spot-only" not in sys.argv:
        m = read_mesh(bunny)
        cases.append(("stanford_bunny_res1_holes", np.array(m.V), np.array(m.F)))
    result = {"note": "shared 2-core machine; times noisy; ratios from the same run", "cases": {}}
    for name, V, F in cases:
        rows, fit, ratios = run_case(name, V, F)
        result["cases"][name] = {"rows": rows, "fit": fit, "speedup": ratios}
        print(json.dumps({name: {"fit": fit, "speedup": ratios}}, indent=2), flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_scaling.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# bench_scaling", "", "Sparse extraction (meshfix) against N; dense marching cubes as baseline.", ""]
    for name, c in result["cases"].items():
        lines += [f"## {name}", "", "| method | N | total s | extract s | active cells | dense cells | "
                  "peak MiB | dense MiB (est.) | faces | certified |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        for r in c["rows"]:
            sparse = "peak_bytes" in r
            cells = f"{r['active_cells']} | {r['dense_cells']}" if sparse else "- | -"
            mem = (f"{r['peak_bytes'] / 2**20:.0f} | {r['dense_bytes_estimate'] / 2**20:.0f}"
                   if sparse else "- | -")
            lines.append(f"| {r['method']} | {r['resolution']} | {r['seconds']:.2f} | {r['extract_seconds']:.2f} "
                         f"| {cells} | {mem} | {r['faces']} | {'yes' if r['certified'] else 'no'} |")
        lines += ["", "```json", json.dumps({"fit": c["fit"], "speedup": c["speedup"]}, indent=2), "```", ""]
    (RESULTS / "bench_scaling.md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
