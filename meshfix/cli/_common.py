"""Pieces every subcommand shares: progress bars on stderr and the summary console."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

ProgressFn = Callable[[str, float, float], None]
"""The library's progress callback: ``progress(stage, done, total)``."""

stderr = Console(stderr=True, highlight=False)
stdout = Console(highlight=False)


@contextlib.contextmanager
def progress_bar(quiet: bool = False) -> Iterator[ProgressFn | None]:
    """A rich progress bar on stderr, one task per stage, fed by the library's callback.

    Yields ``None`` when ``quiet`` so that the library skips reporting.
    """
    if quiet:
        yield None
        return
    columns = (
        TextColumn("[bold]{task.description:<14}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=stderr, transient=False) as bar:
        tasks: dict[str, int] = {}

        def report(stage: str, done: float, total: float) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=max(total, 1))
            bar.update(tasks[stage], completed=done, total=max(total, 1))

        yield report


def add_quiet(parser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")


def add_read_options(parser, *, weld: bool = True) -> None:
    """The options every command that reads a mesh shares: --max-faces (and --no-weld)."""
    from meshfix.io import DEFAULT_MAX_FACES

    parser.add_argument("--max-faces", type=int, default=DEFAULT_MAX_FACES, metavar="N",
                        help=f"refuse inputs with more than N triangles (default {DEFAULT_MAX_FACES})")
    if weld:
        parser.add_argument("--no-weld", action="store_true",
                            help="keep vertices with bit-identical coordinates apart when reading")


def add_repair_options(parser) -> None:
    """The repair options that `repair` and `batch` share."""
    from meshfix.repair import DEFAULT_RESOLUTION, METHODS

    parser.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION, metavar="N",
                        help=f"grid cells along the longest side (default {DEFAULT_RESOLUTION})")
    parser.add_argument("--method", choices=METHODS, default=METHODS[0],
                        help="harnack: sparse certified extraction with exact crossings (default); "
                             "mc: dense libigl marching cubes, the baseline")
    parser.add_argument("--target-faces", type=int, metavar="K",
                        help="decimate to about K faces (topology kept) and certify again")


def read_input(path, args):
    """Read a mesh with the options of :func:`add_read_options`."""
    from meshfix.io import read_mesh

    return read_mesh(path, weld=not getattr(args, "no_weld", False), max_faces=args.max_faces)
