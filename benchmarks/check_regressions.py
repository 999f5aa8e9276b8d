"""Benchmark guard: rerun a fast subset of the benchmarks and compare each ratio with its results file.

Each probe reruns a few rows of one benchmark with the same case, resolution and method as the
committed row, in this process, and computes the same ratio (meshfix against its baseline measured
in the same run) as the committed figure in ``benchmarks/results/``. A ratio more than
``--tolerance`` (25%) worse than the committed one is a regression: the script prints one line per
regression and exits 1. "Worse" is a factor: a lower-is-better ratio r regresses when
r_new > 1.25 r_old, a higher-is-better one when r_new < r_old / 1.25.

Probes (default: about a minute or two on the shared 2-core machine):

- ``scaling``: bench_scaling.json, spot with 4 holes at N = 128, harnack against dense marching
  cubes (``total_mc_over_meshfix`` and ``extract_mc_over_meshfix``, higher is better);
- ``repair``: bench_repair.json, the generated holey sphere at N = 128, meshfix against libigl
  marching cubes (time ratio, lower is better);
- ``exact``: bench_exact.json, ``broken/casting_inverted.off`` (needs ../shared), the exact and the
  harnack method against marching cubes at the file's resolutions (lower is better);
- ``exact_meshes``: bench_exact.json, the holey bunny and the teapot (needs ../shared), the exact
  method against harnack at the file's N, the median of 3 runs each (lower is better);
- ``winding``: bench_winding.json, libigl's fast winding number in batches of 1000 against one-query
  calls on the 82k-face sphere (higher is better);
- ``trace``: bench_trace.json part 2, ``trace_mesh`` on the holey bunny at 512² against one batched
  fast winding number over as many points (needs ../shared; lower is better);
- ``fill_crossings``: bench_fill_crossings.json, Harnack tracing of the fill edges against meshfix's
  crossing stage on the holey sphere at N = 128 (higher is better);
- ``assembly``: bench_assembly.json, auto against harnack on the 8 rotated icospheres (lower is better);
- ``startup``: bench_startup.json, ``meshfix repair`` of the example torus in a fresh process against
  pymeshfix's, in CPU time (lower is better).

With ``--full`` also

- ``repair_speed``: bench_repair_speed.json, spot at N = 256 (harnack against dense marching cubes;
  the dense pass alone takes 20–120 s on the loaded machine);
- ``batch``: bench_batch.json, ``meshfix batch`` over ../shared's broken meshes with one local worker,
  warm children against fresh processes (higher is better): its 13 fresh processes take 10 s on a
  quiet machine and 90 s at a load of 9, so it is not in the fast subset.

decimation_sweep has no probe: it records which outputs certify at which target, not a time ratio
(its tests check that). The tori case of bench_assembly (18 s for the grid) is left to its full run.

``--slow MODULE:NAME=SECONDS`` replaces the function ``NAME`` of ``MODULE`` by one that sleeps that
long first (for showing that the guard catches a slowed kernel), e.g.
``--slow meshfix.extract.sparse:remove_needles=1``.

Run: ``python benchmarks/check_regressions.py [--only scaling,repair] [--full] [--tolerance 0.25]``.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE))

TOLERANCE = 0.25


@dataclass(frozen=True)
class Figure:
    """One ratio: its committed and its fresh value, and which way is better."""

    name: str
    committed: float
    fresh: float
    higher_is_better: bool

    @property
    def worse_by(self) -> float:
        """How many times worse the fresh value is than the committed one (< 1: better)."""
        if self.higher_is_better:
            return self.committed / self.fresh if self.fresh > 0 else float("inf")
        return self.fresh / self.committed if self.committed > 0 else float("inf")


def regressions(figures, tolerance: float = TOLERANCE) -> list[str]:
    """One line for each figure more than ``tolerance`` worse than its committed value.

    Parameters
    ----------
    figures : iterable of Figure
    tolerance : float
        0.25: a regression is a ratio worse by a factor above 1.25.

    Returns
    -------
    lines : list of str
        Empty when nothing regressed.
    """
    out = []
    for f in figures:
        if not (f.worse_by <= 1.0 + tolerance):  # NaN counts as a regression
            way = "higher" if f.higher_is_better else "lower"
            out.append(f"REGRESSION {f.name}: {f.fresh:.4g} against committed {f.committed:.4g} "
                       f"({way} is better; {100 * (f.worse_by - 1):.0f}% worse, limit {100 * tolerance:.0f}%)")
    return out


def _load(name: str) -> dict:
    return json.loads((RESULTS / name).read_text())


def _timed(fn, repeat: int = 1) -> float:
    """Smallest wall time of ``repeat`` calls."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _repair_seconds(V, F, n, method, *, key="total", repeat=1, **kw):
    """Smallest of ``repeat`` runs' report timings (``total`` or ``extract``), as the benchmarks record."""
    from meshfix.pipeline import repair

    best = {}
    for _ in range(repeat):
        r = repair(V, F, resolution=n, method=method, **kw)
        for k in ("total", "extract"):
            best[k] = min(best.get(k, float("inf")), r.report["timings"].get(k, float("nan")))
    return best


