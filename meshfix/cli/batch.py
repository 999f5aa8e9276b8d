"""``meshfix batch``: repair many files on a local process pool or an existing Dask cluster."""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading

from meshfix.batch import (
    DEFAULT_MAX_MEMORY,
    DEFAULT_TIMEOUT,
    ISOLATION_MODES,
    REPORT_NAME,
    run_batch,
)
from meshfix.batch.jobs import STARTUP_TIMEOUT
from meshfix.cli._common import (
    add_fill_option,
    add_quiet,
    add_read_options,
    add_repair_options,
    add_selection_options,
    add_sheet_options,
    progress_bar,
    selection_options,
    stdout,
    thickness_option,
)
from meshfix.cli.commands import SUMMARY
from meshfix.errors import MeshError
from meshfix.io import WRITE_FORMATS

EXIT_FAILED = 1
EXIT_INTERRUPTED = 130
FAILURES_SHOWN = 20
"""Failed files listed under the summary; the report has them all."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "batch",
        help=SUMMARY["batch"],
        description=(
            "Repair every input into the folder OUTDIR (-o). Each file runs isolated in a child process, so "
            "a file that cannot be read, crashes, runs past --timeout or exhausts --max-memory "
            "is recorded as failed and the batch goes on (a broken symbolic link too). The report "
            f"(default OUTDIR/{REPORT_NAME}) holds one JSON line per input, its latest outcome: "
            "each file's line is appended as soon as it ends. --resume skips files finished with the "
            "same content and settings (they keep their line) and replaces the lines of the files it "
            "runs again; the report is compacted to one line per input at the start and end of every "
            "resumed run. Repair options are checked before any file runs. Exit code 1 if any file failed."
        ),
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="mesh files, directories (searched recursively) or quoted glob patterns")
    p.add_argument("-o", "--output", "--outdir", dest="outdir", required=True, metavar="OUTDIR",
                   help="output folder (created); outputs keep the folder structure of directory inputs "
                        "(--outdir is the same option)")
    p.add_argument("-j", "--jobs", type=int, default=1, metavar="N",
                   help="files repaired at once on the local pool (default: 1)")
    p.add_argument("--resume", action="store_true",
                   help="skip files whose latest line in the report shows them finished with the same input "
                        "and settings; the report keeps one line per input")
    p.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, metavar="S",
                   help=f"seconds the repair of one file may take before it is killed (default: "
                        f"{DEFAULT_TIMEOUT:g}; 0: none). A child's start-up (interpreter, imports, loading or "
                        f"compiling the numba kernels) is not counted; it has its own bound of {STARTUP_TIMEOUT:g} s")
    p.add_argument("--max-memory-gib", "--max-memory", dest="max_memory", type=float,
                   default=DEFAULT_MAX_MEMORY / 2**30, metavar="GIB",
                   help=f"address-space limit per child process in GiB (default: {DEFAULT_MAX_MEMORY / 2**30:g}; "
                        "0: none; --max-memory is the same option). A child needs about 0.6-0.8 GiB just "
                        "to start: a limit under 2 GiB is checked against that before any file runs")
    p.add_argument("--isolation", choices=ISOLATION_MODES, default="warm",
                   help="warm (default): long-lived child processes repair the files one after another "
                        "and are replaced after any crash, timeout or memory failure, so no file pays "
                        "the start-up; fresh: a new process for every file (slower by 1-2 s per file)")
    p.add_argument("--format", choices=WRITE_FORMATS, default="ply", help="output format (default: ply)")
    p.add_argument("--report", metavar="PATH", help=f"JSON-lines report (default: OUTDIR/{REPORT_NAME})")
    p.add_argument("--force", action="store_true",
                   help="also write outputs that fail their certificate (without it such a file fails "
                        "as 'certificate' and nothing is written for it)")
    p.add_argument("--no-attributes", action="store_true",
                   help="write the geometry alone; by default UVs, normals, colours, materials and PLY properties "
                        "are carried to an obj, ply or glb output as by 'meshfix repair', and each file's line "
                        "in the report has \"attributes\": what was kept and what was dropped and why")
    p.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="submit to a running dask.distributed scheduler, e.g. tcp://127.0.0.1:8786 "
                        "(inputs and OUTDIR must be on a file system the workers share)")
    g = p.add_argument_group("repair options")
    add_repair_options(g)
    add_fill_option(g)
    add_read_options(g)
    add_selection_options(p)
    add_sheet_options(p)
    add_quiet(p)
    p.set_defaults(run=run)


def run(args) -> int:
    if args.report == "-":
        raise MeshError("--report -: the batch report is a file that each finished file's line is appended "
                        "to (and --resume reads); name a path")
    timeout, max_memory = _limits(args)
    with progress_bar(args.quiet, plain=True) as progress, _terminate_as_interrupt():
        try:
            result = run_batch(
                args.inputs,
                args.outdir,
                jobs=args.jobs,
                resume=args.resume,
                format=args.format,
                report=args.report,
                scheduler=args.dask_scheduler,
                timeout=timeout,
                max_memory=max_memory,
                resolution=args.resolution,
                method=args.method,
                target_faces=args.target_faces,
                fill=args.fill,
                max_faces=args.max_faces,
                weld=not args.no_weld,
                isolation=args.isolation,
                force=args.force,
                attributes=not args.no_attributes,
                progress=progress,
                sheets=args.sheets,
                thickness=thickness_option(args.thickness),
                **selection_options(args),
            )
        except KeyboardInterrupt:
            print("meshfix: interrupted; finished files are in the report, rerun with --resume "
                  "to continue", file=sys.stderr)
            return EXIT_INTERRUPTED
    _print_summary(result)
    return EXIT_FAILED if result.failed else 0


def _limits(args) -> tuple[float | None, int | None]:
    """--timeout in seconds and --max-memory in bytes (None: no limit), checked in the user's units."""
    if not math.isfinite(args.timeout) or args.timeout < 0:
        raise MeshError(f"--timeout must be a positive number of seconds (0: no limit), got {args.timeout:g}")
    if not math.isfinite(args.max_memory) or args.max_memory < 0:
        raise MeshError(f"--max-memory-gib must be a positive number of GiB (0: no limit), got {args.max_memory:g}")
    max_memory = int(args.max_memory * 2**30)
    if args.max_memory > 0 and max_memory < 2**20:
        raise MeshError(f"--max-memory-gib {args.max_memory:g} is below 1 MiB; give it in GiB, e.g. "
                        "--max-memory-gib 2")
    return (args.timeout or None), (max_memory or None)


