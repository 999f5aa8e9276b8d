"""Pieces every subcommand shares: progress bars on stderr and the summary console."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from meshfix.errors import MeshError

ProgressFn = Callable[[str, float, float], None]
"""The library's progress callback: ``progress(stage, done, total)``."""

stderr = Console(stderr=True, highlight=False)
stdout = Console(highlight=False)


@contextlib.contextmanager
def progress_bar(quiet: bool = False) -> Iterator[ProgressFn | None]:
    """A rich progress bar on stderr, one task per stage, fed by the library's callback.

    Yields ``None`` when ``quiet`` so that the library skips reporting. Otherwise it
    also says so when numba starts compiling meshfix's kernels, since that first run
    sits for half a minute in one stage.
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
    from numba.core import event

    with Progress(*columns, console=stderr, transient=False) as bar, \
            event.install_listener("numba:compile", _compile_note()):
        tasks: dict[str, int] = {}

        def report(stage: str, done: float, total: float) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=max(total, 1))
            bar.update(tasks[stage], completed=done, total=max(total, 1))

        yield report


COMPILE_NOTE = "meshfix: compiling kernels (first run after install only: 10 to 40 s)"


def _compile_note():
    """A numba event listener that prints :data:`COMPILE_NOTE` once, when numba starts compiling
    a kernel that is not in its on-disk cache ("numba:compile" fires for real compiles only,
    not for cache loads), so that a slow first run says why."""
    from numba.core import event

    class CompileNote(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said:
                self.said = True
                stderr.print(COMPILE_NOTE, markup=False)

        def on_end(self, ev):
            pass

    return CompileNote()


def plural(n: int, word: str, words: str | None = None) -> str:
    """``1 hole``, ``3 holes``: a count with its noun in the right number."""
    return f"{n} {word if n == 1 else (words or word + 's')}"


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
    from meshfix.extract.grid import MAX_RESOLUTION
    from meshfix.pipeline import DEFAULT_METHOD, DEFAULT_RESOLUTION, METHODS

    parser.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION, metavar="N",
                        help=f"grid cells along the longest side, for the grid methods and auto's "
                             f"fallback: 4 to {MAX_RESOLUTION}, default {DEFAULT_RESOLUTION}; refused up "
                             "front when the grid's memory estimate is over 8 GiB")
    parser.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                        help="exact: keep the input's own triangles where they bound the solid, "
                             "exactly arranged, and fill the holes; auto: exact where it certifies, "
                             "else harnack; harnack: sparse certified grid extraction with exact "
                             "crossings; mc: dense libigl marching cubes, the baseline "
                             f"(default {DEFAULT_METHOD})")
    parser.add_argument("--target-faces", type=int, metavar="K",
                        help="decimate to about K faces (topology kept) and certify again")


def add_selection_options(parser) -> None:
    """The selective-repair options (issue 22) that `repair` and `batch` share."""
    g = parser.add_argument_group(
        "holes and components",
        "Holes over any limit, or not named by --fill-holes, stay open (exact method only: harnack and mc "
        "fill every hole, and auto then means exact); the output is then certified as an oriented "
        "manifold whose boundary is exactly those holes. Percentages are of the bounding-box diagonal "
        "(diameters) or of the surface area (areas).")
    g.add_argument("--max-hole-edges", type=int, metavar="N", help="leave open the holes with more than N edges")
    g.add_argument("--max-hole-diameter", metavar="D", help="leave open the holes wider than D (a length or a %%)")
    g.add_argument("--max-hole-area", metavar="A",
                   help="leave open the holes whose fill would have more area than A (an area or a %%)")
    g.add_argument("--fill-holes", metavar="ID,...", help="fill only these holes (ids from meshfix info --holes)")
    g.add_argument("--keep", nargs="+", default=["all"], metavar="RULE",
                   help="components to repair: all (default), largest, min-faces N or min-diameter D "
                        "(a length or a %%); the dropped ones are listed in the report")


def selection_options(args) -> dict:
    """The keyword arguments of :func:`meshfix.repair` that :func:`add_selection_options` parsed."""
    return {"max_hole_edges": args.max_hole_edges, "max_hole_diameter": args.max_hole_diameter,
            "max_hole_area": args.max_hole_area, "fill_holes": args.fill_holes,
            "keep": args.keep[0] if len(args.keep) == 1 else tuple(args.keep)}
def add_fill_option(parser) -> None:
    """--fill, the exact method's hole fills (for every command that repairs)."""
    from meshfix.extract.exact.pipeline import DEFAULT_FILL, FILLS

    parser.add_argument("--fill", choices=FILLS, default=DEFAULT_FILL,
                        help="hole fills of the exact method: sheet puts them on the w = 1/2 fill surface; "
                             "fair starts from it and fairs them (Liepa 2003), tangent to the mesh around "
                             f"(default {DEFAULT_FILL})")


def read_input(path, args):
    """Read a mesh with the options of :func:`add_read_options`."""
    from meshfix.io import read_mesh

    return read_mesh(path, weld=not getattr(args, "no_weld", False), max_faces=args.max_faces)


def check_writable(path, *, what: str = "output") -> Path:
    """Fail before any work when a file cannot be written at ``path``.

    The folder must exist and accept a new file (probed with a temporary file that is
    removed at once: permissions alone do not tell, e.g. in /proc or on a read-only
    mount), and ``path`` must not be a folder.
    """
    p = Path(path)
    if p.is_dir():
        raise MeshError(f"{p}: the {what} is a folder; name a file")
    folder = p.parent
    if not folder.is_dir():
        raise MeshError(f"{folder}: {what} folder does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise MeshError(f"{p}: cannot write the {what} there: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(tmp)
    return p


def check_distinct(inputs: Iterable, outputs: Iterable) -> None:
    """Fail when an output path is one of the inputs or repeats another output."""
    ins = {_identity(p): p for p in inputs if p is not None}
    seen: dict = {}
    for out in outputs:
        if out is None:
            continue
        key = _identity(out)
        if key in ins:
            raise MeshError(f"{out}: refusing to overwrite the input file {ins[key]}")
        if key in seen:
            raise MeshError(f"{out}: named as two outputs ({seen[key]} and {out})")
        seen[key] = out


def _identity(path) -> str:
    return os.path.realpath(os.fspath(path))

