"""Isolation of one batch job: crash, hang, memory exhaustion, cancellation, both child kinds."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.batch.jobs import Job, Limits, Settings, run_isolated
from meshfix.io import read_mesh, write_mesh
from tests.batch import workers

MODES = ["fork", "warm", "subprocess"]


def _job(tmp_path: Path, name: str, mesh=None) -> Job:
    src = tmp_path / "in" / name
    src.parent.mkdir(parents=True, exist_ok=True)
    write_mesh(src, mesh or synthetic.cube())
    return Job(0, str(src), str(tmp_path / "out" / (src.stem + ".ply")), "h", src.stat().st_size, "s")


def _no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.rglob(".*") if p.suffix == ".tmp"]


@pytest.mark.parametrize("mode", MODES)
def test_ok_job_writes_output(tmp_path, mode):
    """A job that succeeds returns status ok with its worker's fields, and its output holds the mesh."""
    job = _job(tmp_path, "cube.obj")
    rec = run_isolated(job, Settings(), Limits(timeout=60), worker=workers.copy_worker, mode=mode)
    assert rec["status"] == "ok", rec
    assert rec["error"] is None and rec["output"] == job.output
    assert rec["output_faces"] == 12
    assert read_mesh(job.output).F.shape == (12, 3)
    assert rec["timings"]["total"] > 0


@pytest.mark.parametrize("mode", MODES)
def test_abort_is_a_recorded_crash(tmp_path, mode):
    """A child killed by SIGABRT (as by a native segfault) becomes a 'crash' record; the caller lives on."""
    job = _job(tmp_path, "abort.obj")
    rec = run_isolated(job, Settings(), Limits(timeout=60), worker=workers.copy_worker, mode=mode)
    assert rec["status"] == "failed" and rec["error_kind"] == "crash"
    assert "SIGABRT" in rec["error"]
    assert rec["output"] is None and not Path(job.output).exists()


@pytest.mark.parametrize("mode", MODES)
def test_hang_is_killed_at_timeout(tmp_path, mode):
    """A child that runs past the timeout is killed and recorded as 'timeout', well before it would end."""
    job = _job(tmp_path, "hang.obj")
    t0 = time.monotonic()
    rec = run_isolated(job, Settings(), Limits(timeout=1.0), worker=workers.copy_worker, mode=mode)
    assert rec["status"] == "failed" and rec["error_kind"] == "timeout"
    assert time.monotonic() - t0 < 60  # the worker sleeps 600 s
    assert not Path(job.output).exists()


@pytest.mark.parametrize("mode", MODES)
def test_memory_limit_is_enforced(tmp_path, mode):
    """With --max-memory below what the worker asks for, the child gets MemoryError, recorded as 'memory'."""
    job = _job(tmp_path, "hog.obj")
    limit = int(2.5 * 2**30)
    assert workers.HOG_BYTES > limit
    rec = run_isolated(job, Settings(), Limits(timeout=60, max_memory=limit), worker=workers.copy_worker, mode=mode)
    assert rec["status"] == "failed" and rec["error_kind"] == "memory", rec
    assert "2.5 GiB" in rec["error"]


def test_cancel_kills_running_child(tmp_path):
    """Setting the cancel event ends a running child promptly with status 'cancelled'."""
    job = _job(tmp_path, "hang.obj")
    cancel = threading.Event()
    threading.Timer(0.5, cancel.set).start()
    t0 = time.monotonic()
    rec = run_isolated(job, Settings(), Limits(timeout=None), worker=workers.copy_worker, cancel=cancel)
    assert rec["status"] == "cancelled"
    assert time.monotonic() - t0 < 30


def test_temp_files_of_a_dead_writer_are_removed(tmp_path):
    """A child that dies after starting its write leaves no temp file and no final file behind."""
    job = _job(tmp_path, "abort.obj")
    out = Path(job.output)
    out.parent.mkdir(parents=True)
    (out.parent / f".{out.name}.abc123.tmp").write_bytes(b"half")
    rec = run_isolated(job, Settings(), Limits(timeout=60), worker=workers.copy_worker)
    assert rec["status"] == "failed"
    assert _no_temp_files(out.parent) and not out.exists()


def test_real_repair_job_is_watertight(tmp_path, holey_sphere):
    """The default worker repairs a sphere with holes (method mc, 24 cells) into a closed output: every edge has two faces."""
    job = _job(tmp_path, "holey.obj", holey_sphere)
    rec = run_isolated(job, Settings(method="mc", resolution=24), Limits(timeout=120))
    assert rec["status"] == "ok", rec
    assert rec["certified"] is True and rec["certificate"]["ok"] is True
    assert rec["input_faces"] == len(holey_sphere[1])
    F = read_mesh(job.output).F
    assert rec["output_faces"] == len(F)
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(E, axis=0, return_counts=True)
    assert (counts == 2).all()
    assert set(rec["timings"]) >= {"read", "repair", "write", "total"}


