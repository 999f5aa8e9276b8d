"""``meshfix compare IN``: the exact method and the grid methods at several resolutions, as a table and a plot."""

from __future__ import annotations

import json
import time
from pathlib import Path

from meshfix.cli._common import (
    add_fill_option,
    add_quiet,
    add_read_options,
    check_distinct,
    check_writable,
    progress_bar,
    read_input,
    stdout,
)
from meshfix.cli.commands import SUMMARY
from meshfix.errors import MeshError
from meshfix.defaults import DEFAULT_RESOLUTION
from meshfix.io import atomic_write_bytes

DEFAULT_RESOLUTIONS = "64,128,256"

COMPARE_METHODS = ("exact", "harnack", "mc")
"""What ``--methods`` may list; exact has no grid, so it runs once, not per resolution."""

DEFAULT_METHODS = "exact,harnack,mc"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help=SUMMARY["compare"],
        description=(
            "Repair IN with each method (exact: the input's own triangles plus hole fills, run "
            "once; harnack: sparse grid extraction with exact crossings; mc: dense libigl "
            "marching cubes; both at each resolution). Reports time, faces and the certificate, and "
            "Chamfer / Hausdorff distances (fractions of the reference's bbox diagonal) to "
            "--reference, or to the input surface when no reference is given. Writes "
            "compare.md, compare.json and compare.png (error and time against resolution, and "
            "faces against error) into DIR."
        ),
    )
    p.add_argument("input", metavar="IN", help="the broken mesh")
    p.add_argument("--reference", metavar="CLEAN", help="ground-truth mesh for the distances")
    p.add_argument("--resolutions", default=DEFAULT_RESOLUTIONS, metavar="N,N,...",
                   help=f"comma-separated grid resolutions (default {DEFAULT_RESOLUTIONS})")
    p.add_argument("--methods", default=DEFAULT_METHODS, metavar="M,M",
                   help=f"which of {','.join(COMPARE_METHODS)} to run (default {DEFAULT_METHODS})")
    p.add_argument("-o", "--output", metavar="DIR", help="output folder (default ./compare-<IN stem>)")
    p.add_argument("--samples", type=int, default=100_000, metavar="K",
                   help="points sampled per surface for the distances (default 100000)")
    p.add_argument("--target-faces", type=int, metavar="K",
                   help="decimate every method's result to about K faces (topology kept) and certify again")
    add_fill_option(p)
    add_read_options(p, weld=False)
    add_quiet(p)
    p.set_defaults(run=run)


