"""``meshfix batch`` on the command line, in-process through ``main(argv)``."""

from __future__ import annotations

import json
import re

import pytest

from meshfix import synthetic
from meshfix.cli import main
from meshfix.io import read_mesh, write_mesh

FAST = ["--method", "mc", "--resolution", "24", "-q"]


def _row(text: str, label: str) -> str:
    """The value cell of a summary-table row."""
    m = re.search(rf"│ {label}\s*│\s*(.*?)\s*│", text)
    assert m, f"no row {label!r} in:\n{text}"
    return m.group(1)


@pytest.fixture
def folder(tmp_path, holey_sphere, open_cube):
    d = tmp_path / "in"
    d.mkdir()
    write_mesh(d / "holey.obj", holey_sphere)
    write_mesh(d / "open cube.off", open_cube)
    return d


def test_batch_ok_exit_zero_and_summary(folder, tmp_path, capsys):
    """All files repaired: exit 0, the summary counts 2 ok and 0 failed, outputs are in the chosen format."""
    out = tmp_path / "out"
    rc = main(["batch", str(folder), "-o", str(out), "--format", "obj", "-j", "2", *FAST])
    text = capsys.readouterr().out
    assert rc == 0
    assert _row(text, "ok") == "2" and _row(text, "failed") == "0" and _row(text, "skipped") == "0"
    assert sorted(p.name for p in out.glob("*.obj")) == ["holey.obj", "open cube.obj"]
    faces = sum(len(read_mesh(p).F) for p in out.glob("*.obj"))
    assert _row(text, "faces out") == f"{faces:,}"


def test_isolation_fresh_gives_the_same_outputs(folder, tmp_path, capsys):
    """--isolation fresh (a new process per file) repairs the same files into the same meshes as warm."""
    out = {}
    for isolation in ("warm", "fresh"):
        d = tmp_path / isolation
        assert main(["batch", str(folder), "-o", str(d), "--isolation", isolation, *FAST]) == 0
        out[isolation] = {p.name: read_mesh(p).F.shape for p in d.glob("*.ply")}
    capsys.readouterr()
    assert out["warm"] == out["fresh"] and len(out["warm"]) == 2


def test_batch_with_failures_exits_nonzero(folder, tmp_path, capsys):
    """A corrupt, an empty and an oversized file fail: exit 1, summary says 3 failed and names them; the good ones still finish."""
    (folder / "corrupt.stl").write_bytes(b"\x00" * 90)
    (folder / "empty.obj").write_bytes(b"")
    write_mesh(folder / "big.ply", synthetic.icosphere(4))
    report = tmp_path / "report.jsonl"
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--max-faces", "2000",
               "--report", str(report), *FAST])
    text = capsys.readouterr().out
    assert rc == 1
    assert _row(text, "ok") == "2" and _row(text, "failed") == "3"
    for name in ("corrupt.stl", "empty.obj", "big.ply"):
        assert name in text
    records = [json.loads(line) for line in report.read_text().splitlines()]
    assert len(records) == 5
    assert sorted(r["status"] for r in records) == ["failed"] * 3 + ["ok"] * 2


def test_resume_reports_skipped(folder, tmp_path, capsys):
    """A second run with --resume skips both finished files and exits 0."""
    out = tmp_path / "out"
    assert main(["batch", str(folder), "-o", str(out), *FAST]) == 0
    capsys.readouterr()
    assert main(["batch", str(folder), "-o", str(out), "--resume", *FAST]) == 0
    text = capsys.readouterr().out
    assert _row(text, "ok") == "0" and _row(text, "skipped").startswith("2")


def test_missing_input_is_one_line_error(tmp_path, capsys):
    """A missing input: exit 1, one stderr line without traceback, and no OUTDIR created."""
    rc = main(["batch", str(tmp_path / "nope.obj"), "-o", str(tmp_path / "out"), *FAST])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and err.startswith("meshfix: error:") and "no such file" in err
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_is_one_line_error(folder, tmp_path, capsys, monkeypatch):
    """--dask-scheduler pointing at a closed loopback port fails with one line and writes nothing."""
    import meshfix.batch.dask

    monkeypatch.setattr(meshfix.batch.dask, "CONNECT_TIMEOUT", "1s")
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--dask-scheduler", "tcp://127.0.0.1:9",
               *FAST])
    err = capsys.readouterr().err
    assert rc == 1 and "cannot connect to Dask scheduler" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_argument_errors_exit_2(folder, capsys):
    """No -o, or a bad --format, is an argparse error: exit code 2."""
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(folder)])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(folder), "-o", "x", "--format", "xyz"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["batch", str(folder), "-o", "x", "--isolation", "none"])
    assert exc.value.code == 2


