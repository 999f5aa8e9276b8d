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
