"""What ``auto`` does on every mesh of ../shared/meshes/broken and wild: exact, local fallback, or the grid.

Issue 16's acceptance: ``auto`` exact on at least 95% of them and none with a whole-mesh fallback.
Each mesh runs in its own process (a timeout ends it); per mesh: the outcome (``exact``, ``local``
with its regions, or ``harnack`` with the reason), certified, seconds, faces in and out, and the
share of the input's triangles that are in the output bit for bit, and the largest distance of a
traced corner from its source face's plane over the diagonal (issue 21: at most 1e-15 on exact
outputs). Writes
``results/auto_outcomes.json`` and ``.md``, stamped with the commit and load.

Usage: ``python benchmarks/auto_outcomes.py [name-part ...] [--timeout S]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from _results import ROOT, stamp, stamp_line

SHARED = ROOT.parent / "shared" / "meshes"
OUT = ROOT / "benchmarks" / "results" / "auto_outcomes"

CHILD = r"""
import json, sys, time
import numpy as np
from meshfix import repair
from meshfix.io import read_mesh
m = read_mesh(sys.argv[1])
t = time.perf_counter()
r = repair(m.V, m.F, method="auto")
dt = time.perf_counter() - t
fb = r.report["fallback"]
V, F = np.asarray(m.V), np.asarray(m.F)
key = lambda V, F: {tuple(sorted(map(tuple, V[f].tolist()))) for f in F}
kin = key(V, F)
out = {"outcome": "exact" if fb is None else fb["to"], "certified": r.certified, "seconds": dt,
       "faces_in": len(F), "faces_out": len(r.F), "reason": fb and fb["reason"],
       "input_triangles_kept": len(kin & key(r.V, r.F)) / max(len(kin), 1),
       "max_off_plane": (r.report.get("output") or {}).get("face_source", {}).get("max_off_plane"),
       "regions": [{k: g[k] for k in ("faces_replaced", "reason", "resolution")} for g in fb["regions"]]
       if fb and fb["to"] == "local" else None}
print("RESULT " + json.dumps(out))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="run only the meshes whose file name contains one of these")
    ap.add_argument("--timeout", type=float, default=900.0)
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"no {SHARED}", file=sys.stderr)
        return 1
    paths = sorted(p for d in ("broken", "wild") for p in (SHARED / d).iterdir()
                   if p.suffix.lower() in (".obj", ".off", ".ply", ".stl"))
    if args.names:
        paths = [p for p in paths if any(n in p.name for n in args.names)]
    rows = []
    for p in paths:
        t = time.perf_counter()
        try:
            cp = subprocess.run([sys.executable, "-c", CHILD, str(p)], capture_output=True, text=True,
                                timeout=args.timeout, cwd=ROOT)
            line = [x for x in cp.stdout.splitlines() if x.startswith("RESULT ")]
            row = json.loads(line[0][7:]) if line else {"outcome": "error", "reason": cp.stderr.strip()[-300:]}
        except subprocess.TimeoutExpired:
            row = {"outcome": "timeout"}
        row = {"name": p.name, **row, "wall_seconds": time.perf_counter() - t}
        rows.append(row)
        print(json.dumps(row), flush=True)
    counts = {k: sum(r["outcome"] == k for r in rows) for k in ("exact", "local", "harnack", "error", "timeout")}
    result = stamp({"meshes": len(rows), "counts": counts, "rows": rows})
    OUT.parent.mkdir(exist_ok=True)
    OUT.with_suffix(".json").write_text(json.dumps(result, indent=1))
    lines = ["# auto on ../shared/meshes/broken + wild", "", stamp_line(result), "",
             f"{len(rows)} meshes: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v), "",
             "| mesh | outcome | certified | s | faces in | faces out | input triangles kept | max off plane "
             "| regions / reason |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        what = r.get("regions") or r.get("reason") or ""
        lines.append(f"| {r['name']} | {r['outcome']} | {r.get('certified')} | {r.get('seconds', 0):.1f} | "
                     f"{r.get('faces_in', '')} | {r.get('faces_out', '')} | {r.get('input_triangles_kept', 0):.3f} | "
                     f"{r.get('max_off_plane')} | "
                     f"{json.dumps(what)[:200]} |")
    OUT.with_suffix(".md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
