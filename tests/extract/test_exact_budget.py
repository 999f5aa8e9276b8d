"""A bounded exact attempt (issue 16.8): estimated before it starts, ended by its budget or by Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from meshfix import synthetic
from meshfix._validate import as_mesh
from meshfix.extract.exact.budget import GRID_MIN_SECONDS, Deadline, ExactTimeout, grid_seconds, run_native
from meshfix.extract.exact.repair import repair_exact
from meshfix.io import write_mesh
from meshfix.pipeline import orient_input, repair


def _rotated_icospheres(k=8, seed=0):
    s = trimesh.creation.icosphere(2)
    R = Rotation.random(k, random_state=np.random.default_rng(seed)).as_matrix()
    return synthetic.concatenate(*[(np.asarray(s.vertices) @ r.T, np.asarray(s.faces)) for r in R])


def _cube_and_coplanar_triangles(k=300, seed=0):
    rng = np.random.default_rng(seed)
    T = np.zeros((k, 3, 3))
    T[:, :, :2] = rng.uniform(-0.8, 0.8, (k, 3, 2))  # k open triangles in the plane z = 0, through the cube
    return synthetic.concatenate(synthetic.cube(), (T.reshape(-1, 3), np.arange(3 * k).reshape(-1, 3)))


def _spindle_and_sphere():
    """A spindle torus (it crosses itself) and a sphere: over a thousand crossing pairs whose
    CGAL arrangement, labels and union took 160 s under ``exact``."""
    return synthetic.concatenate(synthetic.torus(0.3, 0.5, 24, 12), synthetic.icosphere(2, center=(0.6, 0, 0)))


def _sleep(seconds):
    time.sleep(seconds)
    return seconds


def _fail():
    raise ValueError("from the child")


def test_run_native_returns_raises_and_stops():
    """The worker gives back the call's result and its exception, and a deadline kills a call that
    runs on (a 30 s sleep stopped at 0.3 s raises ExactTimeout well before it would end)."""
    assert run_native(sum, [1, 2, 3]) == 6
    with pytest.raises(ValueError, match="from the child"):
        run_native(_fail)
    t = time.perf_counter()
    with pytest.raises(ExactTimeout, match="budget of 0.3 s"):
        run_native(_sleep, 30, deadline=Deadline.after(0.3), stage="sleep")
    assert time.perf_counter() - t < 10


def test_estimate_refuses_an_arrangement_over_budget():
    """A cube and 300 coplanar triangles through it (27k crossing pairs): the crossing test's
    estimate exceeds the grid's estimated time, so the exact attempt ends before the arrangement
    starts, and the reason says so."""
    V, F = as_mesh(*_cube_and_coplanar_triangles())
    o = orient_input(V, F)
    budget = grid_seconds(V, o[0].F, 256)
    r, reason = repair_exact(V, F, oriented=o, deadline=Deadline.after(budget))
    assert r is None
    assert reason.startswith("arrangement: estimated") and "crossing pairs" in reason


def test_auto_stops_exact_at_its_budget_and_takes_the_grid(monkeypatch):
    """A self-crossing spindle torus with a sphere, whose exact attempt (CGAL arrangement and slivers,
    about 16 s here) is given a budget of 2 s: auto's exact attempt stops at its budget (or before it,
    by the estimate), the grid answers, certified, and the fallback says why."""
    import meshfix.extract.exact.budget as budget

    monkeypatch.setattr(budget, "GRID_MIN_SECONDS", 2.0)  # read by auto when it sets the budget
    monkeypatch.setattr(budget, "grid_seconds", lambda *a, **k: 0.0)
    r = repair(*_spindle_and_sphere(), method="auto", resolution=48)
    assert r.certified
    fb = r.report["fallback"]
    assert r.report["chosen"] == "harnack"
    assert "budget" in fb["reason"] and fb["exact_budget_seconds"] == 2.0
    # numba compiles on a first run do not count against the budget (issue 19)
    assert fb["exact_seconds"] - fb["exact_compile_seconds"] <= fb["exact_budget_seconds"] + 5.0


def test_rotated_icospheres_answer_exact():
    """8 randomly rotated copies of icosphere(2) (2,560 faces, 35k crossing pairs): auto answers
    exact (manifold3d's union of the closed shells), certified, with no crossing."""
    r = repair(*_rotated_icospheres(), method="auto")
    assert r.certified and r.report["chosen"] == "exact"
    assert r.report["extraction"]["shells_union"]["applied"]
    assert r.report["certificate"]["checks"]["no_crossings"]["crossing_pairs"] == 0


def _children(pid: int) -> list[int]:
    out = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                stat = Path(f"/proc/{name}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to see the worker process")
def test_ctrl_c_ends_repair_at_once(tmp_path):
    """SIGINT to a ``meshfix repair`` subprocess while its native call runs (in the worker, on 8
    rotated icospheres) ends it within 2 s: one line on stderr, the interrupt exit code, no
    output written and no worker left behind."""
    src, out = tmp_path / "ico8.ply", tmp_path / "out.ply"
    write_mesh(src, _rotated_icospheres())
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    proc = subprocess.Popen([sys.executable, "-m", "meshfix", "repair", str(src), "-o", str(out), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    try:
        worker = []
        t_end = time.monotonic() + 300
        while not worker and proc.poll() is None and time.monotonic() < t_end:
            worker = _children(proc.pid)
            time.sleep(0.01)
        assert worker, "the repair ended before its worker was seen"
        proc.send_signal(signal.SIGINT)
        t = time.monotonic()
        _, err = proc.communicate(timeout=30)
        seconds = time.monotonic() - t
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert seconds <= 2.0, seconds
    assert err.strip().splitlines() == ["meshfix: interrupted"], err
    assert proc.returncode != 0 and not out.exists()
    assert not any(Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]
                   for w in worker)


def test_deadline_does_not_count_numba_compiles():
    """Time spent compiling numba kernels is not the exact attempt's: a deadline made before a
    compile has the budget less only the wall time outside compiles left after it."""
    import time

    import numba

    from meshfix.extract.exact.budget import compile_seconds

    t0 = time.perf_counter()
    c0 = compile_seconds()
    d = Deadline.after(5.0)
    kernel = numba.njit(lambda x: x * 2 + 1)  # a fresh function: a real compile, no cache
    assert kernel(3) == 7
    compiled = compile_seconds() - c0
    elapsed = time.perf_counter() - t0
    assert compiled > 0
    left = d.left()
    assert 5.0 - (elapsed - compiled) - 0.05 <= left <= 5.0 + 1e-9


def test_quick_native_call_runs_in_this_process():
    """run_native(quick=True) runs the call here (no fork: its result comes from this process), and the
    deadline is still checked first."""
    assert run_native(os.getpid, quick=True) == os.getpid()
    with pytest.raises(ExactTimeout):
        run_native(os.getpid, quick=True, deadline=Deadline.after(-1.0))


def test_small_native_calls_run_in_this_process(monkeypatch):
    """Small arrangements (two overlapping icospheres, 160 faces, 300 ms by the pairs' estimate) and
    shells unions run here: with forks refused, the exact repair still answers, and the
    arrangement's estimate alone would have sent it to a fork. Above the bounds the calls fork."""
    import meshfix.extract.exact.budget as budget
    from meshfix.extract.exact.arrangement import arrange
    from meshfix.extract.intersections import crossing_pairs

    def no_fork(*a, **k):
        raise AssertionError("forked")

    V, F = synthetic.overlapping_spheres(subdivisions=1)
    assert budget.arrangement_seconds(len(crossing_pairs(V, F))) >= budget.QUICK_SECONDS
    monkeypatch.setattr(budget.multiprocessing, "get_context", no_fork)
    assert len(arrange(V, F).F) > len(F)
    r = repair(V, F, method="exact")
    assert r.certified
    monkeypatch.setattr(budget, "QUICK_ARRANGED_FACES", 10)
    monkeypatch.setattr(budget, "QUICK_UNION_FACES", 10)
    with pytest.raises(AssertionError, match="forked"):
        arrange(V, F)
