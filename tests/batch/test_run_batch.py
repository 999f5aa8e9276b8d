"""``run_batch`` end to end: mixed good and bad inputs, odd names, resume, local pool and Dask."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.batch import BatchResult, run_batch
from meshfix.batch.state import file_sha256, read_report
from meshfix.errors import MeshError
from meshfix.io import read_mesh, write_mesh
from tests.batch import workers

REPO = Path(__file__).resolve().parents[2]
FAST = {"method": "mc", "resolution": 24}
RECORD_KEYS = {"input", "output", "status", "error", "error_kind", "input_sha256", "settings_sha256", "timings"}


def _tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): file_sha256(p) for p in sorted(root.rglob("*")) if p.is_file()}


def _closed(F: np.ndarray) -> bool:
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(E, axis=0, return_counts=True)
    return bool((counts == 2).all())


@pytest.fixture
def mixed_inputs(tmp_path, holey_sphere, open_cube, sphere):
    """Three repairable meshes, a corrupt file, an empty file and one over a 2000-face limit."""
    d = tmp_path / "in"
    (d / "sub").mkdir(parents=True)
    write_mesh(d / "holey.obj", holey_sphere)
    write_mesh(d / "sub" / "open_cube.off", open_cube)
    write_mesh(d / "sub" / "open_cube.stl", open_cube)  # same stem as the .off: names must not collide
    write_mesh(d / "big.ply", synthetic.icosphere(4))  # 5120 faces
    (d / "corrupt.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    (d / "empty.off").write_bytes(b"")
    (d / "readme.txt").write_text("not a mesh, not picked up from a directory")
    return d


def _check_mixed(res, d: Path, out: Path):
    by_name = {Path(r["input"]).name: r for r in res.records}
    assert len(res.records) == 6
    assert {n for n, r in by_name.items() if r["status"] == "ok"} == {"holey.obj", "open_cube.off", "open_cube.stl"}
    assert by_name["corrupt.obj"]["error_kind"] == "input" and "corrupt.obj" in by_name["corrupt.obj"]["error"]
    assert by_name["empty.off"]["error_kind"] == "input" and "empty" in by_name["empty.off"]["error"]
    assert by_name["big.ply"]["error_kind"] == "input" and "limit of 2000" in by_name["big.ply"]["error"]
    assert res.ok == 3 and res.failed == 3 and res.skipped == 0
    outputs = [Path(r["output"]) for r in res.records if r["status"] == "ok"]
    assert len(set(outputs)) == 3
    for o in outputs:
        assert o.is_relative_to(out.resolve())
        assert _closed(read_mesh(o).F)
    assert all(r["output"] is None for r in res.records if r["status"] == "failed")
    # Folder structure below the directory input is kept.
    assert sum(o.parent.name == "sub" for o in outputs) == 2
    report = read_report(res.report)
    assert len(report) == 6 and all(RECORD_KEYS <= set(r) for r in report)
    assert {r["input"] for r in report} == {r["input"] for r in res.records}


def test_mixed_batch_local_pool(tmp_path, mixed_inputs):
    """Bad files are recorded with their error and the rest are repaired into closed meshes; inputs are untouched and nothing is written outside OUTDIR."""
    before = _tree(tmp_path)
    out = tmp_path / "out"
    res = run_batch([mixed_inputs], out, jobs=2, max_faces=2000, **FAST)
    _check_mixed(res, mixed_inputs, out)
    after = _tree(tmp_path)
    assert {k: v for k, v in after.items() if not k.startswith("out/")} == before
    assert all(not Path(k).name.endswith(".tmp") for k in after)


def test_mixed_batch_dask_local_cluster(tmp_path, mixed_inputs):
    """The same batch submitted to a Dask LocalCluster on 127.0.0.1 gives the same records."""
    from distributed import LocalCluster

    out = tmp_path / "out"
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        res = run_batch([mixed_inputs], out, scheduler=cluster.scheduler_address, max_faces=2000, **FAST)
    _check_mixed(res, mixed_inputs, out)


def test_dask_crash_isolation(tmp_path):
    """On Dask too, a worker that aborts, hangs past the timeout or exhausts memory fails one file only."""
    from distributed import LocalCluster

    d = tmp_path / "in"
    d.mkdir()
    for name in ("abort.obj", "hang.obj", "hog.obj", "fine.obj"):
        write_mesh(d / name, synthetic.cube())
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        res = run_batch([d], tmp_path / "out", scheduler=cluster.scheduler_address, timeout=2,
                        max_memory=int(2.5 * 2**30), _worker=workers.copy_worker)
    kinds = {Path(r["input"]).name: r["error_kind"] for r in res.records}
    assert kinds == {"abort.obj": "crash", "hang.obj": "timeout", "hog.obj": "memory", "fine.obj": None}


@pytest.mark.parametrize("isolation", ["warm", "fresh"])
def test_local_crash_isolation(tmp_path, isolation):
    """A file whose worker aborts, hangs or exhausts memory fails alone; files around it finish."""
    d = tmp_path / "in"
    d.mkdir()
    names = ("a_fine.obj", "abort.obj", "hang.obj", "hog.obj", "z_fine.obj")
    for name in names:
        write_mesh(d / name, synthetic.cube())
    res = run_batch([d], tmp_path / "out", jobs=2, timeout=2, max_memory=int(2.5 * 2**30),
                    isolation=isolation, _worker=workers.copy_worker)
    kinds = {Path(r["input"]).name: r["error_kind"] for r in res.records}
    assert kinds == {"a_fine.obj": None, "abort.obj": "crash", "hang.obj": "timeout", "hog.obj": "memory",
                     "z_fine.obj": None}
    assert sorted(p.name for p in (tmp_path / "out").glob("*.ply")) == ["a_fine.ply", "z_fine.ply"]


ODD_NAMES = ["with space.obj", " lead and trail .obj", "ünïcødé 形状.obj", "a..b.obj", "..dots.obj",
             "semi;colon$&.obj", "new\nline.obj", "-dash.obj", "#hash%.obj"]


def test_odd_file_names(tmp_path, sphere):
    """Names with spaces, unicode, '..', shell and control characters all become distinct visible outputs inside OUTDIR."""
    d = tmp_path / "in dir"
    d.mkdir()
    for name in ODD_NAMES:
        write_mesh(d / name, sphere)
    out = tmp_path / "out"
    res = run_batch([d], out, _worker=workers.copy_worker)
    assert res.ok == len(ODD_NAMES), [r["error"] for r in res.failures]
    outputs = [Path(r["output"]) for r in res.records]
    assert len(set(outputs)) == len(ODD_NAMES)
    for o in outputs:
        assert o.parent == out.resolve() and o.is_file() and not o.name.startswith(".")
    assert "with space.ply" in {o.name for o in outputs}
    assert "ünïcødé 形状.ply" in {o.name for o in outputs}


def test_inputs_with_dotdot_and_absolute_paths(tmp_path, sphere, monkeypatch):
    """Inputs named through '..' and absolute paths, with equal file names, land distinct inside OUTDIR."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    write_mesh(tmp_path / "a" / "m.obj", sphere)
    write_mesh(tmp_path / "b" / "m.obj", sphere)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    res = run_batch(["../a/m.obj", str(tmp_path / "b" / "m.obj")], "out", _worker=workers.copy_worker)
    outputs = {Path(r["output"]) for r in res.records}
    assert len(outputs) == 2
    assert all(o.parent == (work / "out").resolve() for o in outputs)


