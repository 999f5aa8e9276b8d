"""Every public name in meshfix.__all__ is what it says, on every call, in any import order."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

CHECK = """
import importlib, pkgutil, types
import numpy as np
import meshfix

def check_all():
    for name in meshfix.__all__:
        value = getattr(meshfix, name)
        assert not isinstance(value, types.ModuleType), f"meshfix.{name} is a module"
        if name != "__version__":
            assert callable(value), name

def repair_twice():
    from meshfix import synthetic
    V, F = synthetic.with_holes(*synthetic.icosphere(2))
    for _ in range(2):
        r = meshfix.repair(V, F, resolution=12, method="mc")
        assert r.certified
    from meshfix import repair
    assert repair(V, F, resolution=12, method="mc").certified
"""

SCENARIOS = {
    "names first": "check_all(); repair_twice(); check_all()",
    "from-import first": "from meshfix import repair, Repair, render, orient\n"
                         "assert callable(repair) and isinstance(Repair, type)\nrepair_twice(); check_all()",
    "every submodule first": "for m in pkgutil.walk_packages(meshfix.__path__, 'meshfix.'):\n"
                             "    if not m.name.endswith('__main__'):  # that one runs the CLI\n"
                             "        importlib.import_module(m.name)\n"
                             "check_all(); repair_twice(); check_all()",
    "cli first": "import meshfix.cli.repair, meshfix.cli.render, meshfix.cli.batch\n"
                 "repair_twice(); check_all()",
}


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_public_names_survive_any_import_order(scenario):
    """In a fresh interpreter, after the imports of the scenario, every name of __all__ is a
    function or class (never a submodule that shadowed it), and meshfix.pipeline works on every call."""
    code = textwrap.dedent(CHECK) + "\n" + SCENARIOS[scenario] + "\n"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_version_is_the_one_pyproject_defines():
    """meshfix.__version__ comes from the installed metadata, and that is pyproject.toml's version."""
    import tomllib
    from pathlib import Path

    import meshfix

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert meshfix.__version__ == pyproject["project"]["version"]
