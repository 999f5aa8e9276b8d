"""Files per minute of ``meshfix batch`` over ../shared/meshes/broken: 1 and 2 local workers, and Dask.

Baseline: the same batch with one local worker and a fresh process per file
(``isolation="fresh"``), measured in the same run; the other runs are
reported as a ratio to it. Each runner is measured with warm children (the
default) and with fresh processes. Also measures what the isolation costs per
file (a worker that does nothing) in a warm child, a forked child and a fresh
interpreter.

Usage::

    python benchmarks/bench_batch.py [--method harnack|mc] [--resolution 96] [--timeout 300]

Writes benchmarks/results/bench_batch.json. The Dask cluster is a
LocalCluster on 127.0.0.1 started and closed here.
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

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))  # tests.batch.workers holds the do-nothing worker

from meshfix.batch import Job, Limits, Settings, run_batch, run_isolated  # noqa: E402

BROKEN = REPO.parent / "shared" / "meshes" / "broken"
OUT = HERE / "results" / "bench_batch.json"
OVERHEAD_FILES = 10


def _run(name: str, inputs, outdir: Path, **kw) -> dict:
    t0 = time.perf_counter()
    res = run_batch(inputs, outdir, **kw)
    elapsed = time.perf_counter() - t0
    ran = res.ok + res.failed
    return {
        "name": name,
        "files": len(res.records),
        "ok": res.ok,
        "failed": res.failed,
        "certified": res.totals()["certified"],
        "elapsed_s": round(elapsed, 2),
        "files_per_min": round(60 * ran / elapsed, 2),
        "cpu_s_total": round(sum((r.get("resources") or {}).get("cpu_s", 0.0) for r in res.records), 2),
        "peak_rss_mib_max": round(max((r.get("resources") or {}).get("peak_rss_mib", 0.0) for r in res.records), 1),
        "per_file_s": {Path(r["input"]).name: round((r.get("timings") or {}).get("total", 0.0), 2)
                       for r in res.records},
        "failures": {Path(r["input"]).name: r["error"] for r in res.failures},
    }


def _overhead(tmp: Path) -> dict:
    """Seconds per file of the isolation alone, in each kind of child."""
    from tests.batch import workers

    src = tmp / "noop.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    job = Job(0, str(src), str(tmp / "noop_out" / "noop.ply"), "h", 1, "s")
    out = {}
    for mode in ("warm", "fork", "subprocess"):
        run_isolated(job, Settings(), Limits(), worker=workers.noop_worker, mode=mode)  # warm up
        t0 = time.perf_counter()
        for _ in range(OVERHEAD_FILES):
            rec = run_isolated(job, Settings(), Limits(), worker=workers.noop_worker, mode=mode)
            assert rec["status"] == "ok", rec
        out[mode] = round((time.perf_counter() - t0) / OVERHEAD_FILES, 4)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="harnack", choices=("harnack", "mc"))
    ap.add_argument("--resolution", type=int, default=96)
    ap.add_argument("--timeout", type=float, default=300.0)
    args = ap.parse_args()
    if not BROKEN.is_dir():
        print(f"{BROKEN} not found; nothing to measure", file=sys.stderr)
        return 1
    from distributed import LocalCluster

    inputs = [str(BROKEN)]
    common = {"method": args.method, "resolution": args.resolution, "timeout": args.timeout}
    load_before = os.getloadavg()
    runs = []
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        overhead = _overhead(tmp)
        runs.append(_run("local, 1 worker, fresh processes", inputs, tmp / "l1f", jobs=1, isolation="fresh",
                         **common))
        runs.append(_run("local, 1 worker, warm children", inputs, tmp / "l1", jobs=1, **common))
        runs.append(_run("local, 2 workers, fresh processes", inputs, tmp / "l2f", jobs=2, isolation="fresh",
                         **common))
        runs.append(_run("local, 2 workers, warm children", inputs, tmp / "l2", jobs=2, **common))
        for isolation, label in (("fresh", "fresh interpreters"), ("warm", "warm children")):
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp",
                              host="127.0.0.1", dashboard_address=None) as cluster:
                runs.append(_run(f"dask LocalCluster, 2 worker processes x 1 thread, {label}", inputs,
                                 tmp / f"d2{isolation}", scheduler=cluster.scheduler_address,
                                 isolation=isolation, **common))
        with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                          host="127.0.0.1", dashboard_address=None) as cluster:
            runs.append(_run("dask LocalCluster, 1 in-process worker x 2 threads, warm children", inputs,
                             tmp / "d1", scheduler=cluster.scheduler_address, **common))
    base = runs[0]["files_per_min"]
    for r in runs:
        r["ratio_to_baseline"] = round(r["files_per_min"] / base, 3) if base else None
    result = {
        "benchmark": "meshfix batch files per minute",
        "inputs": f"{BROKEN} ({runs[0]['files']} files)",
        "settings": common,
        "baseline": "local, 1 worker, fresh processes (same run)",
        "runs": runs,
        "isolation_overhead_s_per_file": overhead,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
            "loadavg_before": [round(x, 2) for x in load_before],
            "loadavg_after": [round(x, 2) for x in os.getloadavg()],
            "note": "the load averages before and after are those of the whole machine",
        },
        "notes": [
            "warm children (meshfix.batch.warm) run the files one after another and are replaced "
            "after a crash, timeout or memory failure; fresh processes are forked from a forkserver "
            "locally (each still loads numba's kernels) and are fresh interpreters in Dask worker "
            "processes, which are daemonic and may not fork.",
        ],
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    from _results import stamp

    OUT.write_text(json.dumps(stamp(result), indent=2, ensure_ascii=False) + "\n")
    for r in runs:
        print(f"{r['name']:<55} {r['files_per_min']:7.2f} files/min  x{r['ratio_to_baseline']}  "
              f"ok {r['ok']} failed {r['failed']}  cpu {r['cpu_s_total']} s  peak {r['peak_rss_mib_max']} MiB")
    print(f"isolation overhead per file: {overhead}")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
