"""Benchmark Harnack tracing against its baselines, and hybrid mesh tracing against libigl.

Run: ``python benchmarks/bench_trace.py [--quick]``; writes benchmarks/results/bench_trace.json.

Part 1 (same rays, same scenes): Harnack tracing vs sphere tracing (Lipschitz
constant estimated from sampled gradients, as a user would) vs fixed-step ray
marching, each scored against a brute-force reference (dense sampling plus
bisection): misses (reference hits, method does not), false hits (method
hits where the reference does not, or more than 1e-4 of the diagonal away).

Part 2: ``trace_mesh`` on the holey Stanford bunny at 512x512, with the
certified Lipschitz step (the default) and Harnack-only (``lipschitz=False``),
both scored on a pixel subset against brute force, and against
- the reference unit: ONE batched ``igl.fast_winding_number`` call over
  512*512 points (what any method that looks at w per pixel pays once);
- a naive wavefront: march every ray with a fixed step and call libigl's fast
  winding number for all active rays at every step (its tree is rebuilt on
  every call). It is measured on a subset of the pixels and extrapolated.

Part 3: the repair workload: many short grid-edge segments through the fill
function (``harnack_trace(FillSolidAngle(b), ..., tmax=edge_lengths)``).

The machine is shared with other jobs; the load average is recorded.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from meshfix import synthetic  # noqa: E402
from meshfix.trace import (  # noqa: E402
    DipoleSum,
    FillSolidAngle,
    Gyroid,
    MeshTracer,
    SphericalHarmonic,
    brute_force_mesh,
    brute_force_trace,
    harnack_trace,
    orbit_camera,
    polygon_solid_angle,
    ray_march,
    sphere_trace,
)
from meshfix.winding import boundary, singular_edges  # noqa: E402

BUNNY = ROOT.parent / "shared" / "meshes" / "broken" / "stanford_bunny_res1_holes.obj"
OUT = ROOT / "benchmarks" / "results" / "bench_trace.json"
TOL = 1e-4  # agreement tolerance, fraction of the scene diagonal
REPEATS = 3  # trace_mesh and the reference unit: median of this many runs


def scenes():
    import trimesh

    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0], [0, 0, 1]], 0.4)
    yield "fill (holey sphere)", FillSolidAngle(boundary(V, *singular_edges(F)))
    th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    yield "polygon (wavy loop)", polygon_solid_angle([np.stack([np.cos(th), np.sin(th), 0.4 * np.sin(3 * th)], 1)])
    yield "sph (l=3, m=1)", SphericalHarmonic(3, 1)
    s = trimesh.creation.icosphere(2)
    yield "dipole (sphere points)", DipoleSum(s.triangles_center, s.face_normals, s.area_faces)
    yield "gyroid (4D slice)", Gyroid(half_size=np.pi)


def _rays(fn, size):
    lo, hi = fn.bounds
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return orbit_camera(np.stack([c - 0.6 * r, c + 0.6 * r]), size=size, view=(35, 25)).rays()


def _score(fn, hits, ref):
    diag = float(np.linalg.norm(np.ptp(fn.bounds, axis=0)))
    both = hits.hit & ref.hit
    close = np.zeros(len(hits.t), bool)
    close[both] = np.abs(hits.t[both] - ref.t[both]) <= TOL * diag
    return {
        "agree_fraction": float(((hits.hit == ref.hit) & (~hits.hit | close)).mean()),
        "misses": int((ref.hit & ~hits.hit).sum()),
        "false_hits": int((hits.hit & ~close).sum()),
        "max_error_of_agreeing_hits": float(np.abs(hits.t[close] - ref.t[close]).max() / diag) if close.any() else 0.0,
    }


def _timed(f):
    t0 = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t0


def part1(size):
    rows = []
    for name, fn in scenes():
        origins, directions = _rays(fn, size)
        ref, t_ref = _timed(functools.partial(brute_force_trace, fn, origins, directions, samples=4000))
        diag = float(np.linalg.norm(np.ptp(fn.bounds, axis=0)))
        # a user's Lipschitz constant: the largest gradient seen on random samples
        rng = np.random.default_rng(0)
        X = rng.uniform(*fn.bounds, (20000, 3))
        L = float(np.nanmax(np.linalg.norm(fn.gradient(X), axis=1)))
        rays = (fn, origins, directions)
        methods = {
            "harnack": functools.partial(harnack_trace, *rays),
            "harnack (max_steps 2000)": functools.partial(harnack_trace, *rays, max_steps=2000),
            "sphere tracing (sampled L)": functools.partial(sphere_trace, *rays, lipschitz=L),
            "ray marching (diag/200)": functools.partial(ray_march, *rays, step=diag / 200),
        }
        if isinstance(fn, FillSolidAngle):  # the solid angle also has the Lipschitz step: show both
            methods["harnack (Harnack-only, lipschitz=False)"] = functools.partial(harnack_trace, *rays,
                                                                                 lipschitz=False)
        harnack_trace(fn, origins[:4], directions[:4])  # compile outside the timings
        entry = {"scene": name, "rays": len(origins), "reference_hits": int(ref.hit.sum()),
                 "reference_seconds": round(t_ref, 3), "lipschitz_used": L, "methods": {}}
        for mname, run in methods.items():
            hits, dt = _timed(run)
            entry["methods"][mname] = {
                "seconds": round(dt, 3),
                "rays_per_second": round(len(origins) / dt, 1),
                "mean_steps": float(hits.steps.mean()),
                "max_steps": int(hits.steps.max()),
                "ran_out_of_steps": int((hits.reason == 5).sum()),
                **_score(fn, hits, ref),
            }
        rows.append(entry)
        print(name, json.dumps(entry["methods"]["harnack"]), flush=True)
    return rows


def _naive_wavefront(V, F, origins, directions, t0, t1, step):
    """Fixed-step march with one igl.fast_winding_number call per step over all active rays."""
    import igl

    k = len(origins)
    t = t0.copy()
    active = np.flatnonzero(t1 > t0)
    prev = np.asarray(igl.fast_winding_number(V, F, origins[active] + t[active, None] * directions[active])) > 0.5
    calls, points = 1, len(active)
    hit_t = np.full(k, np.inf)
    while len(active):
        t[active] += step
        live = t[active] <= t1[active]
        active, prev = active[live], prev[live]
        if not len(active):
            break
        cur = np.asarray(igl.fast_winding_number(V, F, origins[active] + t[active, None] * directions[active])) > 0.5
        calls += 1
        points += len(active)
        cross = cur != prev
        hit_t[active[cross]] = t[active[cross]]
        active, prev = active[~cross], cur[~cross]
    return hit_t, calls, points


def part2(size):
    import igl

    from meshfix.io import read_mesh
    from meshfix.trace.harnack import clip_to_box
    from meshfix.winding.orient import orient

    if not BUNNY.exists():
        return {"skipped": f"{BUNNY} not available"}
    m = read_mesh(BUNNY)
    V, F = m.V, orient(m.V, m.F).F
    cam = orbit_camera(np.stack([V.min(0), V.max(0)]), size=(size, size), view=(-60, -30), up="y")
    origins, directions = cam.rays()
    # brute-force reference on every 32nd pixel in each direction
    ref_sub = (np.arange(size)[::32][:, None] * size + np.arange(size)[::32][None]).ravel()
    t_ref = brute_force_mesh(V, F, origins[ref_sub], directions[ref_sub], samples=1000)
    diag = float(np.linalg.norm(V.max(0) - V.min(0)))
    # load the compiled kernels (serial and parallel variants) outside the timings: a 128² image
    warm = orbit_camera(np.stack([V.min(0), V.max(0)]), size=(128, 128), view=(-60, -30), up="y").rays()
    modes = {}
    for lip in (False, True):
        MeshTracer(V, F, lipschitz=lip).trace(*warm)
        load = os.getloadavg()[0]
        runs = []
        for _ in range(REPEATS):  # the median of REPEATS runs, each with its own setup
            tracer, t_setup = _timed(lambda lip=lip: MeshTracer(V, F, lipschitz=lip))
            hits, t_trace = _timed(lambda tracer=tracer: tracer.trace(origins, directions))
            runs.append((t_setup + t_trace, t_setup, t_trace))
        _total, t_setup, t_trace = sorted(runs)[len(runs) // 2]
        h = hits
        ok = h.hit[ref_sub] == np.isfinite(t_ref)
        both = h.hit[ref_sub] & np.isfinite(t_ref)
        ok[both] &= np.abs(h.t[ref_sub][both] - t_ref[both]) <= TOL * diag
        s = h.summary()
        modes["lipschitz" if lip else "harnack_only"] = {
            "seconds": round(t_setup + t_trace, 3), "setup_seconds": round(t_setup, 3),
            "trace_seconds": round(t_trace, 3), "all_runs_seconds": [round(r[0], 3) for r in runs],
            "mean_steps": s["mean_steps"], "max_steps": s["max_steps"],
            "total_steps": int(h.steps.sum()), "hit_fraction": s["hit_fraction"],
            "fill_fraction": s["fill_fraction"], "ran_out_of_steps": s["max_steps_misses"],
            "brute_force_subset_rays": len(ref_sub),
            "brute_force_agree_fraction": float(ok.mean()),
            "brute_force_misses": int((np.isfinite(t_ref) & ~h.hit[ref_sub]).sum()),
            "load_average_1min_before": load,
            "hits": h,
        }
    off, on = modes["harnack_only"].pop("hits"), modes["lipschitz"].pop("hits")
    both = on.hit & off.hit
    modes["lipschitz_vs_harnack_only"] = {
        "same_hit_mask_fraction": float((on.hit == off.hit).mean()),
        "same_kind_fraction": float((on.kind == off.kind).mean()),
        "max_depth_difference_over_diag": float(np.abs(on.t[both] - off.t[both]).max() / diag),
        "steps_ratio": round(float(off.steps.sum() / max(on.steps.sum(), 1)), 2),
        "time_ratio": round(modes["harnack_only"]["seconds"] / modes["lipschitz"]["seconds"], 2),
    }
    hits, t_setup, t_trace = on, modes["lipschitz"]["setup_seconds"], modes["lipschitz"]["trace_seconds"]
    lo, hi = V.min(0), V.max(0)
    b0, b1 = clip_to_box(origins, directions, lo, hi)
    mid = np.where(b1 > b0, 0.5 * (b0 + b1), 1.0)
    Q = origins + mid[:, None] * directions
    unit_runs = sorted(_timed(lambda: igl.fast_winding_number(V, F, Q))[1] for _ in range(REPEATS))
    t_unit = unit_runs[len(unit_runs) // 2]
    # naive wavefront on every 8th pixel in each direction, extrapolated by its per-call cost model
    sub = (np.arange(size)[::8][:, None] * size + np.arange(size)[::8][None]).ravel()
    step = diag / 256
    (t_naive_hit, calls, points), t_naive_sub = _timed(
        lambda: _naive_wavefront(V, F, origins[sub], directions[sub], b0[sub], b1[sub], step))
    _, t_build = _timed(lambda: igl.fast_winding_number(V, F, Q[:1]))
    per_point = max(t_unit - t_build, 0.0) / len(Q)
    frac = len(sub) / len(origins)
    t_naive_full = calls * t_build + points / frac * per_point
    s = hits.summary()
    total = t_setup + t_trace
    return {
        "mesh": BUNNY.name,
        "faces": len(F),
        "singular_edges": int(tracer.boundary.n_edges),
        "loops": int(tracer.boundary.n_loops),
        "size": [size, size],
        "trace_mesh_seconds": round(total, 3),
        "trace_mesh_setup_seconds": round(t_setup, 3),
        "trace_mesh_trace_seconds": round(t_trace, 3),
        "hit_fraction": s["hit_fraction"],
        "fill_fraction": s["fill_fraction"],
        "mean_steps": s["mean_steps"],
        "max_steps": s["max_steps"],
        "ran_out_of_steps": s["max_steps_misses"],
        "modes": modes,
        "reference_unit_seconds": round(t_unit, 3),
        "reference_unit_all_runs_seconds": [round(t, 3) for t in unit_runs],
        "reference_unit_note": ("one igl.fast_winding_number call over 512*512 points (mid-box along each "
                                f"ray); trace_mesh and it are each the median of {REPEATS} runs"),
        "ratio_to_reference_unit": round(total / t_unit, 2),
        "naive_wavefront": {
            "note": ("fixed step diag/256, one igl.fast_winding_number call per step over all active "
                     f"rays; measured on {len(sub)} of {len(origins)} pixels (every 8th row and column) and "
                     "extrapolated as calls*tree_build + points/fraction*per_point"),
            "subset_rays": len(sub),
            "subset_seconds": round(t_naive_sub, 3),
            "calls": int(calls),
            "points_evaluated_subset": int(points),
            "tree_build_seconds": round(t_build, 4),
            "per_point_microseconds": round(per_point * 1e6, 3),
            "extrapolated_full_seconds": round(t_naive_full, 2),
            "subset_hits": int(np.isfinite(t_naive_hit).sum()),
        },
        "speedup_vs_naive": round(t_naive_full / total, 1),
        "targets": {
            "render_le_3s": total <= 3.0,
            "le_3x_reference_unit": total <= 3 * t_unit,
            "ge_10x_faster_than_naive": t_naive_full >= 10 * total,
        },
    }


def part3(n):
    """Short grid edges around the bunny's holes, as the repair helper traces them."""
    from meshfix.io import read_mesh

    if not BUNNY.exists():
        return {"skipped": f"{BUNNY} not available"}
    m = read_mesh(BUNNY)
    b = boundary(m.V, *singular_edges(m.F))
    fn = FillSolidAngle(b, bounds=np.stack([m.V.min(0), m.V.max(0)]))
    diag = float(np.linalg.norm(np.ptp(m.V, axis=0)))
    h = diag / 128
    rng = np.random.default_rng(1)
    # grid edges within 3 loop radii of the loops (the ones that are not certified fill-free)
    c = b.centers[rng.integers(0, b.n_loops, n)]
    r = b.radii[rng.integers(0, b.n_loops, n)]
    origins = np.round((c + rng.uniform(-3, 3, (n, 3)) * r[:, None]) / h) * h
    axis = rng.integers(0, 3, n)
    Dv = np.eye(3)[axis] * h
    out = {"segments": n, "edge_length": h}
    for lip in (True, False):
        harnack_trace(fn, origins[:16], Dv[:16], tmax=h, lipschitz=lip)
        hits, dt = _timed(lambda lip=lip: harnack_trace(fn, origins, Dv, tmax=h, lipschitz=lip))
        out["lipschitz" if lip else "harnack_only"] = {
            "seconds": round(dt, 3), "segments_per_second": round(n / dt, 1), "crossings": int(hits.hit.sum()),
            "mean_steps": float(hits.steps.mean()), "max_steps": int(hits.steps.max())}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller images (for a smoke run)")
    args = ap.parse_args()
    size1 = (24, 18) if args.quick else (48, 36)
    size2 = 128 if args.quick else 512
    load0 = os.getloadavg()
    res = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_average_before": load0,
                    "note": "shared with other jobs while running; timings vary with the load"},
        "part1_tracers": part1(size1),
    }
    res["part2_trace_mesh_bunny"] = part2(size2)
    print(json.dumps(res["part2_trace_mesh_bunny"], indent=1), flush=True)
    res["part3_repair_segments"] = part3(20_000 if args.quick else 100_000)
    print(json.dumps(res["part3_repair_segments"]), flush=True)
    res["machine"]["load_average_after"] = os.getloadavg()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(res, indent=2))
    os.replace(tmp, OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
