"""Start-up: the parser, ``--help``, ``--version`` and argument errors load no heavy back end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from meshfix.cli import SUBCOMMANDS

WARMUP_GROUPS = ()  # these tests compile nothing (see tests/conftest.py)

HEAVY = ("numba", "scipy", "igl", "embreex", "dask", "distributed", "matplotlib", "rich",
         "pymeshlab", "trimesh", "manifold3d")
"""Top-level packages that no command line which only prints usage may import."""

ROOT = Path(__file__).resolve().parents[2]

_PROBE = """
import json, sys
from meshfix.cli import main
try:
    code = main(json.loads(sys.argv[1]))
except SystemExit as exc:
    code = exc.code
loaded = set(sys.modules) | {m.split('.')[0] for m in sys.modules}
heavy = sorted(loaded & set(json.loads(sys.argv[2])))
print(json.dumps({"code": code, "heavy": heavy}))
"""


def _loaded(argv: list[str], watch=HEAVY) -> dict:
    """Exit code of ``main(argv)`` in a fresh interpreter, and which of the modules ``watch`` (full
    names, or top-level packages) it imported."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(list(watch))],
                         capture_output=True, text=True, env=env, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [
    ["--help"],
    ["--version"],
    [],
    ["--no-such-flag"],
    *([name, "--help"] for name, _ in SUBCOMMANDS),
    ["repair", "in.obj"],  # a missing -o: an argument error
    ["repair", "in.obj", "-o", "out.ply", "--method", "nope"],
    ["warmup", "--help"],
])
def test_usage_imports_no_heavy_module(argv):
    """Invariant: in a fresh interpreter, ``main(argv)`` for usage, version and argument errors
    imports none of HEAVY (numba, scipy, libigl, Embree, dask, matplotlib, rich, pymeshlab,
    trimesh, manifold3d): each subcommand imports its back ends inside the function that runs."""
    got = _loaded(argv)
    assert got["heavy"] == [], f"meshfix {' '.join(argv)} imported {got['heavy']}"
    assert got["code"] in (0, 2)


@pytest.mark.parametrize("argv", [["--help"], ["--version"], [], ["--no-such-flag"], ["no-such-command"]])
def test_top_level_usage_imports_no_numpy(argv):
    """``meshfix --help`` lists the subcommands by their summaries alone: no subcommand module, and so
    no numpy, is imported for it."""
    got = _loaded(argv, watch=("numpy", "meshfix.io", "meshfix.cli.repair"))
    assert got["heavy"] == [] and got["code"] in (0, 2)


def test_summaries_parser_matches_the_full_one():
    """The summaries-only parser offers the same subcommands with the same help lines as the full one."""
    from meshfix.cli import build_parser

    def lines(parser):
        sub = next(a for a in parser._actions if a.dest == "command")
        return [(c.dest, c.help) for c in sub._choices_actions]

    assert lines(build_parser(summaries=True)) == lines(build_parser())


def test_every_subcommand_is_offered():
    """Invariant: the light parser still offers every subcommand (none is dropped because its
    module failed to import)."""
    from meshfix.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == {name for name, _ in SUBCOMMANDS}


@pytest.mark.parametrize("subdivisions,unloaded", [(2, {"numba", "scipy"}), (6, {"numba", "scipy", "igl"})])
def test_info_imports_no_numba_scipy_or_libigl(tmp_path, subdivisions, unloaded):
    """``meshfix info`` of a small mesh (317 faces, below the compiled paths' thresholds) runs in
    numpy: its components, loops and fans without scipy, its crossing filter without numba. Of an
    82k-face mesh too (above the compiled paths' 10k-face threshold, below the 200k faces from which
    the crossing filter loads numba when it is not loaded yet), and it needs no CGAL: none of numba,
    scipy or libigl is imported (issue 19: the holey stanford bunny's info in 1 s)."""
    from meshfix import synthetic

    V, F = synthetic.icosphere(subdivisions)
    path = tmp_path / "holey.obj"
    path.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in V.tolist())
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F[3:].tolist()))
    got = _loaded(["info", "--json", str(path)])
    assert got["code"] == 0
    assert not unloaded & set(got["heavy"]), got["heavy"]