def probe_scaling():
    from _cases import spot_4_holes

    V, F, _ = spot_4_holes()
    committed = _load("bench_scaling.json")["cases"]["spot_4_holes"]["speedup"]
    out = []
    for n in (128,):  # N = 64 takes ~0.05 s to extract: too short to time on the loaded machine
        h = _repair_seconds(V, F, n, "harnack", repeat=3)  # the least disturbed of a few short runs
        m = _repair_seconds(V, F, n, "mc")
        c = committed[f"N={n}"]
        out.append(Figure(f"bench_scaling spot_4_holes N={n} total_mc_over_meshfix",
                          c["total_mc_over_meshfix"], m["total"] / h["total"], True))
        out.append(Figure(f"bench_scaling spot_4_holes N={n} extract_mc_over_meshfix",
                          c["extract_mc_over_meshfix"], m["extract"] / h["extract"], True))
    return out


def probe_repair():
    from _cases import generated

    name, V, F, _ = next(c for c in generated() if c[0] == "gen/holes")
    rows = _load("bench_repair.json")["rows"]
    n = 128
    sec = {r["tool"]: r["seconds"] for r in rows if r["case"] == name and r["resolution"] == n and "seconds" in r}
    from meshfix.pipeline import repair

    h = _timed(lambda: repair(V, F, resolution=n, method="harnack"), 2)
    m = _timed(lambda: repair(V, F, resolution=n, method="mc"))
    return [Figure(f"bench_repair {name} N={n} meshfix/libigl_mc seconds", sec["meshfix"] / sec["libigl_mc"],
                   h / m, False)]


def probe_exact():
    from _cases import SHARED

    from meshfix.io import read_mesh
    from meshfix.pipeline import repair

    case = "broken/casting_inverted.off"
    if not (SHARED / case).exists():
        return []
    d = _load("bench_exact.json")
    row = next(r for r in d["rows"] if r["case"] == case)["tools"]
    mesh = read_mesh(SHARED / case)
    V, F = np.array(mesh.V), np.array(mesh.F)
    mc = _timed(lambda: repair(V, F, method="mc", resolution=d["mc_resolution"]))
    ex = _timed(lambda: repair(V, F, method="exact", resolution=d["resolution"], fill="sheet"), 2)
    ha = _timed(lambda: repair(V, F, method="harnack", resolution=d["resolution"]), 2)
    return [Figure(f"bench_exact {case} exact/mc seconds", row["exact"]["seconds"] / row["mc"]["seconds"],
                   ex / mc, False),
            Figure(f"bench_exact {case} harnack/mc seconds", row["harnack"]["seconds"] / row["mc"]["seconds"],
                   ha / mc, False)]


EXACT_MESHES = ("broken/stanford_bunny_res1_holes.obj", "broken/teapot.obj")
"""The meshes of :func:`probe_exact_meshes`: the exact method's two slowest certified rows of
bench_exact, where its fills, labels and certificate all do real work."""


def probe_exact_meshes():
    """bench_exact on :data:`EXACT_MESHES` (needs ../shared): the exact method's time (bench_exact's
    ``exact`` tool, sheet fills, the one its acceptance line's median uses) against harnack's at the
    file's N on the same mesh (lower is better), each the median of 3 runs as bench_exact times them
    (both use both cores, so their ratio moves less with the load than one against pymeshfix's one
    thread, which moved 30% between two runs at load 5). Between the rows of 29d312d and those of
    4dd861f the bunny's went from 0.51 to 1.29 and the teapot's from 0.69 to 2.62 with no probe to
    see it (issue 23)."""
    import bench_exact as be
    from _cases import SHARED

    from meshfix.io import read_mesh

    d = _load("bench_exact.json")
    rows = {r["case"]: r["tools"] for r in d["rows"]}
    args = argparse.Namespace(resolution=d["resolution"])
    out = []
    for case in EXACT_MESHES:
        if not (SHARED / case).exists() or case not in rows:
            continue
        mesh = read_mesh(SHARED / case)
        V, F = np.array(mesh.V), np.array(mesh.F)
        mine = _median_time(lambda: be.TOOLS["exact"](V, F, args), 3)
        grid = _median_time(lambda: be.TOOLS["harnack"](V, F, args), 3)
        row = rows[case]
        out.append(Figure(f"bench_exact {case} exact/harnack seconds",
                          row["exact"]["seconds"] / row["harnack"]["seconds"], mine / grid, False))
    return out


