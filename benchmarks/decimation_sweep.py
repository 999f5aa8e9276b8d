"""Certified decimation over the broken meshes: every file at 20,000 / 5,000 / 500 faces.

Per file the default repair runs once (``method="auto"``); each target then decimates that
certified output as ``repair(..., target_faces=K)`` does
(:func:`meshfix.decimate.decimate_step`), and records faces before, faces reached, whether the
target was reached, stages tried, time, and the certificate of the decimated mesh. An output
already at or below a target is not decimated (its own certificate stands).

Run: ``python benchmarks/decimation_sweep.py [--targets 20000 5000 500]``. Writes
benchmarks/results/decimation_sweep.json and .md. Needs ../shared/meshes/broken.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from meshfix.decimate import decimate_step
from meshfix.io import read_mesh
from meshfix.pipeline import repair

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import stamp, stamp_line  # noqa: E402 - the benchmarks' own helper, beside this file

ROOT = Path(__file__).resolve().parents[1]
BROKEN = ROOT.parent / "shared" / "meshes" / "broken"
RESULTS = ROOT / "benchmarks" / "results"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, nargs="+", default=[20000, 5000, 500])
    ap.add_argument("files", nargs="*", help="default: every file in ../shared/meshes/broken")
    args = ap.parse_args()
    files = [Path(f) for f in args.files] or sorted(BROKEN.iterdir())
    rows = []
    for path in files:
        m = read_mesh(path)
        t = time.perf_counter()
        r = repair(m.V, m.F)
        base = {"file": path.name, "method": r.report.get("chosen", r.report["method"]),
                "repair_seconds": round(time.perf_counter() - t, 2), "faces_repaired": len(r.F)}
        for k in args.targets:
            t = time.perf_counter()
            V, F, cert, dec = decimate_step(r.V, r.F, r.report["certificate"], k, {})
            rows.append(dict(base, target=k, faces=len(F), reached=len(F) <= k,
                             stages=len(dec["stages"]) if dec else 0, certified=bool(cert["ok"]),
                             failed=cert["failed"], seconds=round(time.perf_counter() - t, 2),
                             load=round(os.getloadavg()[0], 1)))
            print(json.dumps(rows[-1]), flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    result = stamp({"rows": rows})
    (RESULTS / "decimation_sweep.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [stamp_line(result), "", "| file | method | faces repaired | target | faces | reached | stages | certified | s |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['file']} | {r['method']} | {r['faces_repaired']} | {r['target']} | {r['faces']} | "
              f"{'yes' if r['reached'] else 'no'} | {r['stages']} | {'yes' if r['certified'] else 'NO'} | "
              f"{r['seconds']} |" for r in rows]
    n_ok = sum(r["certified"] for r in rows)
    lines.append(f"\n{n_ok} of {len(rows)} certified; {sum(r['reached'] for r in rows)} reached the target.")
    (RESULTS / "decimation_sweep.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