def test_bad_option_value_is_one_line_error(folder, tmp_path, capsys):
    """--jobs 0 is refused with one line and exit 1."""
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--jobs", "0", *FAST])
    assert rc == 1 and "jobs must be at least 1" in capsys.readouterr().err


def test_batch_on_dask_cluster(folder, tmp_path, capsys):
    """--dask-scheduler with a LocalCluster on 127.0.0.1 repairs the same files as the local pool."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--dask-scheduler",
                   cluster.scheduler_address, *FAST])
    text = capsys.readouterr().out
    assert rc == 0 and _row(text, "ok") == "2"
    assert sorted(p.name for p in (tmp_path / "out").glob("*.ply")) == ["holey.ply", "open cube.ply"]


@pytest.mark.parametrize("value", ["-1", "nan"])
def test_bad_max_memory_is_told_in_gib(folder, tmp_path, capsys, value):
    """--max-memory -1 (or nan) is one line naming the flag and its unit as the user typed it, never a count of bytes."""
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--max-memory", value, *FAST])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert err.startswith("meshfix: error: --max-memory-gib must be a positive number of GiB")
    assert f"got {value}" in err and "1073741824" not in err
    assert not (tmp_path / "out").exists()


def test_negative_timeout_names_the_flag(folder, tmp_path, capsys):
    """--timeout -1 is one line naming --timeout and seconds."""
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--timeout", "-1", *FAST])
    err = capsys.readouterr().err
    assert rc == 1 and "--timeout must be a positive number of seconds" in err


@pytest.mark.parametrize("flags, flag", [(["--resolution", "3"], "--resolution"),
                                         (["--target-faces", "2"], "--target-faces")])
def test_repair_option_refused_before_any_file(folder, tmp_path, capsys, flags, flag):
    """A repair option that meshfix repair would refuse (--resolution 3) is refused by batch up front: one line naming the flag, exit 1, no OUTDIR, no file run."""
    argv = ["batch", str(folder), "-o", str(tmp_path / "out"), "--method", "mc", "-q", *flags]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and err.startswith(f"meshfix: error: {flag} must be")
    assert not (tmp_path / "out").exists()


def test_max_memory_too_low_to_start_is_refused_up_front(folder, tmp_path, capsys):
    """--max-memory 0.25 (a child needs about 0.6 GiB to start) is one error line before any file, saying the limit is too low for a child to start and naming --max-memory; no OUTDIR, no records."""
    rc = main(["batch", str(folder), "-o", str(tmp_path / "out"), "--max-memory", "0.25", *FAST])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert err.startswith("meshfix: error: --max-memory 0.25 GiB is too low for a batch child to start")
    assert not (tmp_path / "out").exists()


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address", ["junk", "closed"])
def test_bad_scheduler_fails_with_one_line_and_no_stray_output(folder, tmp_path, address):
    """`meshfix batch --dask-scheduler junk` (or a closed port on 127.0.0.1) exits 1 with one stderr line and nothing else: no 'Exception ignored in Client.__del__', no OUTDIR. The closed port is refused by the socket probe, not waited out."""
    import subprocess
    import sys
    from pathlib import Path

    addr = "junk" if address == "junk" else f"tcp://127.0.0.1:{_closed_port()}"
    exe = Path(sys.executable).with_name("meshfix")
    proc = subprocess.run([str(exe), "batch", str(folder), "-o", str(tmp_path / "out"), "--dask-scheduler", addr,
                           "-q"], capture_output=True, text=True, timeout=120)
    lines = [x for x in proc.stderr.splitlines() if not x.startswith("meshfix: compiling")]
    assert proc.returncode == 1 and proc.stdout == ""
    assert len(lines) == 1 and lines[0].startswith(f"meshfix: error: cannot connect to Dask scheduler {addr}: ")
    assert ("missing port number" if address == "junk" else "nothing listens on port") in lines[0]
    assert not (tmp_path / "out").exists()
