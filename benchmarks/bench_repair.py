"""Repair every shared mesh and every generated defect with four tools; time, certificate, distances.

Tools: meshfix (sparse certified extraction, ``method="harnack"``), libigl
winding numbers + dense marching cubes (``method="mc"``, same grid), pymeshfix,
and pymeshlab's close-holes filter. Every output goes through the same
certificate (:func:`meshfix.extract.certify.certify`). Distances are Chamfer /
Hausdorff as fractions of the reference's bbox diagonal, to the clean mesh where
one exists, otherwise to the input surface ("vs input"). ``<1°`` and ``<0.1°`` are
the shares of output triangles whose smallest angle is under 1° and 0.1°.

Run: ``python benchmarks/bench_repair.py [--resolution 128] [--hi 256]``.
Writes benchmarks/results/bench_repair.json and .md. With ``--speed`` it only times
meshfix against marching cubes at ``--hi`` on spot with 4 holes, the holey bunny and
Thingi10K 52863 (end to end, both certified), into bench_repair_speed.json / .md. The machine is shared with
other jobs, so absolute times are noisy; ratios come from the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cases import PAIRS, generated, shared
from _results import stamp, stamp_line

from meshfix import synthetic
from meshfix.extract.certify import certify
from meshfix.extract.metrics import surface_distance
from meshfix.extract.needles import _min_angles
from meshfix.pipeline import repair

RESULTS = Path(__file__).resolve().parent / "results"
SAMPLES = 50_000
HI_CASES = [*PAIRS, "gen/spot_4_holes"]


def run_meshfix(V, F, n, method):
    r = repair(V, F, resolution=n, method=method)
    return r.V, r.F, {"extract_seconds": r.report["timings"]["extract"]}


def run_pymeshfix(V, F, n):
    import pymeshfix

    mf = pymeshfix.MeshFix(V, F)
    mf.repair()
    return np.asarray(mf.points, np.float64), np.asarray(mf.faces, np.int64), {}


def run_pymeshlab(V, F, n):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    ms.meshing_close_holes(maxholesize=1_000_000)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64), {}


TOOLS = {
    "meshfix": lambda V, F, n: run_meshfix(V, F, n, "harnack"),
    "libigl_mc": lambda V, F, n: run_meshfix(V, F, n, "mc"),
    "pymeshfix": run_pymeshfix,
    "pymeshlab_close_holes": run_pymeshlab,
}


def measure(tool, V, F, ref, n):
    t = time.perf_counter()
    try:
        VO, FO, extra = TOOLS[tool](V, F, n)
    except Exception as exc:
        return {"tool": tool, "error": " ".join(f"{type(exc).__name__}: {exc}".split())[:200]}
    seconds = time.perf_counter() - t
    row = {"tool": tool, "seconds": round(seconds, 4), "faces": len(FO), **extra}
    if len(FO):
        ang = np.degrees(_min_angles(np.ascontiguousarray(VO, np.float64), np.ascontiguousarray(FO, np.int64)))
        row["under_1deg"] = float((ang < 1.0).mean())
        row["under_0.1deg"] = float((ang < 0.1).mean())
    cert = certify(VO, FO)
    row["certified"] = cert["ok"]
    row["failed"] = cert["failed"]
    row["shells"] = cert["checks"]["components"].get("shells")
    if len(FO):
        target = ref if ref is not None else (V, F)
        d = surface_distance(VO, FO, *target, samples=SAMPLES)
        row["chamfer"], row["hausdorff"] = d.chamfer, d.hausdorff
    return row


SPEED_CASES = ("gen/spot_4_holes", "broken/stanford_bunny_res1_holes.obj", "broken/thingi10k_52863_holes.stl")


def speed(cases, n, repeat):
    """End-to-end repair time of meshfix against dense marching cubes at one N, same run.

    Each case: meshfix ``repeat`` times (the median is the figure;
    every time is kept), then marching cubes once, both certified; the 1-minute load
    average is recorded around each run.
    """
    rows = []
    for name, V, F, _ in cases:
        row = {"case": name, "resolution": n, "faces_in": len(F)}
        # meshfix first: the load average then shows other jobs, not this run's own dense pass
        for method, times in (("harnack", repeat), ("mc", 1)):
            runs = []
            for _ in range(times):
                load = os.getloadavg()[0]
                t = time.perf_counter()
                r = repair(V, F, resolution=n, method=method)
                runs.append({"seconds": time.perf_counter() - t, "load_before": load,
                             "load_after": os.getloadavg()[0], "certified": r.certified,
                             "timings": r.report["timings"], "faces": len(r.F)})
            mid = sorted(runs, key=lambda x: x["seconds"])[len(runs) // 2]
            row[method] = {"seconds": mid["seconds"], "extract_seconds": mid["timings"]["extract"],
                           "certify_seconds": mid["timings"]["certify"], "certified": all(x["certified"] for x in runs),
                           "faces": mid["faces"], "all_seconds": [x["seconds"] for x in runs],
                           "load": [[x["load_before"], x["load_after"]] for x in runs], "timings": mid["timings"]}
        row["time_ratio"] = row["harnack"]["seconds"] / row["mc"]["seconds"]
        row["extract_time_ratio"] = row["harnack"]["extract_seconds"] / row["mc"]["extract_seconds"]
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k not in ("mc", "harnack")} | {
            "harnack_s": row["harnack"]["all_seconds"], "mc_s": row["mc"]["seconds"]}), flush=True)
    result = stamp({"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                "note": "2 shared cores; load averages recorded per run; ratios from this run"},
                    "resolution": n, "repeat": repeat, "rows": rows})
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_repair_speed.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# bench_repair --speed", "", stamp_line(result), "", f"End-to-end `meshfix.repair` at N={n}: sparse certified extraction "
             f"(`harnack`, median of {repeat}) against dense libigl marching cubes (`mc`, once), both certified, "
             "same run, shared 2-core machine.", "",
             "| case | mc s | harnack s (all runs) | ratio | extract ratio | certified | load (1 min) |",
             "|---|---:|---:|---:|---:|---|---|"]
    for r in rows:
        h, m = r["harnack"], r["mc"]
        runs = ", ".join(f"{x:.2f}" for x in h["all_seconds"])
        load = max(max(p) for p in h["load"] + m["load"])
        lines.append(f"| {r['case']} | {m['seconds']:.2f} | {h['seconds']:.2f} ({runs}) | {r['time_ratio']:.3f} | "
                     f"{r['extract_time_ratio']:.3f} | {'yes' if h['certified'] and m['certified'] else 'no'} | "
                     f"max {load:.2f} |")
    (RESULTS / "bench_repair_speed.md").write_text("\n".join(lines) + "\n")
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--hi", type=int, default=256, help="resolution of the few high-resolution points")
    ap.add_argument("--only", help="substring filter on case names")
    ap.add_argument("--speed", action="store_true",
                    help="only time meshfix against marching cubes at --hi on the speed cases "
                         "(writes bench_repair_speed.json/.md, leaves bench_repair.json alone)")
    ap.add_argument("--repeat", type=int, default=3, help="meshfix runs per case with --speed")
    args = ap.parse_args(argv)
    # warm the numba caches so the first case does not pay for loading them
    repair(*synthetic.with_holes(*synthetic.icosphere(2)), resolution=16)
    if args.speed:
        names = [c for c in SPEED_CASES if not args.only or args.only in c]
        pool = [c for c in generated() if c[0] in names] + [c for c in shared() if c[0] in names]
        speed(sorted(pool, key=lambda c: names.index(c[0])), args.hi, args.repeat)
        return
    cases = generated() + shared()
    if args.only:
        cases = [c for c in cases if args.only in c[0]]
    rows = []
    floors = {}
    for name, V, F, ref in cases:
        if name in PAIRS:
            # the broken input is itself this far from the clean reference (holes included):
            # no method that stays on the input surface can do better
            d = surface_distance(V, F, *ref, samples=SAMPLES)
            floors[name] = {"chamfer": d.chamfer, "hausdorff": d.hausdorff}
        against = "input" if ref is None else ("itself" if name.startswith("clean/") else "reference")
        for n in sorted({args.resolution, args.hi} if name in HI_CASES else {args.resolution}):
            for tool in TOOLS:
                if n != args.resolution and tool not in ("meshfix", "libigl_mc"):
                    continue
                row = {"case": name, "resolution": n, "faces_in": len(F), "distance_to": against,
                       **measure(tool, V, F, ref, n)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    result = stamp({
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "note": "2 shared cores; other jobs were running; compare ratios within this run"},
        "resolution": args.resolution, "hi_resolution": args.hi, "samples": SAMPLES,
        "input_to_reference": floors,
        "rows": rows, "summary": summarize(rows, args.resolution, args.hi),
    })
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_repair.json").write_text(json.dumps(result, indent=2) + "\n")
    (RESULTS / "bench_repair.md").write_text(markdown(result))
    print(json.dumps(result["summary"], indent=2))


def _get(rows, case, n, tool):
    for r in rows:
        if r["case"] == case and r["resolution"] == n and r["tool"] == tool:
            return r
    return None


def summarize(rows, n, hi):
    out = {"certified": {}, "pairs": {}, "spot_4_holes": {}}
    out["needles"] = {}
    for tool in TOOLS:
        rs = [r for r in rows if r["tool"] == tool and r["resolution"] == n]
        out["certified"][tool] = f"{sum(bool(r.get('certified')) for r in rs)}/{len(rs)}"
        # faces under 1° / 0.1° summed over every case at N, as a share of all faces
        tot = sum(r["faces"] for r in rs if "under_1deg" in r)
        if tot:
            out["needles"][tool] = {
                "under_1deg": sum(r["under_1deg"] * r["faces"] for r in rs if "under_1deg" in r) / tot,
                "under_0.1deg": sum(r["under_0.1deg"] * r["faces"] for r in rs if "under_1deg" in r) / tot,
            }
    if "meshfix" in out["needles"]:
        out["needles"]["meshfix"]["cases_with_more_under_1deg_than_mc"] = [
            r["case"] for r in rows if r["tool"] == "meshfix" and r["resolution"] == n and "under_1deg" in r
            and (m := _get(rows, r["case"], n, "libigl_mc")) and "under_1deg" in m
            and r["under_1deg"] > m["under_1deg"]]
    for case in HI_CASES:
        for res in (n, hi):
            a, b = _get(rows, case, res, "meshfix"), _get(rows, case, res, "libigl_mc")
            if a and b and "chamfer" in a and "chamfer" in b:
                key = "spot_4_holes" if "spot" in case else "pairs"
                out[key][f"{case}@{res}"] = {
                    "chamfer_meshfix": a["chamfer"], "chamfer_mc": b["chamfer"],
                    "chamfer_ratio": a["chamfer"] / b["chamfer"],
                    "seconds_meshfix": a["seconds"], "seconds_mc": b["seconds"],
                    "time_ratio": a["seconds"] / b["seconds"],
                    "extract_time_ratio": a["extract_seconds"] / b["extract_seconds"],
                    "under_1deg_meshfix": a.get("under_1deg"), "under_1deg_mc": b.get("under_1deg"),
                    "under_0.1deg_meshfix": a.get("under_0.1deg"), "under_0.1deg_mc": b.get("under_0.1deg"),
                }
    return out


def markdown(result):
    lines = ["# bench_repair", "", stamp_line(result), "",
             f"Grid resolution N={result['resolution']} (and N={result['hi_resolution']} for the pairs and "
             "spot). Distances: Chamfer / Hausdorff as fractions of the reference's bbox diagonal; "
             "`distance_to` says against what. `cert` is meshfix's certificate applied to every tool's "
             "output. Times in seconds on a shared 2-core machine.", "",
             "| case | N | tool | time | faces | cert | failed checks | shells | Chamfer | Hausdorff | vs | <1° | <0.1° |",
             "|---|---:|---|---:|---:|---|---|---:|---:|---:|---|---:|---:|"]
    for r in result["rows"]:
        if "error" in r:
            lines.append(f"| {r['case']} | {r['resolution']} | {r['tool']} | - | - | error | {r['error'][:80]} | | | | | | |")
            continue
        ch = f"{r['chamfer']:.2e}" if "chamfer" in r else "-"
        hd = f"{r['hausdorff']:.2e}" if "hausdorff" in r else "-"
        a1 = f"{100 * r['under_1deg']:.3f}%" if "under_1deg" in r else "-"
        a01 = f"{100 * r['under_0.1deg']:.4f}%" if "under_1deg" in r else "-"
        lines.append(f"| {r['case']} | {r['resolution']} | {r['tool']} | {r['seconds']:.2f} | {r['faces']} | "
                     f"{'yes' if r['certified'] else 'no'} | {', '.join(r['failed'])} | {r['shells']} | {ch} | {hd} "
                     f"| {r['distance_to']} | {a1} | {a01} |")
    lines += ["", "## Broken input vs its clean reference (the floor for any method on the input surface)", "",
              "```json", json.dumps(result["input_to_reference"], indent=2), "```"]
    lines += ["", "## Summary", "", "```json", json.dumps(result["summary"], indent=2), "```", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
