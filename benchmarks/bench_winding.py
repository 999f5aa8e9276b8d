"""Winding-number throughput: libigl fast vs exact vs the cone trick, and libigl's per-call cost.

Writes benchmarks/results/bench_winding.json with

- ``faces_ladder``: queries/s of the fast, exact and cone methods on spheres
  with three holes, 320 to 328k faces (the cone cost follows |∂M|, not |F|);
- ``boundary_ladder``: the same on an 82k-face sphere with 1 to 1024 small
  holes, so the face count stays near 80k while |∂M| grows;
- ``fast_call_overhead``: libigl's fast winding number rebuilds its tree on
  every call, so time(1 query) is that overhead; compared with the per-query
  cost in a large batch;
- ``batch_sizes``: time and per-query cost vs batch size on the 82k mesh.

Every speed is also given as a ratio to a baseline measured in the same run
(exact for the cone, one-query calls for batching). Run:
``python benchmarks/bench_winding.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from meshfix import synthetic
from meshfix.winding import boundary, singular_edges, winding_number

OUT = Path(__file__).parent / "results" / "bench_winding.json"
REPEATS = 3
EXACT_BUDGET = 3e8  # triangle-query pairs per exact timing, to bound its run time


def best_time(fn, repeats=REPEATS) -> float:
    """Smallest wall time of ``repeats`` calls (the machine is shared, so take the least disturbed)."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def holey_sphere(subdivisions: int, hole_radius: float, n_holes: int = 3):
    V, F = synthetic.icosphere(subdivisions)
    centers = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float)[:n_holes]
    return synthetic.remove_faces(V, F, centers, hole_radius)


def rates(V, F, rng, k_fast=20000, k_cone=20000) -> dict:
    """Queries per second of each method on the mesh (V, F)."""
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    k_exact = int(np.clip(EXACT_BUDGET / len(F), 50, 20000))
    Q = rng.uniform(-1.2, 1.2, (max(k_fast, k_exact, k_cone), 3))
    b.solid_angle(Q[:10])  # numba compile / warm caches outside the timing
    t_fast = best_time(lambda: winding_number(V, F, Q[:k_fast], method="fast"))
    t_exact = best_time(lambda: winding_number(V, F, Q[:k_exact], method="exact"), repeats=1)
    t_cone = best_time(lambda: b.solid_angle(Q[:k_cone]))
    r = {
        "faces": len(F),
        "boundary_edges": len(E),
        "boundary_loops": int(b.n_loops),
        "fast_qps": k_fast / t_fast,
        "exact_qps": k_exact / t_exact,
        "cone_qps": k_cone / t_cone,
        "queries": {"fast": k_fast, "exact": k_exact, "cone": k_cone},
    }
    r["cone_vs_exact"] = r["cone_qps"] / r["exact_qps"]
    r["cone_vs_fast"] = r["cone_qps"] / r["fast_qps"]
    return r


def main() -> dict:
    rng = np.random.default_rng(0)
    t_start = time.perf_counter()
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "libigl": importlib.metadata.version("libigl"),
            "numba_threads": int(__import__("numba").get_num_threads()),
        },
        "note": "qps = queries per second, best of 3 (exact: 1 run); ratios are within this run",
    }

    result["faces_ladder"] = []
    for sub in range(2, 8):
        V, F = holey_sphere(sub, 0.3)
        result["faces_ladder"].append(rates(V, F, rng))
        print(f"faces {len(F):>7}: {result['faces_ladder'][-1]['cone_vs_exact']:.0f}x cone/exact")

    result["boundary_ladder"] = []
    sphere = synthetic.icosphere(6)
    for n_holes in (1, 4, 16, 64, 256, 1024):
        V, F = synthetic.with_holes(*sphere, n_holes=n_holes, radius=0.04, rng=np.random.default_rng(1))
        result["boundary_ladder"].append(rates(V, F, rng))
        print(f"boundary {result['boundary_ladder'][-1]['boundary_edges']:>5} edges")

    overhead = []
    for sub in (3, 5, 6, 7):
        V, F = synthetic.icosphere(sub)
        one = best_time(lambda V=V, F=F: winding_number(V, F, [[0.1, 0.2, 0.3]], method="fast"), 5)
        Q = rng.uniform(-1.2, 1.2, (100_000, 3))
        big = best_time(lambda V=V, F=F, Q=Q: winding_number(V, F, Q, method="fast"))
        overhead.append({
            "faces": len(F),
            "time_1_query_s": one,
            "time_100k_queries_s": big,
            "per_query_in_batch_s": big / len(Q),
            "one_call_costs_as_many_batched_queries": one / (big / len(Q)),
        })  # fmt: skip
    result["fast_call_overhead"] = overhead

    V, F = synthetic.icosphere(6)
    batches = []
    for k in (1, 10, 100, 1_000, 10_000, 100_000):
        Q = rng.uniform(-1.2, 1.2, (k, 3))
        t = best_time(lambda Q=Q: winding_number(V, F, Q, method="fast"))
        batches.append({"batch": k, "time_s": t, "per_query_s": t / k})
    for b in batches:
        b["speedup_vs_one_query_calls"] = batches[0]["time_s"] / b["per_query_s"]
    result["batch_sizes"] = {"faces": len(F), "rows": batches}
    result["total_seconds"] = time.perf_counter() - t_start

    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    from _results import stamp

    tmp.write_text(json.dumps(stamp(result), indent=2) + "\n")
    os.replace(tmp, OUT)
    return result


if __name__ == "__main__":
    r = main()
    print(f"wrote {OUT} in {r['total_seconds']:.0f} s")
