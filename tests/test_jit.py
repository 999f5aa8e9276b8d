"""meshfix.jit: kernels made at their first call, so that a run that needs none imports no numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

WARMUP_GROUPS = ()  # nothing here needs a cached kernel (the small repair loads none)

_KERNELS_A = '''
import numpy as np
from meshfix.jit import njit, prange

@njit(cache=False, inline="always")
def square(x):
    return x * x

@njit(cache=False)
def scale(x, s):
    return x * s
'''

_KERNELS_B = '''
import numpy as np
from meshfix.jit import njit, prange
from kernels_a import scale, square

@njit(cache=False, parallel=True)
def total(a):
    out = np.zeros(len(a))
    for i in prange(len(a)):
        out[i] = scale(square(a[i]), 2.0)
    return out.sum()
'''


def _run(code: str, cwd: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(cwd), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                         cwd=cwd, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_kernels_call_and_inline_lazy_kernels_of_other_modules(tmp_path):
    """Invariant: importing modules of lazy kernels imports no numba; the first call makes the kernel,
    which calls (and inlines) lazy kernels of another module and runs prange, with Python's answer;
    a hook waiting for numba runs once, before that first kernel; a cancelled one never."""
    (tmp_path / "kernels_a.py").write_text(_KERNELS_A)
    (tmp_path / "kernels_b.py").write_text(_KERNELS_B)
    got = _run("""
        import json, sys
        import numpy as np
        import kernels_b
        from meshfix.jit import call_when_loaded
        before = "numba" in sys.modules
        calls = []
        call_when_loaded(lambda: calls.append("numba" in sys.modules))
        cancel = call_when_loaded(lambda: calls.append("cancelled"))
        cancel()
        a = np.arange(10.0)
        value = kernels_b.total(a)
        import numba
        print(json.dumps({"before": before, "value": value, "calls": calls,
                          "dispatcher": isinstance(kernels_b.total, numba.core.registry.CPUDispatcher)}))
    """, tmp_path)
    assert got["before"] is False
    assert got["value"] == float((2.0 * np.arange(10.0) ** 2).sum())
    assert got["calls"] == [True]
    assert got["dispatcher"]  # the module's name now holds numba's dispatcher itself


def test_small_repair_imports_no_numba(tmp_path):
    """Invariant (issue 19): a small exact repair runs numpy paths only and never imports numba; the
    command line's compile notes and the exact budget's compile clock wait for it instead."""
    got = _run("""
        import json, sys
        import numpy as np
        from meshfix import synthetic
        from meshfix.cli import main
        from meshfix.io import write_mesh
        from meshfix.mesh import Mesh
        V, F = synthetic.with_holes(*synthetic.icosphere(2), rng=np.random.default_rng(1))
        write_mesh("in.obj", Mesh(V=V, F=F))
        code = main(["repair", "-q", "in.obj", "-o", "out.ply"])
        print(json.dumps({"code": code, "numba": "numba" in sys.modules}))
    """, tmp_path)
    assert got == {"code": 0, "numba": False}



_CALLEE = '''
from meshfix.jit import njit

@njit(cache=True, inline="always")
def bump(x):
    return x + {k}

@njit(cache=True)
def bump_called(x):
    return x * {k}
'''

_CALLER = '''
import callee_mod
from meshfix.jit import njit
from callee_mod import bump

@njit(cache=True)
def shifted(x):
    return bump(x) + callee_mod.bump_called(x)
'''


def test_a_cached_kernel_is_recompiled_when_a_callee_in_another_file_changes(tmp_path):
    """Invariant: a cached kernel never runs an old copy of a kernel it inlines or calls from another
    file. numba stamps its cache with the kernel's own file only; meshfix.jit adds its callees' files
    (without that, the second run below loaded ``1 + 1 + 1``). An unchanged callee keeps the cache."""
    (tmp_path / "caller_mod.py").write_text(_CALLER)
    code = """
        import json, os
        os.environ["NUMBA_CACHE_DIR"] = os.path.join(os.getcwd(), "cache")
        import caller_mod
        from numba.core import event
        compiled = []
        class L(event.Listener):
            def on_start(self, ev): compiled.append(1)
            def on_end(self, ev): pass
        with event.install_listener("numba:compile", L()):
            value = caller_mod.shifted(1)
        print(json.dumps({"value": value, "compiled": len(compiled)}))
    """
    runs = []
    for k in (1, 1, 2):
        (tmp_path / "callee_mod.py").write_text(_CALLEE.format(k=k))
        runs.append(_run(code, tmp_path))
    assert [r["value"] for r in runs] == [3, 3, 5]
    assert runs[0]["compiled"] > 0 and runs[1]["compiled"] == 0 and runs[2]["compiled"] > 0