def _median_time(fn, repeat: int) -> float:
    """Median wall time of ``repeat`` calls (bench_exact's figure)."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def probe_winding():
    from meshfix import synthetic
    from meshfix.winding import winding_number

    d = _load("bench_winding.json")["batch_sizes"]
    V, F = synthetic.icosphere(6)
    assert len(F) == d["faces"], "bench_winding's batch mesh changed"
    rng = np.random.default_rng(0)
    one = _timed(lambda: winding_number(V, F, rng.uniform(-1.2, 1.2, (1, 3)), method="fast"), 3)
    Q = rng.uniform(-1.2, 1.2, (1000, 3))
    per = _timed(lambda: winding_number(V, F, Q, method="fast"), 3) / 1000
    c = next(r for r in d["rows"] if r["batch"] == 1000)["speedup_vs_one_query_calls"]
    return [Figure("bench_winding batch 1000 speedup_vs_one_query_calls", c, one / per, True)]


def probe_repair_speed():
    from _cases import spot_4_holes

    V, F, _ = spot_4_holes()
    row = next(r for r in _load("bench_repair_speed.json")["rows"] if r["case"] == "gen/spot_4_holes")
    h = _repair_seconds(V, F, row["resolution"], "harnack")
    m = _repair_seconds(V, F, row["resolution"], "mc")
    return [Figure("bench_repair_speed gen/spot_4_holes N=256 harnack/mc seconds", row["time_ratio"],
                   h["total"] / m["total"], False)]


def probe_trace():
    """bench_trace part 2: trace_mesh on the holey bunny at 512² against one batched fast winding number
    over as many points (``ratio_to_reference_unit``, lower is better), as bench_trace times it."""
    import bench_trace as bt
    import igl

    from meshfix.io import read_mesh
    from meshfix.trace import MeshTracer, orbit_camera
    from meshfix.trace.harnack import clip_to_box
    from meshfix.winding.orient import orient

    if not bt.BUNNY.exists():
        return []
    committed = _load("bench_trace.json")["part2_trace_mesh_bunny"]
    m = read_mesh(bt.BUNNY)
    V, F = m.V, orient(m.V, m.F).F
    size = committed["size"][0]
    box = np.stack([V.min(0), V.max(0)])
    origins, directions = orbit_camera(box, size=(size, size), view=(-60, -30), up="y").rays()
    MeshTracer(V, F).trace(*orbit_camera(box, size=(128, 128), view=(-60, -30), up="y").rays())  # kernels loaded
    trace = _timed(lambda: MeshTracer(V, F).trace(origins, directions), 3)
    b0, b1 = clip_to_box(origins, directions, V.min(0), V.max(0))
    Q = origins + np.where(b1 > b0, 0.5 * (b0 + b1), 1.0)[:, None] * directions
    unit = _timed(lambda: igl.fast_winding_number(V, F, Q), 3)
    return [Figure(f"bench_trace bunny {size}x{size} trace_mesh/reference_unit seconds",
                   committed["ratio_to_reference_unit"], trace / unit, False)]


def probe_batch():
    """bench_batch: one local worker with warm children against fresh processes over ../shared's broken
    meshes, with the committed method and resolution (``ratio_to_baseline``, higher is better)."""
    import tempfile

    import bench_batch as bb

    if not bb.BROKEN.is_dir():
        return []
    d = _load("bench_batch.json")
    committed = next(r for r in d["runs"] if r["name"] == "local, 1 worker, warm children")["ratio_to_baseline"]
    with tempfile.TemporaryDirectory() as tmp:
        fresh = bb._run("fresh", [str(bb.BROKEN)], Path(tmp) / "f", jobs=1, isolation="fresh", **d["settings"])
        warm = bb._run("warm", [str(bb.BROKEN)], Path(tmp) / "w", jobs=1, **d["settings"])
    return [Figure("bench_batch local 1 worker warm children / fresh processes files_per_min", committed,
                   warm["files_per_min"] / fresh["files_per_min"], True)]


def probe_fill_crossings():
    """bench_fill_crossings: Harnack tracing of the fill edges against meshfix's crossing stage on the
    holey sphere at N = 128 (``harnack_seconds / meshfix_crossings_stage_seconds``, higher is better;
    each the least of the benchmark's repeated runs, as it times them)."""
    import bench_fill_crossings as bfc

    from meshfix import synthetic

    row = next(r for r in _load("bench_fill_crossings.json")["rows"] if r["case"] == "holey_sphere")
    V, F = synthetic.with_holes(*synthetic.icosphere(4), n_holes=3, radius=0.25)
    fresh = bfc.run("holey_sphere", V, F, row["resolution"])
    mine, trace = fresh["meshfix_crossings_stage_seconds"], fresh["harnack_seconds"]
    return [Figure(f"bench_fill_crossings holey_sphere N={row['resolution']} harnack/meshfix crossing seconds",
                   row["harnack_seconds"] / row["meshfix_crossings_stage_seconds"], trace / mine, True)]


def probe_assembly():
    """bench_assembly: auto (exact union) against harnack on the 8 rotated icospheres at the file's N
    (``auto_over_grid``, lower is better)."""
    import bench_assembly as ba

    d = _load("bench_assembly.json")
    case = next(c for c in d["cases"] if c["case"] == "8 rotated icospheres")
    V, F = ba.rotated_icospheres()
    from meshfix.pipeline import repair

    auto = _timed(lambda: repair(V, F, method="auto", resolution=d["resolution"]), 2)
    grid = _timed(lambda: repair(V, F, method="harnack", resolution=d["resolution"]))
    return [Figure("bench_assembly 8 rotated icospheres auto/harnack seconds", case["auto_over_grid"],
                   auto / grid, False)]


def probe_startup():
    """bench_startup: ``meshfix repair`` of the example torus (warm, a fresh process) against pymeshfix's
    repair of it in a fresh process, in process CPU time (``repair_over_pymeshfix_cpu``, lower is better;
    the median of 3 each)."""
    import os
    import tempfile

    import bench_startup as bs

    committed = _load("bench_startup.json").get("repair_over_pymeshfix_cpu")
    if committed is None:
        return []
    env = dict(os.environ, PYTHONPATH=str(bs.REPO))
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "meshfix", "repair", "-q", str(bs.TORUS), "-o", str(Path(tmp) / "out.ply")]
        bs.run_once(cmd, env)  # kernels compiled if needed
        mine = bs.median_of(cmd, 3, env)["cpu_s"]
        theirs = bs.median_of([sys.executable, "-c", bs.PYMESHFIX, str(bs.TORUS), str(Path(tmp) / "p.ply")], 3,
                              env)["cpu_s"]
    return [Figure("bench_startup repair torus_holes (warm) / pymeshfix cpu seconds", committed, mine / theirs,
                   False)]


