"""The exact method against the grid methods and the hole fillers users know, in one run.

Cases: every mesh of ../shared/meshes/broken and wild, and the generated defects. Tools: meshfix ``exact`` (fill ``sheet``, and ``fair``), meshfix ``harnack`` at N=256, libigl
marching cubes (``mc``) at N=128 (dense N=256 costs ~15 s a mesh), pymeshfix, MeshLab's close-holes
(pymeshlab), MeshLib (degeneracies, self-intersections, then holes), CGAL's alpha wrap (alpha = diag/100, offset = diag/2000) and point-cloud-utils'
``make_mesh_watertight`` (its default resolution 20000). Per case and tool:

- time (s), end to end (the median of ``--repeat`` runs for the tools in ``TIMED``);
- certified: :func:`meshfix.extract.certify.certify` (the same certificate for every tool);
- faces out / faces in;
- kept: the share of points sampled on the input that lie within 1e-7 of the diagonal of the output;
- Chamfer to the clean mesh on the ground-truth pairs (../shared/meshes/SOURCES.md), else to the input;
- crossings: intersecting face pairs of the output by the exact test
  (:mod:`meshfix.extract.intersections`), for outputs up to ``--crossing-max-faces`` faces.

Run: ``python benchmarks/bench_exact.py``. Writes benchmarks/results/bench_exact.json and .md.
The machine is shared; the 1-minute load average is recorded per case, and ratios come from one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cases import PAIRS, generated, shared
from _results import commit, stamp, stamp_line

from meshfix.extract.certify import certify
from meshfix.extract.intersections import crossing_pairs
from meshfix.extract.metrics import sample_surface, surface_distance
from meshfix.pipeline import repair

RESULTS = Path(__file__).resolve().parent / "results"
SAMPLES = 20_000
KEPT_SAMPLES = 20_000
KEPT_TOLERANCE = 1e-7


def _meshfix(method, n=None, fill=None):
    def run(V, F, args):
        r = repair(V, F, method=method, resolution=n or args.resolution, fill=fill)
        fb = r.report.get("fallback")
        extra = {"meshfix_certified": r.certified, "chosen": r.report.get("chosen"),
                 "fallback_to": fb and fb.get("to")}
        if r.report.get("kept"):
            extra["fill_min_angle_deg"] = r.report["added"].get("min_angle_deg")
            extra["largest_fill_faces"] = (r.report["added"].get("largest") or {}).get("faces")
        return r.V, r.F, extra
    return run


def run_pymeshfix(V, F, args):
    import pymeshfix

    mf = pymeshfix.MeshFix(V, F)
    mf.repair()
    return np.asarray(mf.points, np.float64), np.asarray(mf.faces, np.int64), {}


def run_pymeshlab(V, F, args):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    ms.meshing_close_holes(maxholesize=1_000_000)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64), {}


def run_alpha_wrap(V, F, args):
    import CGAL.CGAL_Alpha_wrap_3 as aw
    from CGAL.CGAL_Kernel import Point_3
    from CGAL.CGAL_Polyhedron_3 import Polyhedron_3

    from meshfix.io import read_mesh

    pts = aw.Point_3_Vector()
    for p in V:
        pts.append(Point_3(float(p[0]), float(p[1]), float(p[2])))
    polys = aw.Polygon_Vector()
    for f in F:
        iv = aw.Int_Vector()
        for i in f:
            iv.append(int(i))
        polys.append(iv)
    d = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    P = Polyhedron_3()
    aw.alpha_wrap_3(pts, polys, d / 100, d / 2000, P)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "wrap.off"
        P.write_to_file(str(path))
        m = read_mesh(path)
    return m.V, m.F, {}


def run_meshlib(V, F, args):
    """MeshLib's repair as its users chain it: degeneracies fixed (deviation <= 1e-5 of the diagonal),
    self-intersections fixed (``SelfIntersections.fix``, its defaults), then every hole filled
    (``fillHole``, its default metric)."""
    import meshlib.mrmeshnumpy as mn
    import meshlib.mrmeshpy as mr

    mesh = mn.meshFromFacesVerts(np.ascontiguousarray(F, np.int32), np.ascontiguousarray(V, np.float64))
    params = mr.FixMeshDegeneraciesParams()
    params.maxDeviation = 1e-5 * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    mr.fixMeshDegeneracies(mesh, params)
    mr.SelfIntersections.fix(mesh, mr.SelfIntersections.Settings())
    for edge in mesh.topology.findHoleRepresentiveEdges():
        mr.fillHole(mesh, edge)
    mesh.pack()
    return (np.asarray(mn.getNumpyVerts(mesh), np.float64), np.asarray(mn.getNumpyFaces(mesh.topology), np.int64),
            {})


def run_pcu(V, F, args):
    import point_cloud_utils as pcu

    vw, fw = pcu.make_mesh_watertight(V, F, resolution=20_000)
    return np.asarray(vw, np.float64), np.asarray(fw, np.int64), {}


TOOLS = {
    "exact": _meshfix("exact", fill="sheet"),
    "exact_fair": _meshfix("exact", fill="fair"),
    "auto": _meshfix("auto"),
    "harnack": _meshfix("harnack"),
    "mc": lambda V, F, args: _meshfix("mc", n=args.mc_resolution)(V, F, args),
    "pymeshfix": run_pymeshfix,
    "meshlab_close_holes": run_pymeshlab,
    "meshlib": run_meshlib,
    "cgal_alpha_wrap": run_alpha_wrap,
    "pcu_watertight": run_pcu,
}


def kept_share(V, F, VO, FO, rng) -> float:
    """Share of points sampled on (V, F) within KEPT_TOLERANCE of the diagonal of (VO, FO)."""
    import igl

    P = sample_surface(V, F, KEPT_SAMPLES, rng)
    d = np.sqrt(igl.point_mesh_squared_distance(P, VO, FO)[0])
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    return float((d <= KEPT_TOLERANCE * diag).mean())


REAL = ("broken/", "wild/")
"""The real broken meshes of ../shared/meshes (issue 16 runs bench_exact over both folders)."""

TIMED = ("exact", "exact_fair", "auto", "harnack", "pymeshfix", "meshlib")
"""Tools whose times the acceptance compares: each runs ``--repeat`` times and the median counts (the
first call in a process also loads numba's cached kernels)."""


def measure(tool, V, F, ref, args):
    times = []
    for _ in range(args.repeat if tool in TIMED else 1):
        t = time.perf_counter()
        try:
            VO, FO, extra = TOOLS[tool](V, F, args)
        except Exception as exc:  # a tool that fails is a row with its error, not a crash of the run
            return {"tool": tool, "seconds": time.perf_counter() - t,
                    "error": " ".join(f"{type(exc).__name__}: {exc}".split())[:200]}
        times.append(time.perf_counter() - t)
    seconds = float(np.median(times))
    VO, FO = np.ascontiguousarray(VO, np.float64), np.ascontiguousarray(FO, np.int64)
    row = {"tool": tool, "seconds": seconds, "seconds_each": times, "faces": len(FO),
           "faces_ratio": len(FO) / max(len(F), 1), **extra}
    if len(FO) == 0:
        row.update(certified=False, failed=["nonempty"])
        return row
    cert = certify(VO, FO)
    row["certified"], row["failed"] = cert["ok"], cert["failed"]
    rng = np.random.default_rng(0)
    row["kept"] = kept_share(V, F, VO, FO, rng)
    target = ref if ref is not None else (V, F)
    d = surface_distance(VO, FO, *target, samples=SAMPLES)
    row["chamfer"], row["hausdorff"] = d.chamfer, d.hausdorff
    if len(FO) <= args.crossing_max_faces:
        row["crossings"] = len(crossing_pairs(VO, FO))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=256, help="harnack's N (default 256)")
    ap.add_argument("--mc-resolution", type=int, default=128, help="marching cubes' N (default 128)")
    ap.add_argument("--tools", default=",".join(TOOLS), help="comma-separated subset of " + ",".join(TOOLS))
    ap.add_argument("--cases", default="", help="only cases whose name contains one of these (comma-separated)")
    ap.add_argument("--crossing-max-faces", type=int, default=200_000,
                    help="count crossing pairs only for outputs up to this many faces (default 200000)")
    ap.add_argument("--repeat", type=int, default=3,
                    help=f"runs of each of {', '.join(TIMED)} per case; the median time counts (default 3)")
    ap.add_argument("--update", action="store_true",
                    help="in an existing bench_exact.json, replace only the cells (case and tool) run now")
    args = ap.parse_args(argv)
    tools = [t for t in args.tools.split(",") if t]
    cases = shared(kinds=("broken", "wild")) + generated()
    if args.cases:
        keys = args.cases.split(",")
        cases = [c for c in cases if any(k in c[0] for k in keys)]
    rows, measured_at = [], commit()  # one checkout for the whole run: each cell names it
    for name, V, F, ref in cases:
        V, F = np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64)
        case = {"case": name, "faces_in": len(F), "reference": "clean" if ref is not None else "input",
                "load": os.getloadavg()[0], "tools": {}}
        for tool in tools:
            case["tools"][tool] = r = {**measure(tool, V, F, ref, args), "commit": measured_at}
            print(json.dumps({"case": name, "tool": tool, **{k: r.get(k) for k in
                  ("seconds", "certified", "faces", "kept", "chamfer", "crossings", "error")}}), flush=True)
        rows.append(case)
    if args.update and (RESULTS / "bench_exact.json").exists():
        old = json.loads((RESULTS / "bench_exact.json").read_text())
        rows = merge_rows(old["rows"], rows)
        tools = list(dict.fromkeys([*old.get("tools", TOOLS), *tools]))
    result = stamp({"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                                "note": "2 shared cores, other jobs running; 1-minute load average per case"},
                    "resolution": args.resolution, "mc_resolution": args.mc_resolution, "repeat": args.repeat,
                    "pairs": PAIRS, "tools": tools, "rows": rows})
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_exact.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    (RESULTS / "bench_exact.md").write_text(markdown(result, tools))
    print(f"wrote {RESULTS / 'bench_exact.json'} and {RESULTS / 'bench_exact.md'}")
    return 0