def _resolutions(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise MeshError(f"--resolutions must be integers separated by commas, got {text!r}") from None
    if not out or min(out) < 4:
        raise MeshError(f"--resolutions must be integers >= 4, got {text!r}")
    return sorted(set(out))


def run(args) -> int:
    from rich.table import Table

    from meshfix.extract.metrics import surface_distance
    from meshfix.pipeline import check_options, repair

    resolutions = _resolutions(args.resolutions)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if not methods or any(m not in COMPARE_METHODS for m in methods):
        raise MeshError(f"--methods must be a comma-separated subset of {','.join(COMPARE_METHODS)}, "
                        f"got {args.methods!r}")
    if args.samples < 100:
        raise MeshError(f"--samples must be >= 100, got {args.samples}")
    check_options(resolution=resolutions[0], method=methods[0], target_faces=args.target_faces,
                  fill=args.fill)
    mesh = read_input(args.input, args)
    ref = read_input(args.reference, args) if args.reference else mesh
    out = Path(args.output) if args.output else Path(f"compare-{Path(args.input).stem}")
    if out.exists() and not out.is_dir():
        raise MeshError(f"{out}: exists and is not a folder")
    check_distinct([args.input, args.reference], [out / "compare.md", out / "compare.json", out / "compare.png"])
    if out.is_dir():
        check_writable(out / "compare.md")
    else:  # made when the results are in, so a failed run leaves no empty folder
        check_writable(out, what="output folder")
    rows = []
    with progress_bar(args.quiet) as progress:
        runs = [(None, "exact")] if "exact" in methods else []
        runs += [(n, m) for n in resolutions for m in methods if m != "exact"]
        for n, method in runs:
            t = time.perf_counter()
            try:
                r = repair(mesh, resolution=n or DEFAULT_RESOLUTION, method=method,
                           target_faces=args.target_faces, fill=args.fill, progress=progress)
            except MeshError as exc:  # e.g. dense marching cubes refusing a huge grid
                rows.append({"resolution": n, "method": method, "error": str(exc)})
                continue
            seconds = time.perf_counter() - t
            if len(r.F) == 0:  # e.g. a double-sided sheet: w = 0 everywhere
                rows.append({"resolution": n, "method": method,
                             "error": "the repair is empty: no point has w > 1/2"})
                continue
            d = surface_distance(r.V, r.F, ref.V, ref.F, samples=args.samples)
            rows.append({
                "resolution": n, "method": method, "seconds": seconds,
                "extract_seconds": r.report["timings"].get("extract", seconds), "faces": len(r.F),
                "certified": r.certified, "failed": r.report["certificate"]["failed"],
                "chamfer": d.chamfer, "hausdorff": d.hausdorff,
            })
    if all("error" in row for row in rows):
        raise MeshError(f"{args.input}: no method produced a mesh to compare ({rows[0]['error']})")
    against = "reference" if args.reference else "input"
    result = {"input": str(args.input), "reference": args.reference, "distances_against": against,
              "rows": rows}
    md = markdown(result)
    out.mkdir(exist_ok=True)
    atomic_write_bytes(out / "compare.md", md.encode())
    atomic_write_bytes(out / "compare.json", (json.dumps(result, indent=2) + "\n").encode())
    plot(result, out / "compare.png")
    table = Table(title=f"{Path(args.input).name}: distances to the {against}", title_justify="left")
    for col in ("N", "method", "time s", "extract s", "faces", "certified", "Chamfer", "Hausdorff"):
        table.add_column(col, justify="left" if col == "method" else "right")
    for row in rows:
        if "error" in row:
            table.add_row(_n(row), row["method"], "-", "-", "-", "-", "-", row["error"][:40])
            continue
        table.add_row(_n(row), row["method"], f"{row['seconds']:.2f}",
                      f"{row['extract_seconds']:.2f}", str(row["faces"]),
                      "yes" if row["certified"] else "NO: " + ",".join(row["failed"]),
                      f"{row['chamfer']:.2e}", f"{row['hausdorff']:.2e}")
    stdout.print(table)
    stdout.print(f"wrote {out / 'compare.md'}, {out / 'compare.json'}, {out / 'compare.png'}",
                 markup=False, soft_wrap=True)
    return 0


def _n(row: dict) -> str:
    """The resolution column: the exact method has none."""
    return "-" if row["resolution"] is None else str(row["resolution"])


def markdown(result: dict) -> str:
    """The comparison as a markdown table."""
    lines = [f"# meshfix compare: {Path(result['input']).name}", "",
             f"Distances are to the {result['distances_against']}, as fractions of its bounding-box diagonal.",
             "", "| N | method | time (s) | extract (s) | faces | certified | Chamfer | Hausdorff |",
             "|---:|---|---:|---:|---:|---|---:|---:|"]
    for r in result["rows"]:
        if "error" in r:
            lines.append(f"| {_n(r)} | {r['method']} | - | - | - | - | - | {r['error']} |")
            continue
        cert = "yes" if r["certified"] else "no: " + ", ".join(r["failed"])
        lines.append(f"| {_n(r)} | {r['method']} | {r['seconds']:.2f} | {r['extract_seconds']:.2f} "
                     f"| {r['faces']} | {cert} | {r['chamfer']:.2e} | {r['hausdorff']:.2e} |")
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> None:
    """Write :func:`figure` as a PNG, atomically."""
    import io

    import matplotlib.pyplot as plt

    fig = figure(result)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _log_ticks(axis, values, *, base=10) -> None:
    """Major ticks that label a log axis without crowding; minor ticks unlabelled.

    ``base=2`` (the resolutions) puts one tick at each measured value, labelled plainly. A
    base-10 axis labels decades (every k-th one, at most 6), or 1-2-5 steps, or 1-9 steps: the
    first of these that puts at least two ticks within the data's range.
    """
    import numpy as np
    from matplotlib.ticker import FixedLocator, LogFormatterSciNotation, NullFormatter, NullLocator, ScalarFormatter

    v = np.asarray([x for x in values if x > 0], dtype=np.float64)
    if not len(v):
        return
    if base == 2:
        axis.set_major_locator(FixedLocator(sorted(set(v.tolist()))))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_locator(NullLocator())
        return
    lo, hi = v.min(), v.max()
    decades = np.arange(np.floor(np.log10(lo)), np.ceil(np.log10(hi)) + 1)
    ticks = 10.0 ** decades
    for subs in ((1.0,), (1.0, 2.0, 5.0), tuple(range(1, 10))):
        ticks = np.array([s * 10.0 ** d for d in decades for s in subs])
        ticks = ticks[(ticks >= lo / 1.05) & (ticks <= hi * 1.05)]
        if len(ticks) >= 2:
            break
    if len(subs) == 1:
        ticks = ticks[:: int(np.ceil(len(ticks) / 6))]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False))
    axis.set_minor_formatter(NullFormatter())


