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
- ``winding``: bench_winding.json, libigl's fast winding number in batches of 1000 against one-query
  calls on the 82k-face sphere (higher is better).

With ``--full`` also ``repair_speed``: bench_repair_speed.json, spot at N = 256 (harnack against
dense marching cubes; the dense pass alone takes 20–120 s on the loaded machine). bench_trace,
bench_batch and bench_fill_crossings have no probe yet.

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


PROBES = {"scaling": probe_scaling, "repair": probe_repair, "exact": probe_exact, "winding": probe_winding}
FULL = {"repair_speed": probe_repair_speed}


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
