"""``meshfix warmup``: compile every numba kernel ahead of time, for images, workers and CI."""

from __future__ import annotations

from meshfix.cli._common import add_quiet, progress_bar, stdout


def add_parser(subparsers) -> None:
    from meshfix.kernels import GROUPS

    p = subparsers.add_parser(
        "warmup",
        help="compile the numba kernels ahead of time (first run after install)",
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
    add_quiet(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from meshfix.errors import MeshError
    from meshfix.kernels import GROUP_NAMES, warmup

    bad = [g for g in args.groups if g not in GROUP_NAMES]
    if bad:
        raise MeshError(f"unknown kernel group {', '.join(bad)} (groups: {', '.join(GROUP_NAMES)})")
    with progress_bar(args.quiet) as progress:
        result = warmup(args.groups or None, progress=progress)
    for name, r in result.items():
        how = f"compiled {r['compiled']} kernels" if r["compiled"] else "loaded from the cache"
        stdout.print(f"{name}: {how}, {r['seconds']:.1f} s", markup=False, soft_wrap=True)
    return 0
