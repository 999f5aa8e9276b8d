"""Pieces every subcommand shares: progress bars on stderr and the summary console."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from meshfix.errors import MeshError

ProgressFn = Callable[[str, float, float], None]
"""The library's progress callback: ``progress(stage, done, total)``."""



class _LazyConsole:
    """A rich Console made at its first use, so that ``--help`` and argument errors never import rich."""

    def __init__(self, **options):
        self._options = options
        self._console = None

    def __getattr__(self, name):
        if self._console is None:
            from rich.console import Console

            self._console = Console(**self._options)
        return getattr(self._console, name)

    def print(self, *objects, markup=None, soft_wrap=None, **kwargs):
        """rich's ``Console.print``; plain text (``markup=False, soft_wrap=True``, strings only)
        goes straight to the stream while no rich console exists, which spares a run that prints
        one summary line the import of rich (about 30 ms)."""
        if (self._console is None and markup is False and soft_wrap and not kwargs
                and all(isinstance(o, str) for o in objects)):
            stream = sys.stderr if self._options.get("stderr") else sys.stdout
            stream.write(" ".join(objects) + "\n")
            stream.flush()
            return
        self.__getattr__("print")(*objects, markup=markup, soft_wrap=soft_wrap, **kwargs)

    def get(self):
        """The rich Console itself (made now if it was not yet)."""
        self.file  # noqa: B018 - any attribute makes it
        return self._console


stderr = _LazyConsole(stderr=True, highlight=False)
stdout = _LazyConsole(highlight=False)


