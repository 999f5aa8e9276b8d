"""Fill crossings along grid edges: meshfix's bracketed root finding against Harnack tracing.

meshfix places a vertex on the fill surface by sampling the lift of Ω mod 4π
along its grid edge (3 points, finer where Ω turns fast), bracketing the sign
change of w - 1/2 and refining it by Illinois regula falsi on Ω. The design's
alternative is to Harnack-trace the edge (``meshfix.trace.harnack_trace`` on
``FillSolidAngle``). This runs both on the same edges: every output vertex of a
repaired mesh that lies off the input faces, traced from its edge's lower
grid corner along the edge axis with tmax = h. Each side is timed ``REPEATS`` times in the same
process and the least time counts.

Run: ``python benchmarks/bench_fill_crossings.py``; writes benchmarks/results/bench_fill_crossings.json.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cases import spot_4_holes
from _results import stamp

from meshfix import synthetic
from meshfix.pipeline import repair
from meshfix.winding import boundary, singular_edges
from meshfix.winding.orient import orient

RESULTS = Path(__file__).resolve().parent / "results"

REPEATS = 3
"""Runs of meshfix's repair and of the Harnack trace per case; the least time of each counts."""


def run(name, V, F, n):
    import igl

    from meshfix.trace import harnack_trace
    from meshfix.trace.functions import FillSolidAngle

    # the least of REPEATS runs of each side (tens of milliseconds: the first call of a kernel in a
    # process, or a busy moment of the shared machine, would otherwise decide the ratio)
    runs = [repair(V, F, resolution=n, method="harnack") for _ in range(REPEATS)]
    r = min(runs, key=lambda x: x.report["timings"].get("extract.crossings", float("inf")))
    g = r.report["grid"]
    h, origin = g["h"], np.asarray(g["origin"])
    Fo = orient(V, F).F
    d = np.sqrt(igl.point_mesh_squared_distance(r.V, V, Fo)[0])
    on_fill = d > 1e-2 * h
    X = r.V[on_fill]
    u = (X - origin) / h
    frac = np.abs(u - np.round(u))
    axis = np.argmax(frac, axis=1)  # the one coordinate that is not on the lattice
    P0 = np.round(u) * h + origin
    rows = np.arange(len(X))
    P0[rows, axis] = origin[axis] + np.floor(u[rows, axis]) * h
    D = np.zeros_like(P0)
    D[rows, axis] = 1.0
    t_mine = X[rows, axis] - P0[rows, axis]
    E, m = singular_edges(Fo)
    fn = FillSolidAngle(boundary(V, E, m))
    seconds = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        hits = harnack_trace(fn, P0, D, tmax=h)
        seconds = min(seconds, time.perf_counter() - t0)
    ok = np.isfinite(hits.t)
    om = fn.boundary.solid_angle(X)
    out = {
        "case": name, "resolution": n, "fill_vertices": len(X),
        "meshfix_crossings_stage_seconds": r.report["timings"].get("extract.crossings"),
        "meshfix_fill_solve_seconds": r.report["timings"].get("extract.crossings.fill_solve"),
        "meshfix_max_abs_omega_minus_2pi": float(np.abs(om - 2 * np.pi).max()) if len(X) else None,
        "harnack_seconds": seconds,
        "harnack_hits": int(ok.sum()),
        "harnack_mean_steps": float(hits.steps.mean()) if len(X) else None,
        "harnack_p99_steps": float(np.percentile(hits.steps, 99)) if len(X) else None,
        "agree_within_1e-6_h": int((np.abs(hits.t[ok] - t_mine[ok]) < 1e-6 * h).sum()),
        "median_abs_dt_over_h": float(np.median(np.abs(hits.t[ok] - t_mine[ok])) / h) if ok.any() else None,
    }
    print(json.dumps(out), flush=True)
    return out


def main():
    repair(*synthetic.with_holes(*synthetic.icosphere(2)), resolution=16, method="harnack")
    cases = [("holey_sphere", *synthetic.with_holes(*synthetic.icosphere(4), n_holes=3, radius=0.25), 128),
             ("spot_4_holes", *spot_4_holes()[:2], 256)]
    rows = [run(*c) for c in cases]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_fill_crossings.json").write_text(json.dumps(stamp({"rows": rows}), indent=2) + "\n")


if __name__ == "__main__":
    main()