def test_unreadable_input_is_an_input_failure(tmp_path):
    """A corrupt file fails in the read stage: error_kind 'input', message naming the file."""
    src = tmp_path / "bad.off"
    src.write_text("OFF\n3 1 0\n0 0 0\n")
    job = Job(0, str(src), str(tmp_path / "out" / "bad.ply"), "h", 1, "s")
    rec = run_isolated(job, Settings(method="mc", resolution=24), Limits(timeout=60))
    assert rec["status"] == "failed" and rec["error_kind"] == "input"
    assert "bad.off" in rec["error"]


def test_harnack_repair_job(tmp_path, holey_sphere):
    """With the default method (harnack, sparse certified extraction) the job also yields a certified closed output."""
    job = _job(tmp_path, "holey.obj", holey_sphere)
    rec = run_isolated(job, Settings(method="harnack", resolution=24), Limits(timeout=120))
    assert rec["status"] == "ok", rec
    assert rec["certified"] is True and rec["repair"]["method"] == "harnack"
    F = read_mesh(job.output).F
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(E, axis=0, return_counts=True)
    assert (counts == 2).all()


def test_empty_repair_result_is_a_repair_failure(tmp_path):
    """An input that reads but encloses nothing (one triangle) fails in the repair stage and writes no file."""
    src = tmp_path / "one.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    job = Job(0, str(src), str(tmp_path / "out" / "one.ply"), "h", 1, "s")
    # dropped, as before issue 20: by default a lone triangle is a thin sheet, thickened into a shell
    rec = run_isolated(job, Settings(method="mc", resolution=24, sheets=(("sheets", "drop"),)), Limits(timeout=60))
    assert rec["status"] == "failed" and rec["error_kind"] == "repair"
    assert "bounds no solid" in rec["error"] and not Path(job.output).exists()


def test_warm_child_runs_jobs_one_after_another(tmp_path):
    """In warm mode a thread's jobs share one child (same pid); resources are per job, not cumulative."""
    a, b = _job(tmp_path, "spin.obj"), _job(tmp_path, "quick.obj")
    ra = run_isolated(a, Settings(), Limits(timeout=60), worker=workers.pid_worker, mode="warm")
    rb = run_isolated(b, Settings(), Limits(timeout=60), worker=workers.pid_worker, mode="warm")
    assert ra["status"] == rb["status"] == "ok"
    assert ra["pid"] == rb["pid"]
    assert ra["resources"]["cpu_s"] >= 0.5
    assert rb["resources"]["cpu_s"] < 0.25  # the spin of the first job is not counted again


@pytest.mark.parametrize("bad", ["abort.obj", "hog.obj", "hang.obj"])
def test_warm_child_is_replaced_after_a_failure(tmp_path, bad):
    """After a crash, a memory failure or a timeout, the next job runs in a new child and succeeds."""
    limits = Limits(timeout=2.0, max_memory=int(2.5 * 2**30))
    first = run_isolated(_job(tmp_path, "first.obj"), Settings(), limits, worker=workers.pid_worker, mode="warm")
    rec = run_isolated(_job(tmp_path, bad), Settings(), limits, worker=workers.copy_worker, mode="warm")
    after = run_isolated(_job(tmp_path, "after.obj"), Settings(), limits, worker=workers.pid_worker, mode="warm")
    assert rec["status"] == "failed"
    assert rec["error_kind"] == {"abort.obj": "crash", "hog.obj": "memory", "hang.obj": "timeout"}[bad]
    assert after["status"] == "ok" and after["pid"] != first["pid"]


def test_warm_children_of_other_threads_are_not_shared(tmp_path):
    """A thread never gets another thread's idle child: a child dies with the thread that started it."""
    pids = {}

    def run(name):
        rec = run_isolated(_job(tmp_path, name + ".obj"), Settings(), Limits(timeout=60),
                           worker=workers.pid_worker, mode="warm")
        pids[name] = (rec["status"], rec.get("pid"))

    for name in ("t1", "t2"):  # one after the other: t1's child is idle (then gone) when t2 starts
        t = threading.Thread(target=run, args=(name,))
        t.start()
        t.join()
    run("main")
    run("main again")
    assert [s for s, _ in pids.values()] == ["ok"] * 4
    assert len({pids["t1"][1], pids["t2"][1], pids["main"][1]}) == 3
    assert pids["main again"][1] == pids["main"][1]


@pytest.mark.parametrize("mode", MODES)
def test_limit_too_low_to_start_is_a_memory_failure(tmp_path, mode):
    """A --max-memory below what a child needs to start (256 MiB; it needs about 0.6 GiB) fails the file as 'memory', saying the limit is too low to start and naming --max-memory; nothing is written."""
    job = _job(tmp_path, "cube.obj")
    rec = run_isolated(job, Settings(), Limits(timeout=60, max_memory=2**28), worker=workers.copy_worker, mode=mode)
    assert rec["status"] == "failed" and rec["error_kind"] == "memory", rec
    assert "--max-memory 0.25 GiB is too low for a batch child to start" in rec["error"]
    assert not Path(job.output).exists()