def test_outputs_never_overwrite_inputs(tmp_path, sphere):
    """Repairing files into the folder that holds them, in their own format, leaves every input byte-identical."""
    write_mesh(tmp_path / "s.ply", sphere)
    before = file_sha256(tmp_path / "s.ply")
    res = run_batch([tmp_path / "s.ply"], tmp_path, format="ply", _worker=workers.copy_worker)
    assert res.ok == 1 and Path(res.records[0]["output"]) != (tmp_path / "s.ply").resolve()
    assert file_sha256(tmp_path / "s.ply") == before


def test_resume_skips_only_unchanged_work(tmp_path, sphere, cube):
    """--resume skips files with the same content and settings; a changed file or changed settings run again."""
    d = tmp_path / "in"
    d.mkdir()
    write_mesh(d / "s.obj", sphere)
    write_mesh(d / "c.obj", cube)
    out = tmp_path / "out"
    first = run_batch([d], out, _worker=workers.copy_worker)
    assert first.ok == 2
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.ply")}

    again = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert again.skipped == 2 and again.ok == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.ply")} == mtimes
    assert all(r["output_faces"] for r in again.records)  # skipped records carry the earlier results

    write_mesh(d / "c.obj", synthetic.cube(size=2.0))
    changed = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert {Path(r["input"]).name: r["status"] for r in changed.records} == {"c.obj": "ok", "s.obj": "skipped"}

    (out / "s.ply").unlink()
    lost = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert {Path(r["input"]).name: r["status"] for r in lost.records} == {"c.obj": "skipped", "s.obj": "ok"}

    other = run_batch([d], out, resume=True, weld=False, _worker=workers.copy_worker)
    assert other.ok == 2 and other.skipped == 0
    # One line per input, its latest outcome, after five runs.
    lines = read_report(out / "meshfix-batch.jsonl")
    assert len(lines) == 2 and {r["status"] for r in lines} == {"ok"}
    assert {r["finished_at"] for r in lines} <= {r["finished_at"] for r in other.records}