def merge_rows(old: list[dict], new: list[dict]) -> list[dict]:
    """``old``'s rows with the cells measured in ``new`` replacing theirs (tool by tool), new cases appended.

    Each cell keeps the commit it was measured at, so a table of several runs says which is which.
    """
    fresh = {c["case"]: c for c in new}
    rows = []
    for c in old:
        n = fresh.pop(c["case"], None)
        rows.append(c if n is None else {**c, "faces_in": n["faces_in"], "load": n["load"],
                                         "tools": {**c["tools"], **n["tools"]}})
    return rows + list(fresh.values())


def _cell(r: dict) -> str:
    if "error" in r:
        return "error"
    cert = "ok" if r["certified"] else "FAIL"
    parts = [f"{r['seconds']:.2f}s", cert, f"{r['faces_ratio']:.2f}x"]
    if "kept" in r:
        parts.append(f"kept {100 * r['kept']:.0f}%")
    if "chamfer" in r:
        parts.append(f"C {r['chamfer']:.1e}")
    if r.get("crossings") is not None:
        parts.append(f"X {r['crossings']}")
    return " / ".join(parts)


def markdown(result: dict, tools) -> str:
    lines = ["# bench_exact", "", stamp_line(result), "",
             f"One run, shared 2-core machine (load per case in the JSON); {', '.join(TIMED)}: median of "
             f"{result.get('repeat', 1)} runs. harnack at N={result['resolution']}, "
             f"marching cubes at N={result['mc_resolution']}. Each cell: time / certificate / faces out ÷ faces in / "
             "share of the input kept (within 1e-7 of the diagonal) / Chamfer (to the clean mesh for the pairs, "
             "else to the input; fraction of the diagonal) / crossing face pairs (exact test; blank above the "
             "face cap).", "",
             "| case | faces in | " + " | ".join(tools) + " |", "|---|---:|" + "---|" * len(tools)]
    for c in result["rows"]:
        lines.append(f"| {c['case']} | {c['faces_in']} | "
                     + " | ".join(_cell(c["tools"][t]) if t in c["tools"] else "–" for t in tools) + " |")
    commits = {}
    for c in result["rows"]:
        for t, r in c["tools"].items():
            commits.setdefault(r.get("commit", "before cells were stamped"), set()).add(t)
    if len(commits) > 1:
        lines += ["", "Cells come from more than one run (`--update`): " + "; ".join(
            f"{', '.join(sorted(ts))} at `{k[:12]}`" for k, ts in commits.items()) + "."]
    lines += ["", "## Acceptance figures (issues 10 and 16; real meshes: ../shared/meshes/broken and wild)", ""]
    broken = [c for c in result["rows"] if c["case"].startswith(REAL)]
    ok_exact = [c["case"] for c in broken if c["tools"].get("exact", {}).get("certified")]
    ok_auto = [c["case"] for c in broken if c["tools"].get("auto", {}).get("certified")]
    lines.append(f"- exact certifies {len(ok_exact)} of {len(broken)} real meshes; auto certifies "
                 f"{len(ok_auto)} of {len(broken)}.")
    chosen = [c["tools"]["auto"].get("fallback_to") or c["tools"]["auto"].get("chosen") for c in broken
              if "seconds" in c["tools"].get("auto", {})]
    chosen = [k for k in chosen if k is not None]  # rows from before the method was recorded
    if chosen:
        counts = {k: chosen.count(k) for k in sorted(set(map(str, chosen)))}
        lines.append(f"- auto on the {len(broken)} real meshes (issue 16: exact on >= 95%, no whole-mesh "
                     "fallback): " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    for tool in ("exact", "exact_fair", "auto"):
        timed = [(c["tools"][tool]["seconds"], c["tools"]["pymeshfix"]["seconds"]) for c in broken
                 if all("seconds" in c["tools"].get(t, {}) and "error" not in c["tools"][t]
                        for t in (tool, "pymeshfix"))]
        if timed:
            me, mp = np.median([a for a, _ in timed]), np.median([b for _, b in timed])
            lines.append(f"- median time over the {len(timed)} real meshes both finished: {tool} {me:.3f} s, "
                         f"pymeshfix {mp:.3f} s, ratio {me / mp:.2f} (issue 16: within 2x)")
    for tool in tools:
        cells = [c["tools"][tool] for c in broken if tool in c["tools"]]
        if cells:
            lines.append(f"- {tool}: certified on {sum(bool(r.get('certified')) for r in cells)} of {len(cells)} real "
                         f"meshes, {sum('error' in r for r in cells)} errors, crossings in "
                         f"{sum(bool(r.get('crossings')) for r in cells)} outputs")
    for tool in ("exact", "exact_fair"):
        slower = [(c["case"], c["tools"][tool]["seconds"], c["tools"]["harnack"]["seconds"]) for c in broken
                  if "harnack" in c["tools"] and c["tools"].get(tool, {}).get("certified")
                  and "seconds" in c["tools"]["harnack"]
                  and c["tools"][tool]["seconds"] > c["tools"]["harnack"]["seconds"]]
        failed = [c["case"] for c in broken if tool in c["tools"] and not c["tools"][tool].get("certified")]
        lines.append(f"- {tool} slower than harnack N={result['resolution']} on: "
                     + (", ".join(f"{n} ({a:.2f} s vs {b:.2f} s)" for n, a, b in slower) or "none")
                     + f"; not certified (auto falls back) on: {', '.join(failed) or 'none'}")
    for c in result["rows"]:
        t = c["tools"]
        if "exact" in t and "pymeshfix" in t and "seconds" in t["exact"] and "seconds" in t["pymeshfix"]:
            e, p = t["exact"], t["pymeshfix"]
            ch = (f", Chamfer exact/pymeshfix {e['chamfer'] / p['chamfer']:.2f}"
                  if e.get("chamfer") and p.get("chamfer") else "")
            chf = ""
            if t.get("exact_fair", {}).get("chamfer") and p.get("chamfer"):
                chf = f", fair/pymeshfix {t['exact_fair']['chamfer'] / p['chamfer']:.2f}"
            tf = ""
            if "seconds" in t.get("exact_fair", {}):
                tf = f", exact_fair/pymeshfix {t['exact_fair']['seconds'] / p['seconds']:.2f}"
            lines.append(f"- {c['case']}: time exact/pymeshfix {e['seconds'] / p['seconds']:.2f}{tf}{ch}{chf}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