def test_repeated_start_failure_is_not_retried(tmp_path):
    """In warm mode, once a child could not start under a limit, later jobs with that limit fail the same way without a new child."""
    from meshfix.batch import warm

    limits = Limits(timeout=60, max_memory=2**28 + 4096)
    before = set(warm._ALL)
    first = run_isolated(_job(tmp_path, "a.obj"), Settings(), limits, worker=workers.copy_worker, mode="warm")
    assert first["error_kind"] == "memory" and "child_start" in first["timings"]
    second = run_isolated(_job(tmp_path, "b.obj"), Settings(), limits, worker=workers.copy_worker, mode="warm")
    assert second["error_kind"] == "memory" and second["error"] == first["error"]
    assert "child_start" not in second["timings"]  # no child was started for it
    assert not warm._ALL - before


def test_library_that_cannot_load_under_the_limit_is_a_memory_failure(tmp_path, monkeypatch):
    """A repair whose shared libraries (pymeshlab's, for --target-faces) cannot be mapped under the address-space limit is a 'memory' failure naming --max-memory, not a 'repair' one.

    Not an expected failure: the worker's first repair (same method and resolution) runs before
    the limit, so what is left to map under the 16 MiB margin is pymeshlab's import for the
    decimation, and the test asserts that this is what failed ("shared object"). The xfail it had
    (a native abort, recorded as 'crash') no longer reproduced: it passed on every run since
    (3 of 3 alone, and in the whole suite)."""
    monkeypatch.setenv("MESHFIX_TEST_MARGIN_MIB", "16")
    job = _job(tmp_path, "cube.obj")
    settings = Settings(method="mc", resolution=8, target_faces=8)
    rec = run_isolated(job, settings, Limits(timeout=60, max_memory=3 * 2**30),
                       worker=workers.tight_repair_worker, mode="warm")
    assert rec["status"] == "failed" and rec["error_kind"] == "memory", rec
    assert "--max-memory 3 GiB is too low to run this file" in rec["error"]
    assert "shared object" in rec["error"]


def _slow_interpreter_start(tmp_path, monkeypatch, seconds: float) -> None:
    """Make every new interpreter sleep in ``sitecustomize`` before it runs anything."""
    import os

    from meshfix.batch import warm

    warm.close_all()  # this thread's children started earlier would be reused
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(f"import time\ntime.sleep({seconds})\n")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")])))


def test_warm_start_up_is_not_counted_against_the_timeout(tmp_path, monkeypatch):
    """A warm child whose start-up takes over 2 s still runs a quick job under a 1 s --timeout: the timeout covers the job only; the start-up is reported as timings['child_start']."""
    _slow_interpreter_start(tmp_path, monkeypatch, 2.0)
    rec = run_isolated(_job(tmp_path, "quick.obj"), Settings(), Limits(timeout=1.0), worker=workers.noop_worker,
                       mode="warm")
    assert rec["status"] == "ok", rec
    assert rec["timings"]["child_start"] >= 2.0


def test_hung_start_up_is_caught_by_its_own_bound(tmp_path, monkeypatch):
    """A start-up that runs past STARTUP_TIMEOUT (lowered to 1 s here) kills the child and fails the file as 'timeout', saying the child did not start."""
    import meshfix.batch.job
    from meshfix.batch import warm

    monkeypatch.setattr(meshfix.batch.job, "STARTUP_TIMEOUT", 1.0)
    _slow_interpreter_start(tmp_path, monkeypatch, 30.0)
    before = set(warm._ALL)
    rec = run_isolated(_job(tmp_path, "quick.obj"), Settings(), Limits(timeout=None), worker=workers.noop_worker,
                       mode="warm")
    assert rec["status"] == "failed" and rec["error_kind"] == "timeout", rec
    assert "did not start within 1 s" in rec["error"]
    assert not warm._ALL - before  # killed and retired


def test_stl_contact_warning_in_record(tmp_path):
    """Two cubes sharing an edge, written by a batch job to STL: the record keeps the
    TopologyLostWarning (readers weld the coincident vertices), and the job is ok."""
    cubes = synthetic.concatenate(synthetic.cube(), synthetic.cube(center=(1, 1, 0)))
    job = _job(tmp_path, "cubes.obj", cubes)
    job = Job(0, job.input, str(tmp_path / "out" / "cubes.stl"), "h", job.input_bytes, "s")
    rec = run_isolated(job, Settings(method="exact", weld=False), Limits(timeout=120))
    assert rec["status"] == "ok", rec
    assert len(rec["write_warnings"]) == 1 and "edge contact" in rec["write_warnings"][0]
