"""The JSON-lines report and the resume keys of ``meshfix batch``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meshfix.batch.jobs import Settings
from meshfix.batch.state import (
    ReportWriter,
    compact_report,
    file_sha256,
    finished_records,
    jsonable,
    latest_records,
    read_report,
    settings_sha256,
)


def _rec(status, h="h1", s="s1", out="/o/a.ply", **kw):
    return {"input_sha256": h, "settings_sha256": s, "output": out, "status": status, **kw}


def test_records_round_trip_as_strict_json(tmp_path):
    """Every record is one line of strict JSON: numpy values become numbers, NaN and inf become null."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", faces=np.int64(12), area=np.float32(0.5), bad=float("inf"), arr=np.arange(3)))
        w.write(_rec("failed", h="h2", error="x\ny"))
    lines = p.read_text().splitlines()
    assert len(lines) == 2
    first = json.loads(lines[0])
    assert first["faces"] == 12 and first["area"] == 0.5 and first["bad"] is None and first["arr"] == [0, 1, 2]
    assert json.loads(lines[1])["error"] == "x\ny"


def test_cut_last_line_is_skipped_and_next_record_starts_clean(tmp_path):
    """A line cut by a kill is ignored by the reader, and appending after it does not glue records together."""
    p = tmp_path / "r.jsonl"
    p.write_text(json.dumps(_rec("ok")) + "\n" + '{"input_sha256": "h2", "stat')
    assert len(read_report(p)) == 1
    with ReportWriter(p, append=True) as w:
        w.write(_rec("ok", h="h3"))
    assert [r["input_sha256"] for r in read_report(p)] == ["h1", "h3"]


def test_fresh_report_replaces_old_lines(tmp_path):
    """Without resume the report starts empty."""
    p = tmp_path / "r.jsonl"
    p.write_text(json.dumps(_rec("ok")) + "\n")
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", h="h9"))
    assert [r["input_sha256"] for r in read_report(p)] == ["h9"]


def test_finished_records_latest_state_wins(tmp_path):
    """Only an input's latest record counts: a later failure cancels an earlier success; skipped counts as finished; records without hashes are ignored."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", h="a", input="/i/a", out="/o/a.ply"))
        w.write(_rec("failed", h="a", input="/i/a", out=None))
        w.write(_rec("failed", h="b", input="/i/b", out=None))
        w.write(_rec("ok", h="b", input="/i/b", out="/o/b.ply"))
        w.write(_rec("skipped", h="c", input="/i/c", out="/o/c.ply"))
        w.write(_rec("failed", h="d", input="/i/d", out=None))
        w.write({"status": "ok", "input": "/i/e"})  # no hashes: ignored
    done = finished_records(p)
    assert sorted(done) == ["/i/b", "/i/c"]
    assert done["/i/b"]["input_sha256"] == "b"


def test_output_overwritten_by_another_input_is_not_finished(tmp_path):
    """When a later record of another input names the same output file, the earlier input's output is gone: it is not finished."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("ok", h="a", input="/i/x/m.obj", out="/o/m.ply"))
        w.write(_rec("ok", h="b", input="/i/y/m.obj", out="/o/m.ply"))
    assert sorted(finished_records(p)) == ["/i/y/m.obj"]


def test_compaction_keeps_the_latest_record_per_input(tmp_path):
    """compact_report rewrites the report to one line per input (its latest), drops cut lines, and keeps inputs of other runs."""
    p = tmp_path / "r.jsonl"
    with ReportWriter(p, append=False) as w:
        w.write(_rec("failed", h="a", input="/i/a", error="first"))
        w.write(_rec("ok", h="z", input="/i/other-run"))
        w.write(_rec("ok", h="a", input="/i/a"))
        w.write(_rec("failed", h="b", input="/i/b"))
    with open(p, "a") as fh:
        fh.write('{"input": "/i/b", "stat')  # cut by a kill
    assert latest_records(p)["/i/a"]["status"] == "ok"
    assert compact_report(p) == 3
    recs = read_report(p)
    assert [r["input"] for r in recs] == ["/i/other-run", "/i/a", "/i/b"]
    assert [r["status"] for r in recs] == ["ok", "ok", "failed"]
    assert p.read_text().endswith("\n") and not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(
    "change",
    [{"resolution": 128}, {"method": "mc"}, {"target_faces": 1000}, {"max_faces": 10}, {"weld": False},
     {"format": "obj"}],
)
def test_every_setting_changes_the_settings_hash(change):
    """Two settings that differ in anything that changes an output have different hashes."""
    base = Settings()
    other = Settings(**{**base.__dict__, **change})
    assert settings_sha256(base.as_dict()) != settings_sha256(other.as_dict())
    assert settings_sha256(base.as_dict()) == settings_sha256(Settings().as_dict())


def test_file_hash_is_content_hash(tmp_path):
    """Equal bytes give equal hashes wherever the file is; one changed byte changes it."""
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    data = bytes(range(256)) * 5000
    a.write_bytes(data)
    b.write_bytes(data)
    assert file_sha256(a) == file_sha256(b)
    b.write_bytes(data[:-1] + b"\x00")
    assert file_sha256(a) != file_sha256(b)


def test_jsonable_handles_nesting():
    """Nested tuples, dicts with non-string keys and numpy booleans become plain JSON values."""
    out = jsonable({1: (np.bool_(True), {"x": np.float64("nan")})})
    assert out == {"1": [True, {"x": None}]}
    json.dumps(out, allow_nan=False)