PROBES = {"scaling": probe_scaling, "repair": probe_repair, "exact": probe_exact, "exact_meshes": probe_exact_meshes,
          "winding": probe_winding,
          "trace": probe_trace, "fill_crossings": probe_fill_crossings, "assembly": probe_assembly,
          "startup": probe_startup}
FULL = {"repair_speed": probe_repair_speed, "batch": probe_batch}


def slow_down(spec: str):
    """Apply ``MODULE:NAME=SECONDS``: ``MODULE.NAME`` sleeps SECONDS before each call."""
    target, seconds = spec.rsplit("=", 1)
    mod_name, attr = target.split(":")
    mod = importlib.import_module(mod_name)
    fn = getattr(mod, attr)

    @functools.wraps(fn)
    def slowed(*a, **k):
        time.sleep(float(seconds))
        return fn(*a, **k)

    setattr(mod, attr, slowed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated probes: " + ",".join([*PROBES, *FULL]))
    ap.add_argument("--full", action="store_true", help="also the slow probes (" + ", ".join(FULL) + ")")
    ap.add_argument("--tolerance", type=float, default=TOLERANCE)
    ap.add_argument("--slow", action="append", default=[], metavar="MODULE:NAME=SECONDS",
                    help="slow a function down (to show the guard failing)")
    args = ap.parse_args(argv)
    probes = {**PROBES, **FULL} if args.full else dict(PROBES)
    if args.only:
        names = args.only.split(",")
        unknown = [n for n in names if n not in PROBES and n not in FULL]
        if unknown:
            print(f"check_regressions: error: unknown probe {', '.join(unknown)}", file=sys.stderr)
            return 2
        probes = {n: {**PROBES, **FULL}[n] for n in names}
    from meshfix import synthetic
    from meshfix.pipeline import repair

    repair(*synthetic.with_holes(*synthetic.icosphere(2)), resolution=16)  # numba caches loaded
    for spec in args.slow:
        slow_down(spec)
    t0 = time.perf_counter()
    figures = []
    for name, probe in probes.items():
        t = time.perf_counter()
        got = probe()
        figures += got
        for f in got:
            print(f"{f.name}: {f.fresh:.4g} (committed {f.committed:.4g}, x{f.worse_by:.2f} worse)", flush=True)
        print(f"  [{name}: {time.perf_counter() - t:.1f} s]", flush=True)
    lines = regressions(figures, args.tolerance)
    for line in lines:
        print(line)
    print(f"{len(figures)} figures, {len(lines)} regressions, {time.perf_counter() - t0:.0f} s")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
