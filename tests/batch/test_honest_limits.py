"""Honest limits: a file's --timeout counts from its own work, never a child's start-up or compile."""

from __future__ import annotations

import pytest

from meshfix import synthetic
from meshfix.batch.jobs import Job, Limits, Settings, run_isolated
from meshfix.io import write_mesh
from tests.batch import workers


def _job(tmp_path, name="cube.obj"):
    src = tmp_path / "in" / name
    src.parent.mkdir(parents=True, exist_ok=True)
    write_mesh(src, synthetic.cube())
    return Job(0, str(src), str(tmp_path / "out" / (src.stem + ".ply")), "h", src.stat().st_size, "s")


@pytest.mark.parametrize("mode", ["fork", "subprocess"])
def test_fresh_start_up_is_not_counted_against_the_timeout(tmp_path, mode):
    """Invariant: in the fresh isolation modes too, the child's start-up (here a worker start-up of
    2 s, standing for a first compile of the kernels) runs before the job's clock starts: a quick job
    under a 1 s timeout succeeds, the start-up is timings['child_start'] and not in timings['total']."""
    assert workers.STARTUP_SECONDS > 1.0
    rec = run_isolated(_job(tmp_path), Settings(), Limits(timeout=1.0), worker=workers.slow_start_worker,
                       mode=mode)
    assert rec["status"] == "ok", rec
    assert rec["timings"]["child_start"] >= workers.STARTUP_SECONDS
    assert rec["timings"]["total"] < rec["timings"]["child_start"]


@pytest.mark.parametrize("mode", ["fork", "subprocess"])
def test_fresh_hung_start_up_is_caught_by_its_own_bound(tmp_path, monkeypatch, mode):
    """Invariant: a fresh child whose start-up runs past STARTUP_TIMEOUT (lowered to 0.5 s) is killed and
    its file fails as 'timeout', saying the child did not start (not that the file timed out)."""
    import meshfix.batch.jobs

    monkeypatch.setattr(meshfix.batch.jobs, "STARTUP_TIMEOUT", 0.5)
    rec = run_isolated(_job(tmp_path), Settings(), Limits(timeout=None), worker=workers.slow_start_worker,
                       mode=mode)
    assert rec["status"] == "failed" and rec["error_kind"] == "timeout", rec
    assert "did not start within 0.5 s" in rec["error"]


@pytest.mark.parametrize("mode", ["warm", "fork", "subprocess"])
def test_children_share_the_compiled_kernels(tmp_path, mode):
    """Invariant: numba's on-disk cache is shared with batch children: after this session's warm-up
    (tests/conftest.py compiled or loaded the exact and grid kernels in this process), a child's
    start-up with the default worker loads them and compiles none, so its record has no
    'kernels_compiled', and the repair is certified."""
    from meshfix.batch import warm

    warm.close_all()  # a child of this thread started before the warm-up would be reused
    V, F = synthetic.with_holes(*synthetic.icosphere(2))
    src = tmp_path / "in" / "holey.obj"
    src.parent.mkdir(parents=True)
    write_mesh(src, (V, F))
    job = Job(0, str(src), str(tmp_path / "out" / "holey.ply"), "h", src.stat().st_size, "s")
    rec = run_isolated(job, Settings(), Limits(timeout=120), mode=mode)
    assert rec["status"] == "ok" and rec["certified"], rec
    assert "kernels_compiled" not in rec, rec
    assert rec["timings"]["child_start"] > 0
