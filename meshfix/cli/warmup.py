"""``meshfix warmup``: compile every numba kernel ahead of time, for images, workers and CI."""

from __future__ import annotations

import os

from meshfix.cli._common import add_quiet, progress_bar, stdout
from meshfix.cli.commands import SUMMARY


def add_parser(subparsers) -> None:
    from meshfix.kernels import GROUPS

    p = subparsers.add_parser(
        "warmup",
        help=SUMMARY["warmup"],
        description=(
            "Compile, or load from numba's on-disk cache, the kernels of each group: "
            + "; ".join(f"{g.name}: {g.what} (about {g.estimate:.0f} s to compile)" for g in GROUPS)
            + ". They compile once per installation and environment, at their first use, and are "
            "cached beside the package; run this once in a container image, a batch worker or a CI "
            "job so that no timed run pays the compile. Later runs only load them."
        ),
    )
    p.add_argument("groups", nargs="*", metavar="GROUP",
                   help=f"groups to compile (default: all of {', '.join(g.name for g in GROUPS)})")
    p.add_argument("--processes", type=int, metavar="N",
                   help="compile the groups side by side in N processes (default: one per usable "
                        "core, at most one per group); 1 compiles them one after another")
    add_quiet(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from meshfix.errors import MeshError
    from meshfix.kernels import GROUP_NAMES, warmup

    bad = [g for g in args.groups if g not in GROUP_NAMES]
    if bad:
        raise MeshError(f"unknown kernel group {', '.join(bad)} (groups: {', '.join(GROUP_NAMES)})")
    processes = usable_cores() if args.processes is None else args.processes
    if processes < 1:
        raise MeshError(f"--processes must be at least 1, got {processes}")
    with progress_bar(args.quiet) as progress:
        result = warmup(args.groups or None, progress=progress, processes=processes)
    for name, r in result.items():
        how = f"compiled {r['compiled']} kernels" if r["compiled"] else "loaded from the cache"
        stdout.print(f"{name}: {how}, {r['seconds']:.1f} s", markup=False, soft_wrap=True)
    return 0


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1
