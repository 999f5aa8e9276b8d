"""The ``meshfix`` command line: one module per subcommand, each calling the public library.

Every expected error (:class:`meshfix.MeshError`, an unreadable path, ...)
becomes one line on stderr and a nonzero exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from meshfix.cli.commands import SUBCOMMANDS, SUMMARY
from meshfix.errors import MeshError, OptionError

EXIT_ERROR = 1
"""Exit code of every expected error: bad input, an unreadable or unwritable file, a bad option value."""
EXIT_USAGE = 2
"""Exit code of a command line that does not parse (an unknown flag, a missing argument)."""
EXIT_INTERRUPTED = 130


class _Version(argparse.Action):
    """``--version``: argparse's own action, with the version read only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        import meshfix

        print(f"meshfix {meshfix.__version__}", file=sys.stdout)
        parser.exit()


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, in the same form as every other error
        self.exit(EXIT_USAGE, f"meshfix: error: {message} (see '{self.prog} --help')\n")


def build_parser(command: str | None = None, *, summaries: bool = False) -> argparse.ArgumentParser:
    """The command-line parser; with ``command`` (a name from :data:`SUBCOMMANDS`) only that
    subcommand's, which spares a run the other subcommands' imports (``meshfix batch``'s pool and
    signal handling: about 0.1 s of every warm repair). With ``summaries``, every subcommand by its
    summary alone (:data:`~meshfix.cli.commands.SUMMARY`), importing none: enough for
    ``meshfix --help``, ``--version`` and a mistyped command, and no numpy is loaded for them."""
    parser = _Parser(
        prog="meshfix",
        description=(
            "Repair broken triangle meshes into watertight manifolds. Inside and outside come "
            "from the generalized winding number; its 1/2 level set is found exactly by "
            "Harnack tracing and extracted with a certificate."
        ),
        epilog="Run 'meshfix COMMAND --help' for each command's options.",
    )
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module in SUBCOMMANDS:
        if command is not None and name != command:
            continue
        if summaries:
            sub.add_parser(name, help=SUMMARY[name])
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue  # a subcommand still being built is simply not offered
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    # numba probes TBB first and warns when an older TBB (e.g. one that embreex bundles) is
    # loaded; it then uses another threading layer, so the warning says nothing to a user
    warnings.filterwarnings("ignore", message="The TBB threading layer requires")
    words = sys.argv[1:] if argv is None else argv
    command = next((w for w in words if not w.startswith("-")), None)
    known = command in dict(SUBCOMMANDS)
    parser = build_parser(command if known else None, summaries=not known)
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args) or 0)
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): exit quietly, as Unix tools do, and
        # point stdout at /dev/null so the interpreter's final flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("meshfix: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OptionError as exc:  # the library names the parameter; the user typed the flag
        print(f"meshfix: error: {_one_line(exc.as_flag())}", file=sys.stderr)
        return EXIT_ERROR
    except MeshError as exc:
        print(f"meshfix: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except (OSError, MemoryError) as exc:
        print(f"meshfix: error: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
