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

Two more axes at a fixed N (default 256), each case against dense marching cubes at
the same N in the same run, every run in a child process of its own so that its peak
resident memory (``ru_maxrss``) is its own. Each child first repairs the same case with
the same method at N = 32 (``WARM_RESOLUTION``), untimed, so both methods are timed at
steady state with their kernels loaded:

- ``--axis holes``: spot with 4, 25, 50 and 100 hole centres punched (faces whose
  centroid is within 2% of the diagonal of a vertex picked with seed 0; overlapping
  discs merge, so the loop count is recorded), time against boundary edges;
- ``--axis faces``: the holey Stanford bunny upsampled 1×, 4×, 16× and 64× with
  ``igl.upsample`` (the surface does not change, only its faces), time against faces.
  ``--max-faces`` caps the ladder.

Each writes benchmarks/results/bench_scaling_<axis>.json / .md with the log-log slopes.
"""

from __future__ import annotations

import json
import sys
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cases import SHARED, spot_4_holes
from _results import stamp, stamp_line

from meshfix import synthetic
from meshfix.extract.grid import make_grid
from meshfix.extract.mc import dense_bytes
from meshfix.extract.sparse import extract_sparse
from meshfix.io import read_mesh
from meshfix.pipeline import repair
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


HOLE_CENTRES = (4, 25, 50, 100)
HOLE_RADIUS = 0.02
"""Hole radius as a fraction of the bounding-box diagonal."""
UPSAMPLE = (0, 1, 2, 3)
"""igl.upsample subdivisions: 1, 4, 16 and 64 times the faces."""

WARM_RESOLUTION = 32
"""The child repairs its own case at this N first, with the same method, so that every numba
kernel the timed run needs is loaded (or compiled) and both methods are timed at steady state."""

_CHILD = r"""
import json, resource, sys, time
import numpy as np
from meshfix.pipeline import repair
d = np.load(sys.argv[1])
repair(d["V"], d["F"], resolution=int(sys.argv[4]), method=sys.argv[3])  # warm: same case, small N
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
r = repair(d["V"], d["F"], resolution=int(sys.argv[2]), method=sys.argv[3])
sec = time.perf_counter() - t
T = r.report["timings"]
print(json.dumps({"seconds": sec, "certified": r.certified, "faces_out": len(r.F),
                  "timings": {k: v for k, v in T.items() if v >= 0.01},
                  "extraction": {k: r.report["extraction"].get(k) for k in ("active_cells", "fill_cells")},
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "rss_before_bytes": base * 1024}))
"""


def spot_holes(centres, *, radius=HOLE_RADIUS, seed=0):
    """spot.obj with the faces within ``radius``·diagonal of ``centres`` random vertices removed."""
    m = read_mesh(SHARED / "clean" / "spot.obj")
    V, F = np.array(m.V), np.array(m.F)
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    c = V[np.random.default_rng(seed).choice(len(V), centres, replace=False)]
    return synthetic.remove_faces(V, F, c, radius * diag)


def _child_run(V, F, n, method, tmp):
    import subprocess

    path = Path(tmp) / "case.npz"
    np.savez(path, V=V, F=F)
    out = subprocess.run([sys.executable, "-c", _CHILD, str(path), str(n), method, str(WARM_RESOLUTION)],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1][:300] if out.stderr.strip() else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_axis(axis, n, max_faces):
    import tempfile

    from meshfix.winding import edge_components, singular_edges

    if axis == "holes":
        cases = [(f"spot_{k}_centres", k, *spot_holes(k)) for k in HOLE_CENTRES]
    else:
        import igl

        m = read_mesh(SHARED / "broken" / "stanford_bunny_res1_holes.obj")
        cases = []
        for s in UPSAMPLE:
            V, F = (np.array(m.V), np.array(m.F)) if s == 0 else igl.upsample(np.array(m.V), np.array(m.F), s)
            if len(F) > max_faces:
                print(f"skipping {4 ** s}x: {len(F)} faces > --max-faces {max_faces}", flush=True)
                continue
            cases.append((f"bunny_x{4 ** s}", 4 ** s, np.ascontiguousarray(V), np.ascontiguousarray(F)))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, x, V, F in cases:
            E, _ = singular_edges(F)
            loops, _ = edge_components(E)
            row = {"case": name, "x": x, "faces_in": len(F), "boundary_edges": len(E), "loops": int(loops),
                   "resolution": n}
            for method in ("harnack", "mc"):
                row[method] = _child_run(V, F, n, method, tmp)
            if "seconds" in row["harnack"] and "seconds" in row["mc"]:
                row["time_ratio"] = row["harnack"]["seconds"] / row["mc"]["seconds"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    ok = [r for r in rows if "seconds" in r["harnack"]]
    key = "boundary_edges" if axis == "holes" else "faces_in"
    fit = {}
    if len(ok) >= 2:
        fit["slope_harnack_time"] = slope([r[key] for r in ok], [r["harnack"]["seconds"] for r in ok])
        fit["slope_harnack_peak_rss"] = slope([r[key] for r in ok], [r["harnack"]["peak_rss_bytes"] for r in ok])
        okm = [r for r in ok if "seconds" in r["mc"]]
        if len(okm) >= 2:
            fit["slope_mc_time"] = slope([r[key] for r in okm], [r["mc"]["seconds"] for r in okm])
        fit["against"] = key
    targets = {}
    if axis == "holes":
        r50 = next((r for r in ok if r["x"] == 50), None)
        if r50 and "time_ratio" in r50:
            targets["spot_50_centres_harnack_over_mc"] = r50["time_ratio"]
            targets["goal"] = "<= 0.2"
    else:
        r1 = next((r for r in ok if r["x"] == 1), None)
        r64 = next((r for r in ok if r["x"] == 64), None)
        if r1 and r64:
            targets["x64_over_x1_harnack"] = r64["harnack"]["seconds"] / r1["harnack"]["seconds"]
            targets["goal"] = "<= 10"
    result = stamp({"axis": axis, "resolution": n, "warm_resolution": WARM_RESOLUTION,
              "note": "shared 2-core machine; load varies; ratios from the same run; each run in its own child "
              "process, warmed on the same case at warm_resolution first (peak RSS includes imports, the numba "
              "caches and the warm-up)",
              "rows": rows, "fit": fit, "targets": targets})
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"bench_scaling_{axis}.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [f"# bench_scaling --axis {axis}", "", stamp_line(result), "", f"`repair(method=...)` at N={n}, each run in a child process "
             f"that first repairs the same case with the same method at N={WARM_RESOLUTION} (untimed), so "
             "both methods are timed at steady state; peak RSS is the child's maximum resident set "
             "(imports, numba caches and the warm-up included, about the `before` figure).", "",
             "| case | faces | boundary edges | loops | harnack s | mc s | ratio | harnack peak MiB | mc peak MiB | "
             "before MiB | certified (harnack, mc) | slow stages (harnack) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|"]
    for r in rows:
        h, m = r["harnack"], r["mc"]
        if "seconds" not in h:
            lines.append(f"| {r['case']} | {r['faces_in']} | {r['boundary_edges']} | {r['loops']} | error: "
                         f"{h.get('error', '')[:60]} | | | | | | | |")
            continue
        ms = f"{m['seconds']:.2f}" if "seconds" in m else "error"
        mm = f"{m['peak_rss_bytes'] / 2**20:.0f}" if "seconds" in m else "-"
        ratio = f"{r['time_ratio']:.3f}" if "time_ratio" in r else "-"
        slow = ", ".join(f"{k} {v:.2f}" for k, v in sorted(h["timings"].items(), key=lambda kv: -kv[1])
                         if k.startswith("extract.") or k in ("orient", "certify", "components"))
        slow = ", ".join(slow.split(", ")[:4])
        lines.append(f"| {r['case']} | {r['faces_in']} | {r['boundary_edges']} | {r['loops']} | {h['seconds']:.2f} | "
                     f"{ms} | {ratio} | {h['peak_rss_bytes'] / 2**20:.0f} | {mm} | {h['rss_before_bytes'] / 2**20:.0f} "
                     f"| {'yes' if h['certified'] else 'no'}, {'yes' if m.get('certified') else 'no'} | {slow} |")
    lines += ["", "```json", json.dumps({"fit": fit, "targets": targets}, indent=2), "```", ""]
    (RESULTS / f"bench_scaling_{axis}.md").write_text("\n".join(lines))
    return result


def main():
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spot-only", action="store_true", help="N axis: skip the bunny")
    ap.add_argument("--axis", choices=("n", "holes", "faces"), default="n")
    ap.add_argument("--resolution", type=int, default=256, help="N of the holes and faces axes")
    ap.add_argument("--max-faces", type=int, default=5_000_000, help="faces axis: skip larger upsamplings")
    args = ap.parse_args()
    if args.axis != "n":
        run_axis(args.axis, args.resolution, args.max_faces)
        return
    repair(*synthetic.with_holes(*synthetic.icosphere(2)), resolution=16, method="harnack")  # warm numba caches
    cases = [("spot_4_holes", *spot_4_holes()[:2])]
    bunny = SHARED / "broken" / "stanford_bunny_res1_holes.obj"
    if bunny.exists() and not args.spot_only:
        m = read_mesh(bunny)
        cases.append(("stanford_bunny_res1_holes", np.array(m.V), np.array(m.F)))
    result = stamp({"note": "shared 2-core machine; times noisy; ratios from the same run", "cases": {}})
    for name, V, F in cases:
        rows, fit, ratios = run_case(name, V, F)
        result["cases"][name] = {"rows": rows, "fit": fit, "speedup": ratios}
        print(json.dumps({name: {"fit": fit, "speedup": ratios}}, indent=2), flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_scaling.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# bench_scaling", "", stamp_line(result), "", "Sparse extraction (meshfix) against N; dense marching cubes as baseline.", ""]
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