def figure(result: dict):
    """Error and time against resolution (exact as a level line), and faces against error (matplotlib, Agg).

    Each panel's legend sits below it, outside the data region; its log axes label at most a
    few ticks (see :func:`_log_ticks`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_t, ax_f) = plt.subplots(1, 3, figsize=(15, 5.2), constrained_layout=True)
    floor = 1e-16  # an exact copy measures 0, which a log axis cannot show
    labels = {"harnack": "meshfix harnack (sparse grid, exact crossings)", "mc": "libigl marching cubes (dense)",
              "exact": "meshfix exact (input triangles + fills)"}
    ok = [r for r in result["rows"] if "error" not in r]
    exact = [r for r in ok if r["method"] == "exact"]
    for r in exact:
        ax_e.axhline(max(r["chamfer"], floor), color="C2", label=f"{labels['exact']}: Chamfer")
        ax_e.axhline(max(r["hausdorff"], floor), color="C2", alpha=0.35, label=f"{labels['exact']}: Hausdorff")
        ax_t.axhline(r["seconds"], color="C2", label=labels["exact"])
    for method, style, color in (("exact", "D", "C2"), ("harnack", "o-", "C0"), ("mc", "s--", "C1")):
        rows = [r for r in ok if r["method"] == method]
        if rows:
            ax_f.plot([r["faces"] for r in rows], [max(r["chamfer"], floor) for r in rows], style, color=color,
                      label=labels[method])
            for r in rows:
                if r["resolution"] is not None:
                    ax_f.annotate(f"N={r['resolution']}", (r["faces"], max(r["chamfer"], floor)), fontsize=6,
                                  xytext=(3, 3), textcoords="offset points")
    for method, style, color in (("harnack", "o-", "C0"), ("mc", "s--", "C1")):
        rows = [r for r in ok if r["method"] == method]
        if not rows:
            continue
        n = [r["resolution"] for r in rows]
        label = labels[method]
        ax_e.plot(n, [r["chamfer"] for r in rows], style, color=color, label=f"{label}: Chamfer")
        ax_e.plot(n, [r["hausdorff"] for r in rows], style, color=color, alpha=0.35, label=f"{label}: Hausdorff")
        ax_t.plot(n, [r["seconds"] for r in rows], style, color=color, label=label)
    resolutions = [r["resolution"] for r in ok if r["resolution"] is not None]
    errors = [max(r[k], floor) for r in ok for k in ("chamfer", "hausdorff")]
    for ax, ys in ((ax_e, errors), (ax_t, [r["seconds"] for r in ok])):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        if resolutions:
            _log_ticks(ax.xaxis, resolutions, base=2)
        _log_ticks(ax.yaxis, ys)
        ax.set_xlabel("resolution N (cells along the longest side)")
    ax_e.set_ylabel(f"distance to the {result['distances_against']} / bbox diagonal")
    ax_t.set_ylabel("repair time (s)")
    ax_f.set_xscale("log")
    ax_f.set_yscale("log")
    _log_ticks(ax_f.xaxis, [r["faces"] for r in ok])
    _log_ticks(ax_f.yaxis, [max(r["chamfer"], floor) for r in ok])
    ax_f.set_xlabel("faces out")
    ax_f.set_ylabel(f"Chamfer to the {result['distances_against']} / bbox diagonal")
    for ax in (ax_e, ax_t, ax_f):
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    fig.suptitle(Path(result["input"]).name)
    return fig