def test_resume_keeps_one_line_per_input(tmp_path, sphere, cube):
    """Resumed runs never grow the report: it holds one line per input, the latest outcome; a file that failed and is then fixed keeps only its ok line, and BatchResult.from_report reads the same state."""
    d = tmp_path / "in"
    d.mkdir()
    for i in range(4):
        write_mesh(d / f"m{i}.obj", synthetic.cube(size=1.0 + i))
    (d / "bad.obj").write_text("v 0 0 0\nf 1 2 3\n")
    out = tmp_path / "out"
    report = out / "meshfix-batch.jsonl"
    first = run_batch([d], out, _worker=workers.copy_worker)
    assert (first.ok, first.failed) == (4, 1)
    for _ in range(2):
        again = run_batch([d], out, resume=True, _worker=workers.copy_worker)
        assert (again.skipped, again.failed) == (4, 1)
        assert len(report.read_text().splitlines()) == 5
    write_mesh(d / "bad.obj", sphere)
    fixed = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert (fixed.ok, fixed.skipped, fixed.failed) == (1, 4, 0)
    lines = read_report(report)
    assert len(lines) == 5 and [r["input"] for r in lines].count(str((d / "bad.obj").resolve())) == 1
    assert all(r["status"] == "ok" for r in lines)
    loaded = BatchResult.from_report(report)
    assert (loaded.ok, loaded.failed, len(loaded.records)) == (5, 0, 5)


def test_resume_compacts_a_report_left_by_killed_runs(tmp_path, cube):
    """A report with several lines per input (as runs killed before their end leave it) is read by its latest line per input and compacted by the next resumed run."""
    d = tmp_path / "in"
    d.mkdir()
    write_mesh(d / "a.obj", cube)
    write_mesh(d / "b.obj", synthetic.cube(size=2.0))
    out = tmp_path / "out"
    run_batch([d], out, _worker=workers.copy_worker)
    report = out / "meshfix-batch.jsonl"
    lines = report.read_text().splitlines()
    a_ok = next(json.loads(x) for x in lines if x.find("a.obj") >= 0)
    a_failed = {**a_ok, "status": "failed", "error": "older failure", "error_kind": "repair", "output": None}
    report.write_text("\n".join([json.dumps(a_failed), *lines, json.dumps(a_failed), json.dumps(a_ok)]) + "\n")
    assert BatchResult.from_report(report).ok == 2
    res = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert res.skipped == 2
    assert sorted(Path(r["input"]).name for r in read_report(report)) == ["a.obj", "b.obj"]


def test_single_path_is_one_input(tmp_path, cube):
    """run_batch("file.obj") and run_batch(Path) take the path as one input, not as a sequence of characters."""
    write_mesh(tmp_path / "c.obj", cube)
    res = run_batch(str(tmp_path / "c.obj"), tmp_path / "out", _worker=workers.copy_worker)
    assert [Path(r["input"]).name for r in res.records] == ["c.obj"] and res.ok == 1
    again = run_batch(tmp_path / "c.obj", tmp_path / "out", resume=True, _worker=workers.copy_worker)
    assert [Path(r["input"]).name for r in again.records] == ["c.obj"] and again.skipped == 1