@contextlib.contextmanager
def progress_bar(quiet: bool = False, *, plain: bool = False) -> Iterator[ProgressFn | None]:
    """A rich progress bar on stderr, one task per stage, fed by the library's callback.

    Yields ``None`` when ``quiet`` so that the library skips reporting. With
    ``plain`` and stderr not a terminal (a log file, a CI job), it prints plain
    lines instead (:func:`plain_progress`), since a rich bar shows nothing there
    until it ends. Quiet or not, the first compile of each kernel group says so
    once on stderr, with its estimate (:func:`compile_note`), since a first run
    can sit for half a minute in one stage.
    """
    with compile_notes():
        if quiet:
            yield None
            return
        if plain and not _isatty(sys.stderr):
            yield plain_progress(sys.stderr)
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        columns = (
            TextColumn("[bold]{task.description:<14}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        with Progress(*columns, console=stderr.get(), transient=False) as bar:
            tasks: dict[str, int] = {}

            def report(stage: str, done: float, total: float) -> None:
                if stage not in tasks:
                    tasks[stage] = bar.add_task(stage, total=max(total, 1))
                bar.update(tasks[stage], completed=done, total=max(total, 1))

            yield report


PLAIN_EVERY = 10.0
"""Seconds between two plain progress lines of one stage (its first and last are always printed)."""


def plain_progress(stream, every: float = PLAIN_EVERY, clock=time.monotonic) -> ProgressFn:
    """A progress callback that writes ``meshfix: STAGE DONE/TOTAL (S s)`` lines to ``stream``.

    One line when a stage starts, then at most one per ``every`` seconds, and
    one when it is done, so a log shows that a long batch is moving without a
    line per file.
    """
    t0 = clock()
    last: dict[str, float] = {}
    finished: set[str] = set()

    def report(stage: str, done: float, total: float) -> None:
        now = clock()
        complete = done >= total
        if stage in finished or (stage in last and not complete and now - last[stage] < every):
            return
        last[stage] = now
        if complete:
            finished.add(stage)
        stream.write(f"meshfix: {stage} {done:g}/{total:g} ({now - t0:.0f} s)\n")
        stream.flush()

    return report


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


@contextlib.contextmanager
def compile_notes():
    """While open, :func:`compile_note`'s listener says when a kernel group compiles; it is installed
    when numba is loaded (:func:`meshfix.jit.call_when_loaded`), so a run that needs no kernel does
    not import numba for it."""
    from meshfix.jit import call_when_loaded

    installed = []

    def install():
        from numba.core import event

        installed.append(compile_note())
        event.register("numba:compile", installed[0])

    cancel = call_when_loaded(install)
    try:
        yield
    finally:
        cancel()
        if installed:
            from numba.core import event

            event.unregister("numba:compile", installed[0])


def compile_note():
    """A numba event listener that says once per kernel group, on stderr, that its kernels are
    compiling and about how long that takes (:data:`meshfix.kernels.GROUPS`).

    "numba:compile" fires for real compiles only, not for loads from numba's
    on-disk cache, so a warm run prints nothing. Kernels outside meshfix's
    groups print nothing either.
    """
    from numba.core import event

    from meshfix.kernels import kernel_group

    class CompileNote(event.Listener):
        def __init__(self):
            super().__init__()
            self.said: set[str] = set()

        def on_start(self, ev):
            fn = getattr((ev.data or {}).get("dispatcher"), "py_func", None)
            group = kernel_group(getattr(fn, "__module__", "") or "")
            if group is not None and group.name not in self.said:
                self.said.add(group.name)
                stderr.print(compile_message(group), markup=False, soft_wrap=True)

        def on_end(self, ev):
            pass

    return CompileNote()


def plural(n: int, word: str, words: str | None = None) -> str:
    """``1 hole``, ``3 holes``: a count with its noun in the right number."""
    return f"{n} {word if n == 1 else (words or word + 's')}"
def compile_message(group) -> str:
    """The note for a first compile of ``group`` (a :class:`meshfix.kernels.KernelGroup`)."""
    return (f"meshfix: compiling the kernels of {group.what}: up to about {group.estimate:.0f} s, once "
            "after install ('meshfix warmup' compiles them all ahead of time)")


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
    from meshfix.defaults import DEFAULT_METHOD, DEFAULT_RESOLUTION, MAX_RESOLUTION, METHODS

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


def add_sheet_options(parser) -> None:
    """--sheets and --thickness (issue 20)."""
    from meshfix.defaults import DEFAULT_SHEETS, DEFAULT_THICKNESS, SHEETS

    g = parser.add_argument_group(
        "thin sheets",
        "A thin sheet is an open surface (a wing, a leaf, a flag, a table top modelled as one layer) or one "
        "stored twice facing both ways: the winding number is below 1/2 on both of its sides, so the solid "
        "w > 1/2 does not contain it and a plain repair loses it. meshfix finds sheets patch by patch, "
        "from w just in front of and behind their faces; a thin solid (two close walls facing outward) is "
        "not a sheet. The report's thin_sheets entry says what was found and what became of it.")
    g.add_argument("--sheets", choices=SHEETS, default=DEFAULT_SHEETS,
                   help="thicken: make each sheet a closed shell of thickness --thickness (the union of a "
                        "prism per face, a wedge per edge and a cap per vertex, so every point of it is "
                        "within half the thickness of the sheet, by construction) and union it with the "
                        "solid; drop: leave sheets out, as before they were detected "
                        f"(default {DEFAULT_SHEETS})")
    g.add_argument("--thickness", metavar="T",
                   help="the shells' thickness: a length, or a percentage of the bounding-box diagonal "
                        f"like 0.5%% (default {DEFAULT_THICKNESS.replace('%', '%%')})")


def thickness_option(text: str | None):
    """--thickness as the library takes it: a number, or the percentage string as given."""
    if text is None or text.strip().endswith("%"):
        return text
    try:
        return float(text)
    except ValueError:
        return text  # check_options names it


def selection_options(args) -> dict:
    """The keyword arguments of :func:`meshfix.repair` that :func:`add_selection_options` parsed."""
    return {"max_hole_edges": args.max_hole_edges, "max_hole_diameter": args.max_hole_diameter,
            "max_hole_area": args.max_hole_area, "fill_holes": args.fill_holes,
            "keep": args.keep[0] if len(args.keep) == 1 else tuple(args.keep)}
def add_fill_option(parser) -> None:
    """--fill, the exact method's hole fills (for every command that repairs)."""
    from meshfix.defaults import DEFAULT_FILL, FILLS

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

