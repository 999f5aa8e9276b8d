"""Benchmark Harnack tracing against its baselines, and hybrid mesh tracing against libigl.

Run: ``python benchmarks/bench_trace.py [--quick] [--only PART]``; writes benchmarks/results/bench_trace.json
(``--only`` runs one part and updates its entry in an existing file).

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

Part 4: many holes. spot with 50 and 100 hole centres punched (as
``bench_scaling.py``'s ``spot_holes``: faces whose centroid is within 2% of the
diagonal of a vertex picked with seed 0; skipped without ../shared) and an
icosphere with 400 small holes, each rendered at 512x512 by ``trace_mesh``
with the fill march's certificates from the cluster tree (``far_field=True``,
the default; :mod:`meshfix.trace.far_field`) and with every singular edge
summed at every step (``far_field=False``), in the same run: the time ratio,
the same hits (mask, kind, depth), both against brute force on a pixel subset,
and the fill march alone on each ray's first segment (box entry to the first
face) with the edge terms it summed and its exact (all-edge) steps.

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
SPOT = ROOT.parent / "shared" / "meshes" / "clean" / "spot.obj"
HOLE_CENTRES = (50, 100)
HOLE_RADIUS = 0.02  # of the diagonal, as in bench_scaling.py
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


def spot_holes(centres, *, radius=HOLE_RADIUS, seed=0):
    """spot.obj with the faces within ``radius``·diagonal of ``centres`` random vertices removed
    (the same cases as bench_scaling.py's ``spot_holes``)."""
    from meshfix.io import read_mesh

    m = read_mesh(SPOT)
    V, F = np.array(m.V), np.array(m.F)
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    c = V[np.random.default_rng(seed).choice(len(V), centres, replace=False)]
    return synthetic.remove_faces(V, F, c, radius * diag)


def sphere_holes(n):
    """An icosphere (5 subdivisions) with n round holes at evenly spread centres (a Fibonacci
    lattice), radius 0.5/√n: n loops of a few edges each, the many-loop end of the ladder."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    th = np.pi * (1 + 5**0.5) * i
    c = np.stack([np.sqrt(1 - z * z) * np.cos(th), np.sqrt(1 - z * z) * np.sin(th), z], 1)
    return synthetic.remove_faces(*synthetic.icosphere(5), c, 0.5 / np.sqrt(n))


def part4(size):
    """trace_mesh on spot with many holes: the cluster tree's certificates against the exact sums."""
    from meshfix.trace.embree import FaceScene
    from meshfix.trace.march_kernel import march_fill
    from meshfix.trace.harnack import clip_to_box
    from meshfix.winding.orient import orient

    cases = [("sphere_400_holes", *sphere_holes(400))]
    if SPOT.exists():
        cases = [(f"spot_{c}_centres", *spot_holes(c)) for c in HOLE_CENTRES] + cases
    rows = []
    for name, V, F in cases:
        F = orient(V, F).F
        diag = float(np.linalg.norm(V.max(0) - V.min(0)))
        cam = orbit_camera(np.stack([V.min(0), V.max(0)]), size=(size, size), view=(30, 20))
        origins, directions = cam.rays()
        warm = orbit_camera(np.stack([V.min(0), V.max(0)]), size=(64, 64), view=(30, 20)).rays()
        modes, hits = {}, {}
        for ff in (False, True):  # compile and load both variants outside the timings
            MeshTracer(V, F, far_field=ff).trace(*warm)
        for ff in (False, True):
            load = os.getloadavg()[0]
            runs = []
            for _ in range(REPEATS):  # each with its own setup (the tree is built on the first march)
                t0 = time.perf_counter()
                tracer = MeshTracer(V, F, far_field=ff)
                h = tracer.trace(origins, directions)
                runs.append(time.perf_counter() - t0)
            hits[ff] = h
            s = h.summary()
            modes["tree" if ff else "exact"] = {
                "seconds": round(sorted(runs)[len(runs) // 2], 3), "all_runs_seconds": [round(r, 3) for r in runs],
                "total_steps": int(h.steps.sum()), "mean_steps": s["mean_steps"], "max_steps": s["max_steps"],
                "hit_fraction": s["hit_fraction"], "fill_fraction": s["fill_fraction"],
                "ran_out_of_steps": s["max_steps_misses"], "load_average_1min_before": load}
        b = tracer.boundary
        # the fill march alone, on each ray's first segment: box entry to the first face
        lo, hi = V.min(0), V.max(0)
        pad = 8 * tracer.eps_abs
        b0, b1 = clip_to_box(origins, directions, lo - pad, hi + pad)
        tf, _face = FaceScene(V, F).first_hit(origins, directions)
        live = np.flatnonzero(b1 > b0)
        seg = (origins[live], directions[live], b0[live], np.minimum(b1[live], tf[live]))
        kw = dict(eps=tracer.eps_abs, skip_min=tracer.tracer.skip_min, safety=1.0, max_steps=tracer.tracer.max_steps,
                  overstep=True, gradient_termination=True)
        march = {}
        for ff in (False, True):
            march_fill(tracer.fill, *(a[:256] for a in seg), far_field=ff, **kw)
            run = functools.partial(march_fill, tracer.fill, *seg, far_field=ff, **kw)
            runs = sorted((_timed(run) for _ in range(REPEATS)), key=lambda r: r[1])
            fm, dt = runs[len(runs) // 2]
            march["tree" if ff else "exact"] = {
                "seconds": round(dt, 3), "rays": len(live), "steps": int(fm.steps.sum()),
                "edge_terms": int(fm.edge_terms.sum()), "exact_steps": int(fm.exact_steps.sum()),
                "edge_terms_per_step": round(float(fm.edge_terms.sum() / max(fm.steps.sum(), 1)), 1),
                "fill_hits": int(np.isfinite(fm.t).sum())}
        march["time_ratio_exact_over_tree"] = round(march["exact"]["seconds"] / march["tree"]["seconds"], 2)
        march["edge_terms_ratio_exact_over_tree"] = round(march["exact"]["edge_terms"] / max(march["tree"]["edge_terms"], 1), 2)
        # agreement: with each other and with brute force on every 16th pixel in each direction
        ht, he = hits[True], hits[False]
        both = ht.hit & he.hit
        sub = (np.arange(size)[::16][:, None] * size + np.arange(size)[::16][None]).ravel()
        t_ref = brute_force_mesh(V, F, origins[sub], directions[sub], samples=1000)
        agree = {}
        for mode, h in (("tree", ht), ("exact", he)):
            ok = h.hit[sub] == np.isfinite(t_ref)
            bb = h.hit[sub] & np.isfinite(t_ref)
            ok[bb] &= np.abs(h.t[sub][bb] - t_ref[bb]) <= TOL * diag
            agree[mode] = {"brute_force_agree_fraction": float(ok.mean()),
                           "brute_force_misses": int((np.isfinite(t_ref) & ~h.hit[sub]).sum())}
        row = {
            "case": name, "faces": len(F), "singular_edges": int(b.n_edges),
            "loops": int(b.n_loops), "clusters": int(b.clusters.n_clusters), "size": [size, size],
            "trace_mesh": modes,
            "time_ratio_exact_over_tree": round(modes["exact"]["seconds"] / modes["tree"]["seconds"], 2),
            "fill_march_first_segment": march,
            "tree_vs_exact": {
                "same_hit_mask_fraction": float((ht.hit == he.hit).mean()),
                "same_kind_fraction": float((ht.kind == he.kind).mean()),
                "depth_within_tol_fraction": float((np.abs(ht.t[both] - he.t[both]) <= TOL * diag).mean()),
                "max_depth_difference_over_diag": float(np.abs(ht.t[both] - he.t[both]).max() / diag),
            },
            "brute_force_subset_rays": len(sub),
            "brute_force": agree,
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = {"note": ("trace_mesh over a 512x512 camera, median of 3 runs each with its setup; 'tree' = "
                    "far_field=True (default), 'exact' = far_field=False"), "cases": rows}
    if not SPOT.exists():
        out["skipped"] = f"the spot cases: {SPOT} not available"
    return out


PARTS = ("tracers", "bunny", "segments", "holes")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller images (for a smoke run)")
    ap.add_argument("--only", choices=PARTS, help="run one part and update its entry in an existing results file")
    args = ap.parse_args()
    size1 = (24, 18) if args.quick else (48, 36)
    size2 = 128 if args.quick else 512
    run = set(PARTS) if args.only is None else {args.only}
    res = json.loads(OUT.read_text()) if args.only and OUT.exists() else {}
    load0 = os.getloadavg()
    machine = "machine" if args.only is None else f"machine_{args.only}"  # the other parts keep theirs
    res[machine] = {"python": platform.python_version(), "cpus": os.cpu_count(), "load_average_before": load0,
                    "note": "shared with other jobs while running; timings vary with the load"}
    if "tracers" in run:
        res["part1_tracers"] = part1(size1)
    if "bunny" in run:
        res["part2_trace_mesh_bunny"] = part2(size2)
        print(json.dumps(res["part2_trace_mesh_bunny"], indent=1), flush=True)
    if "segments" in run:
        res["part3_repair_segments"] = part3(20_000 if args.quick else 100_000)
        print(json.dumps(res["part3_repair_segments"]), flush=True)
    if "holes" in run:
        res["part4_many_holes"] = part4(size2)
    res[machine]["load_average_after"] = os.getloadavg()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    from _results import stamp

    tmp.write_text(json.dumps(stamp(res), indent=2))
    os.replace(tmp, OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