def test_broken_symlink_is_a_recorded_input_failure(tmp_path, cube):
    """A broken symbolic link, found in a folder or named, is recorded as a failed input saying so, and counted; the good file beside it is repaired."""
    d = tmp_path / "in"
    d.mkdir()
    write_mesh(d / "good.obj", cube)
    (d / "gone.obj").symlink_to(tmp_path / "deleted.obj")
    (tmp_path / "named.stl").symlink_to(tmp_path / "also-deleted.stl")
    res = run_batch([d, tmp_path / "named.stl"], tmp_path / "out", _worker=workers.copy_worker)
    by_name = {Path(r["input"]).name: r for r in res.records}
    assert set(by_name) == {"good.obj", "gone.obj", "named.stl"}
    assert by_name["good.obj"]["status"] == "ok"
    for name in ("gone.obj", "named.stl"):
        rec = by_name[name]
        assert rec["status"] == "failed" and rec["error_kind"] == "input" and rec["output"] is None
        assert "broken symbolic link" in rec["error"] and "deleted" in rec["error"]
    assert (res.ok, res.failed) == (1, 2)
    assert len(read_report(res.report)) == 3


_KILL_SCRIPT = """
import sys
from meshfix.batch import BatchResult, run_batch
from tests.batch import workers
run_batch([sys.argv[1]], sys.argv[2], jobs=1, resume=True, _worker=workers.slow_worker)
"""


def _wait_for_records(report: Path, n: int, proc, limit: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if report.exists() and len(read_report(report)) >= n:
            return
        assert proc.poll() is None, "batch ended before it could be interrupted"
        time.sleep(0.05)
    raise AssertionError("no record appeared")


def test_resume_after_sigkill(tmp_path, cube):
    """A batch killed with SIGKILL after its first file keeps that record, leaves no final file half-written, and --resume finishes only the rest."""
    d = tmp_path / "in"
    d.mkdir()
    for i in range(5):
        write_mesh(d / f"m{i}.obj", synthetic.cube(size=1.0 + i))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO), "MESHFIX_TEST_DELAY": "1.0"}
    proc = subprocess.Popen([sys.executable, "-c", _KILL_SCRIPT, str(d), str(out)], cwd=REPO, env=env)
    try:
        _wait_for_records(out / "meshfix-batch.jsonl", 1, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = [r for r in read_report(out / "meshfix-batch.jsonl") if r["status"] == "ok"]
    assert 1 <= len(done) < 5
    time.sleep(1.5)  # an orphaned child would finish its file within this time
    finals = sorted(p.name for p in out.glob("*.ply"))
    assert finals == sorted(Path(r["output"]).name for r in done)  # no final name without a record
    for name in finals:
        assert read_mesh(out / name).F.shape == (12, 3)

    res = run_batch([d], out, resume=True, _worker=workers.copy_worker)
    assert res.skipped == len(done) and res.ok == 5 - len(done)
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    assert len(list(out.glob("*.ply"))) == 5


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_interrupt_through_console_script(tmp_path, cube, sig):
    """`meshfix batch` stopped with SIGTERM or Ctrl-C (SIGINT) exits 130, keeps finished records as JSON lines and leaves no temp files."""
    d = tmp_path / "in"
    d.mkdir()
    n_files = 8
    for i in range(n_files):
        write_mesh(d / f"m{i}.obj", synthetic.icosphere(3, radius=1.0 + i))
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("meshfix")
    # A shell that starts the test run in the background hands it SIGINT ignored, and Python then
    # never turns Ctrl-C into KeyboardInterrupt: give the batch the default disposition a
    # terminal user's process has.
    proc = subprocess.Popen([str(exe), "batch", str(d), "-o", str(out), "--method", "mc", "--resolution", "48",
                             "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for_records(out / "meshfix-batch.jsonl", 1, proc)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert b"--resume" in err and b"Traceback" not in err
    lines = (out / "meshfix-batch.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert all(r["status"] == "ok" for r in records)
    written = {p.name for p in out.glob("*.ply")}
    # every record's output is there, whole; a file a worker finished writing in the moment of the
    # signal may have no record yet (--resume repairs it again): at most one per worker (-j 1 here)
    assert {Path(r["output"]).name for r in records} <= written
    assert len(lines) <= len(written) <= len(lines) + 1 and len(lines) < n_files
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_second_batch_on_same_outdir_is_refused(tmp_path, cube):
    """While one batch holds OUTDIR, another one writing there fails with a clear error."""
    from meshfix.batch import _OutdirLock

    write_mesh(tmp_path / "c.obj", cube)
    (tmp_path / "out").mkdir()
    with _OutdirLock(tmp_path / "out"), pytest.raises(MeshError, match="another meshfix batch"):
        run_batch([tmp_path / "c.obj"], tmp_path / "out", _worker=workers.copy_worker)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"jobs": 0}, "jobs"), ({"format": "xyz"}, "format"), ({"method": "magic"}, "method"),
     ({"timeout": 0}, "timeout"), ({"resolution": 1}, "resolution"), ({"isolation": "none"}, "isolation"),
     ({"resolution": 3}, "resolution"), ({"resolution": 10**6}, "resolution"), ({"resolution": 64.5}, "resolution"),
     ({"target_faces": 3}, "target_faces"), ({"max_memory": -1}, "max_memory")],
)
def test_bad_options_raise_before_work(tmp_path, cube, kwargs, match):
    """Bad options raise MeshError, by the same rules as meshfix.pipeline for the repair options, and create no OUTDIR."""
    write_mesh(tmp_path / "c.obj", cube)
    with pytest.raises(MeshError, match=match):
        run_batch([tmp_path / "c.obj"], tmp_path / "out", **kwargs)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("isolation", ["warm", "fresh"])
