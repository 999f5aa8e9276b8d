"""The installed ``meshfix`` console script runs (once, through a real subprocess)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from meshfix.io import write_mesh


def _script() -> str | None:
    beside = Path(sys.executable).parent / "meshfix"
    return str(beside) if beside.exists() else shutil.which("meshfix")


def test_console_script_info(tmp_path, open_cube):
    """`meshfix info X --json` exits 0 with JSON; a missing file exits 1 with one stderr line."""
    exe = _script()
    if exe is None:
        pytest.skip("meshfix console script not installed")
    path = write_mesh(tmp_path / "open.obj", open_cube)
    ok = subprocess.run([exe, "info", str(path), "--json"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["boundary_loops"] == 1
    bad = subprocess.run([exe, "info", str(tmp_path / "nope.obj")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1
    assert bad.stderr.count("\n") == 1 and "no such file" in bad.stderr
    assert "Traceback" not in bad.stderr