def _print_summary(result) -> None:
    from rich.table import Table

    t = result.totals()
    table = Table(title="meshfix batch", show_header=False, title_justify="left")
    table.add_column("", style="bold")
    table.add_column("", justify="right")
    table.add_row("ok", str(t["ok"]))
    table.add_row("failed", f"[red]{t['failed']}[/red]" if t["failed"] else "0")
    table.add_row("skipped", f"{t['skipped']} (finished earlier)" if t["skipped"] else "0")
    table.add_row("files", str(t["files"]))
    table.add_row("certified", f"{t['certified']} of {t['ok'] + t['skipped']} outputs")
    table.add_row("faces in", f"{t['input_faces']:,}")
    table.add_row("faces out", f"{t['output_faces']:,}")
    if t["attributes_carried"] or t["attributes_dropped"]:
        table.add_row("attributes", f"carried in {t['attributes_carried']} outputs, some dropped in "
                                    f"{t['attributes_dropped']} (see \"attributes\" in the report)")
    table.add_row("time", f"{t['elapsed']:.1f} s wall, {t['file_seconds']:.1f} s summed over files")
    if t["workers_compiled"]:
        table.add_row("kernels", f"compiled by {t['workers_compiled']} worker start-up(s), "
                                 f"{t['compile_seconds']:.1f} s, not counted in file times "
                                 "(first run after install; 'meshfix warmup' does it ahead)")
    ran = t["ok"] + t["failed"]
    if ran and t["elapsed"] > 0:
        table.add_row("rate", f"{60 * ran / t['elapsed']:.1f} files/min")
    table.add_row("report", str(result.report))
    stdout.print(table)
    failures = result.failures
    if failures:
        ft = Table(title=f"{len(failures)} failed", title_justify="left")
        ft.add_column("input", overflow="fold")
        ft.add_column("kind")
        ft.add_column("error", overflow="fold")
        for rec in failures[:FAILURES_SHOWN]:
            ft.add_row(rec["input"], rec.get("error_kind") or "", " ".join(str(rec.get("error")).split()))
        stdout.print(ft)
        if len(failures) > FAILURES_SHOWN:
            stdout.print(f"... and {len(failures) - FAILURES_SHOWN} more in {result.report}")


@contextlib.contextmanager
def _terminate_as_interrupt():
    """Treat SIGTERM (``kill``) like Ctrl-C, so children are stopped and the report closed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
