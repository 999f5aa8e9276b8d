"""What every benchmark results file records about its run: the commit measured and the machine's load.

One helper for every writer in benchmarks/: :func:`stamp` gives the JSON fields, :func:`stamp_line`
the Markdown line, both naming the commit (``git rev-parse HEAD`` of this checkout, ``+dirty``
when tracked files differ from it) and the 1/5/15-minute load averages at writing time.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's commit, with ``+dirty`` when tracked files are modified; ``unknown`` without git."""
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no",
                                "--", "meshfix", "benchmarks/*.py"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def stamp(result: dict) -> dict:
    """``result`` with ``commit`` and ``load_average`` (1, 5, 15 min) in front (replacing older ones)."""
    rest = {k: v for k, v in result.items() if k not in ("commit", "load_average")}
    return {"commit": commit(), "load_average": [round(x, 2) for x in os.getloadavg()], **rest}


def stamp_line(result: dict | None = None) -> str:
    """The Markdown line naming the commit and load of a run (from a :func:`stamp` ed result, or now)."""
    s = result if result is not None and "commit" in result else stamp({})
    load = ", ".join(f"{x:.2f}" for x in s["load_average"])
    return f"Measured at commit `{s['commit']}`, load average (1/5/15 min) {load} on {os.cpu_count()} cores."
