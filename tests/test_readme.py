"""README.md's console blocks run as shown: every block marked ``<!-- readme-test -->`` is run in a
temporary folder, and the output lines it shows must appear, in order, in what the commands print.

What "the same" means (README.md says so above its first marked block):

- text is compared exactly, with runs of spaces and of table rules (─ ━ ═) collapsed, so a table's
  column widths may change with its numbers;
- counts (numbers without a decimal point, such as faces, holes, pixels) are compared exactly;
- decimals (distances, percentages, mean steps) agree within 10 %, or within one unit of the last
  digit shown;
- times are masked: a number followed by ``s`` (seconds), an ``h:mm:ss`` clock, and a rate in
  ``files/min``.

A block runs as one bash script from a temporary folder in which ``examples/`` is the repository's
and ``../shared`` is the repository's ``../shared``; a block that uses ``../shared`` is skipped when
that folder is absent. ``<!-- readme-test xfail: REASON -->`` marks a block known to fail (strict:
it fails the test once it passes, so that the mark is removed).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SHARED = ROOT.parent / "shared"
MARKER = re.compile(r"<!--\s*readme-test(?:\s+xfail:\s*(?P<xfail>.*?))?\s*-->")
DECIMAL_TOLERANCE = 0.10
BLOCK_TIMEOUT = 300
"""Seconds one block may take; the marked blocks take a few seconds each once kernels are compiled."""


@dataclass(frozen=True)
class Block:
    """One marked console block: its commands, each with the output lines the README shows."""

    line: int  # 1-based line of the opening fence in README.md
    commands: tuple[tuple[str, tuple[str, ...]], ...]
    xfail: str | None

    @property
    def needs_shared(self) -> bool:
        return any("../shared" in cmd for cmd, _ in self.commands)


def readme_blocks(text: str) -> list[Block]:
    """The marked ``console`` blocks of a README: each ``$ `` line (with its ``\\`` continuations)
    is a command, the lines after it up to the next command are its shown output."""
    lines = text.splitlines()
    blocks = []
    for i, line in enumerate(lines):
        m = MARKER.search(line)
        if not m:
            continue
        fence = i + 1
        if fence >= len(lines) or not lines[fence].startswith("```console"):
            raise ValueError(f"README.md:{i + 1}: the readme-test marker is not followed by a ```console block")
        body = []
        for ln in lines[fence + 1:]:
            if ln.startswith("```"):
                break
            body.append(ln)
        commands: list[tuple[str, list[str]]] = []
        k = 0
        while k < len(body):
            ln = body[k]
            if ln.startswith("$ "):
                cmd = ln[2:]
                while cmd.endswith("\\") and k + 1 < len(body):
                    k += 1
                    cmd = cmd[:-1] + " " + body[k].strip()
                commands.append((cmd, []))
            elif commands and ln.strip():
                commands[-1][1].append(ln)
            k += 1
        blocks.append(Block(fence + 1, tuple((c, tuple(o)) for c, o in commands), m.group("xfail")))
    return blocks


# --- comparing lines -----------------------------------------------------------------------------

_NUMBER = re.compile(r"(?<![\w.])[-+]?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?")
_TIME = re.compile(r"\d+:\d\d:\d\d|[-+]?\d[\d,]*(?:\.\d+)?(?=\s*(?:s\b|files/min))")
_RULES = re.compile(r"([─━═])\1+")


def _tokens(line: str) -> list[str | float | int | None]:
    """Text pieces, and numbers as int (counts) or float (decimals); None for a masked time."""
    line = _TIME.sub("\0", line)
    line = " ".join(_RULES.sub(r"\1", line).split())
    out: list = []
    pos = 0
    for m in _NUMBER.finditer(line):
        out.append(line[pos:m.start()])
        tok = m.group().replace(",", "")
        out.append(int(tok) if re.fullmatch(r"[-+]?\d+", tok) else (float(tok), _last_unit(tok)))
        pos = m.end()
    out.append(line[pos:])
    return [None if t == "\0" else t for t in _split_masks(out)]


def _split_masks(tokens):
    for t in tokens:
        if isinstance(t, str) and "\0" in t:
            parts = t.split("\0")
            for j, p in enumerate(parts):
                if j:
                    yield "\0"
                yield p
        else:
            yield t


def _last_unit(tok: str) -> float:
    """One unit of the last digit shown: 0.1 for "19.1", 1e-6 for "2.26e-04"."""
    mant, _, exp = tok.lower().partition("e")
    digits = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (-digits + (int(exp) if exp else 0))


def line_matches(shown: str, actual: str) -> bool:
    """``actual`` is ``shown`` up to the tolerances of the module docstring."""
    a, b = _tokens(shown), _tokens(actual)
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x is None or y is None:
            if x is not y:
                return False
        elif isinstance(x, str) or isinstance(y, str):
            if x != y:
                return False
        elif isinstance(x, int) or isinstance(y, int):
            if not (isinstance(x, int) and isinstance(y, int) and x == y):
                return False
        else:
            (u, du), (v, _) = x, y
            if abs(u - v) > max(DECIMAL_TOLERANCE * max(abs(u), abs(v)), du):
                return False
    return True


def missing_lines(shown: list[str], actual: list[str]) -> list[str]:
    """The shown lines that do not appear, in order, among the actual ones (empty: all do)."""
    j = 0
    for k, s in enumerate(shown):
        while j < len(actual) and not line_matches(s, actual[j]):
            j += 1
        if j == len(actual):
            return list(shown[k:])
        j += 1
    return []


# --- running a block -----------------------------------------------------------------------------

SEPARATOR = "@@readme-test-command-ended@@"


def run_block(block: Block, tmp_path: Path) -> list[list[str]]:
    """Run the block's commands as one bash script in ``tmp_path/run``; each command's output lines
    (stdout and stderr together)."""
    work = tmp_path / "run"
    work.mkdir()
    (work / "examples").symlink_to(ROOT / "examples")
    if SHARED.is_dir():
        (tmp_path / "shared").symlink_to(SHARED)
    bindir = tmp_path / "bin"
    bindir.mkdir()
    shim = bindir / "meshfix"  # this checkout's meshfix, under the interpreter running the tests
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m meshfix "$@"\n')
    shim.chmod(0o755)
    script = []
    for cmd, _ in block.commands:
        script += [f"{{ {cmd}\n}} 2>&1", "__rc=$?", f"echo {SEPARATOR}", "(exit $__rc)"]
    env = dict(os.environ, PATH=f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}", COLUMNS="80",
               NO_COLOR="1", TERM="dumb",
               PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run(["bash", "-c", "\n".join(script)], cwd=work, env=env, capture_output=True,
                          text=True, timeout=BLOCK_TIMEOUT)
    chunks = proc.stdout.split(SEPARATOR + "\n")
    return [[ln for ln in c.splitlines() if ln.strip()] for c in chunks[: len(block.commands)]]


BLOCKS = readme_blocks(README.read_text(encoding="utf-8"))


def test_readme_has_marked_blocks():
    """The README marks console blocks for this test (a marker on a non-console block is an error)."""
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("block", BLOCKS, ids=[f"README.md:{b.line}" for b in BLOCKS])
def test_readme_block(block, tmp_path):
    """Every output line the block shows appears, in order, in what its command prints."""
    if block.needs_shared and not SHARED.is_dir():
        pytest.skip("uses ../shared, which is absent")
    if block.xfail:
        pytest.xfail(block.xfail) if not _passes(block, tmp_path) else pytest.fail(
            f"README.md:{block.line} passes now: remove its xfail ({block.xfail})")
    outputs = run_block(block, tmp_path)
    for (cmd, shown), actual in zip(block.commands, outputs, strict=True):
        missing = missing_lines(list(shown), actual)
        assert not missing, f"$ {cmd}\nnot printed: {missing[0]!r}\nprinted:\n" + "\n".join(actual)


def _passes(block: Block, tmp_path: Path) -> bool:
    outputs = run_block(block, tmp_path)
    return len(outputs) == len(block.commands) and all(
        not missing_lines(list(shown), actual) for (_, shown), actual in zip(block.commands, outputs))


# --- the comparison itself -----------------------------------------------------------------------

SUMMARY = ("torus_fixed.obj: 2356 faces, 3 holes filled, 1 input component -> 1 shell (1 on surface), "
           "1.99 s, certificate ok (auto: exact, 100.0% of the input kept)")


@pytest.mark.parametrize("actual, same", [
    (SUMMARY, True),
    (SUMMARY.replace("1.99 s", "7.50 s"), True),  # times are masked
    (SUMMARY.replace("2356 faces", "2357 faces"), False),  # counts are exact
    (SUMMARY.replace("3 holes", "2 holes"), False),
    (SUMMARY.replace("100.0%", "95.0%"), True),  # decimals within 10 %
    (SUMMARY.replace("100.0%", "85.0%"), False),
    (SUMMARY.replace("certificate ok", "certificate FAILED"), False),  # text is exact
    (SUMMARY.replace("1.99 s", "1.99"), False),  # a time only where the unit is
])
def test_line_comparison(actual, same):
    """A line matches the README's up to the stated tolerances, and a changed count, a decimal off by
    more than 10 % or changed text does not match."""
    assert line_matches(SUMMARY, actual) is same


def test_table_rows_compare_across_column_widths():
    """A table row matches when only its padding and rules changed, and not when a number changed."""
    shown = "│ faces in  │                                155,295 │"
    assert line_matches(shown, "│ faces in │ 155,295 │")
    assert not line_matches(shown, "│ faces in │ 155,296 │")
    assert line_matches("┏━━━━━┳━━━┓", "┏━━┳━━━━━━━━┓")
    assert line_matches("│  64 │ harnack │ 2.88e-04 │", "│ 64 │ harnack │ 3.0e-04 │")
    assert not line_matches("│  64 │ harnack │ 2.88e-04 │", "│ 64 │ harnack │ 3.5e-04 │")


def test_a_mutated_readme_fails(tmp_path):
    """The whole path catches a wrong number: a README block showing 2357 faces where the command
    prints 2356 is reported as not printed (and the true block passes)."""
    text = f"<!-- readme-test -->\n```console\n$ echo '{SUMMARY}'\n{SUMMARY}\n```\n"
    (good,) = readme_blocks(text)
    (bad,) = readme_blocks(text.replace(f"\n{SUMMARY}\n```", f"\n{SUMMARY.replace('2356', '2357')}\n```"))
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    assert _passes(good, tmp_path / "a")
    assert not _passes(bad, tmp_path / "b")