def test_dask_worker_processes_isolate_files(tmp_path, isolation):
    """Dask worker processes are daemonic and may not fork; files there still run isolated (warm children, or fresh interpreters): a crash fails one file only."""
    from distributed import LocalCluster

    d = tmp_path / "in"
    d.mkdir()
    names = ["abort.obj", "fine.obj"] + [f"more{i}.obj" for i in range(4)]
    for name in names:
        write_mesh(d / name, synthetic.cube())
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        res = run_batch([d], tmp_path / "out", scheduler=cluster.scheduler_address, timeout=60,
                        isolation=isolation, _worker=workers.copy_worker)
    kinds = {Path(r["input"]).name: (r["status"], r["error_kind"]) for r in res.records}
    assert kinds == {name: ("failed", "crash") if name == "abort.obj" else ("ok", None) for name in names}
    assert all((tmp_path / "out" / (Path(n).stem + ".ply")).is_file() for n in names if n != "abort.obj")


def test_progress_reports_every_file(tmp_path, cube):
    """The progress callback sees hashing then repairing, each ending at done == total."""
    d = tmp_path / "in"
    d.mkdir()
    for i in range(3):
        write_mesh(d / f"c{i}.obj", synthetic.cube(size=1.0 + i))
    calls = []
    run_batch([d], tmp_path / "out", jobs=2, _worker=workers.copy_worker,
              progress=lambda stage, done, total: calls.append((stage, done, total)))
    stages = [c[0] for c in calls]
    assert stages.index("repairing") > max(i for i, s in enumerate(stages) if s == "hashing")
    assert calls[-1] == ("repairing", 3, 3)
    assert ("hashing", 3, 3) in calls
    done = [c[1] for c in calls if c[0] == "repairing"]
    assert done == sorted(done)


def test_batch_defaults_follow_repair():
    """run_batch and its job Settings default to the same method and resolution as meshfix.pipeline."""
    import inspect

    from meshfix.batch.jobs import Settings
    from meshfix.pipeline import DEFAULT_METHOD, DEFAULT_RESOLUTION

    params = inspect.signature(run_batch).parameters
    assert params["method"].default == Settings().method == DEFAULT_METHOD
    assert params["resolution"].default == Settings().resolution == DEFAULT_RESOLUTION
